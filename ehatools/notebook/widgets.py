"""Interactive gain sliders (ipywidgets) for the workbook.

:func:`gain_sliders` drives a plain function ``callback(Kp, Ki, Kd, reference, plant)``;
:func:`gain_panel` builds that function from named simulators (overlay and one readout line
each) and hands it out as ``panel.show``, so a headless run executes exactly what a drag does.
Sliders use ``continuous_update=False``, and a gain is put on its slider's grid.  Each control
carries a CSS class of its own (:data:`DOM_CLASSES`), the hooks a browser test finds it by.
"""

from __future__ import annotations

import math

import numpy as np

from ..response import Response
from ..criteria import Criteria, criterion_label, criterion_unit, split_kind

__all__ = ["gain_sliders", "gain_panel", "readout_line", "DOM_CLASSES", "READOUT", "DIGITS"]

#: The criteria of a simulator's readout line (:meth:`ehatools.criteria.Criteria.lookup` names;
#: those a run does not have, e.g. the step metrics of a sine run, are left out).
READOUT = ("ise", "peak_u", "rise_time", "settling_time", "overshoot")

#: Decimals a readout prints, by criterion (the part after a reference kind's prefix); 3 otherwise.
DIGITS = {"ise": 4, "iae": 3, "itae": 3, "peak_u": 2, "rise_time": 2, "settling_time": 2, "overshoot": 1,
          "steady_state_error": 3, "Ms": 2, "Mt": 2, "gain_margin": 2, "phase_margin": 1, "noise_gain": 2}

#: CSS class of each part of the panel (``widget.add_class``), for a browser test or a page's style.
DOM_CLASSES = {"panel": "eha-gain-panel", "Kp": "eha-slider-Kp", "Ki": "eha-slider-Ki", "Kd": "eha-slider-Kd",
               "reference": "eha-picker-reference", "plant": "eha-picker-plant", "button": "eha-set-tuned",
               "output": "eha-gain-output"}


def _on_grid(value: float, spec) -> float:
    """``value`` clipped to ``[low, high]`` and put on the slider's grid ``low + k step``."""
    lo, hi, step = spec
    digits = max(0, -math.floor(math.log10(step)) + 6)      # drop the float noise of lo + k step
    k = round((min(max(float(value), lo), hi) - lo) / step)
    return min(round(lo + k * step, digits), hi)


def _slider(name: str, spec, value: float, readout_format: str):
    import ipywidgets as w

    lo, hi, step = spec
    if not (lo < hi and step > 0):
        raise ValueError(f"{name} slider: need low < high and step > 0, got {spec}")
    slider = w.FloatSlider(value=_on_grid(value, spec), min=lo, max=hi, step=step, description=name,
                           continuous_update=False, readout_format=readout_format)
    slider.add_class(DOM_CLASSES[name])
    return slider


def gain_sliders(callback, kp=(0.1, 1.5, 0.001), ki=(0.0, 0.2, 0.001), kd=(0.0, 0.02, 0.0001),
                 references=("step", "sine"), plants=("ARX model", "emulator"), tuned=None,
                 initial=None):
    """Sliders for Kp, Ki, Kd plus reference and plant pickers, driving ``callback``.

    Parameters
    ----------
    callback : callable
        ``callback(Kp, Ki, Kd, reference, plant)``; draws the response and prints its metrics.
        Gains in [V/cm], [V/(cm s)] and [V s/cm] for the shipped data.
    kp, ki, kd : tuple of float
        ``(low, high, step)`` of each slider, in the gain's unit.
    references, plants : sequence of str
        Choices offered to ``callback`` as ``reference`` and ``plant``.
    tuned : dict or callable, optional
        ``{reference: (Kp, Ki, Kd)}``, or a function ``tuned(reference) -> (Kp, Ki, Kd)``
        called only when the button is pressed (an expensive tuning then runs on demand);
        the button sets the sliders to the tuned gains of the selected reference (on the
        sliders' grid).
    initial : tuple of float, optional
        Starting ``(Kp, Ki, Kd)``, put on the sliders' grid; default: the tuned gains of
        ``references[0]`` or the slider midpoints.

    Returns
    -------
    ipywidgets.VBox
        The control panel above the callback's output area.
    """
    import ipywidgets as w

    if not callable(callback):
        raise ValueError("callback must be callable as callback(Kp, Ki, Kd, reference, plant)")
    if tuned is not None and not callable(tuned):
        tuned = dict(tuned).get if tuned else None
    if initial is None:
        initial = tuned(references[0]) if tuned is not None else None
        if initial is None:
            initial = ((kp[0] + kp[1]) / 2, (ki[0] + ki[1]) / 2, (kd[0] + kd[1]) / 2)
    s_kp = _slider("Kp", kp, initial[0], ".3f")
    s_ki = _slider("Ki", ki, initial[1], ".3f")
    s_kd = _slider("Kd", kd, initial[2], ".4f")
    s_ref = w.Dropdown(options=list(references), description="reference")
    s_plant = w.Dropdown(options=list(plants), description="plant")
    button = w.Button(description="set tuned gains", disabled=tuned is None,
                      tooltip="set the sliders to the tuned gains for the selected reference")

    def _set_tuned(_):
        gains = tuned(s_ref.value)
        if gains is not None:
            s_kp.value, s_ki.value, s_kd.value = (_on_grid(g, spec) for g, spec in zip(gains, (kp, ki, kd)))

    button.on_click(_set_tuned)
    out = w.interactive_output(callback, {"Kp": s_kp, "Ki": s_ki, "Kd": s_kd,
                                          "reference": s_ref, "plant": s_plant})
    for part, widget in (("reference", s_ref), ("plant", s_plant), ("button", button), ("output", out)):
        widget.add_class(DOM_CLASSES[part])
    panel = w.VBox([w.HBox([s_kp, s_ki, s_kd]), w.HBox([s_ref, s_plant, button]), out])
    panel.add_class(DOM_CLASSES["panel"])
    panel.set_tuned = _set_tuned  # lets a test or a headless run press the button
    panel.sliders = (s_kp, s_ki, s_kd, s_ref, s_plant)
    return panel


def readout_line(label, table, which=None, position_unit=None, command_unit=None):
    """One readout line of a table's first gain set: ``"label: ISE 0.2315 cm² s, peak |u| 1.10 V"``.

    Parameters
    ----------
    label : str
        The line's label (before ``": "``).
    table : Criteria
        E.g. ``response.criteria()`` or :func:`ehatools.evaluate_criteria` of one gain set.
    which : sequence of str, optional
        Criteria to print, in order (:meth:`~ehatools.criteria.Criteria.lookup` names; missing ones
        are left out); default every criterion of ``table``.
    position_unit : str, optional
        Default ``table.position_unit``.
    command_unit : str, optional
        Default ``table.command_unit`` (V on the emulator, an identified model's input unit).

    Returns
    -------
    str
        Each criterion as ``<label> <value> <unit>`` with :data:`DIGITS` decimals, the reference kind
        of the table's run left out of the labels; a load criterion of a table computed with a
        load step (``settings["load"]``) says it: ``load IAE 2.050 cm s (1 V load)``.

    Raises
    ------
    ValueError
        ``table`` is not a Criteria.
    """
    if not isinstance(table, Criteria):
        raise ValueError(f"readout_line({label!r}): need a Criteria, got {type(table).__name__}")
    pu = table.position_unit if position_unit is None else position_unit
    command_unit = table.command_unit if command_unit is None else command_unit
    names = [n for n in (table.names if which is None else (table.lookup(k) for k in which)) if n is not None]
    load = table.settings.get("load")
    parts = []
    for name in names:
        prefix, rest = split_kind(name)
        unit = criterion_unit(name, pu, command_unit)
        value = float(np.ravel(table[name])[0])
        text = f"{criterion_label(name, table.kind, unit=False)} {value:.{DIGITS.get(rest, 3)}f}"
        text += f" {unit}" if unit else ""
        if prefix == "load" and load is not None and table.kind != "load":
            text += f" ({load:g} {command_unit} load)"
        parts.append(text)
    return f"{label}: " + ", ".join(parts)


def gain_panel(simulators, criteria=None, kp=(0.1, 1.5, 0.001), ki=(0.0, 0.2, 0.001), kd=(0.0, 0.02, 0.0001),
               references=("step", "sine"), combined=None, tuned=None, initial=None, u_limits=None,
               readout=READOUT, position_unit=None, command_unit=None):
    """Gain sliders over named simulators: the overlay of their responses and one readout line each.

    Parameters
    ----------
    simulators : dict of str -> callable
        ``name -> f(gains, reference) -> Response``, gains of shape (1, 3) [V/cm, V/(cm s), V s/cm];
        the plant picker offers the names.
    criteria : dict of str -> callable, optional
        ``label -> f(gains) -> Criteria`` (e.g. the model's Ms and margins), printed after the
        simulators' lines, every criterion of the table in its order.
    kp, ki, kd : tuple of float
        ``(low, high, step)`` of each slider, in the gain's unit.
    references : sequence of str
        The reference picker's choices, passed to the simulators.
    combined : str, optional
        Label of a first plant choice that runs every simulator (offered with two or more).
    tuned, initial
        As :func:`gain_sliders`.
    u_limits : (float, float), optional
        Command limits drawn [command unit].
    readout : sequence of str
        The criteria of a simulator's line (:data:`READOUT`; :func:`readout_line`).
    position_unit : str, optional
        Unit of the positions in the figure and the readouts; default the first response's.
    command_unit : str, optional
        Unit of the command in the figure and the readouts; default the first response's (the
        figure) and each table's own (the readouts).

    Returns
    -------
    ipywidgets.VBox
        :func:`gain_sliders`' panel; ``panel.show(Kp, Ki, Kd, reference, plant)`` is the function
        it drives (it draws, prints and returns ``{simulator name: Response}``).

    Raises
    ------
    ValueError
        No simulators, one that is not callable, a ``combined`` label that names a simulator, a
        criteria function that is not callable; when shown, a simulator that returns no Response
        or a criteria function that returns no Criteria.
    """
    import matplotlib.pyplot as plt

    from ..plots import plot_overlay

    if not isinstance(simulators, dict) or not simulators:
        raise ValueError("gain_panel: simulators must be a non-empty dict name -> f(gains, reference) -> Response")
    criteria = {} if criteria is None else criteria
    for where, funcs in (("simulators", simulators), ("criteria", criteria)):
        if not isinstance(funcs, dict):
            raise ValueError(f"gain_panel: {where} must be a dict label -> function, got {type(funcs).__name__}")
        bad = [k for k, f in funcs.items() if not callable(f)]
        if bad:
            raise ValueError(f"gain_panel: {where}[{bad[0]!r}] is not callable")
    if combined is not None and combined in simulators:
        raise ValueError(f"gain_panel: combined = {combined!r} is also a simulator's name")
    plants = list(simulators)
    if combined is not None and len(simulators) > 1:
        plants.insert(0, combined)

    def show(Kp, Ki, Kd, reference=references[0], plant=plants[0]):
        if plant not in plants:
            raise ValueError(f"gain_panel: plant {plant!r} is not one of {plants}")
        gains = np.array([[Kp, Ki, Kd]], dtype=float)
        names = list(simulators) if plant == combined else [plant]
        runs = {}
        for name in names:
            runs[name] = simulators[name](gains, reference)
            if not isinstance(runs[name], Response):
                raise ValueError(f"gain_panel: simulator {name!r} returned a {type(runs[name]).__name__}, "
                                 "not a Response")
        first = runs[names[0]]
        pu = first.position_unit if position_unit is None else position_unit
        r = None if first.r is None else np.asarray(first.r, dtype=float).reshape(-1, first.n_samples)[0]
        plot_overlay(first.t, {k: np.asarray(v.y).reshape(-1, v.n_samples)[0] for k, v in runs.items()}, r=r,
                     u={k: np.asarray(v.u).reshape(-1, v.n_samples)[0] for k, v in runs.items() if v.u is not None},
                     position_unit=pu, u_limits=u_limits,
                     command_unit=first.command_unit if command_unit is None else command_unit)
        plt.show()
        for name, res in runs.items():
            print(readout_line(f"{name}, {reference}", res.criteria(), readout, pu, command_unit))
        for label, f in criteria.items():
            table = f(gains)
            if not isinstance(table, Criteria):
                raise ValueError(f"gain_panel: criteria[{label!r}] returned a {type(table).__name__}, not a Criteria")
            print(readout_line(label, table, None, pu, command_unit))
        return runs

    panel = gain_sliders(show, kp=kp, ki=ki, kd=kd, references=references, plants=plants, tuned=tuned,
                         initial=initial)
    panel.show = show
    return panel
