"""The whole workbook on a real hydraulic record: data/HangingLoad.csv through examples/hanging_load.toml.

``python -m ehatools.workbook --params examples/hanging_load.toml`` must run every notebook to the end
on the measured closed-loop record (P controller, Ts = 0.02 s, no header), and notebook 02 must find the
model's closed-loop fit of at least 90 % (94 % measured on this record).  Notebooks 05-08 calibrate the
emulator on the record and run their emulator parts on it, without a skip note.  A second record,
data/MotorRotation.csv (open loop, examples/motor_rotation.toml), runs to the end too: its findings are
warnings, not stops.
"""

import re
from pathlib import Path

import nbformat

from ehatools.notebook.cli import main
from ehatools.notebook.locate import NOTEBOOKS, find_notebooks

EXAMPLE = NOTEBOOKS.parent / "examples" / "hanging_load.toml"


def _stdout(nb):
    return "\n".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
                     if o.get("output_type") == "stream" and o.get("name") == "stdout")


# CI's settings: part of the work of 07 and 08 (fewer peer seeds, notebook 08's QUICK scenario set); the
# full run with the example's settings is the README's command
FAST = ["-p", "N_SEEDS", "2", "-p", "QUICK", "True"]


def test_the_workbook_runs_on_hanging_load(tmp_path, capsys):
    """Every notebook but 04 (whose model-only path the MotorRotation test below runs) and 10 (the export,
    whose loop check runs in the main job on the shipped record); all of them run on this record with the
    README's command."""
    paths = [p for p in find_notebooks(NOTEBOOKS) if p.name[:2] not in ("04", "10")]
    status = main(["--params", str(EXAMPLE), "--out", str(tmp_path), *FAST, *map(str, paths)])
    lines = capsys.readouterr().out.splitlines()
    names = [p.name for p in paths]
    for name in names:
        line = next(ln for ln in lines if ln.startswith(name))
        assert " ok " in line, line
    assert status == 0

    nb02 = _stdout(nbformat.read(tmp_path / "02_validation.ipynb", as_version=4))
    closed = float(re.search(r"closed-loop fit:\s+(-?[\d.]+) %", nb02).group(1))
    open_loop = float(re.search(r"\(open loop:\s+(-?[\d.]+) %\)", nb02).group(1))
    assert closed >= 90.0 and open_loop < closed
    assert "the validation that fits this record: closed loop" in nb02
    nb01 = _stdout(nbformat.read(tmp_path / "01_identification.ipynb", as_version=4))
    u0 = float(re.search(r"input level u0 = (-?[\d.eE+-]+)", nb01).group(1))
    assert -0.2 < u0 < -0.05                       # the steady command that holds the load
    out = {n: _stdout(nbformat.read(tmp_path / n, as_version=4)) for n in names}
    nb05 = out["05_simulation_vs_experiment.ipynb"]
    assert "model in the recorded loop: fit" in nb05
    fit = float(re.search(r"calibrated emulator: closed-loop validation fit ([\d.]+) %", nb05).group(1))
    arx = float(re.search(r"ARX model on the same split: closed-loop validation fit ([\d.]+) %", nb05).group(1))
    assert fit >= 93.0 and fit > arx
    assert "the 'experiments' below run on the calibrated emulator, Ts = 0.02 s" in nb05
    for name in names[3:]:                                     # 05-08: no emulator part skipped
        assert "NOTE:" not in out[name], name
    for name in names[4:]:
        assert "rig: calibrated emulator" in out[name], name
    assert re.search(r"constrained optimum: Kp = [\d.]+ command unit/cm", out["06_constrained_design.ipynb"])
    assert re.search(r"calibrated emulator: \d+ experiments", out["07_tuning_in_few_experiments.ipynb"])
    nb08 = out["08_robust_gains.ipynb"]                        # robust or not, the scenario sections run
    assert re.search(r"(robust optimum|closest to robust feasibility): Kp = [\d.]+ command unit/cm", nb08)
    assert "hurts most: " in nb08 and "Table 2 (sine)   nominal ISE" in nb08
    assert Path(tmp_path / "index.html").exists()


def test_the_model_notebooks_run_on_motor_rotation(tmp_path, capsys):
    """An open-loop record of another machine (ARX221 fits its validation half by 74 %): notebooks 01-04, where
    such a record used to stop the workbook, print their findings as warnings with the number and go on, and
    05, whose emulator parts are skipped with a note (no calibration, Ts = 0.02 s).
    (All eight run on it with ``python -m ehatools.workbook --params examples/motor_rotation.toml``.)"""
    names = [p for p in find_notebooks(NOTEBOOKS) if p.name[:2] in ("01", "02", "03", "04", "05")]
    status = main(["--params", str(EXAMPLE.with_name("motor_rotation.toml")), "--out", str(tmp_path),
                   *map(str, names)])
    lines = capsys.readouterr().out.splitlines()
    for name in (p.name for p in names):
        line = next(ln for ln in lines if ln.startswith(name))
        assert " ok " in line, line
    assert status == 0
    nb02 = _stdout(nbformat.read(tmp_path / "02_validation.ipynb", as_version=4))
    assert re.search(r"WARNING: validation fit [\d.]+ % is poor for a model to design on", nb02)
    nb05 = _stdout(nbformat.read(tmp_path / "05_simulation_vs_experiment.ipynb", as_version=4))
    assert "NOTE:" in nb05 and "checks done" in nb05
