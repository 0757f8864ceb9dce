"""Tests of ehatools.emulated_loop: the PID loop on the emulator against scipy, batching, seeds, switches."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ehatools import paper
from ehatools.emulator import rhs
from ehatools.params import EHAParams
from ehatools.measurement import dac
from ehatools.pid import PIDBank
from ehatools.emulated_loop import EFFECTS, effects_study, run_closed_loop
from ehatools.scenarios import run_scenarios

P = EHAParams()
TS = 0.05


def _reference_loop(gains, r, x0, d=0.0):
    """Per-sample loop: the same PIDBank and DAC, the plant by solve_ivp (LSODA, rtol 1e-10)."""
    bank = PIDBank([gains], TS, u_limits=(-P.u_max, P.u_max))
    f = lambda t, x, uk: rhs(x.reshape(4, 1), uk, d, P).ravel()
    x = np.asarray(x0, dtype=float)
    op = x[0] * 100
    xs = []
    for rk in r:
        xs.append(x)
        u = dac(bank.step([rk - (x[0] * 100 - op)]), P, saturate=True, quantise=False)[0]
        sol = solve_ivp(f, (0.0, TS), x, method="LSODA", rtol=1e-10,
                        atol=[1e-12, 1e-10, 1e-3, 1e-12], args=(u,))
        assert sol.success
        x = sol.y[:, -1]
    return np.array(xs)


CASES = [  # gains, reference kind, amplitude [cm], x0 position [m], disturbance [N]
    (paper.TABLE2["step"], "step", 5.0, 0.15, 0.0),
    (paper.TABLE2["sine"], "sine", 4.0, 0.15, 300.0),
    ((0.97, 0.08, 0.0001), "step", 18.0, 0.05, -200.0),       # saturates at +10 V for ~1 s
]


@pytest.mark.parametrize("gains, kind, amp, x0p, d", CASES)
def test_closed_loop_matches_solve_ivp(gains, kind, amp, x0p, d):
    x0 = (x0p, 0.0, 0.0, 0.0)
    res = run_closed_loop([gains], reference=kind, amplitude=amp, frequency=0.2, x0=x0, disturbance=d,
                          effects={"noise": False, "quantise": False})
    ref = _reference_loop(gains, res.r, x0, d)
    assert ref[:, 0].min() > 0.005 and ref[:, 0].max() < P.stroke - 0.005     # no stop contact
    assert np.abs(ref[:, 2]).max() < P.supply_pressure
    err_m = np.abs(res.x_p[0] / 100 + x0p - ref[:, 0]).max()
    assert err_m <= 1e-3 * P.stroke                                           # 0.3 mm
    if amp == 18.0:
        assert np.abs(res.u).max() == P.u_max                                 # saturation exercised


def test_table2_step_gains_track_without_large_overshoot():
    res = run_closed_loop([paper.TABLE2["step"]], amplitude=1.0)
    assert res.step.overshoot[0] < 10.0
    assert abs(res.e[0, -20:].mean()) < 0.05                                  # cm, near zero at 9-10 s


def test_ise_is_the_rectangle_sum_of_the_error():
    res = run_closed_loop([(0.6, 0.05, 0.001), (0.9, 0.07, 0.005)], duration=5.0, seed=2)
    e = res.r[None, :] - res.y
    np.testing.assert_allclose(res.ise, (e ** 2).sum(axis=1) * TS, rtol=1e-12)
    assert res.y.shape == (2, 100) and res.t[-1] == pytest.approx(4.95)
    assert res.y[:, 0] == pytest.approx(0.0, abs=0.02)                        # starts at the operating point


def test_seed_determinism():
    g = [(0.7, 0.06, 0.003)]
    a, b = run_closed_loop(g, duration=3.0, seed=4), run_closed_loop(g, duration=3.0, seed=4)
    c = run_closed_loop(g, duration=3.0, seed=5)
    np.testing.assert_array_equal(a.y, b.y)
    np.testing.assert_array_equal(a.u, b.u)
    assert not np.array_equal(a.y, c.y)


def test_one_seed_per_gain_set_gives_each_its_own_noise():
    # one seed per gain set: row i is the single run with seed[i] (repeated experiments in one batch)
    g = np.array([(0.7, 0.06, 0.003), (0.7, 0.06, 0.003), (0.9, 0.02, 0.0)])
    seeds = [3, 8, 5]
    batch = run_closed_loop(g, duration=2.0, seed=seeds)
    for i, s in enumerate(seeds):
        one = run_closed_loop(g[[i]], duration=2.0, seed=s)
        np.testing.assert_allclose(batch.y[i], one.y[0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(batch.u[i], one.u[0], rtol=0, atol=1e-12)
    assert not np.array_equal(batch.y[0], batch.y[1])             # same gains, other noise
    assert batch.settings["seed"] == seeds
    # scenario batches: gain set j's seed in every scenario, any chunking
    scen = [EHAParams(), EHAParams(mass=50.0)]
    res = run_scenarios(g, scen, duration=2.0, seed=seeds, chunk_size=2)
    for k, p in enumerate(scen):
        ref = run_closed_loop(g, params=p, duration=2.0, seed=seeds)
        np.testing.assert_allclose(res.ise[k], ref.ise, rtol=1e-12)
    with pytest.raises(ValueError, match=r"seed must be one whole number or one per gain set \(3\)"):
        run_closed_loop(g, duration=1.0, seed=[1, 2])
    with pytest.raises(ValueError, match=r"seed\[1\] must be >= 0"):
        run_scenarios(g, scen, duration=1.0, seed=[1, -2, 3])
    with pytest.raises(ValueError, match=r"seed\[2\] must be < 2\*\*64"):
        run_closed_loop(g, duration=1.0, seed=[1, 2, 2 ** 64])


@pytest.mark.parametrize("seed", [None, "generator"])
def test_a_shared_seed_object_is_one_noise_sequence_in_every_chunk(seed):
    # None or a Generator is drawn once: every scenario and chunk sees the same noise
    seed = np.random.default_rng(1) if seed == "generator" else seed
    g = [(0.7, 0.06, 0.003), (0.9, 0.02, 0.0)]
    res = run_scenarios(g, [EHAParams(), EHAParams()], duration=1.0, seed=seed, chunk_size=1)
    np.testing.assert_array_equal(res.ise[0], res.ise[1])


def test_batch_equals_single_configurations():
    g = np.array([(0.55, 0.04, 0.0001), (0.709, 0.07, 0.0091), (0.968, 0.04, 0.0091), (0.8, 0.062, 0.005)])
    kw = dict(reference="sine", amplitude=3.0, frequency=0.3, duration=4.0, seed=11, disturbance=100.0)
    batch = run_closed_loop(g, **kw)
    for i in range(len(g)):
        one = run_closed_loop(g[[i]], **kw)
        np.testing.assert_allclose(batch.y[i], one.y[0], rtol=0, atol=1e-9)
        np.testing.assert_allclose(batch.u[i], one.u[0], rtol=0, atol=1e-9)
        assert batch.ise[i] == pytest.approx(one.ise[0], rel=1e-9)


def test_each_effect_switches_something():
    study = effects_study([(0.97, 0.08, 0.0091)], amplitude=12.0, duration=3.0)
    assert set(study) == {"all"} | {f"no {e}" for e in EFFECTS}
    full = study["all"]
    assert np.abs(full.u).max() == pytest.approx(P.u_max, abs=P.lsb)       # saturated
    for name in EFFECTS:
        other = study[f"no {name}"]
        assert np.abs(other.y - full.y).max() > 1e-4, name
    assert np.abs(study["no saturate"].u).max() > 11.0
    quiet = study["no noise"]
    lsb_cm = P.lsb * P.stroke / P.sensor_span * 100
    np.testing.assert_allclose((quiet.y + 15) / lsb_cm, np.rint((quiet.y + 15) / lsb_cm), atol=1e-6)


def test_reference_beyond_the_stroke_stops_at_the_end():
    res = run_closed_loop([(0.97, 0.08, 0.0091)], amplitude=20.0, duration=4.0)      # 15 + 20 > 30 cm
    assert res.x_p.max() + res.operating_point <= 30.0
    assert res.x_p[0, -1] + res.operating_point == pytest.approx(30.0)
    assert np.abs(res.run.P_L).max() <= P.supply_pressure


def test_bad_arguments():
    with pytest.raises(ValueError, match="duration"):
        run_closed_loop([(0.5, 0.05, 0.001)], duration=0.07)
    with pytest.raises(ValueError, match="gains"):
        run_closed_loop([(0.5, 0.05)])
    with pytest.raises(ValueError, match="x0"):
        run_closed_loop([(0.5, 0.05, 0.001)], x0=(0.1, 0.0))
    with pytest.raises(ValueError, match="which: unknown effects"):
        effects_study([(0.5, 0.05, 0.001)], which=("gravity",))
    with pytest.raises(ValueError, match="effects: unknown effect 'gravity'"):
        run_closed_loop([(0.5, 0.05, 0.001)], duration=1.0, effects={"gravity": False})
    with pytest.raises(ValueError, match=r"effects\['noise'\] must be True or False"):
        run_closed_loop([(0.5, 0.05, 0.001)], duration=1.0, effects={"noise": "off"})
    with pytest.raises(ValueError, match="run_scenarios"):
        run_closed_loop([(0.5, 0.05, 0.001)], params=[EHAParams()], duration=1.0)


def test_load_step_is_a_reference_on_both_sides():
    """reference="load": r = 0 and a load step, load_force [N] on the emulator, load_voltage [V] at the
    valve input on the model; linear.load_voltage converts one into the other (the same steady drift
    of the open integrator)."""
    from ehatools.closedloop import simulate_batch
    from ehatools.linear import linearise, load_voltage

    g = [(2.0, 0.0, 0.0)]
    off = {"noise": False, "quantise": False}
    load = run_closed_loop(g, reference="load", load_force=3000.0, duration=20.0, effects=off)
    same = run_closed_loop(g, reference=np.zeros(400), disturbance=3000.0, duration=20.0, effects=off)
    np.testing.assert_array_equal(load.y, same.y)
    assert load.reference_kind == "load" and load.step is None
    c = load.criteria()
    assert c.names == ["load_ise", "load_iae", "load_itae", "load_peak_u"] and c["load_iae"][0] > 0
    d = load_voltage(3000.0)
    assert d < 0                                       # the force opposes positive motion
    lin = simulate_batch(linearise(), g, reference="load", load_voltage=d, duration=20.0)
    # P control of an integrator: the load leaves the offset y = d / Kp on both sides (measured 9 %
    # apart at 3000 N: the orifice's flow gain falls with the load pressure the force needs)
    assert load.y[0, -1] == pytest.approx(lin.y[0, -1], rel=0.12)
    assert lin.y[0, -1] == pytest.approx(d / 2.0, rel=0.02)
    with pytest.raises(ValueError, match="not also as disturbance"):
        run_closed_loop(g, reference="load", load_force=3000.0, disturbance=1.0, duration=1.0)
    with pytest.raises(ValueError, match="load_force must be a finite, non-zero load step"):
        run_closed_loop(g, reference="load", load_force=0.0, duration=1.0)
    with pytest.raises(ValueError, match="needs the load step as load_force"):
        run_closed_loop(g, reference="load", duration=1.0)
    with pytest.raises(ValueError, match="load_force is the load step of reference='load'"):
        run_closed_loop(g, load_force=3000.0, duration=1.0)


def test_non_finite_settings_raise():
    g = [(0.5, 0.05, 0.001)]
    for kw, name in [(dict(Ts=0.0), "Ts"), (dict(Ts=np.nan), "Ts"), (dict(duration=np.inf), "duration"),
                     (dict(amplitude=np.nan), "amplitude"), (dict(disturbance=np.nan), "disturbance"),
                     (dict(x0=(0.15, 0.0, 0.0, np.nan)), "x_v")]:
        with pytest.raises(ValueError, match=name):
            run_closed_loop(g, **{"duration": 1.0, **kw})


def test_gains_are_read_like_closedloop():
    from ehatools.closedloop import simulate_batch

    g = [(0.7, 0.06, 0.003)]
    first = run_closed_loop(g, duration=1.0, seed=3)
    again = run_closed_loop(first, duration=1.0, seed=3)         # any object with .gains, as simulate_batch
    np.testing.assert_array_equal(again.y, first.y)
    with pytest.raises(ValueError, match=r"\(n, 3\) array") as rig_err:
        run_closed_loop([[1.0, 2.0]], duration=1.0)
    with pytest.raises(ValueError, match=r"\(n, 3\) array") as lin_err:
        simulate_batch(paper.eq18_tf(), [[1.0, 2.0]])
    assert str(rig_err.value) == str(lin_err.value) and "(n, 3)" in str(rig_err.value)


def test_u_limits_reach_the_rig_pid_and_are_checked_against_the_valve():
    """run_closed_loop(u_limits=...) clamps the PID's command (notebook 05's U_LIMITS); the default is the
    valve's +-u_max, and limits outside it are refused."""
    import pytest

    from ehatools import run_closed_loop

    free = run_closed_loop([[3.0, 0.1, 0.0]], duration=1.0)
    tight = run_closed_loop([[3.0, 0.1, 0.0]], duration=1.0, u_limits=(-1.0, 1.0))
    assert np.abs(free.u).max() > 1.5 and np.abs(tight.u).max() <= 1.0 + 20.0 / 2 ** 16   # + one DAC LSB
    same = run_closed_loop([[3.0, 0.1, 0.0]], duration=1.0, u_limits=(-10.0, 10.0))
    assert np.array_equal(same.u, free.u)
    with pytest.raises(ValueError, match="u_limits"):
        run_closed_loop([[3.0, 0.1, 0.0]], duration=1.0, u_limits=(-12.0, 12.0))


def test_the_command_unit_labels_the_rig_response_and_the_scenario_batch():
    g = [paper.TABLE2["step"]]
    res = run_closed_loop(g, duration=1.0, command_unit="mA")
    assert res.command_unit == "mA" and "u [mA]" in res.to_frame().columns and "Kp [mA/cm]" in res.to_frame().columns
    assert res.criteria().command_unit == "mA" and run_closed_loop(g, duration=1.0).command_unit == "V"
    assert run_scenarios(g, [P], duration=1.0, command_unit="mA").criteria().command_unit == "mA"
    from concurrent.futures import ThreadPoolExecutor
    for bad in ("", None, 3):
        with pytest.raises(ValueError, match="command_unit must be a non-empty unit name"):
            run_closed_loop(g, duration=1.0, command_unit=bad)
        with ThreadPoolExecutor(1) as ex, pytest.raises(ValueError, match="command_unit must be a non-empty"):
            run_scenarios(g, [P], duration=1.0, command_unit=bad, executor=ex)      # before any chunk runs


def test_a_position_unit_scales_gains_reference_and_response():
    """position_unit="mm": gains per mm, amplitude in mm; the loop is the cm loop (the same commands), the
    answer in mm (ISE x 100, IAE x 10); the linear model answers in mm too; an unknown unit is refused."""
    from ehatools.linear import linearise
    g = np.array([paper.TABLE2["step"]])
    cm = run_closed_loop(g, duration=2.0)
    mm = run_closed_loop(g / 10, duration=2.0, amplitude=10.0, position_unit="mm")
    np.testing.assert_allclose(mm.u, cm.u, rtol=0, atol=1e-9)
    np.testing.assert_allclose(mm.y, 10 * cm.y, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(mm.integrals.ise, 100 * cm.integrals.ise, rtol=1e-12)
    np.testing.assert_allclose(mm.integrals.iae, 10 * cm.integrals.iae, rtol=1e-12)
    assert mm.step.overshoot[0] == pytest.approx(cm.step.overshoot[0], rel=1e-9)
    assert mm.position_unit == "mm" and mm.criteria().position_unit == "mm" and "Kp [V/mm]" in mm.to_frame().columns
    assert "step_ise [mm² s]" in mm.criteria().to_frame().columns
    batch = run_scenarios(g / 10, [P], duration=2.0, amplitude=10.0, position_unit="mm")
    np.testing.assert_allclose(batch.integrals.ise[0], mm.integrals.ise, rtol=1e-12)
    assert batch.position_unit == "mm"
    a, b = linearise(P), linearise(P, position_unit="mm")
    np.testing.assert_allclose(b.C, 10 * a.C)
    with pytest.raises(ValueError, match=r"position_unit must be a length the emulator knows, one of \('m', 'cm', 'mm'\)"):
        run_closed_loop(g, duration=1.0, position_unit="in")
    with pytest.raises(ValueError, match="position_unit must be a length"):
        run_scenarios(g, [P], duration=1.0, position_unit="")


def test_the_rosenbrock_tolerances_reach_the_loop_and_the_scenario_batch():
    g = [paper.TABLE2["step"]]
    with pytest.raises(ValueError, match="atol .* applies to method='rosenbrock' only"):
        run_closed_loop(g, duration=1.0, method="rk4", atol=(1e-7, 1e-5, 1e9))
    from concurrent.futures import ThreadPoolExecutor
    with ThreadPoolExecutor(1) as ex:          # checked before any chunk runs: a ValueError, not a chunk's failure
        with pytest.raises(ValueError, match=r"atol must be 3 positive tolerances"):
            run_scenarios(g, [P], duration=1.0, atol=(1e-7, 1e-5), executor=ex)
        with pytest.raises(ValueError, match="atol .* applies to method='rosenbrock' only"):
            run_scenarios(g, [P], duration=1.0, atol=(1e-7, 1e-5, 1e9), method="rk4", executor=ex)
    quiet = {"noise": False, "quantise": False}
    ref = run_closed_loop(g, effects=quiet, method="rk4").x_p
    loose = run_closed_loop(g, effects=quiet)
    tight = run_closed_loop(g, effects=quiet, atol=(3e-9, 3e-7, 1e9))
    assert loose.settings["atol"] is None and tight.settings["atol"] == [3e-9, 3e-7, 1e9]
    assert np.abs(tight.x_p - ref).max() < 0.1 * np.abs(loose.x_p - ref).max()
    batch = run_scenarios(g, [P], effects=quiet, atol=(3e-9, 3e-7, 1e9))
    assert batch.settings["atol"] == [3e-9, 3e-7, 1e9]
    np.testing.assert_allclose(batch.integrals.ise[0], tight.integrals.ise, rtol=1e-12)
