"""The workbook runner finds the numbered notebooks and refuses an empty folder."""

import pytest

from ehatools.workbook import NOTEBOOKS, find_notebooks


def test_finds_the_numbered_notebooks_in_order():
    names = [p.name[:2] for p in find_notebooks(NOTEBOOKS)]
    assert names == ["01", "02", "03", "04", "05", "06"]


def test_empty_folder_is_a_clear_error(tmp_path):
    with pytest.raises(ValueError, match="no numbered notebooks"):
        find_notebooks(tmp_path)


def test_parameter_override_is_injected_after_the_parameters_cell_and_executed(tmp_path):
    import nbformat

    from ehatools.workbook import inject_parameters, run_notebook

    nb = nbformat.v4.new_notebook(cells=[
        nbformat.v4.new_code_cell("import math"),
        nbformat.v4.new_code_cell("CSV_PATH = 'shipped.csv'\nORDERS = (3, 3, 1)", metadata={"tags": ["parameters"]}),
        nbformat.v4.new_code_cell("print(CSV_PATH, sum(ORDERS))"),
    ])
    src = tmp_path / "01_tiny.ipynb"
    nbformat.write(nb, src)
    before = src.read_bytes()
    run = run_notebook(src, tmp_path / "out", timeout=60, parameters={"CSV_PATH": "my_rig.csv", "ORDERS": (2, 2, 1)})
    assert run.error is None and run.html.exists()
    done = nbformat.read(run.executed, as_version=4)
    assert done.cells[2].metadata["tags"] == ["injected-parameters"]
    assert "".join(done.cells[3].outputs[0]["text"]).strip() == "my_rig.csv 5"
    assert src.read_bytes() == before                         # the source notebook is untouched
    with pytest.raises(ValueError, match="identifiers"):
        inject_parameters(nb, {"not a name": 1})
    with pytest.raises(ValueError, match="tagged 'parameters'"):
        inject_parameters(nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("x = 1")]), {"x": 2})


def test_unknown_parameter_is_an_error_and_failing_cells_leave_no_stale_output(tmp_path):
    import nbformat

    from ehatools.workbook import inject_parameters, run_notebook

    params = nbformat.v4.new_code_cell("CSV_PATH = 'x.csv'", metadata={"tags": ["parameters"]})
    stale = nbformat.v4.new_code_cell("print('never runs')")
    stale.outputs = [nbformat.v4.new_output("stream", name="stdout", text="shipped result\n")]
    nb = nbformat.v4.new_notebook(cells=[params, nbformat.v4.new_code_cell("assert False, 'bad data'"), stale])
    with pytest.raises(ValueError, match=r"unknown parameter\(s\) \['CSV_PAHT'\].*CSV_PATH"):
        inject_parameters(nb, {"CSV_PAHT": "mine.csv"})
    src = tmp_path / "02_fails.ipynb"
    nbformat.write(nb, src)
    run = run_notebook(src, tmp_path / "out", timeout=60)
    assert run.error is not None and "bad data" in run.error
    done = nbformat.read(run.executed, as_version=4)
    assert done.cells[2].outputs == [] and done.cells[2].execution_count is None


def test_parameter_values_are_literals_and_existing_relative_paths_become_absolute(tmp_path, monkeypatch):
    from ehatools.workbook import _literal

    (tmp_path / "mine.csv").write_text("time,u,y\n")
    monkeypatch.chdir(tmp_path)
    assert _literal("(2, 2, 1)") == (2, 2, 1) and _literal("0.05") == 0.05
    assert _literal("mine.csv") == str(tmp_path / "mine.csv")
    assert _literal("missing.csv") == "missing.csv"


def test_find_notebooks_and_main_document_their_returns():
    from ehatools.workbook import main

    assert "list of pathlib.Path" in find_notebooks.__doc__.split("Returns\n")[1]
    assert "exit status" in main.__doc__.split("Returns\n")[1]
