"""summary.json: the runner writes each notebook's status, seconds, warnings and reported results by name."""

import json
import os
import re
from pathlib import Path

import nbformat
import numpy as np
import pytest

import ehatools as eha
from ehatools.summary import ENV_VAR, read_results, report

DOC = Path(__file__).resolve().parent.parent / "docs" / "guide" / "summary.md"


def _notebook(path, cells):
    nbformat.write(nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(c) for c in cells]), path)
    return path


def test_write_summary_statuses_warnings_and_results_by_name(tmp_path):
    """The runner's summary.json (the kernel side: tests/test_workbook.py's run of two notebooks)."""
    from ehatools.summary import write_summary
    from ehatools.notebook.kernels import NotebookRun

    def executed(name, outputs):
        cell = nbformat.v4.new_code_cell("x = 1")
        cell.outputs = outputs
        path = tmp_path / f"{name}.ipynb"
        nbformat.write(nbformat.v4.new_notebook(cells=[cell]), path)
        return NotebookRun(Path(f"/nb/{name}.ipynb"), path, tmp_path / f"{name}.html", 3.21)

    a = executed("01_a", [nbformat.v4.new_output("stream", name="stdout", text="fit 96 %\nWARNING: a finding, 3 cm\n"),
                          nbformat.v4.new_output("stream", name="stderr", text="UserWarning: a python warning\n")])
    b = executed("02_b", [])
    b = NotebookRun(b.source, b.executed, b.html, 1.5, "ValueError: bad record")
    results = {"01_a": [{"name": "fit_a", "value": 96.5, "unit": "%"},
                        {"name": "gains_a", "value": [0.9, 0.05, 0.005], "unit": ["V/cm", "V/(cm s)", "V s/cm"]}],
               "02_b": [{"name": "fit_a", "value": 1.0, "unit": "%"}]}
    summary = json.loads(write_summary(tmp_path, [a, b], results).read_text())
    nb_a, nb_b = summary["notebooks"]["01_a"], summary["notebooks"]["02_b"]
    assert nb_a == {"status": "ok", "error": None, "seconds": 3.21,
                    "warnings": ["WARNING: a finding, 3 cm", "UserWarning: a python warning"]}
    assert nb_b["status"] == "failed" and nb_b["error"] == "ValueError: bad record"
    res = summary["results"]
    assert res["fit_a"] == {"value": 96.5, "unit": "%", "notebook": "01_a"}     # the first notebook's is kept
    assert any("fit_a" in w and "01_a" in w for w in nb_b["warnings"])
    assert res["gains_a"]["value"] == [0.9, 0.05, 0.005] and res["gains_a"]["notebook"] == "01_a"


def test_report_outside_the_runner_and_bad_input(tmp_path, monkeypatch):
    monkeypatch.delenv(ENV_VAR, raising=False)
    assert report("x", 1.5, "cm") is None                   # nothing written, no output in a notebook
    path = tmp_path / "r.jsonl"
    monkeypatch.setenv(ENV_VAR, str(path))
    report("ident", {"mass": np.float64(3.5), "flag": np.bool_(True)}, {"mass": "kg", "flag": ""})
    report("nan_value", np.nan, "")
    assert read_results(path) == [{"name": "ident", "value": {"mass": 3.5, "flag": True},
                                   "unit": {"mass": "kg", "flag": ""}},
                                  {"name": "nan_value", "value": "nan", "unit": ""}]
    for bad in ("", "two words", None):
        with pytest.raises(ValueError, match="name"):
            report(bad, 1.0, "")
    with pytest.raises(ValueError, match="unit"):
        report("x", 1.0, 3)
    with pytest.raises(ValueError, match="value"):
        report("x", object(), "")
    path.write_text('{"name": "x"}\n')
    with pytest.raises(ValueError, match="line 1"):
        read_results(path)


def test_report_design_is_the_step_ise_on_the_model(tmp_path, monkeypatch):
    path = tmp_path / "r.jsonl"
    monkeypatch.setenv(ENV_VAR, str(path))
    model = eha.paper.eq18_tf()
    eha.report_design("d", [0.9, 0.05, 0.005], model, 10.0, amplitude=1.0)
    eha.report_design("none", None, model)
    got = {e["name"]: e for e in read_results(path)}
    assert got["d_step_ise"]["value"] == pytest.approx(0.1026, abs=5e-5)     # sweep's docstring example
    assert got["d_step_ise"]["unit"] == "cm² s"
    assert got["d_gains"]["unit"] == ["V/cm", "V/(cm s)", "V s/cm"]
    assert got["none_gains"]["value"] is None and got["none_step_ise"]["value"] is None


def _documented_names():
    names = []
    for line in DOC.read_text(encoding="utf-8").splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("|") and len(cells) == 4 and re.search(r"\b0[1-8]\b", cells[2]):
            names += re.findall(r"`([a-z0-9_]+)`", cells[0])
    return names


def test_every_documented_name_is_in_the_main_jobs_summary():
    names = _documented_names()
    assert len(names) >= 25
    folder = os.environ.get("EHATOOLS_WORKBOOK_HTML")
    if not folder:
        pytest.skip("EHATOOLS_WORKBOOK_HTML is not set: no main-job output to read (.ci/run sets it)")
    summary = json.loads((Path(folder) / "summary.json").read_text(encoding="utf-8"))
    missing = [n for n in names if n not in summary["results"]]
    assert not missing, f"documented in {DOC.name} but not in the run's summary.json: {missing}"
    for name in names:
        assert summary["results"][name]["notebook"][:2] in {"01", "02", "04", "05", "06", "07", "08"}
