"""The notebook kernels: their environment, their BLAS threads, and one notebook run in one.

Kernel environment.  Kernels get the caller's environment without ``MPLBACKEND``
(:func:`kernel_environment`): a non-inline backend such as ``MPLBACKEND=Agg``, which
CI scripts export for plain test runs, would silently drop every figure from the
executed and rendered notebooks; ``mpl_backend`` sets one on purpose.  The
kernels that run at once share the cores: each gets ``cores // kernels at once`` BLAS
threads (``OPENBLAS_NUM_THREADS``, ``OMP_NUM_THREADS``, ``MKL_NUM_THREADS``) unless the
caller sets one of them, since two multi-threaded OpenBLAS pools on two cores spin against each other.

Running.  :func:`run_notebook` executes one notebook in a fresh kernel started in the notebook's
folder.  Every output is cleared before it runs, so a failing cell leaves no stale results behind
it.  Kernels talk over IPC sockets in a private temporary folder (no TCP ports, so ipykernel's
"running over TCP without encryption" warning does not apply).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from ..progress import ENV_VAR as PROGRESS_ENV
from ..summary import ENV_VAR as RESULTS_ENV
from ..summary import read_results
from .cells import inject_parameters
from .parameters import check_run_options
from .render import render_html

__all__ = ["BLAS_THREAD_VARS", "usable_cores", "blas_thread_settings", "kernel_environment", "NotebookRun",
           "run_notebook"]

#: The BLAS libraries' thread-count variables, set together.
BLAS_THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def usable_cores() -> int:
    """Cores this process may run on.

    Returns
    -------
    int
        The size of its CPU affinity set where the system reports one, else ``os.cpu_count()``;
        at least 1.
    """
    import os

    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def blas_thread_settings(env, threads: int) -> dict:
    """The BLAS thread variables to add to ``env`` so that a process uses ``threads`` threads.

    Parameters
    ----------
    env : mapping
        The process's environment; it is not changed.
    threads : int
        BLAS threads [-], at least 1.

    Returns
    -------
    dict
        Every name of :data:`BLAS_THREAD_VARS` set to ``threads``, or nothing if ``env`` sets
        any of them (OpenBLAS reads its own variable before ``OMP_NUM_THREADS``, so one added
        variable would override the caller's).

    Raises
    ------
    ValueError
        ``threads < 1``.

    Examples
    --------
    >>> blas_thread_settings({}, 2)
    {'OPENBLAS_NUM_THREADS': '2', 'OMP_NUM_THREADS': '2', 'MKL_NUM_THREADS': '2'}
    >>> blas_thread_settings({"OMP_NUM_THREADS": "4"}, 1)
    {}
    """
    if int(threads) < 1:
        raise ValueError(f"threads must be >= 1, got {threads}")
    if any(var in env for var in BLAS_THREAD_VARS):
        return {}
    return dict.fromkeys(BLAS_THREAD_VARS, str(int(threads)))


def kernel_environment(mpl_backend=None, base=None, threads=None) -> dict:
    """The environment a notebook kernel starts with.

    Parameters
    ----------
    mpl_backend : str, optional
        Matplotlib backend for the kernels (``MPLBACKEND``); default none, so the notebooks
        draw with the inline backend and their figures are kept.
    base : mapping, optional
        Environment to start from [default ``os.environ``]; it is not changed.
    threads : int, optional
        BLAS threads per kernel (:data:`BLAS_THREAD_VARS`), for kernels that run side by side;
        default none (the BLAS library's own choice); see :func:`blas_thread_settings`.

    Returns
    -------
    dict
        ``base`` without ``MPLBACKEND``, or with ``MPLBACKEND = mpl_backend`` if given; with
        ``EHATOOLS_PROGRESS=0`` unless ``base`` sets it (no progress bars in the rendered pages).

    Raises
    ------
    ValueError
        As :func:`blas_thread_settings`.

    Examples
    --------
    >>> kernel_environment(base={"MPLBACKEND": "Agg", "HOME": "/h"})
    {'HOME': '/h', 'EHATOOLS_PROGRESS': '0'}
    >>> kernel_environment("Agg", base={"HOME": "/h"})["MPLBACKEND"]
    'Agg'
    >>> kernel_environment(base={}, threads=1)
    {'EHATOOLS_PROGRESS': '0', 'OPENBLAS_NUM_THREADS': '1', 'OMP_NUM_THREADS': '1', 'MKL_NUM_THREADS': '1'}
    >>> kernel_environment(base={"OMP_NUM_THREADS": "4"}, threads=1)
    {'OMP_NUM_THREADS': '4', 'EHATOOLS_PROGRESS': '0'}
    """
    import os

    env = dict(os.environ if base is None else base)
    env.pop("MPLBACKEND", None)
    env.setdefault(PROGRESS_ENV, "0")
    if mpl_backend is not None:
        env["MPLBACKEND"] = str(mpl_backend)
    if threads is not None:
        env.update(blas_thread_settings(env, threads))
    return env


@dataclass(frozen=True)
class NotebookRun:
    """Outcome of executing one notebook.

    Attributes
    ----------
    source : pathlib.Path
        The notebook that was executed.
    error : str or None
        The failing cell's error (name and message), an injection error, or None if every
        cell ran.
    executed : pathlib.Path
        The executed copy (``.ipynb``) in the output folder.
    html : pathlib.Path
        The rendered HTML page, figures embedded.
    seconds : float
        Wall-clock execution time [s].
    results : tuple of dict
        The key results the notebook reported (:func:`ehatools.summary.report`), in order.
    """

    source: Path
    executed: Path
    html: Path
    seconds: float
    error: str | None = None
    results: tuple = ()


def _error_output(nb):
    """The first error a cell shows although its execution succeeded, as ``cell N: name: message``, or None.

    IPython reports an exception raised while a result is displayed (a figure the inline backend
    cannot draw, a failing ``_repr_*_``) as an error output of a cell whose execution status is ok,
    so nbclient does not raise it; the run is a failure all the same (the figure is missing).
    """
    n = 0
    for cell in nb.cells:
        if cell.cell_type != "code":
            continue
        n += 1
        for out in cell.get("outputs", []):
            if out.get("output_type") == "error":
                return f"cell {n}: {out.get('ename', 'Error')}: {out.get('evalue', '')} (an error output)"
    return None


def run_notebook(path: Path, out_dir: Path, timeout: int = 600, update: bool = False,
                 parameters: dict | None = None, mpl_backend: str | None = None,
                 threads: int | None = None) -> NotebookRun:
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
        Overrides of the ``parameters`` cell (see :func:`~ehatools.notebook.cells.inject_parameters`).
    mpl_backend : str, optional
        ``MPLBACKEND`` for the kernel; default none, whatever the caller's environment says
        (see :func:`kernel_environment`).
    threads : int, optional
        BLAS threads of the kernel (see :func:`kernel_environment`); default the library's choice.

    Returns
    -------
    NotebookRun
        An injection error is the run's ``error`` (no kernel is started then); so is an error
        output of a cell that executed (``cell N: name: message (an error output)``, N counting
        code cells from 1), such as a figure that could not be drawn.  Its ``results`` are what the
        notebook reported with :func:`ehatools.summary.report` (the kernel's
        :data:`ehatools.summary.ENV_VAR` names a private results file).
    """
    import os
    import shutil
    import tempfile

    import nbformat
    from jupyter_client.manager import KernelManager
    from nbclient import NotebookClient
    from nbclient.exceptions import CellExecutionError

    path = Path(path)
    check_run_options(parameters, update)
    nb = nbformat.read(path, as_version=4)
    out_dir.mkdir(parents=True, exist_ok=True)
    executed = out_dir / path.name
    html = out_dir / (path.stem + ".html")
    error = None
    try:
        inject_parameters(nb, parameters or {})
    except ValueError as exc:
        error = f"parameter injection: {exc}"
    for cell in nb.cells:  # a restart-and-run-all: no stale output may survive a failing cell
        if cell.cell_type == "code":
            cell.outputs, cell.execution_count = [], None
            cell.metadata.pop("execution", None)
    start = time.perf_counter()
    results = ()
    if error is None:
        sockets = tempfile.mkdtemp(prefix="ehatools-kernel-")
        ip = os.path.join(sockets, "kernel")
        results_file = os.path.join(sockets, "results.jsonl")
        env = kernel_environment(mpl_backend, threads=threads)
        env[RESULTS_ENV] = results_file

        class IPCKernelManager(KernelManager):   # nbclient owns (and shuts down) the kernel it makes
            def __init__(self, **kw):
                super().__init__(transport="ipc", ip=ip, **kw)

        client = NotebookClient(nb, kernel_manager_class=IPCKernelManager, timeout=timeout, kernel_name="python3",
                                record_timing=False, resources={"metadata": {"path": str(path.parent)}})
        try:
            client.execute(env=env)
        except CellExecutionError as exc:  # keep the partial notebook: its HTML shows the failing cell
            error = f"{exc.ename}: {exc.evalue}"
        except Exception as exc:            # a dead kernel, a timeout, ...: that notebook's FAILED line
            error = f"{type(exc).__name__}: {str(exc).strip().splitlines()[0] if str(exc).strip() else ''}"
        finally:
            try:
                results = tuple(read_results(results_file))
            except ValueError as exc:
                error = error or f"results file: {exc}"
            shutil.rmtree(sockets, ignore_errors=True)
        if error is None:
            error = _error_output(nb)
    seconds = time.perf_counter() - start
    nbformat.write(nb, executed)
    render_html(nb, html)
    if update and error is None:
        nbformat.write(nb, path)
    return NotebookRun(path, executed, html, seconds, error, results)
