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
    assert "ISE [cm² s]" in res.to_frame() and "Kp [V/cm]" in res.to_frame()
    df = res.to_frame(position_unit="mm", input_unit="%")
    assert list(df.columns[:7]) == ["Kp [%/mm]", "Ki [%/(mm s)]", "Kd [% s/mm]", "ISE [mm² s]", "IAE [mm s]",
                                    "ITAE [mm s²]", "stable"]
    assert "steady-state error [mm]" in df and not any("cm" in c for c in df.columns)
    np.testing.assert_array_equal(df["ISE [mm² s]"], res.ise)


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
        rounds = [_Round(1), _Round(2)]

    assert plot_tuning(_Result(), position_unit="mm").get_ylabel() == "ISE [mm² s]"
    plt.close("all")
