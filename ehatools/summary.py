"""Key results of a workbook run, machine-readable: :func:`report` in a notebook, ``summary.json`` from the runner.

A notebook records a result with one line, ``eha.report("model_fit", cmp.fit, "%")``.  Under
``python -m ehatools.workbook`` each kernel's environment names a results file
(:data:`ENV_VAR`); :func:`report` appends one JSON line to it, and the runner gathers every
notebook's lines into ``summary.json`` beside ``index.html`` (:func:`write_summary`)::

    {"notebooks": {"01_identification": {"status": "ok", "error": null, "seconds": 3.2,
                                          "warnings": ["WARNING: ..."]}, ...},
     "results": {"model_fit": {"value": 96.75, "unit": "%", "notebook": "02_validation"}, ...}}

The results are keyed by name, not by notebook, so that a comparison of two runs survives a
notebook being split or renumbered.  Outside the runner (the variable unset, as in Jupyter)
:func:`report` writes nothing.  The names the shipped notebooks report are listed in
``docs/guide/summary.md``.
"""

from __future__ import annotations

import json
import math
import os
from numbers import Real
from pathlib import Path

__all__ = ["ENV_VAR", "report", "report_design", "report_calibration", "read_results", "notebook_warnings",
           "write_summary"]

ENV_VAR = "EHATOOLS_RESULTS"          # the results file of the running notebook (set by the runner)


def _plain(value, name):
    """``value`` as JSON: a number, a bool, a string, None or a (nested) list of them.

    A non-finite number is kept as the string ``"inf"``, ``"-inf"`` or ``"nan"`` (JSON has no such
    numbers), so that it is visible in the file instead of becoming ``null``.
    """
    if value is None or isinstance(value, (bool, str)):
        return value
    if hasattr(value, "tolist") and not isinstance(value, Real):      # numpy arrays and scalars
        return _plain(value.tolist(), name)
    if isinstance(value, Real):
        v = float(value) if not isinstance(value, int) else int(value)
        if isinstance(v, float) and not math.isfinite(v):
            return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
        return v
    if isinstance(value, (list, tuple)):
        return [_plain(v, name) for v in value]
    if isinstance(value, dict):
        return {str(k): _plain(v, name) for k, v in value.items()}
    raise ValueError(f"report({name!r}): the value must be a number, bool, string, None or a list of them, "
                     f"got {type(value).__name__}")


def report(name, value, unit=""):
    """Record one key result of the running notebook for the workbook's ``summary.json``.

    Parameters
    ----------
    name : str
        The result's name, unique over the workbook (e.g. ``"gains_steps17_step"``); letters,
        digits and ``_`` only.
    value : float, int, bool, str, None, or a list of them
        The value [``unit``]; numpy scalars and arrays are converted; a non-finite number is
        kept as the string ``"inf"``, ``"-inf"`` or ``"nan"``.
    unit : str, list of str or dict of str
        The value's unit (``""`` for a dimensionless number or a flag); one per element for a list
        (e.g. ``["V/cm", "V/(cm s)", "V s/cm"]`` for gains); one per key for a mapping.

    Returns
    -------
    None
        Nothing, so that a ``report`` on a cell's last line adds no output to the notebook.

    Raises
    ------
    ValueError
        A name that is empty or not of letters, digits and ``_``; a unit that is not a string (or
        a list or mapping of strings); a value of another type.
    """
    if not (isinstance(name, str) and name and name.replace("_", "a").isalnum() and name.isascii()):
        raise ValueError(f"report: the name must be letters, digits and '_' (e.g. 'model_fit'), got {name!r}")
    if isinstance(unit, dict):
        unit = {str(k): v for k, v in unit.items()}
        strings = unit.values()
    else:
        unit = list(unit) if isinstance(unit, (list, tuple)) else unit
        strings = unit if isinstance(unit, list) else [unit]
    if not all(isinstance(u, str) for u in strings):
        raise ValueError(f"report({name!r}): the unit must be a string (or a list or mapping of strings), got {unit!r}")
    entry = {"name": name, "value": _plain(value, name), "unit": unit}
    path = os.environ.get(ENV_VAR)
    if path:
        with open(path, "a", encoding="utf-8") as f:
            f.write(json.dumps(entry) + "\n")


def report_design(name, gains, model, duration=10.0, **sim_kw):
    """Report a design's gains and their step ISE on the model: ``<name>_gains`` and ``<name>_step_ise``.

    Parameters
    ----------
    name : str
        The design's name (e.g. ``"steps17_step"``), letters, digits and ``_``.
    gains : array_like, shape (3,), or None
        Kp, Ki, Kd [command unit/position unit, .../(position unit s), ... s/position unit]; None
        where the design found none (both results are then None).
    model : control.TransferFunction or object with ``to_tf()``
        The identified model the step ISE is simulated on (:func:`ehatools.closedloop.sweep`).
    duration : float
        Horizon of the step [s].
    **sim_kw
        Further settings of the step, as the design used them (``amplitude`` [position unit],
        ``u_limits`` [command unit], ``b``, ``c``, ...).

    Returns
    -------
    None
        Nothing (the step ISE [position unit² s], ``"inf"`` for a loop that is unstable on the
        model, goes to ``<name>_step_ise``).
    """
    from .closedloop import sweep
    from .criteria import criteria_units

    units = criteria_units(model, "step_ise")
    gain_u = [units["Kp"], units["Ki"], units["Kd"]]
    if gains is None:
        report(f"{name}_gains", None, gain_u)
        report(f"{name}_step_ise", None, units["cost"])
        return
    g = [float(v) for v in gains]
    report(f"{name}_gains", g, gain_u)
    report(f"{name}_step_ise", float(sweep(model, [g], "step", duration=duration, **sim_kw)["step_ise"][0]),
           units["cost"])


def report_calibration(calibration):
    """Report a calibration's estimates, 95 % intervals, identifiability flags and validation fit.

    Parameters
    ----------
    calibration : ehatools.calibration.Calibration or None
        The calibration (None: the notebook ran none, and the four results are None).

    Returns
    -------
    None
        Reports ``calibration_estimates`` and ``calibration_ci95`` ({parameter: value} and
        {parameter: [low, high]}, in each parameter's unit), ``calibration_identifiable``
        ({parameter: bool}) and ``calibration_validation_fit`` [%].
    """
    if calibration is None:
        for key, unit in (("estimates", {}), ("ci95", {}), ("identifiable", ""), ("validation_fit", "%")):
            report(f"calibration_{key}", None, unit)
        return
    frame = calibration.to_frame()
    units = {str(k): str(u) for k, u in zip(frame["parameter"], frame["unit"])}
    report("calibration_estimates", dict(calibration.estimates), units)
    report("calibration_ci95", {k: list(v) for k, v in calibration.ci95.items()}, units)
    report("calibration_identifiable", {k: bool(v) for k, v in calibration.identifiable.items()}, "")
    report("calibration_validation_fit", calibration.validation_fit, "%")


def read_results(path):
    """The results one notebook reported, in order.

    Parameters
    ----------
    path : path-like
        A results file written by :func:`report` (one JSON object per line); a missing file is a
        notebook that reported nothing.

    Returns
    -------
    list of dict
        ``{"name", "value", "unit"}`` per :func:`report` call.

    Raises
    ------
    ValueError
        A line that is not a JSON object with a name, value and unit (the file and line are named).
    """
    path = Path(path)
    if not path.is_file():
        return []
    out = []
    for i, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        try:
            entry = json.loads(line)
        except json.JSONDecodeError as exc:
            raise ValueError(f"{path}: line {i} is not JSON ({exc})") from None
        if not (isinstance(entry, dict) and {"name", "value", "unit"} <= set(entry)):
            raise ValueError(f"{path}: line {i} is not a result (name, value, unit)")
        out.append(entry)
    return out


def notebook_warnings(nb) -> list:
    """The warnings an executed notebook printed, as text.

    Parameters
    ----------
    nb : nbformat.NotebookNode
        The executed notebook.

    Returns
    -------
    list of str
        Every stdout line that starts with ``WARNING`` (:func:`ehatools.notebook.finding` on a user's
        record) and every stderr text (Python warnings), in cell order, without duplicates.
    """
    found = []
    for cell in nb.cells:
        for out in cell.get("outputs", []) if cell.cell_type == "code" else []:
            if out.get("output_type") != "stream":
                continue
            text = out.get("text", "")
            text = "".join(text) if isinstance(text, list) else text
            if out.get("name") == "stderr":
                if text.strip():
                    found.append(text.strip())
            else:
                found.extend(line.strip() for line in text.splitlines() if line.lstrip().startswith("WARNING"))
    return list(dict.fromkeys(found))


def write_summary(out_dir, runs, results) -> Path:
    """Write ``summary.json``: each notebook's status, seconds and warnings, and the key results by name.

    Parameters
    ----------
    out_dir : path-like
        The workbook's output folder (beside ``index.html``).
    runs : list of ehatools.notebook.kernels.NotebookRun
        The notebooks run, in order.
    results : dict
        ``{notebook stem: [result, ...]}`` (:func:`read_results` of each run).

    Returns
    -------
    pathlib.Path
        The file written.  A name reported by two notebooks keeps the first, and the second
        notebook's warnings say so.
    """
    import nbformat

    notebooks, merged = {}, {}
    for run in runs:
        stem = run.source.stem
        try:
            warns = notebook_warnings(nbformat.read(run.executed, as_version=4))
        except (OSError, ValueError) as exc:
            warns = [f"the executed notebook could not be read: {exc}"]
        for entry in results.get(stem, []):
            name = entry["name"]
            if name in merged and merged[name]["notebook"] != stem:
                warns.append(f"result {name!r} is also reported by {merged[name]['notebook']}; that one is kept")
                continue
            merged[name] = {"value": entry["value"], "unit": entry["unit"], "notebook": stem}
        notebooks[stem] = {"status": "ok" if run.error is None else "failed", "error": run.error,
                           "seconds": round(float(run.seconds), 2), "warnings": warns}
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    path = Path(out_dir) / "summary.json"
    path.write_text(json.dumps({"notebooks": notebooks, "results": merged}, indent=1) + "\n", encoding="utf-8")
    return path
