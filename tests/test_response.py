"""One response protocol: BatchResponse, EmulatedLoopResponse and EmulatorRun share orientation and methods."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import math

import numpy as np
import pytest

from ehatools import paper
from ehatools.closedloop import BatchResponse, simulate_batch
from ehatools.emulator import EmulatorRun, run_loop, run_open_loop
from ehatools.params import EHAParams
from ehatools.metrics import ErrorIntegrals, error_integrals
from ehatools.response import ClosedLoopResponse, Response
from ehatools.emulated_loop import EmulatedLoopResponse, run_closed_loop

P = EHAParams()
TS = 0.05
GAINS = np.array([(0.6, 0.05, 0.001), (0.9, 0.07, 0.005)])


@pytest.fixture(scope="module")
def responses():
    lin = simulate_batch(paper.eq18_tf(), GAINS, "step", duration=2.0)
    rig = run_closed_loop(GAINS, duration=2.0, seed=1)
    u = np.vstack([np.full(30, 2.0), np.full(30, -1.0), np.linspace(-3, 3, 30)])
    emu = run_open_loop(P, u, TS, noise=False, quantise=False)
    return lin, rig, emu


def test_every_run_is_a_response_in_one_orientation(responses):
    lin, rig, emu = responses
    assert isinstance(lin, BatchResponse) and isinstance(rig, EmulatedLoopResponse) and isinstance(emu, EmulatorRun)
    assert all(isinstance(x, Response) for x in responses)
    assert isinstance(lin, ClosedLoopResponse) and isinstance(rig, ClosedLoopResponse)
    for res, n in ((lin, 2), (rig, 2), (emu, 3)):
        assert (res.n_sets, res.n_samples) == (n, res.t.size)
        for name in ("y", "u"):
            assert getattr(res, name).shape == (n, res.t.size), (type(res).__name__, name)
        assert res.Ts == pytest.approx(TS)
    assert rig.run.y.shape == rig.run.x_p.shape == (2, 40)         # the raw record too: (n, N)


def test_emulator_rows_are_the_configurations():
    """A row of a batch open-loop run equals the single run of that row's command."""
    u = np.vstack([np.full(20, 3.0), np.r_[np.full(10, -2.0), np.full(10, 4.0)]])
    d = np.vstack([np.zeros(20), np.full(20, 400.0)])
    batch = run_open_loop(P, u, TS, disturbance=d, noise=False, quantise=False)
    for j in range(2):
        one = run_open_loop(P, u[j], TS, disturbance=d[j], noise=False, quantise=False)
        np.testing.assert_allclose(batch.x_p[j], one.x_p, rtol=0, atol=1e-12)
        np.testing.assert_allclose(batch.y[j], one.y, rtol=0, atol=1e-12)
    assert batch.r is None and batch.e is None and batch.integrals is None
    with pytest.raises(ValueError, match="open-loop"):
        batch.ise
    with pytest.raises(ValueError, match=r"\(2, 20\) \(configurations x samples\)"):
        run_open_loop(P, u, TS, disturbance=d.T)


def test_rig_disturbance_per_gain_set_reaches_its_row():
    """A (n, nt) disturbance is per gain set: row i equals a single run with d[i] (no hidden transpose)."""
    nt = 30
    d = np.vstack([np.zeros(nt), np.r_[np.zeros(10), np.full(nt - 10, 800.0)]])
    batch = run_closed_loop(np.vstack([GAINS[0], GAINS[0]]), duration=nt * TS, disturbance=d,
                            effects={"noise": False})
    one = run_closed_loop(GAINS[[0]], duration=nt * TS, disturbance=d[1], effects={"noise": False})
    np.testing.assert_allclose(batch.y[1], one.y[0], rtol=0, atol=1e-12)
    assert np.abs(batch.y[1] - batch.y[0]).max() > 1e-3


def test_closed_loop_record_carries_error_and_integrals(responses):
    _, rig, _ = responses
    run = rig.run
    # the reference is the 1 cm step above the operating point (a known signal), e = r - y on it,
    # and the ISE of eq. (19) summed here in plain Python (math.fsum), not by the package
    np.testing.assert_allclose(run.r - rig.operating_point, 1.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(run.e, (rig.operating_point + 1.0) - run.y, rtol=0, atol=1e-12)
    ise = [math.fsum(float(x) ** 2 for x in row) * TS for row in (1.0 - rig.y)]
    np.testing.assert_allclose(run.integrals.ise, ise, rtol=1e-9)
    np.testing.assert_allclose(run.y - rig.operating_point, rig.y, rtol=0, atol=1e-12)
    np.testing.assert_allclose(rig.ise, run.ise, rtol=1e-9)       # deviation or absolute: the same error
    closed = run_loop(lambda e: 0.5 * e, np.full(20, 16.0), TS, P, n=1)
    assert closed.e.shape == (1, 20) and closed.integrals.ise.shape == (1,)


def test_to_frame_is_long_format_with_units(responses):
    lin, rig, emu = responses
    f = lin.to_frame()
    assert len(f) == 2 * lin.n_samples
    assert list(f.columns[:6]) == ["set", "Kp [V/cm]", "Ki [V/(cm s)]", "Kd [V s/cm]", "stable", "time [s]"]
    assert {"r [cm]", "y [cm]", "u [V]", "e [cm]"} <= set(f.columns)
    for i in range(2):
        rows = f[f["set"] == i]
        np.testing.assert_array_equal(rows["y [cm]"], lin.y[i])
        np.testing.assert_array_equal(rows["time [s]"], lin.t)
        np.testing.assert_array_equal(rows["r [cm]"], lin.r)
        assert (rows["Kp [V/cm]"] == GAINS[i, 0]).all()
    pivot = f.pivot(index="set", columns="time [s]", values="u [V]").to_numpy()
    np.testing.assert_array_equal(pivot, lin.u)
    assert "x_p [cm]" in rig.to_frame().columns
    fe = emu.to_frame()
    assert {"x_p [m]", "P_L [Pa]", "u_cmd [V]"} <= set(fe.columns) and "r [cm]" not in fe.columns
    np.testing.assert_array_equal(fe[fe["set"] == 2]["x_p [m]"], emu.x_p[2])
    one = run_open_loop(P, np.full(10, 1.0), TS, noise=False)
    assert one.y.shape == (10,) and (one.to_frame()["set"] == 0).all()


def test_every_response_gives_its_criteria_table(responses):
    lin, rig, emu = responses
    for res in (lin, rig):
        c = res.criteria()
        assert c.names == ["step_ise", "step_iae", "step_itae", "overshoot", "rise_time", "settling_time",
                           "steady_state_error", "peak_u"]
        np.testing.assert_array_equal(c["step_ise"], res.ise)
        np.testing.assert_array_equal(c["peak_u"], np.abs(res.u).max(axis=1))
        np.testing.assert_array_equal(c.gains, GAINS)
        assert c.best("step_ise").tolist() == GAINS[np.argmin(res.ise)].tolist()
    c = emu.criteria()                              # open loop: no gains, only the peak command
    assert c.gains is None and c.names == ["peak_u"] and c["peak_u"].shape == (3,)
    np.testing.assert_array_equal(c["peak_u"], np.abs(emu.u).max(axis=1))
    with pytest.raises(ValueError, match="no gains"):
        c.best("peak_u")
    from ehatools.pid import PIDBank
    loop = run_loop(PIDBank(GAINS, TS), np.full(20, 16.0), TS, P, n=2)        # an emulator loop on an array r
    assert loop.criteria().names == ["array_ise", "array_iae", "array_itae", "array_peak_u"]
    quick = simulate_batch(paper.eq18_tf(), GAINS, duration=1.0, keep=False)   # u not kept, its peak is
    np.testing.assert_array_equal(quick.peak_u, simulate_batch(paper.eq18_tf(), GAINS, duration=1.0).peak_u)


def test_unkept_signals_are_refused_clearly():
    res = simulate_batch(paper.eq18_tf(), GAINS, duration=1.0, keep=False)
    assert res.n_sets == 2
    with pytest.raises(ValueError, match="keep=False"):
        res.to_frame()
    with pytest.raises(ValueError, match="keep=False"):
        res.plot()


def test_plot_draws_each_set_with_the_common_reference(responses):
    lin, rig, _ = responses
    ax = lin.plot(u_limits=(-10, 10))
    assert len(ax) == 2
    labels = [line.get_label() for line in ax[0].get_lines()]
    assert labels[0] == "reference" and labels[1:] == ["Kp=0.6, Ki=0.05, Kd=0.001", "Kp=0.9, Ki=0.07, Kd=0.005"]
    np.testing.assert_array_equal(ax[0].get_lines()[2].get_ydata(), lin.y[1])
    assert ax[0].get_ylabel() == "position [cm]" and ax[1].get_ylabel() == "command [V]"
    plt.close("all")
    ax = rig.plot(sets=1)
    assert len(ax[0].get_lines()) == 2 and len(ax[1].get_lines()) == 1
    plt.close("all")
    with pytest.raises(ValueError, match="sets must index"):
        rig.plot(sets=5)
    ax = lin.plot(labels=["tuned", "Table 2"])
    assert [line.get_label() for line in ax[0].get_lines()][1:] == ["tuned", "Table 2"]
    plt.close("all")
    with pytest.raises(ValueError, match="one label per row drawn"):
        lin.plot(sets=0, labels=["a", "b"])


def test_leading_axes_before_the_sets():
    """(..., n_sets, n_samples): a leading axis (e.g. scenarios) is indexed in the frame and the labels."""
    t = np.arange(4) * TS
    y = np.arange(2 * 3 * 4, dtype=float).reshape(2, 3, 4)
    res = ClosedLoopResponse(t=t, r=np.ones(4), y=y, u=-y, e=1 - y, gains=np.tile([1.0, 0.1, 0.01], (3, 1)),
                             integrals=error_integrals(t, 1 - y))
    assert res.set_shape == (2, 3) and res.n_sets == 3 and res.ise.shape == (2, 3)
    f = res.to_frame()
    assert list(f.columns[:2]) == ["axis0", "set"] and len(f) == 24
    rows = f[(f["axis0"] == 1) & (f["set"] == 2)]
    np.testing.assert_array_equal(rows["y [cm]"], y[1, 2])
    assert res._labels()[5].startswith("axis0 1: Kp=1")
    plt.close(res.plot(sets=[0, 5])[0].figure)


def test_response_base_needs_keywords():
    with pytest.raises(TypeError):
        Response(np.arange(3.0), None, None, None, None)
    res = Response(t=np.arange(3.0), r=None, y=np.zeros(3), u=None, e=None,
                   integrals=ErrorIntegrals(0.0, 0.0, 0.0))
    assert res.n_sets == 1 and res.ise == 0.0


def test_peak_u_is_the_largest_command_magnitude(responses):
    lin, rig, emu = responses
    # the emulator run's commands are known: 2 V, -1 V and a ramp from -3 V to 3 V
    np.testing.assert_allclose(emu.peak_u, [2.0, 1.0, 3.0], rtol=0, atol=1e-12)
    for res in (lin, rig.run):
        np.testing.assert_array_equal(res.peak_u, [max(abs(float(x)) for x in row) for row in res.u])
    # the linear batch keeps its stored peak without u (keep=False)
    bare = simulate_batch(paper.eq18_tf(), GAINS, "step", duration=2.0, keep=False)
    assert bare.u is None and np.array_equal(bare.peak_u, lin.peak_u)


def test_a_models_command_unit_reaches_the_response_its_table_and_its_figure():
    """simulate_batch on an identified model labels the command in the record's input unit (a
    headerless record: "command unit"); a transfer function such as eq. (18) keeps the valve's V."""
    from ehatools import IOData, arx
    rng = np.random.default_rng(0)
    u = rng.standard_normal(400)
    y = np.cumsum(0.02 * u)
    for unit, expected in (("mA", "mA"), ("", "command unit")):
        m = arx(IOData(u, y, 0.05, input_unit=unit, output_unit="mm"), 1, 1, 1)
        res = simulate_batch(m, [[0.5, 0.05, 0.001]], duration=2.0)
        assert res.command_unit == expected and res.position_unit == "mm"
        cols = list(res.to_frame().columns)
        assert f"u [{expected}]" in cols and f"Kp [{expected}/mm]" in cols and f"Kd [{expected} s/mm]" in cols
        ax = res.plot()
        assert ax[1].get_ylabel() == f"command [{expected}]"
        assert res.plot(command_unit="%")[1].get_ylabel() == "command [%]"
        plt.close("all")
        # the criteria tables carry it too: the response's, evaluate_criteria's and the margins'
        import ehatools as eha
        from ehatools.notebook.widgets import readout_line
        for table in (res.criteria(), eha.evaluate_criteria(m, [[0.5, 0.05, 0.001]], duration=2.0),
                      eha.loop_margins(m, [[0.5, 0.05, 0.001]]).criteria()):
            assert table.command_unit == expected and f"Kp [{expected}/mm]" in table.to_frame().columns
        line = readout_line("model", res.criteria(), which=("peak_u",))
        assert line.endswith(f" {expected}") and "V" not in line.replace("model", "")
        assert f"Kp [V/mm]" in res.criteria().to_frame(command_unit="V").columns
        units = eha.evaluator(m, "step_ise", {"peak_u": 5.0}, duration=2.0).units     # a tuner's labels
        assert units["Kp"] == f"{expected}/mm" and units["peak_u"] == expected and units["cost"] == "mm² s"
    assert simulate_batch(paper.eq18_tf(), [[0.5, 0.05, 0.001]], duration=2.0).command_unit == "V"
    bare = arx(IOData(u, y, 0.05), 1, 1, 1)                 # no units at all: the paper's cm and V
    assert simulate_batch(bare, [[0.5, 0.05, 0.001]], duration=2.0).to_frame().columns[1] == "Kp [V/cm]"
