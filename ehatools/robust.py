"""Robust PID objectives and constraints over emulator scenarios.

A gain set is judged on n_s scenarios (:mod:`ehatools.uncertainty`) at once,
through :func:`ehatools.scenarios.run_scenarios` (time-domain criteria on the nonlinear
emulator) and, for ``"Ms"``, through :func:`ehatools.margins.loop_margins` on each scenario's linear model
(:func:`ehatools.linear.linearise`).

Cost over scenarios (per gain set, on the (n_s,) column of a criterion X):

* ``"mean"``:  (1/n_s) sum_i X_i;
* ``"worst"``: max_i X_i;
* ``"cvar"``:  CVaR_alpha = VaR + E[(X - VaR)+] / (1 - alpha) with VaR the
  alpha-quantile of the empirical distribution (Rockafellar & Uryasev, J. Risk 2,
  2000): the mean of the worst (1 - alpha) fraction of the scenarios (fractional
  weight at the boundary); ``alpha = 0`` gives the mean, alpha -> 1 the worst case.

A constraint ``X <= bound`` holds in every scenario (``probability=None``: its
level is max_i X_i) or with a stated probability p (its level is the empirical
p-quantile, ``numpy.quantile(..., method="inverted_cdf")``: level <= bound exactly
when at least a fraction p of the scenarios satisfy the bound).

The same numbers go to a brute-force sweep (:func:`robust_sweep`, criteria over a grid of gain
sets and scenarios: level (e) of docs/guide/simulation.md) and to any tuner, through an
:class:`ehatools.evaluate.Evaluator` (:func:`robust_evaluator`; :func:`emulator_evaluator` for step
tests on one emulator, the one-scenario case with a noise draw per experiment: it lives here
and not beside :func:`ehatools.evaluate.evaluator` because it shares this module's per-scenario
criteria, and evaluate.py sits below this module, which imports its Evaluator).  Unstable or
failed runs count as ``inf`` (never NaN).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._checks import constraint_bounds, gains_array, integer, is_finite_real
from .evaluate import Evaluator
from .params import EHAParams
from .linear import linearise
from .margins import loop_margins
from .scenarios import run_scenarios
from .criteria import Criteria, criteria_units

__all__ = ["AGGREGATES", "SCENARIO_CRITERIA", "aggregate", "constraint_level", "robust_evaluator",
           "emulator_evaluator", "robust_sweep", "RobustSweep"]

AGGREGATES = ("mean", "worst", "cvar")
#: The criteria per (scenario, gain set), by their :data:`ehatools.criteria.CRITERIA` names (same
#: units): step-response criteria on the emulator, ``"Ms"`` on each scenario's linear model.
SCENARIO_CRITERIA = ("step_ise", "step_iae", "step_itae", "overshoot", "rise_time", "settling_time", "peak_u", "Ms")
#: run_scenarios arguments a robust objective fixes itself
_FIXED = ("gains", "scenarios", "reference", "executor", "chunk_size", "traces")


def _check_names(names, where):
    bad = [n for n in names if n not in SCENARIO_CRITERIA]
    if bad:
        hint = f" (did you mean {'step_' + bad[0]!r}?)" if "step_" + str(bad[0]) in SCENARIO_CRITERIA else ""
        raise ValueError(f"{where}: unknown criterion {bad[0]!r}{hint}; choose from {SCENARIO_CRITERIA}")


def _check_run_kw(run_kw, where):
    import inspect

    allowed = set(inspect.signature(run_scenarios).parameters) - set(_FIXED)
    bad = sorted(set(run_kw) - allowed - {"reference"})
    if bad:
        raise ValueError(f"{where}: unknown setting {bad[0]!r}; known: {sorted(allowed)}")
    if "reference" in run_kw and not (isinstance(run_kw["reference"], str) and run_kw["reference"] == "step"):
        raise ValueError(f"{where} uses the step reference (overshoot and the step ISE), got reference="
                         f"{run_kw['reference']!r}")


def _linear_plants(scenarios, run_kw):
    """Each scenario's linear model (for ``Ms``) at the runs' Ts and in their position unit."""
    return [linearise(s, Ts=run_kw.get("Ts", 0.05), position_unit=run_kw.get("position_unit", "cm"))
            for s in scenarios]


def _run_units(cost, constraints, run_kw):
    """An Evaluator's units for runs with these settings (:func:`ehatools.criteria.criteria_units`)."""
    return criteria_units(None, cost, constraints, run_kw.get("position_unit"), run_kw.get("command_unit"))


def _check_scenarios(scenarios, where):
    scen = tuple(scenarios)
    if not scen:
        raise ValueError(f"{where}: scenarios is empty; give at least one EHAParams")
    return scen


def _values(values, name="values"):
    v = np.asarray(values, dtype=float)
    if v.ndim == 1:
        v = v[:, None]
    if v.ndim != 2 or v.shape[0] < 1:
        raise ValueError(f"{name} must be (n_scenarios, n_gains), got shape {np.shape(values)}")
    if np.isnan(v).any():
        i, j = np.argwhere(np.isnan(v))[0]
        raise ValueError(f"{name}: NaN at scenario {i}, gain set {j} (failed runs must be inf, not NaN)")
    return v


def aggregate(values, kind="mean", alpha=0.9):
    """Cost over scenarios per gain set: mean, worst case or CVaR_alpha.

    Parameters
    ----------
    values : array_like, shape (n_s, m)
        A criterion per scenario (rows) and gain set (columns) [its unit]; inf allowed.
    kind : {"mean", "worst", "cvar"}
        The aggregate (module docstring).
    alpha : float
        CVaR level in [0, 1) [-] (``kind="cvar"`` only).

    Returns
    -------
    numpy.ndarray, shape (m,)
        The aggregate [unit of the criterion].
    """
    v = _values(values)
    if kind == "mean":
        with np.errstate(invalid="ignore"):
            return v.mean(axis=0)
    if kind == "worst":
        return v.max(axis=0)
    if kind != "cvar":
        raise ValueError(f"kind must be one of {AGGREGATES}, got {kind!r}")
    if not (isinstance(alpha, (int, float)) and 0 <= alpha < 1):
        raise ValueError(f"alpha must be a number in [0, 1), got {alpha!r}")
    var = np.quantile(v, alpha, axis=0, method="inverted_cdf")
    with np.errstate(invalid="ignore"):
        excess = np.where(v > var, v - var, 0.0).mean(axis=0)
        out = var + excess / (1 - alpha)
    return np.where(np.isinf(var), var, out)


def constraint_level(values, probability=None):
    """Level of a constraint ``X <= bound`` over scenarios: worst case or a quantile.

    Parameters
    ----------
    values : array_like, shape (n_s, m)
        The constrained criterion per scenario and gain set [its unit]; inf allowed.
    probability : float, optional
        None: the constraint must hold in every scenario (level = max).  Else the
        probability p in (0, 1] with which it must hold (level = empirical p-quantile).

    Returns
    -------
    numpy.ndarray, shape (m,)
        The level; the constraint holds iff level <= bound [unit of the criterion].
    """
    v = _values(values)
    if probability is None:
        return v.max(axis=0)
    if not (isinstance(probability, (int, float)) and 0 < probability <= 1):
        raise ValueError(f"probability must be a number in (0, 1], got {probability!r}")
    return np.quantile(v, probability, axis=0, method="inverted_cdf")


def _scenario_criteria(gains, scenarios, names=("step_ise", "overshoot", "peak_u"), executor=None, chunk_size=None,
                      plants=None, **run_kw) -> Criteria:
    """Criteria of every gain set on every scenario: a table with a scenario axis.

    Parameters
    ----------
    gains : array_like, shape (m, 3)
        Kp [V/cm], Ki [V/(cm s)], Kd [V s/cm] (per ``position_unit`` where given).
    scenarios : sequence of EHAParams
        Emulator scenarios.
    names : sequence of str
        From :data:`SCENARIO_CRITERIA` (the names of :data:`ehatools.criteria.CRITERIA`):
        ``step_ise`` [cm² s], ``step_iae`` [cm s], ``step_itae`` [cm s²] (cm: or ``position_unit``),
        ``overshoot`` [%], ``rise_time`` and ``settling_time`` [s], ``peak_u`` (peak |u|) [V] on the emulator
        (step reference), ``Ms`` [-] on each scenario's linear model.
    executor : concurrent.futures.Executor, optional
        Runs the emulator chunks (:func:`ehatools.scenarios.run_scenarios`).
    chunk_size : int, optional
        Loop columns per chunk [-].
    plants : sequence of control systems, optional
        Linear model per scenario for ``"Ms"`` (default :func:`ehatools.linear.linearise`).
    **run_kw
        Further arguments of :func:`ehatools.scenarios.run_scenarios` (duration, Ts, amplitude,
        effects, seed, ...; the reference is the step).

    Returns
    -------
    Criteria
        Axes ``("scenario", "set")``: ``c[name]`` is (n_s, m); unstable or failed runs are inf.
        ``stable``: the run stayed bounded (finite step ISE) where an emulator criterion is
        asked for, and the scenario's linear loop is stable where ``"Ms"`` is.
    """
    names = (names,) if isinstance(names, str) else tuple(names)
    _check_names(names, "names")
    _check_run_kw(run_kw, "robust_sweep")
    g = gains_array(gains)
    scen = _check_scenarios(scenarios, "robust_sweep")
    out = {}
    stable = np.ones((len(scen), g.shape[0]), dtype=bool)
    timed = [n for n in names if n != "Ms"]
    if timed:
        res = run_scenarios(g, scen, reference="step", executor=executor, chunk_size=chunk_size, **run_kw)
        table = res.criteria()
        stable &= table.stable
        out.update({n: table[n] for n in timed})
    if "Ms" in names:
        if plants is None:
            plants = _linear_plants(scen, run_kw)
        if len(plants) != len(scen):
            raise ValueError(f"plants: {len(plants)} models for {len(scen)} scenarios")
        ms = np.empty((len(scen), g.shape[0]))
        for i, plant in enumerate(plants):
            m = loop_margins(plant, g, derivative=run_kw.get("derivative", "backward"), N=run_kw.get("N"))
            ms[i] = np.where(m.stable, m.Ms, np.inf)
            stable[i] &= m.stable
        out["Ms"] = ms
    settings = {k: v for k, v in run_kw.items() if k != "seed"} | {"n_scenarios": len(scen)}
    return Criteria(g, {n: out[n] for n in names}, stable, settings, run_kw.get("position_unit", "cm"),
                    ("scenario", "set"), run_kw.get("command_unit", "V"))


def _check_objective(cost, aggregate_kind, alpha, constraints, probability):
    _check_names([cost], "cost")
    if aggregate_kind not in AGGREGATES:
        raise ValueError(f"aggregate must be one of {AGGREGATES}, got {aggregate_kind!r}")
    constraints = constraint_bounds(constraints)
    _check_names(list(constraints), "constraints")
    if probability is not None and not (is_finite_real(probability) and 0 < probability <= 1):
        raise ValueError(f"probability must be None or in (0, 1], got {probability!r}")
    aggregate(np.zeros((1, 1)), aggregate_kind, alpha)           # checks alpha
    return constraints


def robust_evaluator(scenarios, cost="step_ise", aggregate_kind="cvar", alpha=0.9, constraints=None,
                     probability=None, executor=None, chunk_size=None, plants=None, **run_kw) -> Evaluator:
    """An :class:`Evaluator` with a robust cost and robust constraint levels, for any tuner.

    Parameters
    ----------
    scenarios : sequence of EHAParams
        Emulator scenarios.
    cost : str
        Criterion from :data:`SCENARIO_CRITERIA` to minimise [its unit].
    aggregate_kind : {"mean", "worst", "cvar"}
        Aggregate of the cost over the scenarios (:func:`aggregate`).
    alpha : float
        CVaR level [-].
    constraints : dict, optional
        ``{name: upper bound}`` [criterion units], e.g. ``{"overshoot": 5.0, "Ms": 1.6}``.
    probability : float, optional
        None: every constraint must hold in every scenario; else with this probability
        (:func:`constraint_level`).
    executor, chunk_size, plants, **run_kw
        As in :func:`robust_sweep` (``plants``: one linear model per scenario for ``"Ms"``,
        e.g. an identified ARX model of a rig; default the scenarios' linearisations).

    Returns
    -------
    Evaluator
        ``ev(gains (m, 3), seed=None) -> {"cost": (m,), name: (m,) level, ...}``; each level is
        compared with its bound by the tuner (which reads the bounds from ``ev.constraints``).
        ``seed`` replaces the sensor-noise seed for that call: one int for every gain set, or one
        int per gain set (:func:`ehatools.scenarios.run_scenarios`).  A gain set whose loop on a
        scenario's linear model is unstable has ``Ms = inf`` there (so it is infeasible under an Ms
        bound) while its emulator criteria keep their values.  ``ev.info["scenarios"]`` holds the
        scenarios.

    Examples
    --------
    A robust cost over sampled scenarios for the adaptive tuner::

        ev = eha.robust_evaluator(eha.sample_scenarios(16, seed=1), cost="step_ise", aggregate_kind="cvar",
                                  constraints={"overshoot": 5.0, "Ms": 1.6})
        res = eha.tune_adaptive(ev, bounds, x0=safe_gains, budget=30)
    """
    constraints = _check_objective(cost, aggregate_kind, alpha, constraints, probability)
    scen = _check_scenarios(scenarios, "robust_evaluator")
    _check_run_kw(run_kw, "robust_evaluator")
    names = tuple(dict.fromkeys((cost,) + tuple(constraints)))
    if plants is not None:
        plants = list(plants)
        if len(plants) != len(scen):
            raise ValueError(f"robust_evaluator: plants has {len(plants)} models for {len(scen)} scenarios")
    elif "Ms" in names:
        plants = _linear_plants(scen, run_kw)

    def values(gains, seed=None):
        kw = run_kw if seed is None else {**run_kw, "seed": seed}      # checked once, by run_scenarios
        per = _scenario_criteria(gains, scen, names, executor=executor, chunk_size=chunk_size, plants=plants, **kw)
        out = {"cost": aggregate(per[cost], aggregate_kind, alpha)}
        for name in constraints:
            out[name] = constraint_level(per[name], probability)
        return out

    return Evaluator(values, cost, constraints, _run_units(cost, constraints, run_kw), info={"scenarios": scen})


def emulator_evaluator(params=None, cost="step_ise", constraints=None, plant=None, seed=0, **run_kw) -> Evaluator:
    """An :class:`Evaluator` whose every gain set is one step test on the emulator.

    Each experiment is a closed-loop step test on the nonlinear emulator (the loop of
    :func:`ehatools.emulated_loop.run_closed_loop` with ``params=``) with its own sensor-noise draw: the
    seeds are spawned, one per experiment, from ``numpy.random.SeedSequence(seed)``, so a batch
    of m gain sets is m separate experiments and a rerun with the same ``seed`` repeats them.
    ``ev.n_evaluations`` counts the experiments run.  ``"Ms"`` is not measurable in a step
    test: it comes from ``plant`` (an identified model; default the linearisation of ``params``).

    Parameters
    ----------
    params : EHAParams, optional
        The emulator's parameters (default the paper's rig, ``EHAParams()``).
    cost : str
        Criterion to minimise, from :data:`SCENARIO_CRITERIA` [its unit, e.g. cm² s].
    constraints : dict, optional
        ``{name: upper bound}`` [criterion units], names from :data:`SCENARIO_CRITERIA`.
    plant : control.TransferFunction or object with ``to_tf()``, optional
        Linear model for ``"Ms"``, [V] -> [cm] (or ``position_unit``, the gains' unit).
    seed : int
        Root of the experiments' noise seeds (>= 0).
    **run_kw
        Further arguments of :func:`ehatools.scenarios.run_scenarios` (``duration`` [s], ``effects``,
        ``u_limits`` [V] ...; not ``params`` or the reference, which is the step).

    Returns
    -------
    Evaluator
        ``ev(gains (m, 3)) -> {"cost": (m,), name: (m,), ...}``; ``ev.info["seeds"]`` lists the
        noise seed of every experiment run so far, in order.

    Raises
    ------
    ValueError
        Unknown names, bad bounds, a negative seed, ``params`` not one EHAParams, an unknown setting.

    Examples
    --------
    Step tests on the emulator of the paper's rig, Ms on an identified model ``model``::

        ev = eha.emulator_evaluator(cost="step_ise", constraints={"overshoot": 5.0, "Ms": 1.6}, plant=model,
                               duration=10.0, seed=1)
        res = eha.tune_adaptive(ev, bounds, x0=safe_gains, budget=50, noise=True)
        ev.n_evaluations                  # experiments run
    """
    constraints = _check_objective(cost, "mean", 0.9, constraints, None)
    _check_run_kw(run_kw, "emulator_evaluator")
    emulated = EHAParams() if params is None else params
    if not isinstance(emulated, EHAParams):
        raise ValueError(f"emulator_evaluator: params must be one EHAParams, got {type(emulated).__name__}")
    root = np.random.SeedSequence(integer(seed, "seed", minimum=0))
    names = tuple(dict.fromkeys((cost,) + tuple(constraints)))
    plants = None
    if "Ms" in names:
        plants = [plant] if plant is not None else _linear_plants([emulated], run_kw)
    seeds = []

    def values(gains):
        own = [int(child.generate_state(1, np.uint64)[0]) for child in root.spawn(len(gains))]
        seeds.extend(own)
        per = _scenario_criteria(gains, [emulated], names, plants=plants, seed=own, **run_kw)
        return {"cost": per[cost][0], **{n: per[n][0] for n in constraints}}

    return Evaluator(values, cost, constraints, _run_units(cost, constraints, run_kw),
                     info={"params": emulated, "seeds": seeds})


@dataclass(frozen=True)
class RobustSweep:
    """Brute-force robust sweep of m gain sets over n_s scenarios.

    Attributes
    ----------
    gains : numpy.ndarray, shape (m, 3)
        Kp [V/cm], Ki [V/(cm s)], Kd [V s/cm] (per ``position_unit`` where given).
    cost : numpy.ndarray, shape (m,)
        Robust cost [unit of the cost criterion].
    levels : dict
        ``{constraint: (m,) level}`` [criterion units].
    feasible : numpy.ndarray of bool, shape (m,)
        Every constraint level <= its bound and the cost finite.
    per_scenario : Criteria
        The raw values, ``per_scenario[criterion]`` of shape (n_s, m): every criterion of the cost, the
        constraints and ``extra`` on every scenario (axes ``("scenario", "set")``).
    best_index : int or None
        Least robust cost among the feasible gain sets; None if none is feasible.
    settings : dict
        cost, aggregate, alpha, constraints, probability.
    """

    gains: np.ndarray
    cost: np.ndarray
    levels: dict
    feasible: np.ndarray
    per_scenario: Criteria
    best_index: int | None
    settings: dict

    @property
    def feasible_fraction(self) -> float:
        """Fraction of the gain sets that are feasible [-]."""
        return float(self.feasible.mean())

    @property
    def best(self):
        """Gains of the robust optimum, (3,) [V/cm, V/(cm s), V s/cm]; None if nothing is feasible."""
        return None if self.best_index is None else self.gains[self.best_index]

    def constraint_ratio(self) -> np.ndarray:
        """The largest value / bound ratio over the constraints, per scenario and gain set [-].

        At most 1: the gain set meets every bound on that scenario; 2: it exceeds the bound it
        misses most by a factor of two.  A non-finite value counts as infinite.  A gain set is
        feasible in every scenario iff its column's largest entry is at most 1, so
        ``ratio.max(axis=0).argmin()`` is the gain set closest to robust feasibility.

        Returns
        -------
        numpy.ndarray, shape (n_s, m)

        Raises
        ------
        ValueError
            A sweep without constraints.
        """
        bounds = self.settings["constraints"]
        if not bounds:
            raise ValueError("constraint_ratio needs a sweep with constraints (robust_sweep(constraints=...))")
        worst = None
        for name, bound in bounds.items():
            v = np.asarray(self.per_scenario[name], dtype=float)
            with np.errstate(divide="ignore", invalid="ignore"):
                r = v / bound if bound > 0 else np.where(v <= bound, 0.0, np.inf)
            r = np.where(np.isfinite(v), r, np.inf)
            worst = r if worst is None else np.maximum(worst, r)
        return worst


def robust_sweep(gains, scenarios, cost="step_ise", aggregate_kind="cvar", alpha=0.9, constraints=None,
                 probability=None, extra=(), executor=None, chunk_size=None, plants=None, **run_kw) -> RobustSweep:
    """Evaluate every gain set on every scenario and pick the robust optimum.

    Parameters
    ----------
    gains : DesignSpace or array_like, shape (m, 3)
        Kp [V/cm], Ki [V/(cm s)], Kd [V s/cm] (per ``position_unit`` where given).
    scenarios, cost, aggregate_kind, alpha, constraints, probability
        As in :func:`robust_evaluator`.
    extra : sequence of str
        Further criteria to keep in ``per_scenario``, from :data:`SCENARIO_CRITERIA`.
    executor : concurrent.futures.Executor, optional
        Runs the emulator chunks (:func:`ehatools.scenarios.run_scenarios`).
    chunk_size : int, optional
        Loop columns per chunk [-].
    plants : sequence of control systems, optional
        Linear model per scenario for ``"Ms"`` [V] -> [cm] (or ``position_unit``); default each
        scenario's linearisation (:func:`ehatools.linear.linearise`).
    **run_kw
        Further arguments of :func:`ehatools.scenarios.run_scenarios` (duration [s], Ts [s], effects,
        seed, ...; the reference is the step).

    Returns
    -------
    RobustSweep
        ``best_index`` None (and ``feasible_fraction`` 0) when no gain set meets the
        constraints -- never a silently infeasible pick.
    """
    constraints = _check_objective(cost, aggregate_kind, alpha, constraints, probability)
    g = gains_array(gains)
    extra = (extra,) if isinstance(extra, str) else tuple(extra)
    _check_names(extra, "extra")
    names = tuple(dict.fromkeys((cost,) + tuple(constraints) + extra))
    per = _scenario_criteria(g, scenarios, names, executor=executor, chunk_size=chunk_size, plants=plants, **run_kw)
    c = aggregate(per[cost], aggregate_kind, alpha)
    levels = {n: constraint_level(per[n], probability) for n in constraints}
    feasible = np.isfinite(c)
    for n, bound in constraints.items():
        feasible &= levels[n] <= bound
    best = int(np.flatnonzero(feasible)[np.argmin(c[feasible])]) if feasible.any() else None
    return RobustSweep(gains=g, cost=c, levels=levels, feasible=feasible, per_scenario=per, best_index=best,
                       settings=dict(cost=cost, aggregate=aggregate_kind, alpha=alpha, constraints=constraints,
                                     probability=probability))
