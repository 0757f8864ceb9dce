"""Sweep of tune_adaptive's noise margin on bench_tuners' noisy problems, from one run per seed.

With ``noise=True`` the margin changes only which evaluated gain set is recommended, not the
search, so each seed runs once (as bench_tuners' run_adaptive, budget 50) and the final
recommendation is re-chosen from the tuner's final state for every margin z [standard errors]
and, optionally, a lower confidence bound of the smoothed cost (cost - k standard errors).
z = 0 is the recommendation without a margin, and z = ehatools.adaptive._Z_NOISE reproduces
bench_tuners' own row (checked).  This reads the tuner's private state (a benchmark, not an
API): re-check it when AdaptiveTuner changes.

Run:  python tests/benchmarks/sweep_noise_margin.py --first-seed 0 --seeds 20
Prints, per problem, margin and rule: truly infeasible final recommendations [%], median,
90th percentile of the regret at 50 [%] and the worst true excess [% of the bound].
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import bench_tuners as B  # noqa: E402

from ehatools import adaptive  # noqa: E402

Z = (0.0, 0.8, 1.0, 1.1, 1.2, 1.28, 1.35, 1.4, 1.5, 1.645)
LCB = ((1.0, 1.0), (1.0, 2.0), (1.28, 1.0), (1.28, 2.0), (1.645, 1.0), (1.645, 2.0))   # (z, k)


def final_state(truth, seed, budget=50):
    """One noisy run of tune_adaptive as bench_tuners runs it; the arrays each rule needs."""
    obs, t = B.adaptive_session(B.noisy(truth, np.random.default_rng(1000 + seed)), seed, budget, True)
    vt = truth(obs.X)
    f, g = t._predict(t.U)
    m0 = t._models[0]                        # the cost's standard error, by the constraints' recipe
    H = m0.hat() if m0.smoothing else np.eye(len(t.F))
    y = np.asarray(m0.y, float)
    HH = np.einsum("ik,ik->i", H, H)
    dof = np.sum(1.0 - 2.0 * np.diag(H) + HH)
    sef = np.sqrt(max(np.sum((y - H @ y) ** 2) / dof, 0.0) * HH) if dof > 0 else np.zeros(len(y))
    b = np.array([B.LIMITS[n] for n in t.names])
    excess = np.max(100 * (np.column_stack([vt[n] for n in t.names]) - b) / b, axis=1)
    return dict(feas=t._feasible(), f=f, g=g, se=t._noise_margins() / adaptive._Z_NOISE, sef=sef,
                J=np.asarray(vt["cost"]), ok=B.violation(vt) == 0, excess=excess, shown=int(t.rows[-1]["best"]))


def pick(d, z, k=0.0):
    """Row of the recommendation: least smoothed cost (minus k standard errors) among the points
    feasible as observed whose constraint surrogates plus z standard errors meet the bounds (else
    plus none, as the tuner falls back)."""
    idx = np.flatnonzero(d["feas"])
    if len(idx) == 0:
        return -1
    f, g, se = d["f"][idx], d["g"][idx], d["se"][idx]
    for ok in (np.all(g + z * se <= 0, axis=1), np.all(g <= 0, axis=1)):
        if ok.any():
            idx, f = idx[ok], f[ok]
            break
    return int(idx[np.argmin(f - k * d["sef"][idx])])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--problems", default="a_noisy,b_noisy")
    a = ap.parse_args(argv)
    model = B.arx_model()
    for p in a.problems.split(","):
        plant = B.eha.paper.eq18_tf() if p.startswith("a") else model
        truth = B.linear_truth(plant)
        J = B.ground_truth(truth)[1]
        states = [final_state(truth, s) for s in range(a.first_seed, a.first_seed + a.seeds)]
        assert all(pick(d, adaptive._Z_NOISE) == d["shown"] for d in states), "the tuner's own pick differs"
        print(f"[{p}] seeds {a.first_seed}-{a.first_seed + a.seeds - 1}, n = 50, J* = {J:.6f} cm² s")
        for z, k in [(z, 0.0) for z in Z] + list(LCB):
            rows = [pick(d, z, k) for d in states]
            bad = [not d["ok"][r] for d, r in zip(states, rows)]
            reg = 100 * np.array([(d["J"][r] - J) / J for d, r in zip(states, rows)])
            worst = max(max(0.0, d["excess"][r]) for d, r in zip(states, rows))
            rule = f"z = {z:<5g}" + (f" LCB k = {k:g}" if k else "")
            print(f"  {rule:22s} infeasible {100 * np.mean(bad):3.0f} %  median {np.median(reg):5.2f} %  "
                  f"p90 {np.quantile(reg, 0.9):5.2f} %  worst excess {worst:5.2f} %")


if __name__ == "__main__":
    main()
