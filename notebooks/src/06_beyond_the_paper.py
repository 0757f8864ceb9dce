# %% [markdown]
# # 06 · Beyond the paper, part 1: margins, load rejection, noise and the Pareto front
#
# Over Table 1's spaces the ISE falls monotonically towards one corner, and Steps 1–7 return that
# corner: the answer is decided by the box, not by the rig. ISE alone also misleads on an
# integrating plant (ISE-optimal loops drift towards PD-like controllers with poor load rejection;
# Ali & Majhi, ISA Transactions 49, 2010). Before gains go on a rig an engineer checks the
# sensitivity peak Ms, the gain and phase margins, the response to a load, the valve command and
# how much sensor noise reaches the valve. Here we compute all of them, exactly for the discrete
# loop of Fig. 8, for more than 10⁴ gain sets of a wide box in one batch; draw the Pareto fronts;
# find the best step ISE subject to overshoot ≤ 5 % and Ms ≤ 1.6; and compare it with the
# classical baselines (SIMC, a 60° phase-margin design, Ziegler–Nichols, the paper's Table 2 and
# Steps 1–7) on the identified model and on the emulated rig.

# %%
import time

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import ehatools as eha
from ehatools import paper

eha.use_workbook_style()
np.random.seed(0)

# %% tags=["parameters"]
CSV_PATH = "../data/eha_multisine.csv"
ORDERS = (3, 3, 1)
ESTIMATION = (1, 1001)
DURATION = 10.0                                   # [s]
REFERENCES = {"step": dict(amplitude=1.0), "sine": dict(amplitude=1.0, frequency=0.1)}  # [cm], [Hz]
U_LIMITS = (-10.0, 10.0)                          # valve command range [V]
SEED = 0                                          # sensor-noise seed of every "experiment"
BOX = [[0.1, 6.0], [0.0, 1.0], [0.0, 0.3]]        # Kp [V/cm], Ki [V/(cm s)], Kd [V s/cm]
GRID = (36, 11, 31)                               # brute-force grid points per gain (12 276 sets)
CONSTRAINTS = {"overshoot": 5.0, "Ms": 1.6}       # upper bounds [%], [-]
LOAD_V = 1.0                                      # load step at the valve input, model [V]
LOAD_N = 3000.0                                   # load force step on the emulator [N]

# %% [markdown]
# ## The identified model
# ARX331 on the estimation samples, as in notebook 01.

# %%
data = eha.read_csv(CSV_PATH)
model = eha.arx(data[ESTIMATION[0] - 1:ESTIMATION[1]], *ORDERS)
print(f"ARX{''.join(map(str, ORDERS))}, Ts = {model.Ts} s")

# %% [markdown]
# ## Every criterion for 12 276 gain sets, in one batch
# `eha.constrained_optimum` evaluates the whole grid of the wide box with `eha.evaluate_criteria`:
# the step, sine and load responses of the discrete loop (ISE $=\sum_k e_k^2 T_s$, overshoot,
# peak $|u|$), and from the frequency response of $L = C(z)P(z)$ on $(0, \pi/T_s]$
# $M_s=\max|1/(1+L)|$, $M_t=\max|L/(1+L)|$, the gain and phase margins, and the noise gain
# $\|{-C}/(1+CP)\|_2$ (std of the valve command per unit std of white sensor noise, V/cm).
# It then minimises the step ISE subject to the bounds: the best feasible grid point, polished by
# scipy's COBYQA with the bounds as explicit constraints.

# %%
t0 = time.perf_counter()
opt = eha.constrained_optimum(model, BOX, "step_ise", CONSTRAINTS, shape=GRID, duration=DURATION, load=LOAD_V)
elapsed = time.perf_counter() - t0
batch = opt.batch
J = np.where(batch.stable, batch["step_ise"], np.inf)
free = int(np.argmin(J))

# %%
# NBVAL_CHECK_OUTPUT
print(f"{batch.gains.shape[0]} gain sets; stable {batch.stable.mean():.1%}; feasible {opt.feasible_fraction:.1%}")
print(f"constrained optimum: Kp = {opt.gains[0]:.3f} V/cm, Ki = {opt.gains[1]:.3f} V/(cm s), "
      f"Kd = {opt.gains[2]:.4f} V s/cm, step ISE {opt.cost:.4f} cm² s")
print(f"unconstrained best of the grid: Kp = {batch.gains[free, 0]:.2f}, Ki = {batch.gains[free, 1]:.2f}, "
      f"Kd = {batch.gains[free, 2]:.3f}: ISE {J[free]:.4f} cm² s, Ms {batch['Ms'][free]:.2f}, "
      f"overshoot {batch['overshoot'][free]:.0f} %")

# %%
print(f"batch + polish: {opt.n_evaluations} evaluations in {elapsed:.1f} s")
assert opt.feasible and 0.06 < opt.cost < 0.08, opt.cost
assert batch["Ms"][free] > CONSTRAINTS["Ms"] and batch["overshoot"][free] > CONSTRAINTS["overshoot"]

# %% [markdown]
# Unconstrained, the ISE runs to a loop with a large sensitivity peak and double-digit overshoot;
# the bounds move the optimum inside the box, to a PD-like loop (Ki ≈ 0) with a small derivative.
# (The issue that asked for this notebook measured the same problem at (4.844, 0, 0.00667) with
# J* = 0.068388 cm² s.)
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
print(f"ultimate gain Ku = {ku[1]:.2f} V/cm, period Tu = {ku[2]:.3f} s (Tu = 2 Ts: the crossover is at Nyquist)")

# %% [markdown]
# ## Pareto fronts
# Every stable gain set of the batch; the dashed front keeps only the sets with overshoot ≤ 5 %.

# %%
ok_os = batch["overshoot"] <= CONSTRAINTS["overshoot"]
marks = {k: (crit["Ms"][i], crit["step_ise"][i]) for i, k in enumerate(base)}
fig, axs = plt.subplots(1, 2, figsize=(10, 3.8))
eha.plot_pareto(batch["Ms"], J, feasible=ok_os, marks=marks, ax=axs[0], xlim=(1.0, 4.0))
axs[0].axvline(CONSTRAINTS["Ms"], color="k", lw=0.8, ls=":")
marks_n = {k: (crit["noise_gain"][i], crit["step_ise"][i]) for i, k in enumerate(base)}
feas = batch.feasible(CONSTRAINTS)
eha.plot_pareto(batch["noise_gain"], J, feasible=feas, marks=marks_n, ax=axs[1],
                xlabel=("noise gain", "V/cm"), xlim=(0, 40))
axs[1].get_legend().remove()
axs[0].set_title("step ISE vs Ms")
axs[1].set_title("step ISE vs noise gain (dashed: overshoot and Ms bounds met)")
plt.show()

# %% [markdown]
# ## The baseline table: model and emulator
# Model: the linear discrete loop (load = 1 V at the valve input). Emulator: `eha.run_closed_loop`
# with every effect on (sensor noise, quantisation, ±10 V saturation, friction, valve lag), the
# step and sine references of notebooks 03–05, and a load force step of 3000 N from t = 0.
# Ms, the margins and the noise gain are properties of the linear model.

# %%
def emulate(gains):
    out = {}
    for ref, kw in REFERENCES.items():
        res = eha.run_closed_loop(gains, reference=ref, duration=DURATION, seed=SEED, **kw)
        out[f"{ref} ISE"] = res.ise
        if ref == "step":
            out["overshoot"] = res.step.overshoot
            out["peak |u|"] = np.abs(res.u).max(axis=1)
    nt = int(round(DURATION / paper.TS))
    res = eha.run_closed_loop(gains, reference=np.zeros(nt), duration=DURATION, seed=SEED,
                              disturbance=np.full(nt, LOAD_N))
    out["load IAE"] = res.integrals.iae
    return out

emu = emulate(G)
table = pd.DataFrame({
    "Kp [V/cm]": G[:, 0], "Ki [V/(cm s)]": G[:, 1], "Kd [V s/cm]": G[:, 2],
    "step ISE [cm² s]": crit["step_ise"], "sine ISE [cm² s]": crit["sine_ise"], "load IAE [cm s]": crit["load_iae"],
    "overshoot [%]": crit["overshoot"], "Ms": crit["Ms"], "GM": crit["gain_margin"],
    "PM [deg]": crit["phase_margin"], "peak |u| [V]": crit["peak_u"], "noise gain [V/cm]": crit["noise_gain"],
    "emu step ISE [cm² s]": emu["step ISE"], "emu sine ISE [cm² s]": emu["sine ISE"],
    "emu load IAE [cm s]": emu["load IAE"], "emu overshoot [%]": emu["overshoot"], "emu peak |u| [V]": emu["peak |u|"],
}, index=list(base))
table.round(4)

# %%
# NBVAL_CHECK_OUTPUT
for name in ("constrained optimum", "Table 2 sine (paper)", "Steps 1-7 (Table 1)"):
    r = table.loc[name]
    print(f"{name}: model ISE {r['step ISE [cm² s]']:.3f}, Ms {r['Ms']:.2f}, PM {r['PM [deg]']:.0f} deg; "
          f"emulator ISE {r['emu step ISE [cm² s]']:.3f} cm² s, overshoot {r['emu overshoot [%]']:.0f} %, "
          f"peak |u| {r['emu peak |u| [V]']:.1f} V")

# %%
co, t2 = table.loc["constrained optimum"], table.loc["Table 2 sine (paper)"]
assert co["Ms"] <= CONSTRAINTS["Ms"] + 1e-9 and co["overshoot [%]"] <= CONSTRAINTS["overshoot"] + 1e-9
assert co["emu step ISE [cm² s]"] < 0.5 * t2["emu step ISE [cm² s]"]          # the rig agrees with the model
assert co["emu peak |u| [V]"] < U_LIMITS[1]
assert not crit.stable[list(base).index("Ziegler-Nichols")] or crit["Ms"][list(base).index("Ziegler-Nichols")] > 2

# %% [markdown]
# ## Which gains for this rig?
# Take the constrained optimum. On the model its step ISE is under a third of the tuned Table 1 /
# Table 2 gains', and the emulator (noise, quantisation, saturation, friction on) confirms the
# ranking with nearly the same numbers, the overshoot and Ms within the bounds, a phase margin
# above 60° and a peak command of about 5 V, half the valve's range. The price is sensor noise:
# its noise gain is about five times that of the Table 2 gains, so check the valve chatter on the
# rig (the slider panel prints it). It is a PD-like loop (Ki ≈ 0): a constant load leaves an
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

# %%
def show(Kp, Ki, Kd, reference="step", plant="both"):
    g = np.array([[Kp, Ki, Kd]])
    c = eha.evaluate_criteria(model, g, duration=DURATION, load=LOAD_V)
    runs = {"ARX model": eha.simulate_batch(model, g, reference=reference, duration=DURATION, u_limits=U_LIMITS,
                                            **REFERENCES[reference]),
            "emulator": eha.run_closed_loop(g, reference=reference, duration=DURATION, seed=SEED,
                                            **REFERENCES[reference])}
    if plant != "both":
        runs = {plant: runs[plant]}
    first = next(iter(runs.values()))
    eha.plot_overlay(first.t, {k: r.y[0] for k, r in runs.items()}, r=first.r, u={k: r.u[0] for k, r in runs.items()})
    plt.show()
    for k, r in runs.items():
        print(f"{k}, {reference}: ISE {r.ise[0]:.4f} cm² s, peak |u| {np.abs(r.u[0]).max():.2f} V")
    print(f"model: Ms {c['Ms'][0]:.2f}, GM {c['gain_margin'][0]:.2f}, PM {c['phase_margin'][0]:.1f} deg, "
          f"noise gain {c['noise_gain'][0]:.2f} V/cm, load IAE {c['load_iae'][0]:.3f} cm s (1 V load), "
          f"overshoot {c['overshoot'][0]:.1f} %")
    return runs

_ = show(*opt.gains, reference="step")

# %%
eha.gain_sliders(show, kp=(0.1, 6.0, 0.001), ki=(0.0, 1.0, 0.001), kd=(0.0, 0.3, 0.0001),
                 plants=("both", "ARX model", "emulator"),
                 tuned={"step": tuple(opt.gains), "sine": tuple(opt.gains)}, initial=tuple(opt.gains))
