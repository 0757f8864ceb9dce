"""ehatools.margins.loop_margins and the load sweep against python-control, on eq. (18) and an ARX with nk = 3."""

import warnings
from pathlib import Path

import control as ct
import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from ehatools import paper
from ehatools.closedloop import simulate_batch, sweep
from ehatools.margins import frequency_grid, h2_norm, loop_margins
from ehatools.pid import PID, PIDBank


def _dryer():
    from ehatools.arxmodel import arx
    from ehatools.iodata import IOData

    raw = np.loadtxt(Path(__file__).resolve().parents[1] / "data" / "dryer.dat")
    return arx(IOData(raw[:, 0], raw[:, 1], 0.08)[:300].detrend(), 2, 2, 3).to_tf()


PLANTS = {
    "eq18": (paper.eq18_tf(), np.array([[0.1, 2.0], [0.0, 1.0], [0.0, 0.05]])),
    "dryer223": (_dryer(), np.array([[0.05, 2.0], [0.0, 2.0], [0.0, 0.1]])),
}
DERIVATIVES = [("backward", None), ("filtered", 10.0)]


def _random_gains(box, n, seed):
    rng = np.random.default_rng(seed)
    g = box[:, 0] + (box[:, 1] - box[:, 0]) * rng.random((n, 3))
    g[:5, 1] = 0.0      # some PD loops (the integrator's z = 1 cancels)
    return g


def _peak(sys, Ts, fun):
    """max over (0, pi/Ts] of fun(sys(e^{jwTs})) by a dense python-control frequency response and a
    bounded scalar refinement around the grid maximum."""
    w = np.unique(np.r_[np.geomspace(1e-6, 1.0, 2000), np.linspace(1e-4, np.pi / Ts, 20001)])
    v = fun(ct.frequency_response(sys, w).complex.ravel())
    i = int(np.argmax(v))
    lo, hi = w[max(i - 1, 0)], w[min(i + 1, w.size - 1)]
    res = minimize_scalar(lambda x: -fun(sys(np.exp(1j * x * Ts))), bounds=(lo, hi), method="bounded",
                          options={"xatol": 1e-12})
    return max(v[i], -res.fun)


def _reference_margins(L, Ts, wmin):
    """python-control's margins (all crossings), with the Nyquist point added when L(-1) < 0 and the
    phase crossovers restricted to w >= wmin (the range margins searches); control's selection rule."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gm, pm, sm, wpc, wgc, wms = ct.stability_margins(L, returnall=True, method="poly")
    gm, wpc = np.asarray(gm, float), np.asarray(wpc, float)
    keep = (wpc >= wmin) & (wpc < np.pi / Ts * (1 - 1e-9))
    gm, wpc = gm[keep], wpc[keep]
    Lnyq = complex(L(-1.0))
    if Lnyq.real < 0:
        gm = np.append(gm, 1 / abs(Lnyq))
        wpc = np.append(wpc, np.pi / Ts)
    GM = gm[np.argmin(np.abs(np.log(gm)))] if gm.size else np.inf
    pm = np.asarray(pm, float)
    PM = pm[np.argmin(np.abs(pm))] if pm.size else np.inf
    return GM, PM


@pytest.mark.parametrize("plant_name", list(PLANTS))
@pytest.mark.parametrize("derivative,N", DERIVATIVES)
def test_margins_against_python_control(plant_name, derivative, N):
    P, box = PLANTS[plant_name]
    Ts = P.dt
    gains = _random_gains(box, 70, seed=7)
    m = loop_margins(P, gains, derivative=derivative, N=N)
    assert m.stable.sum() >= 50
    wmin = frequency_grid(Ts)[0]
    checked = 0
    for i in np.flatnonzero(m.stable):
        C = PID(*gains[i], Ts, derivative, N).to_tf()
        L = C * P
        S = ct.feedback(1, L)
        T = ct.feedback(L, 1)
        assert m.Ms[i] == pytest.approx(_peak(S, Ts, np.abs), rel=1e-6)
        assert m.Mt[i] == pytest.approx(_peak(T, Ts, np.abs), rel=1e-6)
        # the frequencies reported are where the peaks are
        if m.w_Ms[i] > 0:
            assert abs(S(np.exp(1j * m.w_Ms[i] * Ts))) == pytest.approx(m.Ms[i], rel=1e-12)
        GM, PM = _reference_margins(L, Ts, wmin)
        if np.isinf(GM):
            assert np.isinf(m.gain_margin[i])
        else:
            assert m.gain_margin[i] == pytest.approx(GM, rel=1e-3)
        assert m.phase_margin[i] == pytest.approx(PM, rel=1e-3)
        if np.isfinite(m.w_gc[i]):
            assert abs(L(np.exp(1j * m.w_gc[i] * Ts))) == pytest.approx(1.0, rel=1e-6)
        checked += 1
    assert checked >= 50


@pytest.mark.parametrize("plant_name", list(PLANTS))
@pytest.mark.parametrize("derivative,N", DERIVATIVES)
def test_noise_gain_against_impulse_response(plant_name, derivative, N):
    P, box = PLANTS[plant_name]
    Ts = P.dt
    gains = _random_gains(box, 60, seed=11)
    m = loop_margins(P, gains, derivative=derivative, N=N)
    for i in np.flatnonzero(m.stable)[:50]:
        C = PID(*gains[i], Ts, derivative, N).to_tf()
        Q = -ct.feedback(C, P)                  # noise at y -> u:  -C/(1 + C P)
        rho = np.max(np.abs(ct.poles(ct.feedback(C * P, 1))))
        nt = int(min(60000, max(2000, np.log(1e-18) / np.log(max(rho, 1e-3)))))
        _, h = ct.impulse_response(Q, T=np.arange(nt) * Ts)
        ref = np.sqrt(np.sum((np.ravel(h) * Ts) ** 2))   # python-control scales discrete impulses by 1/dt
        assert m.noise_gain[i] == pytest.approx(ref, rel=1e-6)
    assert np.isinf(m.noise_gain[~m.stable]).all()


def test_h2_norm_of_a_known_filter():
    # 1/(1 - a q^-1): sum a^{2k} = 1/(1 - a^2)
    a = 0.9
    assert h2_norm([[1.0, 0.0]], [[1.0, -a]])[0] == pytest.approx(np.sqrt(1 / (1 - a * a)), rel=1e-12)


def test_unstable_loops_flagged_without_warnings():
    gains = np.array([[0.709, 0.07, 0.0091], [5.0, 0.0, 0.0], [200.0, 50.0, 3.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        m = loop_margins(paper.eq18_tf(), gains)
    np.testing.assert_array_equal(m.stable, [True, False, False])
    assert np.isinf(m.Ms[1:]).all() and np.isinf(m.Mt[1:]).all() and np.isinf(m.noise_gain[1:]).all()
    np.testing.assert_array_equal(m.stable, simulate_batch(paper.eq18_tf(), gains, duration=20.0).stable)


def test_margins_on_table1_large_space_is_vectorised_and_matches_one_by_one():
    g = paper.D_LARGE.gains
    m = loop_margins(paper.eq18_tf(), g)
    assert m.Ms.shape == (1560,) and m.stable.all()
    for i in (0, 400, 1559):
        one = loop_margins(paper.eq18_tf(), g[i:i + 1])
        for f in ("Ms", "Mt", "gain_margin", "phase_margin", "noise_gain"):
            assert getattr(one, f)[0] == pytest.approx(getattr(m, f)[i], rel=1e-9)
    df = m.to_frame()
    assert list(df.columns[:3]) == ["Kp [V/cm]", "Ki [V/(cm s)]", "Kd [V s/cm]"] and len(df) == 1560


def test_bad_plants_and_ts_mismatch_name_the_argument():
    g = np.array([[0.7, 0.07, 0.0091]])
    with pytest.raises(ValueError, match="plant"):
        loop_margins(ct.tf([1], [1, 1]), g)                       # continuous time
    with pytest.raises(ValueError, match="plant"):
        loop_margins(ct.rss(2, 2, 2, dt=0.05), g)                 # MIMO
    with pytest.raises(ValueError, match="gains"):
        loop_margins(paper.eq18_tf(), PID(0.7, 0.07, 0.0091, 0.1))
    with pytest.raises(ValueError, match="gains"):
        loop_margins(paper.eq18_tf(), PIDBank(g, 0.01))
    with pytest.raises(ValueError, match="gains"):
        loop_margins(paper.eq18_tf(), np.ones((2, 2)))
    # a PID with the right Ts gives the same numbers as the bare gains
    a = loop_margins(paper.eq18_tf(), PID(0.7, 0.07, 0.0091, paper.TS))
    b = loop_margins(paper.eq18_tf(), g)
    assert a.Ms[0] == b.Ms[0] and a.noise_gain[0] == b.noise_gain[0]


# ----------------------------------------------------------------------------- load sweep

@pytest.mark.parametrize("plant_name", list(PLANTS))
@pytest.mark.parametrize("derivative,N", DERIVATIVES)
@pytest.mark.parametrize("method", ["auto", "loop"])
def test_load_response_against_forced_response(plant_name, derivative, N, method):
    P, box = PLANTS[plant_name]
    Ts = P.dt
    gains = _random_gains(box, 60, seed=3)
    st = loop_margins(P, gains, derivative=derivative, N=N).stable
    gains = gains[st][:50]
    assert gains.shape[0] == 50
    nt = 150
    res = simulate_batch(P, gains, reference="load", duration=nt * Ts, derivative=derivative, N=N,
                         method=method, load_voltage=0.5)
    t = np.arange(nt) * Ts
    d = np.full(nt, 0.5)
    np.testing.assert_array_equal(res.r, 0.0)
    assert res.step is None
    for i, g in enumerate(gains):
        C = PID(*g, Ts, derivative, N).to_tf()
        _, y = ct.forced_response(ct.feedback(P, C), T=t, U=d)
        _, u = ct.forced_response(-C * ct.feedback(P, C), T=t, U=d)
        np.testing.assert_allclose(res.y[i], y, atol=1e-9)
        np.testing.assert_allclose(res.u[i], u, atol=1e-9)
        assert res.ise[i] == pytest.approx(np.sum(y ** 2) * Ts, rel=1e-9, abs=1e-15)
        assert res.integrals.iae[i] == pytest.approx(np.sum(np.abs(y)) * Ts, rel=1e-9, abs=1e-15)
        assert res.peak_u[i] == pytest.approx(np.max(np.abs(u)), rel=1e-9)


def test_step_sweep_reports_peak_command():
    P = paper.eq18_tf()
    gains = np.array([[0.709, 0.07, 0.0091], [0.968, 0.04, 0.0091], [5.0, 0.0, 0.0]])
    sw = sweep(P, gains, "step", duration=10.0)
    t = np.arange(200) * paper.TS
    for i in range(2):
        C = PID(*gains[i], paper.TS).to_tf()
        _, u = ct.forced_response(ct.feedback(C, P), T=t, U=np.ones(200))
        assert sw["peak_u"][i] == pytest.approx(np.max(np.abs(u)), rel=1e-9)
    assert np.isinf(sw["peak_u"][2])
    assert "peak_u [V]" in sw.to_frame().columns
    ld = sweep(P, gains, "load", duration=10.0, load_voltage=1.0)
    assert ld.settings["reference"] == "load" and "overshoot" not in ld and np.isfinite(ld["load_ise"][:2]).all()
    assert ld.names == ["load_ise", "load_iae", "load_itae", "load_peak_u"]
    with pytest.raises(ValueError, match="load_voltage must be a finite, non-zero load step"):
        sweep(P, gains, "load", load_voltage=np.nan)
    with pytest.raises(ValueError, match="needs the load step as load_voltage"):
        sweep(P, gains, "load")
    with pytest.raises(ValueError, match="load_voltage is the load step of reference='load'"):
        sweep(P, gains, "step", load_voltage=1.0)


# ----------------------------------------------------------------------------- all criteria, evaluate contract

def test_criteria_agree_with_sweep_and_margins():
    from ehatools.evaluate import evaluate_criteria
    from ehatools.criteria import CRITERIA

    P = paper.eq18_tf()
    g = np.vstack([_random_gains(PLANTS["eq18"][1], 40, seed=5), [[5.0, 0.0, 0.0], [200.0, 50.0, 3.0]]])
    c = evaluate_criteria(P, g)
    assert set(c.values) == set(CRITERIA)
    st = sweep(P, g, "step")
    np.testing.assert_array_equal(c["step_ise"], st["step_ise"])
    np.testing.assert_array_equal(c["peak_u"], st["peak_u"])
    np.testing.assert_array_equal(c["load_iae"], sweep(P, g, "load", load_voltage=1.0)["load_iae"])
    np.testing.assert_array_equal(c["sine_ise"], sweep(P, g, "sine", frequency=0.1)["sine_ise"])
    m = loop_margins(P, g)
    np.testing.assert_array_equal(c["Ms"], m.Ms)
    np.testing.assert_array_equal(c["noise_gain"], m.noise_gain)
    # unstable rows: inf everywhere a bound would be checked
    bad = ~c.stable
    assert bad.any()
    for k in ("step_ise", "overshoot", "rise_time", "peak_u", "Ms", "noise_gain", "inverse_gain_margin"):
        assert np.isinf(c[k][bad]).all(), k
    assert not any(np.isnan(v).any() for v in c.values.values())
    slow = evaluate_criteria(P, [[0.05, 0.0, 0.0]], which=["settling_time"])   # not settled within 10 s
    assert np.isinf(slow["settling_time"][0])
    feas = c.feasible({"overshoot": 5.0, "Ms": 1.6})
    np.testing.assert_array_equal(feas, c.stable & (c["overshoot"] <= 5.0) & (c["Ms"] <= 1.6))
    assert "noise_gain [V/cm]" in c.to_frame().columns


def test_evaluator_contract_and_bad_names():
    from ehatools.evaluate import evaluate_criteria
    from ehatools.evaluate import evaluator

    P = paper.eq18_tf()
    ev = evaluator(P, cost="step_ise", constraints={"overshoot": 5.0, "Ms": 1.6, "peak_u": 10.0})
    g = _random_gains(PLANTS["eq18"][1], 7, seed=1)
    out = ev(g)
    assert set(out) == {"cost", "overshoot", "Ms", "peak_u"}
    assert all(v.shape == (7,) for v in out.values())
    c = evaluate_criteria(P, g, which=["step_ise", "overshoot"])
    np.testing.assert_array_equal(out["cost"], np.where(c.stable, c["step_ise"], np.inf))
    assert ev.n_evaluations == 7
    with pytest.raises(ValueError, match="cost"):
        evaluator(P, cost="ise_of_nothing")
    with pytest.raises(ValueError, match="constraints.*overshot"):
        evaluator(P, constraints={"overshot": 5.0})
    with pytest.raises(ValueError, match="Ms.*NaN"):
        evaluator(P, constraints={"Ms": np.nan})
    with pytest.raises(ValueError, match="which"):
        evaluate_criteria(P, g, which=["Ms", "nonsense"])
    with pytest.raises(ValueError, match="plant"):
        evaluate_criteria(ct.tf([1], [1, 1, 0]), g)


def test_pareto_front_against_brute_force_and_plot():
    import matplotlib

    matplotlib.use("Agg")
    from ehatools.metrics import pareto_front
    from ehatools.plots import plot_pareto

    rng = np.random.default_rng(0)
    x, y = rng.random(300), rng.random(300)
    x[5] = np.inf
    dom = np.array([np.any((x <= x[i]) & (y <= y[i]) & ((x < x[i]) | (y < y[i]))) for i in range(300)])
    expect = set(np.flatnonzero(~dom & np.isfinite(x)))
    assert set(pareto_front(x, y)) == expect
    assert set(pareto_front(x, y, np.zeros(300))) == expect
    ax = plot_pareto(x, y, feasible=x < 0.5, marks={"a design": (0.2, 0.3)})
    assert ax.get_xlabel() == "Ms" and "cm² s" in ax.get_ylabel()


@pytest.mark.parametrize("plant_name", list(PLANTS))
def test_narrow_resonances_are_not_missed(plant_name):
    """Loops with a closed-loop pole very close to the unit circle (a peak narrower than the grid)."""
    from ehatools.loopalgebra import closed_loop_poles

    P, box = PLANTS[plant_name]
    Ts = P.dt
    g = _random_gains(box * np.array([[1, 4], [1, 4], [1, 4]]), 4000, seed=2)
    poles = closed_loop_poles(P, g)
    r = np.abs(poles)
    ang = np.abs(np.angle(poles))
    sel = np.flatnonzero((r.max(axis=1) < 1) & np.any((r > 0.99) & (ang > 0.05) & (ang < 3.0), axis=1))[:8]
    assert sel.size >= 3
    m = loop_margins(P, g[sel])
    assert m.stable.all()
    for k, i in enumerate(sel):
        S = ct.feedback(1, PID(*g[i], Ts).to_tf() * P)
        # dense reference around every pole angle as well as the plain dense grid
        cand = [_peak(S, Ts, np.abs)]
        for p in poles[i][(r[i] > 0.9) & (poles[i].imag > 0)]:
            th = np.angle(p) / Ts
            wd = np.linspace(max(th * 0.98, 1e-4), min(th * 1.02, np.pi / Ts), 20001)
            cand.append(np.abs(ct.frequency_response(S, wd).complex).max())
        assert m.Ms[k] == pytest.approx(max(cand), rel=1e-6)


def test_near_critical_loop_on_the_arx331():
    # (5.756, 0.466, 0.197) on the ARX331 of data/eha_multisine.csv passes within 1.4e-4 of -1:
    # the float32 scan's |1 + L|^2 = |L|^2 + 2 Re L + 1 cancelled to an inf/NaN |T| row and margins
    # raised IndexError (found by differential evolution in bench_tuners). Ms, Mt against python-control.
    from ehatools.arxmodel import arx
    from ehatools.iodata import read_csv
    P = arx(read_csv(Path(__file__).resolve().parents[1] / "data" / "eha_multisine.csv")[:1001], 3, 3, 1).to_tf()
    g = np.array([[5.75556056, 0.46578851, 0.19706388]])
    m = loop_margins(P, g)
    assert m.stable[0] and m.Ms[0] > 1000
    L = PID(*g[0], P.dt).to_tf() * P
    assert m.Ms[0] == pytest.approx(_peak(ct.feedback(1, L), P.dt, np.abs), rel=1e-6)
    assert m.Mt[0] == pytest.approx(_peak(ct.feedback(L, 1), P.dt, np.abs), rel=1e-6)


def test_gain_margin_notes_name_why_a_stable_loop_has_gm_below_1():
    import control as ct

    from ehatools.margins import gain_margin_notes, loop_margins

    # an unstable plant (pole at z = -1.05) stabilised by P: |L| = 2 at the phase crossover (Nyquist), GM = 0.5
    plant = ct.tf([-0.1], [1, 1.05], 0.05)
    m = loop_margins(plant, [[1.0, 0.0, 0.0]])
    assert m.stable[0] and m.gain_margin[0] == pytest.approx(0.5, rel=1e-3)
    notes = gain_margin_notes(plant, m.gain_margin, m.stable)
    assert notes[0].startswith("GM 0.5 < 1: unstable open loop (plant pole at z = -1.05)")
    # an identified integrator just outside the circle is named as such
    assert "an identified integrator just outside" in gain_margin_notes(ct.tf([0.1], [1, -1.003], 0.05), [0.6], [True])[0]
    # a stable open loop with GM < 1: conditionally stable; GM >= 1, inf or an unstable loop: no note
    stable_plant = ct.tf([0.1], [1, -0.5], 0.05)
    assert gain_margin_notes(stable_plant, [0.7, 2.0, np.inf, 0.7], [True, True, True, False]) == (
        "GM 0.7 < 1: conditionally stable (stable open loop): stable only while the loop gain stays above 0.7 "
        "times its value", "", "", "")


def test_violation_of_arrays_is_the_violation_of_the_mapping():
    """The tuners' adaptor: a cost array and a (m, k) array in the constraints' order; an infinite
    cost is an infinite violation, and without constraints a finite cost is 0."""
    from ehatools.criteria import constraint_scales, violation, violation_of

    cons = {"overshoot": 5.0, "Ms": 0.5}
    F = np.array([1.0, 2.0, np.inf])
    C = np.array([[4.0, 0.4], [7.5, 0.9], [1.0, 0.1]])
    v = violation_of(F, C, cons)
    assert v.tolist() == violation({"cost": F, "overshoot": C[:, 0], "Ms": C[:, 1]}, cons).tolist()
    np.testing.assert_allclose(v, [0.0, 0.5 + 0.4, np.inf], rtol=1e-12)
    assert violation_of(F, np.empty((3, 0)), {}).tolist() == [0.0, 0.0, np.inf]
    b, s = constraint_scales(cons)
    assert b.tolist() == [5.0, 0.5] and s.tolist() == [5.0, 1.0]
