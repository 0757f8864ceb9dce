"""PID gain design spaces (the paper's Table 1 and users' own).

A design space is the Cartesian product of three gain ranges, each written in
MATLAB colon notation ``start:step:end`` as in the paper's Table 1.  The
ranges are built the way MATLAB builds them, ``start + k*step`` for
``k = 0 .. floor((end - start)/step + tol)``, so that floating-point
round-off neither drops nor adds the last value.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["colon_range", "DesignSpace"]

_COLON_TOL = 1e-10


def colon_range(start: float, step: float, stop: float) -> np.ndarray:
    """Values of the MATLAB colon expression ``start:step:stop``.

    Parameters
    ----------
    start, step, stop : float
        First value, increment and upper bound, in the gain's own unit.
        ``step`` must be positive and finite; ``stop >= start``.

    Returns
    -------
    numpy.ndarray
        ``start + k*step`` for ``k = 0, 1, ..., floor((stop - start)/step)``,
        with a relative tolerance of 1e-10 on the floor so that a last value
        equal to ``stop`` up to round-off is kept.

    Raises
    ------
    ValueError
        If a value is not finite, ``step <= 0`` or ``stop < start``.
    """
    vals = np.array([start, step, stop], dtype=float)
    if not np.all(np.isfinite(vals)):
        raise ValueError(f"colon range {start}:{step}:{stop} has a non-finite value")
    if step <= 0:
        raise ValueError(f"colon range {start}:{step}:{stop}: step must be > 0")
    if stop < start:
        raise ValueError(f"colon range {start}:{step}:{stop}: end is below start")
    n = int(np.floor((stop - start) / step + _COLON_TOL)) + 1
    return start + step * np.arange(n)


def _as_values(name: str, spec) -> np.ndarray:
    if isinstance(spec, tuple) and len(spec) == 3:
        return colon_range(*spec)
    arr = np.atleast_1d(np.asarray(spec, dtype=float))
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"{name}: give a (start, step, end) tuple or a 1-D list of values")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: values must be finite, got {arr}")
    return arr


@dataclass(frozen=True)
class DesignSpace:
    """Grid of PID gains Kp x Ki x Kd.

    Parameters
    ----------
    Kp, Ki, Kd : tuple or array_like
        Either a MATLAB colon triple ``(start, step, end)`` or an explicit
        1-D list of values.  Units: Kp in [V per position unit], Ki in
        [V per position unit per s], Kd in [V s per position unit].
    name : str, optional
        A label shown in tables and plots.

    Attributes
    ----------
    kp, ki, kd : numpy.ndarray
        The values along each axis.
    gains : numpy.ndarray, shape (n, 3)
        All configurations, columns Kp, Ki, Kd, Kp varying slowest.
    """

    Kp: object
    Ki: object
    Kd: object
    name: str = ""
    kp: np.ndarray = field(init=False, repr=False)
    ki: np.ndarray = field(init=False, repr=False)
    kd: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        object.__setattr__(self, "kp", _as_values("Kp", self.Kp))
        object.__setattr__(self, "ki", _as_values("Ki", self.Ki))
        object.__setattr__(self, "kd", _as_values("Kd", self.Kd))

    @property
    def shape(self) -> tuple[int, int, int]:
        """Number of values along Kp, Ki and Kd."""
        return (self.kp.size, self.ki.size, self.kd.size)

    def __len__(self) -> int:
        return int(np.prod(self.shape))

    @property
    def gains(self) -> np.ndarray:
        """All gain sets as an ``(n, 3)`` array of Kp, Ki, Kd."""
        kp, ki, kd = np.meshgrid(self.kp, self.ki, self.kd, indexing="ij")
        return np.column_stack([kp.ravel(), ki.ravel(), kd.ravel()])

    def reshape(self, values) -> np.ndarray:
        """Reshape a per-configuration vector (aligned with :attr:`gains`) to the grid ``(nKp, nKi, nKd)``."""
        values = np.asarray(values)
        if values.shape[0] != len(self):
            raise ValueError(f"expected {len(self)} values (one per configuration), got {values.shape[0]}")
        return values.reshape(self.shape + values.shape[1:])

    def contains(self, gains, rtol: float = 1e-9) -> np.ndarray:
        """For each row of ``gains`` (shape (m, 3)), whether every gain is a grid value."""
        g = np.atleast_2d(np.asarray(gains, dtype=float))
        out = np.ones(g.shape[0], dtype=bool)
        for j, axis in enumerate((self.kp, self.ki, self.kd)):
            out &= np.isclose(g[:, [j]], axis[None, :], rtol=rtol, atol=0).any(axis=1)
        return out
