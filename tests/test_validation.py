"""Tests for ehatools.validation: compare, resid, arxstruc/selstruc, model facts (plots: test_plots)."""

from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from ehatools import paper
from ehatools.arxmodel import ARXModel, arx
from ehatools.iodata import IOData
from ehatools.validation import arxstruc, compare, model_facts, resid, selstruc, xcorr_biased

DATA = Path(__file__).resolve().parents[1] / "data"

A_INT = np.convolve([1, -1], [1, -1.2, 0.5])      # integrator * stable pair
B_INT = np.array([0.0, 0.4, -0.3, 0.15])


def arx_data(A, B, N, noise=0.0, seed=0, Ts=0.05):
    """ARX data A y = B u + e from a white input (scipy.signal.lfilter as reference)."""
    rng = np.random.default_rng(seed)
    u = rng.normal(size=N)
    e = noise * rng.normal(size=N)
    y = signal.lfilter(B, A, u) + signal.lfilter([1.0], A, e)
    return IOData(u, y, Ts, input_unit="V", output_unit="cm")


# ------------------------------------------------------------------ compare
def test_compare_fit_100_noise_free():
    d = arx_data(A_INT, B_INT, 300)
    m = ARXModel(A_INT, B_INT, d.Ts)
    for ic in ("zero", "estimate"):
        r = compare(m, d, initial=ic)
        assert r.fit == pytest.approx(100.0, abs=1e-8)


def test_compare_fit_formula():
    d = arx_data([1, -0.8], [0, 1.0], 200, noise=0.3, seed=1)
    m = ARXModel([1, -0.7], [0, 0.9], d.Ts)
    r = compare(m, d, initial="zero")
    yhat = signal.lfilter(m.B, m.A, d.u)
    want = 100 * (1 - np.sqrt(np.sum((d.y - yhat) ** 2)) / np.sqrt(np.sum((d.y - d.y.mean()) ** 2)))
    assert r.fit == pytest.approx(want, rel=1e-12)
    np.testing.assert_allclose(r.yhat, yhat, atol=1e-12)


def test_compare_initial_conditions_integrator():
    d = arx_data(A_INT, B_INT, 600, seed=2)[200:]     # starts with a non-zero state
    m = ARXModel(A_INT, B_INT, d.Ts)
    zero = compare(m, d, initial="zero")
    est = compare(m, d)                                # default is "estimate"
    assert est.initial == "estimate"
    assert est.fit == pytest.approx(100.0, abs=1e-6)
    assert zero.fit < 99.0
    assert est.fit >= zero.fit
    with pytest.raises(ValueError, match="initial"):
        compare(m, d, initial="past")


def test_compare_estimate_never_worse_with_noise():
    d = arx_data(A_INT, B_INT, 400, noise=0.2, seed=3)[100:]
    m = arx(d, 3, 3, 1)
    assert compare(m, d).fit >= compare(m, d, initial="zero").fit


def test_compare_constant_output():
    d = IOData(np.arange(10.0), np.ones(10), 0.1)
    with pytest.raises(ValueError, match="constant"):
        compare(ARXModel([1.0], [0, 1.0], 0.1), d)


# ------------------------------------------------------------------ resid
def test_xcorr_biased_against_numpy():
    rng = np.random.default_rng(4)
    x, y = rng.normal(size=50), rng.normal(size=50)
    lags = np.arange(-10, 11)
    full = np.correlate(y, x, "full") / 50            # index k + N - 1 -> sum x(t) y(t+k)
    np.testing.assert_allclose(xcorr_biased(x, y, lags), full[lags + 49], rtol=1e-12)


def test_resid_white_for_correct_model():
    A, B = [1, -1.5, 0.7], [0, 1.0, 0.5]
    d = arx_data(A, B, 1000, noise=0.5, seed=5)
    m = arx(d, 2, 2, 1)
    r = resid(m, d)
    assert r.auto[0] == 1.0
    assert r.auto_band == pytest.approx(2.58 / np.sqrt(1000 - 2))
    assert r.auto_inside >= 0.9 and r.cross_inside >= 0.9
    assert r.lags.tolist() == list(range(26)) and r.cross_lags.tolist() == list(range(-25, 26))
    # residuals cover samples nmax..N-1 and reproduce the estimation loss
    assert r.start == 2 and r.residuals.size == 998
    assert r.residuals @ r.residuals / d.N == pytest.approx(m.loss, rel=1e-12)


def test_resid_detects_wrong_model():
    A, B = [1, -1.5, 0.7], [0, 1.0, 0.5]
    d = arx_data(A, B, 1000, noise=0.1, seed=6)
    r = resid(arx(d, 1, 1, 1), d)
    assert r.auto_inside < 0.8 and r.cross_inside < 0.9


def test_resid_bands_direct_computation():
    d = arx_data([1, -0.6], [0, 1.0], 300, noise=0.5, seed=7)
    m = arx(d, 1, 1, 1)
    r = resid(m, d)
    e = d.y[1:] - m.predict(d)
    u = d.u[1:]
    N = e.size
    Ree = [sum(e[t] * e[t + k] for t in range(N - k)) / N for k in range(26)]
    Ruu = [sum(u[t] * u[t + k] for t in range(N - k)) / N for k in range(26)]
    band = 2.58 * np.sqrt(Ree[0] * Ruu[0] + 2 * sum(Ree[k] * Ruu[k] for k in range(1, 25))) \
        / (np.sqrt(N) * np.sqrt(Ree[0] * Ruu[0]))
    assert r.cross_band == pytest.approx(band, rel=1e-10)
    np.testing.assert_allclose(r.auto, np.array(Ree) / Ree[0], rtol=1e-10)
    k = 3   # cross(k) = (1/N) sum u(t) e(t+k) / sqrt(Ree0 Ruu0)
    want = sum(u[t] * e[t + k] for t in range(N - k)) / N / np.sqrt(Ree[0] * Ruu[0])
    assert r.cross[25 + k] == pytest.approx(want, rel=1e-10)


def test_resid_bad_lag():
    d = arx_data([1, -0.6], [0, 1.0], 30, noise=0.5, seed=8)
    with pytest.raises(ValueError, match="max_lag"):
        resid(arx(d, 1, 1, 1), d, max_lag=40)


# ------------------------------------------------------------------ arxstruc
def test_arxstruc_picks_true_order():
    A, B = [1, -1.5, 0.7], [0, 0, 1.0, 0.5]           # true [na nb nk] = [2 2 2]
    d = arx_data(A, B, 1200, noise=0.3, seed=9)
    est, val = d[:600], d[600:]
    tab = arxstruc(est, val, range(1, 5), range(1, 5), range(1, 4))
    assert len(tab.table) == 4 * 4 * 3
    assert tab.nmax == max(max(a, b + k - 1) for a in range(1, 5) for b in range(1, 5) for k in range(1, 4))
    assert tab.best == (2, 2, 2)
    assert selstruc(tab, "aic") == tab.best
    assert set(tab.table.columns) >= {"na", "nb", "nk", "loss", "fpe", "aic"}
    # every candidate used the same rows: its loss equals a direct computation with start = nmax
    row = tab.table.iloc[5]
    m = arx(est, int(row.na), int(row.nb), int(row.nk), start=tab.nmax)
    e = val.y[tab.nmax:] - m.predict(val, start=tab.nmax)
    assert row.loss == pytest.approx(e @ e / e.size, rel=1e-12)
    d_ = row.na + row.nb
    assert row.aic == pytest.approx(row.loss * (1 + 2 * d_ / (est.N - tab.nmax)), rel=1e-12)
    best_loss = tab.best_loss
    assert tab.table.loss.min() == pytest.approx(
        tab.table.set_index(["na", "nb", "nk"]).loss[best_loss], rel=0)


def test_arxstruc_scores_a_rank_deficient_candidate_as_not_estimable():
    # a held input (the last sample, never in a regression row, is its only change): u(t-2) = u(t-3)
    # on every row, so nb = 2 is not estimable; nb = 1 is, and is ranked
    u = np.r_[np.full(79, 5.0), 0.0]
    y = np.zeros(80)
    for t in range(1, 80):
        y[t] = 0.8 * y[t - 1] + 0.5 * u[t - 1]
    est = IOData(u, y + 0.01 * np.random.default_rng(3).standard_normal(80), 0.05)
    val = arx_data([1, -0.8], [0, 0.5], 80, noise=0.01, seed=4)
    tab = arxstruc(est, val, [1], [1, 2], [2])
    t = tab.table.set_index(["na", "nb", "nk"])
    assert np.isinf(t.loc[(1, 2, 2), ["loss", "fpe", "aic"]].to_numpy(float)).all()
    assert t.loc[(1, 2, 2), "note"].startswith("not estimable: regressor for [na nb nk] = [1 2 2] is rank deficient")
    assert np.isfinite(t.loc[(1, 1, 2), "loss"]) and t.loc[(1, 1, 2), "note"] == ""
    assert tab.best == (1, 1, 2) and tab.best_loss == (1, 1, 2)
    with pytest.raises(ValueError, match=r"no candidate order can be estimated; not estimable: .*\[1 2 2\]"):
        arxstruc(est, val, [1], [2], [2])


def test_selstruc_bad_criterion():
    d = arx_data([1, -0.6], [0, 1.0], 100, noise=0.1, seed=10)
    tab = arxstruc(d[:50], d[50:], [1], [1], [1])
    with pytest.raises(ValueError, match="criterion"):
        selstruc(tab, "bic")


# ------------------------------------------------------------------ model facts
def test_persistence_loss_is_the_no_change_predictors_arx_style_loss():
    from ehatools.validation import persistence_loss

    d = IOData(np.zeros(5) + np.arange(5), np.array([0.0, 1.0, 3.0, 3.0, 7.0]), 0.1)
    assert persistence_loss(d) == pytest.approx((1 + 4 + 0 + 16) / 5)
    assert persistence_loss(d, start=3) == pytest.approx((0 + 16) / 5)
    with pytest.raises(ValueError, match="start"):
        persistence_loss(d, start=0)
    # a fast, noisy record identified right: the loss is the noise, far above 1e-3 var(y),
    # yet well below the no-change predictor's
    A, B = [1, -1.2, 0.5], [0, 0.8, 0.3]
    data = arx_data(A, B, 800, noise=0.2, seed=5)
    m = arx(data, 2, 2, 1)
    assert m.loss > 1e-3 * np.var(data.y) and m.loss < 0.5 * persistence_loss(data, m.nmax)


def test_model_facts_eq18():
    f = model_facts(ARXModel(paper.A, paper.B, paper.TS))
    np.testing.assert_allclose(np.sort_complex(f.poles),
                               np.sort_complex([1, 0.6185 + 0.4455j, 0.6185 - 0.4455j]), atol=1e-4)
    np.testing.assert_allclose(np.sort_complex(f.zeros),
                               np.sort_complex([0.7513 + 0.4743j, 0.7513 - 0.4743j]), atol=1e-4)
    assert f.integrator and f.n_integrators == 1
    assert f.marginally_stable and not f.stable and f.minimum_phase
    assert f.max_zero_radius == pytest.approx(0.889, abs=1e-3)
    # python-control TF gives the same facts
    g = model_facts(paper.eq18_tf())
    assert (g.integrator, g.marginally_stable, g.minimum_phase) == (True, True, True)
    assert f.describe() == "marginally stable (a pole on the unit circle); an integrator at z = 1; minimum phase"
    assert model_facts(ARXModel([1, -0.5], [0, 1.0, 2.0], 0.05)).describe() == \
        "stable; no integrator; non-minimum phase"
    assert model_facts(ARXModel(np.convolve([1, -1], [1, -1]), [0, 1.0], 0.05)).describe() == \
        "unstable; 2 integrators at z = 1; minimum phase"


@pytest.mark.parametrize("A, B, stable, marginal, integ, minphase", [
    ([1, -0.5], [0, 1.0, 2.0], True, False, False, False),     # zero at -2
    ([1, -1.1], [0, 1.0], False, False, False, True),          # unstable
    (np.convolve([1, -1], [1, -1]), [0, 1.0], False, False, True, True),  # double integrator
    ([1, -0.9995], [0, 1.0], False, True, True, True),         # within tol of z = 1
])
def test_model_facts_cases(A, B, stable, marginal, integ, minphase):
    f = model_facts(ARXModel(A, B, 0.1))
    assert (f.stable, f.marginally_stable, f.integrator, f.minimum_phase) == \
        (stable, marginal, integ, minphase)


def test_an_identified_integrator_just_outside_the_circle_is_reported_as_one():
    # a position loop's integrator estimated at z = 1.003 (records controlx, emericc), with a damped pair
    f = model_facts(ARXModel(np.convolve([1, -1.003], [1, -1.2, 0.5]), [0, 0.4, 0.2], 0.001))
    assert f.integrator and f.n_integrators == 1 and f.marginally_stable and not f.stable
    assert f.describe() == ("marginally stable (a pole on the unit circle); an integrator: pole at z = 1.003, "
                            "within 0.01 of z = 1; minimum phase")
    # further out it is an unstable pole, reported with its value
    g = model_facts(ARXModel(np.convolve([1, -1.05], [1, -1.2, 0.5]), [0, 0.4, 0.2], 0.001))
    assert not g.integrator and not g.marginally_stable
    assert g.describe() == "unstable (pole outside the unit circle at z = 1.05); no integrator; minimum phase"
    assert not model_facts(ARXModel([1, -1.003], [0, 1.0], 0.1), integrator_tol=1e-3).integrator


def test_model_facts_tolerance_parameter():
    m = ARXModel([1, -0.9995], [0, 1.0], 0.1)
    assert not model_facts(m, tol=1e-4).integrator
    assert model_facts(m, tol=1e-4).stable


def test_dryer_validation_pipeline():
    """End-to-end on the real dryer data: estimate on 1-300, validate on 301-1000."""
    raw = np.loadtxt(DATA / "dryer.dat")
    d = IOData(raw[:, 0], raw[:, 1], 0.08).detrend()
    m = arx(d[:300], 2, 2, 3)
    r = compare(m, d[300:])
    assert 80 < r.fit < 100
    assert model_facts(m).stable


def test_model_facts_summary_of_eq18_is_printable_and_computed():
    import ehatools as eha

    s = eha.model_facts(eha.paper.eq18_tf()).summary()
    assert s["integrator (pole at z = 1)"] and s["marginally stable"] and s["minimum phase"]
    assert not s["asymptotically stable"]
    assert s["max |zero|"] == pytest.approx(0.8885, abs=1e-4)
    assert "0.6185+0.4455j" in s["poles (z != 0)"] and "1+0j" in s["poles (z != 0)"]


def test_sampling_time_mismatch_is_refused():
    d = arx_data(A_INT, B_INT, 200, noise=0.1, seed=11)           # Ts = 0.05 s
    m = ARXModel(A_INT, B_INT, 0.1)
    with pytest.raises(ValueError, match=r"compare: the model has Ts = 0.1 s but the data has Ts = 0.05 s"):
        compare(m, d)
    with pytest.raises(ValueError, match=r"resid: the model has Ts = 0.1 s"):
        resid(m, d)
    other = IOData(d.u, d.y, 0.1)
    with pytest.raises(ValueError, match=r"arxstruc: the estimation data has Ts = 0.05 s but the validation data"):
        arxstruc(d, other, [1], [1], [1])


def test_compare_on_a_diverging_model_raises_without_warning():
    import warnings

    m = ARXModel(A=[1, -1.5], B=[0, 1], Ts=0.05)
    data = arx_data([1, -0.5], [0, 1], 2000)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ValueError, match=r"diverges \(largest \|pole\| = 1\.5 .*at sample \d+ of 2000"):
            compare(m, data)
        # 1700 samples: the output stays finite (1.5**1700 ~ 1e299) but its squared norm overflows
        short = arx_data([1, -0.5], [0, 1], 1700)
        with pytest.raises(ValueError, match=r"compare: the model's simulation diverges .*exceeds"):
            compare(m, short)
    # a slowly unstable model whose simulation stays representable is still compared
    assert np.isfinite(compare(ARXModel(A=[1, -1.001], B=[0, 1], Ts=0.05), data).fit)
