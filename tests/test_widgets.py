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
