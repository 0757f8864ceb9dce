"""PID tuning with an RBF metamodel: the paper's Steps 1-7.

- Step 1: define the initial design space D (Table 1).
- Steps 2-3: evaluate the ISE of every configuration of D (the target set T').
- Step 4: fit the RBF network (:class:`ehatools.rbf.RBFNetwork`) to (D, T').
- Step 5: evaluate the network on the larger space D'.
- Step 6: take the gains minimising the network output and verify them by a simulation
  (or an experiment).
- Step 7: repeat around the best gains found until the verified ISE stops improving.

Step 7 here: both spaces are re-centred on the best verified gains, keeping their
grid sizes; along an axis where the pick lies inside D' the range is shrunk by
``shrink``; along an axis where the pick sits on D''s boundary (the optimum may
lie beyond it) the range keeps its width and moves with the pick -- but only
within ``bounds``: by default the box of D', so that Step 7 zooms in on the
engineer's space and never wanders off to gains nobody asked for; ``bounds=None``
lets it walk out of D' (where, for ISE alone, stiffer loops keep winning).  Gains
stay >= 0.  The loop stops when a round's verified ISE is not better than the best
so far by a relative ``tol``, or after ``max_rounds`` rounds.

The plant evaluations are the linear batch simulation of
:func:`ehatools.closedloop.sweep` by default; an ``evaluate(gains) -> {"cost": ...}``
(an :class:`ehatools.evaluate.Evaluator`, e.g. rig experiments) replaces it.
The rounds are plotted by :func:`ehatools.plots.plot_tuning`.

Constrained design (``constraints=`` and/or ``cost=``): any criterion of
:data:`ehatools.criteria.CRITERIA` can be the cost and any can carry an upper bound
(e.g. step ISE subject to overshoot <= 5 %, Ms <= 1.6, peak |u| <= 10 V).  Each round fits
one RBF metamodel to the cost AND one per constraint, on the evaluated points of D with
finite values (a metamodel per constraint, not a penalty: the bounds stay hard).  The pick is
the least predicted cost among the points of D' *predicted* feasible (all constraint
metamodels within their bounds); if none is, the point of least predicted relative violation
is verified instead.  Feasibility is then judged only on EVALUATED values: the result is the
best evaluated point (training or verified pick) that meets every bound, Step 7 re-centres on
it, and the rounds stop when its cost stops improving by ``tol``.  If no evaluated point is
feasible the result says so (``feasible=False``, and its ``stop_reason``) and returns the least
violating point -- never a silently infeasible pick.
"""

from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass

import numpy as np

from ._checks import box_bounds, integer
from .closedloop import sweep
from .criteria import criteria_units, violation, violation_of
from .design import DesignSpace, propose_space
from .evaluate import Evaluator, TuningResult, evaluator, parse_evaluation, resolve, tuning_result
from .rbf import RBFNetwork

__all__ = ["tune", "RoundResult", "refine_space"]


@dataclass(frozen=True)
class RoundResult:
    """One pass of Steps 1-6.

    Attributes
    ----------
    index : int
        Round number (1 = the paper's single pass), as in the history's ``round``.
    space, large_space : DesignSpace
        D and D' of this round.
    rbf : RBFNetwork
        The fitted network.
    pick : numpy.ndarray, shape (3,)
        Gains minimising the network over D' (Kp [V/cm], Ki [V/(cm s)], Kd [V s/cm]).
    predicted : float
        The network's ISE at ``pick`` [cm² s].
    verified : float
        The evaluated ISE at ``pick`` [cm² s].
    train_best, train_best_ise : numpy.ndarray, float
        Best configuration of D by evaluation and its ISE [cm² s].
    n_unstable : int
        Configurations of D with infinite ISE (left out of the fit).
    """

    index: int
    space: DesignSpace
    large_space: DesignSpace
    rbf: RBFNetwork
    pick: np.ndarray
    predicted: float
    verified: float
    train_best: np.ndarray
    train_best_ise: float
    n_unstable: int


def refine_space(space, centre, shrink=0.5, boundary=None, name=None, bounds=None):
    """A design space of the same grid size, re-centred on ``centre``.

    Parameters
    ----------
    space : DesignSpace
        Space to refine.
    centre : array_like, shape (3,)
        New centre (Kp [V/cm], Ki [V/(cm s)], Kd [V s/cm]).
    shrink : float
        Width factor (0 < shrink <= 1) for the axes not flagged in ``boundary``.
    boundary : array_like of bool, shape (3,), optional
        Axes whose width is kept (the centre lies on the boundary of the space searched).
    name : str, optional
        Name of the new space.
    bounds : array_like, shape (3, 2), optional
        Lowest and highest allowed value per axis (same units as the gains); each axis is
        shifted (and, if wider than the bounds, narrowed) to stay inside.

    Returns
    -------
    DesignSpace
        Per axis ``linspace(c - w/2, c + w/2, n)`` shifted up if needed so that all gains
        are >= 0 and inside ``bounds`` (an axis with a single value keeps it at ``c``).
    """
    if not 0 < shrink <= 1:
        raise ValueError(f"shrink must be in (0, 1], got {shrink}")
    c = np.asarray(centre, dtype=float).ravel()
    if c.size != 3 or not np.all(np.isfinite(c)):
        raise ValueError(f"centre must be 3 finite gains (Kp, Ki, Kd), got {centre!r}")
    boundary = np.zeros(3, bool) if boundary is None else np.asarray(boundary, bool)
    box = _check_bounds(bounds)
    axes = []
    for j, v in enumerate((space.kp, space.ki, space.kd)):
        bmin, bmax = max(box[j, 0], 0.0), box[j, 1]
        if v.size == 1:
            axes.append(np.array([min(max(c[j], bmin), bmax)]))
            continue
        w = min((v.max() - v.min()) * (1.0 if boundary[j] else shrink), bmax - bmin)
        lo = min(max(c[j] - w / 2, bmin), bmax - w)
        axes.append(np.linspace(lo, lo + w, v.size))
    kp, ki, kd = axes
    return DesignSpace(kp_spec=kp, ki_spec=ki, kd_spec=kd, name=name or f"refined {space.name}")


def _check_bounds(bounds):
    if bounds is None:
        return np.array([[0.0, np.inf]] * 3)
    return box_bounds(bounds, "bounds", d=3, open_high=True)


def _box(space):
    return np.array([[v.min(), v.max()] for v in (space.kp, space.ki, space.kd)])


def _on_boundary(space, g, rtol=1e-9):
    out = []
    for v, x in zip((space.kp, space.ki, space.kd), g):
        tol = rtol * max(abs(v).max(), 1e-300)
        out.append(v.size > 1 and (abs(x - v.min()) <= tol or abs(x - v.max()) <= tol))
    return np.array(out)


def _spaces(plant, space, large_space):
    """(D, D'): as given, or proposed around SIMC from the plant (:func:`ehatools.design.propose_space`)."""
    if space is None and large_space is None:
        if plant is None:
            raise ValueError("tune: give space= and large_space= (e.g. eha.paper.D, eha.paper.D_LARGE), "
                             "or a plant to propose them from (eha.propose_space)")
        proposal = propose_space(plant)
        return proposal.space, proposal.large_space
    if space is None or large_space is None:
        raise ValueError("tune: give both space= and large_space= (D and D'), or neither to propose them "
                         "from the plant")
    return space, large_space


def _sweep_evaluator(plant, reference, sim_kw):
    """The unconstrained default: the ISE of :func:`ehatools.closedloop.sweep`."""
    sim_kw.setdefault("step_info", False)
    name = f"{reference}_ise" if isinstance(reference, str) else "ise"
    def cost(g):
        table = sweep(plant, g, reference=reference, **sim_kw)
        return {"cost": table[table.settings["reference"] + "_ise"]}

    return Evaluator(cost, name, None, criteria_units(plant, "step_ise"))


def tune(plant=None, space=None, large_space=None, reference="step", rbf=None, refine=True, max_rounds=10,
         shrink=0.5, tol=1e-3, evaluate=None, bounds="large_space", constraints=None, cost=None,
         **sim_kw) -> TuningResult:
    """Tune a PID with the RBF metamodel (Steps 1-7).

    Parameters
    ----------
    plant : control.TransferFunction or object with ``to_tf()``, optional
        Discrete plant [V] -> [cm]; needed unless ``evaluate`` is given.
    space, large_space : DesignSpace, optional
        Initial space D (evaluated) and large space D' (metamodel only), e.g. the paper's
        Table 1 (``eha.paper.D``, ``eha.paper.D_LARGE``).  Neither given: both proposed from
        the plant around its SIMC tuning (:func:`ehatools.design.propose_space`).
    reference : {"step", "sine"} or array_like
        Reference of the simulations (see :func:`ehatools.closedloop.make_reference`).
    rbf : RBFNetwork, optional
        Template network, copied and fitted in each round; default
        :meth:`RBFNetwork.scaled` (min-max scaled inputs, spread by leave-one-out).
        ``eha.paper.rbf_network()`` gives the paper's settings.
    refine : bool
        Do Step 7 (False: the paper's single pass).
    max_rounds : int
        Upper bound on the number of rounds.
    shrink : float
        Range factor per round for axes where the pick lies inside D' (see module docstring).
    tol : float
        Relative improvement of the verified cost required to go on.
    evaluate : Evaluator or callable, optional
        ``evaluate(gains (m, 3)) -> {"cost": (m,), "<constraint>": (m,), ...}`` [criterion units],
        replacing the linear simulation (inf cost for an unstable run; NaN raises ValueError).
        An :class:`ehatools.evaluate.Evaluator` brings its cost name and constraints.
    bounds : "large_space", None or array_like, shape (3, 2)
        Where Step 7 may go.  ``"large_space"`` (default): refinement zooms in *inside*
        the box of D' (the engineer's space; on a real rig nothing should wander off to
        gains nobody asked for).  None: an axis whose pick lies on the edge of D' moves
        on with the pick, so the search can leave D' (gains stay >= 0).  An array gives
        (low, high) per gain.
    constraints : dict, optional
        Upper bounds ``{criterion: bound}`` (:data:`ehatools.criteria.CRITERIA`, their units),
        e.g. ``{"overshoot": 5.0, "Ms": 1.6}``; see the module docstring.  Default: those of an
        :class:`~ehatools.evaluate.Evaluator` ``evaluate`` (others than its: ValueError).
    cost : str, optional
        Criterion to minimise in the constrained design (default ``f"{reference}_ise"``).
    **sim_kw
        Passed to :func:`ehatools.closedloop.sweep` (``duration``, ``u_limits``,
        ``derivative``, ``N``, the set-point weights ``b``, ``c``, ``amplitude``, ``frequency`` ...);
        constrained design:
        :func:`ehatools.evaluate.evaluate_criteria` settings (``duration``, ``derivative``, ``N``, ...).

    Returns
    -------
    TuningResult
        ``info``: ``rounds`` (the :class:`RoundResult` of every round), ``source`` ("rbf pick",
        "training point" or "least violating"), ``rbf_gains`` and ``rbf_cost`` (the best verified
        RBF pick); ``details``: ``predicted cost`` (the round's network) per evaluation; ``kind``: "train" or "verify".

    Raises
    ------
    ValueError
        No plant and no ``evaluate``; no spaces and no plant; simulation options with a custom
        ``evaluate``; bad ``bounds`` or ``max_rounds``; ``evaluate`` returning no mapping, the
        wrong number of values or a NaN (the gain set is named); constraints that disagree with
        the evaluator's; fewer than 2 finite costs in a round.

    Examples
    --------
    The paper's single pass (Steps 1-6) on small spaces:

    >>> import ehatools as eha
    >>> small = eha.DesignSpace(kp_spec=(0.5, 0.1, 0.9), ki_spec=[0.05, 0.07], kd_spec=[0.001, 0.005])
    >>> large = eha.DesignSpace(kp_spec=(0.5, 0.05, 0.9), ki_spec=(0.05, 0.01, 0.07),
    ...                         kd_spec=(0.001, 0.002, 0.005))
    >>> result = eha.tune(eha.paper.eq18_tf(), space=small, large_space=large, refine=False)
    >>> result.gains.round(4).tolist(), round(result.cost, 4), result.info["source"]
    ([0.9, 0.05, 0.005], 0.1026, 'training point')
    """
    space, large_space = _spaces(plant, space, large_space)
    constrained = constraints is not None or cost is not None or (
        isinstance(evaluate, Evaluator) and bool(evaluate.constraints))
    if evaluate is None:
        if plant is None:
            raise ValueError("tune: give a plant or an evaluate(gains) callable")
        if constrained:
            if not isinstance(reference, str):
                raise ValueError("tune: constrained design needs reference 'step' or 'sine' (or give cost=)")
            evaluate = evaluator(plant, cost=cost or f"{reference}_ise", constraints=constraints, **sim_kw)
        else:
            evaluate = _sweep_evaluator(plant, reference, sim_kw)
    elif sim_kw:
        raise ValueError(f"tune: simulation options {sorted(sim_kw)} have no effect with a custom evaluate")
    cost_name, cons, units = resolve(evaluate, constraints, cost, "tune")
    template = RBFNetwork.scaled() if rbf is None else rbf
    box = _box(large_space) if isinstance(bounds, str) and bounds == "large_space" else _check_bounds(bounds)
    max_rounds = integer(max_rounds, "max_rounds", minimum=1)
    rows, rounds, stop, best = _rounds(evaluate, cons, space, large_space, template, refine, max_rounds, shrink, tol,
                                       box, cost_name, constrained)
    if not refine and stop == "max_rounds":
        stop = "single pass"
    col = {k: np.concatenate([r[k] for r in rows]) for k in rows[0]}
    res = tuning_result(col["gains"], col["cost"], col["values"], cons, col["round"], col["role"], stop,
                        cost_name, units, details={"predicted cost": col["predicted"]})
    source = ("least violating" if not res.feasible else "rbf pick" if col["role"][res.row] == "verify"
              else "training point")
    info = {"rounds": tuple(rounds), "source": source, "rbf_gains": np.asarray(best.gains, float),
            "rbf_cost": float(best.cost)}
    return dataclasses.replace(res, info=info)


@dataclass(frozen=True)
class _Pick:
    """An evaluated gain set and its observed cost."""

    cost: float
    gains: np.ndarray | None


def _log(G, cost, values, r, role, predicted):
    """One round's rows of the evaluation log."""
    m = G.shape[0]
    return {"gains": G, "cost": cost, "values": values, "round": np.full(m, r + 1), "role": np.full(m, role),
            "predicted": np.asarray(predicted, float)}


def _edge(Dl, centre, box):
    """Axes along which Step 7 moves on: the centre on the edge of D', unless that edge is the bound."""
    return _on_boundary(Dl, centre) & ~np.isclose(centre, box[:, 0], rtol=1e-9, atol=0) \
        & ~np.isclose(centre, box[:, 1], rtol=1e-9, atol=0)


def _too_few_finite(r, D, ok, cost_name):
    """The message of a round whose space has fewer than 2 finite costs (nothing to fit a metamodel to)."""
    label = f"the space {D.name!r}" if D.name else "the space"
    return (f"round {r + 1}: only {int(ok.sum())} of the {ok.size} gain sets of {label} have a finite "
            f"{cost_name!r} ({int((~ok).sum())} unstable or failed): no metamodel can be fitted; choose a space "
            "of stabilising gains (eha.propose_space)")


def _rounds(evaluate, cons, D, Dl, template, refine, max_rounds, shrink, tol, box, cost_name, constrained):
    """Steps 1-7 with a cost metamodel and one metamodel per constraint (none without constraints).

    Step 7 re-centres on the best verified RBF pick, or, in the constrained design, on the best
    feasible evaluated point, training points included (the least violating one while none is
    feasible; module docstring).

    Returns
    -------
    rows : list of dict
        The evaluation log, two parts per round (:func:`_log`).
    rounds : list of RoundResult
    stop : str
        Why the rounds stopped.
    best_pick : _Pick
        The best feasible verified RBF pick (the first round's pick, cost inf, if none is).
    """
    names = list(cons)
    bounds = np.array([cons[k] for k in names])

    def run(g):
        g = np.atleast_2d(np.asarray(g, dtype=float))
        c, V = parse_evaluation(evaluate(g), g, names)
        return c, V, violation_of(c, V, cons)

    rows, rounds = [], []
    centre_on = None             # the point Step 7 re-centres on: the best feasible one so far
    best_pick = _Pick(np.inf, None)
    stop = "max_rounds"
    for r in range(int(max_rounds) if refine else 1):
        G = D.gains
        c, V, viol = run(G)
        ok = np.isfinite(c)
        if ok.sum() < 2:
            raise ValueError(_too_few_finite(r, D, ok, cost_name))
        net = copy.deepcopy(template).fit(G[ok], c[ok])
        pred_c = net.predict(Dl.gains)
        pred_v = np.zeros((len(Dl.gains), len(names)))
        for j in range(len(names)):
            okj = ok & np.isfinite(V[:, j])
            if okj.sum() >= 2:
                pred_v[:, j] = copy.deepcopy(template).fit(G[okj], V[okj, j]).predict(Dl.gains)
            else:
                pred_v[:, j] = np.inf
        pred_feas = (pred_v <= bounds).all(axis=1)
        if pred_feas.any():
            k = int(np.argmin(np.where(pred_feas, pred_c, np.inf)))
        else:
            k = int(np.argmin(violation(dict(zip(names, pred_v.T)), cons)))
        pick = Dl.gains[k].copy()
        cv, Vv, violv = run(pick)
        feas_train = ok & (viol == 0)
        pick_feas = bool(np.isfinite(cv[0]) and violv[0] == 0)
        rows.append(_log(G, c, V, r, "train", net.predict(G)))
        rows.append(_log(pick[None, :], cv, Vv, r, "verify", [pred_c[k]]))
        if pick_feas and cv[0] < best_pick.cost:
            best_pick = _Pick(float(cv[0]), pick)
        ib = int(np.argmin(np.where(feas_train, c, np.inf)))
        rounds.append(RoundResult(r + 1, D, Dl, net, pick, float(pred_c[k]), float(cv[0]), G[ib].copy(),
                                  float(c[ib]) if feas_train[ib] else float("inf"), int((~ok).sum())))
        # this round's candidates for Step 7's centre: the feasible evaluated points (constrained) or the pick
        cand_c = np.r_[np.where(feas_train, c, np.inf) if constrained else [], cv[0] if pick_feas else np.inf]
        cand_g = np.vstack([G, pick]) if constrained else pick[None, :]
        i = int(np.argmin(cand_c))
        prev = np.inf if centre_on is None else centre_on.cost
        improved = cand_c[i] < prev * (1 - tol) if np.isfinite(prev) else np.isfinite(cand_c[i])
        if np.isfinite(cand_c[i]) and cand_c[i] < prev:
            centre_on = _Pick(float(cand_c[i]), cand_g[i].copy())
        if r > 0 and not improved:
            stop = "no improvement"
            break
        if centre_on is not None:
            centre = centre_on.gains
        elif constrained:        # no feasible point yet: re-centre on the least violating evaluated point
            centre = cand_g[int(np.argmin(np.r_[viol, violv[0]]))]
        else:
            stop = "no stable pick"
            break
        edge = _edge(Dl, centre, box)
        D = refine_space(D, centre, shrink, edge, name=f"D round {r + 2}", bounds=box)
        Dl = refine_space(Dl, centre, shrink, edge, name=f"D' round {r + 2}", bounds=box)
    if best_pick.gains is None:
        best_pick = _Pick(float("inf"), rounds[0].pick)
    return rows, rounds, stop, best_pick
