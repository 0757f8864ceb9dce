"""tune_adaptive: budget accounting, bad input, determinism, the surrogate, known constrained problems."""

import warnings

import numpy as np
import pytest
from scipy.interpolate import RBFInterpolator

import ehatools as eha
from ehatools.adaptive import AdaptiveTuner, CubicRBF, tune_adaptive
from ehatools.margins import loop_margins

BOX = np.array([[0.0, 1.0]] * 3)


class Counter:
    """A cheap constrained problem: min sum (x - 0.8)^2 s.t. x0 + x1 + x2 <= 1.5.

    Optimum on the constraint boundary at (0.5, 0.5, 0.5), f* = 0.27."""

    def __init__(self):
        self.calls, self.n = 0, 0

    def __call__(self, g):
        g = np.asarray(g, float)
        self.calls += 1
        self.n += len(g)
        return {"cost": np.sum((g - 0.8) ** 2, axis=1), "total": g.sum(axis=1)}


@pytest.mark.parametrize("batch, budget", [(1, 17), (4, 23), (5, 25)])
def test_budget_is_never_exceeded(batch, budget):
    ev = Counter()
    res = tune_adaptive(ev, BOX, x0=(0.2, 0.2, 0.2), budget=budget, constraints={"total": 1.5}, batch=batch)
    assert ev.n == budget == res.n_evaluations == len(res.history)
    assert res.n_rounds == ev.calls == 1 + int(np.ceil((budget - 5) / batch))   # initial design of d + 2 = 5
    assert res.history["round"].max() == res.n_rounds
    assert res.stop_reason.startswith("budget")


def test_evaluated_are_the_gain_sets_evaluate_received():
    seen = []

    def ev(g):
        seen.append(np.array(g))
        return Counter()(g)
    res = tune_adaptive(ev, BOX, x0=(0.2, 0.2, 0.2), budget=14, constraints={"total": 1.5}, batch=3)
    np.testing.assert_array_equal(res.evaluated, np.vstack(seen))
    np.testing.assert_array_equal(res.evaluated, res.history[["Kp", "Ki", "Kd"]].to_numpy())


def test_solves_a_cheap_constrained_problem():
    res = tune_adaptive(Counter(), BOX, x0=(0.2, 0.2, 0.2), budget=40, constraints={"total": 1.5}, seed=3)
    assert res.feasible and res.values["total"] <= 1.5
    assert res.cost == pytest.approx(0.27, rel=0.01)
    np.testing.assert_allclose(res.gains, 0.5, atol=0.03)
    h = res.history
    assert h["feasible"].iloc[res.details["best_row"].iloc[-1]]
    # the best-cost column is the recommendation's observed cost and never increases (noiseless)
    assert np.all(np.diff(h["best_cost"].to_numpy()) <= 0)


def test_without_x0_uses_a_global_design():
    res = tune_adaptive(Counter(), BOX, budget=30, constraints={"total": 1.5})
    assert (res.history["kind"] == "initial").sum() == 8     # 2 (d + 1)
    assert res.feasible and res.cost < 0.3


@pytest.mark.parametrize("noise", [False, True])
def test_strategy_does_not_depend_on_the_budget(noise):
    # a long run's first n evaluations are those of a run with budget n (bench_tuners relies on it)
    kw = dict(x0=(0.2, 0.2, 0.2), constraints={"total": 1.5}, seed=1, noise=noise)
    short = tune_adaptive(Counter(), BOX, budget=18, **kw).history
    long = tune_adaptive(Counter(), BOX, budget=35, **kw).history
    assert short.equals(long.iloc[:18])


def test_same_seed_same_run_other_seed_other_run():
    kw = dict(x0=(0.2, 0.2, 0.2), budget=20, constraints={"total": 1.5}, batch=2)
    a = tune_adaptive(Counter(), BOX, seed=5, **kw).history
    b = tune_adaptive(Counter(), BOX, seed=5, **kw).history
    c = tune_adaptive(Counter(), BOX, seed=6, **kw).history
    assert a.equals(b)
    assert not a.equals(c)


def test_eq18_constrained_optimum_with_few_unstable_trials():
    """The benchmark problem on eq. (18): min step ISE s.t. overshoot <= 5 %, Ms <= 1.6; J* = 0.081385 cm² s."""
    P = eha.paper.eq18_tf()

    def ev(g):
        r = eha.sweep(P, g, step_info=True)
        m = loop_margins(P, g)
        return {"cost": r["step_ise"], "overshoot": r["overshoot"], "Ms": m.Ms}   # inf where unstable

    res = tune_adaptive(ev, [[0.1, 6], [0, 1], [0, 0.3]], x0=eha.paper.TABLE2["sine"], budget=30,
                        constraints={"overshoot": 5.0, "Ms": 1.6}, seed=0)
    assert res.feasible and res.values["overshoot"] <= 5.0 and res.values["Ms"] <= 1.6
    assert (res.cost - 0.081385) / 0.081385 < 0.02
    assert res.n_unstable / res.n_evaluations < 0.1
    # counts agree with the history
    h = res.history
    assert res.n_unstable == int((~np.isfinite(h["cost"])).sum())
    assert res.n_infeasible == int((np.isfinite(h["cost"]) & ~h["feasible"]).sum())


def test_all_infeasible_says_so_with_the_least_violating_point():
    with pytest.warns(UserWarning, match="not feasible"):
        res = tune_adaptive(Counter(), BOX, x0=(0.2, 0.2, 0.2), budget=12, constraints={"total": -1.0})
    assert not res.feasible
    assert "no evaluated gain set was feasible" in res.stop_reason
    h = res.history
    assert res.gains.tolist() == h.loc[res.details["violation"].idxmin(), ["Kp", "Ki", "Kd"]].tolist()


def test_infeasible_x0_warns_with_the_measured_violation():
    with pytest.warns(UserWarning, match=r"x0 = .* is not feasible: total = 2\.4 > 1\.5"):
        tune_adaptive(Counter(), BOX, x0=(0.8, 0.8, 0.8), budget=8, constraints={"total": 1.5})


def test_unstable_x0_warns():
    def ev(g):
        return {"cost": np.full(len(g), np.inf)}
    with pytest.warns(UserWarning, match="unstable"):
        res = tune_adaptive(ev, BOX, x0=(0.5, 0.5, 0.5), budget=6)
    assert res.n_unstable == 6 and not res.feasible


@pytest.mark.parametrize("kw, match", [
    (dict(x0=(0.5, 1.5, 0.5)), r"outside bounds on gain\(s\) \[1\]"),
    (dict(x0=(0.5, 0.5)), "x0 must be 3 finite gains"),
    (dict(budget=4), "smaller than the initial design of 5"),
    (dict(budget=4.5), "smaller than the initial design|budget"),
    (dict(batch=0), "batch must be >= 1"),
    (dict(constraints={"total": np.nan}), "constraint 'total': bound must be finite"),
    (dict(constraints={"cost": 1.0}), "other than 'cost'"),
])
def test_bad_arguments(kw, match):
    args = dict(x0=(0.2, 0.2, 0.2), budget=10, constraints={"total": 1.5})
    args.update(kw)
    with pytest.raises(ValueError, match=match):
        tune_adaptive(Counter(), BOX, **args)


@pytest.mark.parametrize("bounds", [[[0, 1, 2]] * 3, [[0, 1], [1, 1], [0, 1]], [[0, np.inf]] * 3, [0, 1]])
def test_bad_bounds(bounds):
    with pytest.raises(ValueError, match="bounds"):
        tune_adaptive(Counter(), bounds)


def test_budget_smaller_than_global_design():
    with pytest.raises(ValueError, match="initial design of 8"):
        tune_adaptive(Counter(), BOX, budget=7)


def _broken(kind):
    def ev(g):
        out = {"cost": np.sum(g ** 2, axis=1), "total": g.sum(axis=1)}
        if kind == "key":
            del out["total"]
        elif kind == "length":
            out["cost"] = out["cost"][:-1]
        elif kind == "nan cost":
            out["cost"][1] = np.nan
        elif kind == "nan constraint":
            out["total"][2] = np.nan
        elif kind == "not a mapping":
            out = out["cost"]
        return out
    return ev


@pytest.mark.parametrize("kind, match", [
    ("key", r"no \['total'\] for the gain sets starting \[0\.2, 0\.2, 0\.2\]"),
    ("length", r"4 values of 'cost' for 5 gain sets \(starting \[0\.2, 0\.2, 0\.2\]\)"),
    ("not a mapping", "must return a mapping"),
])
def test_bad_evaluate_names_the_gain_set(kind, match):
    with pytest.raises(ValueError, match=match):
        tune_adaptive(_broken(kind), BOX, x0=(0.2, 0.2, 0.2), budget=10, constraints={"total": 1.5})


@pytest.mark.parametrize("kind, reason", [("nan cost", "evaluate returned NaN cost"),
                                          ("nan constraint", "evaluate returned NaN for 'total'")])
def test_nan_is_a_failed_experiment_not_a_stop(kind, reason):
    res = tune_adaptive(_broken(kind), BOX, x0=(0.2, 0.2, 0.2), budget=10, constraints={"total": 1.5})
    h = res.history
    assert res.n_evaluations == 10 and (res.details["failed"] == reason).sum() == 1     # in the initial design
    assert res.n_failed == (res.details["failed"] != "").sum()     # later rounds of 1 raise IndexError: failed too
    assert np.isinf(h.loc[res.details["failed"] != "", "cost"]).all()


def test_noise_recommends_by_the_smoothed_mean():
    """With noise a lucky observation should not win: the smoothed mean decides, and the pick
    is still feasible by its observation."""
    rng = np.random.default_rng(0)

    def ev(g):
        f = np.sum((g - 0.8) ** 2, axis=1) + 0.02 * rng.standard_normal(len(g))
        return {"cost": f, "total": g.sum(axis=1)}

    res = tune_adaptive(ev, BOX, x0=(0.2, 0.2, 0.2), budget=40, constraints={"total": 1.5}, noise=True, seed=1)
    h = res.history
    assert res.feasible and res.values["total"] <= 1.5
    row = res.details["best_row"].iloc[-1]
    assert res.cost == h["cost"].iloc[row]
    true = np.sum((res.gains - 0.8) ** 2)
    assert true < 0.27 * 1.1
    assert res.info["predicted_cost"] != pytest.approx(res.cost, abs=1e-12)   # smoothed, not interpolating


def test_ask_tell_matches_tune_adaptive():
    ev = Counter()
    t = AdaptiveTuner(BOX, x0=(0.2, 0.2, 0.2), constraints={"total": 1.5}, seed=2)
    while len(t.F) < 15:
        g = t.ask(1)
        t.tell(g, ev(g))
    a = t.result().history
    b = tune_adaptive(Counter(), BOX, x0=(0.2, 0.2, 0.2), budget=15, constraints={"total": 1.5}, seed=2).history
    assert a.equals(b)
    t.ask(1)
    with pytest.raises(RuntimeError, match="ask called twice without tell"):
        t.ask(1)


@pytest.mark.parametrize("smoothing", [0.0, 1e-3])
def test_cubic_rbf_matches_scipy_and_its_gradient(smoothing):
    rng = np.random.default_rng(1)
    x = rng.random((25, 3))
    y = np.column_stack([np.sin(3 * x).sum(axis=1), x[:, 0] * x[:, 1]])
    ours = CubicRBF(x, y, smoothing)
    ref = RBFInterpolator(x, y, kernel="cubic", degree=1, smoothing=smoothing)
    q = rng.random((40, 3))
    np.testing.assert_allclose(ours(q), ref(q), rtol=1e-8, atol=1e-10)
    if smoothing == 0:
        np.testing.assert_allclose(ours(x), y, atol=1e-9)
    u, h = q[0], 1e-6
    fd = np.array([(ours(u + h * e) - ours(u - h * e))[0] / (2 * h) for e in np.eye(3)]).T
    np.testing.assert_allclose(ours.gradient(u), fd, rtol=1e-5, atol=1e-7)


def test_snaps_onto_bounds():
    """A proposal 1e-20 off a bound is evaluated on it (Ki = 1e-20 puts a pole on the unit circle)."""
    seen = []

    def ev(g):
        seen.append(g.copy())
        return {"cost": np.sum((g - [0.5, -1.0, 0.5]) ** 2, axis=1)}

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        tune_adaptive(ev, BOX, x0=(0.5, 0.5, 0.5), budget=25)
    g = np.vstack(seen)
    small = g[:, 1][g[:, 1] < 1e-5]
    assert small.size and np.all(small == 0.0)


def test_tell_before_ask_is_refused_clearly():
    t = AdaptiveTuner(BOX, x0=(0.2, 0.2, 0.2), constraints={"total": 1.5})
    with pytest.raises(ValueError, match="tell called before ask"):
        t.tell(np.full((5, 3), 0.2), {"cost": np.ones(5), "total": np.ones(5)})


def test_tell_checks_the_gains_are_the_asked_ones():
    t = AdaptiveTuner(BOX, x0=(0.2, 0.2, 0.2), constraints={"total": 1.5})
    g = t.ask(1)
    other = g.copy()
    other[2, 1] += 0.01
    with pytest.raises(ValueError, match=r"tell: gain set 2 is \[.*\], but ask returned \[.*\] \(1 of 5 differ\)"):
        t.tell(other, Counter()(other))
    with pytest.raises(ValueError, match=r"gain set 0 is .* \(2 of 5 differ\)"):
        t.tell(g[[1, 0, 2, 3, 4]], Counter()(g))          # the asked ones, in another order
    t.tell(g, Counter()(g))                              # the asked gains are still pending, and accepted
    assert t.n_told == 5


def test_result_mid_session_changes_neither_the_next_proposals_nor_itself():
    """result() refits the noisy surrogates (cross-validated smoothing) on a copy of the tuner's random
    stream: calling it between tells leaves the session's proposals as they were, and two calls agree."""
    def noisy(g):
        out = Counter()(g)
        out["cost"] = out["cost"] + 0.01 * np.sin(40 * np.asarray(g).sum(axis=1))
        return out
    kw = dict(x0=(0.2, 0.2, 0.2), constraints={"total": 1.5}, seed=3, noise=True)
    plain, peeked = AdaptiveTuner(BOX, **kw), AdaptiveTuner(BOX, **kw)
    for _ in range(6):
        g = plain.ask(2)
        assert np.array_equal(g, peeked.ask(2))
        plain.tell(g, noisy(g))
        peeked.tell(g, noisy(g))
        first, second = peeked.result(), peeked.result()
        assert np.array_equal(first.gains, second.gains)
        assert first.info == second.info
