"""The package's imports run one way: no cycles, and no private helper imported across modules
except from ``ehatools/_checks.py``; any other private module (a compiled core) has one importer.
The subpackages' modules (``ehatools/notebook/``) count as modules of their own (``notebook.cli``).

The imports are read from the source with :mod:`ast` (module level, function level and
``if TYPE_CHECKING:`` blocks alike), so a cycle hidden behind a lazy import is found too.
"""

import ast
import importlib
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "ehatools"


def _module_name(path, package):
    """``record`` for ``ehatools/record.py``, ``notebook.cli`` for ``ehatools/notebook/cli.py``, ``notebook``
    for ``ehatools/notebook/__init__.py`` (the package's own ``__init__`` stays ``__init__``)."""
    parts = list(path.relative_to(package).with_suffix("").parts)
    if parts[-1] == "__init__" and len(parts) > 1:
        parts.pop()
    return ".".join(parts)


def package_imports(package=PACKAGE):
    """{module: [(imported module, [names])]} of the package's relative and absolute self-imports, its
    subpackages' modules included (named as :func:`_module_name` names them)."""
    paths = sorted(package.rglob("*.py"))
    modules = {_module_name(p, package) for p in paths}

    def known(parts):            # the longest prefix of a dotted name that is one of the package's modules
        for k in range(len(parts), 0, -1):
            if ".".join(parts[:k]) in modules:
                return ".".join(parts[:k])
        return parts[0]

    out = {}
    for path in paths:
        mod = _module_name(path, package)
        here = list(path.relative_to(package).parent.parts)        # the package a relative import starts from
        edges = []
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom):
                if node.level >= 1:
                    base = here[:len(here) - (node.level - 1)]
                    if node.module is None:                   # from . import a, b
                        edges += [(known(base + [a.name]), []) for a in node.names]
                        continue
                    parts = base + node.module.split(".")
                elif node.level == 0 and (node.module or "").startswith("ehatools."):
                    parts = node.module.split(".")[1:]
                else:
                    continue
                edges.append((known(parts), [a.name for a in node.names]))
            elif isinstance(node, ast.Import):
                edges += [(known(a.name.split(".")[1:]), []) for a in node.names if a.name.startswith("ehatools.")]
        out[mod] = edges
    return out


def find_cycle(graph):
    """One cycle of ``graph`` ({node: set of nodes}) as a list, or None."""
    state = {}

    def visit(node, stack):
        state[node] = "open"
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == "open":
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state:
                found = visit(nxt, stack)
                if found:
                    return found
        stack.pop()
        state[node] = "done"
        return None

    for node in sorted(graph):
        if node not in state:
            found = visit(node, [])
            if found:
                return found
    return None


def test_no_import_cycles():
    imports = package_imports()
    graph = {m: {t for t, _ in edges if t != m} for m, edges in imports.items()}
    graph.pop("__init__", None)                                 # the package namespace imports everything
    cycle = find_cycle(graph)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_the_methods_do_not_import_the_notebook_tooling():
    """The tooling (ehatools.notebook) sits above the methods: no method imports it, so a library user
    never loads the runner, the widgets or the notebooks' assertion policy (ehatools/workbook.py, the
    command's entry point, is the one module outside the subpackage that may)."""
    imports = package_imports()
    upward = sorted((m, t) for m, edges in imports.items() for t, _ in edges
                    if (t == "notebook" or t.startswith("notebook.")) and not m.startswith("notebook")
                    and m not in ("__init__", "workbook"))
    assert not upward, f"methods importing the notebook tooling: {upward}"


def test_private_names_only_from_checks():
    offenders = [f"{m}.py imports {name} from {t}"
                 for m, edges in package_imports().items() for t, names in edges
                 for name in names if name.startswith("_") and t != "_checks"]
    assert offenders == []


def test_a_private_module_other_than_checks_has_one_importer():
    importers = {}
    for m, edges in package_imports().items():
        for t, _ in edges:
            if t.startswith("_") and not t.startswith("__") and t != "_checks" and m != "__init__":
                importers.setdefault(t, set()).add(m)
    assert {t: sorted(ms) for t, ms in importers.items() if len(ms) > 1} == {}
    assert importers == {"_fastcore": {"emulator"}, "_linearcore": {"closedloop"}}


def test_the_walker_finds_a_cycle_and_a_private_import(tmp_path):
    """The checks above can fail: a two-module cycle and a private import are found."""
    (tmp_path / "a.py").write_text("from .b import _helper\n")
    (tmp_path / "b.py").write_text("def f():\n    from .a import x\n")
    imports = package_imports(tmp_path)
    graph = {m: {t for t, _ in e} for m, e in imports.items()}
    assert find_cycle(graph) in (["a", "b", "a"], ["b", "a", "b"])
    assert imports["a"] == [("b", ["_helper"])]


@pytest.mark.parametrize("module", sorted(_module_name(p, PACKAGE) for p in PACKAGE.rglob("*.py") if p.parent != PACKAGE
                                           or p.stem != "__init__"))
def test_every_module_imports(module):
    importlib.import_module(f"ehatools.{module}")


def test_the_public_names_load_on_first_use():
    """``import ehatools`` loads none of the heavy libraries (nor the record readers, nor do the record
    modules themselves); every name of ``__all__`` resolves, to
    the object its module defines; no public name is also the name of a module (one would hide the
    other once the module is imported); an unknown name is an AttributeError."""
    import subprocess
    import sys

    code = ("import sys, ehatools as eha\n"
            "heavy = sorted(m for m in ('numba', 'control', 'scipy', 'pandas', 'matplotlib', 'h5py', 'nptdms', 'asammdf')\n"
            "               if m in sys.modules)\n"
            "print(heavy)\n"
            "import ehatools.formats, ehatools.timeaxis, ehatools.iodata\n"   # a reader is imported by the file that needs it
            "print(sorted(m for m in ('h5py', 'nptdms', 'asammdf', 'scipy', 'pandas') if m in sys.modules))\n"
            "f = eha.loop_margins\n"
            "import ehatools.margins, ehatools.arxmodel\n"
            "print(eha.loop_margins is f and eha.arx.__module__ == 'ehatools.arxmodel')\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split("\n")
    assert out[:3] == ["[]", "[]", "True"], out
    import ehatools as eha

    where = {name: module for module, names in eha._PUBLIC.items() for name in names}
    assert not set(where) & eha._SUBMODULES, "a public name that is also a module's name"
    for name in eha.__all__:
        home = importlib.import_module(f"ehatools.{where.get(name, name)}")
        assert getattr(eha, name) is (getattr(home, name) if name in where else home), name
    assert set(eha.__all__) <= set(dir(eha))
    with pytest.raises(AttributeError, match="module 'ehatools' has no attribute 'no_such_name'"):
        eha.no_such_name
