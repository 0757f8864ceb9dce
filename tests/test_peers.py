"""ehatools.peers: the peer tuners under the budgeted evaluate contract.

A cheap known constrained problem: minimise |x - (1, 1, 1)|^2 subject to x1 + x2 + x3 <= 1.5
over [0, 2]^3 (optimum x = (0.5, 0.5, 0.5), J* = 0.75), unstable (cost inf) where x1 > 1.9;
the safe start (0.1, 0.1, 0.1) has cost 2.43.
"""

import numpy as np
import pytest

import ehatools as eha
from ehatools import peers

BOUNDS = [[0.0, 2.0]] * 3
X0 = [0.1, 0.1, 0.1]
LIMITS = {"sum": 1.5}
J_X0 = 2.43


def problem(g):
    g = np.atleast_2d(g)
    problem.sizes.append(len(g))
    cost = ((g - 1.0) ** 2).sum(axis=1)
    return {"cost": np.where(g[:, 0] > 1.9, np.inf, cost), "sum": g.sum(axis=1)}


def run(method, budget=40, seed=0, **kw):
    problem.sizes = []
    return peers.run_peer(method, problem, BOUNDS, x0=X0, budget=budget, constraints=LIMITS, seed=seed, **kw)


@pytest.mark.parametrize("method", list(peers.PEERS))
@pytest.mark.parametrize("budget", [1, 7, 40])
def test_budget_accounting(method, budget):
    r = run(method, budget=budget)
    assert sum(problem.sizes) == r.n_evaluations <= budget
    assert r.info["n_calls"] == len(problem.sizes)
    assert len(r.history) == len(r.history["best_cost"]) == len(r.details["best_row"]) == r.n_evaluations
    if method != "COBYQA":           # COBYQA may stop early on convergence
        assert r.n_evaluations == budget


def test_random_search_batches_do_not_change_the_draws():
    one = run("random search", budget=23)
    problem.sizes = []
    five = peers.random_search(problem, BOUNDS, x0=X0, budget=23, constraints=LIMITS, seed=0, batch=5)
    assert problem.sizes == [1, 5, 5, 5, 5, 2] and sum(problem.sizes) == 23
    np.testing.assert_array_equal(one.history[["Kp", "Ki", "Kd"]].to_numpy(), five.history[["Kp", "Ki", "Kd"]].to_numpy())


@pytest.mark.parametrize("method", list(peers.PEERS))
def test_strategy_does_not_depend_on_the_budget(method):
    # bench_tuners reads one long run at n = 10, 20, 30, 50: its first n evaluations must be
    # those of a run with budget n
    short, long = run(method, budget=15, seed=2), run(method, budget=40, seed=2)
    n = short.n_evaluations
    np.testing.assert_array_equal(short.history[["Kp", "Ki", "Kd"]].to_numpy(), long.history[["Kp", "Ki", "Kd"]].iloc[:n].to_numpy())
    np.testing.assert_array_equal(short.details["best_row"], long.details["best_row"][:n])


@pytest.mark.parametrize("method", list(peers.PEERS))
def test_determinism_per_seed(method):
    a, b = run(method, seed=3), run(method, seed=3)
    np.testing.assert_array_equal(a.history[["Kp", "Ki", "Kd"]].to_numpy(), b.history[["Kp", "Ki", "Kd"]].to_numpy())
    np.testing.assert_array_equal(a.history["best_cost"], b.history["best_cost"])
    if method in ("diff. evolution", "random search"):
        c = run(method, seed=4)
        assert not np.array_equal(a.history[["Kp", "Ki", "Kd"]].to_numpy(), c.history[["Kp", "Ki", "Kd"]].to_numpy())


@pytest.mark.parametrize("method, within", [("COBYQA", 1.01), ("Nelder-Mead", 1.5), ("diff. evolution", 2.0),
                                            ("random search", 2.0)])
def test_each_method_improves_on_the_safe_start(method, within):
    r = run(method, budget=60)
    assert r.feasible and r.values["sum"] <= LIMITS["sum"]
    assert r.cost < J_X0 and r.cost <= within * 0.75
    assert r.cost >= 0.75 - 1e-6                      # nothing beats the constrained optimum
    # the trace: non-increasing, ends at the recommendation, starts at the first feasible cost
    t = r.history["best_cost"].to_numpy()
    assert np.all(np.diff(t[np.isfinite(t)]) <= 0) and t[-1] == r.cost
    h = r.history
    assert h.loc[r.details["best_row"].iloc[-1], "feasible"] and h.loc[r.details["best_row"].iloc[-1], "cost"] == r.cost
    assert np.allclose(r.gains, h.loc[r.details["best_row"].iloc[-1], ["Kp", "Ki", "Kd"]].to_numpy(float))


def test_cobyqa_reaches_the_known_optimum():
    r = run("COBYQA", budget=60)
    np.testing.assert_allclose(r.gains, 0.5, atol=1e-3)


def test_unstable_runs_are_counted_and_never_recommended():
    r = peers.random_search(problem, BOUNDS, budget=200, constraints=LIMITS, seed=1)
    assert r.n_unstable == int((~np.isfinite(r.history["cost"])).sum()) > 0
    assert r.n_infeasible == int((np.isfinite(r.history["cost"]) & ~r.history["feasible"]).sum())
    assert np.isfinite(r.cost) and r.feasible


def test_no_feasible_point_says_so():
    r = peers.random_search(problem, BOUNDS, budget=10, constraints={"sum": -1.0}, seed=0)
    assert not r.feasible and "no evaluated gain set was feasible" in r.stop_reason
    assert np.all(np.isinf(r.history["best_cost"])) and np.all(r.details["best_row"] == -1)
    v = r.details["violation"].to_numpy()
    assert r.cost == r.history["cost"].to_numpy()[int(np.argmin(v))]


def test_penalised():
    c = {"overshoot": 5.0, "Ms": 1.6}
    assert peers.penalised({"cost": 0.07, "overshoot": 4.0, "Ms": 1.5}, c) == 0.07
    # 10 (1 + v), v = (6 - 5)/5 + (2 - 1.6)/1.6
    assert peers.penalised({"cost": 0.07, "overshoot": 6.0, "Ms": 2.0}, c) == pytest.approx(10 * (1 + 0.2 + 0.25))
    assert peers.penalised({"cost": np.inf, "overshoot": np.nan, "Ms": np.nan}, c) == 10 * (1 + peers.CAP)


def test_budgeted_evaluate_stops_at_the_budget():
    problem.sizes = []
    obs = peers.BudgetedEvaluate(problem, 5, LIMITS)
    assert len(obs(np.ones((3, 3)))["cost"]) == 3
    assert len(obs(np.ones((4, 3)))["cost"]) == 2          # cut to the remaining budget
    with pytest.raises(peers.BudgetExhausted):
        obs(np.ones((1, 3)))
    assert problem.sizes == [3, 2] and obs.remaining == 0


@pytest.mark.parametrize("kw, match", [
    (dict(bounds=[[0, 1], [0, 1]]), None),                                   # d = 2 is fine: a control case
    (dict(bounds=[[1, 0]] * 3), "low < high"),
    (dict(bounds=[0, 1, 2]), "shape"),
    (dict(x0=[5.0, 0.1, 0.1]), "outside bounds"),
    (dict(x0=[0.1, 0.1]), "x0 must be 3"),
    (dict(budget=0), "budget must be >= 1"),
    (dict(budget=2.5), "budget must be a whole number"),
    (dict(seed=-1), "seed must be >= 0"),
    (dict(constraints={"sum": np.nan}), "must be finite"),
    (dict(constraints={"cost": 1.0}), "other than 'cost'"),
])
def test_bad_input(kw, match):
    args = dict(bounds=BOUNDS, x0=X0, budget=5, constraints=LIMITS, seed=0) | kw
    if args["bounds"] == [[0, 1], [0, 1]]:
        args["x0"] = None
        r = peers.random_search(lambda g: {"cost": g.sum(1), "sum": g.sum(1)}, **args)
        assert r.n_evaluations == 5
        return
    with pytest.raises(ValueError, match=match):
        peers.random_search(problem, **args)


@pytest.mark.parametrize("bad, match", [
    (lambda g: {"cost": g.sum(1)}, r"no \['sum'\]"),
    (lambda g: {"cost": g.sum(1)[:-1], "sum": g.sum(1)}, "values of 'cost'"),
    (lambda g: {"cost": np.full(len(g), np.nan), "sum": g.sum(1)}, "gain set"),
    (lambda g: {"cost": g.sum(1), "sum": np.full(len(g), np.nan)}, "NaN for 'sum'"),
])
@pytest.mark.parametrize("method", list(peers.PEERS))
def test_bad_evaluate_names_the_gain_set(bad, match, method):
    with pytest.raises(ValueError, match=match):
        peers.run_peer(method, bad, BOUNDS, x0=X0, budget=5, constraints=LIMITS)


def test_unknown_method():
    with pytest.raises(ValueError, match="unknown peer method 'BFGS'"):
        peers.run_peer("BFGS", problem, BOUNDS)


def test_same_contract_as_tune_adaptive_on_the_model():
    """The evaluator of the identified model feeds both tune_adaptive and the peers."""
    model = eha.paper.eq18_tf()
    ev = eha.evaluator(model, "step_ise", {"overshoot": 5.0, "Ms": 1.6}, duration=10.0)
    box = [[0.1, 6.0], [0.0, 1.0], [0.0, 0.3]]
    x0 = eha.paper.TABLE2["sine"]
    r = peers.cobyqa(ev, box, x0=x0, budget=20, constraints=ev.constraints)
    a = eha.tune_adaptive(ev, box, x0=x0, budget=10, constraints=ev.constraints)
    assert ev.n_evaluations == r.n_evaluations + a.n_evaluations
    assert r.feasible and r.cost <= r.history["best_cost"].iloc[0]
