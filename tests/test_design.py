"""Tests of ehatools.design: Table 1 read as MATLAB colon ranges, DesignSpace, propose_space."""

import control as ct
import numpy as np
import pytest

from ehatools import paper
from ehatools.closedloop import simulate_batch
from ehatools.loopalgebra import closed_loop_poles
from ehatools.design import DesignSpace, colon_range, propose_space


def test_table1_counts_and_end_values():
    assert len(paper.D) == paper.D_COUNT == 540
    assert len(paper.D_LARGE) == paper.D_LARGE_COUNT == 1560
    assert paper.D.shape == (27, 2, 10) and paper.D_LARGE.shape == (39, 4, 10)
    np.testing.assert_allclose(paper.D.kp[[0, -1]], [0.5, 0.89], rtol=1e-12)
    np.testing.assert_allclose(paper.D_LARGE.kp[[0, -1]], [0.55, 0.968], rtol=1e-12)
    np.testing.assert_allclose(paper.D.ki, [0.05, 0.065], rtol=1e-12)            # 0.07 is not reached
    np.testing.assert_allclose(paper.D_LARGE.ki, [0.04, 0.051, 0.062, 0.073], rtol=1e-12)
    for s in (paper.D, paper.D_LARGE):
        np.testing.assert_allclose(s.kd[[0, -1]], [0.0001, 0.0091], rtol=1e-12)
        assert s.kd.size == 10


def test_table2_grid_membership():
    assert paper.D_LARGE.contains([paper.TABLE2["sine"]]).all()
    assert not paper.D_LARGE.contains([paper.TABLE2["step"]]).any()
    assert not paper.D.contains([paper.TABLE2["step"]]).any()


def test_colon_range_like_matlab():
    # 0:0.1:0.3 has 4 values although 0.3/0.1 = 2.9999999999999996 in floating point
    np.testing.assert_allclose(colon_range(0, 0.1, 0.3), [0, 0.1, 0.2, 0.3])
    assert colon_range(0.04, 0.011, 0.08).size == 4 and colon_range(0.0001, 0.001, 0.01).size == 10
    assert colon_range(1, 1, 1).tolist() == [1.0]
    for bad, problem in [((0, 0, 1), "step must be > 0"), ((1, 0.1, 0), "end is below start"),
                         ((0, np.nan, 1), "non-finite value")]:
        with pytest.raises(ValueError, match=problem):
            colon_range(*bad)


def test_design_space_gains_order_and_reshape():
    s = DesignSpace(kp_spec=(1, 1, 3), ki_spec=[0.1, 0.2], kd_spec=[0.0])
    g = s.gains
    assert g.shape == (6, 3) and np.array_equal(g[:2, 0], [1, 1]) and np.array_equal(g[:2, 1], [0.1, 0.2])
    vals = np.arange(6)
    assert s.reshape(vals)[2, 1, 0] == 5
    with pytest.raises(ValueError, match="expected 6 values"):
        s.reshape(np.arange(5))
    with pytest.raises(ValueError, match="kp_spec: give a"):
        DesignSpace(kp_spec=[[1, 2]], ki_spec=[0], kd_spec=[0])


def test_propose_space_eq18():
    G = paper.eq18_tf()
    p = propose_space(G)
    # integrating gain independently: slope of the open-loop unit-step response (velocity) [cm/(V s)]
    t = np.arange(400) * paper.TS
    _, y = ct.step_response(G, T=t)
    slope = (y[-1] - y[-101]) / (100 * paper.TS)
    assert p.k_prime == pytest.approx(slope, rel=1e-6)
    # apparent delay: the step response's asymptote k'(t - T_ar) crosses zero at T_ar
    t_ar = t[-1] - y[-1] / slope
    assert p.theta == pytest.approx(max(t_ar, 0) + paper.TS / 2, abs=1e-6)
    assert p.Kc == pytest.approx(1 / (p.k_prime * 2 * p.theta))
    assert p.tau_i == pytest.approx(8 * p.theta)
    kp, ki, kd = p.centre
    assert (kp, ki, kd) == pytest.approx((p.Kc, p.Kc / p.tau_i, p.Kc * p.tau_d))
    assert len(p.space) == 540 and len(p.large_space) == 1560
    res = simulate_batch(G, [p.centre], "step")
    assert res.stable[0] and np.abs(closed_loop_poles(G, [p.centre])).max() < 1
    assert res.step.overshoot[0] < 40
    lo, hi = p.large_space.kp[[0, -1]]
    assert lo < kp < hi


def test_propose_space_self_regulating_simc():
    # a self-regulating plant (notebooks 03 and 06 stopped on it: "the plant has no integrator"):
    # a first-order lag k/(tau s + 1) sampled with a ZOH and one extra sample of delay
    Ts, k, tau = 0.05, 2.0, 1.0
    a = np.exp(-Ts / tau)
    G = ct.tf([k * (1 - a)], [1, -a, 0], Ts)
    p = propose_space(G)
    assert p.kind == "self-regulating"
    assert p.gain == pytest.approx(k, rel=1e-12) and p.tau1 == pytest.approx(tau, rel=1e-12)
    # FOPDT: the first moment Ts/(1-a) + Ts (the delay) is tau1 + theta; half a sample added for the hold
    assert p.theta == pytest.approx(Ts / (1 - a) + Ts - tau + Ts / 2, rel=1e-9)
    # SIMC (Skogestad 2003): Kc = tau1/(k (tau_c + theta)), tau_I = min(tau1, 4 (tau_c + theta))
    assert p.Kc == pytest.approx(tau / (k * 2 * p.theta), rel=1e-12)
    assert p.tau_i == pytest.approx(min(tau, 8 * p.theta), rel=1e-12)
    res = simulate_batch(G, [p.centre], "step")
    assert res.stable[0] and res.step.overshoot[0] < 20
    assert p.large_space.kp[0] < p.Kc < p.large_space.kp[-1]


def test_propose_space_open_loop_unstable():
    G = ct.tf([0.05], [1, -1.1, 0], 0.05)                        # a pole at z = 1.1
    with pytest.raises(ValueError, match=r"open-loop unstable \(pole at z = 1.1, .*CONTROLLER"):
        propose_space(G)
    p = propose_space(G, controller=(12.0, 1.0, 0.5))
    assert p.kind == "unstable" and p.centre == (12.0, 1.0, 0.5)
    assert p.large_space.kp[[0, -1]] == pytest.approx([6.0, 24.0]) and p.large_space.kd[-1] == pytest.approx(1.0)
    # two integrators are no single integrator either
    with pytest.raises(ValueError, match="open-loop unstable"):
        propose_space(ct.tf([0.01, 0.01], [1, -2, 1], 0.05))


def test_propose_space_near_integrator():
    # an identified model's integrator is only near z = 1: move eq. 18's pole to 0.999
    den = np.convolve([1.0, -0.999], np.polydiv(paper.A, [1.0, -1.0])[0])
    near = propose_space(ct.tf(paper.B, den, paper.TS))
    exact = propose_space(paper.eq18_tf())
    assert near.k_prime == pytest.approx(exact.k_prime, rel=1e-12)
    assert near.theta == pytest.approx(exact.theta, rel=1e-12)


def test_propose_space_shares_closedloops_plant_checks():
    G = paper.eq18_tf()
    ss = propose_space(ct.ss(G))                                 # before: AttributeError on .num
    assert ss.centre == pytest.approx(propose_space(G).centre, rel=1e-9)
    with pytest.raises(ValueError, match="propose_space: plant must be discrete"):
        propose_space(ct.tf([1.0], [1.0, 1.0, 0.0]))
    with pytest.raises(ValueError, match="propose_space: plant must be SISO"):
        propose_space(ct.tf([[[0.1], [0.2]]], [[[1, -1], [1, -1]]], 0.05))
    with pytest.raises(ValueError, match="propose_space: plant must be a control"):
        propose_space([1.0, 2.0])
