"""The tuners' contract: an :class:`Evaluator` in, a :class:`TuningResult` out.

An evaluator maps gain sets to ``{"cost": (m,), "<constraint>": (m,), ...}`` and knows its cost
name, its constraint bounds and their units; :func:`parse_evaluation` is the one check of what it
returns and :func:`resolve` what a tuner takes from it.  :func:`evaluator` builds one on an
identified model from :func:`evaluate_criteria`, every criterion of
:data:`~ehatools.criteria.CRITERIA` of many gain sets in one batch per experiment
(:func:`ehatools.robust.emulator_evaluator` and :func:`ehatools.robust.robust_evaluator` build one on
the emulator).  Every tuner checks its start by :func:`start_gains` and returns a
:class:`TuningResult`, built from its evaluation log by :func:`tuning_result`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ._checks import constraint_bounds, integer
from .defaults import plant_command_unit, plant_position_unit
from .closedloop import sweep
from .criteria import CRITERIA, GAIN_NAMES, Criteria, check_constraints, criteria_units, gain_units, violation_of
from .loopalgebra import loop_polynomials
from .margins import loop_margins

__all__ = ["Evaluator", "evaluator", "evaluate_criteria", "parse_evaluation", "resolve", "start_gains",
           "TuningResult", "tuning_result"]


class Evaluator:
    """An ``evaluate(gains) -> mapping`` with its cost name, constraints, units and a count.

    Parameters
    ----------
    function : callable
        ``function(gains (m, d), **options) -> {"cost": (m,), "<constraint>": (m,), ...}``
        [criterion units]; ``inf`` cost marks an unstable or failed run.
    cost : str
        Name of the cost criterion.
    constraints : dict, optional
        Upper bound per criterion name [its unit]; every name must be a key of what
        ``function`` returns.
    units : dict, optional
        Unit per name (``"cost"``, each constraint, and the gains ``"Kp"``, ``"Ki"``, ``"Kd"``).
    d : int
        Gains per set (3 for a PID).
    info : dict, optional
        What the builder wants to keep beside the function (e.g. the scenarios).

    Attributes
    ----------
    n_evaluations : int
        Gain sets passed to ``function`` so far (each one experiment on a rig).
    n_calls : int
        Calls of ``function`` so far.
    """

    def __init__(self, function, cost="cost", constraints=None, units=None, d=3, info=None):
        if not callable(function):
            raise ValueError(f"Evaluator: function must be callable, got {type(function).__name__}")
        if not isinstance(cost, str) or not cost:
            raise ValueError(f"Evaluator: cost must be a criterion name (str), got {cost!r}")
        self.function, self.cost = function, cost
        self.constraints = constraint_bounds(constraints)
        self.units = dict(units or {})
        self.d = integer(d, "d", minimum=1)
        self.info = dict(info or {})
        self.n_evaluations = 0
        self.n_calls = 0

    def __repr__(self):
        return (f"Evaluator(cost={self.cost!r}, constraints={self.constraints}, "
                f"n_evaluations={self.n_evaluations})")

    def __call__(self, gains, **options):
        """Evaluate gain sets.

        Parameters
        ----------
        gains : array_like, shape (m, d) or (d,)
            Gain sets [gain units, e.g. Kp V/cm, Ki V/(cm s), Kd V s/cm].
        **options
            Passed to the function (e.g. ``seed=`` of :func:`ehatools.robust.robust_evaluator`).

        Returns
        -------
        dict
            ``"cost"`` and every constraint name -> (m,) float arrays [their units].

        Raises
        ------
        ValueError
            Gains of the wrong shape; the function returning missing keys, wrong lengths or NaN
            (:func:`parse_evaluation`; the gain set is named).
        """
        g = np.atleast_2d(np.asarray(gains, dtype=float))
        if g.ndim != 2 or g.shape[1] != self.d or g.shape[0] == 0:
            raise ValueError(f"Evaluator: gains must have shape (m, {self.d}) with m >= 1, got {np.shape(gains)}")
        self.n_calls += 1
        self.n_evaluations += g.shape[0]
        names = list(self.constraints)
        F, C = parse_evaluation(self.function(g.copy(), **options), g, names)
        return {"cost": F, **{n: C[:, j] for j, n in enumerate(names)}}

    def unit(self, name):
        """Unit of ``"cost"``, a constraint or a gain ("" where none was given).

        Parameters
        ----------
        name : str

        Returns
        -------
        str
        """
        return self.units.get(name, "")


def _check_names(names, where):
    bad = [k for k in names if k not in CRITERIA]
    if bad:
        raise ValueError(f"{where}: unknown criterion {bad[0]!r}; known: {sorted(CRITERIA)}")


def evaluate_criteria(plant, gains, which=None, duration=10.0, step_amplitude=1.0, sine_amplitude=1.0,
                      sine_frequency=0.1, load=1.0, derivative="backward", N=None, u_limits=None, b=1.0, c=1.0) -> Criteria:
    """Evaluate loop criteria of many gain sets in one batch per experiment.

    Step (r = ``step_amplitude``), sine (``sine_amplitude`` at ``sine_frequency``) and load
    (r = 0, ``load`` V at the plant input) responses by :func:`ehatools.closedloop.sweep` (the
    linear discrete loop), and :func:`~ehatools.margins.loop_margins`.  Only the groups needed for ``which`` are run.

    Parameters
    ----------
    plant : control.TransferFunction or object with ``to_tf()``
        Discrete plant, [V] -> [cm].
    gains : DesignSpace or array_like, shape (n, 3)
        Kp [V/cm], Ki [V/(cm s)], Kd [V s/cm].
    which : str or iterable of str, optional
        Criterion name or names (:data:`~ehatools.criteria.CRITERIA`); default all.
    duration : float
        Horizon of the simulations [s].
    step_amplitude, sine_amplitude : float
        Reference step [cm] and sine amplitude [cm].
    sine_frequency : float
        Sine frequency [Hz].
    load : float
        Load step at the plant input [V].
    derivative, N
        Derivative form and filter coefficient [1/s] (:mod:`ehatools.pid`).
    u_limits : (float, float), optional
        Command saturation of the step, sine and load simulations [command unit] (a rig's valve
        range); the margins stay those of the linear loop.  None: unsaturated.
    b, c : float
        Set-point weights [-] of the rig's PID (:class:`ehatools.pid.PID`): settings kept for
        every gain set; they shape the step and sine responses, not the load response or the
        margins (which depend on the feedback part C(z) only).

    Returns
    -------
    Criteria

    Raises
    ------
    ValueError
        Unknown criterion name (names ``which``), or as :func:`~ehatools.margins.loop_margins` / ``sweep``.
    """
    names = list(CRITERIA) if which is None else [which] if isinstance(which, str) else list(which)
    _check_names(names, "which")
    groups = {group for _, group in (CRITERIA[k] for k in names)}
    pid = dict(derivative=derivative, N=N)
    weights = {} if (b, c) == (1.0, 1.0) else dict(b=b, c=c)
    lp = loop_polynomials(plant, gains, **pid)
    g = lp.bank.gains
    stable = lp.stable
    v = {}
    sim = dict(pid) if u_limits is None else dict(pid, u_limits=u_limits)
    if "step" in groups:
        v.update(sweep(plant, g, "step", duration=duration, amplitude=step_amplitude, **sim, **weights).values)
    if "sine" in groups:
        v.update(sweep(plant, g, "sine", duration=duration, amplitude=sine_amplitude,
                       frequency=sine_frequency, step_info=False, **sim, **weights).values)
    if "load" in groups:
        v.update(sweep(plant, g, "load", duration=duration, load_voltage=load, **sim).values)
    if "margins" in groups:
        v.update(loop_margins(plant, g, **pid).criteria().values)
    values = {k: np.asarray(v[k], float) for k in names}
    settings = dict(duration=duration, step_amplitude=step_amplitude, sine_amplitude=sine_amplitude,
                    sine_frequency=sine_frequency, load=load, derivative=derivative, N=N, **weights)
    if u_limits is not None:
        settings["u_limits"] = tuple(float(x) for x in u_limits)
    return Criteria(g.copy(), values, stable.copy(), settings, plant_position_unit(plant), command_unit=plant_command_unit(plant))


def parse_evaluation(values, g, names):
    """The one parser of the evaluate contract (:class:`Evaluator`): ``(cost (m,), constraints (m, k))``.

    ``values`` must be a mapping with ``"cost"`` and every name in ``names``, each of m values.
    The cost may be ``inf`` (an unstable or failed run), never NaN or ``-inf``; a constraint value
    may be NaN only where the cost is not finite.  Every ValueError names the gain set.

    Parameters
    ----------
    values : mapping
        What ``evaluate(g)`` returned [criterion units].
    g : numpy.ndarray, shape (m, d)
        The gain sets evaluated [gain units].
    names : list of str
        Constraint names expected.

    Returns
    -------
    F : numpy.ndarray, shape (m,)
        Cost [its unit].
    C : numpy.ndarray, shape (m, len(names))
        Constraint values [their units].
    """
    m = g.shape[0]
    try:
        keys = set(values.keys())
    except AttributeError:
        keys = "the key 'cost'" + (f" and the constraints {names}" if names else "")
        raise ValueError(f"evaluate must return a mapping with {keys}, got {type(values).__name__} "
                         f"for gain set {g[0].tolist()}") from None
    missing = [k for k in ["cost"] + names if k not in keys]
    if missing:
        raise ValueError(f"evaluate returned no {missing} for the gain sets starting {g[0].tolist()} "
                         f"(keys {sorted(map(str, keys))})")
    cols = {}
    for k in ["cost"] + names:
        a = np.asarray(values[k], dtype=float).ravel()
        if a.shape != (m,):
            raise ValueError(f"evaluate returned {a.size} values of {k!r} for {m} gain sets "
                             f"(starting {g[0].tolist()})")
        cols[k] = a
    F = cols["cost"]
    bad = np.flatnonzero(np.isnan(F) | (F == -np.inf))
    if bad.size:
        raise ValueError(f"evaluate returned cost {F[bad[0]]} for gain set {g[bad[0]].tolist()}: "
                         "return inf for an unstable or failed run")
    C = np.column_stack([cols[n] for n in names]) if names else np.empty((m, 0))
    bad = np.argwhere(np.isnan(C) & np.isfinite(F)[:, None])
    if bad.size:
        i, j = bad[0]
        raise ValueError(f"evaluate returned NaN for {names[j]!r} at gain set {g[i].tolist()} with a finite cost")
    return F, C


def evaluator(plant, cost="step_ise", constraints=None, **settings) -> Evaluator:
    """An :class:`Evaluator` of the exact loop criteria of an identified model.

    Parameters
    ----------
    plant : control.TransferFunction or object with ``to_tf()``
        Discrete plant, [V] -> [cm] (or its ``output_unit``).
    cost : str
        Criterion to minimise (:data:`ehatools.criteria.CRITERIA`).
    constraints : dict, optional
        ``{criterion: upper bound}`` [criterion units]; their values are returned by name.
    **settings
        Passed to :func:`evaluate_criteria` (``duration`` [s], amplitudes,
        ``load`` [V], ``derivative``, ``u_limits`` [command unit], the set-point
        weights ``b``, ``c`` [-] ...).

    Returns
    -------
    Evaluator
        ``ev(gains (m, 3)) -> {"cost": (m,), "<constraint>": (m,), ...}``; ``inf`` cost for an
        unstable loop.

    Raises
    ------
    ValueError
        Unknown cost or constraint name, NaN bound, unknown setting (named).
    """
    if cost not in CRITERIA:
        raise ValueError(f"cost: unknown criterion {cost!r}; known: {sorted(CRITERIA)}")
    cons = check_constraints(constraints)
    allowed = {"duration", "step_amplitude", "sine_amplitude", "sine_frequency", "load", "derivative", "N",
               "u_limits", "b", "c"}
    bad = sorted(set(settings) - allowed)
    if bad:
        raise ValueError(f"evaluator: unknown setting {bad[0]!r}; known: {sorted(allowed)}")
    which = list(dict.fromkeys([cost, *cons]))

    def values(gains):
        c = evaluate_criteria(plant, gains, which=which, **settings)
        return {"cost": np.where(c.stable, c[cost], np.inf), **{k: c[k] for k in cons}}

    return Evaluator(values, cost, cons, criteria_units(plant, cost, cons))


def resolve(evaluate, constraints=None, cost=None, where="tuner"):
    """What a tuner takes from its ``evaluate``: ``(cost name, constraints, units)``.

    An :class:`Evaluator` brings its own; ``constraints`` (or ``cost``) given beside it must agree
    with them.  A plain callable takes ``constraints`` as given and the cost name ``cost`` (default
    ``"cost"``), without units.

    Parameters
    ----------
    evaluate : Evaluator or callable
    constraints : dict, optional
        Upper bound per criterion name [its unit].
    cost : str, optional
        Cost name.
    where : str
        The tuner's name, for the message.

    Returns
    -------
    (str, dict, dict)

    Raises
    ------
    ValueError
        Constraints or a cost name that disagree with the evaluator's (both named); bad bounds.
    """
    if isinstance(evaluate, Evaluator):
        if constraints is not None:
            given = constraint_bounds(constraints)
            if given != evaluate.constraints:
                raise ValueError(f"{where}: constraints {given} disagree with the evaluator's "
                                 f"{evaluate.constraints}; give them once, to the evaluator")
        if cost is not None and cost != evaluate.cost:
            raise ValueError(f"{where}: cost {cost!r} disagrees with the evaluator's cost {evaluate.cost!r}")
        return evaluate.cost, dict(evaluate.constraints), dict(evaluate.units)
    return (cost or "cost"), constraint_bounds(constraints), {}


def start_gains(x0, bounds):
    """A tuner's start ``x0`` checked against its box (the one check of every tuner that takes one).

    Parameters
    ----------
    x0 : array_like, shape (d,), or None
        The start [gain units].
    bounds : numpy.ndarray, shape (d, 2)
        (low, high) per gain, already checked [gain units].

    Returns
    -------
    numpy.ndarray, shape (d,), or None
        ``x0`` as floats (None for None) [gain units].

    Raises
    ------
    ValueError
        Not d finite gains, or outside ``bounds`` (the gains named).
    """
    if x0 is None:
        return None
    d = bounds.shape[0]
    x0 = np.asarray(x0, dtype=float).ravel()
    if x0.shape != (d,) or not np.all(np.isfinite(x0)):
        raise ValueError(f"x0 must be {d} finite gains, got {x0.tolist()}")
    out = np.flatnonzero((x0 < bounds[:, 0]) | (x0 > bounds[:, 1]))
    if out.size:
        raise ValueError(f"x0 = {x0.tolist()} lies outside bounds on gain(s) {out.tolist()}: "
                         f"bounds {bounds[out].tolist()}")
    return x0


# ----------------------------------------------------------------------------- the result

@dataclass(frozen=True)
class TuningResult:
    """What every tuner returns: the recommendation and the log of every evaluation.

    Attributes
    ----------
    gains : numpy.ndarray, shape (d,)
        Recommended gains, Kp [V/cm], Ki [V/(cm s)], Kd [V s/cm] for a PID.
    cost : float
        Observed cost at ``gains`` [``units["cost"]``].
    cost_name : str
        Name of the cost criterion (e.g. ``"step_ise"``).
    constraints : dict
        The upper bounds ``{criterion: bound}`` [their units] (empty: unconstrained).
    values : dict
        The constrained criteria observed at ``gains`` [their units].
    feasible : bool
        Whether ``gains`` met every bound when evaluated (stable, for no bounds).  False only when
        no evaluated gain set did: ``gains`` is then the least-violating one.
    n_evaluations : int
        Gain sets evaluated (rows of ``history``).
    stop_reason : str
        Why the tuner stopped.
    history : pandas.DataFrame
        One row per evaluation, in order, with the same columns for every tuner: ``round``
        (1-based), ``kind`` (what proposed it), ``Kp``, ``Ki``, ``Kd``, ``cost``, one column per
        constraint, ``feasible`` and ``best_cost`` (the observed cost of the recommendation after
        this evaluation's round; inf while no evaluation is feasible).
    units : dict
        Unit per name (``"cost"``, each constraint, each gain; missing where the evaluate gave none).
    details : pandas.DataFrame or None
        Per-evaluation columns beside ``history`` (same rows): ``violation`` (the scaled violation
        sum), ``best_row`` (the row behind ``best_cost``, -1 before a feasible one) and the tuner's
        own (predictions, failure reasons ...).
    info : dict
        The tuner's own further results (e.g. ``rounds`` of Steps 1-7, ``batch`` of the brute force).
    n_failed : int
        Failed experiments (counted in ``n_evaluations``, cost inf).
    row : int
        The row of ``history`` whose gains are recommended.
    """

    gains: np.ndarray
    cost: float
    cost_name: str
    constraints: dict
    values: dict
    feasible: bool
    n_evaluations: int
    stop_reason: str
    history: object
    units: dict = field(default_factory=dict)
    details: object = None
    info: dict = field(default_factory=dict)
    n_failed: int = 0
    row: int = 0

    @property
    def gain_names(self):
        """The gains' column names of ``history`` [-]."""
        d = len(self.gains)
        return list(GAIN_NAMES) if d == 3 else [f"g{j}" for j in range(d)]

    @property
    def evaluated(self):
        """Every evaluated gain set, in order, shape (n_evaluations, d) [gain units]."""
        return self.history[self.gain_names].to_numpy(float)

    @property
    def n_rounds(self) -> int:
        """Rounds of the tuner (the largest ``round`` of ``history``) [-]."""
        return int(self.history["round"].max())

    @property
    def n_unstable(self) -> int:
        """Evaluations with an infinite cost that did not fail (unstable runs) [-]."""
        return int((~np.isfinite(self.history["cost"].to_numpy(float))).sum()) - self.n_failed

    @property
    def n_infeasible(self) -> int:
        """Stable evaluations that broke at least one bound [-]."""
        h = self.history
        return int((np.isfinite(h["cost"].to_numpy(float)) & ~h["feasible"].to_numpy(bool)).sum())

    @property
    def feasible_fraction(self) -> float:
        """Share of the evaluations that met every bound [-]."""
        return float(self.history["feasible"].to_numpy(bool).mean())

    def _label(self, name):
        unit = self.units.get(name)
        return f"{name} [{unit}]" if unit else name

    def to_frame(self):
        """The history with the units in the column names, and the tuner's own columns.

        Returns
        -------
        pandas.DataFrame
            One row per evaluation.
        """
        import pandas as pd

        cols = {n: self._label(n) for n in [*self.gain_names, *self.constraints]}
        cols["cost"] = self._label("cost").replace("cost", f"cost: {self.cost_name}", 1)
        cols["best_cost"] = cols["cost"].replace("cost:", "best_cost:", 1)
        out = self.history.rename(columns=cols)
        return out if self.details is None else pd.concat([out, self.details], axis=1)

    def plot(self, ax=None, label=None, **kw):
        """Convergence: the observed cost of the recommendation against the evaluations.

        Parameters
        ----------
        ax : matplotlib Axes, optional
        label : str, optional
            Legend label of the curve.
        **kw
            Passed to ``ax.step``.

        Returns
        -------
        matplotlib Axes
        """
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(5, 3.2))
        best = self.history["best_cost"].to_numpy(float)
        ax.step(np.arange(1, best.size + 1), np.where(np.isfinite(best), best, np.nan), where="post",
                label=label, **kw)
        unit = self.units.get("cost") or "evaluate's unit"
        ax.set_xlabel("evaluations [-]")
        ax.set_ylabel(f"best feasible {self.cost_name} [{unit}]")
        return ax


def _best_rows(cost, feasible):
    """Row of the least feasible cost up to each row (-1 before the first feasible one)."""
    fc = np.where(feasible, cost, np.inf)
    prev = np.r_[np.inf, np.minimum.accumulate(fc)[:-1]]
    new = fc < prev
    return np.maximum.accumulate(np.where(new, np.arange(fc.size), -1))


def tuning_result(gains, cost, values, constraints, rounds, kinds, stop_reason, cost_name="cost", units=None,
                  best_rows=None, pick=None, details=None, info=None, n_failed=0) -> TuningResult:
    """Build the :class:`TuningResult` of an evaluation log (every tuner's one assembly).

    Parameters
    ----------
    gains : array_like, shape (n, d)
        Every evaluated gain set, in order [gain units].
    cost : array_like, shape (n,)
        Observed costs (inf: unstable or failed) [cost unit].
    values : array_like, shape (n, k)
        Observed constrained criteria, columns in the order of ``constraints`` [their units].
    constraints : dict
        Upper bound per criterion name, already checked.
    rounds : array_like of int, shape (n,)
        Round of each evaluation (1-based).
    kinds : sequence of str, shape (n,)
        What proposed each evaluation.
    stop_reason : str
        Why the tuner stopped; a note is added when nothing evaluated was feasible.
    cost_name : str
        Name of the cost.
    units : dict, optional
        Unit per name (``"cost"``, constraints, gains); the gains default to V/cm, V/(cm s), V s/cm.
    best_rows : array_like of int, shape (n,), optional
        Row of the recommendation after each evaluation (-1: none feasible yet); default the
        least feasible observed cost so far.
    pick : int, optional
        Row of the recommendation; default the last of ``best_rows``, or the least-violating
        row when none is feasible.
    details : dict, optional
        The tuner's own per-evaluation columns (the scaled ``violation`` is always added).
    info : dict, optional
        The tuner's own further results.
    n_failed : int
        Failed experiments among the evaluations.

    Returns
    -------
    TuningResult

    Raises
    ------
    ValueError
        An empty log.
    """
    import pandas as pd

    X = np.atleast_2d(np.asarray(gains, dtype=float))
    F = np.asarray(cost, dtype=float).ravel()
    n = F.size
    if n == 0:
        raise ValueError("tuning_result: no evaluations recorded")
    names = list(constraints)
    C = np.asarray(values, dtype=float).reshape(n, len(names))
    viol = violation_of(F, C, constraints)
    feas = viol == 0.0
    rows = _best_rows(F, feas) if best_rows is None else np.asarray(best_rows, dtype=int)
    if pick is None:
        pick = int(rows[-1]) if rows[-1] >= 0 else int(np.argmin(viol))
    feasible = bool(feas[pick])
    if not feasible:
        stop_reason += (f"; no evaluated gain set was feasible -- recommending the least-violating one "
                        f"(scaled violation {viol[pick]:.3g})")
    gain_cols = list(GAIN_NAMES) if X.shape[1] == 3 else [f"g{j}" for j in range(X.shape[1])]
    history = pd.DataFrame({"round": np.asarray(rounds, dtype=int), "kind": list(kinds),
                            **{c: X[:, j] for j, c in enumerate(gain_cols)}, "cost": F,
                            **{k: C[:, j] for j, k in enumerate(names)}, "feasible": feas,
                            "best_cost": np.where(rows >= 0, F[np.maximum(rows, 0)], np.inf)})
    extra = pd.DataFrame({"violation": viol, "best_row": rows, **(details or {})})
    all_units = {**(gain_units() if X.shape[1] == 3 else {}), **(units or {})}
    return TuningResult(gains=X[pick].copy(), cost=float(F[pick]), cost_name=cost_name, constraints=dict(constraints),
                        values={k: float(C[pick, j]) for j, k in enumerate(names)}, feasible=feasible,
                        n_evaluations=n, stop_reason=stop_reason, history=history, units=all_units,
                        details=extra, info=dict(info or {}), n_failed=int(n_failed), row=int(pick))
