"""ehatools.record and ehatools.recordedloop: one identification call, input offset, closed-loop
validation of a closed-loop record."""

import warnings

import numpy as np
import pytest
from scipy.signal import lfilter

import ehatools as eha
from ehatools.iodata import IOData
from ehatools.recordedloop import (ControllerMismatchWarning, check_controller, compare_closed_loop,
                                           controller_tf)
from ehatools.record import identify, load_record, sample_range

HANGING = "data/HangingLoad.csv"


def _hanging():
    """HangingLoad as IOData: col 0 t [s], 1 reference, 2 position, 3 valve command (no header)."""
    import pathlib

    path = pathlib.Path(__file__).resolve().parent.parent / HANGING
    t, r, y, u = np.loadtxt(path, delimiter=",").T
    return IOData(u, y, 0.02, extra={"r": r}, input_name="valve command", output_name="position",
                  output_unit="cm")


def _integrating_loop(kp=2.0, u0=0.4, n=3000, noise=1e-3, seed=1):
    """A P loop around an integrating ARX plant A y = B (u - u0) + e, with a staircase reference."""
    rng = np.random.default_rng(seed)
    A, B = np.array([1.0, -1.3, 0.3]), np.array([0.0, 0.02, 0.01])
    r = np.repeat(rng.uniform(0, 5, n // 200), 200)[:n]
    y = np.zeros(n + 2)                      # two samples of zero state (v = u - u0 = 0) before k = 0
    v = np.zeros(n + 2)
    for k in range(2, n + 2):
        y[k] = -A[1] * y[k - 1] - A[2] * y[k - 2] + B[1] * v[k - 1] + B[2] * v[k - 2] + noise * rng.standard_normal()
        v[k] = kp * (r[k - 2] - y[k]) - u0
    y, u = y[2:], v[2:] + u0
    return IOData(u, y, 0.05, extra={"r": r}), A, B


def test_input_offset_is_recovered_in_the_inputs_unit():
    rng = np.random.default_rng(0)
    u = rng.standard_normal(4000)
    y = lfilter([0, 0.5, 0.2], [1, -1.5, 0.7], u - 0.8) + 0.01 * rng.standard_normal(4000)
    m = eha.arx(IOData(u, y, 0.1, input_unit="V"), 2, 2, 1, input_offset=True)
    assert m.u_offset == pytest.approx(0.8, abs=5 * m.u_offset_std) and m.u_offset_std < 0.01
    np.testing.assert_allclose(m.A, [1, -1.5, 0.7], atol=0.01)
    assert f"u0 = {m.u_offset:.6g} V" in str(m)
    plain = eha.arx(IOData(u, y, 0.1), 2, 2, 1)
    assert plain.u_offset == 0.0 and plain.loss > 10 * m.loss          # without it the fit is much worse


def test_input_offset_on_an_integrating_closed_loop_record():
    data, A, B = _integrating_loop()
    m = eha.arx(data, 2, 2, 1, input_offset=True)
    assert m.u_offset == pytest.approx(0.4, rel=0.05)
    np.testing.assert_allclose(m.A, A, atol=0.02)


def test_offset_needs_a_static_gain():
    rng = np.random.default_rng(0)
    u = rng.standard_normal(500)
    y = lfilter([0, 1.0, -1.0], [1, -0.5], u)                           # B(1) = 0: no static gain
    with pytest.raises(ValueError, match="B\\(1\\)"):
        eha.arx(IOData(u, y, 0.1), 1, 2, 1, input_offset=True)


def test_identify_is_one_call_for_the_three_offset_choices():
    data, _, _ = _integrating_loop()
    keep = identify(data, (2, 2, 1), (1, 2000), (2001, 3000), offset="keep")
    rem = identify(data, (2, 2, 1), (1, 2000), (2001, 3000), offset="remove")
    est = identify(data, (2, 2, 1), (1, 2000), (2001, 3000), offset="estimate")
    assert keep.estimation.N == 2000 and keep.validation.N == 1000 and keep.input_level == 0.0
    assert rem.input_level == pytest.approx(data[:2000].u.mean()) and abs(rem.estimation.u.mean()) < 1e-12
    assert est.input_level == est.model.u_offset != 0.0
    with pytest.raises(ValueError, match="OFFSET must be one of"):
        identify(data, (2, 2, 1), offset="mean")
    with pytest.raises(ValueError, match="ORDERS must be three integers"):
        identify(data, (2, 2), offset="keep")
    with pytest.raises(ValueError, match=r"VALIDATION = \(2001, 9000\).*N = 3000"):
        identify(data, (2, 2, 1), (1, 2000), (2001, 9000))
    with pytest.raises(ValueError, match="ESTIMATION must be two integers"):
        sample_range(data, (1.0, 20), "ESTIMATION")


def test_closed_loop_simulation_recovers_a_simulated_record_exactly():
    data, A, B = _integrating_loop(noise=0.0)
    true = eha.ARXModel(A, B, 0.05, u_offset=0.4)
    res = compare_closed_loop(true, data, {"Kp": 2.0}, initial="zero")
    assert res.fit == pytest.approx(100.0, abs=1e-6) and res.controller_consistent
    np.testing.assert_allclose(res.uhat, data.u, atol=1e-9)
    # the same fit formula as compare
    assert res.fit == pytest.approx(100 * (1 - eha.nrmse(res.y, res.yhat)))


def test_closed_loop_matches_simulate_batch_for_a_pid():
    """python-control's loop here and closedloop.simulate_batch simulate the same PID loop."""
    plant = eha.ARXModel([1.0, -1.3, 0.3], [0.0, 0.02, 0.01], 0.05)
    n = 400
    r = np.repeat([0.0, 1.0, 3.0, 2.0], n // 4)
    gains = (2.0, 0.5, 0.05)
    batch = eha.simulate_batch(plant, [gains], reference=r, duration=n * 0.05)
    data = IOData(batch.u[0], batch.y[0], 0.05, extra={"r": r})
    res = compare_closed_loop(plant, data, {"Kp": 2.0, "Ki": 0.5, "Kd": 0.05}, initial="zero")
    np.testing.assert_allclose(res.yhat, batch.y[0], atol=1e-9)
    assert res.command_fit > 99.999


def test_controller_mismatch_is_reported_with_the_measured_mismatch():
    data, A, B = _integrating_loop()
    true = eha.ARXModel(A, B, 0.05, u_offset=0.4)
    with pytest.warns(ControllerMismatchWarning, match=r"fits the recorded 'u' by .* %.*RMS mismatch"):
        res = compare_closed_loop(true, data, {"Kp": 6.0})
    assert not res.controller_consistent and res.command_fit < 50
    with pytest.raises(ValueError, match="does not reproduce the record's command"):
        compare_closed_loop(true, data, {"Kp": 6.0}, on_mismatch="raise")
    fit, rms = check_controller({"Kp": 2.0}, data)
    assert fit > 99 and rms < 0.01
    with pytest.raises(ValueError, match="unknown key"):
        controller_tf({"kp": 2.0}, 0.05)
    import control as ct
    with pytest.raises(ValueError, match="dt = Ts"):
        controller_tf(ct.tf([1.0], [1.0, 1.0]), 0.05)
    with pytest.raises(ValueError, match="reference column 'ref' not found.*\\['r'\\]"):
        compare_closed_loop(true, data, {"Kp": 2.0}, reference="ref")


def test_discrete_transfer_function_controller():
    import control as ct

    data, A, B = _integrating_loop(noise=0.0)
    true = eha.ARXModel(A, B, 0.05, u_offset=0.4)
    res = compare_closed_loop(true, data, ct.tf([2.0], [1.0], 0.05), initial="zero")
    assert res.fit == pytest.approx(100.0, abs=1e-6)
    same = compare_closed_loop(true, data, {"num": [2.0], "den": [1.0]}, initial="zero")   # as in a TOML file
    np.testing.assert_allclose(same.yhat, res.yhat, atol=1e-12)
    pi = controller_tf({"num": [2.5, -2.0], "den": [1.0, -1.0]}, 0.05)
    assert pi.dt == 0.05 and np.allclose(pi.den[0][0], [1.0, -1.0])
    with pytest.raises(ValueError, match="improper"):
        controller_tf({"num": [1.0, 0.0, 0.0], "den": [1.0, 0.5]}, 0.05)
    with pytest.raises(ValueError, match="exactly the keys 'num' and 'den'"):
        controller_tf({"num": [1.0]}, 0.05)
    with pytest.raises(ValueError, match="nk = 0"):
        compare_closed_loop(eha.ARXModel([1.0, -0.5], [0.1, 0.2], 0.05), data, {"Kp": 2.0})


def test_load_record_passes_the_column_mapping_to_read_csv(tmp_path):
    f = tmp_path / "rig.csv"
    f.write_text("t [s],ref [mm],pos [mm],cmd [V]\n" + "\n".join(
        f"{0.02 * k:.2f},{1.0},{0.1 * k},{np.sin(k)}" for k in range(20)) + "\n")
    data = load_record(f, {"time": "t", "input": "cmd", "output": "pos", "reference": "ref"})
    assert data.Ts == pytest.approx(0.02) and data.output_unit == "mm" and "ref" in data.extra
    with pytest.raises(ValueError, match=r"COLUMNS: unknown key\(s\) \['inptu'\]"):
        load_record(f, {"inptu": "cmd"})


def test_hanging_load_closed_loop_fit_and_offset():
    """The measured HangingLoad record (P controller u = 3(r - y)): ARX221 on the first half."""
    data = _hanging()
    idn = identify(data, (2, 2, 1), (1, 8000), (8001, 16060), offset="estimate")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        cl = compare_closed_loop(idn, sample_range(data, (8001, 16060)), {"Kp": 3.0})
    assert cl.fit >= 90.0                                      # 94 % measured on this record
    assert -0.2 < idn.model.u_offset < -0.05                   # a steady command to hold the load
    # the recorded command column is not 3 (r - y): the check reports it instead of using it silently
    assert not cl.controller_consistent and any(issubclass(w.category, ControllerMismatchWarning) for w in caught)
    assert eha.compare(idn.model, idn.validation).fit < 0      # open loop, the integrator drifts


def test_hanging_load_through_load_record_as_the_example_params_say():
    import pathlib

    from ehatools.notebook.parameters import read_params

    root = pathlib.Path(__file__).resolve().parent.parent
    p = read_params(root / "examples" / "hanging_load.toml")
    data = load_record(p["RECORD"], p["COLUMNS"], position_unit=p["POSITION_UNIT"])
    assert data.N == 16060 and data.Ts == pytest.approx(0.02) and data.output_unit == "cm"
    idn = identify(data, p["ORDERS"], p["ESTIMATION"], p["VALIDATION"], offset=p["OFFSET"])
    with pytest.warns(ControllerMismatchWarning):
        cl = compare_closed_loop(idn, sample_range(data, p["VALIDATION"]), p["CONTROLLER"],
                                 reference=p["COLUMNS"]["reference"])
    assert cl.fit >= 90.0


def test_position_unit_fills_a_missing_unit_and_refuses_a_contradiction(tmp_path):
    f = tmp_path / "rig.csv"
    f.write_text("time [s],u [V],y,r\n" + "\n".join(f"{0.1 * k:.1f},{np.sin(k)},{0.1 * k},1" for k in range(20)))
    data = load_record(f, {"reference": "r"}, position_unit="mm")
    assert data.output_unit == "mm" and data.extra_units["r"] == "mm"
    g = tmp_path / "rig2.csv"
    g.write_text("time [s],u [V],y [cm]\n" + "\n".join(f"{0.1 * k:.1f},{np.sin(k)},{0.1 * k}" for k in range(20)))
    with pytest.raises(ValueError, match="POSITION_UNIT = 'mm' but the file's output column is in 'cm'"):
        load_record(g, position_unit="mm")


def test_the_reference_is_found_the_same_way_by_compare_closed_loop_and_calibrate():
    """reference=None: the signal "r", else the record's only extra signal; a name or a headerless
    file's index finds it too; an unknown one, or several candidates, is a ValueError naming them."""
    from ehatools.record import reference_name
    from ehatools.iodata import IOData
    z = np.zeros(4)
    one = IOData(z, z, 0.02, extra={"column 1": np.ones(4)})
    assert reference_name(one) == reference_name(one, 1) == reference_name(one, "COLUMN 1") == "column 1"
    both = IOData(z, z, 0.02, extra={"R": np.ones(4), "load": z})
    assert reference_name(both) == "R"
    assert reference_name(IOData(z, z, 0.02, extra={"r": z, "R": z})) == "r"
    two = IOData(z, z, 0.02, extra={"a": z, "b": z})
    with pytest.raises(ValueError, match=r"no reference column named 'r' .* 2 other extra signals \['a', 'b'\]"):
        reference_name(two)
    with pytest.raises(ValueError, match=r"reference column 'x' not found .* \['a', 'b'\]"):
        reference_name(two, "x")
    ramp = np.arange(4.0)
    with pytest.raises(ValueError, match="no reference column named 'r'"):
        compare_closed_loop(eha.ARXModel([1.0, -0.5], [0.0, 0.1, 0.2], 0.02),
                            IOData(ramp, ramp, 0.02, extra={"a": z, "b": z}), {"Kp": 2.0})
    import pathlib
    path = pathlib.Path(__file__).resolve().parent.parent / HANGING
    data = load_record(path, columns={"time": 0, "input": 3, "output": 2, "reference": 1}, position_unit="cm")
    assert list(data.extra) == ["column 1"]
    idn = identify(data, (2, 2, 1), (1, 8000), (8001, 16060), offset="estimate")
    val = sample_range(data, (8001, 16060))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert compare_closed_loop(idn, val, {"Kp": 3.0}).fit == compare_closed_loop(idn, val, {"Kp": 3.0},
                                                                                      reference=1).fit


def test_columns_may_be_named_as_the_header_writes_them(tmp_path):
    """A header's own text ("pos [mm]") names a column as well as its bare name; a unit that contradicts
    the file's, or a reference that is not a column, is refused where the record is read."""
    f = tmp_path / "rig.csv"
    f.write_text("pos [mm],time [s],cmd [%],ref [mm]\n1,0,0.5,2\n2,0.02,0.4,2\n3,0.04,0.3,2\n4,0.06,0.2,2\n")
    a = load_record(f, columns={"time": "time [s]", "input": "cmd [%]", "output": "pos [mm]", "reference": "ref [mm]"})
    b = load_record(f, columns={"time": "time", "input": "cmd", "output": "pos", "reference": "ref"})
    assert np.array_equal(a.y, b.y) and a.output_unit == "mm" and a.input_unit == "%" and a.Ts == pytest.approx(0.02)
    assert list(a.extra) == ["ref"]
    with pytest.raises(ValueError, match=r"output: column 'pos \[cm\]' is in 'mm' in the file"):
        load_record(f, columns={"time": "time", "input": "cmd", "output": "pos [cm]"})
    with pytest.raises(ValueError, match=r"input: column 'command' not found; columns found: .* without their \[unit\]"):
        load_record(f, columns={"time": "time", "input": "command", "output": "pos"})
    with pytest.raises(ValueError, match=r"COLUMNS\['reference'\] = 'reference' is not a column of the file; .*\['ref'\]"):
        load_record(f, columns={"time": "time", "input": "cmd", "output": "pos", "reference": "reference"})
