"""Tests of ehatools.closedloop against python-control and plain scalar loops."""

import control as ct
import numpy as np
import pytest

from ehatools import paper
from ehatools.closedloop import make_reference, simulate_batch, sweep
from ehatools.loopalgebra import closed_loop_poles, schur_stable
from ehatools.pid import PID

G = paper.eq18_tf()
TS = paper.TS
GAINS = np.array([[0.709, 0.07, 0.0091], [0.968, 0.04, 0.0091], [0.5, 0.05, 0.0001],
                  [1.2, 0.3, 0.02], [0.3, 0.0, 0.0]])


@pytest.mark.parametrize("reference", ["step", "sine"])
@pytest.mark.parametrize("derivative,N", [("backward", None), ("filtered", 12.0), ("filtered", 30.0)])
@pytest.mark.parametrize("method", ["auto", "loop"])
def test_batch_equals_python_control(reference, derivative, N, method):
    res = simulate_batch(G, GAINS, reference=reference, duration=10.0, derivative=derivative, N=N,
                         method=method, frequency=0.2, amplitude=2.0)
    t = np.arange(200) * TS
    r = make_reference(reference, t, amplitude=2.0, frequency=0.2)
    np.testing.assert_allclose(res.r, r)
    for i, g in enumerate(GAINS):
        C = PID(*g, TS, derivative, N).to_tf()
        _, y = ct.forced_response(ct.feedback(C * G, 1), T=t, U=r)
        _, u = ct.forced_response(ct.feedback(C, G), T=t, U=r)
        np.testing.assert_allclose(res.y[i], y, atol=1e-9)
        np.testing.assert_allclose(res.u[i], u, atol=1e-9)
        np.testing.assert_allclose(res.e[i], r - y, atol=1e-9)
        assert res.ise[i] == pytest.approx(np.sum((r - y) ** 2) * TS, rel=1e-9, abs=1e-12)
    assert res.stable.all()


def test_unstable_loops_flagged_without_warnings():
    gains = np.array([[0.7, 0.07, 0.0091], [5.0, 0.0, 0.0], [200.0, 50.0, 3.0]])
    res = simulate_batch(G, gains, "step", duration=20.0)
    np.testing.assert_array_equal(res.stable, [True, False, False])
    assert np.isfinite(res.ise[0]) and np.isinf(res.ise[1:]).all()
    assert np.isnan(res.step.rise_time[1:]).all()
    poles = closed_loop_poles(G, gains)
    np.testing.assert_array_equal(np.abs(poles).max(axis=1) < 1, res.stable)
    # diverging rows are shown up to the divergence bound, then NaN
    for i in (1, 2):
        bad = np.isnan(res.y[i])
        assert bad.any() and not bad[0] and np.all(bad[np.argmax(bad):])
        assert np.nanmax(np.abs(res.y[i])) <= 1e12
    assert np.argmax(np.isnan(res.y[2])) < np.argmax(np.isnan(res.y[1]))
    assert np.isfinite(res.y[0]).all()
    # also with saturation (loop path)
    res_sat = simulate_batch(G, gains, "step", duration=20.0, u_limits=(-10, 10))
    assert res_sat.stable[0] and not res_sat.stable[1:].any()
    s = sweep(G, gains)
    assert s.best_index("step_ise") == 0 and np.isinf(s["step_ise"][1:]).all()


def test_schur_stable_against_roots():
    rng = np.random.default_rng(0)
    P = np.column_stack([np.ones(400), rng.uniform(-1.5, 1.5, (400, 5))])
    expect = np.array([np.abs(np.roots(p)).max() < 1 for p in P])
    np.testing.assert_array_equal(schur_stable(P), expect)
    assert 0 < expect.sum() < 400


def _plain_loop(g, r, lo, hi, clamp):
    """Scalar unity-feedback loop, eq. (18) difference equation, backward-derivative PID, saturation."""
    kp, ki, kd = g
    a, b = paper.A, paper.B
    y = np.zeros(r.size + 3)
    u = np.zeros(r.size + 3)
    xi = e_prev = 0.0
    for k in range(r.size):
        j = k + 3
        y[j] = -a[1] * y[j - 1] - a[2] * y[j - 2] - a[3] * y[j - 3] + b[1] * u[j - 1] + b[2] * u[j - 2] + b[3] * u[j - 3]
        e = r[k] - y[j]
        v = kp * e + xi + kd * (e - e_prev) / TS
        u[j] = min(max(v, lo), hi)
        if not (clamp and ((v > hi and ki * e > 0) or (v < lo and ki * e < 0))):
            xi += ki * TS * e
        e_prev = e
    return y[3:], u[3:]


def test_saturation_clamping_against_plain_loop():
    g = np.array([[0.968, 0.5, 0.0091], [0.709, 0.07, 0.0091]])
    res = simulate_batch(G, g, "step", amplitude=40.0, duration=15.0, u_limits=(-10.0, 10.0))
    r = res.r
    for i in range(2):
        y, u = _plain_loop(g[i], r, -10.0, 10.0, clamp=True)
        np.testing.assert_allclose(res.y[i], y, atol=1e-9)
        np.testing.assert_allclose(res.u[i], u, atol=1e-9)
    assert res.u.max() == 10.0                               # it did saturate
    y_wind, _ = _plain_loop(g[0], r, -10.0, 10.0, clamp=False)
    over_clamp = res.y[0].max() / 40.0 - 1
    over_wind = y_wind.max() / 40.0 - 1
    assert over_wind > 2 * over_clamp and over_wind > 0.05  # clamping removes most of the windup overshoot


def test_reference_and_input_checks():
    t = np.arange(10) * TS
    np.testing.assert_allclose(make_reference("step", t, 3.0), 3.0)
    np.testing.assert_allclose(make_reference("sine", t, 2.0, frequency=1.0), 2 * np.sin(2 * np.pi * t))
    with pytest.raises(ValueError, match="kind"):
        make_reference("ramp", t)
    with pytest.raises(ValueError, match="duration"):
        simulate_batch(G, GAINS, duration=1.01)
    with pytest.raises(ValueError, match="strictly proper"):
        simulate_batch(ct.tf([1, 0.5], [1, -0.5], TS), GAINS)
    with pytest.raises(ValueError, match="discrete"):
        simulate_batch(ct.tf([1], [1, 1]), GAINS)

    class Model:  # duck-typed plant, e.g. an ARXModel
        def to_tf(self):
            return G
    np.testing.assert_allclose(simulate_batch(Model(), GAINS).ise, simulate_batch(G, GAINS).ise)


def test_sweep_result():
    res = sweep(G, paper.D)
    assert res.gains.shape == (540, 3) and res["step_ise"].shape == (540,)
    np.testing.assert_array_equal(res.gains, paper.D.gains)
    i = res.best_index("step_ise")
    assert res["step_ise"][i] == res["step_ise"].min() and np.array_equal(res.best("step_ise"), paper.D.gains[i])
    one = simulate_batch(G, paper.D.gains[[i, 17]], keep=False)
    np.testing.assert_allclose(one.ise, res["step_ise"][[i, 17]], rtol=1e-12)
    np.testing.assert_array_equal(one.criteria()["step_ise"], res["step_ise"][[i, 17]])
    df = res.to_frame()
    assert len(df) == 540 and "step_ise [cm² s]" in df and res.settings["elapsed"] > 0
    sine = sweep(G, paper.D, "sine")
    assert "rise_time" in res and "rise_time" not in sine and sine.names[0] == "sine_ise"
    # a constrained pick: the least ISE among the gain sets with overshoot <= 2 %
    j = res.best_index("step_ise", {"overshoot": 2.0})
    ok = res.feasible({"overshoot": 2.0})
    assert ok[j] and res["step_ise"][j] == res["step_ise"][ok].min() and res["overshoot"][i] > 2.0
    with pytest.raises(ValueError, match="no gain set of 540 meets"):
        res.best("step_ise", {"overshoot": 0.0})
    with pytest.raises(ValueError, match="'Ms' is not in this table"):
        res.feasible({"Ms": 1.6})


def test_non_finite_reference_and_horizon_raise_naming_them():
    """A NaN reference would otherwise give a "stable" loop with ISE = inf and NaN outputs."""
    t = np.arange(200) * TS
    r = np.ones(200)
    r[50] = np.nan
    with pytest.raises(ValueError, match=r"reference array: sample 50 is not finite"):
        simulate_batch(G, GAINS, reference=r)
    for name, kw in [("amplitude", dict(amplitude=np.nan)), ("amplitude", dict(amplitude=np.inf)),
                     ("frequency", dict(frequency=np.nan)), ("phase", dict(phase=np.inf))]:
        with pytest.raises(ValueError, match=f"reference {name} must be finite"):
            simulate_batch(G, GAINS, "sine", **kw)
    with pytest.raises(ValueError, match="offset"):
        make_reference("step", t, offset=np.nan)
    for bad in (np.nan, np.inf, -1.0, 0.0):
        with pytest.raises(ValueError, match="duration"):
            sweep(G, GAINS, duration=bad)


def test_batch_equals_python_control_on_an_identified_arx_model_with_delay():
    """A real ARXModel with nk = 3 and nb + nk - 1 > na (dryer.dat, MATLAB's [2 2 3]), not only eq. (18)."""
    from pathlib import Path

    from ehatools.arxmodel import arx
    from ehatools.iodata import IOData

    raw = np.loadtxt(Path(__file__).resolve().parents[1] / "data" / "dryer.dat")
    m = arx(IOData(raw[:, 0], raw[:, 1], 0.08)[:300].detrend(), 2, 2, 3)
    gains = np.array([[0.5, 0.5, 0.0], [1.0, 1.0, 0.01], [0.2, 2.0, 0.0]])
    Gm = m.to_tf()
    for reference in ("step", "sine"):
        res = simulate_batch(m, gains, reference=reference, duration=8.0, frequency=0.3)
        assert res.stable.all()
        t = np.arange(100) * m.Ts
        for i, g in enumerate(gains):
            C = PID(*g, m.Ts).to_tf()
            _, y = ct.forced_response(ct.feedback(C * Gm, 1), T=t, U=res.r)
            np.testing.assert_allclose(res.y[i], y, atol=1e-9)
            assert res.ise[i] == pytest.approx(np.sum((res.r - y) ** 2) * m.Ts, rel=1e-9)
