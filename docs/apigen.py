"""Generate the API reference's reStructuredText from the package's ``__all__`` lists.

``docs/conf.py`` runs :func:`write` before every build, and ``tests/test_docs.py`` calls
:func:`pages` without a build, so the reference cannot go stale: every name in ``ehatools.__all__``
and in each public module's ``__all__`` gets a page (``api/generated/ehatools.MODULE.NAME.rst``), and
a name that is gone from ``__all__`` has none. Constants are documented in their module's section of
the stage page instead of a page each.

The modules are grouped by the package's stages in :data:`STAGES`, the one place that says which
module belongs where. A public module missing from it is still documented, under "Other modules", and
``tests/test_docs.py`` fails until it is placed.

Run it alone to write the pages: ``python docs/apigen.py [OUTDIR]`` (default ``docs/api``).
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import re
import sys
import types
from pathlib import Path

__all__ = ["STAGES", "STAGE_TITLES", "OTHER", "public_modules", "entries", "pages", "write"]

#: The stages in reading order: slug -> (title, one line on what the stage is for).
STAGE_TITLES = {
    "identification": ("Records and identification",
                       "Reading a rig's record, checking it, and ARX identification in MATLAB's conventions."),
    "validation": ("Validation",
                   "Fit %, residual tests, order selection, closed-loop validation and the paper's numbers."),
    "design": ("Design and tuning",
               "The discrete PID, the loop, batch sweeps, criteria and margins, design spaces, RBF metamodels "
               "and the tuners."),
    "emulator": ("The emulator and calibration",
                 "The nonlinear emulator, its measurement chain, loops and scenarios on it, linearisation, "
                 "robust design and calibration on a record."),
    "sessions": ("Sessions", "The tuner's persistent, resumable session log."),
    "export": ("Export", "Tuned gains written out for the controllers that rigs run."),
    "plots": ("Plots", "Plot helpers (``ax=None`` in, axes out)."),
    "tooling": ("Notebook tooling", "The notebooks' own tooling (``ehatools.notebook``): the headless workbook runner, "
                "the assertion policy, the gain sliders and the figure style; the notebooks' emulated rig, "
                "progress bars and key results."),
}
OTHER = "other"

#: module (under ``ehatools``) -> stage slug of :data:`STAGE_TITLES`; the one place modules are grouped.
STAGES = {
    "iodata": "identification", "record": "identification", "faults": "identification", "arxmodel": "identification",
    "filetype": "identification", "formats": "identification", "timeaxis": "identification",
    "validation": "validation", "recordedloop": "validation", "metrics": "validation", "paper": "validation",
    "operating": "validation",
    "defaults": "design", "pid": "design", "loopalgebra": "design", "closedloop": "design", "response": "design",
    "criteria": "design", "margins": "design", "evaluate": "design", "baselines": "design",
    "design": "design", "rbf": "design", "tuning": "design", "adaptive": "design", "peers": "design",
    "plan": "design",
    "params": "emulator", "emulator": "emulator", "measurement": "emulator", "experiment": "emulator",
    "emulated_loop": "emulator", "scenarios": "emulator", "linear": "emulator", "uncertainty": "emulator",
    "robust": "emulator", "calibration": "emulator", "identifiability": "emulator", "paperrig": "emulator",
    "session": "sessions",
    "export": "export", "targets": "export", "loopcheck": "export", "codegen": "export",
    "plots": "plots",
    "workbook": "tooling", "twin": "emulator", "progress": "tooling", "summary": "tooling", "display": "tooling",
    "notebook": "tooling", "notebook.cli": "tooling", "notebook.locate": "tooling", "notebook.cells": "tooling",
    "notebook.parameters": "tooling", "notebook.kernels": "tooling", "notebook.render": "tooling",
    "notebook.runner": "tooling", "notebook.findings": "tooling", "notebook.widgets": "tooling",
    "notebook.style": "tooling", "notebook.setup": "tooling",
}

PACKAGE = "ehatools"


def public_modules() -> list[str]:
    """The package's public modules: every module of ``ehatools/`` and of its subpackages
    (``ehatools/notebook/``) no part of whose name has a leading underscore.

    Returns
    -------
    list of str
        Their names under ``ehatools`` (``"arxmodel"``, ``"notebook"``, ``"notebook.cli"``, ...), sorted.
    """
    pkg = importlib.import_module(PACKAGE)
    names = (m.name.removeprefix(f"{PACKAGE}.") for m in pkgutil.walk_packages(pkg.__path__, f"{PACKAGE}."))
    return sorted(n for n in names if not any(part.startswith("_") for part in n.split(".")))


def _kind(obj) -> str:
    if isinstance(obj, types.ModuleType):
        return "module"
    if inspect.isclass(obj):
        return "class"
    if inspect.isfunction(obj) or inspect.isbuiltin(obj) or callable(obj) and hasattr(obj, "__wrapped__"):
        return "function"
    return "data"


def entries() -> dict[str, dict[str, tuple[str, str]]]:
    """Every public module's ``__all__``, each name with its kind and where it is documented.

    A class or function is documented once, in the public module that defines it (``obj.__module__``)
    when that module lists it, otherwise in the first module that lists it; data (constants, design
    spaces) are documented in every module that lists them.

    Returns
    -------
    dict
        module short name -> {name: (kind, full name of its documented entry)}; kind is ``"class"``,
        ``"function"``, ``"data"`` or ``"module"``.

    Raises
    ------
    ValueError
        If a public module has no ``__all__`` or lists a name it does not have.
    """
    out, home = {}, {}
    mods = public_modules()
    listed = {}
    for short in mods:
        mod = importlib.import_module(f"{PACKAGE}.{short}")
        names = getattr(mod, "__all__", None)
        if names is None:
            raise ValueError(f"{mod.__name__} has no __all__: every public module declares its public names")
        missing = [n for n in names if not hasattr(mod, n)]
        if missing:
            raise ValueError(f"{mod.__name__}.__all__ names {missing}, which the module does not have")
        listed[short] = [(n, getattr(mod, n)) for n in names]
    for short in mods:
        for name, obj in listed[short]:
            kind = _kind(obj)
            if kind in ("class", "function"):
                defining = getattr(obj, "__module__", "") or ""
                d = defining.removeprefix(f"{PACKAGE}.")
                key = id(obj)
                if key not in home:
                    if d in listed and any(o is obj for _, o in listed[d]):
                        home[key] = f"{PACKAGE}.{d}.{name}"
                    else:
                        home[key] = f"{PACKAGE}.{short}.{name}"
                target = home[key]
            elif kind == "module":
                target = obj.__name__
            else:
                target = f"{PACKAGE}.{short}.{name}"
            out.setdefault(short, {})[name] = (kind, target)
    return out


def _top_level(ent) -> dict[str, tuple[str, str]]:
    """``ehatools.__all__``: name -> (kind, documented entry), given :func:`entries`."""
    pkg = importlib.import_module(PACKAGE)
    out = {}
    for name in pkg.__all__:
        obj = getattr(pkg, name)
        if isinstance(obj, types.ModuleType):
            out[name] = ("module", obj.__name__)
            continue
        hit = None
        for short, names in ent.items():
            if name in names and getattr(importlib.import_module(f"{PACKAGE}.{short}"), name) is obj:
                hit = names[name]
                break
        if hit is None:
            raise ValueError(f"ehatools.__all__ names {name!r}, which no public module's __all__ lists")
        out[name] = hit
    return out


_LITERAL = re.compile(r"(`+[^`]*`+)")


def plain_bars(line: str) -> str:
    """A docstring line with each ``|`` outside backquoted spans escaped for reStructuredText.

    Docstrings are written for ``help()``, where ``|x|`` is an absolute value; in reStructuredText it
    would be a substitution reference. Bars inside literals and roles (``:math:``) are kept, and so
    are grid-table rows.

    Parameters
    ----------
    line : str
        One line of a docstring.

    Returns
    -------
    str
        The line, escaped.
    """
    stripped = line.strip()
    if "|" not in line or stripped.startswith(("+-", "+=")) or (stripped.startswith("|") and stripped.endswith("|")
                                                               and stripped.count("|") > 2):
        return line
    return "".join(part if part.startswith("`") else part.replace("|", r"\|") for part in _LITERAL.split(line))


def summary(obj) -> str:
    """The first paragraph of an object's docstring, on one line (empty without a docstring of its own)."""
    doc = inspect.getdoc(obj) if not _kind(obj) == "data" else None
    if not doc:
        return ""
    first = doc.strip().split("\n\n", 1)[0]
    return " ".join(plain_bars(line.strip()) for line in first.splitlines())


_ASSIGN = re.compile(r"^([A-Za-z_]\w*)\s*(?::[^=]+)?=(?!=)")


def constant_docs(module) -> dict[str, list[str]]:
    """The documentation of a module's constants, read from its source.

    A constant's text is the ``#:`` comment block just above its top-level assignment (Sphinx's
    convention), or else the comment at the end of the assignment's line (``TS = 0.05  # [s] ...``).

    Parameters
    ----------
    module : module
        The module.

    Returns
    -------
    dict
        name -> its lines of text (no comment markers).
    """
    import io
    import tokenize

    source = inspect.getsource(module)
    trailing = {}                                  # line number -> a comment after code on that line
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type == tokenize.COMMENT and tok.line[:tok.start[1]].strip():
            trailing[tok.start[0]] = tok.string.lstrip("#").strip()
    out, block = {}, []
    for number, line in enumerate(source.splitlines(), start=1):
        if line.startswith("#:"):
            block.append(line[2:].strip())
            continue
        hit = _ASSIGN.match(line)
        if hit and hit.group(1) not in out:
            text = block or ([trailing[number]] if number in trailing else [])
            if text:
                out[hit.group(1)] = text
        block = []
    return out


def _value(obj, width=70) -> str:
    """A one-line repr of a constant, cut to ``width`` characters."""
    text = " ".join(repr(obj).split())
    return text if len(text) <= width else text[:width - 4].rstrip() + " ..."


def _title(text: str, char: str) -> str:
    return f"{text}\n{char * len(text)}\n"


_DIRECTIVE = {"class": "autoclass", "function": "autofunction", "data": "autodata"}


def _stub(full: str, kind: str) -> str:
    mod, name = full.rsplit(".", 1)
    body = _title(name, "=") + f"\n.. currentmodule:: {mod}\n\n.. {_DIRECTIVE[kind]}:: {name}\n"
    if kind == "class":
        body += "   :members:\n   :show-inheritance:\n"
    return body


def pages() -> dict[str, str]:
    """The reference's pages, as text.

    Returns
    -------
    dict
        path relative to the reference's folder (``"index.rst"``, ``"design.rst"``,
        ``"generated/ehatools.arxmodel.arx.rst"``, ...) -> its reStructuredText.
    """
    ent = entries()
    stages = {slug: [] for slug in STAGE_TITLES}
    stages[OTHER] = []
    for short in sorted(ent, key=lambda m: list(STAGES).index(m) if m in STAGES else len(STAGES)):
        stages[STAGES.get(short, OTHER)].append(short)
    out = {}
    toc = []
    for slug, mods in stages.items():
        if not mods:
            continue
        title, about = STAGE_TITLES.get(slug, ("Other modules", "Public modules not yet placed in a stage "
                                               "(``docs/apigen.py``, ``STAGES``)."))
        toc.append(slug)
        text = [_title(title, "="), "", about, ""]
        for short in mods:
            full = f"{PACKAGE}.{short}"
            mod = importlib.import_module(full)
            text += [_title(f"``{full}``", "-"), f".. automodule:: {full}", "   :no-members:", "",
                     f".. currentmodule:: {full}", "", ".. list-table::", "   :widths: 30 70", ""]
            docs = constant_docs(mod)
            for name, (kind, target) in ent[short].items():
                obj = getattr(mod, name)
                here = target == f"{full}.{name}"
                role = "mod" if kind == "module" else "obj"
                where = "" if here or kind == "module" else f" (documented in ``{target.rsplit('.', 1)[0]}``)"
                about = (" ".join(plain_bars(line) for line in docs.get(name, [])).split(".  ")[0]
                         if kind == "data" else summary(obj))
                text += [f"   * - :py:{role}:`{name} <{target}>`", f"     - {about}{where}"]
                if here and kind != "data":
                    out[f"generated/{target}.rst"] = _stub(target, kind)
            text.append("")
            own = [t for n, (k, t) in ent[short].items() if k not in ("module", "data") and t == f"{full}.{n}"]
            if own:
                text += [".. toctree::", "   :hidden:", ""] + [f"   generated/{t}" for t in own] + [""]
            data = [n for n, (k, t) in ent[short].items() if k == "data"]
            if data:                                 # constants: documented in the module's section
                text += [".. rubric:: Constants", ""]
                for name in data:
                    text += [f".. py:data:: {name}", f"   :value: {_value(getattr(mod, name))}", ""]
                    text += [f"   {plain_bars(line)}" if line else "" for line in docs.get(name, [])] + [""]
        out[f"{slug}.rst"] = "\n".join(text)
    top = _top_level(ent)
    index = [_title("API reference", "="), "",
             "Every public name, grouped by the package's stages. ``import ehatools as eha`` gives the names",
             "of the first table; every module's own names are on its stage's page.", "",
             ".. toctree::", "   :maxdepth: 2", ""] + [f"   {s}" for s in toc] + [""]
    index += [_title("The names of ``ehatools``", "-"), "",
              "``eha.NAME`` is the object documented at the entry named beside it.", "",
              ".. list-table::", "   :header-rows: 1", "", "   * - ``eha.`` name", "     - entry"]
    for name, (kind, target) in top.items():
        role = "mod" if kind == "module" else "obj"
        index += [f"   * - ``{name}``", f"     - :py:{role}:`{target}`"]
    out["index.rst"] = "\n".join(index) + "\n"
    return out


def write(outdir: Path | str, want: dict[str, str] | None = None) -> list[Path]:
    """Write the reference's pages into ``outdir``, replacing the generated ones there.

    A page whose text is unchanged is not rewritten (so Sphinx rebuilds only what changed); a
    generated page whose name left ``__all__`` is deleted.

    Parameters
    ----------
    outdir : str or Path
        The reference's folder (``docs/api``).
    want : dict, optional
        The pages, as :func:`pages` returns them (default: made now).

    Returns
    -------
    list of Path
        The pages written or kept.
    """
    outdir = Path(outdir)
    want = pages() if want is None else want
    (outdir / "generated").mkdir(parents=True, exist_ok=True)
    for old in (outdir / "generated").glob("*.rst"):
        if f"generated/{old.name}" not in want:
            old.unlink()
    for old in outdir.glob("*.rst"):
        if old.name not in want:
            old.unlink()
    paths = []
    for rel, text in want.items():
        p = outdir / rel
        if not p.is_file() or p.read_text(encoding="utf-8") != text:
            p.write_text(text, encoding="utf-8")
        paths.append(p)
    return paths


if __name__ == "__main__":
    target = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).parent / "api"
    print(f"{len(write(target))} pages in {target}")
