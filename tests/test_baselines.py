"""Classical baselines and the constrained optimum."""

import control as ct
import numpy as np
import pytest

from ehatools import paper
from ehatools.baselines import constrained_optimum, phase_margin_design, ziegler_nichols
from ehatools.evaluate import evaluate_criteria
from ehatools.margins import loop_margins
from ehatools.pid import PID

P = paper.eq18_tf()


def test_phase_margin_design_meets_its_target_on_python_control():
    design = phase_margin_design(P, pm=60.0)
    g, wc = design.gains, design.crossover
    L = PID(*g, paper.TS).to_tf() * P
    assert abs(L(np.exp(1j * wc * paper.TS))) == pytest.approx(1.0, rel=1e-9)
    pm = np.rad2deg(np.angle(L(np.exp(1j * wc * paper.TS)))) + 180
    assert pm == pytest.approx(60.0, abs=1e-6)
    m = loop_margins(P, g[None, :])
    assert m.stable[0] and m.gain_margin[0] >= 2.0 and (g >= 0).all()


def test_ziegler_nichols_from_the_ultimate_gain():
    zn = ziegler_nichols(P)
    g, Ku, Tu = zn.gains, zn.ultimate_gain, zn.ultimate_period
    # Ku: the P-only loop is marginally stable there
    poles = ct.poles(ct.feedback(Ku * P, 1))
    assert np.max(np.abs(poles)) == pytest.approx(1.0, abs=1e-6)
    np.testing.assert_allclose(g, [0.6 * Ku, 0.6 * Ku / (Tu / 2), 0.6 * Ku * Tu / 8])


def test_constrained_optimum_is_feasible_and_beats_the_grid():
    cons = {"overshoot": 5.0, "Ms": 1.6}
    opt = constrained_optimum(P, constraints=cons, shape=(20, 6, 16), which=["step_ise", "overshoot", "Ms"])
    assert opt.feasible and 0 < opt.info["grid_feasible_fraction"] < 0.05
    c = evaluate_criteria(P, opt.gains[None, :], which=["step_ise", "overshoot", "Ms"])
    assert c.feasible(cons)[0] and c["step_ise"][0] == pytest.approx(opt.cost, rel=1e-12)
    assert opt.cost <= opt.info["grid_cost"] and opt.cost_name == "step_ise" and opt.constraints == cons
    grid = opt.info["batch"]
    assert opt.n_evaluations == 20 * 6 * 16 + (opt.history["kind"] == "polish").sum()
    assert opt.info["grid_cost"] == pytest.approx(np.min(np.where(grid.feasible(cons), grid["step_ise"], np.inf)))
    # the reference figure for eq. (18): J* = 0.081385 near (1.1696, 0, 0.01153)
    assert opt.cost == pytest.approx(0.081385, rel=5e-3)


def test_constrained_optimum_infeasible_box_says_so():
    opt = constrained_optimum(P, constraints={"Ms": 1.0}, shape=(5, 3, 3))
    assert not opt.feasible and opt.info["grid_feasible_fraction"] == 0.0 == opt.feasible_fraction
    assert "no evaluated gain set was feasible" in opt.stop_reason
    with pytest.raises(ValueError, match="box"):
        constrained_optimum(P, box=[[0, 1], [0, 1]])
