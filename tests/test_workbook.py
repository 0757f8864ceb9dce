"""The workbook runner finds the numbered notebooks and refuses an empty folder."""

import json
from pathlib import Path

import nbformat
import pytest

from ehatools.notebook.locate import NOTEBOOKS, find_notebooks


def test_finds_the_numbered_notebooks_in_order():
    names = [p.name[:2] for p in find_notebooks(NOTEBOOKS)]
    assert names == ["01", "02", "03", "04", "05", "06", "07", "08", "09", "10"]


def test_empty_folder_is_a_clear_error(tmp_path):
    with pytest.raises(ValueError, match="no numbered notebooks"):
        find_notebooks(tmp_path)


def test_parameter_override_is_injected_after_the_parameters_cell_and_executed(tmp_path):
    import nbformat

    from ehatools.notebook.cells import inject_parameters
    from ehatools.notebook.kernels import run_notebook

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
    with pytest.raises(ValueError, match="not a Python identifier"):
        inject_parameters(nb, {"not a name": 1})
    with pytest.raises(ValueError, match="tagged 'parameters'"):
        inject_parameters(nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("x = 1")]), {"x": 2})


def test_unknown_parameter_is_an_error_and_failing_cells_leave_no_stale_output(tmp_path):
    import nbformat

    from ehatools.notebook.cells import inject_parameters
    from ehatools.notebook.kernels import run_notebook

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


# ------------------------------------------------------------------ one parameter vocabulary

def _two_notebooks(tmp_path):
    """01 sets CSV_PATH and ORDERS, 02 sets CSV_PATH and VALIDATION; both print what they got."""
    import nbformat

    def nb(name, params, body):
        cells = [nbformat.v4.new_code_cell("import sys"),
                 nbformat.v4.new_code_cell(params, metadata={"tags": ["parameters"]}),
                 nbformat.v4.new_code_cell(body)]
        path = tmp_path / name
        nbformat.write(nbformat.v4.new_notebook(cells=cells), path)
        return path

    a = nb("01_a.ipynb", "CSV_PATH = 'x.csv'\nORDERS = (3, 3, 1)\nGRID = range(1, 5)",
           "print(CSV_PATH, ORDERS)\nfrom ehatools.summary import report\nreport('orders_a', list(ORDERS), '')")
    b = nb("02_b.ipynb", "CSV_PATH = 'x.csv'\nVALIDATION = (1001, 2000)\nCONTROLLER = None",
           "print(CSV_PATH, VALIDATION, CONTROLLER)")
    return [a, b]


def _main(argv, capsys):
    from ehatools.notebook.cli import main

    status = main(argv)
    return status, capsys.readouterr()


@pytest.mark.parametrize("argv, message", [
    (["-p", "FOO", "1"], "-p FOO: unknown parameter: no notebook's parameters cell sets it"),
    (["-p", "1BAD", "2"], "parameter name '1BAD' is not a Python identifier"),
    (["-p", "ORDERS", "(3, 3"], "-p ORDERS '(3, 3': not a Python literal"),
    (["-p", "ORDERS", "3"], "3 is a number, but 01_a.ipynb sets ORDERS to a tuple"),
    (["-p", "GRID", "range(1, 3)"], "-p GRID 'range(1, 3)': not a Python literal"),
])
def test_bad_command_lines_are_one_line_errors_before_any_kernel(tmp_path, capsys, monkeypatch, argv, message):
    from ehatools.notebook import runner

    paths = _two_notebooks(tmp_path)
    monkeypatch.setattr(runner, "run_notebook", lambda *a, **k: pytest.fail("a kernel was started"))
    status, out = _main([str(p) for p in paths] + argv, capsys)
    assert status == 2 and out.out == ""
    lines = out.err.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in out.err


def test_missing_notebook_is_one_line(tmp_path, capsys):
    status, out = _main([str(tmp_path / "09_nope.ipynb")], capsys)
    assert status == 2 and out.err.strip().splitlines() == [
        f"python -m ehatools.workbook: error: notebook not found: {tmp_path / '09_nope.ipynb'}"]


@pytest.mark.parametrize("name", ["03", "03_design_space_sweep", "03_design_space_sweep.ipynb",
                                  str(NOTEBOOKS / "03_design_space_sweep.ipynb")])
def test_a_notebook_is_named_by_number_stem_file_name_or_path(name, capsys, monkeypatch):
    from ehatools.notebook import cli

    seen = []
    monkeypatch.setattr(cli, "run_workbook", lambda out, paths, *a: seen.extend(paths) or [])
    status, out = _main([name], capsys)
    assert status == 0, out.err
    assert seen == [(NOTEBOOKS / "03_design_space_sweep.ipynb").resolve()]


def test_an_error_shown_by_a_cell_that_ran_fails_the_notebook(tmp_path, monkeypatch):
    """A figure the inline backend cannot draw (``plt.show()`` of a log axis with no positive
    value) is an error output of a cell whose execution is ok, so nbclient does not raise it.
    The kernel's outputs are replayed here, as a real kernel gives them, to spare a kernel start."""
    import nbclient
    import nbformat

    from ehatools.notebook import kernels
    from ehatools.notebook.kernels import run_notebook

    def execute(self, **kw):
        self.nb.cells[1].outputs = [nbformat.v4.new_output(
            "error", ename="ValueError", evalue="Data cannot be log-scaled because all values are <= 0.",
            traceback=[])]
        self.nb.cells[2].outputs = [nbformat.v4.new_output("stream", name="stdout", text="after\n")]
        return self.nb

    monkeypatch.setattr(nbclient.NotebookClient, "execute", execute)
    monkeypatch.setattr(kernels, "render_html", lambda nb, html: html)
    path = tmp_path / "01_log.ipynb"
    cells = [nbformat.v4.new_code_cell("import matplotlib.pyplot as plt"),
             nbformat.v4.new_code_cell("fig, ax = plt.subplots()\nax.set(yscale='log')\nplt.show()"),
             nbformat.v4.new_code_cell("print('after')")]
    nbformat.write(nbformat.v4.new_notebook(cells=cells), path)
    run = run_notebook(path, tmp_path / "out")
    assert run.error == "cell 2: ValueError: Data cannot be log-scaled because all values are <= 0. (an error output)"


def test_an_unknown_notebook_name_lists_the_workbook(capsys):
    status, out = _main(["11"], capsys)
    assert status == 2 and "notebook not found: 11 (neither a file nor a notebook of" in out.err
    assert "03_design_space_sweep" in out.err


def test_a_name_only_some_notebooks_set_goes_to_those(tmp_path, capfd):
    """Also: the kernels' own stderr (captured at the file descriptor) has no TCP warning."""
    import nbformat

    paths = _two_notebooks(tmp_path)
    out_dir = tmp_path / "out"
    status, out = _main([str(p) for p in paths] + ["--out", str(out_dir), "-p", "ORDERS", "(2, 2, 1)",
                                                    "-p", "VALIDATION", "(1, 10)", "-p", "CSV_PATH", "mine.csv",
                                                    "-p", "CONTROLLER", "{'Kp': 3.0}"], capfd)
    assert status == 0, out.err
    texts = {}
    for p in paths:
        done = nbformat.read(out_dir / p.name, as_version=4)
        texts[p.name] = "".join(done.cells[3].outputs[0]["text"]).strip()
    assert texts == {"01_a.ipynb": "mine.csv (2, 2, 1)", "02_b.ipynb": "mine.csv (1, 10) {'Kp': 3.0}"}
    assert "TCP without encryption" not in out.err + out.out
    summary = json.loads((out_dir / "summary.json").read_text())        # written beside index.html
    assert summary["results"] == {"orders_a": {"value": [2, 2, 1], "unit": "", "notebook": "01_a"}}
    assert [v["status"] for v in summary["notebooks"].values()] == ["ok", "ok"]
    assert all(v["seconds"] > 0 and v["warnings"] == [] for v in summary["notebooks"].values())


def test_params_file_is_read_and_p_overrides_it(tmp_path, capsys):
    from ehatools.notebook.parameters import gather_parameters, read_params

    paths = _two_notebooks(tmp_path)
    (tmp_path / "rig").mkdir()
    f = tmp_path / "rig" / "rig.toml"
    f.write_text('CSV_PATH = "../data/rig.csv"\nORDERS = [2, 2, 1]\n[CONTROLLER]\nKp = 3.0\n')
    params = read_params(f)
    assert params == {"CSV_PATH": str(tmp_path / "data" / "rig.csv"), "ORDERS": (2, 2, 1),
                      "CONTROLLER": {"Kp": 3.0}}
    got = gather_parameters(paths, [("ORDERS", "(4, 4, 1)")], str(f))
    assert got["ORDERS"] == (4, 4, 1) and got["CONTROLLER"] == {"Kp": 3.0}

    f.write_text('CSV_PATH = "x.csv"\nORDRES = [2, 2, 1]\n')
    status, out = _main([str(p) for p in paths] + ["--params", str(f)], capsys)
    assert status == 2 and len(out.err.strip().splitlines()) == 1
    assert f"unknown key 'ORDRES' in {f}" in out.err
    f.write_text('ORDERS = [2, 2, 1\n')
    status, out = _main([str(p) for p in paths] + ["--params", str(f)], capsys)
    assert status == 2 and f"--params {f}: not valid TOML" in out.err and len(out.err.strip().splitlines()) == 1
    f.write_text('ORDERS = "2 2 1"\n')
    status, out = _main([str(p) for p in paths] + ["--params", str(f)], capsys)
    assert status == 2 and "ORDERS" in out.err and "a tuple" in out.err


def test_a_params_file_for_the_whole_workbook_runs_one_of_its_notebooks(tmp_path, capsys):
    """A key only a notebook left out sets is not an error: it is left out, with a note; a key no
    notebook of the folder sets still is one."""
    from ehatools.notebook.parameters import gather_parameters, read_params
    from ehatools.notebook.runner import run_workbook

    a, b = _two_notebooks(tmp_path)
    f = tmp_path / "rig.toml"
    f.write_text('CSV_PATH = "x.csv"\nORDERS = [2, 2, 1]\nVALIDATION = [1, 10]\n')
    notes = []
    got = gather_parameters([b], [], str(f), note=notes.append)
    assert set(got) == {"CSV_PATH", "VALIDATION"} and notes == [
        "not used by the notebooks run here (their other notebooks set them): ORDERS"]
    status, out = _main([str(b), "--params", str(f), "--out", str(tmp_path / "out")], capsys)
    assert status == 0, out.err
    runs = run_workbook(tmp_path / "api", [b], parameters=read_params(f))     # the API takes it as well
    assert runs[0].error is None
    assert "not used by the notebooks run here (their other notebooks set them): ORDERS" in out.out
    f.write_text('CSV_PATH = "x.csv"\nORDRES = [2, 2, 1]\n')
    status, out = _main([str(b), "--params", str(f)], capsys)
    assert status == 2 and f"unknown key 'ORDRES' in {f}" in out.err


def test_an_injection_error_is_that_notebooks_failed_line(tmp_path):
    import nbformat

    from ehatools.notebook.kernels import run_notebook

    src = tmp_path / "03_noparams.ipynb"
    nbformat.write(nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("x = 1")]), src)
    run = run_notebook(src, tmp_path / "out", timeout=60, parameters={"x": 2})
    assert run.error.startswith("parameter injection:") and "tagged 'parameters'" in run.error
    assert run.html.exists()


def test_default_notebooks_dir_outside_a_checkout(tmp_path):
    """A non-editable install has no notebooks/ beside the package: ./notebooks, else a clear error."""
    from ehatools.notebook.locate import default_notebooks_dir

    site = tmp_path / "site-packages"
    site.mkdir()
    clone = tmp_path / "clone"
    (clone / "notebooks").mkdir(parents=True)
    (clone / "notebooks" / "01_x.ipynb").write_text("{}")
    assert default_notebooks_dir(site, cwd=clone) == clone / "notebooks"
    with pytest.raises(ValueError, match="installed outside a checkout.*name the notebooks"):
        default_notebooks_dir(site, cwd=tmp_path)
    assert default_notebooks_dir() == NOTEBOOKS                  # this checkout


def test_parse_value_rules(tmp_path, monkeypatch):
    from ehatools.notebook.parameters import parse_value

    (tmp_path / "mine.csv").write_text("time,u,y\n")
    monkeypatch.chdir(tmp_path)
    path_default = {"01_a.ipynb": "../data/x.csv"}
    assert parse_value("CSV_PATH", "mine.csv", path_default) == str(tmp_path / "mine.csv")
    assert parse_value("CSV_PATH", "missing.csv", path_default) == "missing.csv"
    assert parse_value("ORDERS", "(2, 2, 1)", {"01_a.ipynb": (3, 3, 1)}) == (2, 2, 1)
    assert parse_value("TS", "0.02", {"01_a.ipynb": None}) == 0.02
    assert parse_value("ESTIMATION", "None", {"01_a.ipynb": (1, 1001)}) is None
    assert parse_value("OFFSET", "estimate", {"01_a.ipynb": "keep"}) == "estimate"
    assert parse_value("POSITION_UNIT", "mm", {"01_a.ipynb": None}) == "mm"     # a bare word where None is set
    with pytest.raises(ValueError, match="not a Python literal"):
        parse_value("ORDERS", "(3, 3", {"01_a.ipynb": None})                 # a broken literal stays an error
    with pytest.raises(ValueError, match="not a Python literal"):
        parse_value("GRID", "range", {"01_a.ipynb": (1, 2)})
    with pytest.raises(ValueError, match="-p REMOVE_MEANS: 0 is a number, but 01_a.ipynb sets REMOVE_MEANS to a bool"):
        parse_value("REMOVE_MEANS", "0", {"01_a.ipynb": False})


def test_example_params_files_use_the_workbook_vocabulary():
    """The example files read, point at records in data/ and use only names the notebooks set."""
    from ehatools.notebook.cells import parameter_defaults
    from ehatools.notebook.parameters import read_params

    known = set().union(*(parameter_defaults(nbformat.read(p, as_version=4)) for p in find_notebooks(NOTEBOOKS)))
    params = read_params(NOTEBOOKS.parent / "examples" / "hanging_load.toml")
    assert Path(params["RECORD"]) == (NOTEBOOKS.parent / "data" / "HangingLoad.csv").resolve()
    assert Path(params["RECORD"]).exists()
    assert set(params) <= {"RECORD", "COLUMNS", "TS", "ESTIMATION", "VALIDATION", "ORDERS", "OFFSET",
                           "POSITION_UNIT", "CONTROLLER", "CALIBRATION", "ROBUST_KI", "ROBUST_KD"} and set(params) <= known
    assert params["COLUMNS"] == {"time": 0, "reference": 1, "output": 2, "input": 3}
    assert params["CONTROLLER"] == {"Kp": 3.0}
    motor = read_params(NOTEBOOKS.parent / "examples" / "motor_rotation.toml")
    assert Path(motor["RECORD"]) == (NOTEBOOKS.parent / "data" / "MotorRotation.csv").resolve()
    assert set(motor) <= known and "CALIBRATION" not in motor


def test_kernels_do_not_inherit_mplbackend_unless_asked(tmp_path, monkeypatch):
    """MPLBACKEND=Agg in the caller's environment (as .ci/run exports) must not reach the kernels: the
    executed notebooks would carry no figures.  --mpl-backend sets one on purpose."""
    import nbformat

    from ehatools.notebook.kernels import kernel_environment, run_notebook

    monkeypatch.setenv("MPLBACKEND", "Agg")
    assert "MPLBACKEND" not in kernel_environment() and kernel_environment("svg")["MPLBACKEND"] == "svg"
    nb = nbformat.v4.new_notebook(cells=[
        nbformat.v4.new_code_cell("import os\nprint(os.environ.get('MPLBACKEND', 'unset'))"),
        nbformat.v4.new_code_cell("import matplotlib.pyplot as plt\nplt.plot([0, 1]);"),
    ])
    src = tmp_path / "01_fig.ipynb"
    nbformat.write(nb, src)
    run = run_notebook(src, tmp_path / "out", timeout=60)
    done = nbformat.read(run.executed, as_version=4)
    backend = "".join(done.cells[0].outputs[0]["text"]).strip()   # ipykernel picks its inline backend itself
    assert run.error is None and backend in ("unset", "module://matplotlib_inline.backend_inline")
    assert any("image/png" in o.get("data", {}) for o in done.cells[1].outputs)      # the figure is kept
    run = run_notebook(src, tmp_path / "agg", timeout=60, mpl_backend="Agg")
    done = nbformat.read(run.executed, as_version=4)
    assert "".join(done.cells[0].outputs[0]["text"]).strip() == "Agg"
    assert not any("image/png" in o.get("data", {}) for o in done.cells[1].outputs)


def test_kernels_side_by_side_share_the_cores_in_blas_threads(tmp_path, monkeypatch):
    """run_notebook(threads=) gives the kernel that many BLAS threads, unless the caller sets one of
    the variables; run_workbook splits the cores among the kernels that run at once; a bad count
    is refused."""
    import nbformat

    from ehatools.notebook import runner
    from ehatools.notebook.kernels import BLAS_THREAD_VARS, NotebookRun, kernel_environment, run_notebook

    for var in BLAS_THREAD_VARS:
        monkeypatch.delenv(var, raising=False)
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(
        "import os\nprint(os.environ.get('OPENBLAS_NUM_THREADS'), os.environ.get('OMP_NUM_THREADS'))")])
    src = tmp_path / "01_threads.ipynb"
    nbformat.write(nb, src)
    for given, seen_by_kernel in ((None, ["2", "2"]), ("3", ["None", "3"])):
        if given:
            monkeypatch.setenv("OMP_NUM_THREADS", given)
        run = run_notebook(src, tmp_path / "out", timeout=60, threads=2)
        assert run.error is None
        assert "".join(nbformat.read(run.executed, as_version=4).cells[0].outputs[0]["text"]).split() == seen_by_kernel
    assert not set(BLAS_THREAD_VARS) & set(kernel_environment(base={}))      # no threads: the library's choice
    with pytest.raises(ValueError, match="threads must be >= 1, got 0"):
        kernel_environment(threads=0)
    seen = []
    monkeypatch.setattr(runner, "usable_cores", lambda: 8)
    monkeypatch.setattr(runner, "run_notebook", lambda *a: seen.append(a[-1]) or NotebookRun(a[0], a[0], a[0], 0.0))
    monkeypatch.setattr(runner, "write_index", lambda *a: None)
    other = tmp_path / "02_other.ipynb"
    nbformat.write(nb, other)
    runner.run_workbook(tmp_path / "wb", [src, other], jobs=3)
    runner.run_workbook(tmp_path / "wb", [src, other, src], jobs=3)
    assert seen == [4, 4, 2, 2, 2]              # 8 cores // 2 notebooks at once, then // 3 jobs


def test_the_shared_vocabulary_means_the_same_in_every_notebook():
    """The identification settings are set by every numbered notebook, with one default each, so -p NAME
    reaches them all and a notebook cannot silently identify another model than its neighbours; the
    run settings (horizon, command limits, seed) have one default wherever they are set."""
    import nbformat

    from ehatools.notebook.cells import parameter_defaults

    shared = ("RECORD", "COLUMNS", "TS", "POSITION_UNIT", "READ", "SCALE", "TIME_TOLERANCE", "RESAMPLE", "ORDERS",
              "ESTIMATION", "OFFSET")
    defaults = {p.name: parameter_defaults(nbformat.read(p, as_version=4))
                for p in find_notebooks(NOTEBOOKS)}
    assert len(defaults) == 10
    for name in shared:
        values = {nb: d.get(name, "missing") for nb, d in defaults.items()}
        assert len(set(map(repr, values.values()))) == 1 and "missing" not in values.values(), (name, values)
    for name in ("VALIDATION", "CONTROLLER", "CALIBRATION", "DURATION", "U_LIMITS", "SEED", "CONSTRAINTS", "BOX"):
        values = {nb: d[name] for nb, d in defaults.items() if name in d}
        assert len(set(map(repr, values.values()))) == 1, (name, values)
    assert {nb for nb, d in defaults.items() if "VALIDATION" in d} >= {"06_constrained_design.ipynb"}
    assert {nb for nb, d in defaults.items() if "CONTROLLER" in d} == {
        "02_validation.ipynb", "05_simulation_vs_experiment.ipynb", "06_constrained_design.ipynb",
        "07_tuning_in_few_experiments.ipynb", "08_robust_gains.ipynb", "09_twin_calibration.ipynb",
        "10_gains_to_controller.ipynb"}
    assert {nb for nb, d in defaults.items() if "CALIBRATION" in d} >= {
        "05_simulation_vs_experiment.ipynb", "06_constrained_design.ipynb", "07_tuning_in_few_experiments.ipynb",
        "08_robust_gains.ipynb"}
    assert not any("REMOVE_MEANS" in d for d in defaults.values())


def test_rendered_html_loads_mathjax_from_the_copy_beside_it(tmp_path):
    import nbformat

    from ehatools.notebook.render import MATHJAX_FOLDER, render_html

    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_markdown_cell(r"$M_s=\max|1/(1+L)|$")])
    html = render_html(nb, tmp_path / "page.html").read_text(encoding="utf-8")
    assert f'src="{MATHJAX_FOLDER}/MathJax.js?config=' in html and "cdnjs" not in html.split("MathJax.js")[0][-200:]
    assert (tmp_path / MATHJAX_FOLDER / "MathJax.js").is_file()
    assert (tmp_path / MATHJAX_FOLDER / "config" / "local" / "ehatools.js").is_file()
    assert "STIX-Web" in (tmp_path / MATHJAX_FOLDER / "config" / "local" / "ehatools.js").read_text()
    render_html(nb, tmp_path / "again.html")          # a second page reuses the copy
    assert (tmp_path / "again.html").is_file()


def test_the_record_has_one_name(tmp_path):
    """RECORD is the one name of the record: CSV_PATH, in a params file or with -p, is an unknown
    parameter whose error lists RECORD."""
    import nbformat

    from ehatools.notebook.parameters import gather_parameters

    cells = [nbformat.v4.new_code_cell("RECORD = 'x.csv'\nORDERS = (3, 3, 1)", metadata={"tags": ["parameters"]})]
    nb = tmp_path / "01_a.ipynb"
    nbformat.write(nbformat.v4.new_notebook(cells=cells), nb)
    f = tmp_path / "rig.toml"
    f.write_text('RECORD = "rig.mat"\n')
    assert gather_parameters([nb], [], str(f)) == {"RECORD": str(tmp_path / "rig.mat")}
    f.write_text('CSV_PATH = "rig.mat"\n')
    with pytest.raises(ValueError, match=r"unknown key 'CSV_PATH' .*they set ORDERS, RECORD"):
        gather_parameters([nb], [], str(f))
    with pytest.raises(ValueError, match=r"-p CSV_PATH: unknown parameter.*RECORD"):
        gather_parameters([nb], [("CSV_PATH", "other.csv")], None)
