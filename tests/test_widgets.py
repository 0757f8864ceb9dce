"""The gain sliders drive a plain callback; the button sets the tuned gains."""

import pytest

from ehatools.widgets import gain_sliders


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
    from ehatools.widgets import DOM_CLASSES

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
