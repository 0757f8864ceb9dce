"""Tests of ehatools.rbf (newrb) against brute force, scipy's RBFInterpolator and the paper's settings."""

import warnings

import numpy as np
import pytest
from scipy.interpolate import RBFInterpolator
from scipy.spatial.distance import cdist

from ehatools import paper
from ehatools.closedloop import sweep
from ehatools.rbf import RBFConditioningWarning, RBFNetwork


def _f(X):
    return np.sin(3 * X[:, 0]) * np.cos(2 * X[:, 1]) + 0.5 * X[:, 0]


def _data(n, seed):
    rng = np.random.default_rng(seed)
    X = rng.uniform(0, 1, (n, 2))
    return X, _f(X)


def test_goal_zero_all_neurons_interpolates():
    X, y = _data(40, 0)
    net = RBFNetwork(spread=0.2, goal=0.0, max_neurons=40).fit(X, y)
    assert net.n_neurons == 40 and not net.rank_deficient_
    np.testing.assert_allclose(net.predict(X), y, atol=1e-8)
    assert sorted(net.history_.centres) == list(range(40))


def test_similar_to_scipy_rbfinterpolator():
    X, y = _data(80, 1)
    spread = 0.35
    eps = np.sqrt(np.log(2)) / spread          # scipy's gaussian: exp(-(eps r)^2)
    ref = RBFInterpolator(X, y, kernel="gaussian", epsilon=eps)   # degree 0: a constant, like newrb's bias
    net = RBFNetwork(spread=spread, goal=0.0, max_neurons=80).fit(X, y)
    g = np.linspace(0.05, 0.95, 25)
    Xt = np.array(np.meshgrid(g, g)).reshape(2, -1).T
    err_net = np.sqrt(np.mean((net.predict(Xt) - _f(Xt)) ** 2))
    err_ref = np.sqrt(np.mean((ref(Xt) - _f(Xt)) ** 2))
    assert err_ref < 0.02 and err_net < 0.02
    assert 0.5 < err_net / err_ref < 2.0
    np.testing.assert_allclose(net.predict(Xt), ref(Xt), atol=0.05)


def test_ols_selection_against_brute_force():
    rng = np.random.default_rng(3)
    X = rng.uniform(0, 1, (9, 1))
    y = np.sin(6 * X[:, 0]) + 0.3
    spread = 0.3
    b = np.sqrt(np.log(2)) / spread
    P = np.exp(-(b * cdist(X, X)) ** 2)
    net = RBFNetwork(spread=spread, max_neurons=3).fit(X, y)
    c = net.history_.centres
    # first centre: the largest error-reduction ratio (P_j'd)^2 / (d'd P_j'P_j)
    err = (P.T @ y) ** 2 / ((y @ y) * np.sum(P * P, axis=0))
    assert c[0] == np.argmax(err)
    assert net.history_.err_ratio[0] == pytest.approx(err.max())
    # second centre: the candidate whose column, added to the first, leaves the least residual (no bias)
    res = [np.inf if j == c[0] else np.linalg.lstsq(P[:, [c[0], j]], y, rcond=None)[1][0] for j in range(9)]
    assert c[1] == np.argmin(res)
    # the MSE after each addition is the least-squares fit on [A_1, 1]
    for k in range(1, 4):
        M = np.column_stack([P[:, c[:k]], np.ones(9)])
        r = y - M @ np.linalg.lstsq(M, y, rcond=None)[0]
        assert net.history_.mse[k - 1] == pytest.approx(np.mean(r ** 2), rel=1e-9, abs=1e-14)



def test_whole_path_and_press_against_least_squares():
    """Every pick of a 12-neuron path is the greedy least-squares choice (no bias), and each
    loo_mse is the mean squared leave-one-out error of refits on [A_1, 1] without that sample."""
    rng = np.random.default_rng(7)
    X = rng.uniform(0, 1, (40, 2))
    y = np.sin(4 * X[:, 0]) * np.cos(3 * X[:, 1]) + 0.2
    spread = 0.35
    P = np.exp(-(np.sqrt(np.log(2)) / spread * cdist(X, X)) ** 2)
    h = RBFNetwork(spread=spread, max_neurons=12).fit(X, y).history_
    picked = []
    for k in range(12):
        res = [np.inf if j in picked else np.linalg.lstsq(P[:, picked + [j]], y, rcond=None)[1][0]
               for j in range(40)]
        picked.append(int(np.argmin(res)))
        M = np.column_stack([P[:, picked], np.ones(40)])
        loo = [y[i] - M[i] @ np.linalg.lstsq(np.delete(M, i, 0), np.delete(y, i), rcond=None)[0]
               for i in range(40)]
        assert h.loo_mse[k] == pytest.approx(np.mean(np.square(loo)), rel=1e-7)
    assert h.centres.tolist() == picked

def test_goal_is_strict_and_history_consistent():
    X, y = _data(60, 4)
    net = RBFNetwork(spread=0.5, goal=1e-3, scale="minmax").fit(X, y)
    h = net.history_
    assert net.stop_reason_ == "goal" and h.mse[-1] < 1e-3 <= h.mse[-2]
    assert np.all(np.diff(h.mse) <= 1e-15) and len(set(h.centres)) == net.n_neurons
    assert net.mse_ == pytest.approx(h.mse[-1], rel=1e-6)
    sse = RBFNetwork(spread=0.5, goal=1e-3, error="sse").fit(X, y)
    assert sse.n_neurons >= net.n_neurons and sse.history_.mse[-1] * 60 < 1e-3


@pytest.fixture(scope="module")
def ise_d():
    return sweep(paper.eq18_tf(), paper.D, "step")["step_ise"]


def test_paper_settings_conditioning_reported(ise_d):
    with warnings.catch_warnings():
        warnings.simplefilter("error", RBFConditioningWarning)
        net = paper.rbf_network().fit(paper.D.gains, ise_d)   # goal 0.1 is met by the first neuron
    assert net.n_neurons == 1 and net.stop_reason_ == "goal"
    assert net.condition_number_ > 1e5                       # nearly flat unit next to the bias
    # asking for the paper's 30 centres on raw gains: only a few units are more than round-off
    # apart; the design is numerically rank deficient, and said so
    with pytest.warns(RBFConditioningWarning, match="rank deficient"):
        forced = RBFNetwork(spread=200.0, goal=0.0, max_neurons=30).fit(paper.D.gains, ise_d)
    assert forced.n_neurons < 30 and forced.stop_reason_ == "no linearly independent candidate left"
    assert forced.rank_deficient_ and forced.rank_ < forced.n_neurons + 1 and forced.condition_number_ > 1e12
    pred = forced.predict(paper.D_LARGE.gains)
    assert np.all(np.isfinite(pred))
    # the scaled network has a well-determined design and fits the training data better
    sc = RBFNetwork.scaled().fit(paper.D.gains, ise_d)
    assert not sc.rank_deficient_ and sc.mse_ < forced.mse_
    assert sc.loo_table_.shape[1] == 3 and sc.spread_ in sc.loo_table_[:, 0]


def test_scaling_options_and_errors():
    X, y = _data(30, 5)
    Xs = X * [100.0, 0.01]
    a = RBFNetwork(spread=0.5, max_neurons=10, scale="minmax").fit(X, y).predict(X)
    b = RBFNetwork(spread=0.5, max_neurons=10, scale="minmax").fit(Xs, y).predict(Xs)
    np.testing.assert_allclose(a, b, atol=1e-9)     # min-max scaling makes the units irrelevant
    RBFNetwork(spread=1.0, max_neurons=5, scale="standard").fit(Xs, y)
    with pytest.raises(ValueError, match="spread"):
        RBFNetwork(spread=-1)
    with pytest.raises(ValueError, match="scale"):
        RBFNetwork(scale="log")
    with pytest.raises(ValueError, match="not finite"):
        RBFNetwork().fit(X, np.where(np.arange(30) == 3, np.inf, y))
    with pytest.raises(ValueError, match="fit"):
        RBFNetwork().predict(X)


def test_loo_needs_two_samples():
    with pytest.raises(ValueError, match="at least 2 training samples"):
        RBFNetwork.scaled().fit(np.array([[0.5, 0.5]]), np.array([1.0]))


@pytest.mark.parametrize("kw, name", [(dict(spread="x"), "spread"), (dict(spread=None), "spread"),
                                      (dict(spread=[1.0, 2.0]), "spread"), (dict(goal="x"), "goal")])
def test_non_numeric_settings_are_value_errors_naming_them(kw, name):
    with pytest.raises(ValueError, match=name):
        RBFNetwork(**kw)


def test_minmax_scale_is_the_scaled_networks_input_scaling():
    from ehatools.rbf import minmax_scale

    rng = np.random.default_rng(4)
    X, X2 = rng.uniform(0.0, 1.0, (40, 3)) * [1.0, 0.1, 0.01], rng.uniform(-0.5, 1.5, (7, 3)) * [1.0, 0.1, 0.01]
    net = RBFNetwork.scaled(max_neurons=5).fit(X, X @ [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(minmax_scale(X2, X), net._transform(X2))
    np.testing.assert_allclose(minmax_scale(X2, X), (X2 - X.min(0)) / np.ptp(X, 0), rtol=1e-15)
    z = minmax_scale(X)
    assert z.min() == 0.0 and z.max() == 1.0
    const = minmax_scale(np.array([[1.0, 2.0], [3.0, 2.0]]))
    np.testing.assert_array_equal(const, [[0.0, 0.0], [1.0, 0.0]])         # a constant column is only shifted
    with pytest.raises(ValueError, match="reference: row 1, column 0 is not finite"):
        minmax_scale(X2, np.array([[0.0, 0.0, 0.0], [np.nan, 1.0, 1.0]]))
    with pytest.raises(ValueError, match="columns"):
        minmax_scale(X2, X[:, :2])
