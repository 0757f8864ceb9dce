"""Run the whole workbook headless and render it to HTML.

``python -m ehatools.workbook`` executes every numbered notebook in
``notebooks/`` on the shipped data, each in a fresh kernel started in the
``notebooks/`` folder (so each one runs on its own), and writes the executed
notebooks and their HTML renderings (figures embedded) to an output folder,
``build/workbook/`` by default.  The notebooks in ``notebooks/`` are not
touched unless ``--update-notebooks`` is given (the maintainers' way to commit
outputs from a restart-and-run-all).

``-p NAME VALUE`` overrides a setting of the notebooks' ``parameters`` cell the
way papermill does: a cell ``NAME = VALUE`` is injected right after it (VALUE is
read as a Python literal, else taken as a string; a relative path that exists
from the current folder is made absolute, since kernels run in ``notebooks/``),
so the same workbook runs on your own rig's CSV without editing a notebook.  A
name the parameters cell does not set is an error.  Every output is cleared
before a notebook runs, so a failing cell leaves no stale results behind it.
"""

from __future__ import annotations

import argparse
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

__all__ = ["NotebookRun", "find_notebooks", "inject_parameters", "run_notebook", "run_workbook", "main"]

REPO = Path(__file__).resolve().parent.parent
NOTEBOOKS = REPO / "notebooks"


@dataclass(frozen=True)
class NotebookRun:
    """Outcome of executing one notebook.

    Attributes
    ----------
    source : pathlib.Path
        The notebook that was executed.
    error : str or None
        The failing cell's error (name and message), or None if every cell ran.
    executed : pathlib.Path
        The executed copy (``.ipynb``) in the output folder.
    html : pathlib.Path
        The rendered HTML page, figures embedded.
    seconds : float
        Wall-clock execution time [s].
    """

    source: Path
    executed: Path
    html: Path
    seconds: float
    error: str | None = None


def find_notebooks(folder: Path = NOTEBOOKS) -> list[Path]:
    """The numbered notebooks (``NN_*.ipynb``) in ``folder``, in order.

    Parameters
    ----------
    folder : pathlib.Path or str
        Folder to search (default: the repository's ``notebooks/``).

    Returns
    -------
    list of pathlib.Path
        Paths of the ``NN_*.ipynb`` files, sorted by name (file paths, no unit).

    Raises
    ------
    ValueError
        If ``folder`` holds no numbered notebook.
    """
    found = sorted(p for p in Path(folder).glob("[0-9][0-9]_*.ipynb"))
    if not found:
        raise ValueError(f"no numbered notebooks (NN_*.ipynb) found in {folder}")
    return found


def inject_parameters(nb, parameters: dict) -> None:
    """Insert a cell setting ``parameters`` right after the cell tagged ``parameters``.

    Parameters
    ----------
    nb : nbformat.NotebookNode
        The notebook, changed in place.
    parameters : dict
        ``{name: value}``; each value is written with ``repr``.

    Raises
    ------
    ValueError
        If a name is not an identifier, or the notebook has no cell tagged ``parameters``.
    """
    import nbformat

    if not parameters:
        return
    bad = [k for k in parameters if not str(k).isidentifier()]
    if bad:
        raise ValueError(f"parameter names must be Python identifiers, got {bad}")
    idx = [i for i, c in enumerate(nb.cells) if "parameters" in c.get("metadata", {}).get("tags", [])]
    if not idx:
        raise ValueError("the notebook has no cell tagged 'parameters' to override")
    known = _assigned_names(nb.cells[idx[0]].source)
    unknown = [k for k in parameters if k not in known]
    if unknown:
        raise ValueError(f"unknown parameter(s) {unknown}: the parameters cell sets {sorted(known)}")
    src = "# Parameters injected by ehatools.workbook\n" + "\n".join(f"{k} = {v!r}" for k, v in parameters.items())
    cell = nbformat.v4.new_code_cell(src, metadata={"tags": ["injected-parameters"]})
    nb.cells.insert(idx[0] + 1, cell)


def _assigned_names(source: str) -> set:
    import ast

    names = set()
    for node in ast.walk(ast.parse(source)):
        targets = node.targets if isinstance(node, ast.Assign) else [node.target] if isinstance(
            node, (ast.AnnAssign, ast.AugAssign)) else []
        for t in targets:
            for n in ast.walk(t):
                if isinstance(n, ast.Name):
                    names.add(n.id)
    return names


def _literal(text: str):
    import ast

    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError):
        # a relative path that exists from the caller's folder is made absolute (kernels run in notebooks/)
        return str(Path(text).resolve()) if not Path(text).is_absolute() and Path(text).exists() else text


def run_notebook(path: Path, out_dir: Path, timeout: int = 600, update: bool = False,
                 parameters: dict | None = None) -> NotebookRun:
    """Execute one notebook in a fresh kernel and render it.

    Parameters
    ----------
    path : pathlib.Path
        Notebook to execute; its folder is the kernel's working directory.
    out_dir : pathlib.Path
        Folder for the executed ``.ipynb`` and the ``.html`` (created if needed).
    timeout : int
        Per-cell time limit [s].
    update : bool
        Also write the executed notebook back over ``path`` (refused with ``parameters``).
    parameters : dict, optional
        Overrides of the ``parameters`` cell (see :func:`inject_parameters`).

    Returns
    -------
    NotebookRun
    """
    import nbformat
    from nbclient import NotebookClient
    from nbclient.exceptions import CellExecutionError
    from nbconvert import HTMLExporter

    path = Path(path)
    nb = nbformat.read(path, as_version=4)
    if parameters and update:
        raise ValueError("--update-notebooks cannot be combined with parameter overrides")
    inject_parameters(nb, parameters or {})
    for cell in nb.cells:  # a restart-and-run-all: no stale output may survive a failing cell
        if cell.cell_type == "code":
            cell.outputs, cell.execution_count = [], None
            cell.metadata.pop("execution", None)
    client = NotebookClient(nb, timeout=timeout, kernel_name="python3", record_timing=False,
                            resources={"metadata": {"path": str(path.parent)}})
    start = time.perf_counter()
    error = None
    try:
        client.execute()
    except CellExecutionError as exc:  # keep the partial notebook: its HTML shows the failing cell
        error = f"{exc.ename}: {exc.evalue}"
    seconds = time.perf_counter() - start
    out_dir.mkdir(parents=True, exist_ok=True)
    executed = out_dir / path.name
    nbformat.write(nb, executed)
    body, _ = HTMLExporter().from_notebook_node(nb)
    html = out_dir / (path.stem + ".html")
    html.write_text(body, encoding="utf-8")
    if update and error is None:
        nbformat.write(nb, path)
    return NotebookRun(path, executed, html, seconds, error)


def _write_index(out_dir: Path, runs: list[NotebookRun]) -> Path:
    rows = "\n".join(
        f'<li><a href="{r.html.name}">{r.source.stem}</a> ({r.seconds:.1f} s)</li>' for r in runs)
    index = out_dir / "index.html"
    index.write_text(f"<!doctype html><title>ehatools workbook</title><h1>ehatools workbook</h1>\n"
                     f"<ol>\n{rows}\n</ol>\n", encoding="utf-8")
    return index


def run_workbook(out_dir: Path | str = REPO / "build" / "workbook", notebooks=None, jobs: int = 2,
                 timeout: int = 600, update: bool = False, parameters: dict | None = None) -> list[NotebookRun]:
    """Execute and render the workbook's notebooks.

    Parameters
    ----------
    out_dir : path-like
        Output folder [default ``build/workbook``]; an ``index.html`` links the pages.
    notebooks : list of path-like, optional
        Notebooks to run (default: all numbered notebooks in ``notebooks/``).
    jobs : int
        Notebooks executed at once (each in its own kernel) [default 2, one per core here].
    timeout : int
        Per-cell time limit [s].
    update : bool
        Write executed outputs back into the source notebooks.
    parameters : dict, optional
        Overrides of every notebook's ``parameters`` cell.

    Returns
    -------
    list of NotebookRun
    """
    out_dir = Path(out_dir).resolve()
    paths = [Path(p).resolve() for p in notebooks] if notebooks else find_notebooks()
    if jobs < 1:
        raise ValueError(f"jobs must be >= 1, got {jobs}")
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        runs = list(pool.map(lambda p: run_notebook(p, out_dir, timeout, update, parameters), paths))
    _write_index(out_dir, runs)
    return runs


def main(argv=None) -> int:
    """Command-line entry point (``python -m ehatools.workbook --help``).

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments without the program name (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        Process exit status [-]: 0 if every notebook ran, 1 if any failed.
    """
    ap = argparse.ArgumentParser(prog="python -m ehatools.workbook", description=__doc__.split("\n\n")[0])
    ap.add_argument("notebooks", nargs="*", help="notebooks to run (default: all numbered ones)")
    ap.add_argument("--out", default=str(REPO / "build" / "workbook"), help="output folder")
    ap.add_argument("--jobs", type=int, default=2, help="notebooks run at once")
    ap.add_argument("--timeout", type=int, default=600, help="per-cell time limit [s]")
    ap.add_argument("-p", "--parameter", nargs=2, action="append", metavar=("NAME", "VALUE"), default=[],
                    help="override a parameters-cell setting, e.g. -p CSV_PATH /data/my_rig.csv")
    ap.add_argument("--update-notebooks", action="store_true",
                    help="write the executed outputs back into the source notebooks")
    args = ap.parse_args(argv)
    start = time.perf_counter()
    params = {name: _literal(value) for name, value in args.parameter}
    runs = run_workbook(args.out, args.notebooks or None, args.jobs, args.timeout, args.update_notebooks, params)
    for r in runs:
        status = "ok" if r.error is None else f"FAILED ({r.error})"
        print(f"{r.source.name:40s} {r.seconds:6.1f} s  {status}  -> {r.html}")
    print(f"rendered {len(runs)} notebook(s) in {time.perf_counter() - start:.1f} s")
    print(f"workbook written to {Path(args.out).resolve()} (open index.html)")
    failed = [r.source.name for r in runs if r.error is not None]
    if failed:
        print(f"{len(failed)} notebook(s) failed: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
