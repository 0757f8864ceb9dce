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
# # 04 · The RBF metamodel: Steps 1–7 and Table 2
#
# The paper's contribution: fit a radial-basis-function network (eqs. 11–15, trained as MATLAB's
# `newrb` does) to the ISE over the 540 gain sets of D, evaluate it on the 1560 of D′, and take the
# gains with the least predicted ISE. Because the sweep of notebook 03 is cheap, we can also check
# the metamodel against the brute-force answer on D′, for the identified model and for eq. (18).
# On a user's record the identified model's D and D′ are proposed from it (`setup.design`, as in
# notebook 03), its loop simulated with the record's command limits; eq. (18) keeps Table 1.

# %%
import warnings

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from scipy.interpolate import RBFInterpolator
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
OFFSET = "keep"          # as in notebook 01: "keep", "remove" or "estimate"
DURATION = 10.0                            # [s]
REFERENCES = {"step": dict(amplitude=1.0), "sine": dict(amplitude=1.0, frequency=0.1)}   # [position unit], [Hz]
MAX_ROUNDS = 10                            # Step 7: refinement rounds at most
U_LIMITS = (-10.0, 10.0) # command range [command unit], simulated on a user's record; the paper valve: +-10 V

# %%
setup = notebook_setup(RECORD, COLUMNS, TS, POSITION_UNIT, ORDERS, ESTIMATION, offset=OFFSET,
                           read=READ, scale=SCALE, time_tolerance=TIME_TOLERANCE, resample=RESAMPLE)
model, (pos_unit, cmd_unit) = setup.model, setup.units     # position and command units of every label below
record_plan = setup.design(U_LIMITS, REFERENCES)     # Table 1 on the shipped record, proposed from the model on any other
setup.check_u_limits(U_LIMITS)                # a WARNING where U_LIMITS is +-10 V but the command is not in V
ident_name = "identified ARX" + "".join(map(str, ORDERS))
plants = {ident_name: model, "paper eq. (18)": paper.eq18_tf()}
spaces = {ident_name: (record_plan.space, record_plan.large_space), "paper eq. (18)": (paper.D, paper.D_LARGE)}
sim_kw = lambda p, r: record_plan.sim_kw(r) if p == ident_name else eha.plan.PAPER_REFERENCES[r]   # eq. (18): the paper's
D, DL = spaces[ident_name]                    # the identified model's spaces
print(record_plan.describe())

# %% [markdown]
# ## Steps 1–4 with the paper's settings
# 30 centres at most, spread β = 200, error goal 0.1, inputs the raw gains. MATLAB's `newrb` net is
#
# $$\hat J(x) = w_0 + \sum_{i=1}^{m} w_i\,\exp\!\big(-(b\,\lVert x-c_i\rVert)^2\big),\qquad b = \frac{\sqrt{\ln 2}}{\beta};$$
#
# the next centre is the training point with the largest error reduction (orthogonal least
# squares), weights and bias by least squares.

# %%
ise_D = {(p, r): eha.sweep(plant, spaces[p][0], reference=r, duration=DURATION, **sim_kw(p, r))[f"{r}_ise"]
         for p, plant in plants.items() for r in record_plan.references}
ise_DL = {(p, r): eha.sweep(plant, spaces[p][1], reference=r, duration=DURATION, **sim_kw(p, r))[f"{r}_ise"]
          for p, plant in plants.items() for r in record_plan.references}
stable_D = {k: np.isfinite(v) for k, v in ise_D.items()}    # unstable gain sets (ISE inf): left out of every fit
print("unstable gain sets of D, dropped before the fits: "
      + ", ".join(f"{p} {r} {int((~ok).sum())} of {ok.size}" for (p, r), ok in stable_D.items()))
key = (ident_name, "step")
ok = stable_D[key]
net_paper = eha.paper.rbf_network().fit(D.gains[ok], ise_D[key][ok])
print(f"ISE over D: {ise_D[key][ok].min():.3g}..{ise_D[key][ok].max():.3g} {pos_unit}² s, variance {ise_D[key][ok].var():.2e} ({pos_unit}² s)² "
      f"against the goal {paper.RBF_GOAL} ({pos_unit}² s)²")
print(f"paper settings: {net_paper.n_neurons} neuron(s), stop: {net_paper.stop_reason_}, "
      f"training MSE {net_paper.mse_:.2e} ({pos_unit}² s)², condition number {net_paper.condition_number_:.2e}")

# %% [markdown]
# The goal of 0.1 (position unit² s)² is met by the first neuron: the variance of the ISE over D (printed above)
# is far below the goal, so one unit plus the bias already fits "well enough". With spread 200 on gains of order 1, that neuron is almost flat: the
# network is a bias plus a gentle bowl. Forcing all 30 centres on raw gains shows the conditioning
# problem: the units are numerically identical.

# %%
net_30 = eha.RBFNetwork(spread=paper.RBF_SPREAD, goal=0.0, max_neurons=paper.RBF_CENTRES)
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    net_30.fit(D.gains[ok], ise_D[key][ok])
print(f"30 centres forced: {net_30.n_neurons} neurons kept, rank {net_30.rank_}, "
      f"condition number {net_30.condition_number_:.1e}, rank deficient: {net_30.rank_deficient_}")
print("warnings:", [type(w.message).__name__ for w in caught])

# %% [markdown]
# ## A better default: scaled inputs
# `RBFNetwork.scaled()` maps each gain to [0, 1] on D and picks the spread and the number of
# neurons by leave-one-out error, keeping the design well conditioned.

# %%
net_scaled = eha.RBFNetwork.scaled().fit(D.gains[ok], ise_D[key][ok])
print(f"scaled: {net_scaled.n_neurons} neurons, spread {net_scaled.spread_:.3f} (scaled units), "
      f"condition number {net_scaled.condition_number_:.1e}")

# %% [markdown]
# ## Step 5: predicted vs simulated ISE on D′
# On the identified model, step reference; scipy's `RBFInterpolator` (thin-plate spline, same scaled
# inputs) is the reference implementation beside ours.

# %%
nets = {"paper settings": net_paper, "scaled default": net_scaled}
okL = np.isfinite(ise_DL[key])                # D' gain sets that are stable: an unstable loop has no ISE to predict
preds = {name: net.predict(DL.gains[okL]) for name, net in nets.items()}
preds["scipy thin-plate RBF"] = RBFInterpolator(eha.minmax_scale(D.gains[ok]), ise_D[key][ok])(
    eha.minmax_scale(DL.gains[okL], reference=D.gains[ok]))
fig, axes = plt.subplots(1, 3, figsize=(10, 3.2))
for ax, (name, pred) in zip(axes, preds.items()):
    eha.plot_parity(pred, ise_DL[key][okL], ax=ax, unit=f"{pos_unit}² s", predicted_name=f"{name}: predicted")

# %%
# NBVAL_CHECK_OUTPUT
for name, pred in preds.items():
    err = eha.relative_errors(pred, ise_DL[key][okL])
    print(f"{name:22s} relative error on D': largest {100 * err.max:5.1f} %, mean {100 * err.mean:5.1f} %")
if not okL.all():
    print(f"({(~okL).sum()} of the {okL.size} gain sets of D' are unstable on this plant and left out)")

# %% [markdown]
# No network predicts D′ closely everywhere, and the reason is the design of Table 1: D has only two
# Ki values (0.05, 0.065) while D′ reaches out to 0.04 and 0.073, and D′'s Kp goes beyond D's 0.89.
# On those points every fit extrapolates. The scaled default is well conditioned and interpolates D
# exactly but extrapolates no better than the flat paper network; scipy's thin-plate spline, whose
# polynomial tail extrapolates linearly, does best. What matters for tuning is where the minimum
# lands, below.

# %% [markdown]
# ## Step 6: the picks, beside Table 2 and the brute-force optimum on D′
# Regret $=$ ISE(pick)/ISE(brute-force best on D′) − 1, with the ISE of the pick simulated.

# %%
rows = []
for (pname, ref), ise_large in ise_DL.items():
    best = int(np.argmin(ise_large))
    (Dp, DLp), ok_p = spaces[pname], stable_D[pname, ref]
    for name, template in [("paper settings", eha.paper.rbf_network()), ("scaled default", eha.RBFNetwork.scaled())]:
        net = template.fit(Dp.gains[ok_p], ise_D[pname, ref][ok_p])
        i = int(np.argmin(net.predict(DLp.gains)))
        rows.append({"plant": pname, "reference": ref, "network": name,
                     "Kp": DLp.gains[i, 0], "Ki": DLp.gains[i, 1], "Kd": DLp.gains[i, 2],
                     f"ISE [{pos_unit}² s]": ise_large[i], "regret [%]": 100 * (ise_large[i] / ise_large[best] - 1)})
    rows.append({"plant": pname, "reference": ref, "network": "brute force on D'",
                 "Kp": DLp.gains[best, 0], "Ki": DLp.gains[best, 1], "Kd": DLp.gains[best, 2],
                 f"ISE [{pos_unit}² s]": ise_large[best], "regret [%]": 0.0})
    t2 = np.asarray(paper.TABLE2[ref]) * (record_plan.per_unit if pname == ident_name else 1.0)   # converted per unit
    ise_t2 = eha.sweep(plants[pname], np.array([t2]), reference=ref, duration=DURATION, **sim_kw(pname, ref))[f"{ref}_ise"][0]
    rows.append({"plant": pname, "reference": ref, "network": "paper Table 2", "Kp": t2[0], "Ki": t2[1], "Kd": t2[2],
                 f"ISE [{pos_unit}² s]": ise_t2, "regret [%]": 100 * (ise_t2 / ise_large[best] - 1)})
picks = pd.DataFrame(rows)

# %%
# NBVAL_CHECK_OUTPUT
shown = picks.round({"Kp": 4, "Ki": 4, "Kd": 4, f"ISE [{pos_unit}² s]": 5, "regret [%]": 2})
shown["regret [%]"] += 0.0      # a last-bit negative regret rounds to -0.00 on some machines: print it as 0.00
shown

# %% [markdown]
# **Where we differ from the paper, and why.** On the shipped record's model and on eq. (18) the ISE over Table 1's spaces falls
# monotonically towards the corner (largest Kp, smallest Ki, largest Kd), so the brute-force best on D′
# is (0.968, 0.04, 0.0091): exactly the paper's *sine* gains of Table 2. The paper's *step* gains
# (0.709, 0.07, 0.0091) are not all on the D or D′ grids (Table 1's ranges read literally as MATLAB colon ranges); they are
# worse by the regret shown for every plant here, eq. (18) included. The paper's network, stopped at
# one nearly flat neuron by the 0.1 goal, behaves like a tilted plane and lands on that corner too,
# which is why it "works" on D′; the paper does not give the ISE values, the horizon or the
# reference amplitude, so its step pick cannot be reproduced from what is published.

# %% [markdown]
# ## Step 7: refine around the best gains until the verified ISE stops improving
# `eha.tune` runs Steps 1–6, then re-centres both spaces on the best verified gains, shrinks them and
# repeats. By default it stays inside the box of D′ (the engineer's space). Every plant evaluation is
# recorded, so the cost of the metamodel can be set against the 1560 simulations of brute force.

# %%
tuned = {(p, r): eha.tune(plant, *spaces[p], reference=r, max_rounds=MAX_ROUNDS, duration=DURATION, **sim_kw(p, r))
         for p, plant in plants.items() for r in record_plan.references}

# %%
# NBVAL_CHECK_OUTPUT
pd.DataFrame([{"plant": p, "reference": r, "Kp": t.gains[0], "Ki": t.gains[1], "Kd": t.gains[2],
               f"ISE [{pos_unit}² s]": t.cost, "vs D' best [%]": 100 * (t.cost / ise_DL[p, r].min() - 1),
               "rounds": t.n_rounds, "plant evaluations": t.n_evaluations, "stop": t.stop_reason}
              for (p, r), t in tuned.items()]).round(4)

# %% [markdown]
# The refined metamodel lands within a fraction of a per cent of the brute-force best of D′ (on its
# corner or next to it). It is not cheaper here: every round simulates all of D again (540 gain sets)
# plus one check, so two rounds already cost more than half of brute force's 1560 evaluations (the
# table's last columns). A metamodel pays off when an
# evaluation is expensive and D is much smaller than D′: on the rig (notebook 05), not on a linear model.

# %% [markdown]
# **Beyond Table 1.** With `bounds=None`, an axis whose pick sits on the edge of D′ moves on with
# the pick. For ISE alone the search then keeps walking towards stiffer loops; here it runs for
# `MAX_ROUNDS` rounds on the identified model:

# %%
explore = eha.tune(model, D, DL, reference="step", max_rounds=MAX_ROUNDS, bounds=None, duration=DURATION,
                   **record_plan.sim_kw("step"))
eha.plot_tuning(explore, position_unit=pos_unit);

# %%
# NBVAL_CHECK_OUTPUT
stiff = eha.simulate_batch(model, np.array([explore.gains]), reference="step", duration=DURATION,
                           **record_plan.sim_kw("step")).step
print(f"after {explore.n_rounds} rounds ({explore.stop_reason}, {explore.n_evaluations} evaluations): "
      f"gains {np.round(explore.gains, 4)}, ISE {explore.cost:.4f} {pos_unit}² s, overshoot {stiff.overshoot[0]:.1f} %, "
      f"settling {stiff.settling_time[0]:.2f} s")

# %% [markdown]
# ISE alone rewards ever stiffer loops: Table 1's spaces stop far short of where it would go. The
# paper's spaces are therefore a design decision, not an optimum; notebook 05 shows what the rig
# makes of the gains.
#
# Beyond Table 1's box — sensitivity peak, margins, load rejection, sensor noise and a constrained
# optimum with classical baselines: see [notebook 06](06_constrained_design.ipynb); the same problem
# tuned in 50 rig experiments: [notebook 07](07_tuning_in_few_experiments.ipynb); gains robust to rig
# uncertainty: [notebook 08](08_robust_gains.ipynb).

# %% [markdown]
# ## Responses at the chosen gains (Figs. 9–10)
# The single-pass (paper's Steps 1–6, scaled network) picks on the identified model.

# %%
single = {r: eha.tune(model, D, DL, reference=r, refine=False, duration=DURATION, **record_plan.sim_kw(r))
          for r in record_plan.references}
resp = {r: eha.simulate_batch(model, np.array([single[r].gains]), reference=r, duration=DURATION, **record_plan.sim_kw(r))
        for r in record_plan.references}
for r in single:                                   # gains and step ISE on the model, for summary.json
    eha.report_design(f"steps16_{r}", single[r].gains, model, DURATION, **record_plan.sim_kw("step"))
for r, res in resp.items():
    eha.plot_response(res.t, res.y[0], r=res.r, u=res.u[0], label=f"{r}, gains {np.round(single[r].gains, 4)}",
                      position_unit=pos_unit, command_unit=cmd_unit)

# %%
# NBVAL_CHECK_OUTPUT
m = resp["step"].step
print(f"step at {np.round(single['step'].gains, 4)}: rise time {m.rise_time[0]:.2f} s, settling time "
      f"{m.settling_time[0]:.2f} s, overshoot {m.overshoot[0]:.2f} %, steady-state error {m.steady_state_error[0]:.1e} {pos_unit}")
print(f"sine at {np.round(single['sine'].gains, 4)}: ISE {resp['sine'].ise[0]:.4f} {pos_unit}² s, "
      f"largest tracking error {np.abs(resp['sine'].e[0]).max():.3f} {pos_unit}")

# %% [markdown]
# ## Checks
# The claims of the text, on this run: asserted on the shipped record; on another record a finding
# that does not hold is printed as a warning with the number and what to try.

# %%
SHIPPED = setup.shipped
worst = picks.loc[picks.network == "scaled default", "regret [%]"].max()
finding(worst < 5, f"the scaled network's pick is {worst:.1f} % off the brute-force best (5 % expected): "
            "the ISE surface of this plant is not smooth over Table 1's spaces; compare notebook 03's maps", strict=SHIPPED)
off = max(100 * (t.cost / ise_DL[k].min() - 1) for k, t in tuned.items())
finding(off <= 1.0, f"Step 7 ends {off:.2f} % above the brute-force best of D' (1 % expected): raise MAX_ROUNDS",
            strict=SHIPPED)
print("checks done")
