"""Tests of ehatools.calibration: recovery on emulator records, the covariance, the fit %, bad input."""

from dataclasses import replace

import numpy as np
import pytest

import ehatools as eha
from ehatools.calibration import CalibrationWarning, calibrate
from ehatools.emulator import run_loop, run_open_loop
from ehatools.experiment import _FREQS, multisine
from ehatools.identifiability import covariance
from ehatools.pid import PIDBank
from ehatools.uncertainty import UncertaintyModel

P0 = eha.EHAParams()
FREE = ("rated_flow", "coulomb_friction", "valve_offset", "load_force", "mass", "bulk_modulus")


def truth(seed):
    """The shipped rig with known perturbed flow, friction, null offset and load force."""
    rng = np.random.default_rng(seed)
    return replace(P0, rated_flow=P0.rated_flow * 0.82 * (1 + 0.05 * rng.uniform(-1, 1)),
                   coulomb_friction=340.0 * (1 + 0.1 * rng.uniform(-1, 1)),
                   valve_offset=0.12 + 0.03 * rng.uniform(-1, 1), load_force=3000.0 * (1 + 0.1 * rng.uniform(-1, 1)))


def record(pt, loop, seed, N=1000, Ts=0.05):
    """A noisy, quantised emulator record: closed-loop multisine (Kp = 1 V/cm) or open-loop command."""
    t = np.arange(N) * Ts
    x0 = (0.15, 0.0, pt.load_force / pt.area, 0.0)
    if loop == "closed":
        r = 15.0 + multisine(t, _FREQS, 4.0 / np.sqrt(len(_FREQS)), seed)
        run = run_loop(PIDBank([[1.0, 0, 0]], Ts), r, Ts, pt, n=1, x0=x0, seed=seed + 100)
        return eha.IOData(u=run.u[0], y=run.y[0], Ts=Ts, extra={"r": r}, input_unit="V", output_unit="cm")
    u = pt.valve_offset + 0.4 * multisine(t, _FREQS, 1.0, seed) / 3
    run = run_open_loop(pt, u, Ts, x0=x0, seed=seed + 100)
    return eha.IOData(u=run.u, y=run.y, Ts=Ts, input_unit="V", output_unit="cm")


@pytest.fixture(scope="module")
def closed():
    pt = truth(0)
    return pt, calibrate(record(pt, "closed", 0), free=FREE, controller={"Kp": 1.0}, profile=False)


@pytest.mark.parametrize("loop", ["closed", "open"])
def test_recovery(loop, closed):
    pt, cal = closed if loop == "closed" else (truth(1), None)
    if cal is None:
        cal = calibrate(record(pt, "open", 1), free=FREE, profile=False)
    assert cal.converged
    for k in FREE:
        true, est = getattr(pt, k), cal.estimates[k]
        lo, hi = cal.ci95[k]
        assert lo <= true <= hi, (k, true, lo, hi)                      # the interval covers the truth
        if cal.identifiable[k]:
            tol = 0.02 if k == "valve_offset" else 0.05 * abs(true)
            assert abs(est - true) <= tol, (k, est, true)
    # at Ts = 0.05 s these are determined only weakly, and flagged so, with the reason
    for k in ("mass", "bulk_modulus", "coulomb_friction"):
        assert not cal.identifiable[k], k
    assert "Nyquist" in cal.reasons["mass"] and "hydraulic mode" in cal.reasons["mass"]
    assert "valve_offset" in cal.free and (cal.identifiable["valve_offset"] or loop == "open")
    assert cal.fit > 95


def test_closed_loop_identifies_flow_offset_load(closed):
    pt, cal = closed
    assert cal.identifiable["valve_offset"] and cal.identifiable["load_force"]
    # the flow gain is well determined by its own interval, though correlated >= 0.99 with the Coulomb
    # friction: the marginal interval accounts for the correlation, so it is identifiable
    assert abs(cal.correlation.loc["rated_flow", "coulomb_friction"]) >= 0.99
    assert cal.identifiable["rated_flow"] and not cal.identifiable["coulomb_friction"]
    assert abs(cal.estimates["rated_flow"] / pt.rated_flow - 1) < 0.05
    # the advice to fix one goes to the poorly determined friction, never to the flow gain
    assert "fix coulomb_friction" in cal.reasons["coulomb_friction"]
    assert "fix rated_flow" not in cal.reasons["rated_flow"] and "fix one" not in cal.reasons["rated_flow"]
    assert "correlated" in cal.reasons["rated_flow"]      # the correlation is still reported
    frame = cal.to_frame()
    assert list(frame["parameter"]) == list(FREE) and frame["identifiable"].sum() == 3
    assert "estimation fit" in cal.summary()


def test_fit_and_simulate_match_compare(closed):
    pt, cal = closed
    d = record(pt, "closed", 0)
    run = cal.simulate(d, x0=cal.x0[0])
    y, yh = d.y, run.y
    fit = 100 * (1 - np.linalg.norm(y - yh) / np.linalg.norm(y - y.mean()))   # MATLAB compare's fit
    assert fit == pytest.approx(cal.fit, abs=1e-9)
    assert run.y.shape == d.y.shape and run.r is not None


def test_from_calibration(closed):
    pt, cal = closed
    um = UncertaintyModel.from_calibration(cal)
    assert um.nominal == cal.params
    for k in ("valve_offset", "load_force"):
        assert (um.ranges[k].low, um.ranges[k].high) == pytest.approx(cal.ci95[k])
    assert "mass" in um.ranges and "coulomb_friction" in um.ranges
    assert len(eha.sample_scenarios(4, um, seed=0)) == 4


def test_covariance_against_numpy():
    rng = np.random.default_rng(3)
    J = rng.normal(size=(200, 3)) * np.array([1e3, 1.0, 1e-4])
    c = covariance(J, 0.25)
    cov, corr = c.covariance, c.correlation
    ref = 0.25 * np.linalg.inv(J.T @ J)
    np.testing.assert_allclose(cov, ref, rtol=1e-9)
    sd = np.sqrt(np.diag(ref))
    np.testing.assert_allclose(corr, ref / np.outer(sd, sd), rtol=1e-9, atol=1e-12)


def test_covariance_product_is_undetermined():
    rng = np.random.default_rng(4)
    a, b = rng.normal(size=100), rng.normal(size=100)
    J = np.column_stack([a, 2.0 * a, b])          # parameters 0 and 1 enter only together
    c = covariance(J, 1.0)
    cov, corr = c.covariance, c.correlation
    assert np.isinf(cov[0, 0]) and np.isinf(cov[1, 1]) and np.isfinite(cov[2, 2])
    assert corr[0, 1] == -1.0


def test_product_report_rated_flow_command_gain():
    pt = truth(2)
    d = record(pt, "open", 2, N=300)
    cal = calibrate(d, free=("rated_flow", "command_gain", "valve_offset"), params=replace(P0, valve_offset=0.1),
                    max_nfev=8)
    assert not cal.identifiable["rated_flow"] and not cal.identifiable["command_gain"]
    assert "product" in cal.reasons["rated_flow"]


# ------------------------------------------------------------------------------------ bad input

@pytest.fixture(scope="module")
def short():
    pt = truth(0)
    return record(pt, "closed", 0, N=200)


def test_bad_free_name(short):
    with pytest.raises(ValueError, match="'masss' is not an EHAParams field"):
        calibrate(short, free=("masss",), controller={"Kp": 1.0})
    with pytest.raises(ValueError, match="measurement chain"):
        calibrate(short, free=("sensor_noise",), controller={"Kp": 1.0})


def test_bad_bounds(short):
    with pytest.raises(ValueError, match="physical range"):
        calibrate(short, free=("mass",), bounds={"mass": (-1.0, 20.0)}, controller={"Kp": 1.0})
    with pytest.raises(ValueError, match="outside its bounds"):
        calibrate(short, free=("mass",), bounds={"mass": (20.0, 30.0)}, controller={"Kp": 1.0})


def test_too_short(short):
    with pytest.raises(ValueError, match="too short"):
        calibrate(short[:40], free=FREE, controller={"Kp": 1.0})


def test_controller_without_reference(short):
    d = eha.IOData(u=short.u, y=short.y, Ts=short.Ts, output_unit="cm")
    with pytest.raises(ValueError, match="reference column"):
        calibrate(d, free=("rated_flow",), controller={"Kp": 1.0})


def test_stop_throughout(short):
    d = eha.IOData(u=np.full(60, 10.0), y=np.linspace(29.9, 29.95, 60), Ts=short.Ts, output_unit="cm")
    with pytest.raises(ValueError, match="end stop"):
        calibrate(d, free=("rated_flow",))


def test_unknown_unit(short):
    d = eha.IOData(u=short.u, y=short.y, Ts=short.Ts, output_unit="V", extra={"r": short.extra["r"]})
    with pytest.raises(ValueError, match=r"calibrate needs the record's positions in a length unit, .* in 'V': "
                                         r"give length_scale"):
        calibrate(d, free=("rated_flow",), controller={"Kp": 1.0})
    with pytest.raises(ValueError, match="max_nfev must be >= 1"):
        calibrate(d, free=("rated_flow",), max_nfev=0, length_scale=0.01)
    with pytest.raises(ValueError, match=r"controller\['Ki'\] must be a finite real number"):
        calibrate(d, free=("rated_flow",), controller={"Kp": 1.0, "Ki": "0.1"}, length_scale=0.01)


def test_not_converged_is_reported(short):
    with pytest.warns(CalibrationWarning, match="did not converge"):
        cal = calibrate(short, free=("rated_flow", "valve_offset"), controller={"Kp": 1.0}, max_nfev=1)
    assert not cal.converged and "NOT CONVERGED" in cal.summary()
