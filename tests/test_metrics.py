"""Tests of ehatools.metrics: error integrals and step metrics (vs python-control), relative errors."""

import control as ct
import numpy as np
import pytest

from ehatools import paper
from ehatools.closedloop import simulate_batch
from ehatools.metrics import error_integrals, relative_errors, step_metrics
from ehatools.pid import PID

G = paper.eq18_tf()
TS = paper.TS
GAINS = np.array([[0.709, 0.07, 0.0091], [0.968, 0.04, 0.0091], [0.5, 0.05, 0.0001],
                  [1.2, 0.3, 0.02], [0.3, 0.0, 0.0]])


def test_step_metrics_match_step_info_on_arrays_and_systems():
    res = simulate_batch(G, GAINS, "step")
    t = res.t
    sm_last = step_metrics(t, res.y)       # default final value: last sample, as step_info(y, T)
    for i, g in enumerate(GAINS):
        info = ct.step_info(res.y[i], T=t)
        cl = ct.feedback(PID(*g, TS).to_tf() * G, 1)
        info_sys = ct.step_info(cl, T=t)   # final value = dcgain
        for mine, ref in [(sm_last, info), (res.step, info_sys)]:
            np.testing.assert_allclose(mine.rise_time[i], ref["RiseTime"], atol=1e-12)
            np.testing.assert_allclose(mine.settling_time[i], ref["SettlingTime"], atol=1e-12)
            np.testing.assert_allclose(mine.overshoot[i], ref["Overshoot"], atol=1e-9)
            np.testing.assert_allclose(mine.peak[i], ref["Peak"], atol=1e-12)
            np.testing.assert_allclose(mine.final_value[i], ref["SteadyStateValue"], atol=1e-12)
    np.testing.assert_allclose(res.step.steady_state_error, 1.0 - res.y[:, -1])
    one = step_metrics(t, res.y[0])
    assert np.ndim(one.rise_time) == 0 and one.rise_time == sm_last.rise_time[0]


def test_error_integrals():
    t = np.arange(5) * 0.1
    e = np.array([[1.0, -1.0, 0.5, 0.0, 2.0], [np.inf, 0, 0, 0, 0]])
    out = error_integrals(t, e)
    assert out.ise[0] == pytest.approx((1 + 1 + 0.25 + 4) * 0.1)
    assert out.iae[0] == pytest.approx(4.5 * 0.1)
    assert out.itae[0] == pytest.approx((0.1 * 1 + 0.2 * 0.5 + 0.4 * 2) * 0.1)
    assert np.isinf([out.ise[1], out.iae[1], out.itae[1]]).all()
    assert np.isinf(error_integrals(t, np.full(5, 1e200)).ise)  # overflow handled, no warning
    with pytest.raises(ValueError, match="matching e's time axis"):
        error_integrals(t, e[:, :3])


def test_time_major_axis_gives_the_same_numbers():
    res = simulate_batch(G, GAINS, "step")
    rows, tm = step_metrics(res.t, res.y), step_metrics(res.t, res.y.T, axis=0)
    for f in ("rise_time", "settling_time", "overshoot", "peak", "final_value", "steady_state_error"):
        np.testing.assert_array_equal(getattr(tm, f), getattr(rows, f))
    a, b = error_integrals(res.t, res.e), error_integrals(res.t, res.e.T, axis=0)
    for f in ("ise", "iae", "itae"):
        np.testing.assert_allclose(getattr(b, f), getattr(a, f), rtol=1e-14)
    np.testing.assert_allclose(a.ise, res.ise, rtol=1e-14)
    with pytest.raises(ValueError, match="axis"):
        step_metrics(res.t, res.y, axis=1)
    with pytest.raises(ValueError, match="axis"):
        error_integrals(res.t, res.e, axis=2)
    with pytest.raises(ValueError, match="samples"):
        step_metrics(res.t, res.y, axis=0)                   # (n, nt) read as time-major: wrong length


def test_relative_errors():
    pred, act = np.array([1.1, 1.8, -3.0]), np.array([1.0, 2.0, -3.0])
    out = relative_errors(pred, act)
    np.testing.assert_allclose(out.per_point, [0.1, 0.1, 0.0], atol=1e-15)
    assert out.max == pytest.approx(0.1) and out.mean == pytest.approx(0.2 / 3)
    assert isinstance(out.max, float) and isinstance(out.mean, float)
    with pytest.raises(ValueError, match="lengths"):
        relative_errors([1.0, 2.0], [1.0])
    with pytest.raises(ValueError, match=r"actual\[1\] = 0.0"):
        relative_errors([1.0, 2.0], [1.0, 0.0])
    for bad in (np.nan, np.inf):
        with pytest.raises(ValueError, match=r"actual\[0\]"):
            relative_errors([1.0], [bad])
    with pytest.raises(ValueError, match=r"predicted\[0\]"):
        relative_errors([np.nan], [1.0])
    with pytest.raises(ValueError, match="no points"):
        relative_errors([], [])


def test_nrmse_is_the_compare_fit_and_refuses_bad_signals():
    import ehatools as eha

    rng = np.random.default_rng(3)
    y = rng.standard_normal(200)
    yhat = y + 0.1 * rng.standard_normal(200)
    expected = np.linalg.norm(y - yhat) / np.linalg.norm(y - y.mean())
    assert eha.nrmse(y, yhat) == pytest.approx(expected, rel=1e-15)
    assert eha.nrmse(y, y) == 0.0
    with pytest.raises(ValueError, match="equal length"):
        eha.nrmse(y, yhat[:-1])
    with pytest.raises(ValueError, match="sample 5 is not finite"):
        bad = yhat.copy(); bad[5] = np.nan; eha.nrmse(y, bad)
    with pytest.raises(ValueError, match="'pos' is constant"):
        eha.nrmse(np.ones(10), np.zeros(10), name="pos")


def test_fit_percent_is_compares_fit():
    import ehatools as eha

    from pathlib import Path

    data = eha.read_csv(Path(__file__).resolve().parents[1] / "data" / "eha_multisine.csv")
    model = eha.arx(data[:1000], 3, 3, 1)
    val = data[1000:2000]
    cmp = eha.compare(model, val)
    expected = 100 * (1 - np.linalg.norm(cmp.y - cmp.yhat) / np.linalg.norm(cmp.y - cmp.y.mean()))
    assert eha.fit_percent(cmp.y, cmp.yhat) == pytest.approx(expected, rel=1e-12)
    assert cmp.fit == pytest.approx(expected, rel=1e-12)
    assert eha.fit_percent([0.0, 1.0, 2.0], [1.0, 1.0, 1.0]) == 0.0
    with pytest.raises(ValueError, match="'pos' is constant"):
        eha.fit_percent(np.ones(10), np.zeros(10), name="pos")


def test_rowwise_integrals_do_not_depend_on_the_batch():
    """rowwise=True: a series' integrals are the same bits alone or in any batch (chunked scenario
    runs rely on it); they agree with the einsum/tensordot sums to rounding, in both time axes."""
    rng = np.random.default_rng(3)
    t = np.arange(2001) * 0.01
    e = rng.standard_normal((37, t.size))
    whole = error_integrals(t, e, rowwise=True)
    for i in (0, 17, 36):
        one = error_integrals(t, e[i:i + 1], rowwise=True)
        part = error_integrals(t, e[i:i + 5], rowwise=True)
        for name in ("ise", "iae", "itae"):
            assert getattr(whole, name)[i] == getattr(one, name)[0] == getattr(part, name)[0]
    fast = error_integrals(t, e)
    cols = error_integrals(t, e.T, axis=0, rowwise=True)
    for name in ("ise", "iae", "itae"):
        np.testing.assert_allclose(getattr(whole, name), getattr(fast, name), rtol=1e-12)
        np.testing.assert_allclose(getattr(cols, name), getattr(fast, name), rtol=1e-12)
