"""Loop criteria of the discrete PID loop for many gain sets: sensitivity peaks, margins, noise gain.

:func:`loop_margins` computes them exactly for the simulated discrete loop (definitions and the
frequency search in its Notes) on the grid of :func:`frequency_grid`; :func:`h2_norm` is the
noise gain's H2 norm.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .loopalgebra import deflate_integrator, loop_polynomials, schur_stable
from ._checks import discrete_siso
from .defaults import plant_command_unit, plant_position_unit
from .criteria import Criteria, inf_where_unstable

__all__ = ["Margins", "loop_margins", "frequency_grid", "h2_norm", "gain_margin_notes"]

_ZOOM_POINTS = 11
_KEEP = 0.2          # grid maxima below (1 - _KEEP) x the row's best are not refined (broad peaks)
_RHO = np.exp(-5 * np.pi / 140)   # poles inside this radius are wider than 5 linear grid spacings
_ZOOM_LEVELS = 2


@dataclass(frozen=True)
class Margins:
    """Loop criteria of n gain sets (arrays of shape (n,)).

    Attributes
    ----------
    gains : numpy.ndarray, shape (n, 3)
        Kp [V/cm], Ki [V/(cm s)], Kd [V s/cm].
    Ms, Mt : numpy.ndarray
        Peaks (suprema) of |S| and |T| over (0, pi/Ts] (dimensionless; inf where not stable).
    w_Ms, w_Mt : numpy.ndarray
        Frequencies of the peaks [rad/s]; 0 where the supremum is the limit w -> 0.
    gain_margin : numpy.ndarray
        Absolute gain margin (not dB); inf where there is no phase crossover.
    phase_margin : numpy.ndarray
        Phase margin [deg]; inf where there is no gain crossover (|L| never crosses 1), as
        ``control.stability_margins``.
    w_pc, w_gc : numpy.ndarray
        Phase- and gain-crossover frequencies [rad/s] of those margins (NaN where none).
    noise_gain : numpy.ndarray
        H2 norm of -C/(1+CP): std of u [V] per unit std of white sensor noise [cm], V/cm
        (inf where not stable).
    stable : numpy.ndarray of bool
        All closed-loop poles strictly inside the unit circle.
    Ts : float
        Sampling time [s].
    position_unit : str
        The plant's output unit (its ``output_unit``, else ``"cm"``): the unit of the gains'
        and the noise gain's "cm" above.
    command_unit : str
        The plant's input unit (an identified model's ``input_unit``, else ``"V"``): their "V".
    """

    gains: np.ndarray
    Ms: np.ndarray
    Mt: np.ndarray
    w_Ms: np.ndarray
    w_Mt: np.ndarray
    gain_margin: np.ndarray
    phase_margin: np.ndarray
    w_pc: np.ndarray
    w_gc: np.ndarray
    noise_gain: np.ndarray
    stable: np.ndarray
    Ts: float
    position_unit: str = "cm"
    command_unit: str = "V"

    def criteria(self) -> Criteria:
        """The margins as a :class:`ehatools.criteria.Criteria` table.

        Returns
        -------
        Criteria
            ``Ms``, ``Mt``, ``gain_margin``, ``phase_margin`` [deg], ``inverse_gain_margin``
            (1/GM), ``negative_phase_margin`` (-PM [deg]) and ``noise_gain`` [V/cm]; the
            inverse forms are inf where the loop is not stable.
        """
        with np.errstate(divide="ignore"):
            values = dict(Ms=self.Ms, Mt=self.Mt, gain_margin=self.gain_margin, phase_margin=self.phase_margin,
                          inverse_gain_margin=inf_where_unstable(1.0 / self.gain_margin, self.stable),
                          negative_phase_margin=inf_where_unstable(-self.phase_margin, self.stable),
                          noise_gain=self.noise_gain)
        return Criteria(self.gains, values, self.stable, {"Ts": self.Ts}, self.position_unit,
                        command_unit=self.command_unit)

    def to_frame(self):
        """The margins as a ``pandas.DataFrame``, one row per gain set (units in column names).

        Returns
        -------
        pandas.DataFrame
            :meth:`criteria`'s table, with the frequencies of the peaks and crossovers [rad/s]
            before ``stable``.
        """
        frame = self.criteria().to_frame()
        for k, v in {"w_Ms [rad/s]": self.w_Ms, "w_Mt [rad/s]": self.w_Mt, "w_pc [rad/s]": self.w_pc,
                     "w_gc [rad/s]": self.w_gc}.items():
            frame.insert(len(frame.columns) - 1, k, v)
        return frame


def frequency_grid(Ts, n_log=160, n_lin=140):
    """The base frequency grid of :func:`loop_margins` on (0, pi/Ts].

    Parameters
    ----------
    Ts : float
        Sampling time [s].
    n_log, n_lin : int
        Log-spaced points from 1e-4 pi/Ts and linearly spaced points up to pi/Ts.

    Returns
    -------
    numpy.ndarray
        Sorted unique frequencies [rad/s], the last one pi/Ts.
    """
    wn = np.pi / Ts
    return wn * np.unique(np.concatenate([np.logspace(-4, 0, n_log), np.linspace(0, 1, n_lin + 1)[1:]]))


class _Loop:
    """L(e^{jwTs}) of selected rows at per-row frequencies."""

    def __init__(self, lp):
        self.lp = lp
        self.Ts = lp.Ts
        self.den = np.convolve(lp.plant_den, lp.controller_den)

    def pieces(self, w):
        """(z^2, z, 1) * P(z)/den_C(z) at frequencies w: complex array (3, *w.shape)."""
        z = np.exp(1j * w * self.Ts)
        g = np.polyval(self.lp.plant_num, z) / np.polyval(self.den, z)
        return np.stack([z * z * g, z * g, g])

    def at(self, rows, w):
        """L at w (shape (k, ...)) for the rows (k,)."""
        z = np.exp(1j * w * self.Ts)
        g = np.polyval(self.lp.plant_num, z) / np.polyval(self.den, z)
        c = self.lp.controller_num[rows]             # (k, 3)
        c = c.reshape(c.shape + (1,) * (w.ndim - 1))
        return ((c[:, 0] * z + c[:, 1]) * z + c[:, 2]) * g


def _zoom_max(f, rows, a, b):
    """Maximise f(rows, w) on [a, b] elementwise: two levels of an 11-point grid, each zooming
    on +-1 point around the best one (bracket shrinks 5x per level), then a parabola through
    the best point and its neighbours.  Returns (w, f(w))."""
    t = np.linspace(0.0, 1.0, _ZOOM_POINTS)
    for _ in range(_ZOOM_LEVELS):
        ww = a[:, None] + (b - a)[:, None] * t[None, :]
        v = f(rows, ww)
        j = np.clip(np.argmax(v, axis=1), 1, _ZOOM_POINTS - 2)
        idx = np.arange(rows.size)
        a, b = ww[idx, j - 1], ww[idx, j + 1]
    # parabolic vertex through (a, m, b), kept inside [a, b]
    m = 0.5 * (a + b)
    fa, fm, fb = f(rows, a), f(rows, m), f(rows, b)
    den = fa - 2.0 * fm + fb
    with np.errstate(divide="ignore", invalid="ignore"):
        x = np.where(den < 0, m + 0.25 * (b - a) * (fa - fb) / den, m)
    x = np.clip(x, a, b)
    fx = f(rows, x)
    cand = np.stack([x, m, a, b])
    vals = np.stack([fx, fm, fa, fb])
    k = np.argmax(vals, axis=0)
    idx = np.arange(rows.size)
    return cand[k, idx], vals[k, idx]


def _zoom_root(f, rows, a, b):
    """Root of f(rows, w) in [a, b] (a sign change) elementwise: two levels of an 11-point grid
    zooming on the bracketing pair, then linear interpolation."""
    t = np.linspace(0.0, 1.0, _ZOOM_POINTS)
    idx = np.arange(rows.size)
    for _ in range(_ZOOM_LEVELS):
        ww = a[:, None] + (b - a)[:, None] * t[None, :]
        v = f(rows, ww)
        ch = np.signbit(v[:, :-1]) != np.signbit(v[:, 1:])
        j = np.where(ch.any(axis=1), np.argmax(ch, axis=1), 0)
        a, b = ww[idx, j], ww[idx, j + 1]
        fa, fb = v[idx, j], v[idx, j + 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        x = np.where(fa != fb, a - fa * (b - a) / (fb - fa), 0.5 * (a + b))
    return np.clip(np.where(np.isfinite(x), x, 0.5 * (a + b)), a, b)


def _peaks(values, w, f, n, extra=None):
    """Refined maxima of values (n, nw) on the grid w: every grid local maximum within _KEEP
    (relative) of the row's grid maximum, plus the brackets ``extra = (rows, a, b)``, refined by
    :func:`_zoom_max`.  Returns (wmax, fmax), (n,)."""
    nw = w.size
    v = values
    loc = np.empty_like(v, dtype=bool)
    loc[:, 1:-1] = (v[:, 1:-1] >= v[:, :-2]) & (v[:, 1:-1] > v[:, 2:])
    loc[:, 0] = v[:, 0] > v[:, 1]
    loc[:, -1] = v[:, -1] >= v[:, -2]
    vmax = v.max(axis=1, keepdims=True)
    with np.errstate(invalid="ignore"):
        loc &= v >= vmax - _KEEP * np.abs(vmax)
    gi = np.argmax(v, axis=1)
    loc[np.arange(n), gi] = True             # the grid maximum always (an inf or NaN scan value keeps no other)
    rows, idx = np.nonzero(loc)
    a = w[np.maximum(idx - 1, 0)]
    b = w[np.minimum(idx + 1, nw - 1)]
    if extra is not None:
        rows, a, b = (np.concatenate([x, y]) for x, y in zip((rows, a, b), extra))
    wr, fr = _zoom_max(f, rows, a, b)
    best_f = np.full(n, -np.inf)
    best_w = w[gi]
    order = np.lexsort((fr, rows))
    last = np.r_[rows[order][1:] != rows[order][:-1], True]
    sel = order[last]
    better = fr[sel] > best_f[rows[sel]]
    best_f[rows[sel][better]] = fr[sel][better]
    best_w[rows[sel][better]] = wr[sel][better]
    return best_w, best_f


def _resonance_brackets(char, rows_ok, Ts, w, turning=None):
    """Brackets around the angles of lightly damped closed-loop poles (|p| > 0.5, Im p >= 0,
    "width" ``-ln|p|/Ts`` below 5 local grid spacings): ``[theta - 3 d, theta + 3 d]`` with
    ``d = max(width, local grid spacing)`` [rad/s], clipped to the grid.  A peak of |S| or |T|
    narrower than the grid comes from such a pole.  ``turning`` (n,) bool: rows where 1 + L turns
    by more than 90 deg over two grid steps somewhere (a pole narrower than the grid turns the
    phase of char = den_P den_C (1 + L) by ~180 deg within one or two grid steps); only those
    rows' poles are computed."""
    m = char.shape[1] - 1
    # only rows with a pole outside radius _RHO can have a resonance narrower than 5 grid spacings
    if m:
        rows_ok = rows_ok & ~schur_stable(char * (_RHO ** -np.arange(m + 1.0))[None, :])
    if turning is not None:
        rows_ok = rows_ok & turning
    P = char[rows_ok]
    if m == 0 or P.shape[0] == 0:
        e = np.zeros(0)
        return np.zeros(0, int), e, e
    comp = np.zeros((P.shape[0], m, m))
    comp[:, 0, :] = -P[:, 1:] / P[:, [0]]
    comp[:, np.arange(1, m), np.arange(m - 1)] = 1.0
    poles = np.linalg.eigvals(comp)
    r, k = np.nonzero((np.abs(poles) > 0.5) & (poles.imag >= 0))
    p = poles[r, k]
    theta = np.clip(np.angle(p) / Ts, w[0], w[-1])
    j = np.clip(np.searchsorted(w, theta), 1, w.size - 1)
    width = -np.log(np.abs(p)) / Ts
    narrow = width < 5.0 * (w[j] - w[j - 1])    # wider resonances have a grid local maximum
    r, p, theta, j, width = r[narrow], p[narrow], theta[narrow], j[narrow], width[narrow]
    d = np.maximum(width, w[j] - w[j - 1])
    return np.flatnonzero(rows_ok)[r], np.clip(theta - 3 * d, w[0], w[-1]), np.clip(theta + 3 * d, w[0], w[-1])


def h2_norm(num, den):
    """H2 norms of discrete transfer functions num(z)/den(z), one per row, exactly.

    The variance ``r_0 = sum_k h_k^2`` of the output of ``den(q) y = num(q) e`` for unit white
    noise ``e`` solves the m+1 autocovariance equations
    ``sum_i a_i r_|k-i| = sum_{j>=k} b_j h_{j-k}``, k = 0..m (Åström, *Introduction to Stochastic
    Control Theory*, 1970, ch. 5), with ``h_0..h_m`` the first impulse-response samples: one
    small linear solve per row, batched.

    Parameters
    ----------
    num, den : array_like, shape (n, m+1)
        Coefficients in descending powers of z; ``den`` with all roots in |z| < 1 (rows where
        this fails give meaningless numbers: the caller masks them); ``num`` of the same length.

    Returns
    -------
    numpy.ndarray, shape (n,)
        ``sqrt(sum_k h_k^2)`` [unit of num/den].
    """
    num = np.atleast_2d(np.asarray(num, float))
    den = np.atleast_2d(np.asarray(den, float))
    b = num / den[:, [0]]
    a = den / den[:, [0]]
    n, m1 = a.shape
    h = np.zeros((n, m1))
    for l in range(m1):
        h[:, l] = b[:, l] - np.einsum("ni,ni->n", a[:, 1:l + 1], h[:, l - 1::-1][:, :l]) if l else b[:, 0]
    M = np.zeros((n, m1, m1))
    rhs = np.zeros((n, m1))
    for k in range(m1):
        for i in range(m1):
            M[:, k, abs(k - i)] += a[:, i]
        rhs[:, k] = np.einsum("nj,nj->n", b[:, k:], h[:, :m1 - k])
    r = np.linalg.solve(M, rhs[:, :, None])[:, 0, 0]
    return np.sqrt(np.maximum(r, 0.0))


def loop_margins(plant, gains, derivative="backward", N=None) -> Margins:
    """Sensitivity peaks, gain/phase margins and noise gain of the PID loop for many gain sets.

    Parameters
    ----------
    plant : control.TransferFunction, control.StateSpace or object with ``to_tf()``
        Discrete strictly proper SISO plant, command [V] -> position [cm]; its dt is Ts [s].
    gains : DesignSpace, array_like of shape (n, 3), PID or PIDBank
        Kp [V/cm], Ki [V/(cm s)], Kd [V s/cm].  A PID/PIDBank brings its own Ts [s] (which
        must equal the plant's), derivative form and N.
    derivative : {"backward", "filtered"}
        Derivative form, as in :func:`ehatools.closedloop.sweep`.
    N : float, optional
        Derivative filter coefficient [1/s] for ``"filtered"``.

    Returns
    -------
    Margins
        Arrays of shape (n,); see Notes for the definitions and the frequency search (grid
        plus refinement of the three largest local maxima and every crossover).

    Raises
    ------
    ValueError
        Continuous-time, MIMO or not strictly proper plant (names ``plant``); bad gains or a
        PID Ts different from the plant's (names ``gains``); bad ``derivative``/``N``.

    Notes
    -----
    Every number is exact for the discrete loop of the paper's Fig. 8, the same
    ``L(z) = C(z) P(z)`` that :func:`ehatools.closedloop.sweep` simulates: C(z) from
    :meth:`ehatools.pid.PIDBank.polynomials` (both derivative forms), P(z) checked as in
    :mod:`ehatools.closedloop` (discrete, SISO, strictly proper).

    * ``Ms = max |S(e^{jwTs})|``, ``S = 1/(1 + L)``, and ``Mt = max |T|``, ``T = L/(1 + L)``,
      over ``w in (0, pi/Ts]`` (Åström & Hägglund 2006, ch. 4).
    * Gain margin (absolute) ``1/|L|`` at a phase crossover (``angle L = -180 deg``) and phase
      margin ``angle L + 180 deg`` at a gain crossover (``|L| = 1``); with several crossovers
      the pair ``control.stability_margins`` reports: the gain margin with the least
      ``|log GM|`` and the phase margin with the least ``|PM|``.  No phase crossover: gain
      margin ``inf``.
    * Noise gain: the H2 norm ``sqrt(sum_k h_k^2)`` of ``-C/(1 + C P)``, the transfer from
      white sensor noise (added to y) to the valve command u; i.e. the steady-state standard
      deviation of u [V] per unit standard deviation of the noise [cm]: V/cm.  Exact, from the
      autocovariance (Lyapunov) equations of ``-C S`` (:func:`h2_norm`, batched, one small
      solve per gain set).

    Frequency search (refinement, not an error bound):

    1. a fixed grid of ~300 frequencies on ``[1e-4 pi/Ts, pi/Ts]`` (160 log-spaced, 140
       linear, merged; relative spacing <= 6 %), scanned in float32 (it only picks brackets),
       plus the limit ``w -> 0`` (z = 1, where ``|T| = 1`` with an integrator);
    2. every grid local maximum of ``|S|^2`` and ``|T|^2`` within 20 % of the row's largest,
       and a bracket of +-3 "widths" ``-ln|p|/Ts`` around the angle of every closed-loop pole
       p whose width is below 5 local grid spacings (a peak narrower than the grid can only
       come from a pole that close to the unit circle, and sits near its angle; the poles are
       computed only for the rows where ``1 + L`` turns by more than 90 deg over two grid
       steps, which such a pole causes), is refined in float64: two 5x zoom levels of an
       11-point grid, then a parabola (checked to 1e-6 relative against a dense
       python-control frequency response);
    3. every sign change of ``|L| - 1`` and of ``Im L`` (kept where ``Re L < 0``) on the grid
       is refined the same way, finished by linear interpolation.  The Nyquist frequency
       ``pi/Ts``, where L is real, counts as a phase crossover when ``L(-1) < 0``
       (python-control 0.10's polynomial method does not list it).

    What can still be missed: a pair of crossovers closer than the grid spacing (no sign
    change on the grid), and crossovers below ``1e-4 pi/Ts`` (for an integrating plant with an
    integrator, a phase crossover at a very low frequency where ``|L| >> 1``; its gain margin
    << 1 loses against the upper one under the ``|log GM|`` rule anyway).

    Unstable loops: ``stable=False``, ``Ms = Mt = noise_gain = inf``; the margins are still
    the frequency-response values (a gain margin < 1 then tells that the loop is unstable).
    No warnings.
    """
    lp = loop_polynomials(plant, gains, derivative=derivative, N=N)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):   # unstable rows: no warnings
        return _margins(lp, plant_position_unit(plant), plant_command_unit(plant))


def _margins(lp, unit="cm", cunit="V"):
    g = lp.bank.gains
    n = g.shape[0]
    loop = _Loop(lp)
    w = frequency_grid(lp.Ts)
    W = loop.pieces(w)                                   # (3, nw)
    c = lp.controller_num
    # the grid scan in float32 (it only picks brackets; all values reported are refined in float64)
    # (einsum, not BLAS: a (n, 3) x (3, nw) product gains nothing from threads on a shared machine)
    c32 = c.astype(np.float32)
    Lr = np.einsum("nk,kw->nw", c32, W.real.astype(np.float32))
    Li = np.einsum("nk,kw->nw", c32, W.imag.astype(np.float32))
    L2 = Lr * Lr + Li * Li
    a = 1.0 + Lr
    D2 = a * a + Li * Li                                 # |1 + L|^2 = 1/|S|^2 (no cancellation near L = -1)

    def negd2(rows, ww):
        L = loop.at(rows, ww)
        return -((1.0 + L.real) ** 2 + L.imag ** 2)

    def t2(rows, ww):
        L = loop.at(rows, ww)
        a2 = L.real ** 2 + L.imag ** 2
        return a2 / ((1.0 + L.real) ** 2 + L.imag ** 2)

    turning = ((a[:, :-2] * a[:, 2:] + Li[:, :-2] * Li[:, 2:]) < 0).any(axis=1)   # > 90 deg over 2 steps
    extra = _resonance_brackets(lp.char, lp.stable, lp.Ts, w, turning)
    w_ms, negd = _peaks(-D2, w, negd2, n, extra)
    w_mt, mt2 = _peaks(L2 / D2, w, t2, n, extra)
    Ms, Mt = 1.0 / np.sqrt(-negd), np.sqrt(mt2)
    # the limit w -> 0 (z = 1): S(1), T(1) from the (deflated) polynomials
    char1 = lp.char.sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        s1 = np.abs(deflate_integrator(np.tile(np.convolve(lp.controller_den, lp.plant_den), (n, 1)),
                             lp.ki_zero).sum(axis=1) / char1)
        t1 = np.abs(deflate_integrator(_conv_rows(c, lp.plant_num), lp.ki_zero).sum(axis=1) / char1)
    up = s1 > Ms
    Ms, w_ms = np.where(up, s1, Ms), np.where(up, 0.0, w_ms)
    up = t1 > Mt
    Mt, w_mt = np.where(up, t1, Mt), np.where(up, 0.0, w_mt)

    # gain crossovers: sign changes of |L|^2 - 1
    sb = L2 < 1.0
    rows, idx = np.nonzero(sb[:, :-1] != sb[:, 1:])
    wg = _zoom_root(lambda r, ww: _abs2(loop.at(r, ww)) - 1.0, rows, w[idx], w[idx + 1])
    pm_all = np.remainder(np.angle(loop.at(rows, wg), deg=True), 360.0) - 180.0
    phase_margin, w_gc = _pick(rows, pm_all, wg, np.abs(pm_all), n)
    phase_margin = np.where(np.isnan(phase_margin), np.inf, phase_margin)

    # phase crossovers: Im L changes sign with Re L < 0 (grid without the Nyquist point), and pi/Ts
    sb = Li[:, :-1] < 0
    rows, idx = np.nonzero(sb[:, :-1] != sb[:, 1:])
    wp = _zoom_root(lambda r, ww: loop.at(r, ww).imag, rows, w[idx], w[idx + 1])
    Lp = loop.at(rows, wp)
    neg = Lp.real < 0
    rows, wp, Lp = rows[neg], wp[neg], Lp[neg]
    Lnyq = loop.at(np.arange(n), np.full(n, w[-1])).real       # L(-1) is real
    nyq = Lnyq < 0
    rows = np.concatenate([rows, np.flatnonzero(nyq)])
    wp = np.concatenate([wp, np.full(nyq.sum(), w[-1])])
    with np.errstate(divide="ignore"):
        gm_all = 1.0 / np.abs(np.concatenate([Lp, Lnyq[nyq]]))
        gm, w_pc = _pick(rows, gm_all, wp, np.abs(np.log(gm_all)), n)
    gm = np.where(np.isnan(gm), np.inf, gm)

    # noise gain: H2 norm of -C S = -num_C den_P / char (Ki = 0: the common z - 1 removed)
    qn = _conv_rows(c, lp.plant_den)
    qn = deflate_integrator(qn, lp.ki_zero)
    stable = lp.stable
    noise = np.full(n, np.inf)
    if stable.any():
        noise[stable] = h2_norm(qn[stable], lp.char[stable])
    Ms = np.where(stable, Ms, np.inf)
    Mt = np.where(stable, Mt, np.inf)
    return Margins(g.copy(), Ms, Mt, w_ms, w_mt, gm, phase_margin, w_pc, w_gc, noise, stable, lp.Ts, unit, cunit)


def _abs2(x):
    return x.real ** 2 + x.imag ** 2


def _conv_rows(c, p):
    """Row-wise convolution of c (n, 3) with the polynomial p."""
    out = np.zeros((c.shape[0], c.shape[1] + p.size - 1))
    for j in range(c.shape[1]):
        out[:, j:j + p.size] += c[:, [j]] * p[None, :]
    return out


def _pick(rows, values, freqs, key, n):
    """Per row, the value (and frequency) with the least key; NaN for rows without any."""
    out = np.full(n, np.nan)
    wout = np.full(n, np.nan)
    if rows.size:
        order = np.lexsort((key, rows))
        first = np.r_[True, rows[order][1:] != rows[order][:-1]]
        sel = order[first]
        out[rows[sel]] = values[sel]
        wout[rows[sel]] = freqs[sel]
    return out, wout


def gain_margin_notes(plant, gain_margin, stable, integrator_tol=1e-2):
    """Why a stable loop shows a gain margin below 1, one note per gain set.

    A gain margin GM < 1 (absolute) on a stable loop means the loop stays stable only while its
    gain stays above GM times its value: lowering the gain destabilises it.  That happens for
    two reasons, told apart here by the plant's poles:

    * the open loop is unstable (a plant pole outside the unit circle): by Nyquist's criterion
      the loop needs a minimum gain to be stable at all;
    * the open loop is stable (or only integrating), so the loop is conditionally stable: a phase
      crossover where |L| > 1 lies below the one that sets the usual upper limit.

    Parameters
    ----------
    plant : control.TransferFunction, control.StateSpace or object with ``to_tf()``
        The discrete plant of the loop.
    gain_margin : array_like, shape (n,)
        Absolute gain margins [-] (``Margins.gain_margin``).
    stable : array_like of bool, shape (n,)
        Closed-loop stability of each gain set.
    integrator_tol : float
        A real plant pole in (1, 1 + integrator_tol] is named as an identified integrator in the
        note (it still makes the open loop unstable) [-]; as
        :func:`ehatools.validation.model_facts`.

    Returns
    -------
    tuple of str
        ``""`` where GM >= 1, GM is inf or the loop is not stable; otherwise the reason.
    """
    _, _, den, _ = discrete_siso(plant, "gain_margin_notes")
    poles = np.roots(den) if den.size > 1 else np.zeros(0)
    out = poles[np.abs(poles) > 1 + 1e-9]
    gm = np.atleast_1d(np.asarray(gain_margin, float))
    ok = np.atleast_1d(np.asarray(stable, bool))
    if gm.shape != ok.shape:
        raise ValueError(f"gain_margin_notes: {gm.size} gain margins against {ok.size} stability flags")
    if out.size:
        where = ", ".join(f"{p.real:.4g}" if abs(p.imag) < 1e-9 else f"{p:.4g}" for p in out)
        ident = all(abs(p.imag) < 1e-9 and 1 < p.real <= 1 + integrator_tol for p in out)
        why = (f"unstable open loop (plant pole{'s' if out.size > 1 else ''} at z = {where}"
               + (", an identified integrator just outside the unit circle" if ident else "") + ")")
    else:
        why = "conditionally stable (stable open loop)"
    notes = []
    for g, s in zip(gm, ok):
        if s and np.isfinite(g) and g < 1:
            notes.append(f"GM {g:.3g} < 1: {why}: stable only while the loop gain stays above {g:.3g} times its value")
        else:
            notes.append("")
    return tuple(notes)
