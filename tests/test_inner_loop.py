"""Records without a command channel (only r and y: the loop closed inside the rig's controller):
modelled as the inner closed loop r -> y, with no emulator, and said so."""

import numpy as np
import pytest

import ehatools as eha
from ehatools.record import inner_loop_note, is_inner_loop
from ehatools.notebook.setup import controller_weights
from ehatools.twin import NO_COMMAND


def _write(path, with_command=False, N=400, Ts=0.01):
    """A servo axis's record: a staircase set point r and the position y of its inner loop [mm]."""
    rng = np.random.default_rng(0)
    r = 2.0 * (np.floor(np.arange(N) / 50) % 3)
    y = np.zeros(N)
    for k in range(N - 1):
        y[k + 1] = 0.9 * y[k] + 0.1 * r[k]
    y += 0.002 * rng.standard_normal(N)
    cols = {"time [s]": np.arange(N) * Ts, "r [mm]": r, "y [mm]": y}
    if with_command:
        cols["u [V]"] = 3.0 * (r - y)
    path.write_text(",".join(cols) + "\n" + "\n".join(",".join(f"{v:.6g}" for v in row)
                                                    for row in zip(*cols.values())) + "\n")
    return path


def test_reference_without_input_is_the_inner_loop(tmp_path):
    path = _write(tmp_path / "axis.csv")
    before = path.read_bytes()
    for columns in ({"reference": "r"}, {"reference": "r", "input": None}):
        data = eha.load_record(path, columns)
        assert is_inner_loop(data)
        assert data.input_unit == data.output_unit == "mm"
        assert np.array_equal(data.u[:60], 2.0 * (np.arange(60) >= 50))
    note = inner_loop_note(data)
    assert "inner closed loop r -> y" in note and "mm/mm" in note
    idn = eha.identify(data, (1, 1, 1), (1, 300), (301, 400))
    assert idn.model.input_unit == "mm"
    assert idn.model.A[1] == pytest.approx(-0.9, abs=0.01)     # the loop's own pole, from r to y
    assert path.read_bytes() == before


def test_a_file_with_a_command_column_is_read_as_before(tmp_path):
    data = eha.load_record(_write(tmp_path / "axis.csv", with_command=True), {"reference": "r"})
    assert not is_inner_loop(data) and data.input_unit == "V" and inner_loop_note(data) == ""
    with pytest.raises(ValueError, match="needs COLUMNS\\['reference'\\]"):
        eha.load_record(tmp_path / "axis.csv", {"input": None})


def test_notebook_setup_has_no_twin_and_says_why(tmp_path, capsys):
    path = _write(tmp_path / "axis.csv", Ts=0.05)                # at the shipped rig's Ts: still no twin
    setup = eha.notebook.notebook_setup(path, {"reference": "r"}, orders=(1, 1, 1), estimation=(1, 300),
                               calibration={"free": ["rated_flow"]})
    assert setup.twin is None and not setup.has_twin and setup.inner_loop
    assert setup.no_twin == NO_COMMAND and "valve command" in setup.no_twin
    assert "the plant: the inner closed loop r -> y" in setup.capabilities()
    assert setup.summary().endswith("twin: none; model: the inner closed loop r -> y")
    assert setup.reference is None
    assert not setup.check_u_limits((-10.0, 10.0)) and setup.check_u_limits((-5.0, 5.0))
    assert "set point's range" in capsys.readouterr().out
    inner_loop_note(setup.data, show=True)
    assert capsys.readouterr().out.startswith("NOTE: no command recorded")
    with pytest.raises(ValueError, match="no command channel"):
        eha.notebook.notebook_setup(path, {"reference": "r"}, orders=(1, 1, 1), controller={"Kp": 1.0})


def test_controller_weights_are_the_designs_settings():
    assert controller_weights({"Kp": 1.0, "Kd": 0.1, "c": 0}) == {"b": 1.0, "c": 0.0}
    assert controller_weights({"Kp": 1.0}) == {} and controller_weights(None) == {}
    assert controller_weights(eha.PID(1.0, 0.0, 0.1, 0.05, b=0.5)) == {"b": 0.5, "c": 1.0}
    with pytest.raises(ValueError, match="set-point weight c"):
        controller_weights({"Kp": 1.0, "c": -1})


def test_no_controller_check_without_a_command(tmp_path):
    data = eha.load_record(_write(tmp_path / "axis.csv"), {"reference": "r"})
    with pytest.raises(ValueError, match="no command channel"):
        eha.recordedloop.check_controller({"Kp": 1.0}, data)


def test_a_record_without_a_command_scales_its_reference_as_the_input(tmp_path):
    """SCALE['reference'] applies to the set point, which is the input of a record without a command (a DAQ
    export of volts, as a servo-hydraulic press's controller logs them)."""
    import numpy as np

    import ehatools as eha

    path = tmp_path / "press.csv"
    t = np.arange(200) * 0.001
    r = 0.1 * np.sin(2 * np.pi * 2 * t)
    np.savetxt(path, np.c_[t, r, 0.9 * r], delimiter=",", header="time,cmd,pos", comments="")
    data = eha.load_record(path, {"reference": "cmd", "output": "pos"},
                           scale={"reference": {"scale": 10.0, "unit": "mm"}, "output": {"scale": 10.0, "unit": "mm"}})
    assert eha.record.is_inner_loop(data) and data.input_unit == "mm" and data.output_unit == "mm"
    np.testing.assert_allclose(data.u, 10.0 * r)
    with pytest.raises(ValueError, match="no command channel: its input is the reference 'cmd'"):
        eha.load_record(path, {"reference": "cmd", "output": "pos"},
                        scale={"reference": {"scale": 10.0}, "input": {"scale": 2.0}})
