# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---


# %% [markdown]
# # 07 · Tuning on the rig in ≤ 50 experiments
#
# Steps 1–7 spend 1000+ closed-loop evaluations: cheap on a model, hours on a rig (10 s per
# experiment plus a reset). Here notebook 06's constrained problem (least step ISE with
# overshoot ≤ 5 % and Ms ≤ 1.6 over the wide box) is solved by an adaptive RBF surrogate
# (`eha.tune_adaptive`) from Table 2's gains, each experiment one noisy step test on the twin,
# against Steps 1–7's 1000+ evaluations on the same rig; and against the peer tuners of
# `eha.peers` (COBYQA, Nelder–Mead, differential evolution, random search) on the identified model,
# several seeds, the same budget. Notebook 06's brute-force optimum of the model is recomputed here
# as the reference $J^*$.
#
# The experiments run on the twin of the record: the shipped emulator, or the emulator calibrated
# on a user's record (`CALIBRATION`, notebook 09). Without a twin the notebook ends after the peer
# comparison, which runs on the identified model.

# %%
import time

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import ehatools as eha
from ehatools.notebook import finding, notebook_setup, use_workbook_style

use_workbook_style()

# %% tags=["parameters"]
RECORD = "../data/eha_multisine.csv"
COLUMNS = None           # column mapping by name or 0-based index, as in notebook 01
TS = None                # sampling time [s] of a file without a time column
POSITION_UNIT = None     # position unit where the file gives none
READ = None              # text reader options, as in notebook 01
SCALE = None             # per-channel scalings, as in notebook 01
TIME_TOLERANCE = 0.01    # time-stamp tolerance [fraction of Ts]
RESAMPLE = None          # channels at different rates, as in notebook 01
ORDERS = (3, 3, 1)
ESTIMATION = (1, 1001)
VALIDATION = (1001, 2000)
OFFSET = "keep"          # as in notebook 01: "keep", "remove" or "estimate"
CONTROLLER = None        # a closed-loop record's controller, as in notebook 02; None: an open-loop record
CALIBRATION = None       # calibrate the emulator on the record, as in notebook 09; None: the shipped emulator
DURATION = 10.0                                   # [s]
U_LIMITS = (-10.0, 10.0)                          # command range [command unit]; the paper valve: +-10 V
SEED = 0                                          # sensor-noise seed of every "experiment"
BOX = [[0.1, 6.0], [0.0, 1.0], [0.0, 0.3]]        # Kp, Ki, Kd bounds per cm: V/cm, V/(cm s), V s/cm (converted)
GRID = (36, 11, 31)                               # brute-force grid points per gain (12 276 sets)
CONSTRAINTS = {"overshoot": 5.0, "Ms": 1.6}       # upper bounds [%], [-]
LOAD_V = 1.0                                      # load step at the valve input, model [command unit]
BUDGET = 50                                       # experiments
BATCH = 5                # experiments per round (a rig runs 1; the emulator runs 5 at once: fast)
N_SEEDS = 5              # seeds of the peer comparison on the identified model

# %% [markdown]
# ## The identified model, the twin and the reference optimum
# Identification by the same call as notebooks 01–06 and the twin by `eha.twin_of`, both through
# `notebook_setup` (as in notebook 06), and notebook 06's constrained optimum of the model by
# brute force plus polish: $J^*$.

# %%
# NBVAL_CHECK_OUTPUT
setup = notebook_setup(RECORD, COLUMNS, TS, POSITION_UNIT, ORDERS, ESTIMATION, VALIDATION, OFFSET,
                           CONTROLLER, CALIBRATION,
                           read=READ, scale=SCALE, time_tolerance=TIME_TOLERANCE, resample=RESAMPLE)
model, (pos_unit, cmd_unit) = setup.model, setup.units   # the units of every label below
print(setup.capabilities())
record_plan = setup.design(U_LIMITS, None, BOX, CONTROLLER)   # the paper's box and start on the shipped record, else proposed
box = record_plan.box                                # the gain bounds in the record's units
setup.check_u_limits(U_LIMITS)                # a WARNING where U_LIMITS is +-10 V but the command is not in V
opt = eha.constrained_optimum(model, box, "step_ise", CONSTRAINTS, shape=GRID, duration=DURATION, load=LOAD_V,
                              **record_plan.criteria_kw(), **setup.weights)   # the rig's set-point weights b, c (CONTROLLER), kept
print(f"{setup.summary()}; J* = {opt.cost:.4f} {pos_unit}² s" if record_plan.shipped else
      f"{setup.summary()}; J* = {opt.cost:.4g} {pos_unit}² s\n{record_plan.describe()}")

# %% [markdown]
# ## The peer tuners, on the identified model
# Each run of the full comparison on the emulator costs minutes (a single-gain
# emulator run is about 0.6 s), so here every method tunes the **identified model** instead: the same
# constrained objective through `eha.evaluator(model, "step_ise", CONSTRAINTS)`, the same box,
# safe start and `BUDGET`, one experiment per round, `N_SEEDS` seeds (COBYQA and Nelder–Mead are
# deterministic: one run). Each peer (`eha.peers`) recommends its best observed-feasible
# evaluation; the right panel of the figure below is the median over seeds of that recommendation's ISE, and
# `tune_adaptive` runs beside them on the same seeds. (The full 20-seed comparison, with
# observation noise and the emulator problem, is `python tests/benchmarks/bench_tuners.py`; its
# table is in the README. No number of it is shown here.)

# %%
x_start = record_plan.start       # Table 2's gains on the shipped record (the paper's), a gentle P loop on any other
model_eval = eha.evaluator(model, "step_ise", CONSTRAINTS, duration=DURATION, **record_plan.criteria_kw(), **setup.weights)
seeds = range(SEED, SEED + N_SEEDS)
traces = {"tune_adaptive": []}
for s in seeds:
    ha = eha.tune_adaptive(model_eval, box, x0=x_start, budget=BUDGET, seed=s).history
    traces["tune_adaptive"].append(ha["best_cost"].to_numpy())
for name in eha.peers.PEERS:
    peer_runs = [eha.peers.run_peer(name, model_eval, box, x0=x_start, budget=BUDGET, seed=s)
                 for s in (seeds if name in ("diff. evolution", "random search") else [SEED])]
    traces[name] = [np.pad(r.history["best_cost"].to_numpy(), (0, BUDGET - r.n_evaluations), mode="edge")
                    for r in peer_runs]
median = {name: np.median(np.array(t), axis=0) for name, t in traces.items()}
# optimiser-path figures: printed here and asserted with tolerances below, not compared between machines
print(f"median regret against J* on the identified model ({N_SEEDS} seeds) [%]:")
at = [n for n in (10, 30, BUDGET) if n <= BUDGET]
for name, m in median.items():
    print(f"  {name:16s}" + "".join(f"  @{n}: {100 * (m[n - 1] - opt.cost) / opt.cost:7.2f}" for n in at))

# %% [markdown]
# ## The experiments, on the twin
# The rest of this notebook runs its experiments on the twin; without one it ends here.

# %%
setup.end_unless(setup.has_twin, f"{setup.no_twin}: the experiments run on the twin")

# %% [markdown]
# ### The adaptive surrogate
# The paper's metamodel idea becomes *adaptive* here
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
# sensor noise each surrogate gets its own cross-validated smoothing, and the recommendation is
# the experiment with the least *smoothed* ISE among those feasible both as measured and by the
# smoothed constraint surrogates, not the luckiest observation.
#
# The problem is notebook 06's: minimise the step ISE subject to `CONSTRAINTS` over `BOX`, starting
# from Table 2's gains (on a user's record: the plan's start, a gentle P loop), within `BUDGET`
# experiments. Each "experiment" is one step test on the
# emulator with its own sensor-noise draw (a batch of `BATCH` is `BATCH` separate experiments); Ms comes from the identified model (it is not measurable in one
# step test). `eha.emulator_evaluator(params=setup.twin.params, plant=model)` is that experiment: it holds the
# constraints, gives every experiment its own noise seed (spawned from `SEED + 1`) and counts them;
# a gain set whose *model* loop is unstable gets Ms = inf, so it counts as a constraint-breaking
# trial (its emulator step test still ran).

# %%
twin_experiment = eha.emulator_evaluator(cost="step_ise", constraints=CONSTRAINTS, plant=model, seed=SEED + 1, duration=DURATION,
                               **setup.twin.run_kw(), **record_plan.run_kw(), **setup.weights)
tuned_adaptive = eha.tune_adaptive(twin_experiment, box, x0=x_start, budget=BUDGET, seed=SEED, batch=BATCH, noise=True)
tuned_adaptive.history.round(4).tail(5)

# %% [markdown]
# The recommendation and the safety record of the search, out of all experiments: the trials whose
# loop on the identified model is unstable (the emulator's ±10 V saturation keeps such a step test
# finite, so the twin's ISE does not flag them), failed runs (infinite cost) and trials that broke
# a constraint:

# %%
# optimiser-path figures (the search on noisy experiments: a last-bit difference between machines can move
# a path), printed here and held to tolerances in the checks at the end, not compared between machines
print(f"{setup.twin.label}: {tuned_adaptive.n_evaluations} experiments in {tuned_adaptive.n_rounds} rounds ({tuned_adaptive.stop_reason})")
print("recommended (Kp, Ki, Kd):", np.round(tuned_adaptive.gains, 2).tolist())
print(f"observed ISE {tuned_adaptive.cost:.4g} {pos_unit}² s, overshoot {tuned_adaptive.values['overshoot']:.1f} %, "
      f"Ms {tuned_adaptive.values['Ms']:.2f}")
model_unstable = int((~eha.loop_margins(model, tuned_adaptive.evaluated).stable).sum())   # the loop on the identified model
print(f"trials unstable on the identified model: {model_unstable} (failed runs: {tuned_adaptive.n_unstable}); "
      f"constraint-breaking trials: {tuned_adaptive.n_infeasible}")
eha.report_design("tune_adaptive", tuned_adaptive.gains, model, DURATION, **record_plan.sim_kw("step"),
                  **setup.weights)   # the recommendation: summary.json
eha.report("tune_adaptive_observed_ise", tuned_adaptive.cost, tuned_adaptive.units.get("cost", ""))   # in the experiments

# %% [markdown]
# ### The recommended gains against Table 2's
# Both step tests on the twin with the same sensor-noise draw (`SEED`). The figure is the
# response's own `plot()`: position and command of each gain set.

# %%
G2 = np.vstack([tuned_adaptive.gains, x_start])
step_tests = eha.run_closed_loop(G2, "step", duration=DURATION, seed=SEED, **setup.twin.run_kw(), **record_plan.run_kw())
ise_rec, ise_t2 = step_tests.ise
step_axes = step_tests.plot(u_limits=U_LIMITS, labels=[f"tune_adaptive {np.round(tuned_adaptive.gains, 3).tolist()}",
                                              f"{record_plan.start_label} {np.round(x_start, 4).tolist()}"])
step_axes[0].set_title(f"step on the {setup.twin.label}")
plt.show()

# %%
# the recommended gains' step test (an optimiser-path figure: not compared, checked at the end)
print(f"{setup.twin.label} step ISE: tune_adaptive {ise_rec:.4g} {pos_unit}² s, {record_plan.start_label}'s gains {ise_t2:.4g} {pos_unit}² s "
      f"(ratio {ise_rec / ise_t2:.2f})")
print(f"overshoot: {step_tests.step.overshoot[0]:.1f} % vs {step_tests.step.overshoot[1]:.1f} %; "
      f"rise time {step_tests.step.rise_time[0]:.2f} s vs {step_tests.step.rise_time[1]:.2f} s")

# %% [markdown]
# ### Convergence: best feasible ISE against experiments
# Left: this run's recommendation after each experiment (its observed ISE; with noise the pick is
# by the smoothed surrogate, so the curve need not fall monotonically) beside Steps 1–7
# (`eha.tune(evaluate=twin_experiment, space=record_plan.space, large_space=record_plan.large_space)`: Table 1's D and D′ on
# the shipped record, the spaces proposed from the model on any other, with a metamodel
# per constraint) on the same experiments: its best observed-feasible ISE over its 1000+
# evaluations. Both are computed here, and notebook 06's brute-force constrained optimum of the model
# ($J^*$, 12 000+ exact evaluations) is drawn for reference.

# %%
t0 = time.perf_counter()
steps = eha.tune(evaluate=twin_experiment, space=record_plan.space, large_space=record_plan.large_space)   # the constraints: the evaluator's
t_steps = time.perf_counter() - t0
hs = steps.history
steps_trace = hs["best_cost"].to_numpy()
h = tuned_adaptive.history
adaptive_trace = np.where(np.isfinite(h["best_cost"]), h["best_cost"], np.nan)

# %%
fig, axs = plt.subplots(1, 2, figsize=(11, 3.4), sharey=True)
ise_label = ("best feasible step ISE", f"{pos_unit}² s")
eha.plot_convergence({f"tune_adaptive (batch {BATCH})": adaptive_trace, "Steps 1–7": steps_trace}, ax=axs[0],
                     reference=opt.cost, ylabel=ise_label, step=True)
axs[0].set_title(f"on the {setup.twin.label} (this run)")
eha.plot_convergence(median, ax=axs[1], reference=opt.cost, ylabel=ise_label)
axs[1].set_title(f"on the identified model ({N_SEEDS} seeds, median)")
plt.show()

# %%
# optimiser-path figures (evaluation counts, regrets of finite budgets): a last-bit difference between
# machines can move a path, so they are printed here and asserted with tolerances below, not compared
print(f"the constrained optimum of the model: J* = {opt.cost:.4g} {pos_unit}² s; this run's pick: step ISE "
      f"{ise_rec:.4g} {pos_unit}² s in its step test on the {setup.twin.label} above, {100 * (ise_rec - opt.cost) / opt.cost:+.1f} % "
      f"against J* (noisy measurement)"
      + f"; its ISE observed in the search {tuned_adaptive.cost:.4g} {pos_unit}² s")
feasible_ise = lambda v: f"{v:.4g} {pos_unit}² s" if np.isfinite(v) else "none feasible"
print(f"Steps 1-7 on the {setup.twin.label}: {steps.n_evaluations} evaluations, best feasible ISE {feasible_ise(steps_trace[-1])} "
      f"at {np.round(steps.gains, 4).tolist()}; tune_adaptive: "
      f"{feasible_ise(np.fmin.reduce(adaptive_trace, initial=np.inf))} "
      f"in {tuned_adaptive.n_evaluations}")

# %%
print(f"Steps 1-7: {t_steps:.1f} s; {setup.twin.label} experiments: {twin_experiment.n_evaluations}; "
      f"the peer comparison: {sum(len(t) for t in traces.values())} runs")

# %% [markdown]
# On the shipped data Steps 1–7 stay inside Table 1's spaces, which do not reach the constrained
# optimum of the wide box: after 1000+ rig runs their best feasible ISE is about three times
# what `tune_adaptive` reaches in `BUDGET` = 50. On its identified model, where the peers run,
# `tune_adaptive`'s median is within 1 % of the brute-force optimum at 50 evaluations and below
# every peer's median; COBYQA from the safe start is the closest peer, the global methods
# (differential evolution, random search) are still far off at 50.

# %% [markdown]
# ## Summary
# On the shipped data the adaptive RBF surrogate reaches the constrained optimum on the noisy
# twin within `BUDGET` = 50 experiments from Table 2's gains, without an unstable trial,
# where Steps 1–7 spend 1000+ evaluations on the same rig and stay at about three times its ISE;
# on the identified model its median over seeds beats every peer tuner at the same budget.
# Notebook 08 asks whether such gains hold on other rigs.
#
# ## Checks
# The claims of the text, on this run: asserted on the shipped record (optimiser-path figures with
# tolerances), printed as warnings on another record.

# %%
regret = {name: (m[-1] - opt.cost) / opt.cost for name, m in median.items()}
assert tuned_adaptive.n_evaluations <= BUDGET
assert twin_experiment.n_evaluations == tuned_adaptive.n_evaluations + steps.n_evaluations   # the evaluator's count
assert steps.n_evaluations > 20 * BUDGET
finding(np.isfinite(steps_trace[-1]), f"Steps 1-7 found no gain set of {record_plan.space.name} and {record_plan.large_space.name} "
            f"that meets the bounds on the {setup.twin.label}", strict=setup.shipped)
assert all(np.all(np.diff(m[np.isfinite(m)]) <= 1e-12) for name, m in median.items() if name != "tune_adaptive")
finding(tuned_adaptive.feasible and all(tuned_adaptive.values[k] <= b for k, b in CONSTRAINTS.items()),
            f"tune_adaptive's recommendation is not feasible as observed ({tuned_adaptive.values}): raise BUDGET",
            strict=setup.shipped)
finding(max(model_unstable, tuned_adaptive.n_unstable) < 0.1 * tuned_adaptive.n_evaluations,
            f"{max(model_unstable, tuned_adaptive.n_unstable)} of {tuned_adaptive.n_evaluations} trials were unstable "
            "(10 % allowed): start from safer gains or narrow BOX", strict=setup.shipped)
finding(ise_rec < 0.6 * ise_t2, f"tune_adaptive's step ISE is {ise_rec / ise_t2:.2f} x the {record_plan.start_label} gains' on the {setup.twin.label} "
            "(the text says below 0.6)", strict=setup.shipped)
finding(min(regret.values()) > -0.01, f"a tuner beat the brute-force J* by {-100 * min(regret.values()):.1f} % "
            "(1 % allowed): refine GRID", strict=setup.shipped)
if setup.shipped:                                    # the shipped data: the claims of the text
    assert np.nanmin(adaptive_trace) < 0.5 * steps_trace[-1]
    assert regret["tune_adaptive"] < 0.01 and all(regret["tune_adaptive"] < r for k, r in regret.items()
                                                   if k != "tune_adaptive")
print("checks done")
