"""The twin of a record (the shipped emulator, or the emulator calibrated on the record) and the notebooks' setup."""

from dataclasses import replace

import numpy as np
import pytest

import ehatools as eha
from ehatools.record import SHIPPED_RECORD


@pytest.fixture(scope="module")
def shipped():
    return eha.load_record(SHIPPED_RECORD)


def test_shipped_record_gets_the_shipped_emulator(shipped):
    twin = eha.twin_of(shipped)
    assert twin.params == eha.EHAParams() and twin.Ts == 0.05 and twin.calibration is None
    assert twin.label == "shipped emulator" and twin.run_kw() == {"params": eha.EHAParams(), "Ts": 0.05, "command_unit": "V",
                                                            "position_unit": "cm"}
    assert twin.uncertainty().nominal == eha.EHAParams()


def test_no_twin_at_another_ts_without_calibration(shipped):
    other = eha.IOData(u=shipped.u, y=shipped.y, Ts=0.02, input_unit="V", output_unit="cm")
    assert eha.twin_of(other) is None


def test_calibration_on_the_shipped_record_gives_back_the_generating_parameters(shipped):
    """The shipped data were made by EHAParams() in a P loop u = 1.0 V/cm (r - y): calibrated on them, every
    identifiable free parameter's 95 % interval covers the value the data were generated with."""
    twin = eha.twin_of(shipped, {"free": ["rated_flow", "valve_offset", "load_force"],
                                 "estimation": [1, 1001], "validation": [1001, 2000], "profile": False},
                       controller={"Kp": 1.0}, reference="r")
    cal, true = twin.calibration, eha.EHAParams()
    assert twin.label == "calibrated emulator" and twin.Ts == 0.05
    assert twin.command_unit == "V" and twin.run_kw()["command_unit"] == "V"     # the shipped record's command unit
    for name in cal.free:
        lo, hi = cal.ci95[name]
        assert lo <= getattr(true, name) <= hi, (name, cal.ci95[name], getattr(true, name))
    assert cal.identifiable["rated_flow"] and cal.identifiable["valve_offset"]
    assert cal.validation_fit > 99.0


def test_stroke_zero_and_profile_reach_the_calibration(shipped, monkeypatch):
    """CALIBRATION's stroke [m], position_offset [position unit] and profile are passed to calibrate."""
    seen = {}

    def fake(data, **kw):
        seen.update(kw)
        raise RuntimeError("stop")

    monkeypatch.setattr(eha.twin, "calibrate", fake)
    with pytest.raises(RuntimeError):
        eha.twin_of(shipped, {"free": ["rated_flow"], "stroke": 0.25, "position_offset": "estimate",
                                   "profile": False}, controller={"Kp": 1.0}, reference="r")
    assert seen["params"].stroke == 0.25 and seen["position_offset"] == "estimate" and seen["profile"] is False
    with pytest.raises(ValueError, match="'stroke' must be"):
        eha.twin_of(shipped, {"free": ["rated_flow"], "stroke": -1.0})
    with pytest.raises(ValueError, match="'profile' must be"):
        eha.twin_of(shipped, {"free": ["rated_flow"], "profile": "yes"})


def test_bad_calibration_settings_are_named(shipped, monkeypatch):
    with pytest.raises(ValueError, match="unknown key"):
        eha.twin_of(shipped, {"free": ["rated_flow"], "bound": {}})
    with pytest.raises(ValueError, match="'free'"):
        eha.twin_of(shipped, {"estimation": [1, 100]})
    with pytest.raises(ValueError, match="mapping"):
        eha.twin_of(shipped, ["rated_flow"])
    mm = eha.IOData(u=shipped.u, y=shipped.y * 10, Ts=0.05, input_unit="V", output_unit="mm",
                    extra={"r": shipped.extra["r"] * 10})
    calls = []
    monkeypatch.setattr(eha.twin, "calibrate", lambda *a, **k: calls.append(a))
    bare = eha.IOData(u=shipped.u, y=shipped.y, Ts=0.05, input_unit="V", extra={"r": shipped.extra["r"]})
    with pytest.raises(ValueError, match=r"CALIBRATION needs the record's positions in a length unit, one of .* in ''"):
        eha.twin_of(bare, {"free": ["valve_offset"], "max_nfev": 30}, controller={"Kp": 0.1}, reference="r")
    assert calls == []                                  # refused before the fit, not after it


def test_a_twin_of_a_record_in_mm_answers_in_mm(shipped):
    """The shipped record with its positions in mm: the calibrated twin's runs take gains per mm and give
    the cm twin's responses scaled (ISE x 100), and its linear Ms is the same."""
    cal = {"free": ["rated_flow", "valve_offset"], "estimation": [1, 1001], "validation": [1001, 2000], "max_nfev": 20,
           "profile": False}
    mm = eha.IOData(u=shipped.u, y=shipped.y * 10, Ts=0.05, input_unit="V", output_unit="mm",
                    extra={"r": shipped.extra["r"] * 10})
    cm_twin = eha.twin_of(shipped, cal, controller={"Kp": 1.0}, reference="r")
    mm_twin = eha.twin_of(mm, cal, controller={"Kp": 0.1}, reference="r")
    assert mm_twin.position_unit == "mm" and mm_twin.run_kw()["position_unit"] == "mm" and cm_twin.position_unit == "cm"
    for name in cal["free"]:
        assert getattr(mm_twin.params, name) == pytest.approx(getattr(cm_twin.params, name), rel=1e-6)
    g = np.array([[0.9, 0.05, 0.01]])
    a = eha.run_closed_loop(g, duration=3.0, seed=1, **cm_twin.run_kw())
    b = eha.run_closed_loop(g / 10, amplitude=10.0, duration=3.0, seed=1, **{**cm_twin.run_kw(), "position_unit": "mm"})
    np.testing.assert_allclose(b.y, 10 * a.y, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(b.integrals.ise, 100 * a.integrals.ise, rtol=1e-9)
    assert b.position_unit == "mm" and "Kp [V/mm]" in b.to_frame().columns
    ms_cm = eha.emulator_evaluator(cm_twin.params, "step_ise", {"Ms": 10.0}, duration=2.0, Ts=0.05)(g)["Ms"]
    ms_mm = eha.emulator_evaluator(cm_twin.params, "step_ise", {"Ms": 10.0}, duration=2.0, Ts=0.05,
                              position_unit="mm")(g / 10)["Ms"]
    np.testing.assert_allclose(ms_mm, ms_cm, rtol=1e-9)


def test_a_run_starts_with_the_load_held():
    """With a constant load force the default operating point holds it: no sag before the step."""
    p = replace(eha.EHAParams(), load_force=3000.0)
    run = eha.run_closed_loop([[2.0, 0.0, 0.0]], reference=np.zeros(40), params=p, duration=2.0,
                              effects={"noise": False, "quantise": False})
    assert np.abs(run.y).max() < 0.05               # [cm]; from P_L = 0 the load would drop the piston first
    held = eha.run_scenarios([[2.0, 0.0, 0.0]], [p, eha.EHAParams()], duration=2.0, effects={"noise": False})
    single = [eha.run_closed_loop([[2.0, 0.0, 0.0]], params=q, duration=2.0, effects={"noise": False}).ise[0]
              for q in (p, eha.EHAParams())]
    np.testing.assert_allclose(held.ise[:, 0], single, rtol=1e-12)


def test_notebook_setup_gives_the_notebooks_record_model_and_twin(capsys):
    s = eha.notebook.notebook_setup(SHIPPED_RECORD, None, None, None, (3, 3, 1), (1, 1001), (1001, 2000), "keep")
    ref = eha.identify(eha.load_record(SHIPPED_RECORD), (3, 3, 1), (1, 1001), (1001, 2000), offset="keep").model
    assert np.array_equal(s.model.A, ref.A) and np.array_equal(s.model.B, ref.B)
    assert s.units == ("cm", "V") and s.shipped and s.has_twin and s.twin.params == eha.EHAParams()
    assert s.reference is None and s.data.N == 2000            # an open-loop record has no reference
    assert s.summary() == "ARX331, Ts = 0.05 s; twin: shipped emulator"
    assert not s.calibrated and s.calibration is None and not s.recorded_controller and s.loop == "open-loop"
    assert s.capabilities() == ("this record: the shipped one; twin: the shipped emulator, Ts = 0.05 s; no recorded "
                                "controller (open loop); the plant: valve command -> position")
    s.end_unless(True, "never printed")
    assert capsys.readouterr().out == ""
    other = eha.IOData(u=s.data.u, y=s.data.y, Ts=0.02, input_unit="V", output_unit="cm")
    idn221 = eha.identify(other, (2, 2, 1), (1, 1001))
    bare = eha.notebook.NotebookSetup(other, idn221, None, False, ("cm", "V"), "r", "no twin here", controller={"Kp": 2.0})
    assert not bare.has_twin and bare.summary().endswith("twin: none") and bare.summary().startswith("ARX221")
    assert bare.recorded_controller and bare.loop == "closed-loop" and bare.recorded_gains == {
        "recorded controller": [2.0, 0.0, 0.0]}
    assert "no twin (no twin here)" in bare.capabilities() and "a user record" in bare.capabilities()
    bare.end_unless(bare.has_twin, "no twin here")      # outside IPython: the line only
    assert capsys.readouterr().out == "END: no twin here. The notebook ends here.\n"
    with pytest.raises(ValueError, match="CALIBRATION"):
        eha.notebook.notebook_setup(SHIPPED_RECORD, calibration=["rated_flow"])


def test_check_u_limits_warns_only_for_the_volt_default_on_another_unit(capsys):
    s = eha.notebook.notebook_setup(SHIPPED_RECORD, None, None, None, (3, 3, 1), (1, 1001), (1001, 2000), "keep")
    assert s.check_u_limits((-10, 10)) and capsys.readouterr().out == ""          # the record is in V
    pct = eha.notebook.NotebookSetup(s.data, s.idn, None, False, ("mm", "%"), None)
    assert not pct.check_u_limits((-10.0, 10.0))
    assert "WARNING: U_LIMITS = (-10.0, 10.0) is the paper valve's range in V, but this record's command is in '%'" \
        in capsys.readouterr().out
    assert pct.check_u_limits((-100, 100)) and capsys.readouterr().out == ""      # set by the user
    np.testing.assert_array_equal(s.per_unit(eha.paper.TABLE2["sine"]), eha.paper.TABLE2["sine"])   # cm: as given
    np.testing.assert_allclose(pct.per_unit([[1.0, 0.1, 0.01]]), [[0.1, 0.01, 0.001]])             # per mm
    bare = eha.notebook.NotebookSetup(s.data, s.idn, None, False, ("position unit", "command unit"), None)
    np.testing.assert_array_equal(bare.per_unit([1.0, 0.1, 0.01]), [1.0, 0.1, 0.01])             # no length


def test_notebook_setup_gives_a_closed_loop_records_reference_as_its_key():
    """COLUMNS["reference"] = 1 of a headerless file: setup.reference is the key "column 1", so
    data.extra[setup.reference] is the recorded reference (an index would find nothing there)."""
    import pathlib
    import warnings
    path = pathlib.Path(__file__).resolve().parent.parent / "data" / "HangingLoad.csv"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        s = eha.notebook.notebook_setup(path, {"time": 0, "reference": 1, "output": 2, "input": 3}, None, "cm", (2, 2, 1),
                               (1, 8000), (8001, 16060), "estimate", controller={"Kp": 3.0})
    assert s.reference == "column 1" and s.twin is None
    assert np.array_equal(s.data.extra[s.reference], np.loadtxt(path, delimiter=",")[:, 1])


def test_end_unless_makes_the_later_cells_empty_until_the_setup_cell_runs_again(monkeypatch, capsys):
    """In a kernel, :meth:`NotebookSetup.end_unless` installs an input transformer that empties every later cell;
    the cell that imports ehatools (a new run from the top) removes it and runs as written."""
    import IPython

    from ehatools.notebook.setup import _skip_rest

    shell = type("Shell", (), {"input_transformers_cleanup": []})()
    monkeypatch.setattr(IPython, "get_ipython", lambda: shell)
    s = eha.notebook.NotebookSetup(eha.load_record(SHIPPED_RECORD), None, None, False, ("cm", "V"), None, "no twin")
    s.end_unless(False, "no twin")
    s.end_unless(False, "no twin")
    assert shell.input_transformers_cleanup == [_skip_rest]          # installed once
    assert capsys.readouterr().out.count("END: no twin. The notebook ends here.") == 2
    assert _skip_rest(["x = 1\n", "print(x)\n"]) == []
    setup_cell = ["import numpy as np\n", "import ehatools as eha\n"]
    assert _skip_rest(setup_cell) == setup_cell and shell.input_transformers_cleanup == []
