"""The workbook on real hydraulic records: data/HangingLoad.csv through examples/hanging_load.toml.

``python -m ehatools.workbook --params examples/hanging_load.toml`` must run every notebook to the end
on the measured closed-loop record (P controller, Ts = 0.02 s, no header), and notebook 02 must find the
model's closed-loop fit of at least 90 % (94 % measured on this record).  Notebooks 05-09 calibrate the
emulator on the record and run on that twin, none ending early for want of one.  A second record,
data/MotorRotation.csv (open loop, examples/motor_rotation.toml), runs to the end too: its findings are
warnings, not stops, and the notebooks that need a twin end early (``END:``).

Each test runs the notebooks whose path on its record nothing else covers, with CI's smaller settings
(:data:`FAST`); the README's command runs them all with the example's settings.
"""

import re
from pathlib import Path

import nbformat

from ehatools.notebook.cli import main
from ehatools.notebook.locate import NOTEBOOKS, find_notebooks

EXAMPLE = NOTEBOOKS.parent / "examples" / "hanging_load.toml"

# CI's settings: every path of every notebook, with less work in each: 5 s runs instead of 10 s (the load step of
# 05 at half of that), a coarser brute-force grid (06, 07), Step 7 in fewer rounds (04), 20 experiments and
# one peer seed (07), fewer scenarios on a coarser Kp grid (08)
FAST = ["-p", "DURATION", "5.0", "-p", "DISTURBANCE_AT", "2.5", "-p", "GRID", "(12, 6, 11)", "-p", "MAX_ROUNDS", "3",
        "-p", "BUDGET", "20", "-p", "N_SEEDS", "1", "-p", "N_SCENARIOS", "30", "-p", "N_DESIGN", "4",
        "-p", "ROBUST_KP", "(0.5, 8.0, 5)"]


def _stdout(nb):
    return "\n".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
                     if o.get("output_type") == "stream" and o.get("name") == "stdout")


def _run(tmp_path, capsys, params, numbers, extra=()):
    """Run the notebooks ``numbers`` ("01", ...) with ``params``; every one must end ok. Their stdout by number."""
    paths = [p for p in find_notebooks(NOTEBOOKS) if p.name[:2] in numbers]
    status = main(["--params", str(params), "--out", str(tmp_path), *extra, *map(str, paths)])
    lines = capsys.readouterr().out.splitlines()
    for p in paths:
        line = next(ln for ln in lines if ln.startswith(p.name))
        assert " ok " in line, line
    assert status == 0
    return {p.name[:2]: _stdout(nbformat.read(tmp_path / p.name, as_version=4)) for p in paths}


def test_the_workbook_runs_on_hanging_load(tmp_path, capsys):
    """The notebooks with a closed-loop or a twin path: 01 (the load's input offset), 02 (the closed-loop
    validation), 05-09 (the recorded loop, and the twin calibrated on the record). 03 and 04 (model only:
    the MotorRotation test below runs them) and 10 (the export, whose loop check runs in the main job on the
    shipped record) run on this record with the README's command."""
    out = _run(tmp_path, capsys, EXAMPLE, ("01", "02", "05", "06", "07", "08", "09"), FAST)
    closed = float(re.search(r"closed-loop fit:\s+(-?[\d.]+) %", out["02"]).group(1))
    open_loop = float(re.search(r"\(open loop:\s+(-?[\d.]+) %\)", out["02"]).group(1))
    assert closed >= 90.0 and open_loop < closed
    assert "the validation that fits this record: closed loop" in out["02"]
    u0 = float(re.search(r"input level u0 = (-?[\d.eE+-]+)", out["01"]).group(1))
    assert -0.2 < u0 < -0.05                       # the steady command that holds the load
    assert "model in the recorded loop: fit" in out["05"]
    assert "the 'experiments' below run on the calibrated emulator, Ts = 0.02 s" in out["05"]
    fit = float(re.search(r"calibrated emulator: closed-loop validation fit ([\d.]+) %", out["09"]).group(1))
    arx = float(re.search(r"ARX model on the same split: closed-loop validation fit ([\d.]+) %", out["09"]).group(1))
    assert fit >= 93.0 and fit > arx
    for nb in ("05", "06", "07", "08", "09"):      # every one runs on the twin, none ends for want of one
        assert "twin: the calibrated emulator, Ts = 0.02 s; a recorded controller" in out[nb], nb
    for nb in ("05", "06", "07"):
        assert "END:" not in out[nb], nb
    for nb in ("06", "07", "08"):
        assert "twin: calibrated emulator" in out[nb], nb
    assert re.search(r"constrained optimum: Kp = [\d.]+ command unit/cm", out["06"])
    assert re.search(r"calibrated emulator: \d+ experiments", out["07"])
    nb08 = out["08"]                               # robust or not, the scenario sections run
    assert re.search(r"(robust optimum|closest to robust feasibility): Kp = [\d.]+ command unit/cm", nb08)
    assert "hurts most: " in nb08 and "Table 2 (sine)   nominal ISE" in nb08
    assert Path(tmp_path / "index.html").exists()


def test_the_model_notebooks_run_on_motor_rotation(tmp_path, capsys):
    """An open-loop record of another machine (ARX221 fits its validation half by 74 %), at Ts = 0.02 s and
    without a calibration, so without a twin: notebooks 01-04, where such a record used to stop the workbook,
    print their findings as warnings with the number and go on; 05 tunes on the model and ends where the twin
    is needed, saying why. (All of them run on it with ``python -m ehatools.workbook --params
    examples/motor_rotation.toml``.)"""
    out = _run(tmp_path, capsys, EXAMPLE.with_name("motor_rotation.toml"), ("01", "02", "03", "04", "05"), FAST)
    assert re.search(r"WARNING: validation fit [\d.]+ % is poor for a model to design on", out["02"])
    nb05 = out["05"]
    assert "no twin (this data has Ts = 0.02 s and no CALIBRATION" in nb05 and re.search(r"step: Kp = [\d.]+", nb05)
    assert "END: this data has Ts = 0.02 s and no CALIBRATION" in nb05 and "the 'experiments' below" not in nb05
