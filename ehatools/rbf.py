"""Radial basis function network trained like MATLAB's ``newrb`` (paper eqs. 11-15).

Model (eq. 11 with a bias)::

    eta(x) = sum_k w_k exp(-(b ||x - c_k||)^2) + w_0,      b = sqrt(ln 2)/spread

so a unit's output is 0.5 at a distance of one ``spread`` (the paper's
``exp(-x^2/beta^2)`` with ``beta = spread/sqrt(ln 2)``).  Training as
``newrb`` does it:

1. candidate centres are all training inputs; P[i, j] = unit j at input i;
2. the first neuron is the candidate with the largest error-reduction ratio
   ``(P_j' d)^2 / ((d' d)(P_j' P_j))`` (Chen-Cowan-Grant orthogonal least squares);
3. after each pick the remaining columns are orthogonalised against the picked
   (orthogonalised) column and the next pick uses the same score;
4. after each addition the output weights and bias are the least-squares fit on
   ``[A_1, 1]`` and the MSE is recomputed (here: through an incrementally
   orthogonalised basis of ``[1, A_1]``, which gives the same residual);
5. stop when the MSE (or, as some older releases, the sum of squared errors) is
   strictly below ``goal`` or at ``max_neurons``.

Conditioning.  MATLAB does not scale the inputs.  With the paper's settings
(raw gains of size ~0.01-1 and spread 200) every unit is ~1 - 1e-6 over the
data: the columns of ``[A_1, 1]`` are nearly collinear.  The final weights are
solved by SVD least squares with a rank tolerance; the condition number and the
numerical rank are stored (``condition_number_``, ``rank_``) and a
:class:`RBFConditioningWarning` is issued when the design is numerically rank
deficient -- the fit is then the minimum-norm solution of a truncated problem,
not garbage returned silently.

A better default, :meth:`RBFNetwork.scaled`, scales the inputs to [0, 1]
("minmax", fitted on the training inputs) and chooses the spread and the
number of neurons together by leave-one-out (PRESS) error along the OLS path.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numba
import numpy as np
from scipy.spatial.distance import cdist

from ._checks import check_finite, integer, is_finite_real, real_array

__all__ = ["RBFNetwork", "RBFConditioningWarning", "RBFHistory", "minmax_scale"]

_LN2 = np.log(2.0)


def _minmax(X):
    """Per-column offset and width of min-max scaling; a constant column gets width 1 (shift only)."""
    lo, hi = X.min(axis=0), X.max(axis=0)
    return lo, np.where(hi > lo, hi - lo, 1.0)


def minmax_scale(X, reference=None):
    """Min-max scaling: each column mapped by the minimum and maximum of ``reference``.

    The scaling of :meth:`RBFNetwork.scaled` (``scale="minmax"``): ``(X - min) / (max - min)``
    per column, with min and max taken over ``reference`` (the training inputs), so the
    reference maps onto [0, 1] and other points outside it fall outside [0, 1].

    Parameters
    ----------
    X : array_like, shape (m, R)
        Points to scale [input units, e.g. Kp [V/cm], Ki [V/(cm s)], Kd [V s/cm]].
    reference : array_like, shape (Q, R), optional
        Points whose per-column range defines the scaling [same units]; default ``X``.

    Returns
    -------
    numpy.ndarray, shape (m, R)
        Scaled points [-]; a column that is constant over ``reference`` is only shifted.

    Raises
    ------
    ValueError
        If an array is not 2-D or not finite (the row and column are named), or the
        numbers of columns differ.
    """
    X = RBFNetwork._check_X(X)
    ref = X if reference is None else RBFNetwork._check_X(reference, "reference")
    if ref.shape[1] != X.shape[1]:
        raise ValueError(f"X has {X.shape[1]} columns, reference has {ref.shape[1]}")
    lo, width = _minmax(ref)
    return (X - lo) / width


class RBFConditioningWarning(UserWarning):
    """The RBF design matrix [A_1, 1] is numerically rank deficient (see ``condition_number_``)."""


@dataclass(frozen=True)
class RBFHistory:
    """Training record of one OLS path.

    Attributes
    ----------
    centres : numpy.ndarray of int
        Indices (into the training inputs) of the chosen centres, in order.
    mse : numpy.ndarray
        MSE of the least-squares fit after each addition [target unit^2].
    err_ratio : numpy.ndarray
        Error-reduction score of each pick (dimensionless, 0..1).
    loo_mse : numpy.ndarray
        Leave-one-out (PRESS) MSE after each addition [target unit^2] (inf where a
        training point is interpolated exactly).
    """

    centres: np.ndarray
    mse: np.ndarray
    err_ratio: np.ndarray
    loo_mse: np.ndarray


_jit = numba.njit(cache=True, nogil=True)

# stop reasons of _ols_core, by code
_REASONS = ("max_neurons", "no linearly independent candidate left", "ill-conditioned", "goal")


@_jit
def _dot(x, y):
    """x . y in four interleaved partial sums: a fixed order (the same bits on every machine)
    without one serial chain of additions."""
    m = x.shape[0]
    s0 = s1 = s2 = s3 = 0.0
    i = 0
    while i + 4 <= m:
        s0 += x[i] * y[i]
        s1 += x[i + 1] * y[i + 1]
        s2 += x[i + 2] * y[i + 2]
        s3 += x[i + 3] * y[i + 3]
        i += 4
    while i < m:
        s0 += x[i] * y[i]
        i += 1
    return (s0 + s1) + (s2 + s3)


@_jit
def _deflate(Pt, w, d, pp, c):
    """In place, one sweep over the candidates: remove from every row of ``Pt`` (a candidate
    column, orthogonalised so far) its component along ``w`` (skipped for ``w = 0``), and
    recompute the row's squared norm ``pp`` and its product ``c`` with the target ``d``."""
    n, m = Pt.shape
    ww = _dot(w, w)
    for j in range(n):
        row = Pt[j]
        g = _dot(w, row) / ww if ww > 0.0 else 0.0
        p0 = p1 = c0 = c1 = 0.0
        i = 0
        while i + 2 <= m:
            r0 = row[i] - g * w[i]
            r1 = row[i + 1] - g * w[i + 1]
            row[i], row[i + 1] = r0, r1
            p0 += r0 * r0
            p1 += r1 * r1
            c0 += r0 * d[i]
            c1 += r1 * d[i + 1]
            i += 2
        if i < m:
            r0 = row[i] - g * w[i]
            row[i] = r0
            p0 += r0 * r0
            c0 += r0 * d[i]
        pp[j] = p0 + p1
        c[j] = c0 + c1


@_jit
def _unit(Z, j, b, out):
    """Unit j of the network at every input, into out: exp(-(b ||z_i - z_j||)^2)."""
    Q, R = Z.shape
    for i in range(Q):
        r2 = 0.0
        for k in range(R):
            dz = Z[i, k] - Z[j, k]
            r2 += dz * dz
        out[i] = math.exp(-(b * math.sqrt(r2)) ** 2)


@_jit
def _ols_core(Z, d, b, max_neurons, goal, use_sse, stop_tol, picks, mses, ratios, loos, Pt, basis, work, used):
    """newrb's greedy OLS path on inputs Z (Q x R) and targets d, units exp(-(b r)^2).

    Fills picks, mses, ratios and loos (length max_neurons) and returns (number of
    neurons, stop-reason code into _REASONS).  ``stop_tol <= 0``: no conditioning stop.
    Workspace from the caller (no allocation here, so few library routines to compile): Pt (Q, Q),
    basis (max_neurons + 1, Q), work (8, Q), used (Q,) bool all False."""
    Q = Z.shape[0]
    pp, c, pp0, resid, lev, a, v, w = work[0], work[1], work[2], work[3], work[4], work[5], work[6], work[7]
    for j in range(Q):                     # row j: candidate j at every input, orthogonalised so far
        _unit(Z, j, b, Pt[j])
    for i in range(Q):
        w[i] = 0.0
    _deflate(Pt, w, d, pp, c)
    for i in range(Q):
        pp0[i] = pp[i]
    dd = _dot(d, d)
    tiny = (Q * 2.220446049250313e-16) ** 2          # below tiny * pp0: round-off only
    b0 = 1.0 / math.sqrt(Q)                          # rows < nb of basis: orthonormal basis of span{1, a_1..a_k}
    for i in range(Q):
        basis[0, i] = b0
    nb = 1
    g0 = _dot(basis[0], d)
    for i in range(Q):                               # lev: the hat-matrix diagonal
        resid[i] = d[i] - basis[0, i] * g0
        lev[i] = basis[0, i] * basis[0, i]
    for k in range(max_neurons):
        if k > 0:                                     # orthogonalise against the last pick
            last = picks[k - 1]
            for i in range(Q):
                w[i] = Pt[last, i]
            _deflate(Pt, w, d, pp, c)
        j, best = -1, -1.0
        for i in range(Q):
            if used[i] or not pp[i] > tiny * pp0[i]:
                continue
            sc = c[i] * c[i] / (dd * pp[i]) if dd > 0.0 else 1.0
            if sc > best:
                j, best = i, sc
        if j < 0:
            return k, 1
        _unit(Z, j, b, a)                             # the unit at input j, then its part outside span{1, A}
        for i in range(Q):
            v[i] = a[i]
        for _ in range(2):                            # two classical Gram-Schmidt sweeps
            for r in range(nb):
                g = _dot(basis[r], v)
                for i in range(Q):
                    v[i] -= g * basis[r, i]
        nv, na = math.sqrt(_dot(v, v)), math.sqrt(_dot(a, a))
        if stop_tol > 0.0 and nv <= stop_tol * na:
            return k, 2
        picks[k], ratios[k] = j, best
        used[j] = True
        if nv > 1e-12 * na:
            for i in range(Q):
                basis[nb, i] = v[i] / nv
            g = _dot(basis[nb], resid)
            for i in range(Q):
                resid[i] -= g * basis[nb, i]
                lev[i] += basis[nb, i] * basis[nb, i]
            nb += 1
        sse = _dot(resid, resid)
        mses[k] = sse / Q
        press, exact = 0.0, False
        for i in range(Q):
            if not lev[i] < 1.0 - 1e-10:
                exact = True
                break
            e = resid[i] / (1.0 - lev[i])
            press += e * e
        loos[k] = math.inf if exact else press / Q
        if (sse if use_sse else sse / Q) < goal:
            return k + 1, 3
    return max_neurons, 0


def _ols_path(Z, y, spread, goal, max_neurons, error, stop_tol=None):
    """Greedy OLS selection (newrb) on scaled inputs Z; returns RBFHistory and stop reason.

    ``stop_tol``: stop (before adding it) when a picked unit's component orthogonal to the
    span of [1, A_1] is below ``stop_tol`` times its norm (design condition ~ 1/stop_tol).
    """
    n = int(max_neurons)
    picks, mses, ratios, loos = np.zeros(n, dtype=np.int64), np.empty(n), np.empty(n), np.empty(n)
    Q = Z.shape[0]
    k, code = _ols_core(np.ascontiguousarray(Z, dtype=float), np.ascontiguousarray(y, dtype=float),
                        float(np.sqrt(_LN2) / spread), n, float(goal), error == "sse",
                        0.0 if stop_tol is None else float(stop_tol), picks, mses, ratios, loos,
                        np.empty((Q, Q)), np.empty((n + 1, Q)), np.empty((8, Q)), np.zeros(Q, dtype=np.bool_))
    hist = RBFHistory(picks[:k].astype(int), mses[:k].copy(), ratios[:k].copy(), loos[:k].copy())
    return hist, _REASONS[code]


class RBFNetwork:
    """Gaussian RBF network with newrb training (orthogonal least squares).

    Parameters
    ----------
    spread : float or "loo"
        Distance at which a unit's output is 0.5 [input units, after scaling if
        ``scale`` is set].  MATLAB's default is 1.0.  ``"loo"``: choose the spread
        from ``spread_grid`` and the number of neurons (<= ``max_neurons``) together,
        by the least leave-one-out (PRESS) MSE along each OLS path.
    goal : float
        Error goal [target unit^2]; training stops when the error is strictly below it.
    max_neurons : int, optional
        Maximum number of neurons; default: the number of training samples (MATLAB),
        or min(Q - 1, 50) with ``spread="loo"``.
    scale : {None, "minmax", "standard"}
        Input scaling fitted on the training inputs: None (MATLAB), "minmax" to
        [0, 1] per input, or "standard" (zero mean, unit standard deviation).
    error : {"mse", "sse"}
        Whether ``goal`` applies to the mean or (older releases) the sum of squared errors.
    rcond : float, optional
        Relative singular-value tolerance of the final least squares; default
        ``max(Q, k+1) * eps`` (numpy's ``lstsq`` default).
    spread_grid : array_like, optional
        Candidate spreads for ``spread="loo"`` [scaled input units]; default
        ``geomspace(0.05, 3, 16)``.
    loo_tol : float
        With ``spread="loo"``, a path ends before a unit whose part orthogonal to the
        units already chosen (and the bias) is below ``loo_tol`` of its norm, so that the
        selected design stays well conditioned (condition number ~ 1/loo_tol or less).

    Attributes
    ----------
    centres_ : numpy.ndarray, shape (s1, R)
        Centres in the original input units.
    weights_ : numpy.ndarray, shape (s1,)
        Output weights [target unit].
    bias_ : float
        Output bias [target unit].
    spread_ : float
        Spread used [scaled input units].
    history_ : RBFHistory
        OLS path (chosen centre indices, MSE and LOO MSE per neuron).
    mse_ : float
        Training MSE of the final network [target unit^2].
    condition_number_ : float
        2-norm condition number of the final design matrix ``[A_1, 1]``.
    rank_ : int
        Its numerical rank under ``rcond``.
    rank_deficient_ : bool
        ``rank_ < min(Q, s1 + 1)``; a :class:`RBFConditioningWarning` was issued.
    stop_reason_ : str
        "goal", "max_neurons", "no linearly independent candidate left" or "loo".
        (A fixed spread follows MATLAB: units are added while they are not pure round-off,
        however ill-conditioned; the final solve then reports the rank.)
    loo_table_ : numpy.ndarray or None
        For ``spread="loo"``: rows (spread, best neuron count, its LOO MSE).

    Examples
    --------
    A metamodel of the ISE over a small design space:

    >>> import ehatools as eha
    >>> space = eha.DesignSpace(kp_spec=(0.5, 0.1, 0.9), ki_spec=[0.05, 0.07], kd_spec=[0.001, 0.005])
    >>> ise = eha.sweep(eha.paper.eq18_tf(), space)["step_ise"]           # [cm² s]
    >>> net = eha.RBFNetwork.scaled().fit(space.gains, ise)
    >>> net.n_neurons
    16
    >>> round(float(net.predict([[0.7, 0.06, 0.003]])[0]), 4)             # predicted ISE [cm² s]
    0.1233
    """

    def __init__(self, spread=1.0, goal=0.0, max_neurons=None, scale=None, error="mse", rcond=None,
                 spread_grid=None, loo_tol=1e-6):
        if isinstance(spread, str):
            if spread != "loo":
                raise ValueError(f"spread must be a positive number or 'loo', got {spread!r}")
        elif not (is_finite_real(spread) and spread > 0):
            raise ValueError(f"spread must be a positive number or 'loo', got {spread!r}")
        if scale not in (None, "minmax", "standard"):
            raise ValueError(f"scale must be None, 'minmax' or 'standard', got {scale!r}")
        if error not in ("mse", "sse"):
            raise ValueError(f"error must be 'mse' or 'sse', got {error!r}")
        if not (is_finite_real(goal) and goal >= 0):
            raise ValueError(f"goal must be a finite number >= 0, got {goal!r}")
        if max_neurons is not None:
            max_neurons = integer(max_neurons, "max_neurons", minimum=1)
        if spread_grid is not None:
            g = real_array(spread_grid, "spread_grid")
            if g.ndim != 1 or g.size == 0 or not np.all(np.isfinite(g)) or not np.all(g > 0):
                raise ValueError(f"spread_grid must be a non-empty 1-D list of finite spreads > 0 "
                                 f"[scaled input units], got {spread_grid!r}")
            spread_grid = g
        self.spread, self.goal, self.max_neurons = spread, float(goal), max_neurons
        self.scale, self.error, self.rcond = scale, error, rcond
        self.spread_grid = spread_grid
        self.loo_tol = loo_tol

    @classmethod
    def scaled(cls, max_neurons=50):
        """The recommended network: min-max scaled inputs, spread and size by leave-one-out.

        Parameters
        ----------
        max_neurons : int
            Upper bound on the number of neurons (fewer if the training set is smaller).

        Returns
        -------
        RBFNetwork
            Unfitted network with ``spread="loo"``, ``goal=0``, ``scale="minmax"``.
        """
        return cls(spread="loo", goal=0.0, max_neurons=max_neurons, scale="minmax")

    def __repr__(self):
        return (f"RBFNetwork(spread={self.spread!r}, goal={self.goal!r}, max_neurons={self.max_neurons!r}, "
                f"scale={self.scale!r}, error={self.error!r})")

    # ------------------------------------------------------------------ scaling
    def _fit_scaler(self, X):
        if self.scale is None:
            self._offset, self._scale = np.zeros(X.shape[1]), np.ones(X.shape[1])
        elif self.scale == "minmax":
            self._offset, self._scale = _minmax(X)
        else:
            mu, sd = X.mean(axis=0), X.std(axis=0)
            self._offset, self._scale = mu, np.where(sd > 0, sd, 1.0)

    def _transform(self, X):
        return (X - self._offset) / self._scale

    @staticmethod
    def _check_X(X, name="X"):
        X = real_array(X, name)
        if X.ndim == 1:
            X = X[:, None]
        if X.ndim != 2 or X.shape[0] == 0:
            raise ValueError(f"{name} must be a 2-D array (samples x inputs), got shape {X.shape}")
        check_finite(X, name, "row {}")
        return X

    # ------------------------------------------------------------------ fit
    def fit(self, X, y):
        """Train the network by newrb's orthogonal least squares.

        Parameters
        ----------
        X : array_like, shape (Q, R)
            Training inputs [input units, e.g. the gains Kp [V/cm], Ki [V/(cm s)], Kd [V s/cm]].
        y : array_like, shape (Q,)
            Targets [target unit, e.g. ISE in cm² s]; all finite.

        Returns
        -------
        RBFNetwork
            ``self``, with the fitted attributes (``centres_``, ``weights_``, ...).

        Raises
        ------
        ValueError
            Non-finite or mis-shaped X or y (the row is named), or fewer than 2
            samples with ``spread="loo"``.

        Warns
        -----
        RBFConditioningWarning
            If the final design ``[A_1, 1]`` is numerically rank deficient.
        """
        X = self._check_X(X)
        y = real_array(y, "y").ravel()
        if y.size != X.shape[0]:
            raise ValueError(f"y has {y.size} values, X has {X.shape[0]} rows")
        if self.spread == "loo" and X.shape[0] < 2:
            raise ValueError(f"spread='loo' needs at least 2 training samples (leave-one-out), got {X.shape[0]}")
        if X.shape[0] < 2:
            raise ValueError(f"RBFNetwork.fit needs at least 2 training samples (one sample cannot determine "
                             f"both a weight and the bias), got {X.shape[0]}")
        if np.unique(X, axis=0).shape[0] < 2:
            raise ValueError(f"all {X.shape[0]} rows of X are the same input {X[0].tolist()}: an RBF network "
                             "needs at least 2 distinct training inputs")
        check_finite(y, "y (drop unstable configurations first)", "row {}")
        Q = X.shape[0]
        self._fit_scaler(X)
        Z = self._transform(X)
        self.loo_table_ = None
        if self.spread == "loo":
            mn = min(Q - 1, 50) if self.max_neurons is None else min(int(self.max_neurons), Q - 1)
            grid = np.geomspace(0.05, 3.0, 16) if self.spread_grid is None else np.asarray(self.spread_grid, float)
            best, rows = None, []
            for s in grid:
                hist, reason = _ols_path(Z, y, s, self.goal, max(mn, 1), self.error, stop_tol=self.loo_tol)
                if hist.loo_mse.size == 0:
                    continue
                k = int(np.argmin(hist.loo_mse))
                rows.append((s, k + 1, hist.loo_mse[k]))
                if best is None or hist.loo_mse[k] < best[0]:
                    best = (hist.loo_mse[k], s, k + 1, hist)
            self.loo_table_ = np.array(rows)
            if best is None:
                raise ValueError(f"spread='loo': no spread in spread_grid {np.asarray(grid).tolist()} gives a "
                                 "well-conditioned first unit (inputs too close together for these spreads)")
            _, s, k, hist = best
            hist = RBFHistory(hist.centres[:k], hist.mse[:k], hist.err_ratio[:k], hist.loo_mse[:k])
            self.spread_, self.history_, self.stop_reason_ = float(s), hist, "loo"
        else:
            mn = Q if self.max_neurons is None else min(int(self.max_neurons), Q)
            self.history_, self.stop_reason_ = _ols_path(Z, y, float(self.spread), self.goal, mn, self.error)
            self.spread_ = float(self.spread)
        idx = self.history_.centres
        self._zc = Z[idx]
        self.centres_ = X[idx].copy()
        M = np.column_stack([self._design(Z), np.ones(Q)])
        u, sv, vt = np.linalg.svd(M, full_matrices=False)
        rcond = max(M.shape) * np.finfo(float).eps if self.rcond is None else float(self.rcond)
        keep = sv > rcond * sv[0]
        self.rank_ = int(keep.sum())
        self.condition_number_ = float(sv[0] / sv[-1]) if sv[-1] > 0 else np.inf
        coef = vt[keep].T @ ((u[:, keep].T @ y) / sv[keep])
        self.weights_, self.bias_ = coef[:-1], float(coef[-1])
        self.rank_deficient_ = self.rank_ < min(M.shape)
        self.mse_ = float(np.mean((M @ coef - y) ** 2))
        if self.rank_deficient_:
            warnings.warn(
                f"RBF design [A_1, 1] with {M.shape[1] - 1} neurons is numerically rank deficient: rank "
                f"{self.rank_}, condition number {self.condition_number_:.3g} (spread {self.spread_:g} in "
                f"{'raw' if self.scale is None else self.scale + '-scaled'} input units); the weights are the "
                f"minimum-norm truncated least-squares solution. Scaled inputs (scale='minmax') with a spread of order 1, or fewer neurons, avoid this.",
                RBFConditioningWarning, stacklevel=2)
        return self

    def _design(self, Z):
        b = np.sqrt(_LN2) / self.spread_
        return np.exp(-(b * cdist(Z, self._zc)) ** 2)

    @property
    def n_neurons(self) -> int:
        """Number of hidden neurons of the trained network."""
        return int(self.history_.centres.size)

    def predict(self, X):
        """Network output at new inputs.

        Parameters
        ----------
        X : array_like, shape (m, R)
            Inputs [input units, as in :meth:`fit`]; all finite.

        Returns
        -------
        numpy.ndarray, shape (m,)
            Predicted targets [target unit].

        Raises
        ------
        ValueError
            If the network is not fitted, or X is not finite or has the wrong number of inputs.
        """
        if not hasattr(self, "weights_"):
            raise ValueError("RBFNetwork.predict: call fit() first")
        X = self._check_X(X)
        if X.shape[1] != self.centres_.shape[1]:
            raise ValueError(f"X has {X.shape[1]} inputs, the network was trained with {self.centres_.shape[1]}")
        return self._design(self._transform(X)) @ self.weights_ + self.bias_
