"""Tests of ehatools.emulator: accuracy against scipy, physics, limits."""

import dataclasses

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ehatools.emulator import fastest_eigenvalue, orifice_sqrt, rhs, run_open_loop, step_batch, substeps
from ehatools.params import EHAParams

P = EHAParams()
TS = 0.05


def _reference(u, x0, params=P, d=0.0, friction=True):
    """solve_ivp (LSODA, rtol 1e-10) per ZOH interval with the emulator's RHS, no projections."""
    f = lambda t, x, uk: rhs(x.reshape(4, 1), uk, d, params, friction).ravel()
    x = np.asarray(x0, dtype=float)
    out = [x]
    for uk in u:
        sol = solve_ivp(f, (0.0, TS), x, method="LSODA", rtol=1e-10,
                        atol=[1e-12, 1e-10, 1e-3, 1e-12], args=(uk,))
        assert sol.success
        x = sol.y[:, -1]
        out.append(x)
    return np.array(out)


def test_random_commands_match_solve_ivp():
    u = np.random.default_rng(1).uniform(-10.0, 10.0, 200)          # 10 s, ZOH at Ts
    x0 = (P.stroke / 2, 0.0, 0.0, 0.0)
    ref = _reference(u, x0)
    # the reference has no stops or pressure bound: it must stay where they are inactive
    assert ref[:, 0].min() > 0.01 and ref[:, 0].max() < P.stroke - 0.01
    assert ref[:, 1].max() > 0.15 and ref[:, 1].min() < -0.15       # substantial speeds both ways [m/s]
    assert np.abs(ref[:, 2]).max() < P.supply_pressure
    run = run_open_loop(P, u, TS, x0=x0, noise=False, quantise=False)
    err = np.abs(run.x_p - ref[:-1, 0]).max()
    assert err <= 1e-3 * P.stroke                                     # 0.1 % of stroke = 0.3 mm
    assert abs(run.x_end[0, 0] - ref[-1, 0]) <= 1e-3 * P.stroke


def test_valve_calibration_and_no_load_speed():
    # full command at the rated drop gives the rated flow, with the model's own orifice formula
    assert P.flow_gain * orifice_sqrt(P.rated_dp, P.dp_lam) == pytest.approx(P.rated_flow, rel=1e-12)
    assert P.flow_gain == pytest.approx(P.rated_flow / np.sqrt(P.rated_dp), rel=1e-4)   # NOTES: 2.52e-7
    # the regularised root is the signed square root away from zero and finite-sloped at zero
    dp = np.array([-5e6, -1e6, 1e6, 5e6])
    np.testing.assert_allclose(orifice_sqrt(dp, P.dp_lam), np.sign(dp) * np.sqrt(np.abs(dp)), rtol=1e-2)
    # no friction, no leakage, no load: steady speed is K sqrt(P_s) / A_p at full command
    p = dataclasses.replace(P, leakage=0.0)
    run = run_open_loop(p, np.full(6, 10.0), TS, x0=(0.02, 0, 0, 0), noise=False, quantise=False,
                   saturate=False, friction=False)
    v_expected = p.flow_gain * orifice_sqrt(p.supply_pressure, p.dp_lam) / p.area
    assert run.v_p[-1] == pytest.approx(v_expected, rel=1e-3)


def test_end_stops_hold_piston_and_bound_pressure():
    u = np.r_[np.full(60, 10.0), np.full(80, -10.0), np.full(20, 10.0)]
    run = run_open_loop(P, u, TS, noise=False, quantise=False)
    assert run.x_p.min() >= 0.0 and run.x_p.max() <= P.stroke
    assert np.abs(run.P_L).max() <= P.supply_pressure
    assert np.abs(run.x_v).max() <= 1.0
    top, bottom = 59, 139                       # last samples of the +10 V and -10 V phases
    assert run.x_p[top] == P.stroke and run.v_p[top] == 0.0
    assert run.x_p[bottom] == 0.0 and run.v_p[bottom] == 0.0
    # held against the stop the load pressure rises to (nearly) supply, in the pushing direction
    assert run.P_L[top] > 0.95 * P.supply_pressure
    assert run.P_L[bottom] < -0.95 * P.supply_pressure
    assert run.v_p[-1] > 0.1                    # and the piston leaves the stop again


@pytest.mark.parametrize("name, value", [
    ("mass", -1.0), ("mass", 0.0), ("stroke", 0.0), ("bulk_modulus", 0.0), ("bulk_modulus", -1e9),
    ("valve_tau", 0.0), ("hose_volume", -1e-4), ("supply_pressure", 0.0), ("rod", 0.07),
    ("coulomb_friction", -1.0), ("leakage", float("nan")), ("daq_bits", 16.5), ("sensor_span", 12.0),
])
def test_bad_parameters_raise_naming_the_field(name, value):
    with pytest.raises(ValueError, match=name):
        EHAParams(**{name: value})


def test_every_field_has_unit_and_source():
    for row in P.table():
        assert row["unit"] and row["source"], row["name"]
    assert P.area_bore == pytest.approx(3.117e-3, rel=1e-3)
    assert P.area_rod_side == pytest.approx(2.410e-3, rel=1e-3)
    assert P.total_volume - P.hose_volume == pytest.approx(0.935e-3 + 0.723e-3, rel=2e-3)
    assert 2 * np.pi * 100 < P.hydraulic_frequency < 2 * np.pi * 400


def test_substeps_resolve_the_fastest_mode():
    lam = fastest_eigenvalue(P, friction=False)
    assert lam == pytest.approx(P.hydraulic_frequency, rel=0.05)      # undamped hydraulic mode
    n = substeps(P, TS)
    assert TS / n * fastest_eigenvalue(P) <= 2.0


def test_seeded_noise_is_deterministic():
    u = np.random.default_rng(3).uniform(-2, 2, 40)
    a, b = run_open_loop(P, u, TS, seed=7), run_open_loop(P, u, TS, seed=7)
    c = run_open_loop(P, u, TS, seed=8)
    np.testing.assert_array_equal(a.y, b.y)
    assert not np.array_equal(a.y, c.y)
    np.testing.assert_array_equal(a.x_p, c.x_p)       # noise does not touch the plant in open loop


def test_plant_switches_change_the_response():
    u = np.r_[np.full(10, 4.0), np.full(10, -4.0)]
    base = run_open_loop(P, u, TS, noise=False, quantise=False)
    nofric = run_open_loop(P, u, TS, noise=False, quantise=False, friction=False)
    nolag = run_open_loop(P, u, TS, noise=False, quantise=False, valve_lag=False)
    assert np.abs(nofric.x_p - base.x_p).max() > 2e-4
    assert np.abs(nolag.x_p - base.x_p).max() > 1e-3
    np.testing.assert_allclose(nolag.x_v[1:], u[:-1] / P.u_max)   # spool = previous held command
    over = run_open_loop(P, np.full(5, 15.0), TS, noise=False, quantise=False, saturate=False)
    assert over.x_v[-1] > 1.2                       # an unsaturated command overdrives the spool


def test_batch_columns_equal_single_runs():
    rng = np.random.default_rng(5)
    x = np.array([[0.1, 0.15, 0.2], [0.0, 0.1, -0.1], [0.0, 1e6, -2e6], [0.0, 0.3, -0.2]])
    u = rng.uniform(-10, 10, 3)
    d = np.array([0.0, 500.0, -300.0])
    xb = step_batch(x, u, TS, P, d)
    for j in range(3):
        xs = step_batch(x[:, [j]], u[j], TS, P, d[j])
        np.testing.assert_allclose(xb[:, j], xs[:, 0], rtol=1e-13, atol=1e-12)


def test_non_finite_inputs_raise_instead_of_nan_states():
    u = np.r_[np.zeros(5), np.nan, np.zeros(5)]
    with pytest.raises(ValueError, match=r"r: sample 5 is not finite"):
        run_open_loop(P, u, TS, noise=False)
    with pytest.raises(ValueError, match=r"disturbance: sample 0 is not finite"):
        run_open_loop(P, np.zeros(5), TS, disturbance=np.nan)
    d = np.zeros(5)
    d[3] = np.inf
    with pytest.raises(ValueError, match=r"disturbance: sample 3 is not finite"):
        run_open_loop(P, np.zeros(5), TS, disturbance=d)
    for x0, name in [((np.nan, 0, 0, 0), "x_p"), ((0.1, np.nan, 0, 0), "v_p"), ((0.1, 0, 0, np.inf), "x_v")]:
        with pytest.raises(ValueError, match=f"x0: state {name} is not finite"):
            run_open_loop(P, np.zeros(5), TS, x0=x0)
    with pytest.raises(ValueError, match="x0: position"):
        run_open_loop(P, np.zeros(5), TS, x0=(0.31, 0, 0, 0))
    with pytest.raises(ValueError, match=r"x0: load pressure P_L"):
        run_open_loop(P, np.zeros(5), TS, x0=(0.1, 0, 1.5 * P.supply_pressure, 0))
    for Ts in (0.0, -0.05, np.inf, np.nan):
        with pytest.raises(ValueError, match="Ts"):
            run_open_loop(P, np.zeros(5), Ts)


def test_rhs_terms_leakage_friction_disturbance():
    """Each term of eqs. (1), (4), (6)-(9) written out by hand at a few states (away from the stops)."""
    gamma = 4 * P.bulk_modulus / P.total_volume
    x = np.array([[0.1, 0.2, 0.15], [0.05, -0.02, 0.0], [2e6, -3e6, 1e6], [0.4, -0.7, 0.0]])
    u = np.array([3.0, -5.0, 1.0])
    d = np.array([250.0, -100.0, 0.0])
    xp, vp, pl, xv = x
    q = P.flow_gain * xv * orifice_sqrt(P.supply_pressure - np.sign(xv) * pl, P.dp_lam)
    friction = P.viscous_friction * vp + P.coulomb_friction * np.tanh(vp / P.friction_vs)
    want = np.array([vp,
                     (P.area * pl - friction - d) / P.mass,
                     gamma * (q - P.leakage * pl - P.area * vp),
                     (u / P.u_max - xv) / P.valve_tau])
    np.testing.assert_allclose(rhs(x, u, d, P), want, rtol=1e-12)
    # closed valve, piston at rest: the load pressure decays through the leakage C_T alone
    leak = rhs(np.array([[0.1], [0.0], [2e6], [0.0]]), 0.0, 0.0, P)[2, 0]
    assert leak == pytest.approx(-gamma * P.leakage * 2e6, rel=1e-12) and leak < 0
    nofric = rhs(x, u, d, P, friction=False)
    np.testing.assert_allclose(nofric[1], (P.area * pl - d) / P.mass, rtol=1e-12)


@pytest.mark.parametrize("name, value", [("mass", True), ("daq_bits", False), ("mass", "10"), ("bore", None),
                                         ("valve_tau", 1j)])
def test_bools_and_non_numbers_raise_naming_the_field(name, value):
    with pytest.raises(ValueError, match=rf"EHAParams\.{name} must be a finite number"):
        EHAParams(**{name: value})


def test_too_stiff_parameters_raise_naming_eigenvalue_and_substeps():
    stiff = EHAParams(mass=1e-6)
    need = int(np.ceil(TS * fastest_eigenvalue(stiff) / 2.0))     # h |lambda| <= 2, computed here
    assert need > 20000
    with pytest.raises(ValueError, match=rf"too stiff.*\|lambda\| = .* 1/s needs {need} substeps"):
        substeps(stiff, TS)
    with pytest.raises(ValueError, match="too stiff"):
        run_open_loop(stiff, np.zeros(3), TS, method="rk4")              # refused before integrating
    # the L-stable Rosenbrock default integrates the same stiff rig (a mass of 1 mg) in a few steps
    run = run_open_loop(stiff, np.zeros(3), TS, noise=False, quantise=False)
    assert np.all(np.isfinite(run.x_p)) and np.all(run.x_p == P.stroke / 2)
    assert substeps(P, TS) == int(np.ceil(TS * fastest_eigenvalue(P) / 2.0)) <= 20000


def test_unknown_method_and_substeps_with_rosenbrock_are_refused():
    with pytest.raises(ValueError, match=r"method must be one of \('rosenbrock', 'rk4'\), got 'euler'"):
        run_open_loop(P, np.zeros(3), TS, method="euler")
    with pytest.raises(ValueError, match="n_sub .* applies to method='rk4' only"):
        run_open_loop(P, np.zeros(3), TS, n_sub=10)
    with pytest.raises(ValueError, match="method must be one of"):
        step_batch(np.zeros((4, 1)), 0.0, TS, P, method="RK4")


def test_rosenbrock_step_limit_names_the_column(monkeypatch):
    from ehatools import emulator
    monkeypatch.setattr(emulator, "MAX_STEPS", 1)
    u = np.r_[np.zeros(5), np.full(5, 5.0)]
    with pytest.raises(ValueError, match=r"too stiff for the Rosenbrock integrator at column 0, sample \d+"):
        run_open_loop(P, u, TS, noise=False)


def test_rosenbrock_matches_rk4_and_a_tight_reference_on_an_open_loop_run():
    """The default integrator against RK4 and LSODA (rtol 1e-10) on the same right-hand side, ZOH."""
    from scipy.integrate import solve_ivp
    rng = np.random.default_rng(3)
    u = np.repeat(rng.uniform(-6, 6, 8), 5)                        # 40 samples, held 0.25 s each
    x = [np.array([P.stroke / 2, 0.0, 0.0, 0.0])]
    for uk in u:
        sol = solve_ivp(lambda t, s: rhs(s.reshape(4, 1), uk, 0.0, P).ravel(), (0, TS), x[-1], method="LSODA",
                        rtol=1e-10, atol=[1e-13, 1e-12, 1e-4, 1e-13])
        x.append(sol.y[:, -1])
    ref = np.array(x)[:-1, 0]
    ros = run_open_loop(P, u, TS, noise=False, quantise=False)
    rk4 = run_open_loop(P, u, TS, noise=False, quantise=False, method="rk4")
    assert np.ptp(ref) > 0.01                                      # the piston really moves (> 1 cm)
    assert np.abs(ros.x_p - ref).max() < 1e-6                      # [m]: within 1 um of the reference
    assert np.abs(rk4.x_p - ref).max() < 1e-6
    assert np.abs(ros.x_v).max() <= 1.0


def test_pidbank_loop_compiled_equals_the_python_controller_loop():
    """run_loop with a PIDBank runs the law compiled; a Python callable runs it per sample: same record."""
    from ehatools.emulator import run_loop
    from ehatools.pid import PIDBank
    g = np.array([[0.6, 0.05, 0.001], [0.9, 0.07, 0.005]])
    r = np.r_[np.zeros(5), np.full(35, 1.0)] + P.stroke / 2 * 100
    a = run_loop(PIDBank(g, TS, u_limits=(-10, 10)), r, TS, P, n=2, seed=[4, 5])
    bank = PIDBank(g, TS, u_limits=(-10, 10))
    b = run_loop(lambda e: bank.step(e), r, TS, P, n=2, seed=[4, 5])
    np.testing.assert_allclose(a.y, b.y, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.u, b.u, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.x_p, b.x_p, rtol=0, atol=1e-12)


def test_default_start_holds_a_constant_load():
    """Without x0 a run starts at rest with the load pressure that holds load_force: with the valve
    centred and no leakage the piston does not move; started at P_L = 0 the load first sinks."""
    p = dataclasses.replace(P, load_force=3000.0, leakage=0.0)
    u = np.zeros(40)
    held = run_open_loop(p, u, TS, noise=False, quantise=False)
    unheld = run_open_loop(p, u, TS, x0=(p.stroke / 2, 0.0, 0.0, 0.0), noise=False, quantise=False)
    assert np.abs(held.x_p - p.stroke / 2).max() < 1e-9
    assert np.abs(unheld.x_p - p.stroke / 2).max() > 1e-4                # [m]: 0.29 mm before the pressure builds
    assert held.P_L[0] == pytest.approx(3000.0 / p.area, rel=1e-12)

def test_pidbank_states_carry_into_and_out_of_the_compiled_loop():
    """The compiled loop starts from the bank's integrator and derivative states and leaves them at
    their final values, as the per-sample Python law does."""
    from ehatools.emulator import run_loop
    from ehatools.pid import PIDBank
    g = np.array([[0.6, 0.05, 0.002], [0.9, 0.07, 0.005]])
    r = np.r_[np.zeros(5), np.full(35, 1.0)] + P.stroke / 2 * 100
    banks = [PIDBank(g, TS, u_limits=(-10, 10)) for _ in range(2)]
    for b in banks:                                   # a controller already running: non-zero states
        b.x_i, b.x_d = np.array([0.3, -0.2]), np.array([0.01, -0.02])
    compiled = run_loop(banks[0], r, TS, P, n=2, seed=[4, 5])
    python = run_loop(lambda e: banks[1].step(e), r, TS, P, n=2, seed=[4, 5])
    np.testing.assert_allclose(compiled.u, python.u, rtol=0, atol=1e-12)
    np.testing.assert_allclose(banks[0].x_i, banks[1].x_i, rtol=0, atol=1e-12)
    np.testing.assert_allclose(banks[0].x_d, banks[1].x_d, rtol=0, atol=1e-12)
    assert not np.allclose(banks[0].x_i, [0.3, -0.2])

def test_rosenbrock_spool_follows_the_exact_first_order_lag():
    """The spool is eq. (9)'s closed-form solution over each interval, also across a sign change."""
    u = np.r_[np.full(6, 4.0), np.full(6, -3.0), np.zeros(4)]
    run = run_open_loop(P, u, TS, noise=False, quantise=False)
    decay = np.exp(-TS / P.valve_tau)
    x_inf = (P.command_gain * u - P.valve_offset) / P.u_max
    expected = np.empty(u.size + 1)
    expected[0] = 0.0
    for k in range(u.size):
        expected[k + 1] = x_inf[k] + (expected[k] - x_inf[k]) * decay
    np.testing.assert_allclose(run.x_v, expected[:-1], rtol=0, atol=1e-14)
    assert run.x_end[3, 0] == pytest.approx(expected[-1], abs=1e-14)


def test_rosenbrock_step_is_third_order_with_the_moving_spool():
    """Equal ROS34PW2 steps over a short interval: the error falls by about 2**3 per halving.

    The stage times alpha_i enter through the spool's exact solution: evaluated at the step's start
    instead, the ratios drop to 3-5.
    """
    from ehatools import _fastcore, emulator
    c = emulator._fast_consts(P, 1)
    no_control = np.zeros(3)

    def run(n, t_end=0.002):
        x = np.array([P.stroke / 2, 0.05, 2e6])
        for i in range(n):
            _fastcore._ros_step(x, i * t_end / n, t_end / n, 0.2, 0.6, 1.0 / P.valve_tau, 1.0, 0.0, c, 0, True,
                                no_control)
        return x

    ref = run(8192)
    err = [np.abs(run(n) - ref) for n in (8, 16, 32)]
    for coarse, fine in zip(err, err[1:]):
        assert np.all(coarse / fine > 6.5), coarse / fine


def test_rosenbrock_tolerances_are_checked_and_tighten_the_run():
    with pytest.raises(ValueError, match="atol .* applies to method='rosenbrock' only"):
        run_open_loop(P, np.zeros(3), TS, method="rk4", atol=(1e-7, 1e-5, 1e9))
    for bad in [(1e-7, 1e-5), (1e-7, 0.0, 1e9), (1e-7, float("nan"), 1e9), "tight"]:
        with pytest.raises(ValueError, match=r"atol must be 3 positive tolerances for \(x_p \[m\], v_p"):
            run_open_loop(P, np.zeros(3), TS, atol=bad)
    u = np.repeat(np.random.default_rng(5).uniform(-8, 8, 6), 4)
    ref = run_open_loop(P, u, TS, noise=False, quantise=False, method="rk4", n_sub=400).x_p
    loose = run_open_loop(P, u, TS, noise=False, quantise=False).x_p
    tight = run_open_loop(P, u, TS, noise=False, quantise=False, atol=(3e-9, 3e-7, 1e9)).x_p
    assert np.abs(tight - ref).max() < 0.1 * np.abs(loose - ref).max()
