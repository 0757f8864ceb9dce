"""The 2-DOF PID (set-point weights b, c) wired through the loop algebra, the batch simulation,
the rig, the criteria and closed-loop validation; b = c = 1 is the PID on the error, bit for bit."""

import warnings

import control as ct
import numpy as np
import pytest

import ehatools as eha
from ehatools.arxmodel import ARXModel
from ehatools.calibration import _controller
from ehatools.recordedloop import ControllerMismatchWarning, compare_closed_loop
from ehatools.loopalgebra import loop_polynomials
from ehatools.pid import PID, PIDBank

GAINS = np.array([[0.9, 0.05, 0.005], [0.7, 0.0, 0.01], [0.5, 0.07, 0.0]])   # [V/cm, V/(cm s), V s/cm]


@pytest.mark.parametrize("b, c", [(1.0, 0.0), (0.5, 0.3)])
def test_batch_is_p_cr_over_one_plus_pc(b, c):
    """simulate_batch with weights is y/r = P Cr/(1 + P C) (python-control), with C's poles."""
    P = eha.paper.eq18_tf()
    res = eha.simulate_batch(P, GAINS, duration=5.0, b=b, c=c)
    one = eha.simulate_batch(P, GAINS, duration=5.0)
    for i, g in enumerate(GAINS):
        pid = PID(*g, Ts=P.dt, b=b, c=c)
        tf2 = pid.to_tf2()
        T = ct.feedback(P, -tf2[0, 1]) * tf2[0, 0]
        y = ct.forced_response(T, res.t, res.r).outputs
        assert np.max(np.abs(y - res.y[i])) < 1e-9
        # P has an integrator: T(1) = 1 with Ki > 0, else Cr(1)/C(1) = b Kp/Kp = b
        assert res.dc_gain[i] == pytest.approx(1.0 if g[1] > 0 else b, rel=1e-9)
    assert np.array_equal(res.stable, one.stable)
    lp = loop_polynomials(P, GAINS, b=b, c=c)
    assert np.array_equal(lp.char, loop_polynomials(P, GAINS).char)
    assert not np.allclose(lp.reference_num, lp.controller_num)


def test_default_weights_are_the_pid_on_the_error():
    P = eha.paper.eq18_tf()
    a = eha.sweep(P, eha.paper.D)
    b = eha.sweep(P, eha.paper.D, b=1.0, c=1.0)
    assert np.array_equal(a["step_ise"], b["step_ise"])
    run0 = eha.run_closed_loop(GAINS[:1], duration=1.0)
    run1 = eha.run_closed_loop(GAINS[:1], duration=1.0, b=1, c=1)
    assert np.array_equal(run0.y, run1.y)


@pytest.mark.parametrize("method", ["rosenbrock", "rk4"])
def test_rig_runs_the_weighted_law(method):
    """The rig's command is PIDBank.step(e, r) replayed on its own r and y (weights on the deviation)."""
    g = np.array([[0.8, 0.05, 0.02]])
    run = eha.run_closed_loop(g, duration=0.5, method=method, b=0.6, c=0.0, effects={"noise": False})
    bank = PIDBank(g, 0.05, b=0.6, c=0.0, u_limits=(-10.0, 10.0))
    u = np.array([bank.step(run.e[:, k], run.r[k])[0] for k in range(run.t.size)])
    assert np.allclose(u, run.run.u_cmd[0], rtol=0, atol=1e-9)
    one = eha.run_closed_loop(g, duration=0.5, method=method, effects={"noise": False})
    assert not np.allclose(one.run.u_cmd, run.run.u_cmd)


def test_criteria_keep_the_weights_as_settings():
    """Step responses change with the weights; the load response and the margins do not."""
    P = eha.paper.eq18_tf()
    names = ["step_ise", "load_ise", "Ms", "gain_margin"]
    one = eha.evaluate_criteria(P, GAINS, which=names)
    two = eha.evaluate_criteria(P, GAINS, which=names, b=1.0, c=0.0)
    assert two.settings["c"] == 0.0
    for k in ("load_ise", "Ms", "gain_margin"):
        assert np.array_equal(one[k], two[k], equal_nan=True)
    assert not np.allclose(one["step_ise"][GAINS[:, 2] > 0], two["step_ise"][GAINS[:, 2] > 0])
    ev = eha.evaluator(P, cost="step_ise", b=1.0, c=0.0)
    assert np.array_equal(ev(GAINS)["cost"], two["step_ise"])


def test_calibration_takes_the_weights():
    pid = _controller({"Kp": 1.0, "Kd": 0.1, "b": 1.0, "c": 0.0}, 0.05)
    assert (pid.b, pid.c) == (1.0, 0.0)


def _stage_record():
    """A positioning stage (m, V, 1 kHz) under the cascade P-P u = kv (kp (r - y) - dy/dt)."""
    Ts, tau, K = 1e-3, 0.02, 0.05                     # [s], [s], [m/s per V]
    a = np.exp(-Ts / tau)
    model = ARXModel(A=np.convolve([1, -1], [1, -a]), B=[0.0, Ts * (1 - a) * K], Ts=Ts, input_unit="V",
                     output_unit="m")
    kp, kv = 50.0, 20.0                               # [1/s], [V s/m]
    t = np.arange(1000) * Ts
    r = 0.01 * (np.floor(t / 0.25) % 2)               # 10 mm steps every 0.25 s [m]
    res = eha.simulate_batch(model, [[kv * kp, 0.0, kv]], reference=r, duration=1.0, b=1.0, c=0.0)
    assert res.stable[0]
    data = eha.IOData(u=res.u[0], y=res.y[0], Ts=Ts, extra={"r": r}, input_unit="V", output_unit="m")
    return model, data, kp, kv


def test_stage_cascade_is_a_2dof_pd():
    """compare_closed_loop's controller check fits the cascade's command with the 2-DOF PD, not the 1-DOF one."""
    model, data, kp, kv = _stage_record()
    two = {"Kp": kv * kp, "Kd": kv, "b": 1.0, "c": 0.0}
    with warnings.catch_warnings():
        warnings.simplefilter("error", ControllerMismatchWarning)
        res = compare_closed_loop(model, data, two, initial="zero")
    assert res.command_fit > 99.9 and res.controller_consistent
    assert res.fit > 99.9
    assert res.reference_controller is not None
    with pytest.warns(ControllerMismatchWarning):
        bad = compare_closed_loop(model, data, {"Kp": kv * kp, "Kd": kv}, initial="zero")
    assert bad.command_fit < -100 and not bad.controller_consistent


def test_tuners_keep_the_weights_while_they_tune():
    """tune and the rig evaluator simulate with the rig's b and c: their costs are the weighted loop's."""
    P = eha.paper.eq18_tf()
    small = eha.DesignSpace(kp_spec=(0.5, 0.1, 0.9), ki_spec=[0.05, 0.07], kd_spec=[0.001, 0.005])
    large = eha.DesignSpace(kp_spec=(0.5, 0.05, 0.9), ki_spec=(0.05, 0.01, 0.07), kd_spec=(0.001, 0.002, 0.005))
    res = eha.tune(P, space=small, large_space=large, refine=False, b=1.0, c=0.0)
    assert res.cost == pytest.approx(eha.sweep(P, [res.gains], b=1.0, c=0.0)["step_ise"][0], rel=1e-12)
    assert res.cost != pytest.approx(eha.sweep(P, [res.gains])["step_ise"][0], rel=1e-6)
    g = np.array([[0.8, 0.05, 0.02]])
    ev = eha.emulator_evaluator(cost="step_ise", duration=0.5, b=1.0, c=0.0, effects={"noise": False})
    run = eha.run_closed_loop(g, duration=0.5, b=1.0, c=0.0, effects={"noise": False})
    assert ev(g)["cost"][0] == pytest.approx(run.integrals.ise[0], rel=1e-12)
