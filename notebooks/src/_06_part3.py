# Fragment: notebook 06, part 3 (robust gains over rig uncertainty), percent format.
# The coordinator splices it into notebooks/src/06_beyond_the_paper.py after part 1.
# Names assumed from part 1 (setup and parameters cells): np, plt, eha, paper (imports),
# DURATION [s] and SEED (sensor-noise seed).  The parameters of part 3 (QUICK, N_SCENARIOS, ...)
# go into the notebook's `parameters` cell; they are repeated in the first code cell below
# so that the fragment also runs on its own after part 1.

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
# Ms ≤ 1.6 (Ms on each scenario's linearised emulator, `eha.linearise`):
#
# * **nominal-optimal**: least step ISE on the nominal rig;
# * **robust-optimal**: least CVaR$_{0.9}$ of the step ISE over `N_DESIGN` design scenarios
#   (the mean of the worst 10 %), the constraints holding in *every* design scenario:
#
# $$\text{CVaR}_\alpha(X) = \text{VaR}_\alpha + \frac{E[(X - \text{VaR}_\alpha)_+]}{1-\alpha}.$$
#
# Then both, and Table 2's gains, meet `N_SCENARIOS` fresh scenarios (another seed).

# %%
QUICK = False                   # True: fewer scenarios (CI); the full run is the default
N_SCENARIOS = 60 if QUICK else 200   # fresh evaluation scenarios [-]
N_DESIGN = 8 if QUICK else 16        # design scenarios of the robust optimum [-]
ALPHA = 0.9                     # CVaR level [-]
LIMITS = {"overshoot": 5.0, "Ms": 1.6}   # [%], [-]
GRID = dict(Kp=np.geomspace(0.5, 8.0, 7 if QUICK else 13), Ki=(0.0, 0.04), Kd=(0.0, 0.005, 0.01, 0.015))
#           [V/cm], [V/(cm s)], [V s/cm]

# %%
model_u = eha.UncertaintyModel()
for name, rg in model_u.ranges.items():
    print(f"{name:17s} {rg.low:10.3g} .. {rg.high:<10.3g} {rg.distribution:10s} nominal {getattr(model_u.nominal, name):.3g}")
design_scen = eha.sample_scenarios(N_DESIGN, model_u, seed=SEED + 1)
eval_scen = eha.sample_scenarios(N_SCENARIOS, model_u, seed=SEED + 2)
grid = np.array(np.meshgrid(*GRID.values(), indexing="ij")).reshape(3, -1).T
run_kw = dict(duration=DURATION, seed=SEED)   # every scenario keeps its own RK4 substeps
print(f"grid: {len(grid)} gain sets; design scenarios: {N_DESIGN}; evaluation scenarios: {N_SCENARIOS}")

# %% [markdown]
# ### Nominal and robust optimum on the grid
# `eha.robust_sweep` evaluates every gain set on every scenario and picks the least robust cost
# among the gain sets whose constraint levels (here: worst case over the scenarios) meet the bounds.

# %%
nominal_sw = eha.robust_sweep(grid, [model_u.nominal], cost="ise", aggregate_kind="mean",
                              constraints=LIMITS, **run_kw)
robust_sw = eha.robust_sweep(grid, design_scen, cost="ise", aggregate_kind="cvar", alpha=ALPHA,
                             constraints=LIMITS, **run_kw)
if nominal_sw.best is None or robust_sw.best is None:
    raise ValueError("no gain set of the grid meets the constraints: widen GRID or relax LIMITS")
candidates = {"nominal-optimal": nominal_sw.best, "robust-optimal": robust_sw.best,
              "Table 2 (sine)": np.array(paper.TABLE2["sine"])}

# %%
# NBVAL_CHECK_OUTPUT
print(f"feasible on the nominal rig: {nominal_sw.feasible_fraction:.2f}; in every design scenario: "
      f"{robust_sw.feasible_fraction:.2f}")
for name, g in candidates.items():
    print(f"{name:16s} Kp = {g[0]:.3f} V/cm, Ki = {g[1]:.3f} V/(cm s), Kd = {g[2]:.4f} V s/cm")

# %% [markdown]
# ### The three gain sets on fresh scenarios
# ISE, overshoot and peak |u| on the emulator (noise, quantisation, saturation on), Ms on each
# scenario's linear model.

# %%
G3 = np.array(list(candidates.values()))
per = eha.robust.scenario_criteria(G3, eval_scen, ("ise", "overshoot", "peak_u", "Ms"), **run_kw)
nominal_ise = eha.run_closed_loop(G3, params=model_u.nominal, **run_kw).ise
labels = {"ise": "step ISE [cm² s]", "overshoot": "overshoot [%]", "Ms": "Ms [-]", "peak_u": "peak |u| [V]"}
fig, axes = plt.subplots(1, 4, figsize=(12, 3.2))
for ax, (key, label) in zip(axes, labels.items()):
    vals = per[key]
    ax.violinplot([vals[:, j][np.isfinite(vals[:, j])] for j in range(3)], showmedians=True)
    ax.set_xticks([1, 2, 3], ["nominal", "robust", "Table 2"])
    ax.set_ylabel(label)
    if key in LIMITS:
        ax.axhline(LIMITS[key], color="k", ls="--", lw=1)
fig.suptitle(f"{N_SCENARIOS} rig scenarios (LHS, seed {SEED + 2}); dashed: the bounds")
fig.tight_layout()

# %%
# NBVAL_CHECK_OUTPUT
broken = {k: (per[k] > v).mean(axis=0) for k, v in LIMITS.items()}
for j, name in enumerate(candidates):
    print(f"{name:16s} nominal ISE {nominal_ise[j]:.4f} cm² s; over scenarios: median ISE "
          f"{np.median(per['ise'][:, j]):.4f}, CVaR0.9 {eha.robust.aggregate(per['ise'][:, [j]], 'cvar', ALPHA)[0]:.4f} "
          f"cm² s; breaks overshoot <= 5 %: {broken['overshoot'][j]:.1%}, Ms <= 1.6: {broken['Ms'][j]:.1%}; "
          f"max peak |u| {per['peak_u'][:, j].max():.2f} V")
price = nominal_ise[1] / nominal_ise[0] - 1
print(f"price of robustness: {price:+.1%} nominal ISE")

# %%
assert np.all(np.isfinite(per["ise"])), "a scenario destabilised a candidate"
assert robust_sw.feasible[robust_sw.best_index] and nominal_sw.feasible[nominal_sw.best_index]
assert nominal_ise[0] <= nominal_ise[1] + 1e-12, "the nominal optimum must win on the nominal rig"
if not QUICK:   # the claims of the next markdown cell (full run)
    assert broken["overshoot"][0] > 0.10 and broken["Ms"][0] > 0.02
    assert broken["overshoot"][1] == 0.0 and broken["Ms"][1] == 0.0
    assert 0.05 < price < 0.25
    assert np.median(per["ise"][:, 2]) > 2.5 * np.median(per["ise"][:, 1])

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
fig.tight_layout()

# %%
# NBVAL_CHECK_OUTPUT
for n, d in zip(names, d_ise[order]):
    print(f"{n:17s} nominal-optimal {d[0]:+7.1f} %   robust-optimal {d[1]:+7.1f} %")
print(f"hurts most: {names[0]}")

# %%
if not QUICK:   # the claims of the next markdown cell (full run)
    assert names[0] == "valve_tau" and set(names[1:3]) == {"supply_pressure", "rated_flow"}
    assert d_ise[order[3:], :].max() < 0.25 * d_ise[order[0], 0]

# %% [markdown]
# The valve time constant hurts the ISE most: a slower valve adds phase lag inside the loop's
# bandwidth. Next come the supply pressure and the valve flow gain, which both set the loop gain
# through ``K sqrt(P_s)``. Friction, bulk modulus, leakage and load mass barely move the step ISE.
# They act on the hydraulic resonance (about 1000 rad/s), far above the loop's crossover. So where
# the rig's data sheet leaves room, measure the valve's step response and the supply pressure first.
