"""The whole workbook run headless: every selected notebook executed, rendered and summarised.

:func:`run_workbook` runs the notebooks side by side, each in its own kernel
(:func:`ehatools.notebook.kernels.run_notebook`), with the overrides each one's parameters cell
sets, and writes the executed notebooks, their HTML pages, ``index.html`` and ``summary.json``
to one output folder, ``build/workbook/`` beside ``notebooks/`` by default.  The notebooks
themselves are not touched unless ``update`` is given (the maintainers' way to commit outputs
from a restart-and-run-all).
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from ..summary import write_summary
from .kernels import NotebookRun, run_notebook, usable_cores
from .locate import resolve_notebooks
from .parameters import check_run_options, workbook_parameters
from .render import write_index

__all__ = ["run_workbook"]


def run_workbook(out_dir: Path | str | None = None, notebooks=None, jobs: int = 2, timeout: int = 600,
                 update: bool = False, parameters: dict | None = None,
                 mpl_backend: str | None = None) -> list[NotebookRun]:
    """Execute and render the workbook's notebooks.

    Parameters
    ----------
    out_dir : path-like, optional
        Output folder [default ``build/workbook`` beside the notebooks' folder]; an
        ``index.html`` links the pages, and ``summary.json`` beside it holds each notebook's
        status, seconds and warnings and the key results by name (:func:`ehatools.summary.write_summary`).
    notebooks : list of path-like, optional
        Notebooks to run (default: all numbered notebooks, see
        :func:`~ehatools.notebook.locate.default_notebooks_dir`).
    jobs : int
        Notebooks executed at once (each in its own kernel) [default 2, one per core here]; each
        kernel gets ``cores // min(jobs, notebooks)`` BLAS threads (at least 1) unless the
        environment sets any of :data:`~ehatools.notebook.kernels.BLAS_THREAD_VARS`.
    timeout : int
        Per-cell time limit [s].
    update : bool
        Write executed outputs back into the source notebooks.
    parameters : dict, optional
        Overrides for the workbook: each notebook gets the names its parameters cell sets; a name
        only the folder's other numbered notebooks set is left out, one no notebook sets is refused.
    mpl_backend : str, optional
        ``MPLBACKEND`` for the kernels; default none (see :func:`~ehatools.notebook.kernels.kernel_environment`).

    Returns
    -------
    list of NotebookRun

    Raises
    ------
    ValueError
        Before any kernel starts: a missing notebook, a parameter no notebook sets,
        ``jobs < 1``, or ``update`` with parameters.
    """
    paths = resolve_notebooks(notebooks)
    check_run_options(parameters, update, jobs)
    out_dir = (paths[0].parent.parent / "build" / "workbook") if out_dir is None else Path(out_dir)
    out_dir = out_dir.resolve()
    plan = {p: {} for p in paths}
    if parameters:       # checked against the whole workbook, each selected notebook given its own names
        plan = workbook_parameters(paths, parameters)
    threads = max(1, usable_cores() // min(jobs, len(paths)))   # the kernels that run at once share the cores
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        runs = list(pool.map(lambda p: run_notebook(p, out_dir, timeout, update, plan[p], mpl_backend, threads),
                             paths))
    write_index(out_dir, runs)
    write_summary(out_dir, runs, {r.source.stem: list(r.results) for r in runs})
    return runs
