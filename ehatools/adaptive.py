"""Sample-efficient constrained PID tuning with adaptive RBF surrogates.

:func:`tune_adaptive` tunes in few experiments (the method and its sources are in its Notes);
:class:`AdaptiveTuner` is its ask/tell interface for running the experiments yourself.  Both return
an :class:`ehatools.evaluate.TuningResult`.
"""

from __future__ import annotations

import copy
import warnings
from concurrent.futures import ThreadPoolExecutor
from concurrent.futures import TimeoutError as _FutureTimeout
from dataclasses import dataclass, replace

import numpy as np

from ._checks import box_bounds, constraint_bounds, discrete_siso, finite_real, integer
from .criteria import constraint_scales, violation_of
from .evaluate import TuningResult, parse_evaluation, resolve, start_gains, tuning_result
from .margins import loop_margins
from .progress import progress_bar
from .session import SessionLog, decode, encode, read_log

__all__ = ["tune_adaptive", "AdaptiveTuner", "CubicRBF", "SAFE_LIMITS"]

_CYCLE = ("opt", 0.95, "opt", 0.8, "opt", 0.6)   # acquisition strategy per proposal, cycled
_TR0, _TR_MIN, _TR_MAX = 0.1, 1e-3, 0.4     # trust-region radius [scaled units]
_N_LOCAL, _N_GLOBAL = 600, 50              # candidates per proposal
_G_CAP = 2.0                                # cap of the scaled constraint value g
_SNAP = 1e-6                                # proposals this close to a bound go onto it [scaled]
_N_SUB = 1500                               # candidates per stage of the trust-region subproblem
_MARGIN_MIN = 1e-4                          # smallest constraint margin [scaled g units]
_MIN_DIST = 1e-4                            # no proposal closer than this to an evaluated point [scaled]
_Z_NOISE = 1.28                             # noise margin of the recommendation: one-sided 90 % [-]
_SAFE_RADII = (0.01, 0.03, 0.1, 0.3)        # search radii for a safe replacement [scaled]
_N_SAFE = 400                               # candidates per radius (and uniform) for a safe replacement
SAFE_LIMITS = {"stable": None, "Ms": "max", "Mt": "max", "noise_gain": "max",
               "gain_margin": "min", "phase_margin": "min"}
"""The names ``safe_limits=`` accepts: ``"stable"`` (True), upper bounds on Ms, Mt and the noise gain
[V/cm], lower bounds on the (absolute) gain margin and the phase margin [deg], all of
:func:`ehatools.margins.loop_margins` on the safe model."""


# ----------------------------------------------------------------------------- surrogate

class CubicRBF:
    """Cubic RBF interpolant with a linear polynomial tail, several outputs at once.

    ``s(x) = sum_i lam_i |x - x_i|^3 + c_0 + c^T x``, with ``sum_i lam_i p(x_i) = 0`` for
    every linear ``p`` (Gutmann 2001; the same interpolant as
    ``scipy.interpolate.RBFInterpolator(kernel="cubic", degree=1)``).  ``smoothing`` is
    added to the kernel matrix's diagonal (as scipy's ``smoothing``).

    Parameters
    ----------
    x : array_like, shape (n, d)
        Centres [the caller's units; ``tune_adaptive`` passes the box scaled to [0, 1]].
    y : array_like, shape (n,) or (n, k)
        Values at the centres.
    smoothing : float
        Non-negative diagonal term [units of y].
    """

    def __init__(self, x, y, smoothing=0.0):
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        self.y, self.smoothing = y, float(smoothing)
        self._1d = y.ndim == 1
        y = y[:, None] if self._1d else y
        n, d = x.shape
        if n < d + 1:
            raise ValueError(f"CubicRBF needs at least d + 1 = {d + 1} centres, got {n}")
        phi = np.linalg.norm(x[:, None, :] - x[None, :, :], axis=-1) ** 3 + float(smoothing) * np.eye(n)
        P = np.hstack([np.ones((n, 1)), x])
        A = np.block([[phi, P], [P.T, np.zeros((d + 1, d + 1))]])
        rhs = np.vstack([y, np.zeros((d + 1, y.shape[1]))])
        try:
            coef = np.linalg.solve(A, rhs)
        except np.linalg.LinAlgError:
            coef = np.linalg.lstsq(A, rhs, rcond=None)[0]
        self.x, self.lam, self.poly = x, coef[:n], coef[n:]
        self._A = A

    def hat(self):
        """The smoother matrix H (n, n) of the fit at its centres: fitted values = H y [-].

        With smoothing s, the fitted values are ``y - s lam`` (the interpolation conditions), so
        ``H = I - s (A^-1)[:n, :n]``; H = I without smoothing.

        Returns
        -------
        numpy.ndarray, shape (n, n)
        """
        n = self.x.shape[0]
        if self.smoothing == 0.0:
            return np.eye(n)
        E = np.vstack([np.eye(n), np.zeros((self._A.shape[0] - n, n))])
        try:
            X = np.linalg.solve(self._A, E)
        except np.linalg.LinAlgError:
            X = np.linalg.lstsq(self._A, E, rcond=None)[0]
        return np.eye(n) - self.smoothing * X[:n]

    def __call__(self, x):
        """Values at ``x`` (m, d) -> (m,) or (m, k)."""
        x = np.atleast_2d(np.asarray(x, dtype=float))
        diff = x[:, None, :] - self.x[None, :, :]
        r = np.sqrt(np.einsum("mnd,mnd->mn", diff, diff))
        out = (r * r * r) @ self.lam + self.poly[0] + x @ self.poly[1:]
        return out[:, 0] if self._1d else out

    def gradient(self, x):
        """Gradient of the interpolant at one point.

        Parameters
        ----------
        x : array_like, shape (d,)
            The point, in the units of the fitted inputs.

        Returns
        -------
        numpy.ndarray, shape (d,) or (k, d)
            d(value)/dx per input (one row per output for k outputs), in output units per input unit.
        """
        x = np.asarray(x, dtype=float)
        diff = x[None, :] - self.x                                  # (n, d)
        r = np.sqrt(np.einsum("nd,nd->n", diff, diff))
        grad = (3.0 * r[:, None] * diff).T @ self.lam + self.poly[1:]   # (d, k)
        return grad[:, 0] if self._1d else grad.T


_SMOOTHING_GRID = (0.0, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1, 1.0)


def _cv_smoothing(x, Y, rng, grid=_SMOOTHING_GRID):
    """Smoothing per column of ``Y`` (n, k) [units of y] with the least 5-fold cross-validated
    squared error (the same folds for every column).  Each output gets its own: on the rig an
    exact criterion (Ms from the model) needs none, a noisy one (measured overshoot) much."""
    n, d = x.shape
    Y = np.asarray(Y, float).reshape(n, -1)
    if n < 3 * (d + 2):
        return np.full(Y.shape[1], 1e-3)
    folds = np.array_split(rng.permutation(n), 5)
    err = np.zeros((len(grid), Y.shape[1]))
    for i, s in enumerate(grid):
        for f in folds:
            keep = np.setdiff1d(np.arange(n), f)
            err[i] += np.sum((CubicRBF(x[keep], Y[keep], s)(x[f]).reshape(len(f), -1) - Y[f]) ** 2, axis=0)
    return np.asarray(grid)[np.argmin(err, axis=0)]


def _reflect(u):
    """Points reflected into [0, 1] at 0 and at 1 (for steps off the scaled box of at most 1) [-]."""
    return 1.0 - np.abs(1.0 - np.abs(u))


# ----------------------------------------------------------------------------- tuner

@dataclass(frozen=True)
class _Asked:
    """A batch returned by :meth:`AdaptiveTuner.ask` and awaiting its ``tell``.

    Attributes
    ----------
    U : numpy.ndarray, shape (m, d)
        The gain sets, scaled to the box [-].
    kinds : list of str
        What proposed each one (x0, initial, opt, merit w=...).
    predicted_cost : numpy.ndarray, shape (m,)
        The cost surrogate at each [cost unit]; NaN for the initial design.
    predicted_constraints : numpy.ndarray, shape (m, k)
        The constraint surrogates at each [criterion units]; NaN for the initial design.
    replaced : numpy.ndarray of bool, shape (m,)
        The safety gate replaced the proposal.
    """

    U: np.ndarray
    kinds: list
    predicted_cost: np.ndarray
    predicted_constraints: np.ndarray
    replaced: np.ndarray


class AdaptiveTuner:
    """Ask/tell interface of :func:`tune_adaptive` (for running experiments yourself).

    ``ask(k)`` returns the next ``k`` gain sets; ``tell(gains, values)`` records their
    evaluation (``failed=`` the ones that failed); ``result()`` gives the
    :class:`~ehatools.evaluate.TuningResult`.  ``tell`` takes the gains of the last ``ask``, in
    its order: other gains, or a ``tell`` without a pending ``ask``, raise ValueError.
    The first ``ask`` returns the initial design (``n_init`` gain sets, x0 first), whatever ``k``.

    With ``log=PATH`` every ask and every tell is appended to a JSON-lines session log as it
    happens (:mod:`ehatools.session`); :meth:`resume` rebuilds the tuner from it, and a resumed
    tuner proposes exactly what the uninterrupted one would have.  A batch asked but never told
    is asked again by the next ``ask``.

    Parameters
    ----------
    bounds : array_like, shape (d, 2)
        (low, high) per gain, Kp [V/cm], Ki [V/(cm s)], Kd [V s/cm].
    x0 : array_like, shape (d,), optional
        Safe start (gains the engineer already has), same units; must lie in ``bounds``.
    constraints : dict, optional
        Upper bound per criterion name [the criterion's units], e.g.
        ``{"overshoot": 5.0, "Ms": 1.6}``.
    seed : int
        Seed of the random candidates and the initial design.
    noise : bool
        Observations are noisy: smoothed surrogates, recommendation by the surrogate mean with a
        noise margin on the constraints.
    safe_model : control.TransferFunction or object with ``to_tf()``, optional
        An identified discrete SISO plant, command [V] -> position [cm].  Every proposed gain set
        (the initial design included) is checked on it before :meth:`ask` returns it; an unsafe
        one is replaced by the nearest safe candidate (``details`` column ``replaced`` of the result).
    safe_limits : dict, optional
        Limits of the gate, names from :data:`SAFE_LIMITS`, e.g. ``{"stable": True, "Ms": 2.0}``;
        default ``{"stable": True}`` (stability is always required).
    log : str or os.PathLike, optional
        Session log.  A new file is created (its folder must exist); an existing log is resumed
        if its header holds these same settings (else ValueError naming the difference).
    """

    def __init__(self, bounds, x0=None, constraints=None, seed=0, noise=False, safe_model=None,
                 safe_limits=None, log=None):
        self.bounds = box_bounds(bounds, "bounds", strict=True)
        self.d = self.bounds.shape[0]
        self.constraints = constraint_bounds(constraints)
        self.names = list(self.constraints)
        if not isinstance(noise, (bool, np.bool_)):
            raise ValueError(f"noise must be True or False, got {noise!r}")
        self.noise = bool(noise)
        self.seed = integer(seed, "seed", minimum=0)
        self.rng = np.random.default_rng(self.seed)
        self._lo, self._width = self.bounds[:, 0], self.bounds[:, 1] - self.bounds[:, 0]   # the box [gain units]
        self.x0 = start_gains(x0, self.bounds)
        self._gate_setup(safe_model, safe_limits)
        self.n_init = self.d + 2 if x0 is not None else 2 * (self.d + 1)
        self.U = np.empty((0, self.d))
        self.F = np.empty(0)
        self.C = np.empty((0, len(self.names)))
        self.reasons = []               # failure reason per evaluation ("" when it did not fail)
        self.replaced = np.empty(0, bool)
        self.rows = []
        self.round = 0
        self.tr, self.margin = _TR0, 0.02
        self._succ = self._fail = 0
        self._k = 0                     # position in the strategy cycle
        self._best_f = np.inf
        self._pending = None            # the _Asked batch awaiting tell
        self._models = None
        self._log_cost = False          # the cost surrogate models log(cost) (every finite cost > 0)
        self._session = None
        if log is not None:
            self._attach(log)

    def _attach(self, log):
        """Create the session log ``log``, or resume this tuner from it (settings checked)."""
        import os

        if os.path.exists(os.fspath(log)):
            header, records, torn = read_log(log, "log")
            self._check_settings(header, log)
            self._replay(records, log)
            self._session = SessionLog(log, seq=len(records), torn=torn)
        else:
            from . import __version__

            self._session = SessionLog.create(log, self.settings(), __version__, "log")

    # ----- safety gate
    def _gate_setup(self, safe_model, safe_limits):
        self.safe_model, self._safe_spec = None, None
        if safe_model is None:
            if safe_limits is not None:
                raise ValueError("safe_limits given without safe_model: the gate needs an identified plant")
            self.safe_limits = None
            return
        _, num, den, dt = discrete_siso(safe_model, "safe_model")
        if self.d != 3:
            raise ValueError(f"safe_model gates PID gains (Kp, Ki, Kd); the bounds have {self.d} gains")
        limits = {"stable": True} if safe_limits is None else safe_limits
        if not hasattr(limits, "items"):
            raise ValueError(f"safe_limits must be a mapping such as {{'stable': True, 'Ms': 2.0}}, "
                             f"got {type(limits).__name__}")
        clean = {"stable": True}
        for name, v in limits.items():
            if name not in SAFE_LIMITS:
                raise ValueError(f"safe_limits: unknown name {name!r}; known: {sorted(SAFE_LIMITS)}")
            if name == "stable":
                if v is not True:
                    raise ValueError(f"safe_limits: 'stable' must be True (a gate always requires a stable "
                                     f"loop), got {v!r}")
                continue
            clean[name] = finite_real(v, f"safe_limits[{name!r}]")
        try:
            loop_margins(safe_model, np.atleast_2d(self._lo + 0.5 * self._width))
        except ValueError as e:
            raise ValueError(f"safe_model: {e}") from None
        self.safe_model, self.safe_limits = safe_model, clean
        self._safe_spec = {"num": num.tolist(), "den": den.tolist(), "dt": dt}

    def _safe(self, G):
        """Whether each gain set (m, 3) meets the safe limits on the safe model."""
        m = loop_margins(self.safe_model, G)
        ok = np.asarray(m.stable, bool).copy()
        with np.errstate(invalid="ignore"):
            for name, lim in self.safe_limits.items():
                if name != "stable":
                    v = np.asarray(getattr(m, name), float)
                    ok &= (v <= lim) if SAFE_LIMITS[name] == "max" else (v >= lim)
        return ok

    def _gate(self, U):
        """(U with every unsafe row replaced by the nearest safe candidate, replaced flags)."""
        replaced = np.zeros(len(U), bool)
        if self.safe_model is None:
            return U, replaced
        U = U.copy()
        bad = np.flatnonzero(~self._safe(self._to_g(U)))
        for i in bad:
            u = U[i]
            others = np.vstack([self.U, np.delete(U, i, axis=0)])
            pool = [u + r * self.rng.standard_normal((_N_SAFE, self.d)) for r in _SAFE_RADII]
            pool = np.vstack(pool + [self.rng.random((_N_SAFE, self.d))])
            pool = self._to_u(self._to_g(_reflect(pool)))   # reflect, snap
            ok = self._safe(self._to_g(pool))
            if len(others):
                ok &= np.min(np.linalg.norm(pool[:, None, :] - others[None, :, :], axis=-1), axis=1) > _MIN_DIST
            if not ok.any():
                raise ValueError(f"safe_model: no gain set near {self._to_g(u).tolist()} (nor among "
                                 f"{_N_SAFE} uniform ones in the box) meets safe_limits {self.safe_limits}")
            idx = np.flatnonzero(ok)
            U[i] = pool[idx[np.argmin(np.linalg.norm(pool[idx] - u, axis=1))]]
            replaced[i] = True
        return U, replaced

    # ----- session log
    def settings(self):
        """The tuner's settings as the session log's header holds them (JSON-encodable).

        Returns
        -------
        dict
            bounds, x0, constraints, seed, noise, safe_model (num, den, dt) and safe_limits.
        """
        return encode({"bounds": self.bounds, "x0": self.x0, "constraints": self.constraints, "seed": self.seed,
                       "noise": self.noise, "safe_model": self._safe_spec, "safe_limits": self.safe_limits})

    def _check_settings(self, header, path):
        import json

        mine = decode(json.loads(json.dumps(self.settings())))
        theirs = header.get("settings", {})
        for key in sorted(set(mine) | set(theirs)):
            if mine.get(key) != theirs.get(key):
                raise ValueError(f"log: {path!r} was written with {key} = {theirs.get(key)!r}, not "
                                 f"{mine.get(key)!r}; resume with the log's settings or start a new log")

    def _replay(self, records, path):
        """Rebuild the state by re-asking and re-telling the logged rounds (before the log is attached,
        so nothing is written)."""
        asked = None
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for rec in records:
                if rec["event"] == "ask":
                    asked = rec              # a later ask supersedes an untold one (asked again)
                    continue
                if asked is None or asked["round"] != rec["round"] or rec["round"] != self.round + 1:
                    raise ValueError(f"resume: record {rec['seq']} of {path!r} tells round {rec['round']} "
                                     "that was not asked just before it")
                logged = np.asarray(asked["gains"], float)
                G = self.ask(len(logged))
                if G.shape != logged.shape or not np.allclose(G, logged, rtol=1e-9, atol=1e-12 * self._width.max()):
                    warnings.warn(f"resume: round {rec['round']} re-proposed other gains than the log holds "
                                  "(another machine or library?); the logged gains are kept", UserWarning)
                self._pending = replace(self._pending, U=self._to_u(logged), kinds=list(asked["kinds"]),
                                        replaced=np.asarray(asked["replaced"], bool))
                self.tell(np.asarray(rec["gains"], float), rec["values"], failed=rec["failed"])
                asked = None

    @classmethod
    def resume(cls, path, safe_model=None):
        """Rebuild a tuner from its session log, to go on where it stopped.

        Parameters
        ----------
        path : str or os.PathLike
            A log written by ``AdaptiveTuner(..., log=path)`` or ``tune_adaptive(..., log=path)``.
        safe_model : optional
            The safe model; default the plant the header holds (as a ``control.tf``).

        Returns
        -------
        AdaptiveTuner
            With every told experiment of the log; further asks and tells go on appending to it.

        Raises
        ------
        ValueError
            Not a session log, a log of another tuner version, a corrupt line that is not the last
            (a torn last line is dropped with a :class:`ehatools.session.TornLogWarning`).
        """
        header, _, _ = read_log(path, "resume")
        st = header["settings"]
        spec = st.get("safe_model")
        if safe_model is None and spec is not None:
            import control as ct

            safe_model = ct.tf(spec["num"], spec["den"], spec["dt"])
        return cls(st["bounds"], x0=st["x0"], constraints=st["constraints"], seed=st["seed"], noise=st["noise"],
                   safe_model=safe_model, safe_limits=st["safe_limits"], log=path)

    @property
    def n_told(self):
        """Experiments told so far (failed ones included) [-]."""
        return int(self.F.size)

    @property
    def n_failed(self):
        """Experiments told as failed so far [-]."""
        return sum(bool(r) for r in self.reasons)

    # ----- scaling
    def _to_u(self, g):
        return (np.asarray(g, float) - self._lo) / self._width

    def _to_g(self, u):
        u = np.clip(u, 0.0, 1.0)
        u = np.where(u < _SNAP, 0.0, np.where(u > 1.0 - _SNAP, 1.0, u))  # Ki = 1e-20 is Ki = 0
        return self._lo + u * self._width

    # ----- observed feasibility
    def _violation(self, F, C):
        """Sum of scaled positive violations per row (inf for an unstable run)."""
        return violation_of(F, C, self.constraints)

    def _feasible(self):
        return self._violation(self.F, self.C) == 0.0

    # ----- surrogates
    def _fit(self, rng=None):
        """Fit the surrogates; the smoothing's cross-validation folds draw from rng (default the tuner's)."""
        U = self.U
        F = self.F
        fin = np.isfinite(F)
        if fin.sum() == 0:
            yf = np.zeros(len(F))
            self._log_cost = False
        else:
            self._log_cost = bool(np.all(F[fin] > 0))
            t = np.log(F[fin]) if self._log_cost else F[fin]
            yf = np.full(len(F), t.max())
            yf[fin] = t
        cols = [yf]
        if self.names:
            b, s = constraint_scales(self.constraints)
            with np.errstate(invalid="ignore"):
                g = (self.C - b) / s
            g = np.where(np.isfinite(F)[:, None] & np.isfinite(g), g, _G_CAP)
            cols.extend(np.minimum(g, _G_CAP).T)
        Y = np.column_stack(cols)
        if self.noise:                          # one smoothing per output: one model per column
            smooth = _cv_smoothing(U, Y, self.rng if rng is None else rng)
            self._models = [CubicRBF(U, Y[:, j], s) for j, s in enumerate(smooth)]
        else:
            self._models = [CubicRBF(U, Y)]
        self._ymax = float(yf.max())

    def _predict(self, u):
        """(surrogate cost in the model's space (m,), scaled constraint surrogates (m, k))."""
        out = np.column_stack([m(u) for m in self._models])
        return out[:, 0], out[:, 1:]

    def _pred_raw(self, u):
        f, g = self._predict(u)
        fr = np.exp(np.minimum(f, 700.0)) if self._log_cost else f
        b, s = constraint_scales(self.constraints)
        return fr, g * s + b

    # ----- incumbent and recommendation
    def _recommend(self, margin=True):
        """(row, feasible) of the recommendation; ``margin=False`` leaves out the noise margin (the
        search's incumbent, so the margin changes what is recommended, not where the search goes)."""
        feas = self._feasible()
        if feas.any():
            idx = np.flatnonzero(feas)
            if self.noise and self._models is not None:
                f, g = self._predict(self.U[idx])
                mean_ok = np.all(g <= 0.0, axis=1)     # feasible as observed *and* by the smoothed mean
                safe_ok = np.all(g + self._noise_margins()[idx] <= 0.0, axis=1) if margin else mean_ok
                for ok in (safe_ok, mean_ok):
                    if ok.any():
                        idx, f = idx[ok], f[ok]
                        break
                return int(idx[np.argmin(f)]), True
            return int(idx[np.argmin(self.F[idx])]), True
        return int(np.argmin(self._violation(self.F, self.C))), False

    def _noise_margins(self):
        """Noise margin (n, k) of every evaluated point's constraint surrogates [scaled g units].

        Each smoothed surrogate is a linear smoother, fitted = H y (:meth:`CubicRBF.hat`).  Its
        noise variance is estimated from the residuals, ``s^2 = sum r_i^2 / sum (1 - 2 H_ii +
        (H H^T)_ii)`` over the points near the bound (|g| < 1; all if fewer than 5), and the
        smoothed value at point i has the standard error ``s sqrt((H H^T)_ii)``; the margin is
        ``_Z_NOISE`` (one-sided 90 %) of it.  An interpolating (unsmoothed) surrogate has none.
        """
        out = np.zeros((len(self.F), len(self.names)))
        for j, model in enumerate(self._models[1:] if self.noise else []):
            if model.smoothing == 0.0:
                continue
            H = model.hat()
            y = np.asarray(model.y, float)
            r = y - H @ y
            HH = np.einsum("ik,ik->i", H, H)
            near = np.abs(y) < 1.0
            if near.sum() < 5:
                near = np.ones(len(y), bool)
            dof = np.sum(1.0 - 2.0 * np.diag(H)[near] + HH[near])
            s2 = np.sum(r[near] ** 2) / dof if dof > 0 else 0.0
            out[:, j] = _Z_NOISE * np.sqrt(max(s2, 0.0) * HH)
        return out

    # ----- proposals
    def _initial(self):
        pts, kinds = [], []
        if self.x0 is not None:
            u0 = self._to_u(self.x0)
            pts.append(u0)
            kinds.append("x0")
            for p in u0 + _TR0 * (2.0 * self._latin_hypercube(self.n_init - 1) - 1.0):
                pts.append(np.clip(p, 0.0, 1.0))
                kinds.append("initial")
        else:
            pts.extend(self._latin_hypercube(self.n_init))
            kinds.extend(["initial"] * self.n_init)
        return np.array(pts), kinds

    def _latin_hypercube(self, m):
        """``m`` points of a Latin hypercube in [0, 1)^d, drawn from the tuner's random stream."""
        return (self.rng.permuted(np.tile(np.arange(m), (self.d, 1)), axis=1).T + self.rng.random((m, self.d))) / m

    def _candidates(self, centre):
        local = _reflect(centre + self.tr * self.rng.standard_normal((_N_LOCAL, self.d)))
        return np.clip(np.vstack([local, self.rng.random((_N_GLOBAL, self.d))]), 0.0, 1.0)

    def _solve_sub(self, centre, starts):
        """Least cost surrogate with every constraint surrogate <= -margin in the trust region.

        A staged random search (cheap and robust on the cheap surrogates): uniform
        candidates in the trust box ``centre +- 2 tr``, then Gaussian clouds of radius
        ``tr/5`` and ``tr/50`` around the best predicted-feasible one so far."""
        lo = np.clip(centre - 2 * self.tr, 0.0, 1.0)
        hi = np.clip(centre + 2 * self.tr, 0.0, 1.0)
        best, best_f = None, np.inf
        pts = np.vstack([lo + (hi - lo) * self.rng.random((_N_SUB, self.d)), np.atleast_2d(starts)])
        for radius in (None, self.tr / 5, self.tr / 50):
            if radius is not None:
                if best is None:
                    break
                pts = np.clip(best + radius * self.rng.standard_normal((_N_SUB, self.d)), lo, hi)
            f, g = self._predict(pts)
            ok = np.all(g <= -self.margin, axis=1) if self.names else np.ones(len(pts), bool)
            if ok.any():
                i = np.flatnonzero(ok)[np.argmin(f[ok])]
                if f[i] < best_f:
                    best, best_f = pts[i], f[i]
        return best

    def _far_enough(self, cand, chosen):
        pts = np.vstack([self.U] + chosen) if chosen else self.U
        dist = np.min(np.linalg.norm(cand[:, None, :] - pts[None, :, :], axis=-1), axis=1)
        return dist, dist > _MIN_DIST

    def _propose(self, k):
        self._fit()
        best, _ = self._recommend(margin=False)
        centre = self.U[best]
        chosen, kinds = [], []
        for _ in range(k):
            strat = _CYCLE[self._k % len(_CYCLE)]
            self._k += 1
            cand = self._candidates(centre)
            f, g = self._predict(cand)
            viol = np.sum(np.maximum(g, 0.0), axis=1) if self.names else np.zeros(len(cand))
            dist, ok = self._far_enough(cand, chosen)
            pick = None
            if strat == "opt":
                order = np.argsort(np.where((viol == 0) & ok, f, np.inf))[:3]
                u = self._solve_sub(centre, [centre] + [cand[i] for i in order if np.isfinite(f[i])])
                _, far = self._far_enough(u[None, :], chosen) if u is not None else (None, [False])
                if far[0]:
                    pick, kind = u, "opt"
                else:
                    strat = 0.95
            if pick is None:
                w = float(strat)
                mask = ok & (viol == 0)
                if not mask.any():               # nothing predicted feasible: least predicted violation
                    mask = ok & (viol <= np.min(viol[ok]) + 1e-12) if ok.any() else np.ones(len(cand), bool)
                fm, dm = f[mask], dist[mask]
                V = (fm - fm.min()) / (np.ptp(fm) or 1.0)
                D = (dm.max() - dm) / (np.ptp(dm) or 1.0)
                i = int(np.argmin(w * V + (1 - w) * D))
                pick, kind = cand[mask][i], f"merit w={w:g}"
            chosen.append(pick)
            kinds.append(kind)
        U = np.array(chosen)
        fr, gr = self._pred_raw(U)
        return U, kinds, fr, gr

    # ----- public
    def ask(self, k=1):
        """Next gain sets to evaluate, shape (m, d) [gain units]; the initial design first.

        With a safe model every gain set returned is safe on it (an unsafe proposal is replaced
        by the nearest safe candidate); with a log the batch is logged before it is returned.

        Parameters
        ----------
        k : int
            Number of gain sets wanted (ignored for the first call, which returns the
            ``n_init`` gain sets of the initial design).

        Returns
        -------
        numpy.ndarray, shape (m, d)
        """
        if self._pending is not None:
            raise RuntimeError("ask called twice without tell")
        if len(self.F) == 0:
            U, kinds = self._initial()
            fr = np.full(len(U), np.nan)
            gr = np.full((len(U), len(self.names)), np.nan)
        else:
            U, kinds, fr, gr = self._propose(integer(k, "k", minimum=1))
        U, replaced = self._gate(self._to_u(self._to_g(U)))    # snapped onto the bounds as evaluated
        G = self._to_g(U)
        if self._session is not None:
            self._session.append({"event": "ask", "round": self.round + 1, "kinds": kinds, "gains": G,
                              "replaced": replaced, "seed": self.seed})
        self._pending = _Asked(U, kinds, fr, gr, replaced)
        return G

    def tell(self, gains, values=None, failed=None):
        """Record the evaluation of the gain sets returned by the last :meth:`ask`.

        Parameters
        ----------
        gains : array_like, shape (m, d)
            The gain sets the last :meth:`ask` returned, in its order [gain units].
        values : mapping, optional
            ``"cost"`` -> (m,) and one (m,) array per constraint name [their units];
            ``inf`` cost marks an unstable run.  A NaN (cost, or a constraint with a finite cost)
            marks that gain set failed.  May be None when every gain set failed.
        failed : str or sequence of (str or None), optional
            Failure reason of every gain set (one str: all), or per gain set (None or "": not
            failed).  A failed gain set counts in the budget and is treated as infeasible.
        """
        if self._pending is None:
            raise ValueError("tell called before ask: there are no asked gain sets to tell; "
                             "call ask(k) first and tell the values of the gain sets it returns")
        batch = self._pending
        U, kinds, fr, gr, replaced = (batch.U, batch.kinds, batch.predicted_cost, batch.predicted_constraints,
                                      batch.replaced)
        m = len(U)
        g = np.asarray(gains, float)
        if g.shape != (m, self.d):
            raise ValueError(f"tell: gains must be the {m} gain sets of the last ask, shape ({m}, {self.d}); "
                             f"got shape {g.shape}")
        asked = self._to_g(U)
        same = np.isclose(g, asked, rtol=1e-9, atol=1e-12 * float(self._width.max())).all(axis=1)
        if not same.all():
            i = int(np.flatnonzero(~same)[0])
            raise ValueError(f"tell: gain set {i} is {g[i].tolist()}, but ask returned {asked[i].tolist()} "
                             f"({int((~same).sum())} of {m} differ): tell the gains of the last ask, in its order")
        reasons = _reasons(failed, m)
        F, C, reasons = _told(values, g, self.names, reasons)
        if self._session is not None:
            self._session.append({"event": "tell", "round": self.round + 1, "kinds": kinds, "gains": g,
                              "values": {"cost": F, **{n: C[:, j] for j, n in enumerate(self.names)}},
                              "failed": reasons, "seed": self.seed})
        self._pending = None
        self.round += 1
        if self.round == 1 and self.x0 is not None:
            v = self._violation(F[:1], C[:1])[0]
            if v > 0:
                what = (f"failed ({reasons[0]})" if reasons[0] else "unstable (cost inf)" if not np.isfinite(F[0]) else
                        ", ".join(f"{n} = {C[0, j]:.4g} > {self.constraints[n]:.4g}"
                                  for j, n in enumerate(self.names) if C[0, j] > self.constraints[n]))
                warnings.warn(f"tune_adaptive: x0 = {g[0].tolist()} is not feasible: {what}; "
                              "the search starts from the least-violating point", UserWarning, stacklevel=3)
        self.U = np.vstack([self.U, U])
        self.F = np.concatenate([self.F, F])
        self.C = np.vstack([self.C, C])
        self.reasons.extend(reasons)
        self.replaced = np.concatenate([self.replaced, replaced])
        viol = self._violation(F, C)
        if self.noise:
            self._fit()
        best, feas = self._recommend(margin=False)        # the search's incumbent
        shown, shown_feas = self._recommend()              # the recommendation (noise margin)
        for i in range(len(F)):
            row = {"round": self.round, "kind": kinds[i], "predicted cost": fr[i]}
            row.update({f"predicted {n}": gr[i, j] for j, n in enumerate(self.names)})
            row.update({"failed": reasons[i], "replaced": bool(replaced[i]), "best": shown if shown_feas else -1})
            self.rows.append(row)
        # trust region and margin
        if self.round > 1:
            fbest = self.F[best] if feas else np.inf
            if fbest < self._best_f - 1e-3 * abs(self._best_f):
                self._succ, self._fail = self._succ + 1, 0
            else:
                self._succ, self._fail = 0, self._fail + 1
            if self._succ >= 3:
                self.tr, self._succ = min(2 * self.tr, _TR_MAX), 0
            if self._fail >= 4:
                self.tr, self._fail = self.tr / 2, 0
                if self.tr < _TR_MIN:
                    self.tr = _TR0
            for kind, v in zip(kinds, viol):
                if kind == "opt":
                    self.margin = min(2 * self.margin, 0.2) if v > 0 else max(self.margin / 2, _MARGIN_MIN)
        self._best_f = self.F[best] if feas else np.inf

    def result(self, stop_reason="budget", cost_name="cost", units=None):
        """The :class:`~ehatools.evaluate.TuningResult` of the evaluations so far.

        Parameters
        ----------
        stop_reason : str
            Text stored in the result.
        cost_name : str
            Name of the cost (:func:`tune_adaptive` passes its evaluator's).
        units : dict, optional
            Unit per name (``"cost"``, constraints, gains), as an Evaluator's ``units``.

        Returns
        -------
        TuningResult
            ``round`` is the call of ``evaluate`` (the initial design is round 1), ``kind`` x0 /
            initial / opt / merit w=...; ``best_cost`` the observed cost of the recommendation
            after each round.  ``details``: ``predicted cost`` and ``predicted <name>`` (the
            surrogates before the round; NaN for the initial design), ``failed`` (the failure
            reason, "" if none) and ``replaced`` (the safety gate replaced the proposal).
            ``info``: ``predicted_cost`` (surrogate mean at ``gains``, smoothed with
            ``noise=True``) and ``n_replaced``.

        Raises
        ------
        ValueError
            No evaluation told yet.
        """
        if len(self.F) == 0:
            raise ValueError("no evaluations recorded yet")
        # a copy of the random stream: result() may be called at any time without moving the session's
        # draws (a resumed or uninterrupted session proposes the same), and twice gives the same result
        self._fit(copy.deepcopy(self.rng))
        best, _ = self._recommend()
        pred, _ = self._pred_raw(self.U[best][None, :])
        col = {k: [r[k] for r in self.rows] for k in self.rows[0]}
        details = {k: v for k, v in col.items() if k not in ("round", "kind", "best")}
        return tuning_result(self._to_g(self.U), self.F, self.C, self.constraints, col["round"], col["kind"],
                             stop_reason, cost_name, units, best_rows=col["best"], pick=best, details=details,
                             info={"predicted_cost": float(pred[0]), "n_replaced": int(self.replaced.sum())},
                             n_failed=self.n_failed)


def _reasons(failed, m):
    """Failure reason per gain set ("" when not failed) from ``tell``'s ``failed=``."""
    if failed is None:
        return [""] * m
    if isinstance(failed, str):
        return [failed] * m
    out = ["" if r is None else r for r in list(failed)]
    if len(out) != m or not all(isinstance(r, str) for r in out):
        raise ValueError(f"tell: failed must be one str or {m} reasons (str or None), got {failed!r}")
    return out


def _told(values, g, names, reasons):
    """(cost (m,), constraints (m, k), reasons) of a tell: NaN values and failed gain sets become
    failures (cost inf, constraints NaN) with their reason; the rest of the contract is
    :func:`ehatools.evaluate.parse_evaluation`'s."""
    m = g.shape[0]
    reasons = list(reasons)
    if values is None:
        if not all(reasons):
            raise ValueError("tell: values=None needs a failure reason (failed=) for every gain set")
        return np.full(m, np.inf), np.full((m, len(names)), np.nan), reasons
    if hasattr(values, "keys") and all(k in values for k in ["cost"] + names):
        vals = {k: np.asarray(values[k], dtype=float).ravel() for k in ["cost"] + names}
        if all(a.shape == (m,) for a in vals.values()):
            cost = vals["cost"].copy()
            for i in range(m):
                if not reasons[i] and np.isnan(cost[i]):
                    reasons[i] = "evaluate returned NaN cost"
                bad = [n for n in names if np.isnan(vals[n][i]) and np.isfinite(cost[i])]
                if not reasons[i] and bad:
                    reasons[i] = f"evaluate returned NaN for {bad[0]!r}"
            failed = np.array([bool(r) for r in reasons])
            cost[failed] = np.inf
            values = {**vals, "cost": cost}
    F, C = parse_evaluation(values, g, names)
    failed = np.array([bool(r) for r in reasons])
    F, C = F.copy(), C.copy()
    F[failed] = np.inf
    C[failed] = np.nan
    return F, C, reasons


def _evaluate(evaluate, g, timeout):
    """(values, failure reason or "") of one call of ``evaluate``; a raise or a missed timeout
    is a failure.  A call that misses its timeout is abandoned in its thread (Python cannot
    stop it): its late result is discarded."""
    try:
        if timeout is None:
            return evaluate(g.copy()), ""
        pool = ThreadPoolExecutor(1)
        try:
            return pool.submit(evaluate, g.copy()).result(timeout), ""
        except _FutureTimeout:
            return None, f"timeout: evaluate took longer than {timeout:g} s"
        finally:
            pool.shutdown(wait=False)
    except Exception as e:              # the session goes on; KeyboardInterrupt still stops it
        return None, f"evaluate raised {type(e).__name__}: {e}"


def tune_adaptive(evaluate, bounds, x0=None, budget=30, constraints=None, seed=0, batch=1,
                  noise=False, log=None, safe_model=None, safe_limits=None, max_failures=None,
                  timeout=None, progress=None) -> TuningResult:
    """Tune a PID with adaptive RBF surrogates of the cost and the constraints, in few experiments.

    Parameters
    ----------
    evaluate : Evaluator or callable
        ``evaluate(gains (m, d)) -> mapping``: ``"cost"`` -> (m,) [e.g. step ISE, cm² s]
        and one (m,) array per constraint name [its units] (an
        :class:`ehatools.evaluate.Evaluator` also brings its cost name, constraints and units).  ``inf`` cost marks an
        unstable run.  Gains are Kp [V/cm], Ki [V/(cm s)], Kd [V s/cm].  A call that raises,
        misses ``timeout`` or returns NaN is a failed experiment: recorded with its reason
        (``details`` column ``failed`` of the result), counted in the budget, treated as infeasible.
    bounds : array_like, shape (d, 2)
        (low, high) per gain [gain units].
    x0 : array_like, shape (d,), optional
        Safe start, a stabilising controller the engineer already has [gain units].
        Outside ``bounds``: ValueError; unstable or infeasible: UserWarning with the
        measured violations, and the search goes on.
    budget : int
        Most gain sets ``evaluate`` is ever called with, in total (>= the initial design:
        d + 2 gain sets with x0, 2 (d + 1) without).
    constraints : dict, optional
        Upper bound per criterion name [its units], e.g. ``{"overshoot": 5.0, "Ms": 1.6}``;
        default the Evaluator's own (given beside an Evaluator, they must be its).
    seed : int
        Seed of the initial design and the random candidates (same seed, same run).
    batch : int
        Gain sets proposed per round after the initial design (an emulator runs batches; a
        rig runs one at a time).  The last round is cut to the remaining budget.
    noise : bool
        The observations are noisy: smoothed surrogates (one smoothing per criterion), and
        the recommendation is the gain set with the least surrogate mean among those
        feasible as observed and whose smoothed constraint surrogates plus a noise margin
        (1.28 standard errors of the smoothed value, estimated from the residuals) meet the bounds.
    log : str or os.PathLike, optional
        Session log (see :class:`AdaptiveTuner`): created if missing, resumed if it exists
        (as optuna's ``load_if_exists``; other settings than its header's: ValueError).
    safe_model : control.TransferFunction or object with ``to_tf()``, optional
        Identified discrete SISO plant on which every proposed gain set is checked first.
    safe_limits : dict, optional
        The gate's limits (:data:`SAFE_LIMITS`), e.g. ``{"stable": True, "Ms": 2.0}``.
    max_failures : int, optional
        Stop (``stop_reason="failures"``) once this many experiments have failed.
    timeout : float, optional
        Longest a call of ``evaluate`` may take [s]; a late call fails every gain set of its batch.
    progress : bool or None
        A progress bar over the experiments (:func:`ehatools.progress.progress_bar`; None: in a
        notebook or terminal, silent in tests).

    Returns
    -------
    TuningResult
        As :meth:`AdaptiveTuner.result` describes it.

    Raises
    ------
    ValueError
        Bad ``bounds``, ``x0``, ``budget``, ``batch``, ``constraints``, ``log``, ``safe_model``,
        ``safe_limits``, ``max_failures`` or ``timeout``; constraints that disagree with the
        evaluator's; ``evaluate`` returning missing keys or wrong lengths (the gain set is named).

    Notes
    -----
    The paper (Steps 1-7, :mod:`ehatools.tuning`) fits an RBF metamodel of the ISE over a fixed
    grid of simulated gain sets.  Here the metamodel is *adaptive*: after each round of
    experiments, cubic RBF interpolants with a linear polynomial tail (Gutmann, J. Global
    Optim. 19, 2001; Regis & Shoemaker, INFORMS J. Computing 19, 2007) are refitted to the cost
    and to every constrained criterion, and the next experiment is chosen where the surrogates
    expect the most.  The acquisition is constrained like Regis' COBRA (Engineering
    Optimization 46, 2014):

    * **exploitation** -- minimise the cost surrogate subject to every constraint surrogate
      <= its bound minus a small margin, inside a trust region around the incumbent (a staged
      random search on the cheap surrogates: uniform in the trust box, then two shrinking
      Gaussian clouds around the best predicted-feasible point);
    * **exploration** -- stochastic-RBF candidate sampling (Gaussian perturbations of the
      incumbent with the trust-region radius, plus uniform candidates over the box); among the
      candidates predicted feasible, the candidate with the least weighted merit
      ``w * V + (1 - w) * D`` (V: scaled surrogate value, D: scaled inverse distance to the
      evaluated points) is taken, the weight cycling through ``_CYCLE``.

    The trust region (scaled units, the box mapped to [0, 1]^d) doubles after 3 successive
    improving rounds and halves after 4 failures; below ``1e-3`` it restarts at its initial
    radius (the data are kept).  The constraint margin (scaled constraint units) doubles after
    an infeasible exploitation point and halves after a feasible one, within [1e-4, 0.2], so
    the search can settle on a constraint boundary.  The strategy never depends on the budget,
    so the first n evaluations of a long run are those of a run with budget n.

    Surrogate data: the cost is modelled as log(cost) when every finite cost is > 0; an
    unstable run (``cost = inf``) enters the cost model at the worst finite value.  A
    constraint ``c <= b`` is modelled as ``g = (c - b) / max(|b|, 1)`` capped at 2 (so unstable
    or wildly infeasible runs do not dominate the fit near the boundary).  With ``noise=True``
    each surrogate is smoothed on its own (the diagonal term of each output chosen by 5-fold
    cross-validation, so an exact criterion such as Ms from a model stays an interpolant while
    a measured overshoot is smoothed), and the recommendation is the evaluated gain set with
    the least *smoothed* cost among those feasible as observed and whose smoothed constraint
    surrogates plus a noise margin meet the bounds (``_Z_NOISE`` standard errors of the
    smoothed value, from the smoother matrix and the residuals' variance; see
    ``AdaptiveTuner._noise_margins``) -- not the best noisy observation.  The margin moves the
    recommendation only, not the search's incumbent.

    Sessions (``log=``, :mod:`ehatools.session`), failed experiments and the safety gate
    (``safe_model=``, ``safe_limits=``; the gate of SafeOpt, Berkenkamp, Schoellig & Krause,
    ICRA 2016, here on an identified model rather than a GP's confidence bound) are documented
    on :class:`AdaptiveTuner`.

    Bad input: a NaN (cost, or a constraint with a finite cost) is a failed experiment; NaN
    constraint values where the cost is ``inf`` are an unstable run, as
    :func:`ehatools.closedloop.sweep` reports them.  If no evaluated point is feasible the
    result says so (``feasible=False``) and recommends the least-violating point.
    """
    batch = integer(batch, "batch", minimum=1)
    budget = integer(budget, "budget")
    if max_failures is not None:
        max_failures = integer(max_failures, "max_failures", minimum=1)
    if timeout is not None and not finite_real(timeout, "timeout", "s") > 0:
        raise ValueError(f"timeout must be > 0 [s], got {timeout!r}")
    cost_name, constraints, units = resolve(evaluate, constraints, where="tune_adaptive")
    tuner = AdaptiveTuner(bounds, x0=x0, constraints=constraints, seed=seed, noise=noise,
                          safe_model=safe_model, safe_limits=safe_limits)
    if budget < tuner.n_init:
        raise ValueError(f"budget = {budget} is smaller than the initial design of {tuner.n_init} gain sets "
                         f"(d + 2 with x0, 2 (d + 1) without)")
    if log is not None:
        tuner._attach(log)
    budget, batch = int(budget), int(batch)
    stop = "budget"
    with progress_bar(budget, "tune_adaptive", progress, unit="experiment") as bar:
        bar.update(tuner.n_told)
        while tuner.n_told < budget:
            if max_failures is not None and tuner.n_failed >= max_failures:
                stop = "failures"
                break
            g = tuner.ask(min(batch, budget - tuner.n_told))
            values, reason = _evaluate(evaluate, g, timeout)
            tuner.tell(g, values, failed=reason or None)
            bar.update(len(g))
    return tuner.result(stop, cost_name, units)
