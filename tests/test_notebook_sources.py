"""Every notebook is built from its percent-format source (notebooks/build.py)."""

import importlib.util
from pathlib import Path

import nbformat
import pytest

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"
_spec = importlib.util.spec_from_file_location("notebook_build", NOTEBOOKS / "build.py")
build = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(build)


def test_every_notebook_has_a_source():
    notebooks = sorted(p.stem for p in NOTEBOOKS.glob("[0-9][0-9]_*.ipynb"))
    sources = sorted(p.stem for p in (NOTEBOOKS / "src").glob("[0-9][0-9]_*.py"))
    assert notebooks and notebooks == sources


def test_committed_notebooks_match_their_sources():
    assert build.check(build._names([])) == []


def test_committed_outputs_are_a_clean_run_all():
    for path in sorted(NOTEBOOKS.glob("[0-9][0-9]_*.ipynb")):
        nb = nbformat.read(path, as_version=4)
        code = [c for c in nb.cells if c.cell_type == "code"]
        assert [c.execution_count for c in code] == list(range(1, len(code) + 1)), path.name
        outputs = [o for c in code for o in c.outputs]
        assert not [o for o in outputs if o.output_type == "error" or o.get("name") == "stderr"], path.name


SOURCE = '''# ---
# jupyter:
#   kernelspec:
#     name: python3
# ---

# %% [markdown]
# # Title
#
#   indented line

# %%
import numpy as np


x = 1

# %% tags=["parameters"]
N = 3
'''


def test_parse_and_render_round_trip():
    cells = build.parse(SOURCE)
    assert [c["cell_type"] for c in cells] == ["markdown", "code", "code"]
    assert cells[0]["source"] == "# Title\n\n  indented line"
    assert cells[1]["source"] == "import numpy as np\n\n\nx = 1"
    assert cells[2]["tags"] == ["parameters"] and cells[2]["source"] == "N = 3"
    assert build.parse(build.render(cells)) == cells


def test_ids_are_stable_and_outputs_of_unchanged_cells_kept():
    cells = build.parse(SOURCE)
    first = build.build_notebook("99_demo", cells)
    first.cells[1].outputs = [nbformat.v4.new_output("stream", name="stdout", text="kept\n")]
    first.cells[1].execution_count = 1
    first.cells[2].outputs = [nbformat.v4.new_output("stream", name="stdout", text="stale\n")]
    edited = [dict(c) for c in cells]
    edited[2] = dict(edited[2], source="N = 4")
    again = build.build_notebook("99_demo", edited, old=first)
    assert [c.id for c in again.cells[:2]] == [c.id for c in first.cells[:2]]
    assert again.cells[2].id != first.cells[2].id
    assert again.cells[1].outputs[0].text == "kept\n" and again.cells[1].execution_count == 1
    assert again.cells[2].outputs == []
    assert nbformat.writes(build.build_notebook("99_demo", cells)) == nbformat.writes(
        build.build_notebook("99_demo", cells))


def test_check_reports_a_notebook_that_differs(tmp_path, monkeypatch):
    (tmp_path / "src").mkdir()
    (tmp_path / "src" / "99_demo.py").write_text(SOURCE, encoding="utf-8")
    nb = build.build_notebook("99_demo", build.parse(SOURCE))
    nb.cells[2].source = "N = 5"  # edited in Jupyter, source not updated
    nbformat.write(nb, tmp_path / "99_demo.ipynb")
    (tmp_path / "src" / "98_orphan.py").write_text(SOURCE, encoding="utf-8")
    monkeypatch.setattr(build, "HERE", tmp_path)
    monkeypatch.setattr(build, "SRC", tmp_path / "src")
    problems = build.check(build._names([]))
    assert len(problems) == 2
    assert "98_orphan.ipynb not built" in problems[0]
    assert "99_demo.ipynb: cell 2 differs" in problems[1]


@pytest.mark.parametrize("text, message", [
    ("x = 1\n# %%\ny = 2\n", "before the first"),
    ("# %% [markdown]\nno hash\n", "must start with"),
    ("# %% tags=parameters\nx = 1\n", "JSON list"),
    ("# %% [raw]\nx\n", "unsupported cell header"),
])
def test_malformed_sources_are_refused(text, message):
    with pytest.raises(ValueError, match=message):
        build.parse(text)


def test_printed_durations_keep_a_fractional_second():
    """A horizon of 0.5 s (a short record's) is printed as 0.5 s, not rounded to "0 s"."""
    import re

    fields = [(p.name, spec) for p in sorted((NOTEBOOKS / "src").glob("[0-9][0-9]_*.py"))
              for spec in re.findall(r"\{DURATION(?::([^}]*))?\}", p.read_text())]
    assert fields
    for name, spec in fields:
        assert format(0.5, spec).startswith("0.5"), (name, spec)


# ---- what a notebook's code may do: the rules of issue 29 ("one topic per notebook"), on the sources ----

import ast
import pkgutil

import ehatools

MAX_LINES = 300
MAX_BRANCHES = 3
SOURCES = sorted((NOTEBOOKS / "src").glob("[0-9][0-9]_*.py"))
#: the setup's fields that hold what a package function returns (``data, idn = setup.data, setup.idn``)
SETUP_FIELDS = {"data": "load_record", "idn": "identify", "units": "unit_labels"}


def _cells(text):
    """The code cells of a source, each parsed: a list of ``ast.Module``."""
    return [ast.parse(c["source"]) for c in build.parse(text) if c["cell_type"] == "code"]


def _top(text):
    """The top-level statements of all code cells of a source, in order, each with ``where``: "cell <n>, line <k>"."""
    out = []
    for i, cell in enumerate(_cells(text), 1):
        for st in cell.body:
            st.where = f"code cell {i}, line {st.lineno}"
            out.append(st)
    return out


def _conditionals(node):
    """The conditional expressions (``a if c else b``) in ``node``, outside the bodies of functions and lambdas and
    outside f-strings' replacement fields."""
    if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda, ast.ClassDef, ast.FormattedValue)):
        return []
    found = [node] if isinstance(node, ast.IfExp) else []
    for child in ast.iter_child_nodes(node):
        found += _conditionals(child)
    return found


def _maybe_empty(value):
    """Whether an expression may give an empty collection: a conditional, a filtered comprehension or an empty literal."""
    if isinstance(value, ast.IfExp):
        return True
    if isinstance(value, (ast.ListComp, ast.SetComp, ast.DictComp, ast.GeneratorExp)):
        return any(g.ifs for g in value.generators)
    return isinstance(value, (ast.List, ast.Tuple, ast.Set, ast.Dict)) and not getattr(value, "elts", getattr(
        value, "keys", None))


def _root(node):
    """The name an expression is rooted at (``exp`` of ``exp.items()``, ``exp[r]``), or None."""
    while isinstance(node, (ast.Attribute, ast.Subscript, ast.Call)):
        node = node.func if isinstance(node, ast.Call) else node.value
    return node.id if isinstance(node, ast.Name) else None


def branches(text):
    """The top-level special-case branches of a notebook source: ``[(line, kind), ...]``.

    A branch is (1) a top-level ``if`` statement; (2) a top-level call of ``end_unless`` (the setup's
    early end); (3) a conditional expression ``a if c else b`` anywhere in a top-level statement,
    outside the bodies of functions and lambdas defined there and outside an f-string's replacement
    field (which chooses the words of a printed line); (4) a top-level ``for`` or ``while``
    loop over a possibly empty collection: its iterable is, or is rooted at a name assigned at top
    level from, a conditional expression, a comprehension with an ``if`` filter or an empty literal.
    The logic inside a function a notebook defines is that function's, not a special case of the
    notebook; comprehension filters outside loops select data and are not counted.
    """
    found, maybe_empty = [], set()
    for st in _top(text):
        if isinstance(st, ast.If):
            found.append((st.where, "if"))
            found += [(st.where, "if-expression") for n in _conditionals(st.test)]
        elif isinstance(st, (ast.For, ast.While)):
            it = st.iter if isinstance(st, ast.For) else st.test
            if _maybe_empty(it) or _root(it) in maybe_empty:
                found.append((st.where, "loop over a possibly empty collection"))
            found += [(st.where, "if-expression") for n in _conditionals(it)]
        else:
            found += [(st.where, "if-expression") for n in _conditionals(st)]
            if isinstance(st, ast.Expr) and isinstance(st.value, ast.Call) and isinstance(st.value.func, ast.Attribute) \
                    and st.value.func.attr == "end_unless":
                found.append((st.where, "end_unless"))
        if isinstance(st, ast.Assign) and _maybe_empty(st.value):
            maybe_empty |= {t.id for t in st.targets if isinstance(t, ast.Name)}
    return found


def _bound(st):
    """The names a top-level statement assigns (not loop or comprehension variables, not imports)."""
    if isinstance(st, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
        return [st.name]
    targets = st.targets if isinstance(st, ast.Assign) else [st.target] if isinstance(st, (ast.AugAssign,
                                                                                          ast.AnnAssign)) else []
    return [n.id for t in targets for n in ast.walk(t) if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Store)]


def conditional_names(text):
    """Names assigned only under a top-level ``if``: in one branch of it and not before it (``[(where, name)]``)."""
    found, seen = [], set()
    for st in _top(text):
        if isinstance(st, ast.If):
            body = {n for s in st.body for n in _bound(s)}
            orelse = {n for s in st.orelse for n in _bound(s)}
            found += [(st.where, n) for n in sorted(body ^ orelse) if n not in seen]
            seen |= body | orelse
        seen |= set(_bound(st))
    return found


def _package_names():
    return set(ehatools.__all__) | {m.name for m in pkgutil.iter_modules(ehatools.__path__)}


def rebound_names(text, package=None):
    """Top-level names a notebook binds that are an ehatools module or public name, or a module it imported."""
    package = _package_names() if package is None else package
    imported, bound = set(), []
    for st in _top(text):
        if isinstance(st, (ast.Import, ast.ImportFrom)):
            imported |= {(a.asname or a.name).split(".")[0] for a in st.names}
        names = _bound(st) + ([n.id for n in ast.walk(st.target) if isinstance(n, ast.Name)]
                              if isinstance(st, ast.For) else [])
        bound += [(st.where, n) for n in names]
    return [(line, n) for line, n in bound if n in package or n in imported]


def _kind(value):
    """What a name is bound to: "function", the called function's name, the attribute's name, or the node type."""
    if isinstance(value, ast.Lambda):
        return "function"
    if isinstance(value, ast.IfExp):
        return _kind(value.body)
    if isinstance(value, ast.Call):
        f = value.func
        return f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) else type(f).__name__
    if isinstance(value, ast.Attribute):
        return SETUP_FIELDS.get(value.attr, value.attr) if _root(value) == "setup" else value.attr
    return type(value).__name__


def kinds(text):
    """``{name: {kind, ...}}`` of the top-level names a source binds (parameters, in capitals, apart)."""
    out = {}
    for st in _top(text):
        if isinstance(st, (ast.FunctionDef, ast.AsyncFunctionDef)):
            out.setdefault(st.name, set()).add("function")
        elif isinstance(st, ast.Assign):
            for t in st.targets:
                if isinstance(t, ast.Tuple) and isinstance(st.value, ast.Tuple) and len(t.elts) == len(st.value.elts):
                    pairs = list(zip(t.elts, st.value.elts))
                else:
                    pairs = [(t, st.value)]
                for target, value in pairs:
                    for n in ast.walk(target):
                        if isinstance(n, ast.Name) and not n.id.isupper():
                            out.setdefault(n.id, set()).add(_kind(value))
    return out


def test_sources_are_short():
    """Every notebook source is at most 300 lines."""
    long = {p.name: n for p in SOURCES if (n := len(p.read_text(encoding="utf-8").splitlines())) > MAX_LINES}
    assert not long, f"notebook sources over {MAX_LINES} lines: {long}"


def test_at_most_three_special_case_branches_and_no_variable_defined_under_a_condition():
    """The setup decides once what a notebook can do (ehatools.notebook.setup.NotebookSetup); a notebook keeps at most
    3 top-level special-case branches (:func:`branches` defines one), its early end (``setup.end_unless``) is
    the last statement of its cell, and no name is assigned only under a condition."""
    bad = {}
    for p in SOURCES:
        text = p.read_text(encoding="utf-8")
        if len(found := branches(text)) > MAX_BRANCHES:
            bad[p.name] = found
        if names := conditional_names(text):
            bad[p.name + " (assigned only under a condition)"] = names
        for cell in _cells(text):
            ends = [i for i, st in enumerate(cell.body) if any(isinstance(n, ast.Attribute) and n.attr == "end_unless"
                                                                for n in ast.walk(st))]
            if ends and ends != [len(cell.body) - 1]:
                bad[p.name + " (end_unless not its cell's last statement)"] = ends
    assert not bad, bad


def test_no_notebook_rebinds_a_package_or_module_name():
    """No notebook variable (assigned, defined or a loop variable at top level) has the name of an ehatools
    module or public name, or of a module the notebook imported: ``tuning = ...`` would hide ``eha.tuning``."""
    bad = {p.name: found for p in SOURCES if (found := rebound_names(p.read_text(encoding="utf-8")))}
    assert not bad, bad


def test_a_name_means_one_thing_across_the_notebooks():
    """A name assigned at top level in several notebooks is assigned from the same thing in all of them: the
    same function called (its last name: ``eha.tune`` and ``tune`` alike), the same attribute (the setup's
    ``data``, ``idn`` and ``units`` count as the load_record, identify and unit_labels they hold), or the same
    kind of literal; a function (def or lambda) is a function everywhere. The parameters (in capitals) are
    the workbook's, checked by the runner."""
    seen = {}
    for p in SOURCES:
        for name, k in kinds(p.read_text(encoding="utf-8")).items():
            seen.setdefault(name, {})[p.name[:2]] = k
    bad = {name: {nb: sorted(k) for nb, k in per.items()} for name, per in seen.items()
           if len(per) > 1 and len(set().union(*per.values())) > 1}
    assert not bad, bad


def test_the_source_rules_catch_main_s_notebook_05():
    """The four checks above fail on notebook 05 as it was before issue 29 (a fixture of its constructs)."""
    old05 = '''# %%
import ehatools as eha
# %%
EMULATOR = rig is not None
if EMULATOR:
    cal = rig.calibration
exp = {r: 1 for r in refs} if EMULATOR else {}
for r in exp:
    print(r)
arx = "ARX331"
def experiment(gains, reference):
    return gains
'''
    assert [k for _, k in branches(old05)] == ["if", "if-expression", "loop over a possibly empty collection"]
    assert [n for _, n in conditional_names(old05)] == ["cal"]
    assert [n for _, n in rebound_names(old05, {"arx", "tuning"})] == ["arx"]
    other = kinds("# %%\nexperiment = eha.rig_evaluator()\n")
    assert kinds(old05)["experiment"] != other["experiment"]
