"""Tests of what a calibration claims: the profile check, the flags, the stiff loop, the residuals' whiteness, and the record's zero and stroke (ehatools.identifiability, ehatools.calibration)."""

from dataclasses import replace
from pathlib import Path
import warnings

import numpy as np
import pytest

import ehatools as eha
from ehatools.calibration import CalibrationWarning, calibrate
from ehatools.emulator import run_loop
from ehatools.identifiability import CHI2_95, directions, noise_sigma, profile_check, profile_points, whiteness
from ehatools.pid import PIDBank
from test_calibration import record, truth

P0 = eha.EHAParams()


def stiff_record(pt, N=400, kp=12.0, Ts=0.05, seed=3):
    """A stiff P loop (Kp = 12 V/cm) on a slow sine: the position follows r whatever the rig."""
    t = np.arange(N) * Ts
    r = 15.0 + 4.0 * np.sin(2 * np.pi * 0.05 * t)
    x0 = (0.15, 0.0, pt.load_force / pt.area, 0.0)
    run = run_loop(PIDBank([[kp, 0, 0]], Ts), r, Ts, pt, n=1, x0=x0, seed=seed)
    return eha.IOData(u=run.u[0], y=run.y[0], Ts=Ts, extra={"r": r}, input_unit="V", output_unit="cm")


@pytest.fixture(scope="module")
def small():
    """One seed, a short closed-loop record, three free parameters (flow, friction, offset), the load known."""
    pt = truth(0)
    d = record(pt, "closed", 0, N=300)
    return pt, d, calibrate(d, params=known(pt), free=("rated_flow", "coulomb_friction", "valve_offset"),
                            controller={"Kp": 1.0}, max_nfev=15)


def known(pt):
    """The starting rig with the truth's load force (a known weight), the other fields at the defaults."""
    return replace(P0, load_force=pt.load_force)


def test_identifiable_parameter_passes_its_profile(small):
    pt, _, cal = small
    for k in ("rated_flow", "valve_offset"):
        assert cal.identifiable[k], cal.reasons[k]
        prof = cal.profiles[k]
        assert prof.passed and prof.low.rise >= CHI2_95 and prof.high.rise >= CHI2_95
        assert prof.low.value < cal.ci95[k][0] and prof.high.value > cal.ci95[k][1]    # beyond the interval
        assert "profile confirms" in cal.reasons[k]
    assert abs(cal.estimates["rated_flow"] / pt.rated_flow - 1) < 0.05
    assert abs(cal.estimates["valve_offset"] - pt.valve_offset) < 0.02


def test_flat_profile_is_flagged(small, monkeypatch):
    """A linearised interval that the profile does not confirm makes the parameter not identifiable."""
    d = small[1]

    def flat(values):                   # a cost that rises by only a fifth of the linearised prediction
        return [0.2 * ((v - 1.0) / 0.01) ** 2 for v in values]

    pts = profile_points(1.0, 0.01, (0.0, 2.0))
    prof = profile_check("x", 1.0, 0.01, pts, flat(v for v, _ in pts))
    assert not prof.passed and "flat profile below and above" in prof.verdict
    # in calibrate: a tighter threshold than the chi-square point cannot be met, so every profile is flat
    with monkeypatch.context() as m:
        m.setattr(eha.calibration, "CHI2_95", 1e9)
        cal = calibrate(d, params=known(small[0]), free=("rated_flow", "valve_offset"), controller={"Kp": 1.0},
                        max_nfev=15)
    for k in ("rated_flow", "valve_offset"):
        assert not cal.profiles[k].passed and not cal.identifiable[k]
        assert "flat profile" in cal.reasons[k] and "not identifiable" in cal.reasons[k]
    # profile=False skips it: the flags rest on the intervals
    cal = calibrate(d, params=known(small[0]), free=("rated_flow", "valve_offset"), controller={"Kp": 1.0},
                    max_nfev=15, profile=False)
    assert cal.profiles == {} and cal.identifiable["rated_flow"] and "not run" in cal.reasons["rated_flow"]


def test_stiff_loop_claims_no_twin():
    pt = truth(0)
    d = stiff_record(pt)
    with pytest.warns(CalibrationWarning, match="determines no twin"):
        cal = calibrate(d, params=known(pt), free=("rated_flow", "valve_offset"), controller={"Kp": 12.0},
                        max_nfev=10)
    # the linearised intervals alone would call both identifiable; the sensitivity says otherwise
    for k in ("rated_flow", "valve_offset"):
        assert 1.96 * cal.std[k] <= (0.02 if k == "valve_offset" else 0.05 * cal.estimates[k])
        assert cal.sensitivity[k] < eha.identifiability.SENSITIVITY_LIMIT
        assert not cal.identifiable[k] and "hardly depends" in cal.reasons[k]
    assert cal.insensitive and "NOT DETERMINED" in cal.summary()


def test_whiteness_matches_resid_band():
    rng = np.random.default_rng(0)
    e = rng.normal(size=2000)
    w = whiteness(e)
    R = np.array([e[:len(e) - k] @ e[k:] for k in range(26)]) / len(e)      # biased, no mean removal
    np.testing.assert_allclose(w.auto, R / R[0], rtol=1e-12)
    assert w.band == pytest.approx(2.58 / np.sqrt(2000)) and w.white
    coloured = np.convolve(e, np.ones(5) / 5, mode="same")
    assert not whiteness(coloured).white
    with pytest.raises(ValueError, match="residual 4 .* not finite"):
        whiteness(np.r_[e[:3], np.nan, e[4:]])


def test_whiteness_warns_on_a_structure_that_does_not_fit():
    """A record whose position carries a slow oscillation that no emulator parameter makes."""
    pt = truth(0)
    d = record(pt, "open", 0, N=400)
    y = d.y + 0.05 * np.sin(2 * np.pi * 0.7 * d.t)
    d2 = eha.IOData(u=d.u, y=y, Ts=d.Ts, input_unit="V", output_unit="cm")
    with pytest.warns(CalibrationWarning, match="not white"):
        cal = calibrate(d2, free=("rated_flow", "valve_offset"), max_nfev=8, profile=False, validation=(201, 400))
    assert not cal.whiteness.white and cal.whiteness.range == (201, 400)
    assert any("structure does not fit" in line for line in cal.report)


def test_noise_below_zero_is_accepted_and_far_outside_refused():
    pt = truth(0)
    d = record(pt, "open", 0, N=300)
    sigma = noise_sigma(d.y)
    assert 0.002 < sigma < 0.01                          # the record's 0.05 mm sensor noise, in cm
    low = eha.IOData(u=d.u, y=d.y - d.y.min() - 2 * sigma, Ts=d.Ts, input_unit="V", output_unit="cm")
    cal = calibrate(low, free=("rated_flow",), max_nfev=3, profile=False)      # 2 sigma below zero: accepted
    assert cal.position_offset == 0.0
    far = eha.IOData(u=d.u, y=d.y - d.y.min() - 1.0, Ts=d.Ts, input_unit="V", output_unit="cm")
    with pytest.raises(ValueError, match="outside the stroke .* by more than"):
        calibrate(far, free=("rated_flow",), max_nfev=3)
    # the record's zero given: the same record 1 cm below zero is the emulator 1 cm higher
    cal = calibrate(far, free=("rated_flow",), max_nfev=3, profile=False, position_offset=-d.y.min() - 1.0)
    run = cal.simulate(far)
    assert run.y[0] == pytest.approx(far.y[0], abs=0.05) and run.x_p[0] == pytest.approx(d.y[0] / 100, abs=5e-4)
    # the record's zero estimated: within the offsets that put the record on the stroke, and reported
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CalibrationWarning)
        cal = calibrate(far[:150], free=("rated_flow",), max_nfev=2, profile=False, position_offset="estimate")
    assert far.y.max() - 30.0 <= cal.position_offset <= far.y.min() + 0.05
    assert cal.position_offset_ci95 is not None and any(line.startswith("position_offset:") for line in cal.report)
    with pytest.raises(ValueError, match="position_offset must be"):
        calibrate(d, free=("rated_flow",), position_offset="zero")


def test_read_back_of_eq18_is_not_called_a_calibrated_emulator(small):
    """Notebook 09 prints the eq. (18) read-back's report whatever CALIBRATION is: titled as the read-back."""
    cal = small[2]
    rb = eha.paperrig.PaperRigReadBack(None, 0.0, 0j, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, pinned=cal,
                                       calibration=cal, arx_pinned=None, arx_free=None)
    assert cal.summary().startswith("calibrated emulator (closed-loop record, 3 free parameters")
    text = rb.summary()
    assert text.startswith("eq. (18) read back") and "calibrated emulator" not in text
    src = (Path(__file__).resolve().parents[1] / "notebooks" / "src" / "09_twin_calibration.py").read_text()
    section = src[src.index("## The paper's rig, read back"):src.index("## The emulator calibrated on the record")]
    assert "rb.summary()" in section
    assert ".calibration.summary()" not in section and ".pinned.summary()" not in section


def test_a_twin_of_a_stiff_loop_claims_no_twin(tmp_path, capsys):
    """Through CALIBRATION: twin_of warns (the library), the notebook's setup prints the caveat as a
    finding and goes on; the twin says it is no twin."""
    pt = truth(0)
    d = stiff_record(pt)
    with pytest.warns(CalibrationWarning, match="determines no twin"):
        twin = eha.twin_of(d, {"free": ["rated_flow", "valve_offset"], "max_nfev": 10}, controller={"Kp": 12.0},
                           reference="r")
    assert twin.calibration.insensitive and "determines no twin" in twin.label
    path = tmp_path / "stiff.csv"
    np.savetxt(path, np.c_[np.arange(d.N) * d.Ts, d.u, d.y, d.extra["r"]], delimiter=",", header="t,u,y,r",
               comments="", fmt="%.10g")
    capsys.readouterr()
    with warnings.catch_warnings():
        warnings.simplefilter("error", CalibrationWarning)              # printed, not raised
        setup = eha.notebook.notebook_setup(path, {"time": "t", "input": "u", "output": "y", "reference": "r"},
                                            position_unit="cm", orders=(2, 2, 1), controller={"Kp": 12.0},
                                            calibration={"free": ["rated_flow", "valve_offset"], "max_nfev": 10})
    assert not setup.calibrated or setup.twin.calibration.insensitive
    assert "WARNING: calibrate: this record hardly depends on any free parameter" in capsys.readouterr().out


def test_slow_creep_counts_as_motion():
    """Fast steps up and a slow creep back down move both ways (the one-way product rule must not fire)."""
    rng = np.random.default_rng(1)
    up = np.repeat([10.0, 12.0, 14.0, 16.0], 250)                  # four steps up, 1000 samples
    down = np.linspace(16.0, 10.0, 3000)                          # 6 cm back down at 0.002 cm per sample
    y = np.round(np.r_[up, down] + rng.normal(0, 0.004, 4000), 3)  # noise 0.04 mm, 0.01 mm quantisation
    share_up, share_down = directions([y])
    assert share_down > 0.3 and share_up + share_down == pytest.approx(1.0)     # far from one-way (< 5 %)
    assert noise_sigma(y) == pytest.approx(0.004, rel=0.3)
