# Fragment for notebooks/src/06_beyond_the_paper.py (part 2; the coordinator splices it in after part 1).
# Assumes part 1 defined:
#   model     the identified ARX331 (eha.arx(data[:1001], 3, 3, 1))
#   DURATION  step-test horizon [s]
#   SEED      seed of the sensor noise / random draws
# and the setup cell's imports: numpy as np, pandas as pd, matplotlib.pyplot as plt, ehatools as eha,
# from ehatools import paper.  Everything else it needs it defines here.

# %% [markdown]
# ## Part 2 · Tuning on the rig in ≤ 50 experiments
#
# Steps 1–7 spend 1000+ closed-loop evaluations: cheap on a model, hours on a rig (10 s per
# experiment plus a reset). The paper's metamodel idea becomes *adaptive* here
# (`eha.tune_adaptive`): after each round of experiments, cubic RBF interpolants with a linear
# tail (Gutmann 2001; Regis & Shoemaker 2007)
#
# $$ s(\mathbf{x}) = \sum_{i=1}^{n} \lambda_i \lVert \mathbf{x}-\mathbf{x}_i \rVert^3 + c_0 + \mathbf{c}^\top \mathbf{x} $$
#
# are fitted to log ISE **and to every constraint** (overshoot, Ms), over the gains scaled to
# the unit box. The next experiment minimises the cost surrogate subject to the constraint
# surrogates inside a trust region around the best feasible experiment (as Regis' COBRA), or,
# every other round, is the candidate near it with the least merit
# $w\,V + (1-w)\,D$ (scaled surrogate value $V$, closeness to past experiments $D$). With
# sensor noise, the recommendation is the observed-feasible experiment with the least
# *smoothed* surrogate ISE, not the luckiest observation.
#
# The problem is issue 8's: minimise the step ISE subject to overshoot ≤ 5 % and Ms ≤ 1.6 over a
# wide box, starting from Table 2's gains. Each "experiment" is one step test on the emulator
# with sensor noise; Ms comes from the identified model (it is not measurable in one step test).

# %% tags=["parameters"]
BOX = np.array([[0.1, 6.0], [0.0, 1.0], [0.0, 0.3]])   # Kp [V/cm], Ki [V/(cm s)], Kd [V s/cm]
LIMITS = {"overshoot": 5.0, "Ms": 1.6}                   # [%], [-]
BUDGET = 50                                              # experiments
BATCH = 5          # experiments proposed per round (a rig runs 1; the emulator runs 5 at once, so this renders fast)
BENCH_CSVS = ["../tests/benchmarks/results/bench_tuners_convergence_c.csv",    # written by bench_tuners.py
              "../tests/benchmarks/results/bench_tuners_convergence_c2.csv"]

# %%
x_start = np.array(paper.TABLE2["sine"])                 # Table 2's gains, the safe start
n_runs = [0]


def rig_experiment(gains):
    """Step tests on the emulated rig (sensor noise on, a new noise draw per call)."""
    n_runs[0] += 1
    run = eha.run_closed_loop(gains, "step", duration=DURATION, noise=True, seed=SEED + n_runs[0])
    m = eha.margins(model, gains)
    ok = m.stable & np.isfinite(run.integrals.ise)
    return {"cost": np.where(ok, run.integrals.ise, np.inf),
            "overshoot": np.where(ok, run.step.overshoot, np.inf), "Ms": np.where(ok, m.Ms, np.inf)}


adaptive = eha.tune_adaptive(rig_experiment, BOX, x0=x_start, budget=BUDGET, constraints=LIMITS,
                             seed=SEED, batch=BATCH, noise=True)
adaptive.history.round(4).tail(5)

# %% [markdown]
# The recommendation and the safety record of the search (unstable trials and trials that broke a
# constraint, out of all experiments):

# %%
# NBVAL_CHECK_OUTPUT
print(f"experiments: {adaptive.n_evaluations} in {adaptive.n_rounds} rounds ({adaptive.stop_reason})")
print("recommended (Kp, Ki, Kd):", np.round(adaptive.gains, 2).tolist())
print(f"observed ISE {adaptive.cost:.3f} cm^2 s, overshoot {adaptive.constraints['overshoot']:.1f} %, "
      f"Ms {adaptive.constraints['Ms']:.2f}")
print(f"unstable trials: {adaptive.n_unstable}, constraint-breaking trials: {adaptive.n_infeasible}")
assert adaptive.n_evaluations <= BUDGET and adaptive.feasible
assert adaptive.constraints["overshoot"] <= LIMITS["overshoot"] and adaptive.constraints["Ms"] <= LIMITS["Ms"]
assert adaptive.unstable_fraction < 0.1

# %% [markdown]
# ### The recommended gains against Table 2's on the emulator
# Both step tests with the same sensor-noise draw (`SEED`).

# %%
compare = eha.run_closed_loop(np.vstack([adaptive.gains, x_start]), "step", duration=DURATION, noise=True,
                              seed=SEED)
ise_rec, ise_t2 = compare.integrals.ise
fig, ax = plt.subplots(figsize=(6, 3))
ax.plot(compare.t, compare.r, "k:", label="reference")
ax.plot(compare.t, compare.y[0], label=f"tune_adaptive {np.round(adaptive.gains, 3).tolist()}")
ax.plot(compare.t, compare.y[1], label=f"Table 2 {x_start.tolist()}")
ax.set(xlabel="time [s]", ylabel="position deviation [cm]", title="step on the emulated rig")
ax.legend(fontsize=7)
plt.show()

# %%
# NBVAL_CHECK_OUTPUT
print(f"emulator step ISE: tune_adaptive {ise_rec:.3f} cm^2 s, Table 2's gains {ise_t2:.3f} cm^2 s "
      f"(ratio {ise_rec / ise_t2:.2f})")
print(f"overshoot: {compare.step.overshoot[0]:.1f} % vs {compare.step.overshoot[1]:.1f} %; "
      f"rise time {compare.step.rise_time[0]:.2f} s vs {compare.step.rise_time[1]:.2f} s")
assert ise_rec < 0.6 * ise_t2

# %% [markdown]
# ### Convergence: best feasible ISE against experiments
# This run's recommendation after each experiment (its observed ISE; with noise the pick is by the
# smoothed surrogate, so the curve need not fall monotonically), beside the medians of
# `tests/benchmarks/bench_tuners.py` on the same emulator problem (problem (c), read from its
# committed CSVs, **not recomputed here**: 3 seeds (COBYQA 2), one experiment per round) and Steps 1–7's
# best feasible ISE over its 1000+ evaluations from the same benchmark run. The benchmark's curves
# are `J* (1 + median regret)` with its brute-force emulator optimum `J*`.

# %%
bench = pd.concat([pd.read_csv(f) for f in BENCH_CSVS]).drop_duplicates(["method", "n"])
fig, ax = plt.subplots(figsize=(7.5, 3.2))
h = adaptive.history
ax.step(np.arange(1, len(h) + 1), np.where(h["feasible"].cummax(), h["best cost"], np.nan), where="post",
        lw=2, label=f"this run (batch {BATCH}), observed ISE of the pick")
for method, b in bench.groupby("method", sort=False):
    b = b[np.isfinite(b["median regret"])]
    ax.plot(b["n"], b["J*"] * (1 + b["median regret"]), lw=1, label=f"bench median: {method}")
ax.axhline(bench["J*"].iloc[0], color="k", ls=":", lw=1, label="bench J* (emulator, brute force)")
ax.set(xscale="log", yscale="log", xlabel="experiments", ylabel="best feasible step ISE [cm$^2$ s]")
ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.02, 1.0))
plt.show()

# %%
# NBVAL_CHECK_OUTPUT
j_star = float(bench["J*"].iloc[0])
steps = bench[bench["method"].str.startswith("Steps")]
print(f"benchmark J* on the emulator: {j_star:.3f} cm^2 s; this run's regret vs J* "
      f"{100 * (ise_rec - j_star) / j_star:.0f} % (noisy measurement)")
print(f"Steps 1-7 (bench): {int(steps['n'].max())} evaluations to a best feasible ISE of "
      f"{j_star * (1 + steps['median regret'].iloc[-1]):.3f} cm^2 s")
assert int(steps["n"].max()) > 20 * BUDGET
