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
# # 02 · Model validation and the pole-zero map
#
# Is ARX331 good enough to design a controller on? We simulate it on the validation half
# (fit %, Fig. 6), look at its residuals against their 99 % bands (Fig. 5), and place its poles
# and zeros against the unit circle beside the paper's eq. (18) (Fig. 7). A record taken under a
# controller (`CONTROLLER`) is also validated in that closed loop, and the notebook says which
# validation fits the data at hand. Every statement about stability, the integrator and minimum
# phase below is computed, not typed in.

# %%

import numpy as np
import pandas as pd
import ehatools as eha
from ehatools.notebook import finding, is_shipped, use_workbook_style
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
CONTROLLER = None        # a closed-loop record's controller: {"Kp": ..., "Ki": ..., "Kd": ...} or
                         # {"num": [...], "den": [...]} (C(z)); None: an open-loop record
INITIAL = "estimate"     # compare's initial condition: "estimate" (MATLAB's default) or "zero"
MAX_LAG = 25

# %%
data = eha.load_record(RECORD, COLUMNS, Ts=TS, position_unit=POSITION_UNIT, read=READ, scale=SCALE,
                       time_tolerance=TIME_TOLERANCE, resample=RESAMPLE)
idn = eha.identify(data, ORDERS, ESTIMATION, VALIDATION, offset=OFFSET)
model, est, val = idn.model, idn.estimation, idn.validation
pos_unit, cmd_unit = eha.unit_labels(data)
ident_name = "ehatools ARX" + "".join(map(str, ORDERS))
print(model)

# %% [markdown]
# ## Simulated vs measured on the validation half (Fig. 6)
# MATLAB's `compare` fit, with $\hat y$ a pure simulation of the model from the input alone:
#
# $$\mathrm{fit} = 100\,\Big(1 - \frac{\lVert y-\hat y\rVert_2}{\lVert y-\bar y\rVert_2}\Big)\ \%.$$
#
# An integrating model is sensitive to the initial condition, so both choices are shown.
#
#
# With zero initial conditions the simulated piston starts at 0 while the measured one sits at
# ~15 cm in the shipped data; an integrator never forgets that offset, hence the large negative fit.

# %%
cmp = eha.compare(model, val, initial=INITIAL)
cmp_zero = eha.compare(model, val, initial="zero")
eha.plot_compare(cmp);

# %%
# NBVAL_CHECK_OUTPUT
print(f"fit, initial condition estimated: {cmp.fit:6.2f} %")
print(f"fit, zero initial condition:      {cmp_zero.fit:6.2f} %")
print(f"paper (Fig. 6):                   {paper.FIT_PERCENT:6.2f} %")
eha.report("fit_validation", cmp.fit, "%")
eha.report("fit_validation_zero_ic", cmp_zero.fit, "%")

# %% [markdown]
# ## Closed-loop validation (a record taken under a controller)
# An integrating plant drifts in an open-loop simulation, and a record taken in closed loop is
# shaped by its controller. With `CONTROLLER` set, the model is simulated in that loop,
# $y = y_0 + G(q)\,(u - u_0)$, $u = C(q)\,(r - y)$, driven by the recorded reference, and compared
# with the measured position by the same fit. Before it is used, the controller is checked
# against the record: $C(r - y)$ from the measured $r$ and $y$ must reproduce the recorded command.
# A rig whose PID weights the set point (`CONTROLLER` with `"b"` and `"c"`, as MATLAB's `pid2` and
# Siemens PID_Compact; $c = 0$ puts the derivative on the measurement) runs
# $u = K_p (b\,r - y) + K_i \frac{T_s}{q - 1}(r - y) + D(q)(c\,r - y) = C_r(q)\,r - C(q)\,y$; the loop and the check
# then use that law.

# %%
fits = {"open loop": cmp.fit}                 # the validations of this record [%]
if CONTROLLER is None:
    cl = law = None
    print("CONTROLLER = None: an open-loop record, validated in open loop only")
    eha.report("fit_closed_loop", None, "%")
    eha.report("controller_command_fit", None, "%")
else:
    cl = eha.compare_closed_loop(idn, eha.sample_range(data, VALIDATION, "VALIDATION"), CONTROLLER,
                                 reference=(COLUMNS or {}).get("reference"), initial=INITIAL)
    eha.plot_overlay(cl.t, {"measured": cl.y, "model in the loop": cl.yhat}, r=cl.r,
                     u={"measured": cl.u, "model in the loop": cl.uhat}, position_unit=data.output_unit,
                     u_limits=None, command_unit=cmd_unit)
    print(f"closed-loop fit: {cl.fit:6.2f} %   (open loop: {cmp.fit:6.2f} %)")
    print(f"controller check: {'C(r - y)' if cl.reference_controller is None else 'Cr r - C y (set-point weights b, c)'} "
          f"fits the recorded command by {cl.command_fit:.1f} % "
          f"(RMS mismatch {cl.command_rms:.4g} {cmd_unit}; consistent: {cl.controller_consistent})")
    law = eha.p_law_fit(cl.r, cl.y, cl.u)      # what a P law would have to be to give the recorded command
    print(f"the recorded command as a P law: u = {law.kp:.4g} (r - y) {law.offset:+.4g} {cmd_unit}"
          + (f" (fitted where it stays within the command's range {law.rails[0]:.4g} to {law.rails[1]:.4g} {cmd_unit}: "
             f"{law.n_excluded} of {law.n_used + law.n_excluded} samples excluded as saturated)" if law.n_excluded else ""))
    eha.report("fit_closed_loop", cl.fit, "%")
    eha.report("controller_command_fit", cl.command_fit, "%")
    fits["closed loop"] = cl.fit

# %%
which = max(fits, key=fits.get)
print(f"the validation that fits this record: {which} ({fits[which]:.2f} %)")

# %% [markdown]
# **Why the means stay in.** The same estimation and validation with each half's means removed
# (what MATLAB's demos do). On the shipped record the input mean of each half is real motion of an
# integrating plant, and removing it makes the simulation drift; the two fits below say how it goes
# on this record.

# %%
# NBVAL_CHECK_OUTPUT
idn_raw = eha.identify(data, ORDERS, ESTIMATION, VALIDATION, offset="keep")
removed = eha.identify(data, ORDERS, ESTIMATION, VALIDATION, offset="remove")
fit_detrended = eha.compare(removed.model, removed.validation).fit
print(f"input means removed: estimation {idn_raw.estimation.u.mean():+.4f} {cmd_unit}, "
      f"validation {idn_raw.validation.u.mean():+.4f} {cmd_unit}")
print(f"fit with the means removed: {fit_detrended:6.2f} %   ({'kept' if OFFSET == 'keep' else OFFSET}: {cmp.fit:6.2f} %)")

# %% [markdown]
# ## Residual analysis (Fig. 5)
# One-step prediction errors $\varepsilon(t)$ on the validation half: their autocorrelation (lags
# 0–25) and their cross-correlation with the input (lags −25…25), with MATLAB's 99 % bands,
#
# $$\hat r_\varepsilon(\tau)=\frac{\sum_t \varepsilon(t)\varepsilon(t-\tau)}{\sum_t\varepsilon(t)^2},\qquad
# \hat r_{\varepsilon u}(\tau)=\frac{\sum_t \varepsilon(t)u(t-\tau)}{\sqrt{\sum_t\varepsilon^2\sum_t u^2}},\qquad
# |\hat r|\le\frac{2.58}{\sqrt N}\ \text{(white, independent)}.$$

# %%
res = eha.resid(model, val, max_lag=MAX_LAG)
eha.plot_resid(res);

# %%
# NBVAL_CHECK_OUTPUT
print(f"residuals: {res.residuals.size} one-step errors, rms {np.sqrt(np.mean(res.residuals**2)):.4f} {val.output_unit}")
print(f"autocorrelation, lags 1-{MAX_LAG}: {100 * res.auto_inside:3.0f} % inside the 99 % band ±{res.auto_band:.3f}")
print(f"cross-correlation, lags ±{MAX_LAG}: {100 * res.cross_inside:3.0f} % inside the 99 % band ±{res.cross_band:.3f}")
print("autocorrelation outside the band at lags", res.lags[1:][np.abs(res.auto[1:]) > res.auto_band].tolist())
print("cross-correlation outside the band at lags", res.cross_lags[np.abs(res.cross) > res.cross_band].tolist())

# %% [markdown]
# The paper reports its correlations as "mostly within the range of confidence interval"; on the
# shipped record ours are too (the check above says it for this record). The lags outside the bands (listed above) say the residuals are not quite white: the sensor
# noise and the 16-bit quantisation enter the equation error of an ARX model as coloured noise, which
# an ARX structure cannot model. That also biases the two fast poles (see the pole-zero map), while
# the integrator stays at z = 1.

# %% [markdown]
# On a closed-loop record the cross-correlation test does not apply as it stands: the feedback
# makes later inputs depend on the noise, so residuals and input correlate at those lags even for
# the true model (Ljung 1999, *System Identification*, ch. 16, residual analysis). The paper's claim
# is checked on the shipped data.

# %%
white = res.auto_inside > 0.5 and res.cross_inside > 0.5
print("residuals mostly within the 99 % bands:", "yes" if white else "no")

# %% [markdown]
# ## Poles and zeros against the unit circle (Fig. 7)

# %%
eha.plot_pzmap([model, paper.eq18_tf()], labels=[ident_name, "paper eq. (18)"]);

# %%
# NBVAL_CHECK_OUTPUT
facts, facts18 = eha.model_facts(model), eha.model_facts(paper.eq18_tf())
facts_table = pd.DataFrame({ident_name: facts.summary(), "paper eq. (18)": facts18.summary()})
facts_table

# %%
print(f"{ident_name}:", facts.describe())
print("paper eq. (18): ", facts18.describe())

# %% [markdown]
# ## Checks
# The claims of the text, on this run: asserted on the shipped record; on another record a finding
# that does not hold is printed as a warning with the number and what to try.

# %%
SHIPPED = is_shipped(RECORD)
assert facts18.integrator and facts18.marginally_stable and facts18.minimum_phase, (
    "eq. (18) as the paper describes it (Fig. 7): marginally stable, one pole on the unit circle, minimum phase")
finding(fits[which] > 90.0, f"validation fit {fits[which]:.1f} % is poor for a model to design on (90 % "
            "expected): check the orders, the split, OFFSET, CONTROLLER for a closed-loop record, and the data",
            strict=SHIPPED)
finding(white, f"the residuals are not mostly within the 99 % bands (autocorrelation {res.auto_inside:.0%}, "
            f"cross-correlation {res.cross_inside:.0%} inside): the model leaves dynamics unexplained; try other "
            "orders", strict=SHIPPED)
print("checks done")
