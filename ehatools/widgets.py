"""Interactive gain sliders (ipywidgets) for the workbook.

The sliders only *call* a plain function ``callback(Kp, Ki, Kd, reference, plant)``
that the notebook defines and also calls directly, so that a headless run
executes exactly the body the sliders drive (the pattern of jckantor/CBE30338).
All sliders use ``continuous_update=False``: a closed-loop run on the emulator
is slower than a drag.

A gain is put on its slider's grid (``low + k step``, clipped to the range), the
initial and the tuned gains too: a slider holds the value its readout shows, and a
run from the panel can be repeated from the numbers on the screen.

Each control carries a CSS class of its own (:data:`DOM_CLASSES`), the stable
hooks by which the browser test (``tests/test_browser.py``) finds them in a page.
"""

from __future__ import annotations

import math

__all__ = ["gain_sliders", "DOM_CLASSES"]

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
