"""The whole workbook on a real hydraulic record: data/HangingLoad.csv through examples/hanging_load.toml.

``python -m ehatools.workbook --params examples/hanging_load.toml`` must run every notebook to the end
on the measured closed-loop record (P controller, Ts = 0.02 s, no header), and notebook 02 must find the
model's closed-loop fit of at least 90 % (94 % measured on this record); notebook 06 runs
its model parts and skips the emulator parts with a note.
"""

import re
from pathlib import Path

import nbformat

from ehatools.workbook import NOTEBOOKS, find_notebooks, main

EXAMPLE = NOTEBOOKS.parent / "examples" / "hanging_load.toml"


def _stdout(nb):
    return "\n".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
                     if o.get("output_type") == "stream" and o.get("name") == "stdout")


def test_every_notebook_runs_on_hanging_load(tmp_path, capsys):
    status = main(["--params", str(EXAMPLE), "--out", str(tmp_path)])
    lines = capsys.readouterr().out.splitlines()
    names = [p.name for p in find_notebooks(NOTEBOOKS)]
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
    nb05 = _stdout(nbformat.read(tmp_path / "05_simulation_vs_experiment.ipynb", as_version=4))
    assert "model in the recorded loop: fit" in nb05
    assert "NOTE: this data has Ts = 0.02 s" in nb05           # the emulator part skipped, visibly
    nb06 = _stdout(nbformat.read(tmp_path / "06_beyond_the_paper.ipynb", as_version=4))
    assert "NOTE: this data has Ts = 0.02 s" in nb06           # the emulator parts skipped, visibly
    assert re.search(r"constrained optimum: Kp = [\d.]+ command unit/cm", nb06)   # part 1 on the model
    assert re.search(r"identified model: \d+ experiments", nb06)                  # part 2 tunes on the model
    assert Path(tmp_path / "index.html").exists()
