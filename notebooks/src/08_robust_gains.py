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
# # 08 · Robust gains: the same loop on many rigs
#
# No rig is the nominal one. Gains chosen on the nominal emulator and gains chosen for the worst
# 10 % (CVaR) of 16 sampled rigs (bulk modulus, supply pressure, load mass, valve gain and lag,
# friction, leakage, each range from its source) meet 200 fresh rigs: the price of robustness in
# nominal ISE, and which parameter hurts most. The constraints are notebook 06's.
#
# On a user's record the rigs are sampled around its twin, the emulator calibrated on that record
# (`CALIBRATION`, notebook 09): its identifiable parameters vary over their 95 % intervals
# (`eha.UncertaintyModel.from_calibration`), the rest over their default ranges. Without a twin
# there is nothing to vary and the notebook ends after the setup.

# %%
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import ehatools as eha
from ehatools.notebook import finding, notebook_setup, use_workbook_style
from ehatools import paper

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
CONSTRAINTS = {"overshoot": 5.0, "Ms": 1.6}       # upper bounds [%], [-]
N_SCENARIOS = 200        # fresh evaluation scenarios
N_DESIGN = 16            # design scenarios of the robust optimum
ALPHA = 0.9              # CVaR level [-]
ROBUST_KP = (0.5, 8.0, 13)               # grid: Kp geometric from, to [V/cm], points; per cm,
ROBUST_KI = (0.0, 0.04)                  # ... Ki values [V/(cm s)]      converted to the record's length unit
ROBUST_KD = (0.0, 0.005, 0.01, 0.015)    # ... Kd values [V s/cm]

# %% [markdown]
# ## The identified model and the twin
# Identification by the same call as notebooks 01–07 and the twin by `eha.twin_of`, both through
# `notebook_setup` (as in notebook 06). Ms of every scenario comes from its own linearised
# emulator (`eha.linearise`).

# %%
setup = notebook_setup(RECORD, COLUMNS, TS, POSITION_UNIT, ORDERS, ESTIMATION, VALIDATION, OFFSET,
                           CONTROLLER, CALIBRATION,
                           read=READ, scale=SCALE, time_tolerance=TIME_TOLERANCE, resample=RESAMPLE)
model, (pos_unit, cmd_unit) = setup.model, setup.units   # the units of every label below
record_plan = setup.design(U_LIMITS, None, None, CONTROLLER)   # the paper-scale grid on the shipped record, else proposed
print(setup.summary())
print(setup.capabilities())

# %% [markdown]
# ## Uncertain rigs
#
# No real rig is the nominal emulator. Entrained air lowers the effective bulk modulus, the
# supply pressure sags, the load mass changes with the fixture, valve gain and friction drift.
# `eha.uncertainty` gives each of these a range with its source (Merritt 1967; Jelali & Kroll
# 2003; the Rexroth RE 29105 data sheet) and samples scenarios with a seeded Latin hypercube;
# the nominal rig is one point inside the ranges (on a user's record: the calibrated one, with the
# calibration's intervals). `eha.run_scenarios(gains, scenarios)`
# runs every gain set on every scenario in one batch (arrays `(n_scenarios, n_gains)`).
#
# We pick gains on a wide grid in two ways, both under the constraints overshoot ≤ 5 % and
# Ms ≤ 1.6 (`CONSTRAINTS`; Ms on each scenario's linearised emulator, `eha.linearise`):
#
# * **nominal-optimal**: least step ISE on the nominal rig;
# * **robust-optimal**: least CVaR$_{0.9}$ of the step ISE over `N_DESIGN` design scenarios
#   (the mean of the worst 10 %), the constraints holding in *every* design scenario:
#
# $$\text{CVaR}_\alpha(J) = \text{VaR}_\alpha + \frac{E[(J - \text{VaR}_\alpha)_+]}{1-\alpha},\qquad J:\ \text{the step ISE of one scenario}.$$
#
# Then both, and Table 2's gains, meet `N_SCENARIOS` fresh scenarios (another seed). Every scenario
# is an emulator, in the emulator's units (cm and the command unit).

# %%
setup.end_unless(setup.has_twin, f"{setup.no_twin}: the scenarios vary the twin")

# %%
model_u = setup.twin.uncertainty()
for name, rg in model_u.ranges.items():
    print(f"{name:17s} {rg.low:10.3g} .. {rg.high:<10.3g} {rg.distribution:10s} nominal {getattr(model_u.nominal, name):.3g}")
design_scen = eha.sample_scenarios(N_DESIGN, model_u, seed=SEED + 1)
eval_scen = eha.sample_scenarios(N_SCENARIOS, model_u, seed=SEED + 2)
grid = record_plan.robust_grid(ROBUST_KP, ROBUST_KI, ROBUST_KD)   # per cm converted, or proposed from the model
run_kw = dict(duration=DURATION, seed=SEED, Ts=setup.twin.Ts, u_limits=U_LIMITS, command_unit=setup.twin.command_unit,
              position_unit=setup.twin.position_unit, **setup.weights)   # the rig's set-point weights b, c, kept
print(f"grid: {len(grid)} gain sets; design scenarios: {N_DESIGN}; evaluation scenarios: {N_SCENARIOS}")

# %% [markdown]
# ### Nominal and robust optimum on the grid
# `eha.robust_sweep` evaluates every gain set on every scenario and picks the least robust cost
# among the gain sets whose constraint levels (here: worst case over the scenarios) meet the bounds.

# %%
nominal_sw = eha.robust_sweep(grid, [model_u.nominal], cost="step_ise", aggregate_kind="mean",
                              constraints=CONSTRAINTS, **run_kw)
robust_sw = eha.robust_sweep(grid, design_scen, cost="step_ise", aggregate_kind="cvar", alpha=ALPHA,
                             constraints=CONSTRAINTS, **run_kw)
robust_found = nominal_sw.best is not None and robust_sw.best is not None
eha.report_design("robust_optimum", robust_sw.best, model, DURATION, **setup.weights)   # summary.json
eha.report_design("nominal_optimum", nominal_sw.best, model, DURATION, **setup.weights)
optimal = {"nominal-optimal": nominal_sw.best, "robust-optimal": robust_sw.best}
candidates = {k: g for k, g in optimal.items() if g is not None} | {"Table 2 (sine)": setup.per_unit(paper.TABLE2["sine"])}
finding(robust_found, f"no gain set of the grid meets {CONSTRAINTS} (feasible on the nominal twin: "
            f"{nominal_sw.feasible_fraction:.0%}, in every design scenario: {robust_sw.feasible_fraction:.0%}): widen "
            f"ROBUST_KP/KI/KD or relax CONSTRAINTS; compared below: {', '.join(candidates)}");

# %% [markdown]
# Which rigs make the bounds hard? `RobustSweep.constraint_ratio` gives, per design scenario and
# gain set, the largest value / bound ratio over the constraints ($\le 1$: the bounds hold on
# that rig). Take the robust optimum, or where there is none the gain set whose worst ratio
# over the scenarios is least (the closest to robust feasibility): the rank correlation of its
# ratio with each parameter names the parameters that make the bounds hard to meet.

# %%
bound_ratio = robust_sw.constraint_ratio()
k_grid, k_label = ((robust_sw.best_index, "robust optimum") if robust_found
            else (int(bound_ratio.max(axis=0).argmin()), "closest to robust feasibility"))
scen_table = pd.DataFrame([[getattr(s, n) for n in model_u.names] for s in design_scen], columns=model_u.names)
drivers = scen_table.corrwith(pd.Series(bound_ratio[:, k_grid]), method="spearman").dropna()
drivers = drivers.sort_values(key=abs, ascending=False)
Kp, Ki, Kd = grid[k_grid]
print(f"{k_label}: Kp = {Kp:.3f} {cmd_unit}/{pos_unit}, "
      f"Ki = {Ki:.3f} {cmd_unit}/({pos_unit} s), Kd = {Kd:.4f} {cmd_unit} s/{pos_unit}; its value/bound ratio "
      f"over the design scenarios {bound_ratio[:, k_grid].min():.2f} .. {bound_ratio[:, k_grid].max():.2f} (feasible where <= 1)")
print("rank correlation of that ratio with each parameter (positive: a higher value makes the bounds harder):")
print(drivers.round(2).to_string())

# %%
# NBVAL_CHECK_OUTPUT
print(f"feasible on the nominal twin: {nominal_sw.feasible_fraction:.2f}; in every design scenario: "
      f"{robust_sw.feasible_fraction:.2f}")
for name, g in candidates.items():
    print(f"{name:16s} Kp = {g[0]:.3f} {cmd_unit}/{pos_unit}, Ki = {g[1]:.3f} {cmd_unit}/({pos_unit} s), "
          f"Kd = {g[2]:.4f} {cmd_unit} s/{pos_unit}")

# %% [markdown]
# ### The candidate gain sets on fresh scenarios
# The nominal and the robust optimum (those the grid found) and Table 2's gains.
# ISE, overshoot and peak |u| on the emulator (noise, quantisation, saturation on), Ms on each
# scenario's linear model.

# %%
G3 = np.array(list(candidates.values()))
short = [k.split(" (")[0].removesuffix("-optimal") for k in candidates]   # axis labels
per = eha.robust_sweep(G3, eval_scen, "step_ise", extra=("overshoot", "peak_u", "Ms"), **run_kw).per_scenario
nominal_ise = eha.run_closed_loop(G3, params=model_u.nominal, **run_kw).ise
labels = {"step_ise": f"step ISE [{pos_unit}² s]", "overshoot": "overshoot [%]", "Ms": "Ms [-]",
          "peak_u": f"peak |u| [{cmd_unit}]"}
fig, axes = plt.subplots(1, 4, figsize=(12, 3.2))
for ax, (key, label) in zip(axes, labels.items()):
    vals = per[key]
    ax.violinplot([vals[:, j][np.isfinite(vals[:, j])] for j in range(len(G3))], showmedians=True)
    ax.set_xticks(np.arange(1, len(G3) + 1), short)
    ax.set_ylabel(label)
    if key in CONSTRAINTS:
        ax.axhline(CONSTRAINTS[key], color="k", ls="--", lw=1)
fig.suptitle(f"{N_SCENARIOS} emulator scenarios (LHS, seed {SEED + 2}); dashed: the bounds")
plt.show()

# %%
# NBVAL_CHECK_OUTPUT
broken = {k: (per[k] > v).mean(axis=0) for k, v in CONSTRAINTS.items()}
for j, name in enumerate(candidates):
    print(f"{name:16s} nominal ISE {nominal_ise[j]:.4f} {pos_unit}² s; over scenarios: median ISE "
          f"{np.median(per['step_ise'][:, j]):.4f}, CVaR0.9 {eha.robust.aggregate(per['step_ise'][:, [j]], 'cvar', ALPHA)[0]:.4f} "
          f"{pos_unit}² s; breaks overshoot <= {CONSTRAINTS['overshoot']:g} %: {broken['overshoot'][j]:.1%}, "
          f"Ms <= {CONSTRAINTS['Ms']:g}: {broken['Ms'][j]:.1%}; "
          f"max peak |u| {per['peak_u'][:, j].max():.2f} {cmd_unit}")

# %% [markdown]
# On the shipped data, the nominal optimum sits on the constraint boundary of the nominal rig. On fresh rigs it breaks
# the overshoot bound in about a fifth of the scenarios and Ms ≤ 1.6 in some. The robust optimum
# (a lower Kp, with integral action) meets both bounds in every evaluation scenario. It costs about
# 13 % of nominal ISE: that is the price of robustness. Table 2's gains are safe as well, but their
# ISE is about three times larger on every rig. An engineer who cannot measure the rig's bulk
# modulus, valve lag and supply pressure should take the robust gains.

# %% [markdown]
# ### Which parameter hurts most: one at a time
# Each uncertain parameter at its low and its high bound, all others nominal; the bar is the
# larger ISE change of the two, for the nominal-optimal and the robust-optimal gains (Table 2's where
# the grid found neither).

# %%
opt_names = [k for k in candidates if k.endswith("-optimal")] or ["Table 2 (sine)"]   # the grid's optima found above
n_opt = len(opt_names)
oat = eha.uncertainty.one_at_a_time(model_u)
oat_scen = [s for pair in oat.values() for s in pair]
oat_res = eha.run_scenarios(G3[:n_opt], oat_scen, **run_kw)
d_ise = (oat_res.ise.reshape(len(oat), 2, n_opt) / nominal_ise[:n_opt] - 1).max(axis=1) * 100   # (param, gains) [%]
order = np.argsort(d_ise[:, 0])[::-1]
names = np.array(list(oat))[order]
fig, ax = plt.subplots(figsize=(7, 3.2))
x = np.arange(len(names))
width = 0.8 / n_opt
for j, label in enumerate(opt_names):
    ax.bar(x + (j - (n_opt - 1) / 2) * width, d_ise[order, j], width, label=label)
ax.set_xticks(x, names, rotation=30, ha="right")
ax.set_ylabel("ISE increase at the worse bound [%]")
ax.legend()
plt.show()

# %%
# NBVAL_CHECK_OUTPUT
for n, d in zip(names, d_ise[order]):
    print(f"{n:17s} " + "   ".join(f"{label} {v:+7.1f} %" for label, v in zip(opt_names, d)))
print(f"hurts most: {names[0]}")

# %% [markdown]
# On the shipped data, the valve time constant hurts the ISE most: a slower valve adds phase lag inside the loop's
# bandwidth. Next come the supply pressure and the valve flow gain, which both set the loop gain
# through ``K sqrt(P_s)``. Friction, bulk modulus, leakage and load mass barely move the step ISE.
# They act on the hydraulic resonance (about 1000 rad/s), far above the loop's crossover. So where
# the rig's data sheet leaves room, measure the valve's step response and the supply pressure first.

# %% [markdown]
# ## Summary
# On the shipped data the nominal optimum sits on the constraint boundary and breaks it on a share
# of other rigs; the CVaR-robust gains keep the bounds on every fresh rig at a price in nominal
# ISE, and the valve's time constant is the uncertain parameter that matters most.
#
# ## Checks
# The claims of the text, on this run: asserted on the shipped record (the full run), printed as
# warnings on another record.

# %%
assert robust_found or not setup.shipped, "the shipped record's grid has feasible gain sets"
setup.end_unless(robust_found, "no robust optimum on this grid: its price and the claims about it are not checked")

# %%
# NBVAL_CHECK_OUTPUT
price = nominal_ise[1] / nominal_ise[0] - 1
print(f"price of robustness: {price:+.1%} nominal ISE")

# %%
assert robust_sw.feasible[robust_sw.best_index] and nominal_sw.feasible[nominal_sw.best_index]
strict = setup.shipped                       # the text's claims are those of the shipped data
finding(np.all(np.isfinite(per["step_ise"])), "a scenario destabilised a candidate", strict=setup.shipped)
finding(nominal_ise[0] <= nominal_ise[1] + 1e-12, "the robust optimum beats the nominal one on the nominal "
            "rig: the grid is too coarse", strict=setup.shipped)
finding(broken["overshoot"][0] > 0.10 and broken["Ms"][0] > 0.02, "the nominal optimum breaks the bounds "
            f"in only {broken['overshoot'][0]:.1%} (overshoot) and {broken['Ms'][0]:.1%} (Ms) of the rigs",
            strict=strict)
finding(broken["overshoot"][1] == 0.0 and broken["Ms"][1] == 0.0, "the robust optimum breaks the bounds in "
            f"{broken['overshoot'][1]:.1%} (overshoot) and {broken['Ms'][1]:.1%} (Ms) of the fresh rigs: raise "
            "N_DESIGN", strict=strict)
finding(0.05 < price < 0.25, f"price of robustness {price:+.1%} (the text says 5-25 %)", strict=strict)
finding(np.median(per["step_ise"][:, 2]) > 2.5 * np.median(per["step_ise"][:, 1]),
            "Table 2's median ISE is less than 2.5 x the robust optimum's", strict=strict)
finding(names[0] == "valve_tau" and set(names[1:3]) == {"supply_pressure", "rated_flow"},
            f"the parameters that hurt most are {list(names[:3])}", strict=strict)
finding(d_ise[order[3:], :].max() < 0.25 * d_ise[order[0], 0], "the fourth parameter hurts more than a "
            "quarter of the first", strict=strict)
print("checks done")
