"""The notebook tooling (``ehatools.notebook``): its assertion policy, its namespace apart from the
methods', and its place in the packaged set, so that a non-editable install has it too."""

import importlib
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import ehatools as eha
from ehatools.notebook import finding, is_shipped
from ehatools.record import SHIPPED_RECORD

REPO = Path(__file__).resolve().parents[1]
TOOLING = ("gain_sliders", "gain_panel", "use_workbook_style", "is_shipped", "finding")


def test_is_shipped_and_finding(tmp_path, capsys):
    assert is_shipped(SHIPPED_RECORD)
    copy = tmp_path / "copy.csv"
    copy.write_bytes(SHIPPED_RECORD.read_bytes())
    assert is_shipped(copy)
    copy.write_bytes(SHIPPED_RECORD.read_bytes()[:-10])
    assert not is_shipped(copy) and not is_shipped(tmp_path / "missing.csv")
    assert finding(True, "fine", strict=True)
    assert not finding(False, "fit 67.4 % is poor: try other orders")
    assert "WARNING: fit 67.4 % is poor: try other orders" in capsys.readouterr().out
    with pytest.raises(AssertionError, match="poor"):
        finding(False, "fit 67.4 % is poor", strict=True)


def test_the_tooling_names_live_in_ehatools_notebook_only():
    import ehatools.notebook as nb

    assert not set(TOOLING) & (set(eha.__all__) | set(eha._WHERE))
    for name in nb.__all__:
        home = importlib.import_module(f"ehatools.notebook.{nb._WHERE[name]}")
        assert getattr(nb, name) is getattr(home, name), name
    assert set(nb.__all__) >= set(TOOLING) and not set(nb.__all__) & {m.split(".")[-1] for m in nb._PUBLIC}
    with pytest.raises(AttributeError, match="has no attribute 'no_such_name'"):
        nb.no_such_name


def test_the_runners_command_line_loads_none_of_the_methods():
    """``--help`` (and ``import ehatools.notebook``) loads neither numpy's users nor the methods."""
    code = ("import sys, ehatools.notebook\n"
            "from ehatools.notebook.cli import main\n"
            "try:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
            "print(sorted(m for m in ('numpy', 'numba', 'scipy', 'control', 'matplotlib', 'ehatools.record')"
            " if m in sys.modules))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=REPO)
    assert out.stdout.strip().splitlines()[-1] == "[]"


def _packaged(config):
    """The packages ``[tool.setuptools]`` gives a build: its ``packages`` list, or what its
    ``packages.find`` finds (setuptools' own finder, as the build runs it)."""
    packages = config.get("packages", ["ehatools"])      # no key: setuptools' automatic discovery
    if isinstance(packages, list):
        return set(packages)
    from setuptools import find_packages

    find = packages["find"]
    return set(find_packages(where=str(REPO / find.get("where", ["."])[0]), include=find.get("include", ["*"]),
                             exclude=find.get("exclude", ())))


def test_every_subpackage_is_packaged_and_the_commands_resolve():
    project = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))
    packaged = _packaged(project["tool"]["setuptools"])
    wanted = {".".join(p.parent.relative_to(REPO).parts) for p in (REPO / "ehatools").rglob("__init__.py")}
    assert "ehatools.notebook" in wanted and list((REPO / "ehatools" / "notebook").glob("*.py"))
    assert wanted <= packaged, f"left out of the wheel: {sorted(wanted - packaged)}"
    assert _packaged({"packages": ["ehatools"]}) == {"ehatools"}          # the check can fail
    for command, target in project["project"]["scripts"].items():
        module, func = target.split(":")
        assert callable(getattr(importlib.import_module(module), func)), command
