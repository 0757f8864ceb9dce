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
# # 06 · Beyond the paper: engineering criteria, tuning in few experiments
#
# Notebooks 01–05 reproduce the paper; this one asks what an engineer needs before gains go on a rig.
#
# **Part 1 · Margins, load rejection, noise and the Pareto front.** Over Table 1's spaces the ISE
# falls monotonically towards one corner, and Steps 1–7 return that corner: the answer is decided
# by the box, not by the rig. ISE alone also misleads on an integrating plant (ISE-optimal loops
# drift towards PD-like controllers with poor load rejection; Ali & Majhi, ISA Transactions 49,
# 2010). Before gains go on a rig an engineer checks the sensitivity peak Ms, the gain and phase
# margins, the response to a load, the valve command and how much sensor noise reaches the valve.
# We compute all of them, exactly for the discrete loop of Fig. 8, for more than 10⁴ gain sets of
# a wide box in one batch; draw the Pareto fronts; find the best step ISE subject to
# overshoot ≤ 5 % and Ms ≤ 1.6; and compare it with the classical baselines (SIMC, a 60°
# phase-margin design, Ziegler–Nichols, the paper's Table 2 and Steps 1–7) on the identified model
# and on the emulated rig.
#
# **Part 2 · Tuning on the rig in ≤ 50 experiments.** The same constrained problem, solved by an
# adaptive RBF surrogate (`eha.tune_adaptive`) from Table 2's gains, each experiment one noisy
# step test on the emulated rig, against Steps 1–7's 1000+ evaluations on the same rig; and
# against the peer tuners of `eha.peers` (COBYQA, Nelder–Mead, differential evolution, random
# search) on the identified model, several seeds, the same budget.
#
# **Part 3 · Robust gains over rig uncertainty.** No rig is the nominal one: gains chosen on the
# nominal emulator and gains chosen for the worst 10 % (CVaR) of 16 sampled rigs (bulk modulus,
# supply pressure, load mass, valve gain and lag, friction, leakage, each range from its source)
# meet 200 fresh rigs; the price of robustness in nominal ISE, and which parameter hurts most.
#
# On a user's record (`CSV_PATH` with another sampling time than the paper's Ts = 0.05 s) the
# emulator parts (part 1's emulator columns, part 2's rig experiments, all of part 3) are skipped
# with a visible note; the criteria, Pareto fronts and baselines run on the identified model, and
# part 2 tunes on that model instead, labelled so. `QUICK = True` shortens part 3 (CI only).

# %% tags=["sliders"]
import time

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import ehatools as eha
from ehatools import paper

eha.use_workbook_style()

# %% tags=["parameters", "sliders"]
CSV_PATH = "../data/eha_multisine.csv"
COLUMNS = None           # column mapping by name or 0-based index, as in notebook 01
TS = None                # sampling time [s] of a file without a time column
POSITION_UNIT = None     # position unit where the file gives none
ORDERS = (3, 3, 1)
ESTIMATION = (1, 1001)
VALIDATION = (1001, 2000)
OFFSET = "keep"          # as in notebook 01: "keep", "remove" or "estimate"
DURATION = 10.0                                   # [s]
REFERENCES = {"step": dict(amplitude=1.0), "sine": dict(amplitude=1.0, frequency=0.1)}  # [position unit], [Hz]
U_LIMITS = (-10.0, 10.0)                          # valve command range [V]
SEED = 0                                          # sensor-noise seed of every "experiment"
BOX = [[0.1, 6.0], [0.0, 1.0], [0.0, 0.3]]        # Kp [V/cm], Ki [V/(cm s)], Kd [V s/cm] (data's units)
GRID = (36, 11, 31)                               # brute-force grid points per gain (12 276 sets)
CONSTRAINTS = {"overshoot": 5.0, "Ms": 1.6}       # upper bounds [%], [-]
LOAD_V = 1.0                                      # load step at the valve input, model [command unit]
LOAD_N = 3000.0                                   # load force step on the emulator [N]
BUDGET = 50                                       # part 2: experiments
BATCH = 5                # part 2: experiments per round (a rig runs 1; the emulator runs 5 at once: fast)
N_SEEDS = 5              # part 2: seeds of the peer comparison on the identified model
QUICK = False            # part 3: True runs fewer scenarios and a coarser grid (for CI); the full run is the default
N_SCENARIOS = 200        # part 3: fresh evaluation scenarios (60 with QUICK)
N_DESIGN = 16            # part 3: design scenarios of the robust optimum (8 with QUICK)
ALPHA = 0.9              # part 3: CVaR level [-]
ROBUST_KP = (0.5, 8.0, 13)               # part 3 grid: Kp geometric from, to [V/cm], points (7 with QUICK)
ROBUST_KI = (0.0, 0.04)                  # ... Ki values [V/(cm s)]
ROBUST_KD = (0.0, 0.005, 0.01, 0.015)    # ... Kd values [V s/cm]

# %% [markdown]
# ## The identified model
# Identification by the same call as notebooks 01–05; the emulator is the paper's rig at
# Ts = 0.05 s, so it takes part only for data at that sampling time.

# %% tags=["sliders"]
data = eha.load_record(CSV_PATH, COLUMNS, Ts=TS, position_unit=POSITION_UNIT)
idn = eha.identify(data, ORDERS, ESTIMATION, VALIDATION, offset=OFFSET)
model = idn.model
X, U = eha.unit_labels(data)                  # position and command units of every label below
EMULATOR = bool(np.isclose(model.Ts, paper.TS, rtol=1e-6))   # the emulator is the paper's rig at Ts = 0.05 s
print(f"ARX{''.join(map(str, ORDERS))}, Ts = {model.Ts} s")
if not EMULATOR:
    print(f"NOTE: this data has Ts = {model.Ts:.6g} s; the emulator is the paper's rig at Ts = {paper.TS} s: "
          "its columns, part 2's rig experiments and the emulator plots are skipped; part 2 tunes on the model.")

# %% [markdown]
# ## Part 1 · Every criterion for 12 276 gain sets, in one batch
# `eha.constrained_optimum` evaluates the whole grid of the wide box with `eha.evaluate_criteria`:
# the step, sine and load responses of the discrete loop (ISE $=\sum_k e_k^2 T_s$, overshoot,
# peak $|u|$), and from the frequency response of $L = C(z)P(z)$ on $(0, \pi/T_s]$
# $M_s=\max|1/(1+L)|$, $M_t=\max|L/(1+L)|$, the gain and phase margins, and the noise gain
# $\|{-C}/(1+CP)\|_2$ (std of the valve command per unit std of white sensor noise).
# It then minimises the step ISE subject to the bounds: the best feasible grid point, polished by
# scipy's COBYQA with the bounds as explicit constraints.

# %% tags=["sliders"]
t0 = time.perf_counter()
opt = eha.constrained_optimum(model, BOX, "step_ise", CONSTRAINTS, shape=GRID, duration=DURATION, load=LOAD_V)
elapsed = time.perf_counter() - t0
batch = opt.info["batch"]                      # the criteria of every grid point
J = np.where(batch.stable, batch["step_ise"], np.inf)
free = int(np.argmin(J))

# %%
# NBVAL_CHECK_OUTPUT
print(f"{batch.gains.shape[0]} gain sets; stable {batch.stable.mean():.1%}; feasible {opt.info['grid_feasible_fraction']:.1%}")
print(f"constrained optimum: Kp = {opt.gains[0]:.3f} {U}/{X}, Ki = {opt.gains[1]:.3f} {U}/({X} s), "
      f"Kd = {opt.gains[2]:.4f} {U} s/{X}, step ISE {opt.cost:.4f} {X}² s")
print(f"unconstrained best of the grid: Kp = {batch.gains[free, 0]:.2f}, Ki = {batch.gains[free, 1]:.2f}, "
      f"Kd = {batch.gains[free, 2]:.3f}: ISE {J[free]:.4f} {X}² s, Ms {batch['Ms'][free]:.2f}, "
      f"overshoot {batch['overshoot'][free]:.0f} %")

# %%
print(f"batch + polish: {opt.n_evaluations} evaluations in {elapsed:.1f} s")
assert opt.feasible and opt.cost >= J[free] - 1e-12
assert not EMULATOR or 0.06 < opt.cost < 0.08, opt.cost                 # the shipped data
assert not EMULATOR or (batch["Ms"][free] > CONSTRAINTS["Ms"] and batch["overshoot"][free] > CONSTRAINTS["overshoot"])

# %% [markdown]
# On the shipped data, unconstrained, the ISE runs to a loop with a large sensitivity peak and
# double-digit overshoot; the bounds move the optimum inside the box, to a PD-like loop (Ki ≈ 0)
# with a small derivative. (The issue that asked for this notebook measured the same problem at
# (4.844, 0, 0.00667) with J* = 0.068388 cm² s.)
#
# ## The baselines
# Computed by the package for this model (`eha.baselines`; rules in `ehatools/baselines.py`):
# SIMC for an integrating plant with delay (Skogestad 2003), a PID/PI with 60° phase margin at the
# largest crossover that keeps a 6 dB gain margin (in the spirit of MATLAB `pidtune`'s default
# target), Ziegler–Nichols from the model's ultimate gain and period, the paper's Table 2 gains,
# Steps 1–7 on Table 1, and the constrained optimum.

# %%
base = eha.baselines(model, CONSTRAINTS, optimum=opt, tune_kw=dict(duration=DURATION))
G = np.array(list(base.values()))
crit = eha.evaluate_criteria(model, G, duration=DURATION, load=LOAD_V)
ku = eha.ziegler_nichols(model)
print(f"ultimate gain Ku = {ku[1]:.2f} {U}/{X}, period Tu = {ku[2]:.3f} s = {ku[2] / model.Ts:.1f} Ts"
      + (" (Tu = 2 Ts: the crossover is at Nyquist)" if np.isclose(ku[2], 2 * model.Ts) else ""))

# %% [markdown]
# ## Pareto fronts
# Every stable gain set of the batch; the dashed front keeps only the sets with overshoot ≤ 5 %.

# %%
ok_os = batch["overshoot"] <= CONSTRAINTS["overshoot"]
marks = {k: (crit["Ms"][i], crit["step_ise"][i]) for i, k in enumerate(base)}
fig, axs = plt.subplots(1, 2, figsize=(10, 3.8))
eha.plot_pareto(batch["Ms"], J, feasible=ok_os, marks=marks, ax=axs[0], xlim=(1.0, 4.0),
                ylabel=("step ISE", f"{X}² s"))
axs[0].axvline(CONSTRAINTS["Ms"], color="k", lw=0.8, ls=":")
marks_n = {k: (crit["noise_gain"][i], crit["step_ise"][i]) for i, k in enumerate(base)}
feas = batch.feasible(CONSTRAINTS)
eha.plot_pareto(batch["noise_gain"], J, feasible=feas, marks=marks_n, ax=axs[1],
                xlabel=("noise gain", f"{U}/{X}"), ylabel=("step ISE", f"{X}² s"), xlim=(0, 40))
axs[1].get_legend().remove()
axs[0].set_title("step ISE vs Ms")
axs[1].set_title("step ISE vs noise gain (dashed: overshoot and Ms bounds met)")
plt.show()

# %% [markdown]
# ## The baseline table: model and emulator
# Model: the linear discrete loop (load = `LOAD_V` at the valve input). Emulator: `eha.run_closed_loop`
# with every effect on (sensor noise, quantisation, ±10 V saturation, friction, valve lag), the
# step and sine references of notebooks 03–05, and a load force step of `LOAD_N` from t = 0.
# Ms, the margins and the noise gain are properties of the linear model.

# %%
def emulate(gains):
    out = {}
    for ref, kw in REFERENCES.items():
        res = eha.run_closed_loop(gains, reference=ref, duration=DURATION, seed=SEED, **kw)
        out[f"{ref} ISE"] = res.ise
        if ref == "step":
            out["overshoot"] = res.step.overshoot
            out["peak |u|"] = res.peak_u
    nt = int(round(DURATION / paper.TS))
    res = eha.run_closed_loop(gains, reference=np.zeros(nt), duration=DURATION, seed=SEED,
                              disturbance=np.full(nt, LOAD_N))
    out["load IAE"] = res.integrals.iae
    return out

columns = {
    f"Kp [{U}/{X}]": G[:, 0], f"Ki [{U}/({X} s)]": G[:, 1], f"Kd [{U} s/{X}]": G[:, 2],
    f"step ISE [{X}² s]": crit["step_ise"], f"sine ISE [{X}² s]": crit["sine_ise"],
    f"load IAE [{X} s]": crit["load_iae"], "overshoot [%]": crit["overshoot"], "Ms": crit["Ms"],
    "GM": crit["gain_margin"], "PM [deg]": crit["phase_margin"], f"peak |u| [{U}]": crit["peak_u"],
    f"noise gain [{U}/{X}]": crit["noise_gain"]}
if EMULATOR:
    emu = emulate(G)
    columns |= {f"emu step ISE [{X}² s]": emu["step ISE"], f"emu sine ISE [{X}² s]": emu["sine ISE"],
                f"emu load IAE [{X} s]": emu["load IAE"], "emu overshoot [%]": emu["overshoot"],
                f"emu peak |u| [{U}]": emu["peak |u|"]}
table = pd.DataFrame(columns, index=list(base))
table.round(4)

# %%
# NBVAL_CHECK_OUTPUT
for name in ("constrained optimum", "Table 2 sine (paper)", "Steps 1-7 (Table 1)"):
    r = table.loc[name]
    print(f"{name}: model ISE {r[f'step ISE [{X}² s]']:.3f}, Ms {r['Ms']:.2f}, PM {r['PM [deg]']:.0f} deg"
          + (f"; emulator ISE {r[f'emu step ISE [{X}² s]']:.3f} {X}² s, overshoot {r['emu overshoot [%]']:.0f} %, "
             f"peak |u| {r[f'emu peak |u| [{U}]']:.1f} {U}" if EMULATOR else ""))

# %%
co, t2 = table.loc["constrained optimum"], table.loc["Table 2 sine (paper)"]
assert co["Ms"] <= CONSTRAINTS["Ms"] + 1e-9 and co["overshoot [%]"] <= CONSTRAINTS["overshoot"] + 1e-9
assert not EMULATOR or co[f"emu step ISE [{X}² s]"] < 0.5 * t2[f"emu step ISE [{X}² s]"]   # the rig agrees
assert not EMULATOR or co[f"emu peak |u| [{U}]"] < U_LIMITS[1]
zn = list(base).index("Ziegler-Nichols")
assert not crit.stable[zn] or crit["Ms"][zn] > 2

# %% [markdown] tags=["sliders"]
# ## Which gains for this rig?
# On the shipped data: take the constrained optimum. On the model its step ISE is under a third of
# the tuned Table 1 / Table 2 gains', and the emulator (noise, quantisation, saturation, friction on)
# confirms the ranking with nearly the same numbers, the overshoot and Ms within the bounds, a phase
# margin above 60° and a peak command of about 5 V, half the valve's range. The price is sensor
# noise: its noise gain is about five times that of the Table 2 gains, so check the valve chatter
# on the rig (the slider panel prints it). It is a PD-like loop (Ki ≈ 0): a constant load leaves an
# offset of load/Kp (0.2 cm for 1 V), which the load IAE column shows; where a hanging load must be
# held exactly, add a small Ki with the sliders and watch Ms and the overshoot. SIMC and the 60°
# phase-margin design reach a similar ISE with much better load rejection, but SIMC's Ms ≈ 3 and
# 26 % overshoot (and the PM design's 13 %) break the bounds. Ziegler–Nichols does not apply: the
# model's ultimate frequency is the Nyquist frequency, and its gains destabilise the loop (not drawn
# in the Pareto plots; on the emulator the saturation turns the instability into a limit cycle).
#
# ## Gain sliders across the wide box
# `show` is a plain function: the sliders call it, and so does the next cell, so a headless run
# executes exactly what a drag does. It draws the response on the model and on the emulator and
# prints, for the chosen gains, the ISE and the peak command on both beside the model's Ms, margins,
# noise gain and load IAE: walk along the Pareto front by hand. The button returns to the
# constrained optimum.

# %% tags=["sliders"]
def show(Kp, Ki, Kd, reference="step", plant="both"):
    g = np.array([[Kp, Ki, Kd]])
    c = eha.evaluate_criteria(model, g, duration=DURATION, load=LOAD_V)
    runs = {"ARX model": eha.simulate_batch(model, g, reference=reference, duration=DURATION, u_limits=U_LIMITS,
                                            **REFERENCES[reference])}
    if EMULATOR and plant != "ARX model":
        runs["emulator"] = eha.run_closed_loop(g, reference=reference, duration=DURATION, seed=SEED,
                                               **REFERENCES[reference])
    if plant != "both":
        runs = {plant: runs[plant]}
    first = next(iter(runs.values()))
    eha.plot_overlay(first.t, {k: r.y[0] for k, r in runs.items()}, r=first.r,
                     u={k: r.u[0] for k, r in runs.items()}, position_unit=X, u_limits=U_LIMITS)
    plt.show()
    for k, r in runs.items():
        print(f"{k}, {reference}: ISE {r.ise[0]:.4f} {X}² s, peak |u| {r.peak_u[0]:.2f} {U}")
    print(f"model: Ms {c['Ms'][0]:.2f}, GM {c['gain_margin'][0]:.2f}, PM {c['phase_margin'][0]:.1f} deg, "
          f"noise gain {c['noise_gain'][0]:.2f} {U}/{X}, load IAE {c['load_iae'][0]:.3f} {X} s "
          f"({LOAD_V:g} {U} load), overshoot {c['overshoot'][0]:.1f} %")
    return runs

_ = show(*opt.gains, reference="step", plant="both" if EMULATOR else "ARX model")

# %% tags=["sliders"]
(kp, ki, kd) = BOX
eha.gain_sliders(show, kp=(*kp, 0.001), ki=(*ki, 0.001), kd=(*kd, 0.0001),
                 plants=("both", "ARX model", "emulator") if EMULATOR else ("ARX model",),
                 tuned={"step": tuple(opt.gains), "sine": tuple(opt.gains)}, initial=tuple(opt.gains))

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
# sensor noise each surrogate gets its own cross-validated smoothing, and the recommendation is
# the experiment with the least *smoothed* ISE among those feasible both as measured and by the
# smoothed constraint surrogates, not the luckiest observation.
#
# The problem is part 1's: minimise the step ISE subject to `CONSTRAINTS` over `BOX`, starting
# from Table 2's gains, within `BUDGET` experiments. Each "experiment" is one step test on the
# emulator with its own sensor-noise draw (a batch of `BATCH` is `BATCH` separate experiments); Ms comes from the identified model (it is not measurable in one
# step test). `eha.rig_evaluator(..., plant=model)` is that experiment: it holds the constraints,
# gives every experiment its own noise seed (spawned from `SEED + 1`) and counts them; a gain set
# whose *model* loop is unstable gets Ms = inf, so it counts as a constraint-breaking trial (its
# emulator step test still ran). Without the emulator (another Ts),
# each experiment is the identified model's exact criteria instead (`eha.evaluator`), and the
# result is the model's, labelled so.

# %%
x_start = np.array(paper.TABLE2["sine"])                 # Table 2's gains, the safe start
RIG = "emulated rig" if EMULATOR else "identified model"
experiment = (eha.rig_evaluator(cost="step_ise", constraints=CONSTRAINTS, plant=model, duration=DURATION, noise=True,
                                seed=SEED + 1) if EMULATOR
              else eha.evaluator(model, "step_ise", CONSTRAINTS, duration=DURATION))
adaptive = eha.tune_adaptive(experiment, BOX, x0=x_start, budget=BUDGET, seed=SEED, batch=BATCH, noise=EMULATOR)
adaptive.history.round(4).tail(5)

# %% [markdown]
# The recommendation and the safety record of the search, out of all experiments: the trials whose
# loop on the identified model is unstable (the emulator's ±10 V saturation keeps such a step test
# finite, so the rig's ISE does not flag them), failed runs (infinite cost) and trials that broke
# a constraint:

# %%
# NBVAL_CHECK_OUTPUT
print(f"{RIG}: {adaptive.n_evaluations} experiments in {adaptive.n_rounds} rounds ({adaptive.stop_reason})")
print("recommended (Kp, Ki, Kd):", np.round(adaptive.gains, 2).tolist())
print(f"observed ISE {adaptive.cost:.3f} {X}² s, overshoot {adaptive.values['overshoot']:.1f} %, "
      f"Ms {adaptive.values['Ms']:.2f}")
model_unstable = int((~eha.margins(model, adaptive.evaluated).stable).sum())   # the loop on the identified model
print(f"trials unstable on the identified model: {model_unstable} (failed runs: {adaptive.n_unstable}); "
      f"constraint-breaking trials: {adaptive.n_infeasible}")
assert adaptive.n_evaluations == experiment.n_evaluations <= BUDGET and adaptive.feasible
assert all(adaptive.values[k] <= b for k, b in CONSTRAINTS.items())
assert max(model_unstable, adaptive.n_unstable) < 0.1 * adaptive.n_evaluations

# %% [markdown]
# ### The recommended gains against Table 2's
# Both step tests on the emulator with the same sensor-noise draw (`SEED`); without the emulator,
# on the identified model with the command limits `U_LIMITS`.

# %%
G2 = np.vstack([adaptive.gains, x_start])
compare = (eha.run_closed_loop(G2, "step", duration=DURATION, noise=True, seed=SEED) if EMULATOR else
           eha.simulate_batch(model, G2, reference="step", duration=DURATION, u_limits=U_LIMITS))
ise_rec, ise_t2 = compare.ise
fig, ax = plt.subplots(figsize=(6, 3))
ax.plot(compare.t, compare.r, "k:", label="reference")
ax.plot(compare.t, compare.y[0], label=f"tune_adaptive {np.round(adaptive.gains, 3).tolist()}")
ax.plot(compare.t, compare.y[1], label=f"Table 2 {x_start.tolist()}")
ax.set(xlabel="time [s]", ylabel=f"position deviation [{X}]", title=f"step on the {RIG}")
ax.legend(fontsize=7)
plt.show()

# %%
# NBVAL_CHECK_OUTPUT
print(f"{RIG} step ISE: tune_adaptive {ise_rec:.3f} {X}² s, Table 2's gains {ise_t2:.3f} {X}² s "
      f"(ratio {ise_rec / ise_t2:.2f})")
print(f"overshoot: {compare.step.overshoot[0]:.1f} % vs {compare.step.overshoot[1]:.1f} %; "
      f"rise time {compare.step.rise_time[0]:.2f} s vs {compare.step.rise_time[1]:.2f} s")
assert ise_rec < 0.6 * ise_t2

# %% [markdown]
# ### Convergence: best feasible ISE against experiments
# Left: this run's recommendation after each experiment (its observed ISE; with noise the pick is
# by the smoothed surrogate, so the curve need not fall monotonically) beside Steps 1–7
# (`eha.tune(evaluate=experiment, space=paper.D, large_space=paper.D_LARGE)`, Table 1's D and D′ with a metamodel
# per constraint) on the same experiments: its best observed-feasible ISE over its 1000+
# evaluations. Both are computed here, and part 1's brute-force constrained optimum of the model
# ($J^*$, 12 000+ exact evaluations) is drawn for reference.

# %%
t0 = time.perf_counter()
steps = eha.tune(evaluate=experiment, space=paper.D, large_space=paper.D_LARGE)   # the constraints: the evaluator's
t_steps = time.perf_counter() - t0
hs = steps.history
steps_trace = hs["best_cost"].to_numpy()
h = adaptive.history
adaptive_trace = np.where(np.isfinite(h["best_cost"]), h["best_cost"], np.nan)

# %% [markdown]
# Right: the peers. Each run of the full comparison on the emulator costs minutes (a single-gain
# rig run is about 0.6 s), so here every method tunes the **identified model** instead: the same
# constrained objective through `eha.evaluator(model, "step_ise", CONSTRAINTS)`, the same box,
# safe start and `BUDGET`, one experiment per round, `N_SEEDS` seeds (COBYQA and Nelder–Mead are
# deterministic: one run). Each peer (`eha.peers`) recommends its best observed-feasible
# evaluation; the curve is the median over seeds of that recommendation's ISE, and
# `tune_adaptive` runs beside them on the same seeds. (The full 20-seed comparison, with
# observation noise and the emulator problem, is `python tests/benchmarks/bench_tuners.py`; its
# table is in the README. No number of it is shown here.)

# %%
model_eval = eha.evaluator(model, "step_ise", CONSTRAINTS, duration=DURATION)
seeds = range(SEED, SEED + N_SEEDS)
traces = {"tune_adaptive": []}
for s in seeds:
    ha = eha.tune_adaptive(model_eval, BOX, x0=x_start, budget=BUDGET, seed=s).history
    traces["tune_adaptive"].append(ha["best_cost"].to_numpy())
for name in eha.peers.PEERS:
    runs = [eha.peers.run_peer(name, model_eval, BOX, x0=x_start, budget=BUDGET, seed=s)
            for s in (seeds if name in ("diff. evolution", "random search") else [SEED])]
    traces[name] = [np.pad(r.history["best_cost"].to_numpy(), (0, BUDGET - r.n_evaluations), mode="edge") for r in runs]
median = {name: np.median(np.array(t), axis=0) for name, t in traces.items()}

# %%
fig, axs = plt.subplots(1, 2, figsize=(11, 3.4), sharey=True)
axs[0].step(np.arange(1, len(h) + 1), adaptive_trace, where="post", lw=2, label=f"tune_adaptive (batch {BATCH})")
axs[0].step(np.arange(1, len(steps_trace) + 1), steps_trace, where="post", lw=1, label="Steps 1–7")
axs[0].set_title(f"on the {RIG} (this run)")
for name, m in median.items():
    axs[1].plot(np.arange(1, BUDGET + 1), np.where(np.isfinite(m), m, np.nan), lw=2 if name == "tune_adaptive" else 1,
                label=name)
axs[1].set_title(f"on the identified model ({N_SEEDS} seeds, median)")
for ax in axs:
    ax.axhline(opt.cost, color="k", ls=":", lw=1, label="part 1 J* (model, brute force + polish)")
    ax.set(xscale="log", yscale="log", xlabel="experiments [-]")
    ax.legend(fontsize=7)
axs[0].set_ylabel(f"best feasible step ISE [{X}² s]")
plt.show()

# %%
# optimiser-path figures (evaluation counts, regrets of finite budgets): a last-bit difference between
# machines can move a path, so they are printed here and asserted with tolerances below, not compared
print(f"part 1's constrained optimum of the model: J* = {opt.cost:.3f} {X}² s; this run's pick on the {RIG}: "
      f"{100 * (ise_rec - opt.cost) / opt.cost:+.1f} %" + (" (noisy measurement)" if EMULATOR else ""))
print(f"Steps 1-7 on the {RIG}: {steps.n_evaluations} evaluations, best feasible ISE {steps_trace[-1]:.3f} {X}² s "
      f"at {np.round(steps.gains, 4).tolist()}; tune_adaptive: {np.nanmin(adaptive_trace):.3f} {X}² s "
      f"in {adaptive.n_evaluations}")
print(f"median regret against part 1's J* on the identified model ({N_SEEDS} seeds) [%]:")
checks = [n for n in (10, 30, BUDGET) if n <= BUDGET]
for name, m in median.items():
    print(f"  {name:16s}" + "".join(f"  @{n}: {100 * (m[n - 1] - opt.cost) / opt.cost:7.2f}" for n in checks))

# %%
print(f"Steps 1-7: {t_steps:.1f} s; {RIG} experiments in part 2: {experiment.n_evaluations}; "
      f"the peer comparison: {sum(len(t) for t in traces.values())} runs")
assert experiment.n_evaluations == adaptive.n_evaluations + steps.n_evaluations
assert steps.n_evaluations > 20 * BUDGET and np.isfinite(steps_trace[-1])
assert all(np.all(np.diff(m[np.isfinite(m)]) <= 1e-12) for name, m in median.items() if name != "tune_adaptive")
regret = {name: (m[-1] - opt.cost) / opt.cost for name, m in median.items()}
assert min(regret.values()) > -0.01           # nothing beats part 1's brute force by more than 1 %
if EMULATOR:                                   # the shipped data: the claims of the next cell
    assert np.nanmin(adaptive_trace) < 0.5 * steps_trace[-1]
    assert regret["tune_adaptive"] < 0.01 and all(regret["tune_adaptive"] < r for k, r in regret.items()
                                                   if k != "tune_adaptive")
else:
    assert adaptive.cost <= 1.2 * opt.cost            # within 20 % of the brute force, in BUDGET evaluations

# %% [markdown]
# On the shipped data Steps 1–7 stay inside Table 1's spaces, which do not reach the constrained
# optimum of the wide box: after 1000+ rig runs their best feasible ISE is about three times
# what `tune_adaptive` reaches in `BUDGET` = 50. On the identified model, where the peers run,
# `tune_adaptive`'s median is within 1 % of the brute-force optimum at 50 evaluations and below
# every peer's median; COBYQA from the safe start is the closest peer, the global methods
# (differential evolution, random search) are still far off at 50.

# %% [markdown]
# ## Part 3 · Robust gains: the same loop on many rigs
#
# No real rig is the nominal emulator. Entrained air lowers the effective bulk modulus, the
# supply pressure sags, the load mass changes with the fixture, valve gain and friction drift.
# `eha.uncertainty` gives each of these a range with its source (Merritt 1967; Jelali & Kroll
# 2003; the Rexroth RE 29105 data sheet) and samples scenarios with a seeded Latin hypercube;
# the nominal rig is one point inside the ranges. `eha.run_closed_loop(gains, params=scenarios)`
# runs every gain set on every scenario in one batch (arrays `(n_scenarios, n_gains)`).
#
# We pick gains on a wide grid in two ways, both under the constraints overshoot ≤ 5 % and
# Ms ≤ 1.6 (`CONSTRAINTS`; Ms on each scenario's linearised emulator, `eha.linearise`):
#
# * **nominal-optimal**: least step ISE on the nominal rig;
# * **robust-optimal**: least CVaR$_{0.9}$ of the step ISE over `N_DESIGN` design scenarios
#   (the mean of the worst 10 %), the constraints holding in *every* design scenario:
#
# $$\text{CVaR}_\alpha(X) = \text{VaR}_\alpha + \frac{E[(X - \text{VaR}_\alpha)_+]}{1-\alpha}.$$
#
# Then both, and Table 2's gains, meet `N_SCENARIOS` fresh scenarios (another seed). Every scenario
# is an emulated rig, so part 3 runs only where the emulator does (Ts = 0.05 s); its units are the
# emulator's (cm, V).

# %%
if not EMULATOR:
    print(f"NOTE: part 3 runs on emulated rigs (Ts = {paper.TS} s); this data has Ts = {model.Ts:.6g} s: "
          "part 3 is skipped.")
if QUICK:                                       # CI: fewer scenarios, a coarser grid
    N_SCENARIOS, N_DESIGN, ROBUST_KP = 60, 8, (*ROBUST_KP[:2], 7)
if EMULATOR:
    model_u = eha.UncertaintyModel()
    for name, rg in model_u.ranges.items():
        print(f"{name:17s} {rg.low:10.3g} .. {rg.high:<10.3g} {rg.distribution:10s} nominal {getattr(model_u.nominal, name):.3g}")
    design_scen = eha.sample_scenarios(N_DESIGN, model_u, seed=SEED + 1)
    eval_scen = eha.sample_scenarios(N_SCENARIOS, model_u, seed=SEED + 2)
    grid = np.array(np.meshgrid(np.geomspace(*ROBUST_KP), ROBUST_KI, ROBUST_KD, indexing="ij")).reshape(3, -1).T
    run_kw = dict(duration=DURATION, seed=SEED)   # every scenario keeps its own RK4 substeps
    print(f"grid: {len(grid)} gain sets; design scenarios: {N_DESIGN}; evaluation scenarios: {N_SCENARIOS}")

# %% [markdown]
# ### Nominal and robust optimum on the grid
# `eha.robust_sweep` evaluates every gain set on every scenario and picks the least robust cost
# among the gain sets whose constraint levels (here: worst case over the scenarios) meet the bounds.

# %%
if EMULATOR:
    nominal_sw = eha.robust_sweep(grid, [model_u.nominal], cost="step_ise", aggregate_kind="mean",
                                  constraints=CONSTRAINTS, **run_kw)
    robust_sw = eha.robust_sweep(grid, design_scen, cost="step_ise", aggregate_kind="cvar", alpha=ALPHA,
                                 constraints=CONSTRAINTS, **run_kw)
    if nominal_sw.best is None or robust_sw.best is None:
        raise ValueError("no gain set of the grid meets the constraints: widen ROBUST_KP/KI/KD or relax CONSTRAINTS")
    candidates = {"nominal-optimal": nominal_sw.best, "robust-optimal": robust_sw.best,
                  "Table 2 (sine)": np.array(paper.TABLE2["sine"])}

# %%
# NBVAL_CHECK_OUTPUT
if EMULATOR:
    print(f"feasible on the nominal rig: {nominal_sw.feasible_fraction:.2f}; in every design scenario: "
          f"{robust_sw.feasible_fraction:.2f}")
    for name, g in candidates.items():
        print(f"{name:16s} Kp = {g[0]:.3f} V/cm, Ki = {g[1]:.3f} V/(cm s), Kd = {g[2]:.4f} V s/cm")

# %% [markdown]
# ### The three gain sets on fresh scenarios
# ISE, overshoot and peak |u| on the emulator (noise, quantisation, saturation on), Ms on each
# scenario's linear model.

# %%
if EMULATOR:
    G3 = np.array(list(candidates.values()))
    per = eha.robust.scenario_criteria(G3, eval_scen, ("step_ise", "overshoot", "peak_u", "Ms"), **run_kw)
    nominal_ise = eha.run_closed_loop(G3, params=model_u.nominal, **run_kw).ise
    labels = {"step_ise": "step ISE [cm² s]", "overshoot": "overshoot [%]", "Ms": "Ms [-]", "peak_u": "peak |u| [V]"}
    fig, axes = plt.subplots(1, 4, figsize=(12, 3.2))
    for ax, (key, label) in zip(axes, labels.items()):
        vals = per[key]
        ax.violinplot([vals[:, j][np.isfinite(vals[:, j])] for j in range(3)], showmedians=True)
        ax.set_xticks([1, 2, 3], ["nominal", "robust", "Table 2"])
        ax.set_ylabel(label)
        if key in CONSTRAINTS:
            ax.axhline(CONSTRAINTS[key], color="k", ls="--", lw=1)
    fig.suptitle(f"{N_SCENARIOS} rig scenarios (LHS, seed {SEED + 2}); dashed: the bounds")
    plt.show()

# %%
# NBVAL_CHECK_OUTPUT
if EMULATOR:
    broken = {k: (per[k] > v).mean(axis=0) for k, v in CONSTRAINTS.items()}
    for j, name in enumerate(candidates):
        print(f"{name:16s} nominal ISE {nominal_ise[j]:.4f} cm² s; over scenarios: median ISE "
              f"{np.median(per['step_ise'][:, j]):.4f}, CVaR0.9 {eha.robust.aggregate(per['step_ise'][:, [j]], 'cvar', ALPHA)[0]:.4f} "
              f"cm² s; breaks overshoot <= {CONSTRAINTS['overshoot']:g} %: {broken['overshoot'][j]:.1%}, "
              f"Ms <= {CONSTRAINTS['Ms']:g}: {broken['Ms'][j]:.1%}; "
              f"max peak |u| {per['peak_u'][:, j].max():.2f} V")
    price = nominal_ise[1] / nominal_ise[0] - 1
    print(f"price of robustness: {price:+.1%} nominal ISE")

# %%
if EMULATOR:
    assert np.all(np.isfinite(per["step_ise"])), "a scenario destabilised a candidate"
    assert robust_sw.feasible[robust_sw.best_index] and nominal_sw.feasible[nominal_sw.best_index]
    assert nominal_ise[0] <= nominal_ise[1] + 1e-12, "the nominal optimum must win on the nominal rig"
    if not QUICK:   # the claims of the next markdown cell (full run)
        assert broken["overshoot"][0] > 0.10 and broken["Ms"][0] > 0.02
        assert broken["overshoot"][1] == 0.0 and broken["Ms"][1] == 0.0
        assert 0.05 < price < 0.25
        assert np.median(per["step_ise"][:, 2]) > 2.5 * np.median(per["step_ise"][:, 1])

# %% [markdown]
# The nominal optimum sits on the constraint boundary of the nominal rig. On fresh rigs it breaks
# the overshoot bound in about a fifth of the scenarios and Ms ≤ 1.6 in some. The robust optimum
# (a lower Kp, with integral action) meets both bounds in every evaluation scenario. It costs about
# 13 % of nominal ISE: that is the price of robustness. Table 2's gains are safe as well, but their
# ISE is about three times larger on every rig. An engineer who cannot measure the rig's bulk
# modulus, valve lag and supply pressure should take the robust gains.

# %% [markdown]
# ### Which parameter hurts most: one at a time
# Each uncertain parameter at its low and its high bound, all others nominal; the bar is the
# larger ISE change of the two, for the nominal-optimal and the robust-optimal gains.

# %%
if EMULATOR:
    oat = eha.uncertainty.one_at_a_time(model_u)
    oat_scen = [s for pair in oat.values() for s in pair]
    oat_res = eha.run_closed_loop(G3[:2], params=oat_scen, **run_kw)
    d_ise = (oat_res.ise.reshape(len(oat), 2, 2) / nominal_ise[:2] - 1).max(axis=1) * 100   # (param, gains) [%]
    order = np.argsort(d_ise[:, 0])[::-1]
    names = np.array(list(oat))[order]
    fig, ax = plt.subplots(figsize=(7, 3.2))
    x = np.arange(len(names))
    ax.bar(x - 0.2, d_ise[order, 0], 0.4, label="nominal-optimal")
    ax.bar(x + 0.2, d_ise[order, 1], 0.4, label="robust-optimal")
    ax.set_xticks(x, names, rotation=30, ha="right")
    ax.set_ylabel("ISE increase at the worse bound [%]")
    ax.legend()
    plt.show()

# %%
# NBVAL_CHECK_OUTPUT
if EMULATOR:
    for n, d in zip(names, d_ise[order]):
        print(f"{n:17s} nominal-optimal {d[0]:+7.1f} %   robust-optimal {d[1]:+7.1f} %")
    print(f"hurts most: {names[0]}")

# %%
if EMULATOR and not QUICK:   # the claims of the next markdown cell (full run)
    assert names[0] == "valve_tau" and set(names[1:3]) == {"supply_pressure", "rated_flow"}
    assert d_ise[order[3:], :].max() < 0.25 * d_ise[order[0], 0]

# %% [markdown]
# The valve time constant hurts the ISE most: a slower valve adds phase lag inside the loop's
# bandwidth. Next come the supply pressure and the valve flow gain, which both set the loop gain
# through ``K sqrt(P_s)``. Friction, bulk modulus, leakage and load mass barely move the step ISE.
# They act on the hydraulic resonance (about 1000 rad/s), far above the loop's crossover. So where
# the rig's data sheet leaves room, measure the valve's step response and the supply pressure first.

# %% [markdown]
# ## Summary
# On the shipped data (the numbers are the checked outputs above):
#
# * **Part 1.** Table 1's box hides the trade-off. Over a wide box the least step ISE with
#   overshoot ≤ 5 % and Ms ≤ 1.6 is a PD-like loop with under a third of the Table 2 gains' ISE,
#   confirmed on the emulator; the classical baselines either break a bound (SIMC, the 60°
#   design) or destabilise the loop (Ziegler–Nichols). Its price is a larger noise gain.
# * **Part 2.** The adaptive RBF surrogate reaches that constrained optimum on the noisy emulated
#   rig within `BUDGET` = 50 experiments from Table 2's gains, without an unstable trial, where
#   Steps 1–7 spend 1000+ evaluations on the same rig and stay at about three times its ISE; on
#   the identified model its median over seeds beats every peer tuner at the same budget.
# * **Part 3.** The nominal optimum sits on the constraint boundary and breaks it on a share of
#   other rigs; the CVaR-robust gains keep the bounds on every fresh rig at a price in nominal ISE,
#   and the valve's time constant is the uncertain parameter that matters most.
#
# For a rig at another sampling time, parts 1 and 2 give the same analysis on its identified model.
