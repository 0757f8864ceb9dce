"""Tests of ehatools.plots: every helper returns its axes, labelled with units; bad input raises."""

from pathlib import Path

import matplotlib
import numpy as np
import pytest

from ehatools import paper
from ehatools.arxmodel import arx
from ehatools.closedloop import simulate_batch, sweep
from ehatools.iodata import read_csv
from ehatools.metrics import relative_errors
from ehatools.plots import (plot_compare, plot_io, plot_ise_maps, plot_overlay, plot_parity, plot_pzmap,
                            plot_resid, plot_response)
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


def test_plot_overlay():
    b = simulate_batch(G, GAINS, "sine", amplitude=2.0)
    y = {"simulation": b.y[0], "experiment": b.y[1]}
    ax = plot_overlay(b.t, y, r=b.r, u={"simulation": b.u[0], "experiment": b.u[1]})
    assert ax.shape == (2,) and ax[0].figure is ax[1].figure
    assert ax[0].get_ylabel() == "position [cm]" and ax[1].get_ylabel() == "command [V]"
    assert ax[1].get_xlabel() == "time [s]"
    assert [t.get_text() for t in ax[0].get_legend().get_texts()] == ["reference", "simulation", "experiment"]
    np.testing.assert_array_equal(ax[0].lines[1].get_ydata(), b.y[0])
    limits = sorted(ln.get_ydata()[0] for ln in ax[1].lines if ln.get_linestyle() == "--")
    assert limits == [-10.0, 10.0]                           # the +-10 V valve limits, dashed
    # given axes are used; the command panel may show a subset of the responses
    fig, given = plt.subplots(2, 1)
    out = plot_overlay(b.t, y, u={"experiment": b.u[1]}, ax=given, position_unit="mm")
    assert out[0] is given[0] and out[0].get_ylabel() == "position [mm]"
    with pytest.raises(ValueError, match=r"responses\['experiment'\].*\(200,\)"):
        plot_overlay(b.t, {"simulation": b.y[0], "experiment": b.y[1][:-1]})
    with pytest.raises(ValueError, match=r"u\['simulation'\]"):
        plot_overlay(b.t, y, u={"simulation": b.u[0][:10]})
    with pytest.raises(ValueError, match="r has shape"):
        plot_overlay(b.t, y, r=b.r[:-3])
    with pytest.raises(ValueError, match="not in responses"):
        plot_overlay(b.t, y, u={"rig": b.u[0]})
    with pytest.raises(ValueError, match="non-empty"):
        plot_overlay(b.t, {})
    with pytest.raises(ValueError, match="u_limits must be"):
        plot_overlay(b.t, y, u_limits="rig")


def test_plot_overlay_draws_the_valves_limits_only_on_a_command_in_volts():
    b = simulate_batch(G, GAINS)
    dashed = lambda ax: sorted(ln.get_ydata()[0] for ln in ax[1].lines if ln.get_linestyle() == "--")
    assert dashed(plot_overlay(b.t, {"a": b.y[0]})) == [-10.0, 10.0]
    ax = plot_overlay(b.t, {"a": b.y[0]}, command_unit="mA")
    assert dashed(ax) == [] and ax[1].get_ylabel() == "command [mA]"
    assert dashed(plot_overlay(b.t, {"a": b.y[0]}, command_unit="mA", u_limits=(-4, 20))) == [-4, 20]
    plt.close("all")


def test_plot_parity():
    actual = np.array([1.0, 2.0, 4.0, 10.0])
    predicted = np.array([1.1, 1.9, 4.0, 12.0])
    ax = plot_parity(predicted, actual)
    err = relative_errors(predicted, actual)
    assert ax.get_xlabel() == "simulated ISE [cm² s]" and ax.get_ylabel() == "predicted ISE [cm² s]"
    assert f"max {100 * err.max:.3g} %" in ax.get_title() and f"mean {100 * err.mean:.3g} %" in ax.get_title()
    assert "max 20 %" in ax.get_title()                     # |12 - 10| / 10
    np.testing.assert_array_equal(ax.collections[0].get_offsets(), np.column_stack([actual, predicted]))
    line = ax.lines[0]                                       # the y = x line spans all points
    np.testing.assert_array_equal(line.get_xdata(), line.get_ydata())
    assert line.get_xdata()[0] == 1.0 and line.get_xdata()[-1] == 12.0
    fig, given = plt.subplots()
    out = plot_parity(predicted, actual, ax=given, log=True, label="IAE", unit="cm s")
    assert out is given and out.get_xscale() == "log" and out.get_yscale() == "log"
    assert out.get_ylabel() == "predicted IAE [cm s]"
    with pytest.raises(ValueError, match="lengths"):
        plot_parity(predicted[:3], actual)
    with pytest.raises(ValueError, match="actual"):
        plot_parity(predicted, [1.0, 0.0, 4.0, 10.0])
    with pytest.raises(ValueError, match="log=True"):
        plot_parity([-1.0, 2.0], [1.0, 2.0], log=True)


def test_every_helper_draws_on_given_axes_passed_as_ax():
    """The convention: plot_xxx(..., ax=None) creates a figure, ax=... is used and returned."""
    d = read_csv(DATA / "eha_multisine.csv")[:300]
    m = arx(d, 3, 3, 1)
    _, two = plt.subplots(2, 1)
    assert list(plot_io(d, ax=two)) == list(two)
    _, two = plt.subplots(2, 1)
    assert list(plot_resid(resid(m, d), ax=two)) == list(two)
    _, ki = plt.subplots(1, 2)
    assert list(plot_ise_maps(sweep(G, paper.D), paper.D, ax=ki)) == list(ki)
    with pytest.raises(ValueError, match="need 2 axes"):
        plot_ise_maps(sweep(G, paper.D), paper.D, ax=ki[:1])
    _, one = plt.subplots()
    assert plot_compare(compare(m, d), ax=one) is one


def test_plot_loop_marks_agree_with_margins():
    """plot_loop's GM, PM and Ms come from python-control; they agree with eha.margins to the printed digits."""
    import re

    import matplotlib.pyplot as plt

    import ehatools as eha

    data = eha.load_record(eha.record.SHIPPED_RECORD)
    model = eha.identify(data, (3, 3, 1), (1, 1001)).model
    for g in ([4.844, 0.0, 0.00667], [0.968, 0.04, 0.0091], [3.0, 0.5, 0.05], [1.0, 0.0, 0.0]):
        ax = eha.plot_loop(model, g)
        labels = " ".join(t.get_text() for a in ax if a.get_legend() for t in a.get_legend().get_texts())
        m = eha.loop_margins(model, [g])
        assert float(re.search(r"GM ([\d.]+)", labels).group(1)) == pytest.approx(m.gain_margin[0], abs=0.006)
        assert float(re.search(r"PM ([\d.]+)", labels).group(1)) == pytest.approx(m.phase_margin[0], abs=0.06)
        assert float(re.search(r"Ms ([\d.]+)", labels).group(1)) == pytest.approx(m.Ms[0], abs=0.006)
        assert len(ax) == 3 and ax[2].get_ylabel() == "magnitude"
        plt.close("all")
    with pytest.raises(ValueError, match="one set"):
        eha.plot_loop(model, [[1.0, 0.0, 0.0], [2.0, 0.0, 0.0]])


def test_plot_convergence_draws_when_no_run_was_feasible():
    from ehatools.plots import plot_convergence

    # every tuner infeasible to the end and no finite reference: a log y axis would raise at draw time
    ax = plot_convergence({"tune_adaptive": np.full(12, np.inf), "random search": np.full(12, np.inf)},
                          reference=np.inf, ylabel=("best feasible step ISE", "mm² s"))
    ax.figure.canvas.draw()
    assert ax.get_yscale() == "linear" and ax.get_xscale() == "log"
    assert "no feasible run" in ax.texts[0].get_text() and ax.get_ylabel() == "best feasible step ISE [mm² s]"
    plt.close(ax.figure)
    # nothing feasible beside a finite target (the shared y axis of notebook 07's two panels)
    fig, axs = plt.subplots(1, 2, sharey=True)
    plot_convergence({"tune_adaptive": np.full(12, np.inf)}, ax=axs[0], reference=1.0, step=True)
    plot_convergence({"random search": np.linspace(2.0, 1.1, 12)}, ax=axs[1], reference=1.0)
    fig.canvas.draw()
    assert axs[0].get_xlim() == (1.0, 12.0) and axs[0].get_yscale() == "log"
    plt.close(fig)
    # a trace that becomes feasible after 3 experiments: log y, its infeasible start left out
    trace = np.r_[np.inf, np.inf, np.inf, 2.0, 1.5, 1.5]
    ax = plot_convergence({"Steps 1-7": trace}, reference=1.2, step=True)
    ax.figure.canvas.draw()
    assert ax.get_yscale() == "log" and not ax.texts
    assert np.isnan(ax.lines[0].get_ydata()[:3]).all()
    plt.close(ax.figure)
