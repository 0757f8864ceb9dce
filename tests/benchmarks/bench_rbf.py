"""Benchmark: newrb's OLS path, compiled (ehatools.rbf) against the numpy implementation it replaced.

Run ``python tests/benchmarks/bench_rbf.py``.  The problem is what ``RBFNetwork.scaled()`` fits in
notebook 04 on the shipped data: the step and sine ISE of the identified ARX331 over Table 1's D
(540 gain sets, inputs scaled to [0, 1]), one OLS path of up to 50 neurons for each of the 16
spreads of the default grid, with the leave-one-out stop of ``scaled()``.  The baseline is the
numpy code of the path before it was compiled (orthogonalising every candidate column with
``np.outer`` after each pick; its selection, residual and PRESS steps), kept here as the reference.  Both run in this process, each
timed as the best of 3; the script checks that both pick the same centres, prints the largest
relative difference of the MSE and PRESS histories, the ratio and the load average.
"""

import os

import numpy as np
from scipy.spatial.distance import cdist

import ehatools as eha
from ehatools import paper, rbf
from timing import best_of  # tests/benchmarks/timing.py, beside this script

__all__ = []


def numpy_path(Z, y, spread, goal, max_neurons, stop_tol):
    """The OLS path as numpy code: returns (centres, mse, loo_mse)."""
    Q = Z.shape[0]
    b = np.sqrt(np.log(2.0)) / spread
    P = np.exp(-(b * cdist(Z, Z)) ** 2)
    d = y
    dd = float(d @ d)
    pp0 = np.einsum("ij,ij->j", P, P)
    used = np.zeros(Q, dtype=bool)
    basis = [np.full(Q, 1.0 / np.sqrt(Q))]
    resid = d - basis[0] * (basis[0] @ d)
    lev = basis[0] ** 2
    picks, mses, loos = [], [], []
    tiny = (Q * np.finfo(float).eps) ** 2
    for k in range(max_neurons):
        if k > 0:
            wj = P[:, picks[-1]].copy()
            P -= np.outer(wj, (wj @ P) / (wj @ wj))
        pp = np.einsum("ij,ij->j", P, P)
        ok = (~used) & (pp > tiny * pp0)
        if not ok.any():
            break
        num = (P.T @ d) ** 2
        score = np.zeros(Q)
        score[ok] = num[ok] / (dd * pp[ok]) if dd > 0 else 1.0
        j = int(np.argmax(np.where(ok, score, -1.0)))
        a = np.exp(-(b * np.linalg.norm(Z - Z[j], axis=1)) ** 2)
        v = a.copy()
        for _ in range(2):
            for q in basis:
                v -= q * (q @ v)
        nv = np.linalg.norm(v)
        if nv <= stop_tol * np.linalg.norm(a):
            break
        picks.append(j)
        used[j] = True
        if nv > 1e-12 * np.linalg.norm(a):
            q = v / nv
            basis.append(q)
            resid = resid - q * (q @ resid)
            lev = lev + q * q
        sse = float(resid @ resid)
        mses.append(sse / Q)
        loos.append(float(np.mean((resid / (1.0 - lev)) ** 2)) if np.all(lev < 1 - 1e-10) else np.inf)
        if sse / Q < goal:
            break
    return np.array(picks, dtype=int), np.array(mses), np.array(loos)


def problems():
    """(Z, y) of the step and sine ISE over D on the shipped data's ARX331, and the spread grid."""
    model = eha.identify(eha.load_record("data/eha_multisine.csv"), (3, 3, 1), (1, 1001)).model
    Z = eha.minmax_scale(paper.D.gains)
    refs = {"step": dict(amplitude=1.0), "sine": dict(amplitude=1.0, frequency=0.1)}
    ys = [eha.sweep(model, paper.D, reference=r, duration=10.0, **kw)[f"{r}_ise"] for r, kw in refs.items()]
    template = eha.RBFNetwork.scaled()
    grid = np.geomspace(0.05, 3.0, 16) if template.spread_grid is None else np.asarray(template.spread_grid)
    return Z, ys, grid, float(template.loo_tol)


def main():
    Z, ys, grid, tol = problems()
    n = min(Z.shape[0] - 1, 50)
    rbf._ols_path(Z, ys[0], grid[0], 0.0, 5, "mse", stop_tol=tol)          # compile (or load the cache)
    print(f"load average at the start: {os.getloadavg()[0]:.2f}")
    t_np, ref = best_of(lambda: [numpy_path(Z, y, s, 0.0, n, tol) for y in ys for s in grid])
    t_nb, new = best_of(lambda: [rbf._ols_path(Z, y, s, 0.0, n, "mse", stop_tol=tol)[0] for y in ys for s in grid])
    same = sum(np.array_equal(c, h.centres) for (c, _, _), h in zip(ref, new))
    d_mse = max(np.max(np.abs(h.mse - m) / m) for (c, m, _), h in zip(ref, new) if np.array_equal(c, h.centres))
    d_loo = max(np.max(np.abs(h.loo_mse - lo) / lo) for (c, _, lo), h in zip(ref, new)
                if np.array_equal(c, h.centres))
    print(f"{len(ref)} OLS paths (2 targets x {len(grid)} spreads, Q = {Z.shape[0]}, up to {n} neurons)")
    print(f"numpy (baseline): {t_np:.3f} s; compiled: {t_nb:.3f} s; ratio {t_np / t_nb:.1f}x")
    print(f"same centres on {same} of {len(ref)} paths; largest relative difference where the same: "
          f"MSE {d_mse:.1e}, PRESS {d_loo:.1e}")
    print(f"load average at the end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
