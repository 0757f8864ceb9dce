"""Benchmark: constrained PID tuning in few experiments -- tune_adaptive against its peers.

Problem: minimise the step ISE [cm² s] (10 s horizon) subject to overshoot <= 5 %
and Ms <= 1.6 over the box Kp [0.1, 6] V/cm x Ki [0, 1] V/(cm s) x Kd [0, 0.3] V s/cm, from
the safe start of Table 2 (0.968, 0.04, 0.0091).

Problems
  a      eq. (18) of the paper (linear loop, ``eha.sweep`` + ``eha.margins``)
  b      the ARX331 identified from data/eha_multisine.csv (first 1001 samples)
  a_noisy, b_noisy   the same, every observed value times (1 + 0.03 N(0, 1)); regret on the
         noiseless cost of the recommendation
  c      the emulator rig: ISE and overshoot from ``eha.run_closed_loop`` with sensor noise
         (and quantisation, saturation, friction); Ms from the identified ARX331.  Regret is
         against the emulator's own constrained optimum (noise off), found by a dense
         brute-force batch plus a batched local grid polish.

Regret after n evaluations = (J(recommendation after n) - J*) / J*, J noiseless; inf when
the method has seen no feasible point.  Peers recommend their best observed feasible point;
tune_adaptive its own recommendation (surrogate mean with noise).  With noise a recommendation
can be truly (noiselessly) infeasible by about the noise level, and then its regret can be
below zero: the table gives the share of such recommendations at the end and the worst true
excess over a bound [% of the bound].  Each method runs once per seed with the largest budget
and is read at n = 10, 20, 30, 50, 100: no method's strategy depends on the budget
(tests/test_peers.py and tests/test_adaptive.py check that a long run's first n evaluations
are those of a run with budget n), so the prefix is the run with budget n.  On (c) every
method's seeds run in lockstep in threads; a batching evaluator runs the pending gain sets of
all seeds in one emulator call, each experiment with its own sensor-noise seed (seed s's j-th
experiment: 10 000 (s + 1) + j), so a seed's run is the same alone or batched, and the seeds
of COBYQA and Nelder-Mead differ by their noise.  skopt's GP refits are slow: it runs
--skopt-seeds seeds to --skopt-budget on (a), (b) and their noisy versions, not on (c).

Run:  python tests/benchmarks/bench_tuners.py            (full: 20 seeds, all problems)
      python tests/benchmarks/bench_tuners.py --quick    (smoke run: 2 seeds, a and b, n <= 30)
Options: --seeds N, --first-seed S (seeds S .. S + N - 1), --problems a,b,..., --methods ..., --c-seeds N,
--c-budget N.
Writes tests/benchmarks/results/bench_tuners.csv (regret table) and
bench_tuners_convergence.csv (median best-feasible regret per evaluation, for the README figure).
"""

from __future__ import annotations

import argparse
import os
import threading
import time
import warnings

import numpy as np
import pandas as pd

import ehatools as eha
from ehatools import peers
from ehatools.adaptive import AdaptiveTuner
from ehatools.peers import polish_cobyqa

BOUNDS = np.array([[0.1, 6.0], [0.0, 1.0], [0.0, 0.3]])
X0 = np.array(eha.paper.TABLE2["sine"])
LIMITS = {"overshoot": 5.0, "Ms": 1.6}
CHECKS = (10, 20, 30, 50, 100)
NOISE = 0.03
HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))


# ----------------------------------------------------------------------------- problems

def arx_model():
    return eha.arx(eha.read_csv(os.path.join(ROOT, "data", "eha_multisine.csv"))[:1001], 3, 3, 1)


def linear_truth(plant):
    """Noiseless evaluate of the linear loop: cost, overshoot, Ms (inf where unstable)."""
    return eha.evaluator(plant, cost="step_ise", constraints=LIMITS, duration=10.0)


def emulator_truth(model, noise, seed=0):
    """Emulator evaluate: ISE and overshoot on the rig emulator, Ms from the identified model
    (the package's robust evaluate on the one nominal scenario; ``f(g, seed=...)``)."""
    return eha.robust_evaluator([eha.EHAParams()], cost="step_ise", aggregate_kind="mean", constraints=LIMITS,
                                plants=[model], duration=10.0, effects={"noise": noise}, seed=seed)


def violation(v):
    return eha.criteria.violation(v, LIMITS)


def ground_truth(truth, n_grid=(40, 11, 41), chunk=20000, cobyqa=True):
    """Constrained optimum: dense grid brute force, then a batched local grid polish (Ki >= 0)
    and, for the cheap linear problems, COBYQA polishes from the 5 best grid points."""
    axes = [np.linspace(lo, hi, n) for (lo, hi), n in zip(BOUNDS, n_grid)]
    G = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    best_g, best_j, n_feas = None, np.inf, 0
    for i in range(0, len(G), chunk):
        v = truth(G[i:i + chunk])
        j = np.where(violation(v) == 0, v["cost"], np.inf)
        n_feas += int(np.isfinite(j).sum())
        k = int(np.argmin(j))
        if j[k] < best_j:
            best_g, best_j = G[i + k], j[k]
    step = np.array([a[1] - a[0] for a in axes])
    for _ in range(6):                      # local polish: 9 x 9 x 9 grid of +-1 step, shrinking
        loc = [np.clip(np.linspace(c - s, c + s, 9), lo, hi) for c, s, (lo, hi) in zip(best_g, step, BOUNDS)]
        L = np.stack(np.meshgrid(*loc, indexing="ij"), -1).reshape(-1, 3)
        v = truth(L)
        j = np.where(violation(v) == 0, v["cost"], np.inf)
        k = int(np.argmin(j))
        if j[k] < best_j:
            best_g, best_j = L[k], j[k]
        step = step / 4
    if cobyqa:
        v = truth(G)
        j = np.where(violation(v) == 0, v["cost"], np.inf)
        starts = [best_g] + list(G[np.argsort(j)[:5]])
        for x in starts:
            def f(u):
                v = truth(_unscale(u)[None])
                return float(v["cost"][0]), [float(v["overshoot"][0]), float(v["Ms"][0])]
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                cache = polish_cobyqa(f, _scale(x), [LIMITS["overshoot"], LIMITS["Ms"]], cap=1e3,
                                      options={"maxfev": 1500, "initial_tr_radius": 0.02, "final_tr_radius": 1e-10})
            for key, (jx, vx) in cache.items():
                if jx < best_j and vx[0] <= LIMITS["overshoot"] and vx[1] <= LIMITS["Ms"]:
                    best_g, best_j = _unscale(np.array(key)), jx
    return best_g, float(best_j), n_feas / len(G)


# ----------------------------------------------------------------------------- observation
# Budget accounting, logging and the penalised objective are ehatools.peers' (BudgetedEvaluate,
# BudgetExhausted, penalised); the bench adds only the multiplicative observation noise.

def noisy(evaluate, rng):
    """``evaluate`` with every observed value times (1 + NOISE N(0, 1)) (one draw per value)."""
    def f(g):
        v = evaluate(g)
        return {k: np.asarray(a, float) * (1 + NOISE * rng.standard_normal(len(g))) for k, a in v.items()}
    return f


# scaling to the unit box for ground_truth, skopt and optuna (ehatools.peers scales internally)
def _scale(x):
    return (np.asarray(x) - BOUNDS[:, 0]) / (BOUNDS[:, 1] - BOUNDS[:, 0])


def _unscale(u):
    return BOUNDS[:, 0] + np.clip(u, 0, 1) * (BOUNDS[:, 1] - BOUNDS[:, 0])


# ----------------------------------------------------------------------------- methods
# COBYQA, Nelder-Mead, DE and random search are ehatools.peers' own (same settings as before;
# peers caps an unstable run's constraints at 1e3 for DE); tune_adaptive, skopt and optuna are
# driven here through peers.BudgetedEvaluate.  Each run(evaluate, seed, budget, noise) spends at most budget evaluations and returns
# (X (n, 3) evaluated gains, rows (n,) recommendation row after each evaluation, -1: none).

def _observed(obs, rows=None):
    return obs.X, (obs.result("observed").details["best_row"].to_numpy() if rows is None else rows)


def adaptive_session(evaluate, seed, budget, noise):
    """(observations, tuner) of one tune_adaptive run, one gain set per ask, until the budget."""
    obs = peers.BudgetedEvaluate(evaluate, budget, LIMITS)
    tuner = AdaptiveTuner(BOUNDS, x0=X0, constraints=LIMITS, seed=seed, noise=noise)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            while obs.remaining > 0:
                g = tuner.ask(1)
                tuner.tell(g, obs(g))
        except peers.BudgetExhausted:
            pass
    return obs, tuner


def run_adaptive(evaluate, seed, budget, noise):
    obs, tuner = adaptive_session(evaluate, seed, budget, noise)
    return _observed(obs, tuner.result().details["best_row"].to_numpy())


def _peer(fn, **kw):
    def run(evaluate, seed, budget, noise):
        r = fn(evaluate, BOUNDS, x0=X0, budget=budget, constraints=LIMITS, seed=kw.get("seed", 0) + seed)
        return r.evaluated, r.details["best_row"].to_numpy()
    return run


run_cobyqa = _peer(peers.cobyqa)
run_nelder_mead = _peer(peers.nelder_mead)
run_de = _peer(peers.differential_evolution)
run_random = _peer(peers.random_search, seed=10_000)     # the bench's draws: default_rng(10_000 + seed)


def run_skopt(evaluate, seed, budget, noise):
    from skopt import gp_minimize
    obs = peers.BudgetedEvaluate(evaluate, budget, LIMITS)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            gp_minimize(lambda u: peers.penalised(obs.one(_unscale(np.array(u))), LIMITS), [(0.0, 1.0)] * 3,
                        x0=[list(_scale(X0))], n_calls=budget, n_initial_points=min(10, budget),
                        random_state=seed)
        except peers.BudgetExhausted:
            pass
    return _observed(obs)


def run_optuna(evaluate, seed, budget, noise):
    import optuna
    obs = peers.BudgetedEvaluate(evaluate, budget, LIMITS)
    optuna.logging.set_verbosity(optuna.logging.WARNING)

    def objective(trial):
        u = np.array([trial.suggest_float(f"u{i}", 0.0, 1.0) for i in range(3)])
        o = obs.one(_unscale(u))
        trial.set_user_attr("c", [min(o["overshoot"] - 5.0, 1e3), min(o["Ms"] - 1.6, 1e3)])
        return min(o["cost"], 1e3)

    with warnings.catch_warnings():          # optuna 5 deprecates constraints_func (still supported)
        warnings.simplefilter("ignore", FutureWarning)
        sampler = optuna.samplers.TPESampler(seed=seed, n_startup_trials=10,
                                             constraints_func=lambda t: t.user_attrs["c"])
    study = optuna.create_study(sampler=sampler)
    study.enqueue_trial({f"u{i}": float(v) for i, v in enumerate(_scale(X0))})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            study.optimize(objective, n_trials=budget, catch=())
        except peers.BudgetExhausted:
            pass
    return _observed(obs)


METHODS = {"tune_adaptive": run_adaptive, "COBYQA": run_cobyqa, "Nelder-Mead": run_nelder_mead,
           "diff. evolution": run_de, "random search": run_random, "skopt gp_minimize": run_skopt,
           "optuna TPE": run_optuna}
DETERMINISTIC = {"COBYQA", "Nelder-Mead"}     # no seed: one run on noiseless problems
NOT_THREAD_SAFE = {"COBYQA"}    # scipy runs one COBYQA at a time (a module lock): no lockstep on (c)


def steps_1_7(truth, noise, rng):
    """The paper's Steps 1-7 (``eha.tune``, Table 1's D and D') with ``constraints=`` (a metamodel
    per constraint).  Returns (gains, n_evaluations, its ISE, the best feasible ISE per evaluation)."""
    def ev(g):
        v = truth(g)
        if noise:
            v = {k: np.asarray(a, float) * (1 + NOISE * rng.standard_normal(len(g))) for k, a in v.items()}
        return v
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = eha.tune(evaluate=ev, space=eha.paper.D, large_space=eha.paper.D_LARGE, constraints=LIMITS)
    return r.gains, r.n_evaluations, r.cost, r.history["best_cost"].to_numpy()


# ----------------------------------------------------------------------------- lockstep batching (c)

class Batcher:
    """Lockstep batching of the emulator rig over the seeds of one method.

    Each seed's thread evaluates through its own :meth:`client`; when every live client waits,
    one emulator call runs all their pending gain sets.  Every experiment has its own sensor
    noise: client s's j-th gain set gets noise seed ``10_000 (s + 1) + j`` (the emulator's one
    seed per gain set), so a seed's observations are those of running it alone, whatever else
    shares the batch -- and the seeds of a deterministic method (COBYQA, Nelder-Mead) see
    different noise, as repeated tuning runs on a rig would."""

    def __init__(self, evaluate, n_clients):
        self.evaluate, self.alive = evaluate, n_clients
        self.cv = threading.Condition()
        self.wait, self.results, self.calls = {}, {}, 0

    def _flush(self):
        ids = sorted(self.wait)
        G = np.vstack([self.wait[i][0] for i in ids])
        seeds = np.concatenate([self.wait[i][1] for i in ids])
        try:
            v = self.evaluate(G, seed=seeds)
        except Exception as exc:         # every waiting client re-raises it (none hangs)
            for i in ids:
                self.results[i] = exc
        else:
            a = 0
            for i in ids:
                m = len(self.wait[i][0])
                self.results[i] = {k: np.asarray(x)[a:a + m] for k, x in v.items()}
                a += m
        self.calls += 1
        self.wait.clear()
        self.cv.notify_all()

    def client(self, s):
        """The evaluate of seed ``s``'s run (one thread per client)."""
        count = [0]

        def ev(g):
            g = np.atleast_2d(g)
            seeds = 10_000 * (s + 1) + count[0] + np.arange(len(g))
            count[0] += len(g)
            with self.cv:
                self.wait[s] = (g, seeds)
                if len(self.wait) == self.alive:
                    self._flush()
                while s not in self.results:
                    self.cv.wait()
                out = self.results.pop(s)
            if isinstance(out, Exception):
                raise out
            return out
        return ev

    def done(self):
        with self.cv:
            self.alive -= 1
            if self.wait and len(self.wait) == self.alive:
                self._flush()


# ----------------------------------------------------------------------------- driver

def run_problem(name, truth, J, method_names, seeds, budget, noise, plant, batched=None, cobyqa_seeds=None):
    """Regret arrays {method: (n_seeds, budget)} and per method: wall time per run [s], share of
    truly infeasible final recommendations, their worst true excess [% of bound], and the share of
    trials whose loop on ``plant`` (the linear model: eq. (18), or the ARX331 for (b) and (c)) is
    unstable [-], mean and largest over seeds."""
    regret, walls, infeas, worst, unstable = {}, {}, {}, {}, {}
    for mname in method_names:
        ss = seeds[:1] if (mname in DETERMINISTIC and not noise and batched is None) else seeds
        t0 = time.perf_counter()
        runs = []
        if batched is None:
            for s in ss:
                ev = noisy(truth, np.random.default_rng(1000 + s)) if noise else truth
                runs.append(METHODS[mname](ev, s, budget, noise))
        elif mname in NOT_THREAD_SAFE:
            ss = ss[:cobyqa_seeds] if cobyqa_seeds else ss
            for s in ss:
                runs.append(METHODS[mname](Batcher(batched, 1).client(s), s, budget, True))
        else:
            bat = Batcher(batched, len(ss))
            out = [None] * len(ss)

            def work(k, s):
                try:
                    out[k] = METHODS[mname](bat.client(s), s, budget, True)
                finally:
                    bat.done()
            th = [threading.Thread(target=work, args=(k, s)) for k, s in enumerate(ss)]
            [t.start() for t in th]
            [t.join() for t in th]
            runs = out
        walls[mname] = (time.perf_counter() - t0) / len(ss)
        R, bad, excess, unst = [], [], [], []
        for X, rows in runs:
            unst.append(float(np.mean(~eha.loop_margins(plant, np.asarray(X)[:budget]).stable)))
            rows = np.asarray(rows)
            rows = np.concatenate([rows, np.full(budget - len(rows), rows[-1] if len(rows) else -1)])
            X = np.asarray(X)
            Jt = np.full(budget, np.inf)
            ok = rows >= 0
            if ok.any():
                uniq = np.unique(rows[ok])
                vt = truth(X[uniq])
                jmap = dict(zip(uniq, vt["cost"]))
                fmap = dict(zip(uniq, violation(vt) == 0))
                Jt[ok] = [jmap[r] for r in rows[ok]]
                bad.append(not fmap[rows[-1]] if rows[-1] >= 0 else True)
                if rows[-1] >= 0:        # the final recommendation's true excess over its bounds [% of the bound]
                    k = int(np.flatnonzero(uniq == rows[-1])[0])
                    excess.append(max(0.0, max(100 * (vt[n][k] - b) / b for n, b in LIMITS.items())))
            else:
                bad.append(True)
            R.append((Jt - J) / J)
        if mname in DETERMINISTIC and not noise and batched is None:   # one run stands for every seed
            R = R * len(seeds)
            bad = bad * len(seeds)
        regret[mname], infeas[mname] = np.array(R), float(np.mean(bad))
        worst[mname] = max(excess) if excess else float("nan")
        unstable[mname] = (float(np.mean(unst)), float(np.max(unst)))
    return regret, {"wall": walls, "infeasible": infeas, "worst": worst, "unstable": unstable}


def fmt(x):
    return "inf" if not np.isfinite(x) else f"{100 * x:.2f}"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--seeds", type=int, default=None)
    ap.add_argument("--first-seed", type=int, default=0,
                    help="the seeds are FIRST_SEED, FIRST_SEED + 1, ... (a fresh seed set to confirm a setting "
                         "chosen on seeds 0-19)")
    ap.add_argument("--problems", default=None)
    ap.add_argument("--methods", default=None)
    ap.add_argument("--budget", type=int, default=None)
    ap.add_argument("--c-seeds", type=int, default=None)
    ap.add_argument("--c-budget", type=int, default=50)
    ap.add_argument("--tag", default=None, help="suffix of the result CSV names")
    ap.add_argument("--plot-only", action="store_true",
                    help="only draw results/bench_tuners.png from the convergence CSVs in results/")
    ap.add_argument("--table", action="store_true",
                    help="only print the README's Markdown table from the result CSVs in results/")
    ap.add_argument("--c-truth", default=None,
                    help="J*,Kp,Ki,Kd of problem (c) from an earlier run of this script (skips its brute force)")
    ap.add_argument("--skopt-seeds", type=int, default=3, help="seeds for skopt gp_minimize (slow)")
    ap.add_argument("--skopt-budget", type=int, default=50, help="budget for skopt gp_minimize (slow)")
    a = ap.parse_args(argv)
    if a.plot_only:
        plot_convergence(os.path.join(HERE, "results", "bench_tuners.png"))
        return
    if a.table:
        print(markdown_table())
        return
    n_seeds = a.seeds or (2 if a.quick else 20)
    budget = a.budget or (30 if a.quick else 100)
    problems = (a.problems or ("a,b" if a.quick else "a,b,a_noisy,b_noisy,c")).split(",")
    methods = list(METHODS)
    if a.methods:
        methods = [m for m in METHODS if m in a.methods.split(",")]
    skipped = []
    for m, mod in (("skopt gp_minimize", "skopt"), ("optuna TPE", "optuna")):
        try:
            __import__(mod)
        except ImportError:
            skipped.append(m)
    methods = [m for m in methods if m not in skipped]
    print(f"bench_tuners: seeds {n_seeds} (from {a.first_seed}), budget {budget}, problems {problems}, methods {methods}")
    print(f"skipped (not installed): {skipped or 'none'}")
    print("Steps 1-7: eha.tune(evaluate, space=paper.D, large_space=paper.D_LARGE, constraints=...)")
    model = arx_model()
    checks = [c for c in CHECKS if c <= budget]
    rows, conv, gt = [], [], {}
    for p in problems:
        noise = p.endswith("_noisy")
        base = p.replace("_noisy", "")
        t0 = time.perf_counter()
        if base == "c":
            truth = emulator_truth(model, noise=False)
            if a.c_truth:
                J, *g_star = map(float, a.c_truth.split(","))
                g_star, share = np.array(g_star), float("nan")
                print(f"[{p}] ground truth taken from --c-truth (an earlier run's brute force + polish)")
            else:
                g_star, J, share = ground_truth(truth, n_grid=(30, 11, 31), chunk=2000, cobyqa=False)
        else:
            plant = eha.paper.eq18_tf() if base == "a" else model
            truth = linear_truth(plant)
            if base not in gt:
                gt[base] = ground_truth(truth)
            g_star, J, share = gt[base]
        print(f"\n[{p}] ground truth J* = {J:.6f} cm² s at (Kp, Ki, Kd) = {np.round(g_star, 5).tolist()}, "
              f"feasible share of the grid {100 * share:.2f} %, {time.perf_counter() - t0:.1f} s")
        if base == "c":
            ss = list(range(a.first_seed, a.first_seed + (a.c_seeds or (2 if a.quick else 20))))
            b = min(a.c_budget, budget)
            rig_noisy = emulator_truth(model, noise=True)
            ms = [m for m in methods if m != "skopt gp_minimize"] if not a.methods else methods
            print(f"[{p}] {len(ss)} seeds in lockstep, budget {b}; methods {ms}; COBYQA (not thread-safe in "
                  f"scipy) runs its {len(ss)} seeds one after another"
                  + ("; skopt gp_minimize skipped on (c) (its GP refits are too slow for 20 seeds; "
                     "--methods with it runs it)" if "skopt gp_minimize" in methods and not a.methods else ""))
            reg, st = run_problem(p, truth, J, ms, ss, b, True, model, batched=rig_noisy)
        else:
            ss = list(range(a.first_seed, a.first_seed + n_seeds))
            b = budget
            reg, st = {}, {"wall": {}, "infeasible": {}, "worst": {}, "unstable": {}}
            for m in methods:
                slow = m == "skopt gp_minimize"
                s_m = ss[:a.skopt_seeds] if slow else ss
                b_m = min(b, a.skopt_budget) if slow else b
                if slow:
                    print(f"[{p}] skopt gp_minimize: {len(s_m)} seeds, budget {b_m} (GP refits make it slow)")
                r1, st1 = run_problem(p, truth, J, [m], s_m, b_m, noise, plant)
                reg.update(r1)
                for k in st:
                    st[k].update(st1[k])
        ch = [c for c in checks if c <= b]
        for m, R in reg.items():
            row = {"problem": p, "method": m, "seeds": R.shape[0], "wall per run [s]": round(st["wall"][m], 3),
                   "unstable trials mean [%]": round(100 * st["unstable"][m][0], 1),
                   "unstable trials max [%]": round(100 * st["unstable"][m][1], 1),
                   "infeasible rec. at end [%]": round(100 * st["infeasible"][m], 1),
                   "worst true excess at end [% of bound]": round(st["worst"][m], 2)}
            for c in ch:
                if c > R.shape[1]:
                    continue
                row[f"median @{c}"] = np.median(R[:, c - 1])
                row[f"p90 @{c}"] = np.quantile(R[:, c - 1], 0.9) if np.isfinite(R[:, c - 1]).all() else (
                    np.inf if np.mean(~np.isfinite(R[:, c - 1])) > 0.1 else np.quantile(
                        np.where(np.isfinite(R[:, c - 1]), R[:, c - 1], 1e300), 0.9))
            rows.append(row)
            med = np.median(R, axis=0)
            conv.extend({"problem": p, "method": m, "n": k + 1, "median regret": med[k]} for k in range(R.shape[1]))
        for c_ in conv:
            c_.setdefault("J*", J)
        t1 = time.perf_counter()
        if base == "c":          # its own noise per experiment, as the tuners' (client seed 100)
            g, n, _, trace = steps_1_7(Batcher(rig_noisy, 1).client(100), False, None)
            vt = truth(g[None])
            print(f"[{p}] Steps 1-7 (emulator, sensor noise on): {n} evaluations, regret "
                  f"{fmt((vt['cost'][0] - J) / J)} %, feasible {bool(violation(vt)[0] == 0)}, "
                  f"{time.perf_counter() - t1:.1f} s")
        else:
            g, n, _, trace = steps_1_7(truth, noise, np.random.default_rng(7))
            vt = truth(g[None])
            print(f"[{p}] Steps 1-7: {n} evaluations, regret {fmt((vt['cost'][0] - J) / J)} %, "
                  f"feasible {bool(violation(vt)[0] == 0)}, {time.perf_counter() - t1:.2f} s")
        conv.extend({"problem": p, "method": "Steps 1-7 (observed)", "n": k + 1, "median regret": (t - J) / J}
                    for k, t in enumerate(trace))
        for c_ in conv:
            c_.setdefault("J*", J)
        rows.append({"problem": p, "method": f"Steps 1-7 ({n} evals)", "seeds": 1,
                     "wall per run [s]": round(time.perf_counter() - t1, 3),
                     "infeasible rec. at end [%]": 0.0 if violation(vt)[0] == 0 else 100.0,
                     "regret at own budget": (vt["cost"][0] - J) / J})
        df = pd.DataFrame([r for r in rows if r["problem"] == p])
        show = df.copy()
        for col in show.columns:
            if col.startswith(("median", "p90", "regret")):
                show[col] = show[col].map(lambda x: "" if pd.isna(x) else fmt(x))
        print(f"[{p}] regret [%] (median and 90th percentile over seeds):")
        print(show.drop(columns=["problem"]).to_string(index=False))
    out = os.path.join(HERE, "results")
    os.makedirs(out, exist_ok=True)
    tag = a.tag if a.tag is not None else ("_quick" if a.quick else "")
    pd.DataFrame(rows).to_csv(os.path.join(out, f"bench_tuners{tag}.csv"), index=False)
    pd.DataFrame(conv).to_csv(os.path.join(out, f"bench_tuners_convergence{tag}.csv"), index=False)
    print(f"\nwrote {out}/bench_tuners{tag}.csv and bench_tuners_convergence{tag}.csv")
    if not a.quick:
        plot_convergence(os.path.join(out, "bench_tuners.png"))
    targets(pd.DataFrame(rows))


PROBLEM_NAMES = {"a": "(a) eq. (18)", "b": "(b) ARX331", "a_noisy": "(a) noisy", "b_noisy": "(b) noisy",
                 "c": "(c) emulator rig"}


def result_files(pattern):
    """CSVs of full runs in results/ matching ``pattern``, newest first (a newer row or curve wins)."""
    import glob

    files = sorted(glob.glob(os.path.join(HERE, "results", pattern)), key=os.path.getmtime, reverse=True)
    return [f for f in files if "quick" not in f and "smoke" not in f]


def markdown_table(files=None):
    """The benchmarks page's table (median (p90) regret [%]) from result CSVs of full runs: ``files`` in
    order (a row of an earlier file wins), by default every one in results/, the newest first."""
    if files is None:
        files = [f for f in result_files("bench_tuners*.csv") if "convergence" not in f]
    if not files:
        return "no result CSVs of a full run in results/"
    df = pd.concat([pd.read_csv(f) for f in files], ignore_index=True)
    order = {m: i for i, m in enumerate(METHODS)}
    key = df.method.where(~df.method.str.startswith("Steps"), "Steps 1-7")     # one Steps 1-7 row per problem
    df = df.assign(_key=key, _order=key.map(order).fillna(len(order))).drop_duplicates(["problem", "_key"])
    df = df.sort_values(["_order"], kind="stable")
    out = ["| problem | method | seeds | n = 10 | n = 20 | n = 30 | n = 50 | n = 100 | unstable trials, mean (worst seed) [%] "
           "| truly infeasible rec. at the end [%] (worst excess, % of bound) | wall per run [s] |",
           "|---" * 11 + "|"]
    for p in PROBLEM_NAMES:
        for _, r in df[df.problem == p].iterrows():
            m = str(r.method)
            if m.startswith("Steps"):
                out.append(f"| {PROBLEM_NAMES[p]} | Steps 1-7 (`eha.tune`, constrained) | 1 | "
                           f"{fmt(r['regret at own budget'])} at its {m.split('(')[1].split()[0]} evals | | | | | | "
                           f"{r['infeasible rec. at end [%]']:.0f} | {r['wall per run [s]']:.2f} |")
                continue
            cells = []
            for c in CHECKS:
                med, p90 = r.get(f"median @{c}"), r.get(f"p90 @{c}")
                cells.append("" if med is None or pd.isna(med) else f"{fmt(med)} ({fmt(p90)})")
            name = f"**{m}**" if m == "tune_adaptive" else m
            exc = r["worst true excess at end [% of bound]"]
            out.append(f"| {PROBLEM_NAMES[p]} | {name} | {r.seeds} | " + " | ".join(cells)
                       + f" | {r['unstable trials mean [%]']:.1f} ({r['unstable trials max [%]']:.1f}) | "
                       f"{r['infeasible rec. at end [%]']:.0f} ({0.0 if pd.isna(exc) else exc:.2f}) | "
                       f"{r['wall per run [s]']:.2f} |")
    return "\n".join(out)


def plot_convergence(out_png):
    """Median regret against evaluations, one panel per problem, from every convergence CSV in results/."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = result_files("bench_tuners_convergence*.csv")
    if not files:
        print("no convergence CSVs of a full run in results/: nothing to plot")
        return
    conv = pd.concat([pd.read_csv(f) for f in files], ignore_index=True)
    conv = conv.drop_duplicates(["problem", "method", "n"])
    probs = [p for p in ("a", "b", "a_noisy", "b_noisy", "c") if p in set(conv.problem)]
    fig, axes = plt.subplots(1, len(probs), figsize=(3.0 * len(probs), 2.8), sharey=True, squeeze=False)
    colours = {m: f"C{i}" for i, m in enumerate(list(METHODS) + ["Steps 1-7 (observed)"])}
    for ax, p in zip(axes[0], probs):
        for m, c in conv[conv.problem == p].groupby("method", sort=False):
            y = 100 * np.maximum(c["median regret"].to_numpy(float), 1e-4)
            ax.plot(c["n"], np.where(np.isfinite(y), y, np.nan), lw=2 if m == "tune_adaptive" else 1,
                    color=colours.get(m, "k"), label=m)
        ax.set(xscale="log", yscale="log", title=PROBLEM_NAMES.get(p, p), xlabel="evaluations [-]")
        ax.axhline(1.0, color="k", ls=":", lw=0.8)
    axes[0][0].set_ylabel("median regret [%] (floored at 1e-4 %)")
    handles = [plt.Line2D([], [], color=c, lw=2 if m == "tune_adaptive" else 1) for m, c in colours.items()]
    axes[0][-1].legend(handles, list(colours), fontsize=6, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    fig.tight_layout()
    fig.savefig(out_png, dpi=80)
    print(f"wrote {out_png}")


def targets(df):
    """Issue 8's targets, met or missed, from the measured table."""
    print("\nTargets (issue 8):")

    def get(p, m, col):
        s = df[(df.problem == p) & (df.method == m)]
        return float(s[col].iloc[0]) if len(s) and col in s and not pd.isna(s[col].iloc[0]) else None

    def line(text, val, lim):
        if val is None:
            print(f"  {text}: not measured")
        else:
            print(f"  {text}: {fmt(val)} % (target <= {100 * lim:g} %) -> {'met' if val <= lim else 'MISSED'}")
    for p in ("a", "b"):
        line(f"({p}) median @30", get(p, "tune_adaptive", "median @30"), 0.01)
        line(f"({p}) median @50", get(p, "tune_adaptive", "median @50"), 0.005)
        line(f"({p}) p90 @50", get(p, "tune_adaptive", "p90 @50"), 0.03)
    for p in ("a_noisy", "b_noisy", "c"):
        line(f"({p}) median @50", get(p, "tune_adaptive", "median @50"), 0.02)
    for p in df.problem.unique():
        u = get(p, "tune_adaptive", "unstable trials max [%]")
        if u is not None:
            print(f"  ({p}) unstable trials (loop on the linear model), worst seed: {u:.1f} % (target < 10 %) -> "
                  f"{'met' if u < 10 else 'MISSED'}")
    for p in df.problem.unique():
        for c in (30, 50):
            me = get(p, "tune_adaptive", f"median @{c}")
            if me is None:
                continue
            peers = {m: get(p, m, f"median @{c}") for m in df[df.problem == p].method
                     if m != "tune_adaptive" and not m.startswith("Steps")}
            peers = {m: v for m, v in peers.items() if v is not None}
            if peers:
                best_m = min(peers, key=peers.get)
                ok = all(me < v for v in peers.values())
                print(f"  ({p}) median @{c}: tune_adaptive {fmt(me)} % vs best peer {best_m} "
                      f"{fmt(peers[best_m])} % -> {'met' if ok else 'MISSED'}")


if __name__ == "__main__":
    main()
