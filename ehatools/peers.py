"""Peer tuners for constrained PID tuning under the same budgeted ``evaluate`` contract.

The methods :func:`ehatools.adaptive.tune_adaptive` is compared with: :func:`cobyqa`,
:func:`nelder_mead`, :func:`differential_evolution` and :func:`random_search`, each taking
``evaluate(gains (m, d)) -> {"cost": (m,), "<constraint>": (m,), ...}`` (an
:class:`ehatools.evaluate.Evaluator` or a plain callable; ``inf`` cost for an unstable or failed
run), ``bounds`` (d, 2), a safe start ``x0`` and a ``budget``, and returning a
:class:`ehatools.evaluate.TuningResult`; :func:`run_peer` runs one by name (budget, capping and
recommendation rules in its Notes).  :func:`polish_cobyqa`, the COBYQA run over the unit cube with
one explicit constraint per bound, is also the polish of
:func:`ehatools.baselines.constrained_optimum`.
"""

from __future__ import annotations

import warnings

import numpy as np

from ._checks import box_bounds, integer
from .criteria import violation, violation_of
from .evaluate import TuningResult, parse_evaluation, resolve, start_gains, tuning_result

__all__ = ["BudgetedEvaluate", "BudgetExhausted", "penalised", "cobyqa", "nelder_mead",
           "differential_evolution", "random_search", "PEERS", "run_peer", "CAP", "RoundedCache",
           "polish_cobyqa"]

CAP = 1e3            # largest cost / constraint value a scipy method sees [their units]


class RoundedCache:
    """Memoise ``f(u)`` on ``u`` rounded to 15 decimals (optimisers re-ask the same point).

    Parameters
    ----------
    f : callable
        ``f(u)`` of a point ``u`` (array, shape (d,), scaled to the unit cube [-]); called with
        the point as asked.

    Attributes
    ----------
    cache : dict
        ``{tuple(round(u, 15)): f(u)}`` of every point evaluated, in order.
    """

    def __init__(self, f):
        self.f = f
        self.cache = {}

    def __call__(self, u):
        key = tuple(np.round(u, 15))
        if key not in self.cache:
            self.cache[key] = self.f(u)
        return self.cache[key]


def polish_cobyqa(f, u0, upper, options=None, cap=1e6):
    """Minimise ``f(u) -> (cost, [constraint values])`` over the unit cube with scipy's COBYQA.

    Each constraint ``values[j] <= upper[j]`` is explicit (one ``NonlinearConstraint`` each);
    the cost and the constraint values are capped at ``cap`` (an unstable run counts as ``cap``
    for both).  Points are evaluated through a :class:`RoundedCache`; an exception raised by
    ``f`` (e.g. an experiment budget) propagates.

    Parameters
    ----------
    f : callable
        ``f(u) -> (cost, values)`` for u in [0, 1]^d [-]; cost and values in their units.
    u0 : array_like, shape (d,)
        Start point, scaled to the unit cube [-].
    upper : sequence of float
        Upper bounds of the constraint values [their units].
    options : dict, optional
        COBYQA options (``maxfev``, ``initial_tr_radius`` ...).
    cap : float
        Value standing for a non-finite cost or constraint [their units].

    Returns
    -------
    dict
        The cache ``{tuple(round(u, 15)): (cost, values)}`` of every point evaluated.
    """
    from scipy.optimize import NonlinearConstraint, minimize

    ev = RoundedCache(f)

    def cost(u):
        J, _ = ev(u)
        return min(J, cap)

    def part(u, j):
        J, v = ev(u)
        return min(v[j], cap) if np.isfinite(J) else cap

    nl = [NonlinearConstraint(lambda u, j=j: part(u, j), -np.inf, b) for j, b in enumerate(upper)]
    minimize(cost, np.asarray(u0, float), method="COBYQA",
             bounds=[(0, 1)] * len(u0), constraints=nl, options=dict(options or {}))
    return ev.cache


class BudgetExhausted(Exception):
    """Raised by :class:`BudgetedEvaluate` when a method asks for more than its budget."""


class BudgetedEvaluate:
    """An ``evaluate`` that counts gain sets, stops at the budget and logs every evaluation.

    Parameters
    ----------
    evaluate : Evaluator or callable
        ``evaluate(gains (m, d)) -> {"cost": (m,), "<constraint>": (m,), ...}`` [cost and
        constraint units; ``inf`` cost: unstable run].
    budget : int
        Most gain sets passed to ``evaluate`` in total (>= 1).
    constraints : dict, optional
        Upper bound per criterion name [its units]; default an Evaluator's own (others than
        its: ValueError).
    d : int
        Number of gains per set.
    """

    def __init__(self, evaluate, budget, constraints=None, d=3):
        if not callable(evaluate):
            raise ValueError(f"evaluate must be callable, got {type(evaluate).__name__}")
        self.evaluate = evaluate
        self.budget = integer(budget, "budget", 1)
        self.cost_name, self.constraints, self.units = resolve(evaluate, constraints, where="peers")
        self.names = list(self.constraints)
        self.d = integer(d, "d", 1)
        self.X = np.empty((0, self.d))
        self.F = np.empty(0)
        self.C = np.empty((0, len(self.names)))
        self.calls = np.empty(0, dtype=int)
        self.n_calls = 0

    @property
    def remaining(self) -> int:
        """Gain sets still allowed by the budget [-]."""
        return self.budget - self.F.size

    def __call__(self, gains):
        """Evaluate up to the remaining budget of ``gains``; BudgetExhausted when none is left.

        Parameters
        ----------
        gains : array_like, shape (m, d) or (d,)
            Gain sets [gain units]; only the first ``remaining`` are evaluated.

        Returns
        -------
        dict
            ``"cost"`` and each constraint name -> (k,) float arrays, k = min(m, remaining).
        """
        g = np.atleast_2d(np.asarray(gains, dtype=float))
        if g.ndim != 2 or g.shape[1] != self.d:
            raise ValueError(f"gains must have shape (m, {self.d}), got {np.shape(gains)}")
        if self.remaining <= 0:
            raise BudgetExhausted(f"budget of {self.budget} gain sets spent")
        g = g[:self.remaining].copy()
        F, C = parse_evaluation(self.evaluate(g.copy()), g, self.names)
        self.n_calls += 1
        self.X = np.vstack([self.X, g])
        self.F = np.concatenate([self.F, F])
        self.C = np.vstack([self.C, C])
        self.calls = np.concatenate([self.calls, np.full(len(F), self.n_calls)])
        return {"cost": F, **{n: C[:, j] for j, n in enumerate(self.names)}}

    def one(self, x):
        """Evaluate one gain set.

        Parameters
        ----------
        x : array_like, shape (d,)
            Gains [gain units].

        Returns
        -------
        dict
            ``"cost"`` and each constraint name -> float.
        """
        v = self(np.asarray(x, dtype=float)[None, :])
        return {k: float(a[0]) for k, a in v.items()}

    def violation(self):
        """Sum of scaled positive constraint violations per evaluation (inf where unstable).

        Returns
        -------
        numpy.ndarray, shape (n_evaluations,)
            ``sum max((c - b) / max(|b|, 1), 0)`` [-]; 0 means feasible.
        """
        return violation_of(self.F, self.C, self.constraints)

    def result(self, method, stop_reason="budget"):
        """The :class:`~ehatools.evaluate.TuningResult` of the evaluations so far.

        Parameters
        ----------
        method : str
            Name of the method: each evaluation's ``kind``, and ``info["method"]``.
        stop_reason : str
            Why the method stopped.

        Returns
        -------
        TuningResult
            ``round`` is the call of ``evaluate``; ``info``: ``method`` and ``n_calls``.
        """
        if self.F.size == 0:
            raise ValueError(f"{method}: no evaluations recorded (budget {self.budget})")
        return tuning_result(self.X, self.F, self.C, self.constraints, self.calls, [method] * self.F.size,
                             stop_reason, self.cost_name, self.units,
                             info={"method": method, "n_calls": self.n_calls})


def penalised(values, constraints, penalty=10.0):
    """Scalar objective for unconstrained methods: the cost if feasible, else ``penalty (1 + min(v, CAP))``.

    Parameters
    ----------
    values : mapping
        ``"cost"`` and each constraint name -> float [their units].
    constraints : dict
        Upper bound per criterion name [its units].
    penalty : float
        Value of a barely infeasible point [cost units]; choose it above every feasible cost
        of interest (10 cm^2 s for the step ISE of the EHA problems).

    Returns
    -------
    float
        The cost, or the penalty grown with the scaled violation v (``inf`` v: unstable).
    """
    cost = float(values["cost"])
    v = float(violation({"cost": [cost], **{n: [values[n]] for n in constraints}}, constraints)[0])
    if v == 0.0:
        return cost
    return float(penalty) * (1.0 + min(v, CAP))


# ----------------------------------------------------------------------------- the methods

def _setup(evaluate, bounds, x0, budget, constraints, seed):
    box = box_bounds(bounds, "bounds", strict=True)
    d = box.shape[0]
    integer(seed, "seed", 0)
    obs = BudgetedEvaluate(evaluate, budget, constraints, d=d)
    lo, width = box[:, 0], box[:, 1] - box[:, 0]
    x0 = start_gains(x0, box)
    u0 = None if x0 is None else (x0 - lo) / width

    def unscale(u):
        return lo + np.clip(np.asarray(u, dtype=float), 0.0, 1.0) * width

    return obs, u0, unscale, d


def _cached(obs, unscale):
    """One evaluation per distinct scaled point (scipy asks cost and constraints separately)."""
    return RoundedCache(lambda u: obs.one(unscale(u)))


def _capped_constraints(ev, obs):
    from scipy.optimize import NonlinearConstraint

    def fun(u):
        o = ev(u)
        if not np.isfinite(o["cost"]):
            return [CAP] * len(obs.names)
        return [min(o[n], CAP) for n in obs.names]
    return [NonlinearConstraint(fun, -np.inf, [obs.constraints[n] for n in obs.names])] if obs.names else []


_PARAMS = """
    Parameters
    ----------
    evaluate : Evaluator or callable
        ``evaluate(gains (m, d)) -> {"cost": (m,), "<constraint>": (m,), ...}`` [e.g. step ISE
        cm^2 s, overshoot %, Ms -]; ``inf`` cost marks an unstable or failed run.  Gains are
        Kp [V/cm], Ki [V/(cm s)], Kd [V s/cm] for a PID.
    bounds : array_like, shape (d, 2)
        (low, high) per gain [gain units].
    x0 : array_like, shape (d,), optional
        Safe start [gain units], inside ``bounds``; X0_DEFAULT
    budget : int
        Most gain sets ``evaluate`` is ever called with, in total (>= 1).
    constraints : dict, optional
        Upper bound per criterion name [its units], e.g. ``{"overshoot": 5.0, "Ms": 1.6}``;
        default an Evaluator's own.
    seed : int
        SEED_TEXT
"""

_RETURNS = """
    Returns
    -------
    TuningResult

    Raises
    ------
    ValueError
        Bad ``bounds``, ``x0``, ``budget``, ``seed`` or ``constraints``; ``evaluate`` returning
        missing keys, wrong lengths or NaN (the gain set is named).
"""


def cobyqa(evaluate, bounds, x0=None, budget=30, constraints=None, seed=0) -> TuningResult:
    """scipy's COBYQA from the safe start, constraints explicit, in the scaled box.

    Ragonneau & Zhang's derivative-free trust-region SQP, through the package's COBYQA polish
    (as :func:`ehatools.baselines.constrained_optimum` uses it); initial trust radius 0.1, final 1e-8 (scaled units).

    {params}    {returns}"""
    obs, u0, unscale, d = _setup(evaluate, bounds, x0, budget, constraints, seed)

    def f(u):
        o = obs.one(unscale(u))
        return o["cost"], [o[n] for n in obs.names]
    stop = "COBYQA stopped before the budget (final trust-region radius reached)"
    try:
        polish_cobyqa(f, np.full(d, 0.5) if u0 is None else u0, [obs.constraints[n] for n in obs.names], cap=CAP,
                      options={"maxfev": obs.budget, "initial_tr_radius": 0.1, "final_tr_radius": 1e-8})
    except BudgetExhausted:
        pass
    if obs.remaining == 0:
        stop = "budget"
    return obs.result("COBYQA", stop)


def nelder_mead(evaluate, bounds, x0=None, budget=30, constraints=None, seed=0, penalty=10.0) -> TuningResult:
    """scipy's Nelder-Mead on the :func:`penalised` objective, the box as bounds, from the safe start.

    {params}    penalty : float
        See :func:`penalised` [cost units].
    {returns}"""
    from scipy.optimize import minimize

    obs, u0, unscale, d = _setup(evaluate, bounds, x0, budget, constraints, seed)
    stop = "budget"
    try:
        r = minimize(lambda u: penalised(obs.one(unscale(u)), obs.constraints, penalty),
                     np.full(d, 0.5) if u0 is None else u0, method="Nelder-Mead", bounds=[(0.0, 1.0)] * d,
                     options={"maxfev": obs.budget, "xatol": 1e-10, "fatol": 1e-12})
        stop = "budget" if obs.remaining == 0 else f"Nelder-Mead: {r.message}"
    except BudgetExhausted:
        pass
    return obs.result("Nelder-Mead", stop)


def differential_evolution(evaluate, bounds, x0=None, budget=30, constraints=None, seed=0) -> TuningResult:
    """scipy's differential evolution (population 5 d, Latin hypercube, no polish), constraints explicit.

    ``x0`` is one member of the Latin hypercube start.

    {params}    {returns}"""
    from scipy.optimize import differential_evolution as de

    obs, u0, unscale, d = _setup(evaluate, bounds, x0, budget, constraints, seed)
    ev = _cached(obs, unscale)
    stop = "budget"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")        # scipy warns about x0 / constraints handling
        try:
            r = de(lambda u: min(ev(u)["cost"], CAP), [(0.0, 1.0)] * d, constraints=_capped_constraints(ev, obs),
                   popsize=5, maxiter=10 ** 6, tol=0, seed=seed, x0=u0, polish=False, init="latinhypercube")
            stop = "budget" if obs.remaining == 0 else f"differential evolution: {r.message}"
        except BudgetExhausted:
            pass
    return obs.result("diff. evolution", stop)


def random_search(evaluate, bounds, x0=None, budget=30, constraints=None, seed=0, batch=1) -> TuningResult:
    """Random search: ``x0``, then gain sets drawn uniformly over the box.

    {params}    batch : int
        Gain sets per call of ``evaluate`` (the draws do not depend on it).
    {returns}"""
    obs, u0, unscale, d = _setup(evaluate, bounds, x0, budget, constraints, seed)
    batch = integer(batch, "batch", 1)
    rng = np.random.default_rng(seed)
    if u0 is not None:
        obs(unscale(u0)[None, :])
    while obs.remaining > 0:
        obs(unscale(rng.random((min(batch, obs.remaining), d))))
    return obs.result("random search", "budget")


_X0_DEFAULT = {"cobyqa": "default: the box centre.", "nelder_mead": "default: the box centre.",
               "differential_evolution": "replaces one member of the initial population; default none.",
               "random_search": "evaluated first; default none."}
_SEED = {"cobyqa": "Accepted for a uniform signature; COBYQA is deterministic.",
         "nelder_mead": "Accepted for a uniform signature; Nelder-Mead is deterministic.",
         "differential_evolution": "Seed of scipy's population (same seed, same run).",
         "random_search": "Seed of the draws (``numpy.random.default_rng(seed)``)."}
for _f in (cobyqa, nelder_mead, differential_evolution, random_search):
    _p = _PARAMS.replace("X0_DEFAULT", _X0_DEFAULT[_f.__name__]).replace("SEED_TEXT", _SEED[_f.__name__])
    _f.__doc__ = _f.__doc__.replace("{params}", _p.strip() + "\n").replace("{returns}", "\n    " + _RETURNS.strip())
del _f, _p

PEERS = {"COBYQA": cobyqa, "Nelder-Mead": nelder_mead, "diff. evolution": differential_evolution,
         "random search": random_search}


def run_peer(method, evaluate, bounds, x0=None, budget=30, constraints=None, seed=0) -> TuningResult:
    """Run the peer tuner named ``method`` (a key of :data:`PEERS`).

    Parameters
    ----------
    method : str
        ``"COBYQA"``, ``"Nelder-Mead"``, ``"diff. evolution"`` or ``"random search"``.
    evaluate : callable
        ``evaluate(gains (m, d)) -> {"cost": (m,), "<constraint>": (m,), ...}`` [their units].
    bounds : array_like, shape (d, 2)
        (low, high) per gain [gain units].
    x0 : array_like, shape (d,), optional
        Safe start [gain units].
    budget : int
        Most gain sets evaluated in total.
    constraints : dict, optional
        Upper bound per criterion name [its units].
    seed : int
        Seed of the stochastic methods.

    Returns
    -------
    TuningResult

    Raises
    ------
    ValueError
        Unknown ``method`` (the known ones listed), or any of the method's own errors.

    Notes
    -----
    Every method runs in the box scaled to [0, 1]^d.  Budget accounting is strict: a
    :class:`BudgetedEvaluate` passes at most ``budget`` gain sets to ``evaluate`` in total and
    stops the method when the budget is spent.  COBYQA and differential evolution ask for the
    cost and the constraints in separate calls at the same point; one evaluation (cached)
    answers both.  Values a method sees are capped at ``CAP`` = 1e3 (cost and each constraint;
    an unstable run's constraints count as ``CAP``), so scipy never meets ``inf``.

    Each method recommends its **best observed feasible** evaluation (feasible: finite cost and
    every constraint <= its bound, as observed), and the result carries that recommendation's
    cost after every evaluation (``best_cost``), the convergence trace of a benchmark.  If no
    evaluation was feasible the result says so (``feasible=False``) and recommends the
    least-violating one (:func:`ehatools.criteria.violation`).

    Bad input is a ``ValueError`` naming it: bounds not (d, 2) or low >= high, ``x0`` outside
    the bounds, a budget or seed that is not a positive / non-negative whole number, an unknown
    method, and ``evaluate`` returning missing keys, wrong lengths or NaN (the gain set named).
    """
    if method not in PEERS:
        raise ValueError(f"unknown peer method {method!r}; known: {list(PEERS)}")
    return PEERS[method](evaluate, bounds, x0=x0, budget=budget, constraints=constraints, seed=seed)
