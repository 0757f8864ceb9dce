"""Performance metrics of responses: error integrals, step characteristics, relative errors.

* :func:`error_integrals` -- ISE (the paper's eq. 19), IAE and ITAE as rectangle
  sums over the samples: ``sum_k e(k)^2 Ts``, ``sum_k |e(k)| Ts``,
  ``sum_k t_k |e(k)| Ts``.
* :func:`step_metrics` -- rise time, settling time, overshoot, peak, final value
  and steady-state error, row by row identical to ``control.step_info``.
* :func:`relative_errors` -- ``|predicted - actual| / |actual|`` per point, with
  its largest and mean value (e.g. RBF-predicted vs simulated ISE).
* :func:`nrmse` -- ``||y - yhat|| / ||y - mean(y)||``, the normalised error behind
  MATLAB's ``compare`` fit ``100 (1 - NRMSE)`` %.

All of them work on many configurations at once (numpy over the rows); the
batch simulations of :mod:`ehatools.closedloop` and :mod:`ehatools.emulated_loop` call
them.  Plots of these numbers live in :mod:`ehatools.plots`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from ._checks import DataError, check_finite

__all__ = ["ErrorIntegrals", "error_integrals", "StepMetrics", "step_metrics",
           "RelativeErrors", "relative_errors", "nrmse", "fit_percent", "pareto_front"]


def _time_axis(axis):
    if axis not in (0, -1):
        raise ValueError(f"axis must be -1 (time along the rows' last axis) or 0 (time-major), got {axis!r}")
    return axis


# ----------------------------------------------------------------------------- error integrals

@dataclass(frozen=True)
class ErrorIntegrals:
    """Error integrals per configuration (rows).

    Attributes
    ----------
    ise : numpy.ndarray
        Integral of the squared error [position unit² s, e.g. cm² s].
    iae : numpy.ndarray
        Integral of the absolute error [position unit s].
    itae : numpy.ndarray
        Integral of time times the absolute error [position unit s²].
    """

    ise: np.ndarray
    iae: np.ndarray
    itae: np.ndarray


def error_integrals(t, e, axis=-1, rowwise=False):
    """ISE, IAE and ITAE of error rows as rectangle sums over the samples.

    Parameters
    ----------
    t : array_like, shape (nt,)
        Equally spaced sample times [s] (``Ts = t[1] - t[0]``).
    e : array_like, shape (nt,), (n, nt) or, with ``axis=0``, (nt, n)
        Error r - y [position unit, e.g. cm]; one series per configuration.
        Series with non-finite values get inf.
    axis : {-1, 0}
        The time axis of ``e``: -1 (default, rows are configurations) or 0
        (time-major, as the batch simulation keeps its arrays).
    rowwise : bool
        True: each series summed on its own (numpy's pairwise sum of the squares), so that a
        series' integrals do not depend on how many series are in ``e`` (a scenario batch split
        into chunks gives the same bits); False (default): ``einsum``/``tensordot``, faster on
        large batches, whose BLAS rounding depends on the batch size (~1e-16 relative).

    Returns
    -------
    ErrorIntegrals
        ``ise = sum e^2 Ts`` [cm² s] (eq. 19), ``iae = sum |e| Ts`` [cm s],
        ``itae = sum t |e| Ts`` [cm s²]; arrays of shape (n,) (scalars' shape () for 1-D e).
    """
    axis = _time_axis(axis)
    t = np.asarray(t, dtype=float)
    e = np.asarray(e, dtype=float)
    if t.ndim != 1 or t.size < 2 or e.ndim < 1 or e.shape[axis] != t.size:
        raise ValueError(f"t must be 1-D with >= 2 samples matching e's time axis {axis}; "
                         f"got t {t.shape}, e {e.shape}")
    Ts = t[1] - t[0]
    sub = "...k,...k->..." if axis == -1 else "k...,k...->..."
    ae = np.abs(e)
    with np.errstate(over="ignore", invalid="ignore"):   # handled: non-finite sums -> inf
        if rowwise:
            tb = t if axis == -1 else t.reshape((-1,) + (1,) * (e.ndim - 1))
            ise = (e * e).sum(axis=axis) * Ts
            itae = (ae * tb).sum(axis=axis) * Ts
        else:
            ise = np.einsum(sub, e, e) * Ts
            itae = np.tensordot(ae, t, axes=([axis], [0])) * Ts
        iae = ae.sum(axis=axis) * Ts
    bad = ~(np.isfinite(ise) & np.isfinite(iae) & np.isfinite(itae))
    ise, iae, itae = (np.where(bad, np.inf, v) for v in (ise, iae, itae))
    return ErrorIntegrals(ise, iae, itae)


# ----------------------------------------------------------------------------- step metrics

@dataclass(frozen=True)
class StepMetrics:
    """Step-response characteristics per configuration, defined as ``control.step_info``.

    Attributes
    ----------
    rise_time : numpy.ndarray
        Time from first reaching 10 % to first reaching 90 % of the final value [s].
    settling_time : numpy.ndarray
        First time after which ``|y/final - 1| < 2 %`` for the rest of the record [s];
        NaN if the last sample is still outside the band.
    overshoot : numpy.ndarray
        Peak above the final value, in [%] of the final value (0 if none).
    peak : numpy.ndarray
        Largest ``|y|`` sign-corrected as step_info does [position unit].
    final_value : numpy.ndarray
        The final value used [position unit].
    steady_state_error : numpy.ndarray
        ``r_end - y`` at the last sample [position unit] (None-reference: ``final - y_end``).
    """

    rise_time: np.ndarray
    settling_time: np.ndarray
    overshoot: np.ndarray
    peak: np.ndarray
    final_value: np.ndarray
    steady_state_error: np.ndarray


@numba.njit(cache=True, fastmath=False, nogil=True)
def _step_extremes_tm(Y, yinf_s, lo, hi, thr):
    """One pass over a time-major Y (nt, n): per column the first sample with sign-corrected
    ``y >= lo |yinf|`` and ``>= hi |yinf|`` (-1 where none), the last sample outside the settling
    band ``|y/yinf - 1| >= thr`` (-1 where none), ``max(y sign(yinf))``, ``max |y|``, and whether
    every sample is finite.  The comparisons and products are those of the numpy formulas."""
    nt, n = Y.shape
    i_lo = np.full(n, -1)
    i_hi = np.full(n, -1)
    last_out = np.full(n, -1)
    sy_max = np.full(n, -np.inf)
    ay_max = np.zeros(n)
    finite = np.ones(n, dtype=np.bool_)
    for j in range(n):
        ys = yinf_s[j]
        sg = 1.0 if ys > 0 else -1.0
        lo_a, hi_a = lo * abs(ys), hi * abs(ys)
        for k in range(nt):
            y = Y[k, j]
            if not np.isfinite(y):
                finite[j] = False
                break
            sy = y * sg
            if i_lo[j] < 0 and sy >= lo_a:
                i_lo[j] = k
            if i_hi[j] < 0 and sy >= hi_a:
                i_hi[j] = k
            if abs(y / ys - 1) >= thr:
                last_out[j] = k
            sy_max[j] = max(sy_max[j], sy)
            ay_max[j] = max(ay_max[j], abs(y))
    return i_lo, i_hi, last_out, sy_max, ay_max, finite


def step_metrics(t, y, final_value=None, reference=None, settling_threshold=0.02, rise_limits=(0.1, 0.9),
                 axis=-1):
    """Vectorised step-response metrics, row by row identical to ``control.step_info``.

    Parameters
    ----------
    t : array_like, shape (nt,)
        Sample times [s].
    y : array_like, shape (nt,), (n, nt) or, with ``axis=0``, (nt, n)
        Step responses [position unit]; one series per configuration.
    final_value : float or array_like, optional
        The steady-state value per row [position unit].  Default: the last
        sample of each row -- what ``control.step_info(y, T)`` uses for response
        arrays.  For a linear loop pass the exact DC gain times the amplitude
        (what ``step_info(sys)`` uses); :func:`ehatools.closedloop.simulate_batch` does.
    reference : float or array_like, optional
        Reference at the last sample [position unit], for ``steady_state_error``;
        default: the final value.
    settling_threshold : float
        Settling band as a fraction of the final value (default 0.02 = 2 %) [-].
    rise_limits : (float, float)
        Rise-time thresholds as fractions of the final value (default 10 %, 90 %) [-].
    axis : {-1, 0}
        The time axis of a 2-D ``y``: -1 (default, rows are configurations) or 0
        (time-major, as the batch simulation keeps its arrays; no copy is made).

    Returns
    -------
    StepMetrics
        Arrays of shape (n,) (scalars for 1-D y); a row whose final value is 0 or
        not finite, or that never reaches a threshold, gets NaN there (as step_info).
    """
    axis = _time_axis(axis)
    t = np.asarray(t, dtype=float)
    ya = np.asarray(y, dtype=float)
    if ya.ndim == 1:
        Y = ya[:, None]
    elif ya.ndim == 2:
        Y = ya if axis == 0 else ya.T
    else:
        raise ValueError(f"y must be 1-D or 2-D, got shape {ya.shape}")
    if Y.shape[0] != t.size:
        raise ValueError(f"y has {Y.shape[0]} samples per response, t has {t.size}")
    out = _step_metrics_tm(t, Y, final_value, reference, settling_threshold, rise_limits)
    if ya.ndim == 1:
        out = StepMetrics(*(np.asarray(v)[0] for v in (out.rise_time, out.settling_time, out.overshoot,
                                                       out.peak, out.final_value, out.steady_state_error)))
    return out


def _step_metrics_tm(t, Y, final_value, reference, settling_threshold, rise_limits):
    """step_metrics on a time-major array Y (nt, n); the formulas of control.step_info."""
    nt, n = Y.shape
    yinf = Y[-1].copy() if final_value is None else np.broadcast_to(np.asarray(final_value, float), (n,)).copy()
    ok = np.isfinite(yinf) & (yinf != 0)
    yinf_s = np.where(ok, yinf, 1.0)
    i_lo, i_hi, last_out, sy_max, ay_max, finite = _step_extremes_tm(Y, yinf_s, float(rise_limits[0]),
                                                                     float(rise_limits[1]),
                                                                     float(settling_threshold))
    ok &= finite
    ay = np.abs(yinf_s)
    rise = np.where(ok & (i_lo >= 0) & (i_hi >= 0), t[np.maximum(i_hi, 0)] - t[np.maximum(i_lo, 0)], np.nan)
    settled = last_out + 1
    settle = np.where(ok & (settled < nt), t[np.minimum(settled, nt - 1)], np.nan)
    dy = np.abs(sy_max) - ay
    over = np.where(ok, np.where(dy > 0, np.abs(100.0 * dy / yinf_s), 0.0), np.nan)
    peak = np.where(ok, ay_max, np.nan)
    ref = yinf if reference is None else np.broadcast_to(np.asarray(reference, float), (n,))
    sse = np.where(ok, ref - Y[-1], np.nan)
    return StepMetrics(rise, settle, over, peak, np.where(ok, yinf, np.nan), sse)


# ----------------------------------------------------------------------------- relative errors

@dataclass(frozen=True, eq=False)
class RelativeErrors:
    """Relative errors of predictions against reference values.

    Attributes
    ----------
    max : float
        Largest relative error [-] (multiply by 100 for %).
    mean : float
        Mean relative error [-].
    per_point : numpy.ndarray, shape (n,)
        ``|predicted - actual| / |actual|`` per point [-].
    """

    max: float
    mean: float
    per_point: np.ndarray


def relative_errors(predicted, actual):
    """Relative errors ``|predicted - actual| / |actual|``, per point, largest and mean.

    Parameters
    ----------
    predicted : array_like, shape (n,)
        Predicted values, e.g. the RBF network's ISE [any unit, e.g. cm² s].
    actual : array_like, shape (n,)
        Reference values in the same unit, e.g. the simulated ISE; all finite and non-zero.

    Returns
    -------
    RelativeErrors
        ``max`` and ``mean`` [-] and the ``per_point`` array [-].

    Raises
    ------
    ValueError
        If the lengths differ, there are no points, a predicted value is not
        finite, or an actual value is zero or not finite (the index and value are named).
    """
    p = np.asarray(predicted, dtype=float).ravel()
    a = np.asarray(actual, dtype=float).ravel()
    if p.size != a.size:
        raise ValueError(f"predicted has {p.size} values, actual has {a.size}: lengths must match")
    if a.size == 0:
        raise ValueError("relative_errors: no points")
    check_finite(p, "relative_errors", "predicted[{}]")
    check_finite(a, "relative_errors", "actual[{}]")
    zero = np.flatnonzero(a == 0)
    if zero.size:
        raise DataError(f"actual[{int(zero[0])}] = 0.0: every actual value must be non-zero "
                        f"({zero.size} of {a.size} are zero)", row=int(zero[0]))
    rel = np.abs(p - a) / np.abs(a)
    return RelativeErrors(max=float(rel.max()), mean=float(rel.mean()), per_point=rel)


def nrmse(y, yhat, name="y"):
    """Normalised root-mean-square error ``||y - yhat|| / ||y - mean(y)||``.

    MATLAB's ``compare`` reports ``100 (1 - nrmse)`` as the percent fit.

    Parameters
    ----------
    y : array_like, shape (N,)
        Reference signal (measured output) [signal unit].
    yhat : array_like, shape (N,)
        Signal compared with it (simulated output) [signal unit].
    name : str
        Name of ``y`` used in error messages.

    Returns
    -------
    float
        NRMSE [-]; 0 for a perfect match.

    Raises
    ------
    ValueError
        If the shapes differ, a value is not finite, or ``y`` is constant (the
        normalisation is zero).
    """
    y = np.asarray(y, dtype=float)
    yhat = np.asarray(yhat, dtype=float)
    if y.shape != yhat.shape or y.ndim != 1:
        raise ValueError(f"nrmse: need two 1-D signals of equal length, got shapes {y.shape} and {yhat.shape}")
    check_finite(y, f"nrmse: {name}")
    check_finite(yhat, "nrmse: the compared signal")
    dev = float(np.linalg.norm(y - y.mean()))
    if dev == 0:
        raise ValueError(f"output '{name}' is constant: the fit is undefined")
    return float(np.linalg.norm(y - yhat)) / dev


def fit_percent(y, yhat, name="y"):
    """MATLAB ``compare``'s percent fit, ``100 (1 - ||y - yhat|| / ||y - mean(y)||)``.

    Parameters
    ----------
    y, yhat, name
        As :func:`nrmse`: the measured and the compared (N,) signals [signal unit], and the name
        of ``y`` in error messages.

    Returns
    -------
    float
        Fit [%]; 100 for a perfect match, 0 for ``yhat = mean(y)``, negative for worse.

    Raises
    ------
    ValueError
        As :func:`nrmse`.

    Examples
    --------
    >>> fit_percent([0.0, 1.0, 2.0], [0.0, 1.0, 2.0])
    100.0
    """
    return 100.0 * (1.0 - nrmse(y, yhat, name))


# ----------------------------------------------------------------------------- Pareto front

def pareto_front(*objectives):
    """Indices of the non-dominated points of two or more objectives to minimise.

    Parameters
    ----------
    *objectives : array_like, shape (n,)
        Objective values (each in its own unit); non-finite values never belong to the front.

    Returns
    -------
    numpy.ndarray of int
        Indices of the Pareto-optimal points, sorted by the first objective.  For two
        objectives this is exact (a sort and a running minimum); for more, a pairwise check.
    """
    F = np.stack([np.asarray(o, float).ravel() for o in objectives], axis=1)
    if F.shape[1] < 2:
        raise ValueError("pareto_front needs at least two objectives")
    idx = np.flatnonzero(np.isfinite(F).all(axis=1))
    F = F[idx]
    order = np.lexsort(F.T[::-1])
    if F.shape[1] == 2:
        y = F[order, 1]
        best = np.minimum.accumulate(y)
        keep = np.r_[True, y[1:] < best[:-1]]
        return idx[order[keep]]
    keep = []
    for i in order:
        dom = np.all(F <= F[i], axis=1) & np.any(F < F[i], axis=1)
        if not dom.any():
            keep.append(i)
    return idx[np.array(keep, int)]
