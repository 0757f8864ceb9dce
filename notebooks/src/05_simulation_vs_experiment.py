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
# # 05 · Simulation vs "experiment" on the nonlinear emulator
#
# The paper's last step puts the tuned PID in the forward path of the real rig and finds the
# response "almost similar" to the simulation (Figs. 11–13). Our experiments run on the twin of the
# record, the nonlinear emulator of eqs. (1)–(9): the shipped one, or the one calibrated on a
# user's record (`CALIBRATION`, notebook 09). We measure how far the linear ARX design carries, find
# which nonlinearity causes the difference, apply a load disturbance, tune on "experiments" and end
# with gain sliders; on a closed-loop record (`CONTROLLER`), the model's loop is compared with the
# recording. Without a twin the notebook ends after the tuning on the model.

# %% tags=["sliders"]
from functools import cache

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
DURATION = 10.0                                  # [s]
REFERENCES = {"step": dict(amplitude=1.0), "sine": dict(amplitude=1.0, frequency=0.1)}  # [position unit], [Hz]
U_LIMITS = (-10.0, 10.0)                         # command range [command unit]; the paper valve: +-10 V
SEED = 0                                         # sensor-noise seed of every "experiment"
DISTURBANCE_N = 3000.0                           # load step for the disturbance run [N]
DISTURBANCE_AT = 5.0                             # ... applied at [s]

# %% [markdown]
# ## The model and the tuned gains, recomputed
# `notebook_setup` reads the record, identifies it by the same call as notebook 01
# (`eha.identify`) and makes its twin (`eha.twin_of`), as notebooks 06–09 do; tuning as in
# notebook 04 (Steps 1–7 on the identified model).

# %% tags=["sliders"]
setup = notebook_setup(RECORD, COLUMNS, TS, POSITION_UNIT, ORDERS, ESTIMATION, VALIDATION, OFFSET,
                           CONTROLLER, CALIBRATION,   # the twin: the shipped emulator, or calibrated on the record
                           read=READ, scale=SCALE, time_tolerance=TIME_TOLERANCE, resample=RESAMPLE)
data, idn, model, (pos_unit, cmd_unit) = setup.data, setup.idn, setup.model, setup.units
arx_name = "ARX" + "".join(map(str, ORDERS))  # the identified model's name in the labels
print(setup.capabilities())
setup.check_u_limits(U_LIMITS)                # a WARNING where U_LIMITS is +-10 V but the command is not in V
record_plan = setup.design(U_LIMITS, REFERENCES, None, CONTROLLER)   # Table 1 on the shipped record, else proposed
references = record_plan.references                  # REFERENCES, or sized from the record's range on a user's record

@cache
def tuned_on_model(reference):
    """Steps 1-7 on the model for one reference, the set-point weights b, c kept; run once (the sliders ask too)."""
    return eha.tune(model, record_plan.space, record_plan.large_space, reference=reference, duration=DURATION,
                    **record_plan.sim_kw(reference), **setup.weights)

# %%
# NBVAL_CHECK_OUTPUT
tuned = {r: tuned_on_model(r) for r in references}
for r, t in tuned.items():
    print(f"{r}: Kp = {t.gains[0]:.4f} {cmd_unit}/{pos_unit}, Ki = {t.gains[1]:.4f} {cmd_unit}/({pos_unit} s), Kd = {t.gains[2]:.4f} {cmd_unit} s/{pos_unit} "
          f"(model ISE {t.cost:.4f} {pos_unit}² s)")
    eha.report_design(f"steps17_{r}", t.gains, model, DURATION, **record_plan.sim_kw("step"), **setup.weights)   # summary.json

# %% [markdown]
# ## The emulator
# The paper's eqs. (1)–(9) for a valve-controlled cylinder (`eha.emulator`), with the spool
# $x_v\in[-1,1]$, the load pressure $P_L$, friction $F_f(v)=b\,v+F_c\tanh(v/v_s)$, a constant load
# force $F_L$ and a disturbance $d_u$:
#
# $$\dot x_p = v_p,\qquad m\,\dot v_p = A_p P_L - F_f(v_p) - F_L - d_u,$$
#
# $$\frac{V_t}{4\beta_e}\,\dot P_L = K\,x_v\,\sqrt{P_s-\operatorname{sgn}(x_v)\,P_L} - C_T P_L - A_p v_p,\qquad
# \tau_v\,\dot x_v = \frac{g_c u - u_0}{u_{max}} - x_v,$$
#
# with the command gain $g_c$ and the valve null offset $u_0$ (1 and 0 on the shipped emulator, which
# made the shipped data at Ts = 0.05 s; a calibrated twin runs at the record's Ts). The rest of this
# notebook compares the model's loop with the twin; without a twin it ends here.

# %%
setup.end_unless(setup.has_twin, f"{setup.no_twin}: the rest of this notebook runs on the twin")

# %% [markdown]
# ## Simulation and "experiment" at the tuned gains (Figs. 12–13)
# The simulation is the linear ARX loop with the command limits `U_LIMITS` and anti-windup; the experiment
# is the twin with the same limits, from rest at mid-stroke, the reference a deviation from there.

# %% tags=["sliders"]
def on_model(gains, reference):
    return eha.simulate_batch(model, np.atleast_2d(gains), reference=reference, duration=DURATION,
                              u_limits=U_LIMITS, **references[reference], **setup.weights)

def on_twin(gains, reference, **kw):
    return eha.run_closed_loop(np.atleast_2d(gains), reference=reference, duration=DURATION, seed=SEED,
                               u_limits=U_LIMITS, **setup.twin.run_kw(), **references[reference], **setup.weights, **kw)

# %%
print(f"the 'experiments' below run on the {setup.twin.label}, Ts = {setup.twin.Ts:g} s")
sim = {r: on_model(t.gains, r) for r, t in tuned.items()}
exp = {r: on_twin(t.gains, r) for r, t in tuned.items()}
for r in exp:
    eha.plot_overlay(sim[r].t, {f"simulation ({arx_name})": sim[r].y[0], "experiment (emulator)": exp[r].y[0]},
                     r=sim[r].r, u={f"simulation ({arx_name})": sim[r].u[0], "experiment (emulator)": exp[r].u[0]},
                     position_unit=pos_unit, u_limits=U_LIMITS, command_unit=cmd_unit)
    plt.gcf().suptitle(f"{r} reference, gains {np.round(tuned[r].gains, 4)}")

# %% [markdown]
# Every run is also a table (`to_frame()`: a row per sample, units in the column names); the step experiment every 2 s:

# %%
exp["step"].to_frame().iloc[::max(1, round(2.0 / exp["step"].Ts))].round(4)

# %% [markdown]
# ## Side by side, and "almost similar" as a number
# Agreement $= 100\,(1 - \lVert y_{exp} - y_{sim}\rVert / \lVert y_{sim} - \bar y_{sim}\rVert)$ %,
# the fit measure of `compare`; NRMSE is the same ratio without the 100·(1 − ·).

# %%
runs = {f"{r}: {k}": res for r in sim for k, res in (("simulation", sim[r]), ("experiment", exp[r]))}
side = pd.concat([res.criteria().to_frame(labels=True, with_gains=False, command_unit=cmd_unit) for res in runs.values()],
                 keys=list(runs)).droplevel(1)
for r in exp:
    side.loc[f"{r}: experiment", ["agreement [%]", "NRMSE [-]"]] = (eha.fit_percent(sim[r].y[0], exp[r].y[0]),
                                                                     eha.nrmse(sim[r].y[0], exp[r].y[0]))

# %%
side.round(3)

# %%
# NBVAL_CHECK_OUTPUT
# compared between machines to 0.01 (ISE) and 0.1 (agreement): with sensor noise and the 16-bit ADC a
# sub-um integrator difference can flip one ADC code and move the third decimal
side[[f"ISE [{pos_unit}² s]", "agreement [%]"]].round({f"ISE [{pos_unit}² s]": 2, "agreement [%]": 1})

# %% [markdown]
# On the shipped emulator, ISE, rise time, overshoot and the peak command agree closely (the table
# above is this run's). The settling time is the fragile figure: the 2 % band of a 1 cm step is
# ±0.02 cm, and the measured position carries sensor noise and quantisation of the same order as the
# slow integral tail, so it re-enters the band later or earlier than the noise-free simulation. The
# next section shows that the noise, not the hydraulics, is the main difference.

# %% [markdown]
# ## Which nonlinearity makes the difference?
# The same experiment with one effect switched off at a time; the effect whose removal brings the
# experiment closest to the simulation is the main cause of the gap.

# %%
study = {r: eha.effects_study(np.atleast_2d(tuned[r].gains), reference=r, duration=DURATION, seed=SEED,
                              u_limits=U_LIMITS, **setup.twin.run_kw(), **references[r]) for r in exp}
frames = {(r, name): res.criteria().to_frame(which=("ise", "iae", "peak_u"), labels=True, with_gains=False,
                                             command_unit=cmd_unit) for r in exp for name, res in study[r].items()}
effects = pd.concat(frames.values(), keys=list(frames), names=["reference", "experiment", None]).droplevel(-1)
effects["agreement [%]"] = [eha.fit_percent(sim[r].y[0], study[r][name].y[0]) for r, name in effects.index]

# %%
effects.round(3)

# %%
# NBVAL_CHECK_OUTPUT
# compared between machines to 0.01 (ISE): a flipped ADC code moves the agreement's later decimals
effects.reset_index()[["reference", "experiment", f"ISE [{pos_unit}² s]"]].round(2)

# %%
for r in exp:
    e = effects.loc[r, "agreement [%]"]
    print(f"{r}: all effects {e['all']:.2f} %; biggest gain from switching off "
          f"'{e.drop('all').idxmax()[3:]}' ({e.drop('all').max():.2f} %)")

# %% [markdown]
# ## A load disturbance
# A constant load force applied mid-run; the integral action has to push it out.

# %%
times = exp["step"].t                            # the sample times of the runs [s]
k = int(np.argmax(times >= DISTURBANCE_AT))      # first sample with the load on, used for d and below
d = np.zeros(times.size)
d[k:] = DISTURBANCE_N
dist = on_twin(tuned["step"].gains, "step", disturbance=d)
label = f"{DISTURBANCE_N:.0f} N from {times[k]:g} s"
eha.plot_overlay(dist.t, {"no load": exp["step"].y[0], label: dist.y[0]}, r=dist.r,
                 u={"no load": exp["step"].u[0], label: dist.u[0]}, position_unit=pos_unit, u_limits=U_LIMITS,
                 command_unit=cmd_unit);

# %%
# NBVAL_CHECK_OUTPUT
print(f"largest deviation after the load step: {np.abs(dist.e[0, k:]).max():.3f} {pos_unit}; "
      f"error at {DURATION:g} s: {dist.step.steady_state_error[0]:+.3f} {pos_unit}")

# %% [markdown]
# ## Tuning on "experiments" directly
# The same Steps 1–7, with every plant evaluation an emulator run (all gain sets of a round in one batch):
# `eha.tune` takes an `eha.Evaluator` whose cost is the experiment's ISE.

# %%
twin_ise = {r: eha.Evaluator(lambda gains, r=r: {"cost": on_twin(gains, r).ise}, cost=f"{r}_ise",
                             units={"cost": f"{pos_unit}² s"}) for r in exp}
tuned_on_twin = {r: eha.tune(space=record_plan.space, large_space=record_plan.large_space, reference=r, evaluate=twin_ise[r])
                 for r in exp}
# Steps 1-7 on noisy experiments follow an optimiser path (a flipped ADC code can move a pick to the
# neighbouring grid point of a flat optimum): this table and the number of twin runs are not compared
# between machines, the checks below hold them to a tolerance
sources = {f"model-based ({arx_name})": tuned, "experiment-based (emulator)": tuned_on_twin}
on_twin_runs = {r: on_twin(np.vstack([t[r].gains for t in sources.values()]), r) for r in tuned_on_twin}
by_source = pd.concat([run.criteria().to_frame(which=("ise",), labels=True, command_unit=cmd_unit).set_index(
    pd.Index(list(sources), name="tuned on")) for run in on_twin_runs.values()], keys=list(on_twin_runs),
    names=["reference"])
print("twin evaluations of the experiment-based tuning:", {r: ev.n_evaluations for r, ev in twin_ise.items()})
by_source.round(4)

# %% [markdown] tags=["sliders"]
# ## Gain sliders
# `gain_panel` runs `on_model` and `on_twin` for the gains on the sliders, draws the response and
# prints each run's criteria. The sliders drive `panel.show`; the cell after the panel calls it, so a
# headless run executes what a drag does. The button sets the tuned gains of the selected reference.

# %% tags=["sliders"]
panel = gain_panel({"ARX model": on_model, "emulator": on_twin},
                       kp=(0.1, 4.0, 0.001), ki=(0.0, 0.2, 0.001), kd=(0.0, 0.05, 0.0001), references=tuple(references),
                       tuned=lambda r: tuple(tuned_on_model(r).gains), u_limits=U_LIMITS, position_unit=pos_unit,
                       command_unit=cmd_unit)
panel

# %%
_ = panel.show(*tuned["step"].gains, reference="step", plant="emulator")

# %% [markdown]
# ## Checks
# The claims of the text, on this run: asserted on the shipped record, printed as warnings on another.

# %%
agree = side.loc[[f"{r}: experiment" for r in references], "agreement [%]"]
finding((agree > 80).all(), f"simulation and {setup.twin.label} agree by only {agree.min():.1f} % (80 % expected): "
            "see the effects table for the nonlinearity that makes the difference", strict=setup.shipped)
ise_on_twin = by_source[f"ISE [{pos_unit}² s]"].unstack("tuned on")
worst_ratio = (ise_on_twin["experiment-based (emulator)"] / ise_on_twin[f"model-based ({arx_name})"]).max()
finding(worst_ratio <= 1.05, f"Steps 1-7 on the experiments end {100 * (worst_ratio - 1):.1f} % above the model-based "
            "gains on the twin (5 % allowed)", strict=setup.shipped)
print("checks done")

# %% [markdown]
# ## The model in the recorded loop (Fig. 13 on the rig's own data)
# On a record taken under a controller (`CONTROLLER`) the comparison can be made on the measurement
# itself: the model in the loop with that controller, driven by the recorded reference over the
# validation range, against the measured position (notebook 02 checks the controller against the
# recorded command); then the tuned gains on the same reference. An open-loop record ends here.

# %%
setup.end_unless(setup.recorded_controller, "CONTROLLER = None: not a closed-loop record; the comparison with a "
                 "recording is skipped")

# %%
rec = eha.sample_range(data, VALIDATION, "VALIDATION")
cl = eha.compare_closed_loop(idn, rec, CONTROLLER, reference=setup.reference)
eha.plot_overlay(cl.t, {"measured": cl.y, "model, recorded controller": cl.yhat}, r=cl.r,
                 u={"measured": cl.u, "model, recorded controller": cl.uhat}, position_unit=pos_unit, u_limits=None,
                 command_unit=cmd_unit)
print(f"model in the recorded loop: fit {cl.fit:.2f} % to the measured position")

# %% [markdown]
# The tuned gains on the recorded reference: the model's loop from rest, with `U_LIMITS`, the
# reference a deviation from the operating point the record starts at (the set point's first value,
# or the measured position if the set point moved before the first sample); the recorded PID
# (`setup.recorded_gains`) beside them. For a plant unlike the paper's rig, notebook 03's
# `propose_space` gives a space around its own SIMC tuning.

# %%
dev = eha.reference_deviation(cl.r, cl.y)      # from the operating point the record starts at
print(f"simulated as the deviation from {dev.source}, {dev.origin:.4g} {pos_unit}")
gains = setup.recorded_gains | {f"tuned ({r})": t.gains for r, t in tuned.items()}
pred = {k: eha.simulate_batch(model, np.atleast_2d(g), reference=dev.r, duration=rec.N * rec.Ts, u_limits=U_LIMITS,
                              **setup.weights)
        for k, g in gains.items()}
eha.plot_overlay(pred[next(iter(pred))].t, {k: p.y[0] for k, p in pred.items()}, r=dev.r,
                 u={k: p.u[0] for k, p in pred.items()}, position_unit=pos_unit, u_limits=U_LIMITS,
                 command_unit=cmd_unit)
print(pd.DataFrame({k: {"Kp": g[0], "Ki": g[1], "Kd": g[2], f"ISE [{pos_unit}² s]": pred[k].ise[0],
                        f"peak |u| [{cmd_unit}]": pred[k].peak_u[0]} for k, g in gains.items()}).T.round(4))
