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
# # 05 · Simulation vs "experiment" on the nonlinear rig
#
# The paper's last step puts the tuned PID in the forward path of the real rig and finds the
# response "almost similar" to the simulation (Figs. 11–13). Our rig is the nonlinear emulator of
# eqs. (1)–(9): valve saturation at ±10 V with anti-windup, orifice flow, friction, a valve lag,
# stroke end stops, sensor noise and 16-bit quantisation, all at Ts = 0.05 s with a zero-order hold.
# We measure how far the linear ARX design carries, find which nonlinearity causes the difference,
# tune directly on "experiments", and end with gain sliders.

# %%
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import ehatools as eha
from ehatools import paper

eha.use_workbook_style()

# %% tags=["parameters"]
CSV_PATH = "../data/eha_multisine.csv"
ORDERS = (3, 3, 1)
ESTIMATION = (1, 1001)
DURATION = 10.0                                  # [s]
REFERENCES = {"step": dict(amplitude=1.0), "sine": dict(amplitude=1.0, frequency=0.1)}  # [cm], [Hz]
U_LIMITS = (-10.0, 10.0)                         # valve command range [V]
SEED = 0                                         # sensor-noise seed of every "experiment"
DISTURBANCE_N = 3000.0                           # load step for the disturbance run [N]
DISTURBANCE_AT = 5.0                             # ... applied at [s]

# %% [markdown]
# ## The model and the tuned gains, recomputed
# Identification as in notebook 01, tuning as in notebook 04 (Steps 1–7 on the identified model).

# %%
data = eha.read_csv(CSV_PATH)
model = eha.arx(data[ESTIMATION[0] - 1:ESTIMATION[1]], *ORDERS)
if not np.isclose(model.Ts, paper.TS, rtol=1e-6):
    raise ValueError(f"the emulator is the paper's rig sampled at Ts = {paper.TS} s; this data has Ts = {model.Ts:.6g} s, "
                     "so simulation and 'experiment' would not be comparable (notebooks 01-04 apply to any rig)")
tuned = {r: eha.tune(model, paper.D, paper.D_LARGE, reference=r, duration=DURATION, **kw)
         for r, kw in REFERENCES.items()}

# %%
# NBVAL_CHECK_OUTPUT
for r, t in tuned.items():
    print(f"{r}: Kp = {t.gains[0]:.4f} V/cm, Ki = {t.gains[1]:.4f} V/(cm s), Kd = {t.gains[2]:.4f} V s/cm "
          f"(model ISE {t.ise:.4f} cm² s)")

# %% [markdown]
# ## Simulation and "experiment" at the tuned gains (Figs. 12–13)
# The simulation is the linear ARX loop with the same ±10 V saturation and anti-windup; the
# experiment is the emulator, starting at rest at mid-stroke, with the reference as a deviation from there.

# %%
def simulate(gains, reference):
    return eha.simulate_batch(model, np.atleast_2d(gains), reference=reference, duration=DURATION,
                              u_limits=U_LIMITS, **REFERENCES[reference])

def experiment(gains, reference, **effects):
    return eha.run_closed_loop(np.atleast_2d(gains), reference=reference, duration=DURATION, seed=SEED,
                               **REFERENCES[reference], **effects)

sim = {r: simulate(t.gains, r) for r, t in tuned.items()}
exp = {r: experiment(t.gains, r) for r, t in tuned.items()}

# %%
for r in REFERENCES:
    eha.plot_overlay(sim[r].t, {"simulation (ARX331)": sim[r].y[0], "experiment (emulator)": exp[r].y[0]},
                     r=sim[r].r, u={"simulation (ARX331)": sim[r].u[0], "experiment (emulator)": exp[r].u[0]})
    plt.gcf().suptitle(f"{r} reference, gains {np.round(tuned[r].gains, 4)}")

# %% [markdown]
# ## Side by side, and "almost similar" as a number
# Agreement $= 100\,(1 - \lVert y_{exp} - y_{sim}\rVert / \lVert y_{sim} - \bar y_{sim}\rVert)$ %,
# the fit measure of `compare`; NRMSE is the same ratio without the 100·(1 − ·).

# %%
def agreement(y_exp, y_sim):
    e = eha.nrmse(y_sim, y_exp)
    return 100 * (1 - e), e

def metrics(res):
    row = {"ISE [cm² s]": res.ise[0], "peak |u| [V]": np.abs(res.u[0]).max()}
    if res.step is not None:
        row.update({"rise time [s]": res.step.rise_time[0], "settling time [s]": res.step.settling_time[0],
                    "overshoot [%]": res.step.overshoot[0],
                    "steady-state error [cm]": res.step.steady_state_error[0]})
    return row

rows = {}
for r in REFERENCES:
    rows[f"{r}: simulation"] = metrics(sim[r])
    rows[f"{r}: experiment"] = metrics(exp[r])
    fit, nrmse = agreement(exp[r].y[0], sim[r].y[0])
    rows[f"{r}: experiment"].update({"agreement [%]": fit, "NRMSE [-]": nrmse})
side = pd.DataFrame(rows).T

# %%
# NBVAL_CHECK_OUTPUT
side.round(3)

# %%
assert (side.loc[[f"{r}: experiment" for r in REFERENCES], "agreement [%]"] > 80).all(), (
    "simulation and emulator disagree by more than 20 %: see the effects below")

# %% [markdown]
# ISE, rise time, overshoot and the peak command agree closely. The settling time is the fragile
# figure: the 2 % band of a 1 cm step is ±0.02 cm, and the measured position carries sensor noise and
# quantisation of the same order as the slow integral tail, so it re-enters the band later or earlier
# than the noise-free simulation. The next section shows that the noise, not the hydraulics, is the
# main difference.

# %% [markdown]
# ## Which nonlinearity makes the difference?
# The same experiment with one effect switched off at a time; the effect whose removal brings the
# experiment closest to the simulation is the main cause of the gap.

# %%
effect_rows = []
for r in REFERENCES:
    study = eha.effects_study(np.atleast_2d(tuned[r].gains), reference=r, duration=DURATION, seed=SEED,
                              **REFERENCES[r])
    for name, res in study.items():
        effect_rows.append({"reference": r, "experiment": name, "ISE [cm² s]": res.ise[0],
                            "agreement [%]": agreement(res.y[0], sim[r].y[0])[0]})
effects = pd.DataFrame(effect_rows)

# %%
# NBVAL_CHECK_OUTPUT
effects.round(3)

# %%
for r in REFERENCES:
    e = effects[effects.reference == r].set_index("experiment")["agreement [%]"]
    print(f"{r}: all effects {e['all']:.2f} %; biggest gain from switching off "
          f"'{e.drop('all').idxmax()[3:]}' ({e.drop('all').max():.2f} %)")

# %% [markdown]
# ## A load disturbance
# A constant load force applied mid-run; the integral action has to push it out.

# %%
times = exp["step"].t                            # the sample times of the runs [s]
k = int(np.argmax(times >= DISTURBANCE_AT))      # first sample with the load on
d = np.where(times >= DISTURBANCE_AT, DISTURBANCE_N, 0.0)
dist = eha.run_closed_loop(np.atleast_2d(tuned["step"].gains), reference="step", duration=DURATION, seed=SEED,
                           disturbance=d, **REFERENCES["step"])
eha.plot_overlay(dist.t, {"no load": exp["step"].y[0], f"{DISTURBANCE_N:.0f} N from {DISTURBANCE_AT} s": dist.y[0]},
                 r=dist.r, u={"no load": exp["step"].u[0], f"{DISTURBANCE_N:.0f} N from {DISTURBANCE_AT} s": dist.u[0]});

# %%
# NBVAL_CHECK_OUTPUT
print(f"largest deviation after the load step: {np.abs(dist.e[0, k:]).max():.3f} cm; "
      f"error at {DURATION:.0f} s: {dist.e[0, -1]:+.3f} cm")

# %% [markdown]
# ## Tuning on "experiments" directly
# The same Steps 1–7, with every plant evaluation an emulator run (all gain sets of a round in one batch).

# %%
def rig_ise(reference):
    return lambda gains: experiment(gains, reference).ise

tuned_rig = {r: eha.tune(space=paper.D, large_space=paper.D_LARGE, reference=r, evaluate=rig_ise(r))
             for r in REFERENCES}

# %%
# NBVAL_CHECK_OUTPUT
cmp_rows = []
for r in REFERENCES:
    for source, t in [("model-based (ARX331)", tuned[r]), ("experiment-based (emulator)", tuned_rig[r])]:
        cmp_rows.append({"reference": r, "tuned on": source, "Kp": t.gains[0], "Ki": t.gains[1], "Kd": t.gains[2],
                         "rig ISE [cm² s]": experiment(t.gains, r).ise[0], "rig evaluations": tuned_rig[r].n_evaluations
                         if t is tuned_rig[r] else 0})
pd.DataFrame(cmp_rows).round(4)

# %% [markdown]
# ## Gain sliders
# `show` is a plain function: the sliders call it, and so does the next cell, so a headless run
# executes exactly what a drag does. The button sets the tuned gains of the selected reference.

# %%
def show(Kp, Ki, Kd, reference="step", plant="ARX model"):
    gains = np.array([[Kp, Ki, Kd]])
    res = simulate(gains, reference) if plant == "ARX model" else experiment(gains, reference)
    eha.plot_overlay(res.t, {plant: res.y[0]}, r=res.r, u={plant: res.u[0]})
    plt.show()
    print(f"{plant}, {reference}: ISE {res.ise[0]:.4f} cm² s" + (
        "" if res.step is None else f", rise {res.step.rise_time[0]:.2f} s, settling {res.step.settling_time[0]:.2f} s, "
        f"overshoot {res.step.overshoot[0]:.1f} %"))
    return res

_ = show(*tuned["step"].gains, reference="step", plant="emulator")

# %%
eha.gain_sliders(show, kp=(0.1, 4.0, 0.001), ki=(0.0, 0.2, 0.001), kd=(0.0, 0.05, 0.0001),
                 tuned={r: tuple(t.gains) for r, t in tuned.items()})
