"""The data's position unit reaches the sweep table and the sweep/tuning plots: no hard-coded cm."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ehatools import paper  # noqa: E402
from ehatools.closedloop import sweep  # noqa: E402
from ehatools.plots import plot_ise_maps, plot_tuning  # noqa: E402

G = paper.eq18_tf()


def test_to_frame_labels_follow_the_units():
    res = sweep(G, paper.D)
    assert "step_ise [cm² s]" in res.to_frame() and "Kp [V/cm]" in res.to_frame()
    df = sweep(_mm_model(), paper.D).to_frame()
    assert list(df.columns[:6]) == ["Kp [V/mm]", "Ki [V/(mm s)]", "Kd [V s/mm]", "step_ise [mm² s]",
                                    "step_iae [mm s]", "step_itae [mm s²]"]
    assert "steady_state_error [mm]" in df and not any("cm" in c for c in df.columns)


def test_ise_maps_and_tuning_plot_label_the_given_unit():
    res = sweep(G, paper.D)
    axes = plot_ise_maps(res, paper.D, position_unit="mm")
    labels = [a.get_xlabel() for a in axes] + [axes[0].get_ylabel()] + [a.get_title() for a in axes]
    labels += [a.get_ylabel() for a in axes[0].figure.axes if a not in list(axes)]     # the colour bar
    assert all("cm" not in s for s in labels) and "Kp [V/mm]" in labels and "Kd [V s/mm]" in labels
    assert any(s == "log10 ISE [mm² s]" for s in labels)
    plt.close("all")

    class _Round:
        def __init__(self, i):
            self.index, self.verified, self.predicted, self.train_best_ise = i, 1.0 / i, 1.1 / i, 1.2 / i

    class _Result:
        info = {"rounds": [_Round(1), _Round(2)]}

    assert plot_tuning(_Result(), position_unit="mm").get_ylabel() == "ISE [mm² s]"
    plt.close("all")


def _mm_model():
    """Eq. (18) as an ARX model whose output is in mm (the criteria's units must follow it)."""
    import dataclasses

    import ehatools as eha

    m = eha.arx(eha.read_csv(__import__("os").path.join(__import__("os").path.dirname(__file__), "..", "data",
                                                        "eha_multisine.csv"))[:1001], 3, 3, 1)
    return dataclasses.replace(m, output_unit="mm")


def test_criteria_and_sweep_tables_take_the_plant_unit():
    import ehatools as eha
    from ehatools.criteria import criterion_unit

    model = _mm_model()
    g = [[0.968, 0.04, 0.0091]]
    c = eha.evaluate_criteria(model, g, which=["step_ise", "step_itae", "noise_gain", "Ms"])
    cols = list(c.to_frame().columns)
    assert cols == ["Kp [V/mm]", "Ki [V/(mm s)]", "Kd [V s/mm]", "step_ise [mm² s]", "step_itae [mm s²]",
                    "noise_gain [V/mm]", "Ms", "stable"]
    assert "noise_gain [V/mm]" in eha.loop_margins(model, g).to_frame()
    assert criterion_unit("load_iae", "m") == "m s" and criterion_unit("overshoot", "mm") == "%"
    s = sweep(model, paper.D)
    assert s.position_unit == "mm" and "step_ise [mm² s]" in s.to_frame()
    # the default plant keeps cm
    assert "step_ise [cm² s]" in eha.evaluate_criteria(G, g, which="step_ise").to_frame()


def test_pareto_label_follows_the_unit():
    from ehatools.plots import plot_pareto

    ax = plot_pareto([1.2, 1.5], [0.2, 0.1], position_unit="mm")
    assert ax.get_ylabel() == "step ISE [mm² s]"
    plt.close("all")


def test_criterion_labels_and_command_unit():
    import pytest

    from ehatools.criteria import criterion_label, criterion_unit

    assert criterion_label("step_ise") == "step ISE [cm² s]"
    assert criterion_label("step_ise", kind="step") == "ISE [cm² s]"
    assert criterion_label("load_iae", kind="step", position_unit="mm") == "load IAE [mm s]"
    assert criterion_label("gain_margin") == "GM" and criterion_label("phase_margin", unit=False) == "PM"
    assert criterion_label("sine_peak_u", kind="sine", command_unit="mA") == "peak |u| [mA]"
    assert criterion_unit("noise_gain", "mm", "mA") == "mA/mm"
    with pytest.raises(ValueError, match="unknown criterion 'bogus'"):
        criterion_label("bogus")


def test_to_frame_selects_labels_and_join():
    import ehatools as eha
    from ehatools.record import SHIPPED_RECORD

    model = eha.identify(eha.load_record(SHIPPED_RECORD), (3, 3, 1), (1, 1001)).model
    import pytest

    g = np.array([[1.0, 0.05, 0.0], [2.0, 0.0, 0.01]])
    step = eha.simulate_batch(model, g, reference="step", duration=5.0).criteria()
    sine = eha.simulate_batch(model, g, reference="sine", duration=5.0).criteria()
    f = step.to_frame(which=("ise", "overshoot"), labels=True, command_unit="mA")
    assert list(f.columns) == ["Kp [mA/cm]", "Ki [mA/(cm s)]", "Kd [mA s/cm]", "ISE [cm² s]", "overshoot [%]", "stable"]
    assert f["ISE [cm² s]"].tolist() == step["step_ise"].tolist()
    both = step.join(sine)
    assert both.kind is None and both["sine_ise"].tolist() == sine["sine_ise"].tolist()
    cols = list(both.to_frame(which=("step_ise", "sine_ise", "peak_u"), labels=True, with_gains=False).columns)
    assert cols == ["step ISE [cm² s]", "sine ISE [cm² s]", "peak |u| [V]", "stable"]
    assert step.lookup("ise") == "step_ise" and sine.lookup("peak_u") == "sine_peak_u" and sine.lookup("rise_time") is None
    with pytest.raises(ValueError, match="criterion 'rise_time' is not in this table"):
        sine.to_frame(which=("ise", "rise_time"))
    with pytest.raises(ValueError, match="criterion 'step_ise' of table 0 is already in the table"):
        step.join(step)
    other = eha.simulate_batch(model, g[:1], reference="sine", duration=5.0).criteria()
    with pytest.raises(ValueError, match="table 0 is not of the same gain sets"):
        step.join(other)
    with pytest.raises(ValueError, match="argument 0 is a dict"):
        step.join({})
