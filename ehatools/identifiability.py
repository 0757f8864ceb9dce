"""What a record determines: the covariance, the identifiability rule and its report, the profile
check of a linearised interval, and the residuals' whiteness.

Used by :func:`ehatools.calibrate`.  :func:`covariance`, :func:`noise_sigma`, :func:`directions`,
the profile (:func:`profile_points`, :func:`profile_check`) and :func:`whiteness` take plain
arrays, so they apply to any least-squares fit; :func:`screen` and :func:`parameter_report` word
the rule in the terms of the emulator's fields (:class:`~ehatools.params.EHAParams`).

**The covariance and the identifiability rule.**

    ``cov = s^2 (J^T J)^-1`` with ``s^2 = SSR / (N - p)`` (the residual variance; the
    Gauss-Newton covariance of ``nlgreyest``), ``ci95 = estimate +- 1.96 sqrt(cov_ii)``
    (:func:`covariance`).  Directions of ``J^T J`` with singular value below 1e-12 of the largest
    are not determined at all: the parameters in them get an infinite interval.  Each parameter
    is judged by its **own marginal interval**, which already accounts for its correlations with
    the others (:func:`screen` tests 1-3, :func:`parameter_report` the verdict):

    1. **interval**: its 95 % half-width is at most 5 % of its value (at most 0.02 V for
       ``valve_offset``, :data:`ABSOLUTE_TOLERANCE`);
    2. **sensitivity**: a change of it by that tolerance moves the simulated position by at
       least :data:`SENSITIVITY_LIMIT` % of the record's motion (``||dy|| / ||y - mean(y)||``),
       i.e. it can move the fit by that many points.  A record on which no free parameter
       does (a stiff loop: the position follows the reference whatever the rig) determines
       no twin, and says so (:attr:`Screen.insensitive`);
    3. **structure**: on a record that moves in one direction only (less than 5 % of its
       motion the other way, in moves over 10 samples above 3 sqrt(2) sigma of the record's
       noise, :func:`directions`, so that a slow creep counts), the load force (or the supply)
       and the flow gain enter as one product, ``K sqrt(P_s -+ load_force / A_p)``; both are
       flagged, whatever their intervals;
    4. **profile** (below): the parameter fixed at its estimate -+ 1.5 half-widths, the others
       re-fitted, the cost ``SSR / 2`` must rise on each side by at least ``chi2_{1,0.95} s^2 / 2``.
       A linearised interval can be wrong both ways; a flat profile leaves the interval open.

    Correlations ``|rho| >= 0.99`` (:data:`CORRELATION_LIMIT`) are reported; the advice to fix
    one goes to the more poorly determined parameter of the pair (the larger half-width per
    tolerance), never to one that the record determines.  The intervals are those of white
    output noise; model error (correlated residuals) makes them optimistic, so the residuals'
    whiteness is checked (below).

**The profile** (Raue et al., "Structural and practical identifiability analysis of partially
observed dynamical models by exploiting the profile likelihood", *Bioinformatics* 25 (2009)
1923-1929; the idea of lmfit's ``conf_interval``).

    For Gaussian residuals of variance ``s^2``, the profile of the cost ``V(theta) = SSR / 2``
    in a parameter ``theta_k`` (``theta_k`` fixed, the others re-fitted) gives the likelihood-ratio
    interval ``{theta_k : 2 (V_k(theta_k) - V_min) / s^2 <= chi2_{1, 0.95}}``, with the threshold
    :data:`CHI2_95` = 3.841.  The linearised (Gauss-Newton) covariance predicts the rise
    ``2 dV / s^2 = (delta / sd_k)^2``.  ``theta_k`` is fixed at two points beyond its linearised
    95 % interval, ``estimate -+ PROFILE_FACTOR * half-width`` (one each side, inside the bounds,
    :func:`profile_points`), the others are re-fitted, and :func:`profile_check` asks for a rise
    of at least the
    threshold on each side: then the likelihood-ratio interval is closed on that side within
    ``PROFILE_FACTOR`` times the linearised half-width.  A side that rises less is **flat** (the
    interval is open there, as far as the profile went); a re-fit below the minimum means the fit
    had not found the minimum.

**The whiteness check** (MATLAB's ``resid``).

    The biased autocorrelation ``R(k) = (1/N) sum e(t) e(t+k)`` of the output-error residuals,
    normalised by ``R(0)``, at lags 1..25 against the 99 % band ``+-2.58 / sqrt(N)``
    (:func:`ehatools.validation.xcorr_biased`).  White residuals leave a lag outside the band with
    probability 1 % each; more than :data:`WHITENESS_ALLOWED` of 25 outside (a chance of about
    0.2 % for white residuals) says the residuals carry dynamics that the model's structure does
    not have.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
import math

import numpy as np

from .params import EHAParams
from .validation import Z99, xcorr_biased

__all__ = ["CHI2_95", "PROFILE_FACTOR", "WHITENESS_ALLOWED", "ProfileSide", "Profile", "profile_points", "profile_check",
           "Whiteness", "whiteness", "RELATIVE_TOLERANCE", "ABSOLUTE_TOLERANCE", "CORRELATION_LIMIT",
           "SENSITIVITY_LIMIT", "Covariance", "covariance", "noise_sigma", "directions", "Screen", "screen",
           "ParameterReport", "parameter_report"]

#: The 95 % half-width a parameter may have to count as identifiable, as a share of its value [-].
RELATIVE_TOLERANCE = 0.05
#: Absolute half-widths instead, for fields whose value may be zero [field unit].
ABSOLUTE_TOLERANCE = {"valve_offset": 0.02}
#: |correlation| with another free parameter that the report names [-].
CORRELATION_LIMIT = 0.99
#: The least share of the record's motion [%] that a change of a parameter by its tolerance must move
#: the simulated position by, for the record to depend on it.
SENSITIVITY_LIMIT = 0.1

#: The 95 % quantile of chi-square with one degree of freedom (1.96^2): the likelihood-ratio threshold of a
#: one-parameter profile interval [-].
CHI2_95 = 3.841458820694124
#: Where the profile fixes a parameter: its estimate -+ this many linearised 95 % half-widths [-].
PROFILE_FACTOR = 1.5
#: Lags (of 1..max_lag) that may lie outside the 99 % band before the residuals count as coloured [-].
WHITENESS_ALLOWED = 2


@dataclass(frozen=True)
class ProfileSide:
    """One point of a profile.

    Attributes
    ----------
    value : float
        The fixed value of the parameter [parameter unit].
    rise : float
        ``2 (V_k(value) - V_min) / s^2`` after the re-fit of the others [-].
    predicted : float
        The linearised prediction ``((value - estimate) / sd)^2`` [-].
    at_bound : bool
        The point was moved onto a bound, nearer than ``PROFILE_FACTOR`` half-widths.
    """

    value: float
    rise: float
    predicted: float
    at_bound: bool


@dataclass(frozen=True)
class Profile:
    """The profile check of one parameter (:func:`profile_check`).

    Attributes
    ----------
    name : str
        The parameter.
    low, high : ProfileSide
        The points below and above the estimate.
    passed : bool
        Both sides rise by at least :data:`CHI2_95`.
    verdict : str
        One line: what the profile says, in numbers.
    """

    name: str
    low: ProfileSide
    high: ProfileSide
    passed: bool
    verdict: str


def profile_points(estimate, sd, bounds, factor=PROFILE_FACTOR):
    """The two points of a profile: ``estimate -+ factor * 1.96 * sd``, each moved onto its bound if beyond.

    Parameters
    ----------
    estimate, sd : float
        The estimate and its linearised standard error [parameter unit].
    bounds : (float, float)
        The parameter's bounds [parameter unit].
    factor : float
        Half-widths beyond the estimate [-]; above 1, so that the points lie outside the interval.

    Returns
    -------
    tuple of (float, bool)
        ``((low value, on its bound), (high value, on its bound))`` [parameter unit, -].

    Raises
    ------
    ValueError
        ``sd`` not finite and positive, ``factor`` not above 1, or bounds that do not hold the estimate.
    """
    if not (math.isfinite(sd) and sd > 0):
        raise ValueError(f"profile_points: the standard error must be finite and positive, got {sd!r}")
    if not (math.isfinite(factor) and factor > 1):
        raise ValueError(f"profile_points: factor must be above 1 (beyond the interval), got {factor!r}")
    lo_b, hi_b = (float(b) for b in bounds)
    if not lo_b <= estimate <= hi_b:
        raise ValueError(f"profile_points: the estimate {estimate!r} lies outside its bounds {bounds!r}")
    hw = 1.96 * sd
    low, high = estimate - factor * hw, estimate + factor * hw
    return (max(low, lo_b), low < lo_b), (min(high, hi_b), high > hi_b)


def profile_check(name, estimate, sd, points, rises, threshold=CHI2_95, unit=""):
    """The verdict of a profile: does the cost rise beyond the linearised interval as it should?

    Parameters
    ----------
    name : str
        The parameter's name, for the verdict.
    estimate, sd : float
        The estimate and its linearised standard error [parameter unit].
    points : tuple of (float, bool)
        :func:`profile_points`' two points [parameter unit, -].
    rises : (float, float)
        ``2 (V - V_min) / s^2`` at each point, the parameter fixed there and the others re-fitted [-].
    threshold : float
        The rise a side must reach [-] (default the chi-square 95 % point, :data:`CHI2_95`).
    unit : str
        The parameter's unit, for the verdict.

    Returns
    -------
    Profile
    """
    sides = [ProfileSide(float(v), float(r), float(((v - estimate) / sd) ** 2), bool(b))
             for (v, b), r in zip(points, rises)]
    low, high = sides
    passed = low.rise >= threshold and high.rise >= threshold
    u = f" {unit}" if unit else ""

    def side(s, word):
        where = f"{s.value:.4g}{u}" + (" (its bound)" if s.at_bound else "")
        return f"{word} at {where} the cost rises by {s.rise:.3g} (linearised {s.predicted:.3g})"

    text = f"{side(low, 'below')}, {side(high, 'above')}; a side needs {threshold:.2f} (chi2(1), 95 %)"
    if min(low.rise, high.rise) < -threshold:
        verdict = (f"the profile found a lower cost than the fit ({text}): the fit had not reached its "
                   f"minimum, and the interval is not confirmed")
        passed = False
    elif passed:
        verdict = f"profile confirms the interval: {text}"
    else:
        flat = [w for s, w in ((low, "below"), (high, "above")) if s.rise < threshold]
        verdict = (f"flat profile {' and '.join(flat)} the estimate: the cost hardly rises beyond the linearised "
                   f"interval, so the interval is open there ({text})")
    return Profile(name=name, low=low, high=high, passed=bool(passed), verdict=verdict)


@dataclass(frozen=True, eq=False)
class Whiteness:
    """The residuals' autocorrelation against MATLAB ``resid``'s 99 % band (:func:`whiteness`).

    Attributes
    ----------
    lags : numpy.ndarray
        0..max_lag [samples].
    auto : numpy.ndarray
        ``R_ee(k) / R_ee(0)`` [-].
    band : float
        ``2.58 / sqrt(N)`` [-].
    outside : int
        Lags of 1..max_lag outside the band [-].
    white : bool
        ``outside <= allowed``.
    n : int
        Residuals used [samples].
    range : (int, int)
        Their 1-based inclusive samples of the record.
    """

    lags: np.ndarray
    auto: np.ndarray
    band: float
    outside: int
    white: bool
    n: int
    range: tuple


def whiteness(residuals, max_lag=25, allowed=WHITENESS_ALLOWED, first=1):
    """Whiteness of residuals: biased autocorrelation at lags 0..max_lag against ``+-2.58/sqrt(N)``.

    Parameters
    ----------
    residuals : array_like
        The residuals [position unit].
    max_lag : int
        Largest lag [samples] (MATLAB ``resid``'s 25).
    allowed : int
        Lags outside the band that still count as white [-].
    first : int
        The 1-based sample of the record the residuals start at, for :attr:`Whiteness.range`.

    Returns
    -------
    Whiteness

    Raises
    ------
    ValueError
        A non-finite residual (the first is named), fewer than ``2 max_lag`` residuals, or residuals
        that are all zero.
    """
    e = np.asarray(residuals, dtype=float).ravel()
    bad = np.flatnonzero(~np.isfinite(e))
    if bad.size:
        raise ValueError(f"whiteness: residual {first + int(bad[0])} (1-based) is not finite ({e[bad[0]]})")
    max_lag = int(max_lag)
    if e.size < 2 * max_lag:
        raise ValueError(f"whiteness: {e.size} residuals are too few for lags up to {max_lag} "
                         f"(need at least {2 * max_lag})")
    lags = np.arange(max_lag + 1)
    R = xcorr_biased(e, e, lags)
    if R[0] == 0:
        raise ValueError("whiteness: the residuals are identically zero")
    auto = R / R[0]
    band = Z99 / math.sqrt(e.size)
    outside = int(np.sum(np.abs(auto[1:]) > band))
    return Whiteness(lags=lags, auto=auto, band=float(band), outside=outside, white=outside <= allowed,
                     n=int(e.size), range=(int(first), int(first + e.size - 1)))


# ------------------------------------------------------------- the covariance and the rule

@dataclass(frozen=True, eq=False)
class Covariance:
    """The parameters' covariance and correlations (:func:`covariance`).

    Attributes
    ----------
    covariance : numpy.ndarray, shape (p, p)
        ``s2 (J^T J)^-1``, infinite in the rows and columns of undetermined parameters
        [products of parameter units].
    correlation : numpy.ndarray, shape (p, p)
        The correlations, +-1 between parameters on one null direction [-].
    """

    covariance: np.ndarray
    correlation: np.ndarray


@dataclass(frozen=True)
class Screen:
    """The interval, sensitivity and structure tests of an emulator fit (:func:`screen`).

    Attributes
    ----------
    tolerance : dict
        ``{name: the 95 % half-width allowed}`` [field unit].
    interval : dict
        ``{name: bool}``: the 95 % half-width is finite and within the tolerance.
    sensitivity : dict
        ``{name: points}``: how far a change by the tolerance moves the simulated position
        [% of the record's motion].
    one_way : frozenset
        The parameters flagged by the one-way product (empty when the record moves both ways).
    directions : (float, float)
        The record's shares of motion up and down [-] (:func:`directions`).
    insensitive : bool
        No parameter reaches :data:`SENSITIVITY_LIMIT`: the record determines none.
    """

    tolerance: dict
    interval: dict
    sensitivity: dict
    one_way: frozenset
    directions: tuple
    insensitive: bool

    @property
    def for_profile(self) -> tuple:
        """The parameters that pass all three tests, in the fit's order: those the profile checks.

        Returns
        -------
        tuple of str
        """
        return tuple(k for k in self.tolerance if self.interval[k] and self.sensitivity[k] >= SENSITIVITY_LIMIT
                     and k not in self.one_way)


def screen(estimates, std, jacobian, motion, shares, typical=None):
    """Tests 1-3 of the identifiability rule (module docstring) on every free parameter of a fit.

    Parameters
    ----------
    estimates, std : dict
        ``{name: estimate}``, ``{name: standard error}``, in the fit's order [field unit].
    jacobian : numpy.ndarray, shape (N, p)
        ``d residual / d parameter`` in the order of ``estimates`` [position unit / field unit].
    motion : float
        ``||y - mean(y)||`` of the fitted samples [position unit].
    shares : (float, float)
        The record's shares of motion up and down (:func:`directions`) [-].
    typical : dict, optional
        ``{name: magnitude}`` [field unit] of the fields that may be zero: a sensitivity's change
        is at least 5 % of it.

    Returns
    -------
    Screen
    """
    typical = {} if typical is None else typical
    free = tuple(estimates)
    tol, linear, sens = {}, {}, {}
    for i, k in enumerate(free):
        tol[k] = ABSOLUTE_TOLERANCE.get(k, RELATIVE_TOLERANCE * abs(estimates[k]))
        linear[k] = bool(math.isfinite(std[k]) and 1.96 * std[k] <= tol[k])
        delta = ABSOLUTE_TOLERANCE.get(k, RELATIVE_TOLERANCE * max(abs(estimates[k]), typical.get(k, 0.0)))
        sens[k] = float(100 * np.linalg.norm(jacobian[:, i]) * delta / motion) if motion > 0 else 0.0
    insensitive = all(v < SENSITIVITY_LIMIT for v in sens.values())
    # a structural limit no interval shows: on moves in one direction only, the load force (or the supply) and
    # the flow gain enter as one product, K sqrt(P_s -+ load_force / A_p)
    up, down = shares
    load_side = [k for k in free if k in ("load_force", "supply_pressure")]
    flow_side = [k for k in free if k in ("rated_flow", "command_gain")]
    one_way = frozenset(load_side + flow_side) if (min(up, down) < 0.05 and load_side and flow_side) else frozenset()
    return Screen(tolerance=tol, interval=linear, sensitivity=sens, one_way=one_way, directions=(up, down),
                  insensitive=insensitive)


@dataclass(frozen=True)
class ParameterReport:
    """What a record determines of each free parameter (:func:`parameter_report`).

    Attributes
    ----------
    identifiable : dict
        ``{name: bool}`` by the rule of the module docstring.
    reasons : dict
        ``{name: str}``: why, in the record's terms.
    lines : tuple of str
        One report line per parameter, then a line if the fit did not converge.
    """

    identifiable: dict
    reasons: dict
    lines: tuple


def covariance(J, s2, rcond=1e-6):
    """The Gauss-Newton covariance ``s2 (J^T J)^-1`` and the correlations, from the SVD of J.

    The SVD is of J with its columns normalised.  Its singular values below ``rcond`` times the
    largest (1e-12 of ``J^T J``'s) are null directions: the parameters that load on one get an
    infinite variance (row and column of the covariance), and correlation +-1 with the others on it.

    Parameters
    ----------
    J : numpy.ndarray, shape (N, p)
        The residuals' Jacobian [residual unit / parameter unit].
    s2 : float
        The residual variance [residual unit²].
    rcond : float
        Relative singular value below which a direction is null [-].

    Returns
    -------
    Covariance
    """
    d = np.sqrt(np.sum(J * J, axis=0))
    d[d == 0] = 1.0
    _, sv, Vt = np.linalg.svd(J / d[None, :], full_matrices=False)
    keep = sv > rcond * sv[0]
    inv = (Vt[keep].T / sv[keep] ** 2) @ Vt[keep]
    var = np.diag(inv).copy()
    var[var <= 0] = 1.0
    corr = inv / np.sqrt(np.outer(var, var))
    cov = s2 * inv / np.outer(d, d)
    for v in Vt[~keep]:
        on = np.nonzero(np.abs(v) > 1e-3)[0]
        cov[on, :] = np.inf
        cov[:, on] = np.inf
        for i in on:
            for j in on:
                if i != j:
                    corr[i, j] = np.sign(v[i] * v[j])
    return Covariance(covariance=cov, correlation=np.clip(corr, -1.0, 1.0))


def noise_sigma(y):
    """The noise of a sampled position, from its second differences: ``1.4826 MAD(d2y) / sqrt(6)``.

    White noise of variance ``sigma^2`` gives second differences of variance ``6 sigma^2``; a motion
    that is smooth at the sampling rate adds little to them, and the median absolute deviation
    ignores its few fast samples.  A quantised record whose second differences are mostly zero
    (MAD 0) takes the mean absolute deviation instead, ``1.2533 mean|d2y - median| / sqrt(6)``.

    Parameters
    ----------
    y : array_like
        The positions [position unit].

    Returns
    -------
    float
        sigma [position unit]; 0 for fewer than 3 samples.
    """
    y = np.asarray(y, dtype=float)
    if y.size < 3:
        return 0.0
    d2 = np.diff(y, 2)
    dev = np.abs(d2 - np.median(d2))
    mad = float(np.median(dev))
    if mad > 0:
        return 1.4826 * mad / math.sqrt(6.0)
    # a quantised record that mostly repeats its reading: the mean absolute deviation instead
    return float(1.2533 * np.mean(dev) / math.sqrt(6.0))


def directions(segments, stride=10):
    """Share of the motion in each direction over a record's segments.

    The motion is the sum of the moves over ``stride`` samples that exceed 3 sqrt(2) sigma of the
    segment's noise (:func:`noise_sigma`), so that a slow creep counts as well as a fast step.

    Parameters
    ----------
    segments : sequence of array_like
        The positions of each segment, e.g. each experiment's estimation range [position unit].
    stride : int
        Samples per move [samples]; 1 for a segment of at most ``4 stride`` samples.

    Returns
    -------
    (float, float)
        The shares up (increasing position) and down [-], summing to 1; (0, 0) for a record that
        does not move beyond its noise.
    """
    up = down = 0.0
    for seg in segments:
        y = np.asarray(seg, dtype=float)
        m = stride if y.size > 4 * stride else 1
        dy = y[m::m] - y[:-m:m]
        dy = dy[np.abs(dy) > 3 * math.sqrt(2) * noise_sigma(y)]
        up += float(dy[dy > 0].sum())
        down += float(-dy[dy < 0].sum())
    tot = up + down
    return (up / tot, down / tot) if tot > 0 else (0.0, 0.0)


_PAIRS = {frozenset(("rated_flow", "command_gain")): "enter only as their product (the valve's flow per command "
                                                     "unit); fix one",
          frozenset(("valve_offset", "command_gain")): "enter as the valve's null in command units "
                                                       "(valve_offset / command_gain) once the flow gain is free; "
                                                       "fix one"}


def parameter_report(screened, profiles, estimates, std, correlation, jacobian, s2, params, Ts, bounds,
                     unit="position unit", converged=True, message="", typical=None):
    """The verdict on every free parameter of an emulator fit, in the record's terms.

    A parameter is identifiable when it passes the interval, the sensitivity and the structure
    (:func:`screen`) and, where it was profiled, its profile (:func:`profile_check`).  Each line
    gives the estimate, its 95 % half-width and why: the profile's verdict, the one-way product,
    the insensitive record, the correlated partner (the advice to fix one goes to the more poorly
    determined of the two, never to one the record determines), or the parameter's small effect
    (for ``mass`` and ``bulk_modulus`` against the hydraulic mode and the Nyquist frequency).

    Parameters
    ----------
    screened : Screen
        The first three tests (:func:`screen`).
    profiles : dict
        ``{name: Profile}`` of the profiled parameters (may be empty).
    estimates, std : dict
        ``{name: estimate}``, ``{name: standard error}`` of the free parameters, in the fit's
        order [field unit].
    correlation : pandas.DataFrame
        Their correlations, indexed by name [-].
    jacobian : numpy.ndarray, shape (N, p)
        ``d residual / d parameter`` in the order of ``estimates`` [position unit / field unit].
    s2 : float
        Residual variance [position unit²].
    params : ehatools.params.EHAParams
        The fitted parameters (for the hydraulic frequency).
    Ts : float
        The record's sample interval [s].
    bounds : dict
        ``{name: (low, high)}`` of the fit [field unit].
    unit : str
        The record's position unit, for the text.
    converged : bool
        Whether the fit met a tolerance; a line says so when it did not.
    message : str
        The fit's reason for stopping.
    typical : dict, optional
        ``{name: magnitude}`` [field unit] of the fields that may be zero, the least size of a
        5 % change in the effect a weak parameter's line reports.

    Returns
    -------
    ParameterReport
    """
    units = {f.name: f.metadata["unit"] for f in fields(EHAParams)}
    typical = {} if typical is None else typical
    free = tuple(estimates)
    est, sd, corr = estimates, std, correlation
    tol, linear, sens, one_way = screened.tolerance, screened.interval, screened.sensitivity, screened.one_way
    ident = {k: bool(linear[k] and sens[k] >= SENSITIVITY_LIMIT and k not in one_way
                     and (k not in profiles or profiles[k].passed)) for k in free}
    sigma = math.sqrt(s2)
    nyq = 0.5 / Ts
    f_h = params.hydraulic_frequency / (2 * math.pi)
    up, down = screened.directions
    way = "up (increasing position)" if up > down else "down (decreasing position)"
    # how poorly each is determined: its half-width per tolerance (infinite where not determined)
    poor = {k: (1.96 * sd[k] / tol[k] if tol[k] > 0 else math.inf) if math.isfinite(sd[k]) else math.inf
            for k in free}
    reasons, lines = {}, []
    for i, k in enumerate(free):
        v, hw = est[k], 1.96 * sd[k]
        if k in ABSOLUTE_TOLERANCE:
            width = f"{v:.4g} {units[k]} +- {hw:.3g} {units[k]}" if math.isfinite(hw) else f"{v:.4g} {units[k]}, not determined"
        else:
            width = (f"{v:.4g} {units[k]} +- {100 * hw / abs(v):.3g} %" if math.isfinite(hw) and v != 0
                     else f"{v:.4g} {units[k]}, not determined")
        partners = [j for j in free if j != k and abs(corr.loc[k, j]) >= CORRELATION_LIMIT]
        lo, hi = bounds[k]
        at_bound = bool(np.isclose(v, lo, rtol=1e-6, atol=1e-12) or np.isclose(v, hi, rtol=1e-6, atol=1e-12))
        moved = f"a change by its tolerance moves the simulated position by {sens[k]:.2g} % of the record's motion"
        if ident[k]:
            why = "identifiable"
            if k in profiles:
                why += f" ({profiles[k].verdict})"
            else:
                why += " (by its linearised interval; the profile was not run)"
            if partners:
                j = partners[0]
                why += (f"; correlated {corr.loc[k, j]:+.3f} with {j}, which its own interval already accounts "
                        f"for" + (f" (fix {j}, not {k}, to narrow the pair)" if not ident[j] else ""))
        elif k in one_way:
            others = ", ".join(j for j in sorted(one_way) if j != k)
            why = (f"{k} and {others} (this record moves {way} only, {100 * max(up, down):.0f} % of its motion): "
                   f"on moves in one direction the load force and the flow gain enter as one product, "
                   f"K sqrt(P_s -+ load_force/A_p), whatever their intervals say; a record with moves in both "
                   f"directions separates them")
        elif linear[k] and sens[k] < SENSITIVITY_LIMIT:
            why = (f"the record hardly depends on it: {moved}, below the {SENSITIVITY_LIMIT:g} % that counts "
                   f"(a fit that cannot move says nothing about the parameter)")
        elif linear[k] and k in profiles:
            why = f"not identifiable: {profiles[k].verdict}"
        elif partners:
            j = partners[0]
            pair = frozenset((k, j))
            rho = corr.loc[k, j]
            if pair in _PAIRS and not math.isfinite(poor[k]) and not math.isfinite(poor[j]):
                why = f"{k} and {j} {_PAIRS[pair]}"
            elif ident[j] or poor[k] >= poor[j]:
                why = (f"correlated {rho:+.3f} with {j}" + (", which the record determines" if ident[j] else "")
                       + f": the record determines mainly a combination of the two; fix {k} (at a value known "
                         f"from elsewhere), or add a record that excites them differently")
            else:
                why = (f"correlated {rho:+.3f} with {j}, which is the more poorly determined of the two: fix {j}, "
                       f"or add a record that excites them differently")
        else:
            effect = float(np.sqrt(np.mean((jacobian[:, i] * RELATIVE_TOLERANCE * max(abs(v), typical.get(k, 0.0)))
                                           ** 2)))
            eff = f"a 5 % change moves the simulated position by {effect:.2g} {unit} RMS, against the residual {sigma:.2g} {unit}"
            if k in ("mass", "bulk_modulus"):
                why = (f"its effect on the sampled position is small ({eff}), because the hydraulic mode "
                       f"({f_h:.0f} Hz) lies above the record's Nyquist frequency ({nyq:.0f} Hz)"
                       if f_h > nyq else f"weakly determined ({eff})")
            elif k == "valve_tau":
                fv = 1 / (2 * math.pi * v)
                why = (f"weakly determined ({eff}); the valve's corner ({fv:.0f} Hz) "
                       + ("lies above" if fv > nyq else "lies below") + f" the Nyquist frequency ({nyq:.0f} Hz)")
            else:
                why = f"weakly determined ({eff})"
        if at_bound:
            why += "; at its bound (the interval assumes an interior optimum)"
        reasons[k] = why
        lines.append(f"{k}: {width} from this record. {why if why.split()[0] in free else why[0].upper() + why[1:]}.")
    if not converged:
        lines.append(f"The fit did not converge ({message}); the intervals are those of the last iterate.")
    return ParameterReport(identifiable=ident, reasons=reasons, lines=tuple(lines))
