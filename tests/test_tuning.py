"""Tests of ehatools.tuning (Steps 1-7) on eq. (18)."""

import matplotlib
import numpy as np
import pytest

from ehatools import paper
from ehatools.closedloop import simulate_batch, sweep
from ehatools.design import propose_space
from ehatools.plots import plot_tuning
from ehatools.tuning import refine_space
from ehatools.tuning import tune as _tune

matplotlib.use("Agg")
G = paper.eq18_tf()


@pytest.fixture(scope="module")
def brute_step():
    return sweep(G, paper.D_LARGE, "step")


def tune(plant=None, space=paper.D, large_space=paper.D_LARGE, **kw):
    """Steps 1-7 on Table 1's spaces unless told otherwise (the library has no default spaces)."""
    return _tune(plant, space, large_space, **kw)


def _check_history(res):
    h, rounds = res.history, res.info["rounds"]
    assert len(h) == res.n_evaluations
    expect = sum(len(r.space) + 1 for r in rounds)
    assert res.n_evaluations == expect
    assert list(h["kind"]).count("verify") == len(rounds) == res.n_rounds
    for r in rounds:
        sel = (h["round"] == r.index).to_numpy()
        rows = h[sel]
        assert (rows["kind"] == "train").sum() == len(r.space)
        i = np.flatnonzero(sel & (h["kind"] == "verify").to_numpy())[0]
        np.testing.assert_allclose(h.loc[i, ["Kp", "Ki", "Kd"]].to_numpy(float), r.pick)
        assert h.loc[i, "cost"] == r.verified
        assert res.details.loc[i, "predicted cost"] == pytest.approx(r.predicted)
        assert r.large_space.contains([r.pick]).all()
    i = int(np.argmin(h["cost"]))
    assert res.cost == h["cost"].iloc[i] == h["cost"].min() == h["best_cost"].iloc[-1]
    assert np.all(np.diff(h["best_cost"].to_numpy()) <= 0)


def test_single_pass_scaled_default_near_brute_force(brute_step):
    res = tune(G, refine=False)
    best = brute_step["step_ise"].min()
    assert res.n_evaluations == 540 + 1 and res.n_rounds == 1 and res.stop_reason == "single pass"
    r0 = res.info["rounds"][0]
    assert r0.verified <= 1.03 * best                       # regret of the RBF pick within 3 %
    np.testing.assert_allclose(r0.verified, simulate_batch(G, [r0.pick]).ise[0], rtol=1e-12)
    assert res.cost <= r0.verified and res.cost_name == "step_ise" and res.units["cost"] == "cm² s"
    _check_history(res)


def test_refinement_improves_and_never_worsens(brute_step):
    res = tune(G, rbf=paper.rbf_network(), max_rounds=8, bounds=None)
    _check_history(res)
    v = np.array([r.verified for r in res.info["rounds"]])
    best_so_far = np.minimum.accumulate(v)
    assert res.info["rbf_cost"] == best_so_far[-1] and res.cost <= res.info["rbf_cost"]
    assert res.cost <= v[0] and res.cost < 0.8 * brute_step["step_ise"].min()  # the optimum lies beyond D'
    assert res.n_rounds >= 2
    if res.stop_reason == "no improvement":
        assert v[-1] >= best_so_far[-2] * (1 - 1e-3)
    # the tuned loop is stable and its ISE is what a fresh simulation gives
    np.testing.assert_allclose(simulate_batch(G, [res.gains]).ise, res.cost, rtol=1e-12)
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
    g = h.loc[(h["round"] >= 2) | (h["kind"] == "verify"), ["Kp", "Ki", "Kd"]].to_numpy(float)  # D itself is Table 1's
    assert res.n_rounds >= 2 and np.all(g >= lo - 1e-12) and np.all(g <= hi + 1e-12)
    assert res.stop_reason == "no improvement"
    assert res.cost <= brute_step["step_ise"].min() * (1 + 1e-3)       # as good as brute force on D' ...
    assert res.n_evaluations < len(paper.D_LARGE)             # ... with fewer plant evaluations
    with pytest.raises(ValueError, match="bounds"):
        tune(G, bounds=[[0, 1], [0, 1]])


def test_custom_evaluate_counts_and_plugs_in():
    calls = []

    def evaluate(g):
        calls.append(len(g))
        return {"cost": sweep(G, g, "sine")["sine_ise"]}

    res = tune(None, evaluate=evaluate, rbf=paper.rbf_network(), max_rounds=3)
    assert sum(calls) == res.n_evaluations
    ref = tune(G, reference="sine", rbf=paper.rbf_network(), max_rounds=3)
    np.testing.assert_allclose(res.gains, ref.gains)
    assert res.cost == ref.cost and res.cost_name == "cost" and ref.cost_name == "sine_ise"
    with pytest.raises(ValueError, match="plant"):
        tune()
    with pytest.raises(ValueError, match="mapping"):
        tune(None, evaluate=lambda g: sweep(G, g, "sine")["sine_ise"], max_rounds=1)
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
        return {"cost": out}

    with pytest.raises(ValueError, match=r"evaluate returned cost nan for gain set \[0\.6.*return inf"):
        tune(None, evaluate=evaluate, refine=False)
    with pytest.raises(ValueError, match="3 values of 'cost' for 540 gain sets"):
        tune(None, evaluate=lambda g: {"cost": np.ones(3)}, refine=False)
    # inf (unstable) is allowed and left out of the fit
    res = tune(None, evaluate=lambda g: {"cost": np.where(g[:, 0] > 0.8, np.inf, 1.0 + g[:, 0])}, refine=False)
    assert res.info["rounds"][0].n_unstable == int((paper.D.gains[:, 0] > 0.8).sum()) and np.isfinite(res.cost)
    assert res.n_unstable == int((paper.D.gains[:, 0] > 0.8).sum())


def test_spaces_are_required_or_proposed_from_the_plant():
    with pytest.raises(ValueError, match="give space= and large_space="):
        _tune(None, evaluate=lambda g: {"cost": g.sum(axis=1)})
    with pytest.raises(ValueError, match="give both space= and large_space="):
        _tune(G, space=paper.D)
    res = _tune(G, refine=False)                    # proposed around SIMC from the plant
    proposal = propose_space(G)
    assert res.n_evaluations == len(proposal.space) + 1
    assert res.info["rounds"][0].space.name == proposal.space.name
