"""Compiled core of the linear batch loop (private; used by :mod:`ehatools.closedloop` only).

The closed-loop difference equations of :func:`ehatools.closedloop.simulate_batch`'s exact
linear path, compiled by numba: the recursion of the error ``char(q) e = F`` over the samples
for every row, then the command ``u = num_C(z)/den_C(z) e`` and its peak ``max_k |u(k)|``, in
one pass.  Every operation is done in the order the numpy reference did it (the recursion's
terms summed from the oldest sample on, then ``F - sum``; ``scipy.signal.lfilter``'s direct
form II transposed for u), with ``fastmath=False``, so E and U are bit-identical to it.
Compiled with numba's on-disk cache, so a fresh kernel loads the machine code.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["error_and_command"]

_jit = numba.njit(cache=True, fastmath=False, nogil=True)


@_jit
def error_and_command(coef, F, nc, a1, a2, want_u, keep_u):
    """Error and command of every row of the linear loop, time-major.

    Parameters
    ----------
    coef : numpy.ndarray, shape (m, ns)
        Characteristic-polynomial coefficients per row: row i multiplies e(k - m + i) [-].
    F : numpy.ndarray, shape (nt,)
        The sensitivity numerator applied to the reference (and load) [position unit].
    nc : numpy.ndarray, shape (ns, 3)
        C(z) numerators [V per position unit].
    a1, a2 : float
        The common C(z) denominator ``1 + a1 z^-1 + a2 z^-2`` [-].
    want_u : bool
        Form the command and its peak (else the peaks are 0).
    keep_u : bool
        Keep the command's samples (with ``want_u``; else U has no rows).

    Returns
    -------
    E : numpy.ndarray, shape (nt, ns)
        The error e = r - y [position unit].
    U : numpy.ndarray, shape (nt, ns) or (0, ns)
        The command u [V] (no rows unless ``want_u`` and ``keep_u``).
    peak : numpy.ndarray, shape (ns,)
        ``max_k |u(k)|`` [V].
    """
    m, ns = coef.shape
    nt = F.size
    Ep = np.zeros((nt + m, ns))
    U = np.empty((nt if want_u and keep_u else 0, ns))
    peak = np.zeros(ns)
    u1 = np.zeros(ns)
    u2 = np.zeros(ns)
    s = np.empty(ns)
    for k in range(nt):
        for j in range(ns):
            s[j] = coef[0, j] * Ep[k, j]
        for i in range(1, m):
            for j in range(ns):
                s[j] += coef[i, j] * Ep[k + i, j]
        fk = F[k]
        for j in range(ns):
            Ep[k + m, j] = fk - s[j]
        if want_u:
            for j in range(ns):
                w = nc[j, 0] * Ep[k + m, j]
                if k >= 1:
                    w += nc[j, 1] * Ep[k + m - 1, j]
                if k >= 2:
                    w += nc[j, 2] * Ep[k + m - 2, j]
                u = (-(u2[j] * a2) - u1[j] * a1) + w      # lfilter([1], [1, a1, a2]): z + b0 x
                if keep_u:
                    U[k, j] = u
                u2[j] = u1[j]
                u1[j] = u
                if abs(u) > peak[j]:
                    peak[j] = abs(u)
    return Ep[m:], U, peak
