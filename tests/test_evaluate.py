"""The tuners' contract: Evaluator in, TuningResult out, the same for every tuner."""

import matplotlib
import numpy as np
import pytest

import ehatools as eha
from ehatools import paper
from ehatools.baselines import WIDE_BOX
from ehatools.evaluate import Evaluator, TuningResult, evaluator, tuning_result

matplotlib.use("Agg")
P = paper.eq18_tf()
CONS = {"overshoot": 5.0, "Ms": 1.6}
SMALL = eha.DesignSpace(kp_spec=np.linspace(0.3, 3.0, 5), ki_spec=[0.0, 0.3], kd_spec=[0.0, 0.02])
LARGE = eha.DesignSpace(kp_spec=np.linspace(0.3, 3.0, 9), ki_spec=[0.0, 0.15, 0.3], kd_spec=[0.0, 0.01, 0.02])


@pytest.fixture(scope="module")
def results():
    x0 = paper.TABLE2["sine"]
    ev = evaluator(P, "step_ise", CONS)
    tuner = eha.AdaptiveTuner(WIDE_BOX, x0=x0, constraints=CONS)
    for _ in range(3):
        g = tuner.ask(1)
        tuner.tell(g, ev(g))
    return {"tune": eha.tune(evaluate=ev, space=SMALL, large_space=LARGE, max_rounds=2),
            "tune_adaptive": eha.tune_adaptive(ev, WIDE_BOX, x0=x0, budget=8),
            "AdaptiveTuner.result": tuner.result(),
            **{name: eha.peers.run_peer(name, ev, WIDE_BOX, x0=x0, budget=8) for name in eha.peers.PEERS},
            "constrained_optimum": eha.constrained_optimum(P, WIDE_BOX, "step_ise", CONS, shape=(4, 3, 3))}


def test_every_tuner_returns_a_tuning_result_with_the_same_history_columns(results):
    columns = ["round", "kind", "Kp", "Ki", "Kd", "cost", "overshoot", "Ms", "feasible", "best_cost"]
    for name, res in results.items():
        assert type(res) is TuningResult, name
        assert list(res.history.columns) == columns, name
        assert res.constraints == CONS and res.n_evaluations == len(res.history), name
        h = res.history
        assert res.cost == h.loc[res.row, "cost"], name
        assert np.array_equal(res.gains, h.loc[res.row, ["Kp", "Ki", "Kd"]].to_numpy(float)), name
        assert res.values == {k: h.loc[res.row, k] for k in CONS} and res.feasible == h.loc[res.row, "feasible"], name
        assert h["round"].min() == 1 and np.all(np.diff(h["round"]) >= 0), name
    # the tuners that got the evaluator know its cost name and units
    for name in ("tune", "tune_adaptive", "COBYQA", "constrained_optimum"):
        assert results[name].cost_name == "step_ise" and results[name].units["cost"] == "cm² s", name
    assert results["AdaptiveTuner.result"].cost_name == "cost" and "cost" not in results["AdaptiveTuner.result"].units


def test_best_cost_is_the_best_feasible_so_far(results):
    res = results["COBYQA"]
    h = res.history
    by_hand = np.minimum.accumulate(np.where(h["feasible"], h["cost"], np.inf))
    np.testing.assert_array_equal(h["best_cost"].to_numpy(), by_hand)
    assert h["best_cost"].iloc[-1] == res.cost


def test_plot_and_to_frame_carry_units(results):
    res = results["tune_adaptive"]
    ax = res.plot(label="adaptive")
    assert ax.get_ylabel() == "best feasible step_ise [cm² s]" and ax.get_xlabel() == "evaluations [-]"
    f = res.to_frame()
    assert {"Kp [V/cm]", "Ki [V/(cm s)]", "Kd [V s/cm]", "cost: step_ise [cm² s]", "overshoot [%]", "violation",
            "failed"} <= set(f.columns)
    assert len(f) == res.n_evaluations
    import matplotlib.pyplot as plt
    plt.close("all")


def test_evaluator_counts_and_checks():
    ev = evaluator(P, "step_ise", CONS, duration=5.0)
    out = ev(np.array([[0.9, 0.04, 0.009], [1.0, 0.0, 0.0]]))
    assert set(out) == {"cost", *CONS} and ev.n_evaluations == 2 and ev.n_calls == 1
    assert ev.units == {"cost": "cm² s", "overshoot": "%", "Ms": "", "Kp": "V/cm", "Ki": "V/(cm s)",
                        "Kd": "V s/cm"}
    with pytest.raises(ValueError, match=r"gains must have shape \(m, 3\)"):
        ev(np.ones((2, 2)))
    broken = Evaluator(lambda g: {"cost": np.ones(len(g))}, "step_ise", CONS)
    with pytest.raises(ValueError, match=r"evaluate returned no \['overshoot', 'Ms'\]"):
        broken(np.ones((1, 3)))
    assert broken.n_evaluations == 1                  # the experiment ran, even if its report is bad
    with pytest.raises(ValueError, match="unknown setting 'durtion'"):
        evaluator(P, durtion=1.0)
    with pytest.raises(ValueError, match="function must be callable"):
        Evaluator(None)


def test_constraints_beside_an_evaluator_must_agree():
    ev = evaluator(P, "step_ise", CONS)
    for run in (lambda c: eha.tune_adaptive(ev, WIDE_BOX, budget=8, constraints=c),
                lambda c: eha.peers.cobyqa(ev, WIDE_BOX, budget=8, constraints=c),
                lambda c: eha.tune(evaluate=ev, space=SMALL, large_space=LARGE, constraints=c)):
        with pytest.raises(ValueError, match=r"constraints \{'Ms': 2.0\} disagree with the evaluator's"):
            run({"Ms": 2.0})
    assert eha.peers.cobyqa(ev, WIDE_BOX, budget=6, constraints=dict(CONS)).constraints == CONS   # the same: fine


def test_nothing_feasible_is_said_and_the_least_violating_recommended():
    res = tuning_result([[1, 0, 0], [2, 0, 0]], [1.0, 0.5], [[3.0], [9.0]], {"Ms": 1.6}, [1, 1], ["a", "b"], "budget")
    assert not res.feasible and res.row == 0 and "no evaluated gain set was feasible" in res.stop_reason
    assert np.all(np.isinf(res.history["best_cost"])) and res.n_infeasible == 2 and res.feasible_fraction == 0.0
    with pytest.raises(ValueError, match="no evaluations"):
        tuning_result(np.empty((0, 3)), [], np.empty((0, 0)), {}, [], [], "budget")
