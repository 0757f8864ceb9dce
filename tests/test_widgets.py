"""The gain sliders drive a plain callback; the button sets the tuned gains; the gain panel's readouts."""

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

import ehatools as eha  # noqa: E402
from ehatools.notebook.widgets import DIGITS, READOUT, gain_panel, gain_sliders, readout_line  # noqa: E402


def test_sliders_call_the_plain_callback_and_button_sets_tuned_gains():
    calls = []

    def cb(Kp, Ki, Kd, reference, plant):
        calls.append((Kp, Ki, Kd, reference, plant))

    panel = gain_sliders(cb, tuned={"step": (0.7, 0.07, 0.0091), "sine": (0.968, 0.04, 0.0091)},
                         initial=(0.5, 0.05, 0.001))
    s_kp, s_ki, s_kd, s_ref, s_plant = panel.sliders
    assert all(s.continuous_update is False for s in (s_kp, s_ki, s_kd))
    assert calls and calls[-1] == (0.5, 0.05, 0.001, "step", "ARX model")
    s_ref.value = "sine"
    panel.set_tuned(None)
    assert (s_kp.value, s_ki.value, s_kd.value) == pytest.approx((0.968, 0.04, 0.0091))
    assert calls[-1][3] == "sine" and calls[-1][0] == pytest.approx(0.968)


def test_bad_slider_range_and_callback_raise():
    with pytest.raises(ValueError, match="Kp slider"):
        gain_sliders(lambda *a: None, kp=(1.0, 0.5, 0.1))
    with pytest.raises(ValueError, match="callable"):
        gain_sliders(None)


def test_every_control_carries_its_dom_class():
    from ehatools.notebook.widgets import DOM_CLASSES

    panel = gain_sliders(lambda **kw: None, tuned={"step": (0.7, 0.07, 0.0091)})
    s_kp, s_ki, s_kd, s_ref, s_plant = panel.sliders
    button = panel.children[1].children[2]
    out = panel.children[2]
    parts = {"panel": panel, "Kp": s_kp, "Ki": s_ki, "Kd": s_kd, "reference": s_ref, "plant": s_plant,
             "button": button, "output": out}
    assert set(parts) == set(DOM_CLASSES)
    for part, widget in parts.items():
        assert DOM_CLASSES[part] in widget._dom_classes, part
    assert len(set(DOM_CLASSES.values())) == len(DOM_CLASSES)


def test_gains_are_put_on_the_slider_grid_so_the_readout_is_the_value():
    panel = gain_sliders(lambda **kw: None, kp=(0.1, 6.0, 0.001), ki=(0.0, 1.0, 0.001), kd=(0.0, 0.3, 0.0001),
                         tuned={"step": (4.8440196678, 0.00031, 0.0067049)}, initial=(4.8440196678, 0.00031, 7.0))
    s_kp, s_ki, s_kd, _, _ = panel.sliders
    assert (s_kp.value, s_ki.value, s_kd.value) == (4.844, 0.0, 0.3)      # on the grid; Kd clipped to its range
    assert all(float(f"{s.value:{s.readout_format}}") == s.value for s in (s_kp, s_ki, s_kd))
    panel.set_tuned(None)
    assert (s_kp.value, s_ki.value, s_kd.value) == (4.844, 0.0, 0.0067)


def test_tuned_as_a_function_runs_only_for_the_reference_the_button_asks_for():
    asked = []

    def tuned(reference):
        asked.append(reference)
        return {"step": (0.7, 0.07, 0.0091), "sine": (0.968, 0.04, 0.0091)}[reference]

    panel = gain_sliders(lambda **kw: None, tuned=tuned, initial=(1.0, 0.1, 0.01))
    s_kp, s_ki, s_kd, s_ref, _ = panel.sliders
    assert asked == []                                   # nothing tuned until the button is pressed
    s_ref.value = "sine"
    panel.set_tuned(None)
    assert asked == ["sine"] and (s_kp.value, s_ki.value, s_kd.value) == (0.968, 0.04, 0.0091)
    assert not panel.children[1].children[2].disabled
    assert gain_sliders(lambda **kw: None, tuned={}).children[1].children[2].disabled


# ----------------------------------------------------------------------------- gain_panel and its readouts


@pytest.fixture(scope="module")
def model():
    from ehatools.record import SHIPPED_RECORD

    return eha.identify(eha.load_record(SHIPPED_RECORD), (3, 3, 1), (1, 1001)).model


def _sims(model, calls=None):
    def linear(gains, reference):
        if calls is not None:
            calls.append(("linear", gains.tolist(), reference))
        return eha.simulate_batch(model, gains, reference=reference, duration=5.0, u_limits=(-10, 10))

    def stiff(gains, reference):      # a second "plant": the same model with twice the command gain
        return eha.simulate_batch(model, 2 * gains, reference=reference, duration=5.0)

    return {"linear": linear, "stiff": stiff}


def _numbers(line):
    """{label: value} of the 'name value unit' parts of a readout line."""
    out = {}
    for part in line.split(": ", 1)[1].split(", "):
        words = part.split(" ")
        k = next(i for i, w in enumerate(words) if w.replace(".", "").replace("-", "").isdigit() or w == "inf")
        out[" ".join(words[:k])] = float(words[k])
    return out


def test_panel_show_prints_each_simulators_criteria_and_the_model_line(model, capsys):
    calls = []
    crit = {"model": lambda g: eha.evaluate_criteria(model, g, ("Ms", "phase_margin", "load_iae"), load=1.0)}
    panel = gain_panel(_sims(model, calls), crit, combined="both", kp=(0.1, 4.0, 0.001))
    assert panel.sliders[4].options == ("both", "linear", "stiff")
    assert calls, "the sliders did not call the panel's function at creation"
    capsys.readouterr()
    runs = panel.show(1.2, 0.05, 0.01, reference="step", plant="both")
    lines = capsys.readouterr().out.strip().splitlines()
    assert [ln.split(":")[0] for ln in lines] == ["linear, step", "stiff, step", "model"]
    assert set(runs) == {"linear", "stiff"}
    for line, res in zip(lines, runs.values()):
        c, got = res.criteria(), _numbers(line)
        assert list(got) == ["ISE", "peak |u|", "rise time", "settling time", "overshoot"]
        for label, name in zip(got, ("step_ise", "peak_u", "rise_time", "settling_time", "overshoot")):
            base = name.removeprefix("step_")
            assert got[label] == pytest.approx(c[name][0], abs=0.51 * 10.0 ** -DIGITS[base]), label
    assert runs["stiff"].gains[0].tolist() == pytest.approx([2.4, 0.1, 0.02])       # its own run, not a copy
    m = eha.evaluate_criteria(model, [[1.2, 0.05, 0.01]], ("Ms", "phase_margin", "load_iae"), load=1.0)
    assert lines[2] == (f"model: Ms {m['Ms'][0]:.2f}, PM {m['phase_margin'][0]:.1f} deg, "
                        f"load IAE {m['load_iae'][0]:.3f} cm s (1 V load)")


def test_panel_readout_of_a_sine_run_leaves_out_the_step_metrics(model, capsys):
    panel = gain_panel(_sims(model), position_unit="mm", command_unit="command unit")
    assert panel.sliders[4].options == ("linear", "stiff")          # no combined choice asked for
    capsys.readouterr()
    res = panel.show(1.0, 0.0, 0.0, reference="sine", plant="stiff")
    line = capsys.readouterr().out.strip()
    assert set(res) == {"stiff"}
    assert line == (f"stiff, sine: ISE {res['stiff'].ise[0]:.4f} mm² s, "
                    f"peak |u| {res['stiff'].peak_u[0]:.2f} command unit")


def test_panel_figure_overlays_every_run(model):
    import matplotlib.pyplot as plt

    panel = gain_panel(_sims(model), combined="both")
    plt.close("all")
    shown = []
    orig, plt.show = plt.show, lambda: shown.append(plt.gcf())
    try:
        panel.show(1.0, 0.05, 0.0, "step", "both")
    finally:
        plt.show = orig
    ax = shown[-1].axes[0]
    assert [ln.get_label() for ln in ax.get_lines()][:3] == ["reference", "linear", "stiff"]
    assert "cm" in ax.get_ylabel()
    plt.close("all")


def test_panel_bad_input_is_named(model):
    with pytest.raises(ValueError, match="non-empty dict"):
        gain_panel({})
    with pytest.raises(ValueError, match=r"simulators\['x'\] is not callable"):
        gain_panel({"x": 3})
    with pytest.raises(ValueError, match=r"criteria\['model'\] is not callable"):
        gain_panel(_sims(model), {"model": None})
    with pytest.raises(ValueError, match="combined = 'linear' is also a simulator"):
        gain_panel(_sims(model), combined="linear")
    good = gain_panel(_sims(model))
    with pytest.raises(ValueError, match="plant 'other' is not one of"):
        good.show(1.0, 0.0, 0.0, "step", "other")
    broken = _sims(model) | {"broken": lambda g, r: {"ise": 1.0}}
    with pytest.raises(ValueError, match="simulator 'broken' returned a dict, not a Response"):
        gain_panel(broken).show(1.0, 0.0, 0.0, "step", "broken")   # the panel itself starts on 'linear'
    assert gain_panel(_sims(model)).show(1.0, 0.0, 0.0)["linear"].n_sets == 1   # defaults: first reference, plant
    with pytest.raises(ValueError, match=r"criteria\['c'\] returned a float"):
        gain_panel(_sims(model), {"c": lambda g: 1.0}).show(1.0, 0.0, 0.0, "step", "linear")


def test_readout_line_digits_units_and_missing_names(model):
    c = eha.simulate_batch(model, [[1.0, 0.05, 0.0]], reference="sine", duration=5.0).criteria()
    line = readout_line("x", c, ("ise", "rise_time", "peak_u", "itae"), position_unit="mm", command_unit="mA")
    assert line == (f"x: ISE {c['sine_ise'][0]:.4f} mm² s, peak |u| {c['sine_peak_u'][0]:.2f} mA, "
                    f"ITAE {c['sine_itae'][0]:.3f} mm s²")
    assert READOUT[0] == "ise"
    with pytest.raises(ValueError, match="need a Criteria"):
        readout_line("x", {"ise": 1.0})
