"""eha.tune with constraints: feasibility, the feasible fraction, an infeasible box, bad input."""

import numpy as np
import pytest

from ehatools import paper
from ehatools.evaluate import evaluate_criteria
from ehatools.design import DesignSpace
from ehatools.evaluate import evaluator
from ehatools.tuning import tune

P = paper.eq18_tf()
# a coarse box that includes overshooting, poorly damped loops
SMALL = DesignSpace(kp_spec=np.linspace(0.3, 3.0, 6), ki_spec=np.linspace(0.0, 0.6, 4), kd_spec=np.linspace(0.0, 0.03, 4),
                    name="coarse")
LARGE = DesignSpace(kp_spec=np.linspace(0.3, 3.0, 12), ki_spec=np.linspace(0.0, 0.6, 7), kd_spec=np.linspace(0.0, 0.03, 7),
                    name="coarse'")
CONS = {"overshoot": 5.0, "Ms": 1.6}


def test_constrained_tune_returns_an_evaluated_feasible_point():
    res = tune(P, SMALL, LARGE, constraints=CONS, max_rounds=3)
    assert res.feasible and res.constraints == CONS and res.cost_name == "step_ise"
    c = evaluate_criteria(P, res.gains[None, :], which=["step_ise", "overshoot", "Ms"])
    assert c["overshoot"][0] <= 5.0 and c["Ms"][0] <= 1.6
    assert res.cost == pytest.approx(c["step_ise"][0], rel=1e-12)
    assert res.values == pytest.approx({"overshoot": c["overshoot"][0], "Ms": c["Ms"][0]}, rel=1e-12)
    h = res.history
    assert 0 < res.feasible_fraction < 1
    assert res.feasible_fraction == pytest.approx(h["feasible"].mean())
    # the result is the best feasible evaluation, and the unconstrained optimum of the box is infeasible
    assert res.cost == pytest.approx(h.loc[h["feasible"], "cost"].min())
    free = tune(P, SMALL, LARGE, max_rounds=3)
    assert free.cost < res.cost
    assert not evaluate_criteria(P, free.gains[None, :], which=["overshoot", "Ms"]).feasible(CONS)[0]


def test_any_criterion_can_be_the_cost():
    res = tune(P, SMALL, LARGE, cost="load_iae", constraints={"peak_u": 10.0, "Ms": 1.6}, max_rounds=2)
    assert res.feasible and res.cost_name == "load_iae" and res.units["cost"] == "cm s"
    c = evaluate_criteria(P, res.gains[None, :], which=["load_iae"])
    assert res.cost == pytest.approx(c["load_iae"][0], rel=1e-12)


def test_infeasible_box_says_so():
    res = tune(P, SMALL, LARGE, constraints={"Ms": 1.0}, max_rounds=2)   # Ms >= 1 for any loop of an integrating plant
    assert not res.feasible and "no evaluated gain set was feasible" in res.stop_reason
    assert res.info["source"] == "least violating" and res.feasible_fraction == 0.0


def test_default_behaviour_unchanged():
    a = tune(P, paper.D, paper.D_LARGE)
    np.testing.assert_array_equal(a.gains, [0.968, 0.04, 0.0091])
    assert a.feasible and a.feasible_fraction == 1.0 and a.constraints == {} and a.values == {}


def test_constraints_come_from_the_evaluator_and_must_agree():
    ev = evaluator(P, "step_ise", CONS)
    res = tune(evaluate=ev, space=SMALL, large_space=LARGE, max_rounds=2)
    ref = tune(P, SMALL, LARGE, constraints=CONS, max_rounds=2)
    assert res.constraints == CONS and res.cost_name == "step_ise" and ev.n_evaluations == res.n_evaluations
    np.testing.assert_array_equal(res.gains, ref.gains)
    with pytest.raises(ValueError, match=r"constraints \{'Ms': 1.6\} disagree with the evaluator's"):
        tune(evaluate=ev, space=SMALL, large_space=LARGE, constraints={"Ms": 1.6})
    with pytest.raises(ValueError, match="cost 'sine_ise' disagrees with the evaluator's cost 'step_ise'"):
        tune(evaluate=ev, space=SMALL, large_space=LARGE, cost="sine_ise")


def test_bad_constraints_name_the_problem():
    with pytest.raises(ValueError, match="overshot"):
        tune(P, SMALL, LARGE, constraints={"overshot": 5.0})
    with pytest.raises(ValueError, match="Ms.*NaN"):
        tune(P, SMALL, LARGE, constraints={"Ms": float("nan")})
    with pytest.raises(ValueError, match="cost"):
        tune(P, SMALL, LARGE, cost="speed")
    with pytest.raises(ValueError, match="mapping"):
        tune(space=SMALL, large_space=LARGE, evaluate=lambda g: np.ones(len(g)), constraints=CONS)
    with pytest.raises(ValueError, match="'overshoot'"):
        tune(space=SMALL, large_space=LARGE, evaluate=lambda g: {"cost": np.ones(len(g))}, constraints=CONS)


def test_unknown_simulation_setting_is_named():
    # the constrained design's criteria take step_amplitude (and u_limits), not the sweep's amplitude
    with pytest.raises(ValueError, match="unknown setting 'amplitude'"):
        tune(P, SMALL, LARGE, constraints=CONS, amplitude=2.0)


def test_least_violating_is_ranked_by_the_one_violation():
    """tune's "least violating" point has the least criteria.violation of every evaluated point,
    computed here by hand from the history's constraint columns: sum max((v - b)/max(|b|, 1), 0)."""
    cons = {"overshoot": 0.01, "Ms": 1.0001}
    res = tune(P, SMALL, LARGE, constraints=cons, max_rounds=2)
    assert res.info["source"] == "least violating"
    h = res.history
    by_hand = sum(np.maximum((h[k].to_numpy() - b) / max(abs(b), 1.0), 0.0) for k, b in cons.items())
    by_hand = np.where(np.isfinite(h["cost"].to_numpy()), by_hand, np.inf)
    np.testing.assert_allclose(res.details["violation"].to_numpy(), by_hand, rtol=1e-12)
    i = int(np.argmin(by_hand))
    np.testing.assert_array_equal(res.gains, h.loc[i, ["Kp", "Ki", "Kd"]].to_numpy(float))


def test_infinite_bound_is_refused_with_advice():
    with pytest.raises(ValueError, match="drop the constraint"):
        tune(P, SMALL, LARGE, constraints={"Ms": np.inf})
