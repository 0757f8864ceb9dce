"""Classical PID baselines for an identified discrete plant, and the constrained optimum of a box.

Every baseline is computed from the plant by a documented rule:

* ``simc``: Skogestad's SIMC rules (Skogestad 2003) for an integrating plant with delay or a
  self-regulating first-order-plus-delay approximation, as :func:`ehatools.design.propose_space`
  computes them (its ``centre``; default tau_c = theta).  An open-loop-unstable plant has no SIMC
  rule: the row is the recorded controller's gains where ``controller`` is given, else left out.
* ``phase_margin``: a design in the spirit of MATLAB ``pidtune``'s default target (phase
  margin 60 deg).  The rule here (ours, not MathWorks' algorithm, which is not published): for
  a crossover wc the two real equations ``C(e^{j wc Ts}) P(e^{j wc Ts}) = -e^{j PM}`` are solved
  exactly for the discrete loop, either as a PID with the integral zero one decade below the
  crossover (``Ki = Kp wc/10``; unknowns Kp, Kd) or as a PI (Kd = 0; unknowns Kp, Ki); wc is
  the LARGEST crossover on a log grid up to ``0.5 pi/Ts`` for which one of the two has all gains
  >= 0, a stable loop, that crossover as the margins report it, and a gain margin >= 2
  (6 dB); the PID is preferred at equal wc.
* ``ziegler_nichols``: the closed-loop (ultimate-gain) rules of Ziegler & Nichols (1942), from
  the model's ultimate gain Ku (gain margin of P alone) and period Tu = 2 pi/w_pc:
  ``Kp = 0.6 Ku, Ti = Tu/2, Td = Tu/8`` (Åström & Hägglund 2006, Table 6.1).
* ``table2``: the paper's Table 2 gains (``paper.TABLE2``, labelled as the paper's; converted
  by ``per_unit`` to the record's position unit).
* ``steps_1_7``: the paper's method (:func:`ehatools.tuning.tune`) on Table 1, or on the spaces
  given (a :class:`ehatools.plan.DesignPlan`'s, proposed from the plant).
* ``constrained_optimum``: the brute-force optimum of a cost subject to upper bounds over a
  box, in one batch, with an optional local polish (:func:`constrained_optimum`).

A rule that does not apply to the plant (no phase crossover for Ziegler-Nichols, no admissible
crossover for the phase-margin design, an unstable plant for SIMC) is left out of the table with
a ``UserWarning`` that says why.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np

from . import paper as _paper
from ._checks import box_bounds
from .criteria import check_constraints, criteria_units
from .margins import loop_margins
from .design import propose_space
from .evaluate import TuningResult, evaluate_criteria, tuning_result
from .peers import polish_cobyqa
from .progress import progress_bar

__all__ = ["phase_margin_design", "PhaseMarginDesign", "ziegler_nichols", "ZieglerNichols", "constrained_optimum",
           "classical_baselines", "WIDE_BOX"]

#: The wide box of notebook 06: Kp 0.1-6 V/cm, Ki 0-1 V/(cm s), Kd 0-0.3 V s/cm.
WIDE_BOX = np.array([[0.1, 6.0], [0.0, 1.0], [0.0, 0.3]])


@dataclasses.dataclass(frozen=True)
class PhaseMarginDesign:
    """The PID of :func:`phase_margin_design`.

    Attributes
    ----------
    gains : numpy.ndarray, shape (3,)
        Kp [V/cm], Ki [V/(cm s)], Kd [V s/cm].
    crossover : float
        The gain crossover wc [rad/s].
    """

    gains: np.ndarray
    crossover: float


@dataclasses.dataclass(frozen=True)
class ZieglerNichols:
    """The PID of :func:`ziegler_nichols` and the ultimate point it comes from.

    Attributes
    ----------
    gains : numpy.ndarray, shape (3,)
        Kp [V/cm], Ki [V/(cm s)], Kd [V s/cm].
    ultimate_gain : float
        Ku, the gain margin of P alone [V/cm].
    ultimate_period : float
        Tu = 2 pi / w_pc [s].
    """

    gains: np.ndarray
    ultimate_gain: float
    ultimate_period: float


def phase_margin_design(plant, pm=60.0, integral_ratio=10.0, min_gain_margin=2.0, n_grid=400):
    """PID with phase margin ``pm`` at the largest admissible crossover (module docstring).

    Parameters
    ----------
    plant : control.TransferFunction or object with ``to_tf()``
        Discrete plant, [V] -> [cm].
    pm : float
        Target phase margin [deg].
    integral_ratio : float
        ``wc / (Ki/Kp)``: the integral zero this factor below the crossover [-].
    min_gain_margin : float
        Least gain margin accepted (absolute).
    n_grid : int
        Crossover candidates, log-spaced from ``1e-3 pi/Ts`` to ``0.5 pi/Ts``.

    Returns
    -------
    PhaseMarginDesign
        The gains, Kp [V/cm], Ki [V/(cm s)], Kd [V s/cm], and the crossover [rad/s].

    Raises
    ------
    ValueError
        If no crossover on the grid satisfies the rule.
    """
    from .loopalgebra import loop_polynomials

    lp = loop_polynomials(plant, [[1.0, 0.0, 0.0]])
    Ts = lp.Ts
    wc = np.pi / Ts * np.logspace(-3, np.log10(0.5), n_grid)
    z = np.exp(1j * wc * Ts)
    P = np.polyval(lp.plant_num, z) / np.polyval(lp.plant_den, z)
    target = -np.exp(1j * np.deg2rad(pm)) / P                    # the C(z) needed
    # C = Kp (1 + (wc/r) Ts/(z-1)) + Kd (z-1)/(Ts z): linear in (Kp, Kd)
    def solve2(a, b):
        """Real (x, y) with x a + y b = target (two real equations)."""
        det = a.real * b.imag - a.imag * b.real
        with np.errstate(divide="ignore", invalid="ignore"):
            return ((target.real * b.imag - target.imag * b.real) / det,
                    (a.real * target.imag - a.imag * target.real) / det)

    # PID with Ki = Kp wc/r:  C = Kp (1 + (wc/r) Ts/(z-1)) + Kd (z-1)/(Ts z)
    kp, kd = solve2(1 + (wc / integral_ratio) * Ts / (z - 1), (z - 1) / (Ts * z))
    pid = np.c_[kp, kp * wc / integral_ratio, kd]
    # PI (Kd = 0):  C = Kp + Ki Ts/(z-1)
    kp2, ki2 = solve2(np.ones_like(z), Ts / (z - 1))
    pi = np.c_[kp2, ki2, np.zeros_like(kp2)]
    g = np.vstack([pid, pi])
    w2 = np.r_[wc, wc]
    ok = np.isfinite(g).all(axis=1) & (g >= 0).all(axis=1)
    if ok.any():
        m = loop_margins(plant, g[ok])
        good = m.stable & (m.gain_margin >= min_gain_margin) & np.isclose(m.w_gc, w2[ok], rtol=1e-3) \
            & np.isclose(m.phase_margin, pm, atol=1e-3)
        if good.any():
            cand = np.flatnonzero(ok)[good]
            i = cand[np.argmax(w2[cand] * (1 + 1e-9 * (cand < n_grid)))]   # largest wc, PID first
            return PhaseMarginDesign(g[i].copy(), float(w2[i]))
    raise ValueError(f"phase_margin_design: no crossover up to 0.5 pi/Ts gives PM = {pm} deg with "
                     f"non-negative gains, a stable loop and GM >= {min_gain_margin}")


def ziegler_nichols(plant):
    """Ziegler-Nichols ultimate-gain PID from the model.

    Parameters
    ----------
    plant : control.TransferFunction or object with ``to_tf()``
        Discrete plant, [V] -> [cm].

    Returns
    -------
    ZieglerNichols
        The gains, Kp [V/cm], Ki [V/(cm s)], Kd [V s/cm]; the ultimate gain [V/cm] and period [s].

    Raises
    ------
    ValueError
        If P alone has no phase crossover (no finite ultimate gain).
    """
    m = loop_margins(plant, [[1.0, 0.0, 0.0]])
    Ku, wu = float(m.gain_margin[0]), float(m.w_pc[0])
    if not np.isfinite(Ku) or not np.isfinite(wu) or wu <= 0:
        raise ValueError("ziegler_nichols: the plant has no phase crossover, so no ultimate gain")
    Tu = 2 * np.pi / wu
    kp = 0.6 * Ku
    return ZieglerNichols(np.array([kp, kp / (Tu / 2), kp * Tu / 8]), Ku, Tu)


def _box_grid(box, shape):
    axes = [np.linspace(lo, hi, k) for (lo, hi), k in zip(box, shape)]
    K = np.meshgrid(*axes, indexing="ij")
    return np.stack([k.ravel() for k in K], axis=1)


def constrained_optimum(plant, box=WIDE_BOX, cost="step_ise", constraints=None, shape=(36, 11, 31), polish=True,
                        which=None, progress=None, **settings) -> TuningResult:
    """Brute-force (one batch) optimum of a criterion subject to upper bounds, plus a local polish.

    Parameters
    ----------
    plant : control.TransferFunction or object with ``to_tf()``
        Discrete plant, [V] -> [cm].
    box : array_like, shape (3, 2)
        (low, high) of Kp [V/cm], Ki [V/(cm s)], Kd [V s/cm].
    cost : str
        Criterion to minimise (:data:`ehatools.criteria.CRITERIA`).
    constraints : dict, optional
        Upper bounds ``{criterion: bound}``.
    shape : (int, int, int)
        Grid points per axis (default 36 x 11 x 31 = 12 276 gain sets, edges included).
    polish : bool
        Refine the best feasible grid point with scipy's COBYQA (bounds and the constraints
        explicit, each evaluation an exact criterion); kept only if feasible and better.
    which : iterable of str, optional
        Further criteria to compute on the batch (e.g. for Pareto plots); default all.
    progress : bool or None
        A progress bar over the grid and the polish's evaluations
        (:func:`ehatools.progress.progress_bar`; None: in a notebook or terminal, silent in tests).
    **settings
        Passed to :func:`ehatools.evaluate.evaluate_criteria`.

    Returns
    -------
    TuningResult
        ``history``: the grid (round 1, kind "grid") then the polish's evaluations (round 2,
        kind "polish").  ``info``: ``batch`` (the :class:`ehatools.criteria.Criteria` of the whole
        grid, e.g. for Pareto plots), ``grid_gains`` and ``grid_cost`` (the brute-force optimum
        before the polish) and ``grid_feasible_fraction`` (the grid's share meeting every bound).

    Raises
    ------
    ValueError
        Bad box, unknown names, NaN bounds.
    """
    cons = check_constraints(constraints)
    box = box_bounds(box, "box", d=3)
    names = list(dict.fromkeys([cost, *cons, *(which if which is not None else [])])) if which is not None else None
    G = _box_grid(box, shape)
    max_polish = 300
    bar = progress_bar(G.shape[0] + (max_polish if polish else 0), "constrained optimum", progress, unit="gain set")
    c = evaluate_criteria(plant, G, which=names, **settings)
    bar.update(G.shape[0])
    feas = c.feasible(cons)
    J = np.where(c.stable, c[cost], np.inf)
    V = np.column_stack([c[k] for k in cons]) if cons else np.empty((G.shape[0], 0))
    parts = [dict(gains=G, cost=J, values=V, round=np.ones(G.shape[0], int), kind=["grid"] * G.shape[0])]
    if polish and feas.any():
        g0 = G[int(np.argmin(np.where(feas, J, np.inf)))]
        lo, width = box[:, 0], np.where(box[:, 1] > box[:, 0], box[:, 1] - box[:, 0], 1.0)
        keys = [cost, *cons]

        def f(x):
            g = lo + width * np.clip(x, 0, 1)
            cc = evaluate_criteria(plant, g[None, :], which=keys, **settings)
            bar.update(1)
            return float(cc[cost][0]) if cc.stable[0] else np.inf, [float(cc[k][0]) for k in cons]

        cache = polish_cobyqa(f, (g0 - lo) / width, list(cons.values()), options={"maxfev": max_polish})
        n = len(cache)
        Gp = lo + width * np.clip(np.array(list(cache), float).reshape(n, 3), 0, 1)
        Jp = np.array([j for j, _ in cache.values()], float)
        Vp = np.array([v for _, v in cache.values()], float).reshape(n, len(cons))
        parts.append(dict(gains=Gp, cost=Jp, values=Vp, round=np.full(n, 2), kind=["polish"] * n))
    bar.close()
    col = {k: np.concatenate([part[k] for part in parts]) for k in ("gains", "cost", "values", "round")}
    res = tuning_result(col["gains"], col["cost"], col["values"], cons, col["round"],
                        sum((part["kind"] for part in parts), []),
                        "brute force + polish" if len(parts) > 1 else "brute force", cost,
                        criteria_units(plant, cost, cons))
    grid_best = int(res.details["best_row"].iloc[G.shape[0] - 1]) if feas.any() else res.row
    info = {"batch": c, "grid_gains": G[grid_best].copy(), "grid_cost": float(J[grid_best]),
            "grid_feasible_fraction": float(feas.mean())}
    return dataclasses.replace(res, info=info)


def classical_baselines(plant, constraints=None, box=WIDE_BOX, cost="step_ise", optimum=None, tune_kw=None,
                        simc_tau_c=None, spaces=None, per_unit=1.0, controller=None, **settings):
    """Every baseline's gains for a plant (module docstring), in a fixed order.

    Parameters
    ----------
    plant : control.TransferFunction or object with ``to_tf()``
        Discrete plant, [V] -> [cm] (or the record's units).
    constraints : dict, optional
        Bounds of the constrained optimum (default overshoot <= 5 %, Ms <= 1.6).
    box : array_like, shape (3, 2)
        Box of the constrained optimum (default :data:`WIDE_BOX`).
    cost : str
        Cost of the constrained optimum.
    optimum : TuningResult, optional
        A constrained optimum already computed (skips the brute force).
    tune_kw : dict, optional
        Options of :func:`ehatools.tuning.tune` for the Steps 1-7 row.
    simc_tau_c : float, optional
        SIMC closed-loop time constant [s]; default the tight choice tau_c = theta.
    spaces : (DesignSpace, DesignSpace), optional
        D and D' of Steps 1-7; default Table 1's.  The row is "Steps 1-7 (Table 1)" for Table 1's
        spaces, "Steps 1-7 (proposed)" for any other.
    per_unit : float
        cm per position unit: the factor on the paper's per-cm Table 2 gains [cm/unit].
    controller : array_like of 3 floats, optional
        Gains known to stabilise the plant (the recorded controller's): the SIMC row of an
        open-loop-unstable plant (:func:`ehatools.design.propose_space`); ignored for the others.
    **settings
        Passed to :func:`ehatools.evaluate.evaluate_criteria` (``duration`` [s] ...).

    Returns
    -------
    dict
        Name -> numpy.ndarray (3,) of Kp [V/cm], Ki [V/(cm s)], Kd [V s/cm] (the record's units).
    """
    from .tuning import tune

    cons = {"overshoot": 5.0, "Ms": 1.6} if constraints is None else constraints
    rules = {"SIMC": lambda: np.array(propose_space(plant, tau_c=simc_tau_c, controller=controller).centre, float),
             "PM 60 deg": lambda: phase_margin_design(plant).gains,
             "Ziegler-Nichols": lambda: ziegler_nichols(plant).gains}
    out = {}
    for name, rule in rules.items():
        try:
            out[name] = rule()
        except ValueError as exc:
            warnings.warn(f"baselines: {name} left out: {exc}", UserWarning, stacklevel=2)
    out["Table 2 step (paper)"] = np.array(_paper.TABLE2["step"], float) * per_unit
    out["Table 2 sine (paper)"] = np.array(_paper.TABLE2["sine"], float) * per_unit
    D, DL = (_paper.D, _paper.D_LARGE) if spaces is None else spaces
    table1 = D is _paper.D and DL is _paper.D_LARGE
    out["Steps 1-7 (Table 1)" if table1 else "Steps 1-7 (proposed)"] = tune(
        plant, space=D, large_space=DL, **(tune_kw or {})).gains
    opt = optimum if optimum is not None else constrained_optimum(plant, box, cost, cons, **settings)
    out["constrained optimum"] = opt.gains
    return out
