"""The workbook's own tooling, apart from the methods: what the notebooks use to run and to show.

- ``findings``    the assertion policy: asserted on the shipped record, warned about on any other
                  (``is_shipped``, ``finding``)
- ``widgets``     the gain sliders and the gain panel (``gain_sliders``, ``gain_panel``)
- ``style``       the workbook's figure style (``use_workbook_style``)
- ``setup``       the notebooks' first step: record, model, twin and what a notebook can do on this
                  record (``notebook_setup``, ``NotebookSetup``)
- the headless runner (``python -m ehatools.workbook``, ``ehatools-workbook``), by job:
  ``cli`` the command line; ``locate`` where the notebooks are; ``cells`` a notebook's
  ``parameters`` cell; ``parameters`` the overrides checked; ``kernels`` the kernels' environment and
  one notebook run; ``render`` the HTML pages and their offline MathJax; ``runner`` the whole workbook

The names below are imported on first use, so ``import ehatools.notebook`` (and the runner's
``--help``) loads neither the methods nor numba, scipy or python-control.  The tooling imports the
methods; no method imports the tooling.
"""

import importlib as _importlib

_PUBLIC = {
    "findings": ("finding", "is_shipped"),
    "widgets": ("gain_panel", "gain_sliders"),
    "style": ("use_workbook_style",),
    "runner": ("run_workbook",),
    "setup": ("NotebookSetup", "notebook_setup"),
}
_WHERE = {name: module for module, names in _PUBLIC.items() for name in names}


def __getattr__(name):
    if name in _WHERE:   # bound here on first use: later reads are plain attribute reads
        value = getattr(_importlib.import_module(f".{_WHERE[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))


__all__ = ["finding", "is_shipped", "gain_panel", "gain_sliders", "use_workbook_style", "run_workbook",
           "NotebookSetup", "notebook_setup"]
