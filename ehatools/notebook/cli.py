"""Run the whole workbook headless and render it to HTML.

``python -m ehatools.workbook`` (or ``ehatools-workbook``) executes every numbered notebook in
``notebooks/`` on the shipped data, each in a fresh kernel started in the
``notebooks/`` folder (so each one runs on its own), and writes the executed
notebooks and their HTML renderings (figures embedded) to an output folder,
``build/workbook/`` beside ``notebooks/`` by default (:func:`ehatools.notebook.runner.run_workbook`).
The notebooks in ``notebooks/`` are not touched unless ``--update-notebooks`` is given (the
maintainers' way to commit outputs from a restart-and-run-all).  The pages draw their equations
offline (:mod:`ehatools.notebook.render`).

``-p NAME VALUE`` overrides a setting of the notebooks' ``parameters`` cell for the whole
workbook, ``--params FILE`` reads a TOML file of such settings (a rig's ``RECORD``, ``COLUMNS``,
``TS``, ``ORDERS``, ...; see ``examples/``); the rules are in :mod:`ehatools.notebook.parameters`.
Everything is checked before any kernel starts: a bad setting, a notebook path that does not
exist or a bad option is one line of error (exit status 2).  An error while injecting into one
notebook is that notebook's FAILED line.  The kernels' environment and BLAS threads:
:mod:`ehatools.notebook.kernels`.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from .locate import resolve_notebooks
from .parameters import check_run_options, gather_parameters
from .runner import run_workbook

__all__ = ["main"]


def main(argv=None) -> int:
    """Command-line entry point (``python -m ehatools.workbook --help``).

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments without the program name (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        Process exit status [-]: 0 if every notebook ran, 1 if any failed, 2 for a bad
        command line (one line on stderr, no kernel started).
    """
    prog = "ehatools-workbook" if Path(sys.argv[0]).name.startswith("ehatools-workbook") else "python -m ehatools.workbook"
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    ap.add_argument("notebooks", nargs="*", help="notebooks to run, as paths or by name in the workbook's "
                                                 "folder: 03, 03_design_space_sweep or 03_design_space_sweep.ipynb "
                                                 "(default: all numbered ones)")
    ap.add_argument("--out", default=None, help="output folder (default: build/workbook beside notebooks/)")
    ap.add_argument("--jobs", type=int, default=2, help="notebooks run at once")
    ap.add_argument("--timeout", type=int, default=600, help="per-cell time limit [s]")
    ap.add_argument("-p", "--parameter", nargs=2, action="append", metavar=("NAME", "VALUE"), default=[],
                    help="override a parameters-cell setting in every notebook that has it, "
                         "e.g. -p RECORD /data/my_rig.mat -p ORDERS '(2, 2, 1)'")
    ap.add_argument("--params", metavar="FILE", default=None,
                    help="TOML file of parameter settings (a rig's), e.g. examples/hanging_load.toml; "
                         "-p overrides it")
    ap.add_argument("--mpl-backend", metavar="NAME", default=None,
                    help="MPLBACKEND for the kernels (default: none, whatever the environment says, so "
                         "figures are kept)")
    ap.add_argument("--update-notebooks", action="store_true",
                    help="write the executed outputs back into the source notebooks")
    args = ap.parse_args(argv)
    start = time.perf_counter()
    try:
        paths = resolve_notebooks(args.notebooks)
        params = gather_parameters(paths, args.parameter, args.params, note=lambda m: print(f"{ap.prog}: {m}"))
        check_run_options(params, args.update_notebooks, args.jobs, option="--")
    except ValueError as exc:
        print(f"{ap.prog}: error: {exc}", file=sys.stderr)
        return 2
    runs = run_workbook(args.out, paths, args.jobs, args.timeout, args.update_notebooks, params,
                        args.mpl_backend)
    out = runs[0].html.parent if runs else Path(args.out or ".")
    for r in runs:
        status = "ok" if r.error is None else f"FAILED ({r.error})"
        print(f"{r.source.name:40s} {r.seconds:6.1f} s  {status}  -> {r.html}")
    print(f"rendered {len(runs)} notebook(s) in {time.perf_counter() - start:.1f} s")
    print(f"workbook written to {out} (open index.html; key results in summary.json)")
    failed = [r.source.name for r in runs if r.error is not None]
    if failed:
        print(f"{len(failed)} notebook(s) failed: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0
