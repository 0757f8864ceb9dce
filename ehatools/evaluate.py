"""The tuners' contract: an :class:`Evaluator` in, a :class:`TuningResult` out.

An evaluator maps gain sets to ``{"cost": (m,), "<constraint>": (m,), ...}`` and knows its cost
name, its constraint bounds and their units; :func:`evaluator` builds one on an identified model
(:func:`ehatools.robust.emulator_evaluator` and :func:`ehatools.robust.robust_evaluator` on the emulator).
Every tuner returns a :class:`TuningResult`, built from its evaluation log by :func:`tuning_result`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ._checks import constraint_bounds, integer
from .defaults import plant_command_unit
from .criteria import check_constraints, evaluate_criteria, parse_evaluation, violation
from .table import CRITERIA, criterion_unit

__all__ = ["Evaluator", "evaluator", "resolve", "TuningResult", "tuning_result", "gain_units", "criteria_units",
           "GAIN_NAMES"]

#: The gains' column names in every tuning history (d = 3; other d: g0, g1, ...).
GAIN_NAMES = ("Kp", "Ki", "Kd")


def gain_units(position_unit="cm", command_unit="V"):
    """Units of the PID gains for a plant of the given position and command units.

    Parameters
    ----------
    position_unit, command_unit : str
        The plant's output and input units.

    Returns
    -------
    dict
        ``{"Kp": "V/cm", "Ki": "V/(cm s)", "Kd": "V s/cm"}`` for the defaults.
    """
    x, u = position_unit, command_unit
    return {"Kp": f"{u}/{x}", "Ki": f"{u}/({x} s)", "Kd": f"{u} s/{x}"}


def criteria_units(plant, cost, constraints=(), position_unit=None, command_unit=None):
    """Units of a cost criterion, its constraints and the gains for a plant.

    Parameters
    ----------
    plant : object with ``output_unit``, or None
        The plant (its ``output_unit``; cm where it has none, and for None).
    cost : str
        Cost criterion (:data:`ehatools.criteria.CRITERIA`).
    constraints : iterable of str
        Constrained criteria.
    position_unit, command_unit : str, optional
        The units, where given (a rig run's); default the plant's (its ``output_unit``, cm where it has
        none; its ``input_unit``, as :func:`ehatools.simulate_batch` labels it, V for a transfer function).

    Returns
    -------
    dict
        ``{"cost": unit, name: unit, ..., "Kp": ..., "Ki": ..., "Kd": ...}``.
    """
    x = position_unit or getattr(plant, "output_unit", "") or "cm"
    c = command_unit or plant_command_unit(plant)
    return {"cost": criterion_unit(cost, x, c), **{k: criterion_unit(k, x, c) for k in constraints},
            **gain_units(x, c)}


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
            (:func:`ehatools.criteria.parse_evaluation`; the gain set is named).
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
        Passed to :func:`ehatools.criteria.evaluate_criteria` (``duration`` [s], amplitudes,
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
    viol = (violation({"cost": F, **{k: C[:, j] for j, k in enumerate(names)}}, constraints) if names
            else np.where(np.isfinite(F), 0.0, np.inf))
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
