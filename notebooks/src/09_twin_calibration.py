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
# # 09 · The twin: the emulator calibrated on the record, and the paper's rig read back
#
# Notebooks 05–08 run their experiments on the twin of the record: the emulator that stands for
# the rig the record comes from. For the shipped record it is the shipped emulator (which made the
# record); for a user's record it is the emulator calibrated on it (`CALIBRATION`). This notebook
# shows that calibration and its identifiability report: which parameters the record determines
# and why the others not. First the same method is turned on the paper's own model, eq. (18): which
# rig would it be? On a record without `CALIBRATION` the notebook ends after that.

# %%
import warnings

import ehatools as eha
from ehatools.notebook import notebook_setup, use_workbook_style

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
CALIBRATION = None       # calibrate the emulator on the record: {"free": [...], "bounds": {...}, "estimation": ..., "validation": ...}

# %% [markdown]
# ## The record, its model and its twin
# `notebook_setup` reads the record, identifies it as notebook 01 does (`eha.identify`) and
# makes its twin (`eha.twin_of`): with `CALIBRATION` set, the calibration below runs here.

# %%
setup = notebook_setup(RECORD, COLUMNS, TS, POSITION_UNIT, ORDERS, ESTIMATION, VALIDATION, OFFSET,
                           CONTROLLER, CALIBRATION,   # the twin: the shipped emulator, or calibrated on the record
                           read=READ, scale=SCALE, time_tolerance=TIME_TOLERANCE, resample=RESAMPLE)
data, (pos_unit, cmd_unit) = setup.data, setup.units   # the record and the units of every label below
arx_name = "ARX" + "".join(map(str, ORDERS))          # the identified model's name in the labels
print(setup.capabilities())

# %% [markdown]
# ## The paper's rig, read back
# Eq. (18) has, beside its integrator, a complex pole pair near 2.2 Hz; our emulator's hydraulic mode
# lies far above the Nyquist frequency. What rig would eq. (18) be? Its velocity gain is
# $B(1)/A_r(1)/T_s$ with $A(q) = (1 - q^{-1})A_r(q)$, and gain × $u_{max}$ × $A_p$ is the flow at full
# command. The hydraulic natural frequency (Merritt 1967, *Hydraulic Control Systems*)
#
# $$\omega_h = \sqrt{\frac{4\beta_e A_p^2}{V_t\, m}}$$
#
# tells which mass $m$, or which effective bulk modulus $\beta_e$, would put the mode on the pair
# ($A_p$ = 2.764e-3 m², $V_t$ = 2.06e-3 m³ for the 63/30 mm cylinder with its hoses). Then the
# emulator is calibrated (`eha.calibrate`, output error) to a record simulated from eq. (18) in the
# shipped experiment's P loop: once with the pair pinned by $\beta_e$ (only the flow fitted), once
# free from the shipped emulator (flow and valve time constant), and each calibrated emulator's own
# ARX331 is identified as in notebook 01. Valve figures: Bosch Rexroth data sheet RE 29105 (4WREE6,
# rated flow 4–32 L/min at Δp = 10 bar, at most 80 L/min); positions of eq. (18) are taken as cm.

# %%
# NBVAL_CHECK_OUTPUT
rb = eha.paperrig.read_back_paper_rig()
print(f"eq. (18): velocity gain {rb.integrating_gain:.2f} cm/(s V), pair {rb.pair_frequency:.2f} Hz, "
      f"damping {rb.pair_damping:.2f}")
print(f"flow at full command {rb.flow_full_command * 60000:.0f} L/min, i.e. "
      f"{rb.flow_at_datasheet_dp * 60000:.0f} L/min at 10 bar (RE 29105: 4-32 L/min, at most 80 L/min)")
print(f"a 2.2 Hz hydraulic mode needs m = {rb.mass_for_pair / 1000:.0f} t at beta_e = "
      f"{rb.calibration.params.bulk_modulus / 1e9:.1f} GPa (then {rb.pressure_for_mass_pair / 1e5:.0f} bar of load "
      f"pressure on eq. (18)'s record, supply {rb.calibration.params.supply_pressure / 1e5:.0f} bar), or beta_e = {rb.bulk_modulus_for_pair / 1e6:.2f} MPa at "
      f"m = {rb.calibration.params.mass:.0f} kg")

# %%
print(rb.to_frame().round(2).to_string())
print(rb.summary())
run_rb = rb.calibration.simulate(rb.record)
eha.plot_overlay(rb.record.t, {"eq. (18)": rb.record.y, "emulator, free": run_rb.y,
                               "emulator, pair pinned": rb.pinned.simulate(rb.record).y},
                 r=rb.record.extra["r"], position_unit="cm");

# %% [markdown]
# The pair does not read back as a physical hydraulic mode. Pinned on the emulator by its bulk
# modulus, the pair reappears in the emulator's own ARX331, but the fit to eq. (18) is poor: eq. (18)
# has complex zeros just below its poles, a notch and a phase lead that a valve, a mass and an oil
# column do not make. The free calibration goes to the fastest valve its bounds allow and fits
# better, with a real-pole ARX331. The bulk modulus the pair would take is that of air at
# atmospheric pressure (0.10–0.14 MPa, isothermal to adiabatic), not of oil at 70 bar (0.5–1 GPa,
# Jelali & Kroll 2003), and the mass is tens of tonnes, which the 70 bar supply could not accelerate.
# What reads back is the velocity gain: a flow above the largest 4WREE6 (32 L/min at 10 bar) and
# above its 80 L/min maximum, if eq. (18)'s positions are cm; in mm it would be a tenth of that.

# %% [markdown]
# ## The emulator calibrated on the record
# With `CALIBRATION` set, the emulator's free parameters are fitted to the record by simulation
# (`eha.calibrate` through `eha.twin_of`, output error, at the record's Ts), in the recorded
# loop for a closed-loop record (`CONTROLLER`) or driven by the recorded command for an open-loop
# one: the parameters $\theta$ minimise
#
# $$V(\theta)=\tfrac12\sum_{k\in\text{est}}\big(y_k-\hat y_k(\theta)\big)^2,\qquad
# \operatorname{cov}\hat\theta = s^2 (J^\top J)^{-1},\quad s^2=\frac{2V}{N-p},$$
#
# with $\hat y_k(\theta)$ the simulated (not predicted) position and $J$ its Jacobian. The figure
# shows the record, the calibrated emulator and the ARX model on the validation range; the report
# says which parameters the record determines and why the others not.

# %%
eha.report_calibration(setup.calibration)   # estimates, intervals, flags (None without CALIBRATION): summary.json
setup.end_unless(setup.calibrated, "CALIBRATION = None: there is no calibration on this record to show "
                 "(set CALIBRATION to calibrate the emulator on it)")

# %%
cal = setup.calibration
c_est, c_val = cal.estimation, cal.validation or VALIDATION
print(cal.summary())
print(f"calibrated emulator: {setup.loop} validation fit {cal.validation_fit:.2f} %")

# %% [markdown]
# On the same estimation and validation ranges, the ARX model: in the recorded loop for a
# closed-loop record (`eha.compare_closed_loop`, the recorded controller beside the model), driven by
# the recorded command for an open-loop one (`eha.compare`).

# %%
idn_c = eha.identify(data, ORDERS, c_est, c_val, offset=OFFSET)
val_c = eha.sample_range(data, c_val, "validation")
run_c = cal.simulate(data[:c_val[1]], x0=cal.x0[0] if cal.estimation[0] == 1 else None)
with warnings.catch_warnings():
    warnings.simplefilter("ignore", eha.ControllerMismatchWarning)
    arx_c = (eha.compare_closed_loop(idn_c, val_c, CONTROLLER, reference=setup.reference)
             if setup.recorded_controller else eha.compare(idn_c.model, val_c))
print(f"ARX model on the same split: {setup.loop} validation fit {arx_c.fit:.2f} %")
eha.plot_overlay(val_c.t, {"record": val_c.y, "calibrated emulator": run_c.y[c_val[0] - 1:],
                           f"{arx_name} ({setup.loop})": arx_c.yhat},
                 r=val_c.extra.get(setup.reference), position_unit=pos_unit, command_unit=cmd_unit,
                 u={"record": val_c.u, "calibrated emulator": run_c.u[c_val[0] - 1:]})
print(cal.to_frame()[["parameter", "unit", "estimate", "ci95_low", "ci95_high", "identifiable"]].to_string())
