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
# # 06 · Constrained design: margins, load rejection, noise and the Pareto front
#
# Notebooks 01–05 reproduce the paper; this one and the next two ask what an engineer needs before
# gains go on a rig. Over Table 1's spaces the ISE falls monotonically towards one corner, and
# Steps 1–7 return that corner: the answer is decided by the box, not by the rig. ISE alone also
# misleads on an integrating plant (ISE-optimal loops drift towards PD-like controllers with poor
# load rejection; Ali & Majhi, ISA Transactions 49, 2010). So we compute, exactly for the discrete
# loop of Fig. 8, the sensitivity peak Ms, the gain and phase margins, the response to a load, the
# valve command and how much sensor noise reaches the valve, for more than 10⁴ gain sets of a wide
# box in one batch; draw the Pareto fronts; find the best step ISE subject to overshoot ≤ 5 % and
# Ms ≤ 1.6; compare it with the classical baselines (SIMC, a 60° phase-margin design,
# Ziegler–Nichols, the paper's Table 2 and Steps 1–7) on the identified model and on the emulated
# rig; and draw the chosen loop in frequency.
#
# Notebook 07 tunes the same constrained problem in few rig experiments; notebook 08 makes the gains
# robust to rig uncertainty. On a user's record the emulator is calibrated on that record
# (`CALIBRATION`, as in notebook 05); without a calibration, and at another Ts than the shipped
# rig's 0.05 s, the emulator columns are skipped with a visible note.

# %% tags=["sliders"]
import time

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import ehatools as eha
from ehatools.notebook import finding, gain_panel, notebook_setup, use_workbook_style

use_workbook_style()

# %% tags=["parameters", "sliders"]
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
REFERENCES = {"step": dict(amplitude=1.0), "sine": dict(amplitude=1.0, frequency=0.1)}  # [position unit], [Hz]
U_LIMITS = (-10.0, 10.0)                          # command range [command unit]; the paper valve: +-10 V
SEED = 0                                          # sensor-noise seed of every "experiment"
BOX = [[0.1, 6.0], [0.0, 1.0], [0.0, 0.3]]        # Kp, Ki, Kd bounds per cm: V/cm, V/(cm s), V s/cm (converted)
GRID = (36, 11, 31)                               # brute-force grid points per gain (12 276 sets)
CONSTRAINTS = {"overshoot": 5.0, "Ms": 1.6}       # upper bounds [%], [-]
LOAD_V = 1.0                                      # load step at the valve input, model [command unit]
LOAD_N = 3000.0                                   # load force step on the emulator [N]

# %% [markdown]
# ## The identified model and the twin
# `notebook_setup`, as in notebook 05: identification by the same call as notebooks 01–05, and
# the twin from `eha.twin_of`: the shipped emulator for the shipped data, or the emulator calibrated
# on the user's record (`CALIBRATION`, notebook 09).

# %% tags=["sliders"]
setup = notebook_setup(RECORD, COLUMNS, TS, POSITION_UNIT, ORDERS, ESTIMATION, VALIDATION, OFFSET,
                           CONTROLLER, CALIBRATION,
                           read=READ, scale=SCALE, time_tolerance=TIME_TOLERANCE, resample=RESAMPLE)
model, (pos_unit, cmd_unit) = setup.model, setup.units   # the units of every label below
record_plan = setup.design(U_LIMITS, REFERENCES, BOX, CONTROLLER)   # the paper's box on the shipped record, else proposed
box = record_plan.box                                # the gain bounds in the record's units
setup.check_u_limits(U_LIMITS)                # a WARNING where U_LIMITS is +-10 V but the command is not in V
print(setup.summary())
print(setup.capabilities())
print(record_plan.describe())

# %% [markdown]
# ## Every criterion for 12 276 gain sets, in one batch
# `eha.constrained_optimum` evaluates the whole grid of the wide box with `eha.evaluate_criteria`:
# the step, sine and load responses of the discrete loop (ISE $=\sum_k e_k^2 T_s$, overshoot,
# peak $|u|$), and from the frequency response of $L = C(z)P(z)$ on $(0, \pi/T_s]$ the peaks of the
# sensitivity and the complementary sensitivity, the gain and phase margins, and the noise gain
# (std of the valve command per unit std of white sensor noise):
#
# $$M_s=\max_{0<\omega\le\pi/T_s}\left|\frac{1}{1+L(e^{j\omega T_s})}\right|,\qquad
# M_t=\max_{0<\omega\le\pi/T_s}\left|\frac{L}{1+L}\right|,\qquad
# \sigma_u/\sigma_n=\left\|\frac{-C}{1+CP}\right\|_2=\Big(\sum_{k\ge0}h_k^2\Big)^{1/2},$$
#
# with $h_k$ the impulse response from the sensor noise to the valve command.
# It then minimises the step ISE subject to the bounds: the best feasible grid point, polished by
# scipy's COBYQA with the bounds as explicit constraints.

# %% tags=["sliders"]
t0 = time.perf_counter()
opt = eha.constrained_optimum(model, box, "step_ise", CONSTRAINTS, shape=GRID, duration=DURATION, load=LOAD_V,
                              **record_plan.criteria_kw(), **setup.weights)   # the rig's set-point weights b, c (CONTROLLER), kept
elapsed = time.perf_counter() - t0
batch = opt.info["batch"]                      # the criteria of every grid point
J = np.where(batch.stable, batch["step_ise"], np.inf)
free = int(np.argmin(J))

# %%
# NBVAL_CHECK_OUTPUT
print(f"{batch.gains.shape[0]} gain sets; stable {batch.stable.mean():.1%}; feasible {opt.info['grid_feasible_fraction']:.1%}")
print(f"constrained optimum: Kp = {opt.gains[0]:.3f} {cmd_unit}/{pos_unit}, Ki = {opt.gains[1]:.3f} {cmd_unit}/({pos_unit} s), "
      f"Kd = {opt.gains[2]:.4f} {cmd_unit} s/{pos_unit}, step ISE {opt.cost:.4f} {pos_unit}² s")
print(f"unconstrained best of the grid: Kp = {batch.gains[free, 0]:.2f}, Ki = {batch.gains[free, 1]:.2f}, "
      f"Kd = {batch.gains[free, 2]:.3f}: ISE {J[free]:.4f} {pos_unit}² s, Ms {batch['Ms'][free]:.2f}, "
      f"overshoot {batch['overshoot'][free]:.0f} %")

# %%
print(f"batch + polish: {opt.n_evaluations} evaluations in {elapsed:.1f} s")
eha.report_design("constrained_optimum", opt.gains, model, DURATION, **record_plan.sim_kw("step"),
                  **setup.weights)   # gains and step ISE: summary.json

# %% [markdown]
# On the shipped data, unconstrained, the ISE runs to a loop with a large sensitivity peak and
# double-digit overshoot; the bounds move the optimum inside the box, to a PD-like loop (Ki ≈ 0)
# with a small derivative.
#
# ## The baselines
# Computed by the package for this model (`eha.baselines`; rules in `ehatools/baselines.py`):
# SIMC for an integrating plant with delay (Skogestad 2003), a PID/PI with 60° phase margin at the
# largest crossover that keeps a 6 dB gain margin (in the spirit of MATLAB `pidtune`'s default
# target), Ziegler–Nichols from the model's ultimate gain and period, the paper's Table 2 gains,
# Steps 1–7 on Table 1, and the constrained optimum.

# %%
base = eha.classical_baselines(model, CONSTRAINTS, optimum=opt, tune_kw=dict(duration=DURATION, **record_plan.sim_kw("step"), **setup.weights),
                     spaces=(record_plan.space, record_plan.large_space), per_unit=record_plan.per_unit, controller=getattr(record_plan.proposal, "centre", None),
                     **setup.weights)
steps_name = next(k for k in base if k.startswith("Steps 1-7"))   # "(Table 1)" or "(proposed)"
G = np.array(list(base.values()))
crit = eha.evaluate_criteria(model, G, duration=DURATION, load=LOAD_V, **record_plan.criteria_kw(), **setup.weights)
ku = eha.ziegler_nichols(model)
print(f"ultimate gain Ku = {ku.ultimate_gain:.2f} {cmd_unit}/{pos_unit}, period Tu = {ku.ultimate_period:.3f} s = {ku.ultimate_period / model.Ts:.1f} Ts"
      + (" (Tu = 2 Ts: the crossover is at Nyquist)" if np.isclose(ku.ultimate_period, 2 * model.Ts) else ""))

# %% [markdown]
# ## Pareto fronts
# Every stable gain set of the batch; the dashed front keeps only the sets with overshoot ≤ 5 %.

# %%
ok_os = batch["overshoot"] <= CONSTRAINTS["overshoot"]
marks = {k: (crit["Ms"][i], crit["step_ise"][i]) for i, k in enumerate(base)}
fig, axs = plt.subplots(1, 2, figsize=(10, 3.8))
eha.plot_pareto(batch["Ms"], J, feasible=ok_os, marks=marks, ax=axs[0], xlim=(1.0, 4.0),
                ylabel=("step ISE", f"{pos_unit}² s"))
axs[0].axvline(CONSTRAINTS["Ms"], color="k", lw=0.8, ls=":")
marks_n = {k: (crit["noise_gain"][i], crit["step_ise"][i]) for i, k in enumerate(base)}
feas = batch.feasible(CONSTRAINTS)
eha.plot_pareto(batch["noise_gain"], J, feasible=feas, marks=marks_n, ax=axs[1],
                xlabel=("noise gain", f"{cmd_unit}/{pos_unit}"), ylabel=("step ISE", f"{pos_unit}² s"), xlim=(0, 40))
axs[1].get_legend().remove()
axs[0].set_title("step ISE vs Ms")
axs[1].set_title("step ISE vs noise gain (dashed: overshoot and Ms bounds met)")
plt.show()

# %% [markdown]
# ## The baseline table: model and emulator
# Model: the linear discrete loop (load = `LOAD_V` at the valve input). Emulator: `eha.run_closed_loop`
# on the notebook's twin with every effect on (sensor noise, quantisation, ±10 V saturation, friction, valve lag), the
# step and sine references of notebooks 03–05, and a load force step of `LOAD_N` from t = 0
# (`reference="load"` on both sides, each load in its own unit: `load_voltage=` [V] at the valve input on the
# model, `load_force=` [N] on the emulator; `eha.linear.load_voltage` converts a force into the model's load).
# Ms, the margins and the noise gain are properties of the linear model. Each table comes from the
# criteria's own `to_frame`, with readable, unit-labelled columns.

# %%
criteria_table = crit.to_frame(which=("step_ise", "sine_ise", "load_iae", "overshoot", "Ms", "gain_margin", "phase_margin",
                             "peak_u", "noise_gain"), labels=True, command_unit=cmd_unit,
                     position_unit=pos_unit).set_axis(list(base))
if setup.has_twin:    # the same criteria in the experiments on the twin, as columns "emu ..."
    criteria_table = criteria_table.join(eha.Criteria.join(*(
        eha.run_closed_loop(G, reference=ref, duration=DURATION, seed=SEED, **setup.twin.run_kw(), **setup.weights,
                            **kw).criteria() for ref, kw in (record_plan.references | {"load": dict(load_force=LOAD_N)}).items()
    )).to_frame(which=("step_ise", "sine_ise", "load_iae", "overshoot", "peak_u"), labels=True, with_gains=False,
                command_unit=cmd_unit, position_unit=pos_unit).set_axis(list(base)).add_prefix("emu "))
for name, note in zip(base, eha.gain_margin_notes(model, crit["gain_margin"], crit.stable)):
    if note:         # a stable loop with GM < 1 needs a minimum gain: say why
        print(f"{name}: {note}")
criteria_table.round(4)

# %%
# NBVAL_CHECK_OUTPUT
for name in ("constrained optimum", "Table 2 sine (paper)", steps_name):
    r = criteria_table.loc[name]
    print(f"{name}: model ISE {r[f'step ISE [{pos_unit}² s]']:.3f}, Ms {r['Ms']:.2f}, PM {r['PM [deg]']:.0f} deg"
          + (f"; emulator ISE {r[f'emu step ISE [{pos_unit}² s]']:.3f} {pos_unit}² s, overshoot {r['emu overshoot [%]']:.0f} %, "
             f"peak |u| {r[f'emu peak |u| [{cmd_unit}]']:.1f} {cmd_unit}" if setup.has_twin else ""))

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
# `gain_panel` draws the response on the model and on the emulator and prints, for the gains
# on the sliders, each run's criteria beside the model's Ms, margins, noise gain, load IAE and
# overshoot: walk along the Pareto front by hand. The function the sliders drive is `panel.show`;
# the cell after the panel calls it, so a headless run executes exactly what a drag does. The
# button returns to the constrained optimum.

# %% tags=["sliders"]
simulators = setup.plants(   # the model and, where there is one, the twin
    lambda g, ref: eha.simulate_batch(model, g, reference=ref, duration=DURATION, u_limits=U_LIMITS,
                                      **record_plan.references[ref], **setup.weights),
    lambda g, ref: eha.run_closed_loop(g, reference=ref, duration=DURATION, seed=SEED, **setup.twin.run_kw(),
                                       **record_plan.references[ref], **setup.weights))
model_criteria = lambda g: eha.evaluate_criteria(model, g, ("Ms", "gain_margin", "phase_margin", "noise_gain",
                                                            "load_iae", "overshoot"), duration=DURATION, load=LOAD_V,
                                                   **record_plan.criteria_kw(), **setup.weights)
(kp, ki, kd) = box
panel = gain_panel(simulators, {"model": model_criteria}, kp=(*kp, 0.001), ki=(*ki, 0.001), kd=(*kd, 0.0001),
                       references=tuple(record_plan.references), combined="both", tuned={r: tuple(opt.gains) for r in record_plan.references},
                       initial=tuple(opt.gains), u_limits=U_LIMITS, position_unit=pos_unit, command_unit=cmd_unit)
panel

# %%
_ = panel.show(*opt.gains, reference="step")   # the panel's first plant: both where there is a twin

# %% [markdown]
# ## The chosen loop in frequency
# The constrained optimum's loop $L = C(z)P(z)$ on the identified model: Bode with the gain margin
# at the phase crossover and the phase margin at the gain crossover, and the gang of four
# $S=1/(1+L)$, $T=L/(1+L)$, $PS$ (load to position) and $CS$ (sensor noise to command) with Ms. The
# curves come from python-control's frequency response; the marks from `eha.margins`.

# %%
eha.plot_loop(model, opt.gains, position_unit=pos_unit, input_unit=cmd_unit)
plt.show()

# %% [markdown]
# ## Summary
# On the shipped data (the numbers are the checked outputs above): Table 1's box hides the
# trade-off. Over a wide box the least step ISE with overshoot ≤ 5 % and Ms ≤ 1.6 is a PD-like loop
# with under a third of the Table 2 gains' ISE, confirmed on the emulator; the classical baselines
# either break a bound (SIMC, the 60° design) or destabilise the loop (Ziegler–Nichols). Its price
# is a larger noise gain. Notebook 07 finds it in 50 rig experiments; notebook 08 asks whether it
# holds on other rigs.
#
# ## Checks
# The claims of the text, on this run. On the shipped record they are asserted; on another record
# a claim that does not hold is printed as a warning, with the number.

# %%
co, t2 = criteria_table.loc["constrained optimum"], criteria_table.loc["Table 2 sine (paper)"]
zn = list(base).index("Ziegler-Nichols")
finding(opt.feasible, f"no gain set of the box {box.tolist()} meets {CONSTRAINTS} on this model: widen BOX "
            "or relax CONSTRAINTS", strict=setup.shipped)
finding(co["Ms"] <= CONSTRAINTS["Ms"] + 1e-9 and co["overshoot [%]"] <= CONSTRAINTS["overshoot"] + 1e-9,
            f"the constrained optimum has Ms {co['Ms']:.2f}, overshoot {co['overshoot [%]']:.1f} %: outside "
            f"{CONSTRAINTS}", strict=setup.shipped)
finding(opt.cost >= J[free] - 1e-12, f"the constrained optimum's ISE {opt.cost:.4g} is below the grid's best "
            f"{J[free]:.4g}: the bounds do not bind", strict=setup.shipped)
breaks = {k: batch[k][free] > b for k, b in CONSTRAINTS.items()}       # the unconstrained best against each bound
finding(any(breaks.values()), f"the unconstrained best of the grid already meets the bounds (Ms "
            f"{batch['Ms'][free]:.2f}, overshoot {batch['overshoot'][free]:.1f} %): they do not bind on this plant",
            strict=setup.shipped)
finding(all(breaks.values()), f"the unconstrained best of the grid breaks only {[k for k, b in breaks.items() if b]} "
            "of the bounds (the text: both)", strict=setup.shipped)
finding(not crit.stable[zn] or crit["Ms"][zn] > 2, f"Ziegler-Nichols gives Ms {crit['Ms'][zn]:.2f} <= 2 here",
            strict=setup.shipped)
print("checks done")

# %% [markdown]
# The claims on the twin: the constrained optimum's experiments, against Table 2's (without a twin the
# notebook ends here).

# %%
setup.end_unless(setup.has_twin, f"{setup.no_twin}: there are no experiments to check")

# %%
ratio = co[f"emu step ISE [{pos_unit}² s]"] / t2[f"emu step ISE [{pos_unit}² s]"]
finding(ratio < 0.5, f"on the {setup.twin.label} the constrained optimum's step ISE is {ratio:.2f} x Table 2's "
            "(the text says below half)", strict=setup.shipped)
finding(co[f"emu peak |u| [{cmd_unit}]"] < U_LIMITS[1], f"the constrained optimum saturates the valve on the "
            f"{setup.twin.label} (peak |u| {co[f'emu peak |u| [{cmd_unit}]']:.2f} {cmd_unit})", strict=setup.shipped);
