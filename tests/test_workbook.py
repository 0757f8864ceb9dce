"""The workbook runner finds the numbered notebooks and refuses an empty folder."""

import pytest

from ehatools.workbook import NOTEBOOKS, find_notebooks


def test_finds_the_five_numbered_notebooks_in_order():
    names = [p.name[:2] for p in find_notebooks(NOTEBOOKS)]
    assert names == ["01", "02", "03", "04", "05"]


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
