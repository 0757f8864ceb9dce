"""Progress bars for long work: scenario batches, the constrained optimum, tuning and calibration.

``progress=None`` (the default of every function that takes it) shows a bar in a notebook or a
terminal and stays silent elsewhere: under pytest, in the workbook's headless runs (both set
``EHATOOLS_PROGRESS=0``), and when standard error is neither a terminal nor a notebook.
``progress=True`` always shows one and ``progress=False`` never does.  The bar is tqdm's ``auto``
bar (a widget in Jupyter, text in a terminal).
"""

from __future__ import annotations

import os
import sys

__all__ = ["progress_bar", "progress_enabled", "ENV_VAR"]

#: Environment variable that silences the default bars when set to ``0`` (tests, headless runs).
ENV_VAR = "EHATOOLS_PROGRESS"


class _Silent:
    """A bar that does nothing (the interface of tqdm used here)."""

    def update(self, n=1):
        pass

    def set_postfix_str(self, s):
        pass

    def close(self):
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _interactive() -> bool:
    if "ipykernel" in sys.modules:          # a Jupyter kernel: the bar is a widget
        return True
    stream = sys.stderr
    return bool(getattr(stream, "isatty", None) and stream.isatty())


def progress_enabled(progress) -> bool:
    """Whether a bar is shown for this ``progress`` setting.

    Parameters
    ----------
    progress : bool or None
        True: always; False: never; None: in a notebook or terminal, unless
        ``EHATOOLS_PROGRESS=0`` or pytest is running.

    Returns
    -------
    bool
    """
    if progress is not None:
        if not isinstance(progress, bool):
            raise ValueError(f"progress must be True, False or None, got {progress!r}")
        return progress
    if os.environ.get(ENV_VAR, "") == "0" or "PYTEST_CURRENT_TEST" in os.environ:
        return False
    return _interactive()


def progress_bar(total, desc, progress=None, unit="it"):
    """A tqdm ``auto`` bar of ``total`` steps, or a silent stand-in.

    Parameters
    ----------
    total : int
        Number of steps [-].
    desc : str
        Label in front of the bar.
    progress : bool or None
        See :func:`progress_enabled`.
    unit : str
        Unit of one step in the bar's rate (e.g. ``"run"``, ``"experiment"``).

    Returns
    -------
    tqdm.auto.tqdm or a silent object with ``update``, ``set_postfix_str`` and ``close``
    """
    if not progress_enabled(progress):
        return _Silent()
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc, unit=unit, leave=False, file=sys.stderr)
