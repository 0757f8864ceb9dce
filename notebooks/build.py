"""Build the workbook's notebooks from their percent-format sources.

Each notebook ``notebooks/NN_name.ipynb`` is generated from ``notebooks/src/NN_name.py``, a plain
Python file in jupytext's "percent" format, so a notebook is reviewed and edited as text:

* ``# %%`` starts a code cell; ``# %% [markdown]`` starts a markdown cell, whose lines are written
  ``# text`` (a bare ``#`` for an empty line);
* cell tags follow the header, e.g. ``# %% tags=["parameters"]``;
* an optional jupytext header (``# ---`` ... ``# ---``) before the first cell is skipped;
* the blank lines that separate cells are not part of either cell.

Commands (run from the repository root, standard library and nbformat only)::

    python notebooks/build.py             # rebuild every notebook from its source
    python notebooks/build.py --execute   # ... then restart-and-run-all to refresh the outputs
    python notebooks/build.py --check     # fail if a committed notebook differs from its source
    python notebooks/build.py --export    # write sources from the notebooks (after editing in Jupyter)

Give notebook names (``01_identification`` or a path) to act on some only.  Building is
deterministic: cell ids are derived from the notebook's name and the cell's type and source, and a
code cell whose source is unchanged keeps its committed outputs; an edited or new cell has none
until ``--execute`` (which runs ``python -m ehatools.workbook --update-notebooks``) refreshes them all.

Why its own converter and not jupytext: the reading and writing of the percent format is the
small part here (:func:`parse` and :func:`render`, the subset above); what makes the committed
notebooks reproducible byte for byte is the rest, the cell ids derived from the cells and the
outputs carried over to unchanged cells, which jupytext does not do and which would stay either
way.  And jupytext cannot live in the environment that runs the workbook: installed there, it
registers its JupyterLab and server extensions, which break Voila's widget loading (the slider
browser tests); isolating it would take a second environment for the sake of those two functions.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import nbformat

HERE = Path(__file__).resolve().parent
SRC = HERE / "src"
HEADER = """\
# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---
"""
KERNELSPEC = {"display_name": "Python 3", "language": "python", "name": "python3"}


def parse(text: str) -> list[dict]:
    """Cells of a percent-format source: ``[{"cell_type", "source", "tags"}, ...]``."""
    lines = text.splitlines()
    if lines and lines[0] == "# ---":  # jupytext header: skipped, the kernelspec is fixed
        end = lines.index("# ---", 1)
        lines = lines[end + 1:]
    cells, current = [], None
    for number, line in enumerate(lines, 1):
        if line == "# %%" or line.startswith("# %% "):
            current = _header(line, number)
            cells.append(current)
        elif current is None:
            if line.strip():
                raise ValueError(f"line {number}: text before the first '# %%' cell marker: {line!r}")
        else:
            current["lines"].append(line)
    for cell in cells:
        body = cell.pop("lines")
        while body and not body[-1].strip():
            body.pop()
        while body and not body[0].strip() and cell["cell_type"] == "code":
            body.pop(0)
        if cell["cell_type"] == "markdown":
            body = [_uncomment(line, cell["line"]) for line in body]
        cell["source"] = "\n".join(body)
        del cell["line"]
    return cells


def _header(line: str, number: int) -> dict:
    rest = line[4:].strip()
    cell_type = "code"
    if rest.startswith("[markdown]"):
        cell_type, rest = "markdown", rest[len("[markdown]"):].strip()
    tags = []
    if rest:
        if not rest.startswith("tags="):
            raise ValueError(f"line {number}: unsupported cell header {line!r} (only [markdown] and tags=[...])")
        try:
            tags = json.loads(rest[len("tags="):])
        except json.JSONDecodeError as exc:
            raise ValueError(f"line {number}: tags must be a JSON list of strings: {line!r}") from exc
        if not isinstance(tags, list) or not all(isinstance(t, str) for t in tags):
            raise ValueError(f"line {number}: tags must be a JSON list of strings: {line!r}")
    return {"cell_type": cell_type, "tags": tags, "lines": [], "line": number}


def _uncomment(line: str, number: int) -> str:
    if line == "#":
        return ""
    if not line.startswith("# "):
        raise ValueError(f"markdown cell at line {number}: every line must start with '# ' or be '#', got {line!r}")
    return line[2:]


def render(cells: list[dict]) -> str:
    """The percent-format text of ``cells`` (inverse of :func:`parse`)."""
    parts = []
    for cell in cells:
        head = "# %%" + (" [markdown]" if cell["cell_type"] == "markdown" else "")
        if cell["tags"]:
            head += " tags=" + json.dumps(cell["tags"])
        body = cell["source"]
        if cell["cell_type"] == "markdown":
            body = "\n".join("# " + line if line else "#" for line in body.split("\n"))
        parts.append(head + "\n" + body + "\n")
    return HEADER + "\n" + "\n".join(parts)


def cell_id(name: str, cell_type: str, source: str, occurrence: int) -> str:
    """Stable cell id: a hash of the notebook name, the cell's type and source, and its repeat count."""
    key = f"{name}\0{cell_type}\0{source}\0{occurrence}".encode()
    return hashlib.sha1(key).hexdigest()[:12]


def build_notebook(name: str, cells: list[dict], old=None):
    """The notebook for ``cells``; unchanged code cells keep their outputs from ``old``."""
    kept = {}
    if old is not None:
        for c in old.cells:
            if c.cell_type == "code":
                kept.setdefault(c.source, []).append(c)
    nb = nbformat.v4.new_notebook()
    nb.metadata = old.metadata if old is not None else {"kernelspec": dict(KERNELSPEC)}
    seen = {}
    for cell in cells:
        key = (cell["cell_type"], cell["source"])
        seen[key] = seen.get(key, 0) + 1
        metadata = {"tags": list(cell["tags"])} if cell["tags"] else {}
        if cell["cell_type"] == "markdown":
            new = nbformat.v4.new_markdown_cell(cell["source"], metadata=metadata)
        else:
            new = nbformat.v4.new_code_cell(cell["source"], metadata=metadata)
            previous = kept.get(cell["source"])
            if previous:
                match = previous.pop(0)
                new.outputs, new.execution_count = match.outputs, match.execution_count
        new.id = cell_id(name, *key, seen[key])
        nb.cells.append(new)
    return nb


def cells_of(nb) -> list[dict]:
    """The cells of a notebook in the form :func:`parse` returns."""
    out = []
    for c in nb.cells:
        extra = set(c.metadata) - {"tags", "execution"}
        if extra:
            raise ValueError(f"cell {c.get('id')}: metadata {sorted(extra)} cannot be written to a percent source")
        out.append({"cell_type": c.cell_type, "tags": list(c.metadata.get("tags", [])), "source": c.source})
    return out


def _names(args) -> list[str]:
    if args:
        return [Path(a).stem for a in args]
    names = {p.stem for p in HERE.glob("[0-9][0-9]_*.ipynb")} | {p.stem for p in SRC.glob("[0-9][0-9]_*.py")}
    return sorted(names)


def build(names, execute: bool = False) -> list[Path]:
    """Write ``NN_name.ipynb`` from ``src/NN_name.py`` for each name; optionally execute them."""
    written = []
    for name in names:
        source, target = SRC / f"{name}.py", HERE / f"{name}.ipynb"
        if not source.exists():
            raise SystemExit(f"{target.name}: no source {source.relative_to(HERE.parent)}")
        old = nbformat.read(target, as_version=4) if target.exists() else None
        nb = build_notebook(name, parse(source.read_text(encoding="utf-8")), old)
        if old is None or nbformat.writes(nb) != nbformat.writes(old):
            nbformat.write(nb, target)
            print(f"built {target.relative_to(HERE.parent)}")
        written.append(target)
    if execute and written:
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(HERE.parent), os.environ.get("PYTHONPATH")])))
        env.pop("MPLBACKEND", None)  # a non-inline backend (e.g. Agg) would leave the committed notebooks without figures
        cmd = [sys.executable, "-m", "ehatools.workbook", "--update-notebooks", *map(str, written)]
        if subprocess.run(cmd, env=env, cwd=HERE.parent).returncode:
            raise SystemExit("executing the notebooks failed (see above); committed outputs not refreshed")
    return written


def check(names) -> list[str]:
    """Problems found: notebooks without a source, or whose cells (type, source, tags, id) differ from it."""
    problems = []
    for name in names:
        source, target = SRC / f"{name}.py", HERE / f"{name}.ipynb"
        if not source.exists():
            problems.append(f"{target.name}: no percent source {source.relative_to(HERE)}")
            continue
        if not target.exists():
            problems.append(f"{source.relative_to(HERE)}: notebook {target.name} not built")
            continue
        nb = nbformat.read(target, as_version=4)
        want = build_notebook(name, parse(source.read_text(encoding="utf-8")))
        have_cells, want_cells = cells_of(nb), cells_of(want)
        if have_cells != want_cells:
            first = next((i for i, (a, b) in enumerate(zip(have_cells, want_cells)) if a != b),
                         min(len(have_cells), len(want_cells)))
            problems.append(f"{target.name}: cell {first} differs from {source.relative_to(HERE)} "
                            f"(run python notebooks/build.py {name})")
        elif [c.get("id") for c in nb.cells] != [c.get("id") for c in want.cells]:
            problems.append(f"{target.name}: cell ids are not the ones built from its source "
                            f"(run python notebooks/build.py {name})")
    return problems


def export(names) -> None:
    """Write ``src/NN_name.py`` from each notebook (after editing a notebook in Jupyter)."""
    SRC.mkdir(exist_ok=True)
    for name in names:
        nb = nbformat.read(HERE / f"{name}.ipynb", as_version=4)
        text = render(cells_of(nb))
        if parse(text) != cells_of(nb):
            raise SystemExit(f"{name}: a cell cannot be written losslessly in percent format "
                             "(leading/trailing blank lines or a '# %%' line?)")
        (SRC / f"{name}.py").write_text(text, encoding="utf-8")
        print(f"exported {(SRC / name).relative_to(HERE.parent)}.py")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python notebooks/build.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("notebooks", nargs="*", help="names or paths (default: every NN_* notebook and source)")
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--execute", action="store_true", help="after building, restart-and-run-all each notebook")
    mode.add_argument("--check", action="store_true", help="fail if a notebook differs from its source")
    mode.add_argument("--export", action="store_true", help="write the sources from the notebooks")
    args = ap.parse_args(argv)
    names = _names(args.notebooks)
    if args.check:
        problems = check(names)
        for p in problems:
            print(p, file=sys.stderr)
        return 1 if problems else 0
    if args.export:
        export(names)
        return 0
    build(names, execute=args.execute)
    return 0


if __name__ == "__main__":
    sys.exit(main())
