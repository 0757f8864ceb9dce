"""pytest configuration shared by the tests, the doctests and the notebooks (nbval).

The notebooks' kernels inherit this process's environment: ``EHATOOLS_PROGRESS=0`` keeps
progress bars out of their outputs (:mod:`ehatools.progress`).  So do the pytest-xdist workers,
one per core up to 4: each gets cores // workers BLAS threads (unless the caller sets one of the
variables), since a multi-threaded OpenBLAS pool per worker would make the workers spin against
each other.  A serial run (``-n 0``) gets the same count.

With pytest-xdist (``-n``, see ``pyproject.toml``) each test module and each notebook goes whole
to one worker, in collection order; the longest ones are collected first, so that no worker is
left alone with a long module at the end.
"""

import os

from ehatools.notebook.kernels import blas_thread_settings, usable_cores   # loads no numpy: the variables still count

os.environ.setdefault("EHATOOLS_PROGRESS", "0")
_cores = usable_cores()
os.environ.update(blas_thread_settings(os.environ, _cores // min(_cores, 4)))   # --maxprocesses=4 (pyproject.toml)

# the longest scopes of a run, longest first (a serial run's durations on a 2-core machine); the
# order of the rest is pytest's
LONGEST_FIRST = (
    "tests/test_workbook_real_data.py",
    "notebooks/04_rbf_metamodel.ipynb",
    "tests/test_experiment.py",
    "notebooks/03_design_space_sweep.ipynb",
    "notebooks/05_simulation_vs_experiment.ipynb",
    "notebooks/07_tuning_in_few_experiments.ipynb",
    "tests/test_emulator.py",
    "tests/test_browser.py",
    "tests/test_browser_offline.py",
)


def pytest_collection_modifyitems(session, config, items):
    """Move the scopes of LONGEST_FIRST to the front, in that order (a stable sort)."""
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}

    def key(item):
        return rank.get(item.nodeid.split("::", 1)[0], len(rank))

    items.sort(key=key)
