"""The notebooks' assertion policy: a claim is asserted on the shipped record, warned about on any other.

The notebooks' regression values hold for the shipped record only (:data:`ehatools.record.SHIPPED_RECORD`).
:func:`is_shipped` tells a notebook whether its ``RECORD`` is that file; :func:`finding` turns one
check into an assertion there (``strict=True``) and into a printed ``WARNING`` line on a user's
record, so that a notebook run on a rig's own record goes on to its end and says what it found.
"""

from __future__ import annotations

from pathlib import Path

from ..record import SHIPPED_RECORD

__all__ = ["is_shipped", "finding"]


def is_shipped(path) -> bool:
    """Whether ``path`` holds the shipped record (:data:`ehatools.record.SHIPPED_RECORD`, byte for byte).

    Parameters
    ----------
    path : str or path-like
        A notebook's ``RECORD``.

    Returns
    -------
    bool
        True for the shipped file or an exact copy of it; the notebooks then assert their regression
        values, and report findings on any other record as warnings (:func:`finding`).
    """
    p = Path(path)
    try:
        return p.resolve() == SHIPPED_RECORD or (p.stat().st_size == SHIPPED_RECORD.stat().st_size
                                                  and p.read_bytes() == SHIPPED_RECORD.read_bytes())
    except OSError:
        return False


def finding(ok, message, strict=False) -> bool:
    """A quality finding of a notebook: an assertion on the shipped data, a visible warning otherwise.

    Parameters
    ----------
    ok : bool
        Whether the check holds.
    message : str
        What was found, with the number, and what to try.
    strict : bool
        True (the shipped record, :func:`is_shipped`): a failed check raises; False (a user's record):
        it prints ``WARNING: <message>`` and the notebook goes on.

    Returns
    -------
    bool
        ``ok``.

    Raises
    ------
    AssertionError
        ``strict`` and not ``ok``.
    """
    ok = bool(ok)
    if not ok:
        if strict:
            raise AssertionError(message)
        print(f"WARNING: {message}")
    return ok
