"""Tests of ehatools.plots: every helper returns its axes, labelled with units; bad input raises."""

from pathlib import Path

import matplotlib
import numpy as np
import pytest

from ehatools import paper
from ehatools.arx import arx
from ehatools.closedloop import simulate_batch, sweep
from ehatools.iodata import read_csv
from ehatools.plots import plot_compare, plot_io, plot_ise_maps, plot_pzmap, plot_resid, plot_response
from ehatools.validation import compare, resid

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

DATA = Path(__file__).resolve().parents[1] / "data"
G = paper.eq18_tf()
GAINS = np.array([[0.709, 0.07, 0.0091], [0.968, 0.04, 0.0091]])


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def test_identification_plots_return_axes_with_units():
    d = read_csv(DATA / "eha_multisine.csv")[:300]         # u [V], y [cm]
    m = arx(d, 3, 3, 1)
    axes = plot_io(d)
    assert axes.shape == (2,) and axes[0].get_ylabel() == "y [cm]" and axes[1].get_ylabel() == "u [V]"
    assert axes[1].get_xlabel() == "time [s]"
    ax = plot_compare(compare(m, d))
    assert ax.get_ylabel() == "y [cm]" and "fit" in ax.get_legend().get_texts()[1].get_text()
    axes = plot_resid(resid(m, d))
    assert len(axes) == 2 and "lag" in axes[0].get_xlabel()
    ax = plot_pzmap([m, paper.eq18_tf()], ["estimated", "eq. (18)"])
    assert ax.get_aspect() == 1.0 and len(ax.get_legend().get_texts()) == 4
    fig, ax2 = plt.subplots()
    assert plot_pzmap(m, ax=ax2) is ax2
    with pytest.raises(ValueError, match="labels"):
        plot_pzmap([m], ["a", "b"])


def test_closed_loop_plots():
    res = sweep(G, paper.D)
    axes = plot_ise_maps(res, paper.D)
    assert len(axes) == 2 and "Kp [V/cm]" in axes[0].get_xlabel() and "Kd" in axes[0].get_ylabel()
    b = simulate_batch(G, GAINS)
    ax = plot_response(b.t, b.y, b.r, b.u, label=["a", "b"], u_limits=(-10, 10))
    assert ax[1].get_xlabel() == "time [s]" and "[V]" in ax[1].get_ylabel()
    with pytest.raises(ValueError, match="two axes"):
        plot_response(b.t, b.y, ax=[ax[0]])

