"""Robust objectives and constraints over scenarios; the evaluate contract; the robust sweep."""

import numpy as np
import pytest

from ehatools import paper
from ehatools.margins import loop_margins
from ehatools.linear import linearise
from ehatools.emulated_loop import run_closed_loop
from ehatools.evaluate import Evaluator
from ehatools.params import EHAParams
from ehatools.robust import aggregate, constraint_level, emulator_evaluator, robust_evaluator, robust_sweep
from ehatools.uncertainty import sample_scenarios

RNG = np.random.default_rng(0)


def test_cvar_is_rockafellar_uryasev_minimum():
    v = RNG.gamma(2.0, size=(37, 5))
    for alpha in (0.0, 0.5, 0.8, 0.9, 0.97):
        cv = aggregate(v, "cvar", alpha)
        # min over c of c + E[(X - c)+]/(1 - alpha): attained at a sample value
        cand = np.array([[c + np.maximum(v[:, j] - c, 0).mean() / (1 - alpha) for c in v[:, j]]
                         for j in range(v.shape[1])]).min(axis=1)
        np.testing.assert_allclose(cv, cand, rtol=1e-12)
    np.testing.assert_allclose(aggregate(v, "cvar", 0.0), v.mean(axis=0), rtol=1e-12)
    # alpha = 1 - k/n: the mean of the k worst scenarios
    w = RNG.normal(size=(20, 3))
    np.testing.assert_allclose(aggregate(w, "cvar", 0.75), np.sort(w, axis=0)[-5:].mean(axis=0), rtol=1e-12)
    known = np.array([[1.0, 5.0, -2.0], [3.0, 2.0, -1.0], [2.0, np.inf, -3.0]])   # worst per column: 3, inf, -1
    np.testing.assert_array_equal(aggregate(known, "worst"), [3.0, np.inf, -1.0])
    np.testing.assert_array_equal(aggregate(known, "mean")[[0, 2]], [2.0, -2.0])
    assert np.all(aggregate(v, "mean") <= aggregate(v, "cvar", 0.9))
    assert np.all(aggregate(v, "cvar", 0.9) <= aggregate(v, "worst"))


def test_constraint_level_matches_fraction():
    v = RNG.uniform(0, 10, size=(50, 40))
    bound = 7.0
    for p in (0.5, 0.8, 0.9, 0.96, 1.0):
        holds = constraint_level(v, p) <= bound
        np.testing.assert_array_equal(holds, (v <= bound).mean(axis=0) >= p)
    np.testing.assert_array_equal(constraint_level(v), v.max(axis=0))


def test_inf_and_bad_values():
    v = np.array([[1.0, 2.0], [np.inf, 3.0]])
    assert np.isinf(aggregate(v, "mean")[0]) and np.isinf(aggregate(v, "cvar", 0.5)[0])
    assert aggregate(v, "cvar", 0.5)[1] == 3.0
    with pytest.raises(ValueError, match="NaN at scenario 1, gain set 0"):
        aggregate([[1.0], [np.nan]])
    with pytest.raises(ValueError, match="kind"):
        aggregate(v, "median")
    with pytest.raises(ValueError, match="alpha"):
        aggregate(v, "cvar", 1.0)
    with pytest.raises(ValueError, match="probability"):
        constraint_level(v, 0.0)


@pytest.fixture(scope="module")
def scen():
    return sample_scenarios(6, seed=2)


def test_per_scenario_criteria_and_evaluate_contract(scen):
    g = paper.D_LARGE.gains[::300]
    per = robust_sweep(g, scen, "step_ise", extra=("overshoot", "peak_u", "Ms"), duration=3.0).per_scenario
    assert per.axes == ("scenario", "set") and per.names == ["step_ise", "overshoot", "peak_u", "Ms"]
    assert all(per[n].shape == (6, g.shape[0]) for n in per.names) and per.stable.shape == (6, g.shape[0])
    df = per.to_frame()
    assert len(df) == 6 * g.shape[0] and list(df.columns[:5]) == ["scenario", "set", "Kp [V/cm]", "Ki [V/(cm s)]",
                                                                   "Kd [V s/cm]"]
    np.testing.assert_array_equal(df["step_ise [cm² s]"], per["step_ise"].ravel())
    with pytest.raises(ValueError, match="aggregate over the scenarios first"):
        per.best("step_ise")
    res = run_closed_loop(g, params=scen[3], duration=3.0)
    np.testing.assert_allclose(per["step_ise"][3], res.ise, rtol=1e-12)
    np.testing.assert_allclose(per["overshoot"][3], res.step.overshoot, rtol=1e-12)
    np.testing.assert_allclose(per["Ms"][3], loop_margins(linearise(scen[3]), g).Ms, rtol=1e-12)
    ev = robust_evaluator(scen, cost="step_ise", aggregate_kind="cvar", alpha=0.5,
                          constraints={"overshoot": 5.0, "Ms": 1.6}, probability=0.8, duration=3.0)
    out = ev(g)
    assert set(out) == {"cost", "overshoot", "Ms"} and all(v.shape == (g.shape[0],) for v in out.values())
    np.testing.assert_allclose(out["cost"], aggregate(per["step_ise"], "cvar", 0.5), rtol=1e-12)
    np.testing.assert_allclose(out["Ms"], constraint_level(per["Ms"], 0.8), rtol=1e-12)
    assert not np.isnan(np.concatenate(list(out.values()))).any()


def test_evaluate_takes_one_noise_seed_per_gain_set(scen):
    ev = robust_evaluator(scen[:2], cost="step_ise", aggregate_kind="mean", constraints={"overshoot": 5.0},
                          duration=2.0)
    g = np.array([(0.7, 0.06, 0.003), (0.7, 0.06, 0.003)])
    both = ev(g, seed=[4, 9])
    for i, s in enumerate((4, 9)):
        one = ev(g[[i]], seed=s)
        assert both["cost"][i] == pytest.approx(one["cost"][0], rel=1e-12)
        assert both["overshoot"][i] == pytest.approx(one["overshoot"][0], rel=1e-12)
    assert both["cost"][0] != both["cost"][1]                     # the same gains, two experiments
    with pytest.raises(ValueError, match="one per gain set"):
        ev(g, seed=[1, 2, 3])


def test_robust_sweep_picks_feasible_and_reports_infeasible(scen):
    g = paper.D_LARGE.gains[::40]
    sw = robust_sweep(g, scen, cost="step_ise", aggregate_kind="worst", constraints={"overshoot": 5.0},
                      duration=3.0)
    assert sw.best_index is not None and sw.feasible[sw.best_index]
    assert np.all(sw.per_scenario["overshoot"][:, sw.best_index] <= 5.0)
    assert sw.cost[sw.best_index] == sw.cost[sw.feasible].min()
    assert sw.cost[sw.best_index] == sw.per_scenario["step_ise"][:, sw.best_index].max()
    none = robust_sweep(g, scen, constraints={"peak_u": 0.01}, duration=3.0)
    assert none.best_index is None and none.best is None and none.feasible_fraction == 0.0



def test_constraint_ratio_is_the_worst_value_over_bound(scen):
    g = paper.D_LARGE.gains[::40]
    bounds = {"overshoot": 5.0, "peak_u": 4.0}
    sw = robust_sweep(g, scen, constraints=bounds, duration=3.0)
    ratio = sw.constraint_ratio()
    expect = np.maximum(sw.per_scenario["overshoot"] / 5.0, sw.per_scenario["peak_u"] / 4.0)
    np.testing.assert_allclose(ratio, expect, rtol=1e-12)
    assert ratio.shape == (len(scen), len(g))
    np.testing.assert_array_equal(ratio.max(axis=0) <= 1.0, sw.feasible)     # feasible in every scenario
    unconstrained = robust_sweep(g[:2], scen, constraints=None, duration=3.0)
    with pytest.raises(ValueError, match="constraint_ratio needs a sweep with constraints"):
        unconstrained.constraint_ratio()

def test_bad_objectives(scen):
    with pytest.raises(ValueError, match="cost"):
        robust_evaluator(scen, cost="H_inf")
    with pytest.raises(ValueError, match="unknown criterion 'noise'"):
        robust_evaluator(scen, constraints={"noise": 1.0})
    with pytest.raises(ValueError, match="did you mean 'step_ise'"):
        robust_evaluator(scen, cost="ise")
    for bad in (np.inf, True, "1.6"):
        with pytest.raises(ValueError, match="constraint 'Ms': bound must be"):
            robust_evaluator(scen, constraints={"Ms": bad})
    ev = robust_evaluator(scen, constraints={"Ms": np.float32(1.6)})   # the package's one rule
    assert ev.constraints == {"Ms": float(np.float32(1.6))}
    with pytest.raises(ValueError, match="unknown setting 'durtion'"):
        robust_evaluator(scen, durtion=1.0)
    with pytest.raises(ValueError, match="scenarios is empty"):
        robust_evaluator([])
    with pytest.raises(ValueError, match="plants has 1 models for 2 scenarios"):
        robust_evaluator(scen[:2], plants=[scen[0]])
    with pytest.raises(ValueError, match="constraint 'Ms': bound"):
        robust_evaluator(scen, constraints={"Ms": float("nan")})
    with pytest.raises(ValueError, match="probability"):
        robust_evaluator(scen, constraints={"Ms": 1.6}, probability=1.5)


def test_adaptive_tuner_takes_the_robust_evaluate(scen):
    from ehatools import adaptive

    ev = robust_evaluator(scen[:3], cost="step_ise", aggregate_kind="cvar", alpha=0.5,
                          constraints={"overshoot": 10.0}, duration=3.0)
    res = adaptive.tune_adaptive(ev, [[0.2, 1.5], [0.0, 0.1], [0.0, 0.02]], budget=12, batch=4, seed=0)
    assert res.constraints == {"overshoot": 10.0} and ev.n_evaluations == 12
    out = ev(np.asarray(res.gains).reshape(1, 3))
    assert np.isfinite(out["cost"][0])
    assert out["cost"][0] == pytest.approx(res.cost, rel=1e-12)      # the tuner saw the robust cost
    assert res.feasible == (out["overshoot"][0] <= 10.0)


def test_emulator_evaluator_gives_every_experiment_its_own_seed():
    model = linearise(EHAParams())
    ev = emulator_evaluator(cost="step_ise", constraints={"overshoot": 5.0, "Ms": 1.6}, plant=model, duration=2.0, seed=7)
    assert isinstance(ev, Evaluator) and ev.units["cost"] == "cm² s" and ev.units["overshoot"] == "%"
    g = np.array([(0.9, 0.04, 0.009)] * 2)
    first = ev(g)
    assert first["cost"][0] != first["cost"][1]                  # the same gains, two noise draws
    second = ev(g[:1])
    assert ev.n_evaluations == 3 and ev.n_calls == 2 and len(set(ev.info["seeds"])) == 3
    for i, s in enumerate(ev.info["seeds"][:2]):                  # each experiment is run_closed_loop with its seed
        one = run_closed_loop(g[:1], duration=2.0, seed=s)
        assert first["cost"][i] == pytest.approx(one.ise[0], rel=1e-12)
        assert first["overshoot"][i] == pytest.approx(one.step.overshoot[0], rel=1e-12)
    np.testing.assert_allclose(first["Ms"], loop_margins(model, g).Ms, rtol=1e-12)
    again = emulator_evaluator(cost="step_ise", constraints={"overshoot": 5.0, "Ms": 1.6}, plant=model, duration=2.0,
                          seed=7)
    np.testing.assert_array_equal(again(g)["cost"], first["cost"])    # same root seed, same experiments
    assert second["cost"][0] not in first["cost"]
    with pytest.raises(ValueError, match="seed must be >= 0"):
        emulator_evaluator(seed=-1)
    with pytest.raises(ValueError, match="unknown setting 'durtion'"):
        emulator_evaluator(durtion=2.0)
    with pytest.raises(ValueError, match="params must be one EHAParams"):
        emulator_evaluator(params=[EHAParams()])
