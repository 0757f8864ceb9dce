"""Tests of ehatools.tuning (Steps 1-7) on eq. (18)."""

import matplotlib
import numpy as np
import pytest

from ehatools import paper
from ehatools.closedloop import simulate_batch, sweep
from ehatools.rbf import RBFNetwork
from ehatools.plots import plot_tuning
from ehatools.tuning import refine_space, tune

matplotlib.use("Agg")
G = paper.eq18_tf()


@pytest.fixture(scope="module")
def brute_step():
    return sweep(G, paper.D_LARGE, "step")


def _check_history(res):
    h = res.history
    assert len(h) == res.n_evaluations
    expect = sum(len(r.space) + 1 for r in res.rounds)
    assert res.n_evaluations == expect
    assert list(h["role"]).count("verify") == len(res.rounds)
    for r in res.rounds:
        rows = h[h["round"] == r.index]
        assert (rows["role"] == "train").sum() == len(r.space)
        v = rows[rows["role"] == "verify"].iloc[0]
        np.testing.assert_allclose(v[["Kp", "Ki", "Kd"]].to_numpy(float), r.pick)
        assert v["ise_simulated"] == r.verified and v["ise_predicted"] == pytest.approx(r.predicted)
        assert r.large_space.contains([r.pick]).all()
    i = int(np.argmin(h["ise_simulated"]))
    assert res.ise == h["ise_simulated"].iloc[i] == h["ise_simulated"].min()


def test_single_pass_scaled_default_near_brute_force(brute_step):
    res = tune(G, refine=False)
    best = brute_step["step_ise"].min()
    assert res.n_evaluations == 540 + 1 and len(res.rounds) == 1 and res.stop_reason == "single pass"
    r0 = res.rounds[0]
    assert r0.verified <= 1.03 * best                       # regret of the RBF pick within 3 %
    np.testing.assert_allclose(r0.verified, simulate_batch(G, [r0.pick]).ise[0], rtol=1e-12)
    assert res.ise <= r0.verified
    _check_history(res)


def test_refinement_improves_and_never_worsens(brute_step):
    res = tune(G, rbf=RBFNetwork.paper(), max_rounds=8, bounds=None)
    _check_history(res)
    v = np.array([r.verified for r in res.rounds])
    best_so_far = np.minimum.accumulate(v)
    assert res.rbf_ise == best_so_far[-1] and res.ise <= res.rbf_ise
    assert res.ise <= v[0] and res.ise < 0.8 * brute_step["step_ise"].min()  # the optimum lies beyond D'
    assert len(res.rounds) >= 2
    if res.stop_reason == "no improvement":
        assert v[-1] >= best_so_far[-2] * (1 - 1e-3)
    # the tuned loop is stable and its ISE is what a fresh simulation gives
    np.testing.assert_allclose(simulate_batch(G, [res.gains]).ise, res.ise, rtol=1e-12)
    ax = plot_tuning(res)
    assert ax.get_ylabel().startswith("ISE")
    import matplotlib.pyplot as plt
    plt.close("all")


def test_default_refinement_stays_inside_large_space_and_converges(brute_step):
    res = tune(G)                                   # bounds="large_space": zoom in inside D'
    _check_history(res)
    lo = paper.D_LARGE.gains.min(axis=0)
    hi = paper.D_LARGE.gains.max(axis=0)
    h = res.history
    g = h.loc[(h["round"] >= 1) | (h["role"] == "verify"), ["Kp", "Ki", "Kd"]].to_numpy(float)  # D itself is Table 1's
    assert len(res.rounds) >= 2 and np.all(g >= lo - 1e-12) and np.all(g <= hi + 1e-12)
    assert res.stop_reason == "no improvement"
    assert res.ise <= brute_step["step_ise"].min() * (1 + 1e-3)       # as good as brute force on D' ...
    assert res.n_evaluations < len(paper.D_LARGE)             # ... with fewer plant evaluations
    with pytest.raises(ValueError, match="bounds"):
        tune(G, bounds=[[0, 1], [0, 1]])


def test_custom_evaluate_counts_and_plugs_in():
    calls = []

    def evaluate(g):
        calls.append(len(g))
        return sweep(G, g, "sine")["sine_ise"]

    res = tune(None, evaluate=evaluate, rbf=RBFNetwork.paper(), max_rounds=3)
    assert sum(calls) == res.n_evaluations
    ref = tune(G, reference="sine", rbf=RBFNetwork.paper(), max_rounds=3)
    np.testing.assert_allclose(res.gains, ref.gains)
    assert res.ise == ref.ise
    with pytest.raises(ValueError, match="plant"):
        tune()
    with pytest.raises(ValueError, match="no effect"):
        tune(None, evaluate=evaluate, duration=5.0)


def test_refine_space():
    s = refine_space(paper.D_LARGE, (0.968, 0.04, 0.0091), shrink=0.5, boundary=[True, True, False])
    assert s.shape == paper.D_LARGE.shape
    assert s.kp.max() - s.kp.min() == pytest.approx(0.968 - 0.55)          # boundary axis: width kept
    assert s.kd.max() - s.kd.min() == pytest.approx(0.5 * 0.009)           # interior axis: shrunk
    assert s.ki.min() == pytest.approx(0.04 - 0.033 / 2)
    assert refine_space(paper.D_LARGE, (0.968, 0.005, 0.0)).ki.min() == 0.0  # shifted up to Ki >= 0
    assert refine_space(paper.D_LARGE, (0.968, 0.005, 0.0)).kd.min() == 0.0
    assert s.kd.mean() == pytest.approx(0.0091)
    with pytest.raises(ValueError, match=r"shrink must be in \(0, 1\]"):
        refine_space(paper.D, (1, 1, 1), shrink=0)
    box = [[0.55, 0.968], [0.04, 0.073], [0.0001, 0.0091]]
    b = refine_space(paper.D_LARGE, (0.968, 0.04, 0.0091), shrink=0.5, boundary=[True, True, False], bounds=box)
    assert b.kp.max() == pytest.approx(0.968) and b.kp.min() == pytest.approx(0.55)   # width kept, inside
    assert b.ki.min() == pytest.approx(0.04) and b.kd.max() == pytest.approx(0.0091)  # shifted inside


def test_evaluate_returning_nan_raises_naming_the_gains():
    def evaluate(g):
        out = 1.0 + g[:, 0]
        out[g[:, 0] > 0.6] = np.nan          # a broken evaluation, not an unstable one
        return out

    with pytest.raises(ValueError, match=r"evaluate returned NaN for gain set \[0\.6.*return inf"):
        tune(None, evaluate=evaluate, refine=False)
    with pytest.raises(ValueError, match="values for 540 gain sets"):
        tune(None, evaluate=lambda g: np.ones(3), refine=False)
    # inf (unstable) is allowed and left out of the fit
    res = tune(None, evaluate=lambda g: np.where(g[:, 0] > 0.8, np.inf, 1.0 + g[:, 0]), refine=False)
    assert res.rounds[0].n_unstable == int((paper.D.gains[:, 0] > 0.8).sum()) and np.isfinite(res.ise)
