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
# # 01 · Identification of the EHA: ARX331 from multi-sine data
#
# We redo the paper's identification step: a linear discrete ARX model of the electro-hydraulic
# actuator, estimated by least squares from 2000 samples of multi-sine data at Ts = 0.05 s
# (samples 1–1001 estimate, 1001–2000 validate). The same code then runs on MATLAB's `dryer`
# data, where MATLAB's published result is the yardstick.

# %%
import numpy as np
import pandas as pd
import ehatools as eha
from ehatools.notebook import finding, is_shipped, use_workbook_style
from ehatools import paper

use_workbook_style()

# %% tags=["parameters"]
RECORD = "../data/eha_multisine.csv"   # your rig's record: CSV/TXT, MAT, HDF5, TDMS or MDF4 (docs/guide/formats.md)
COLUMNS = None          # column mapping: {"time": ..., "input": ..., "output": ..., "reference": ...} by
                        # name, or by 0-based index for a headerless file; None: time, u, y
TS = None               # sampling time [s], only for a file without a time column
POSITION_UNIT = None    # position unit where the file gives none (e.g. "mm"); None: the file's
READ = None             # a text export's reader options, e.g. {"skip": 7, "usecols": [...]}; None: plain CSV
SCALE = None            # per-channel scalings, e.g. {"output": {"scale": 30.0, "unit": "mm"}}; None: as recorded
TIME_TOLERANCE = 0.01   # largest deviation of a time stamp from the grid t0 + k*Ts [fraction of Ts]
RESAMPLE = None         # channels at different rates: None refuses them, "auto" resamples onto TS
ORDERS = (3, 3, 1)                        # na, nb, nk
ESTIMATION = (1, 1001)                    # 1-based inclusive sample range (the paper's split)
VALIDATION = (1001, 2000)
OFFSET = "keep"         # "keep" the signals, "remove" the means, or "estimate" an input offset u0
NA_RANGE, NB_RANGE, NK_RANGE = range(1, 5), range(1, 5), range(1, 3)   # order-selection grid
DRYER_PATH = "../data/dryer.dat"

# %% [markdown]
# ## The data (Fig. 4)
# The shipped file was made by the nonlinear rig emulator (`python -m ehatools.experiment`, see
# `data/README.md`); its header records Ts, units, seed and every emulator parameter.

# %%
data = eha.load_record(RECORD, COLUMNS, Ts=TS, position_unit=POSITION_UNIT, read=READ, scale=SCALE,
                       time_tolerance=TIME_TOLERANCE, resample=RESAMPLE)
eha.record.inner_loop_note(data, show=True)   # a record without a command: the model is the loop r -> y
print(data)

# %%
eha.plot_io(data);

# %% [markdown]
# ## Is the record clean?
# Before it is identified, `eha.check_record` looks for samples at the command's or the output's
# rails (saturation), spikes (outliers from a running median, scaled by the median absolute
# deviation as in Hampel's filter), runs of a stuck sensor while the command moves, and the
# quantisation step. One row per finding, samples 1-based and inclusive; `identify` warns when more
# than 5 % of the estimation range is saturated or spiky.

# %%
check = eha.check_record(data)
print(check.summary())
check.faults

# %% [markdown]
# ## ARX331 by least squares
#
# $$A(q)\,y(t) = B(q)\,u(t-n_k) + e(t),\qquad A(q)=1+a_1q^{-1}+\dots+a_{n_a}q^{-n_a},\quad
# B(q)=b_1+\dots+b_{n_b}q^{-n_b+1},$$
#
# $$\hat\theta=\arg\min_\theta \sum_{t}\big(y(t)-\varphi(t)^\top\theta\big)^2,\qquad
# \varphi(t) = [-y(t-1) \dots -y(t-n_a),\ u(t-n_k) \dots u(t-n_k-n_b+1)]^\top,$$
#
# rows $t = n_{max}+1 \dots N$ (MATLAB's `arx`).
#
# **Means and offsets** (`OFFSET`). MATLAB demos remove the means first (`"remove"`). For an
# integrating plant that is wrong on the *input*: a non-zero mean valve command over a record is
# real motion (the piston ends elsewhere), and subtracting it injects a fictitious ramp into every
# simulation. The emulator's valve null is 0 V, so for the shipped data we keep the signals as
# measured (`"keep"`); the output offset does not matter for a model with a pole at z = 1.
# A rig holding a load needs a steady command u0 to stand still; `"estimate"` fits it with the
# model, $A(q)\,y(t) = B(q)\,(u(t-n_k) - u_0) + e(t)$, reported in the input's unit.
# Notebook 02 shows the cost of removing the means. Every notebook identifies with the same call,
# `eha.identify`, so these choices cannot differ between notebooks.

# %%
idn = eha.identify(data, ORDERS, ESTIMATION, VALIDATION, offset=OFFSET)
model, est, val = idn.model, idn.estimation, idn.validation
print(model)
pos_unit, cmd_unit = eha.unit_labels(data)
print(f"offset: {OFFSET!r}; input level u0 = {idn.input_level:.4g} {cmd_unit}, "
      f"output level y0 = {idn.output_level:.4g} {pos_unit}")
eha.report("arx_orders", [model.na, model.nb, model.nk], "")
eha.report("arx_loss", model.loss, f"{pos_unit}²")
eha.report("arx_fpe", model.fpe, f"{pos_unit}²")

# %% [markdown]
# Our polynomials beside the paper's eq. (18). The paper's rig is real and ours is the emulator,
# so the numbers differ; the structure (one pole at z = 1, two damped poles) is what to compare.

# %%
# NBVAL_CHECK_OUTPUT
coef = pd.DataFrame({   # the paper's ARX331 beside ours, whatever our orders (blank: no such term)
    "ehatools A": pd.Series(np.round(model.A, 4)), "paper A (eq. 18)": pd.Series(paper.A),
    "ehatools B": pd.Series(np.round(model.B, 4)), "paper B (eq. 18)": pd.Series(paper.B),
})
coef.index = [f"q^-{k}" for k in range(len(coef))]
eha.blank_missing(coef)

# %% [markdown]
# ## Loss, FPE and AIC
# With $N$ all estimation samples and $d$ the number of parameters:
#
# $$V = \frac{1}{N}\sum_t \varepsilon(t)^2,\qquad \mathrm{FPE}_{\text{paper era}} = V\Big(1 + \frac{2d}{N}\Big),
# \qquad \mathrm{FPE}_{\text{MATLAB now}} = V\,\frac{1+d/N}{1-d/N},$$
#
# the loss over the regression rows.
# The paper prints only loss and FPE ("NaN" below: not published). Our loss is in the data's
# position unit squared, the paper's in its rig's unknown position unit, so only the FPE/loss relation can be compared.

# %%
# NBVAL_CHECK_OUTPUT
quality = pd.DataFrame({
    "ehatools": [model.loss, model.fpe, model.fpe_matlab, model.naic, model.aic, model.bic, model.n_params, model.N],
    "paper": [paper.LOSS, paper.FPE] + [np.nan] * 4 + [paper.N_PARAMS, paper.N_ESTIMATION],
}, index=["loss V", "FPE = V(1+2d/N) (paper-era)", "FPE = V(1+d/N)/(1-d/N) (MATLAB now)",
          "nAIC = ln V + 2d/N", "AIC = N ln V + 2d + N(ln 2pi + 1)", "BIC = N ln V + N(ln 2pi + 1) + d ln N",
          "d (parameters)", "N (estimation samples)"])
print(quality.to_string(float_format=lambda v: f"{v:.6g}"))

# %% [markdown]
# ## Order selection (arxstruc / selstruc)
# Every candidate is fitted on the estimation half and scored by its loss on the validation half,
# all with the same dropped rows; the pick uses MATLAB's `selstruc` AIC rule $V(1 + 2d/(N - n_{max}))$.

# %%
orders = eha.arxstruc(est, val, NA_RANGE, NB_RANGE, NK_RANGE)
bad = orders.table[orders.table["note"] != ""]      # scored inf, never picked; reasons in orders.table.note
if len(bad):
    print(f"{len(bad)} of {len(orders.table)} candidate orders not estimable: "
          + ", ".join(f"[{r.na} {r.nb} {r.nk}]" for r in bad.itertuples()) + f"; the first: {bad.note.iloc[0]}")
top = orders.table.drop(columns="note").sort_values("aic").head(8)   # validation loss, FPE and AIC [position unit²]
print(top.rename(columns={k: f"{k} [{pos_unit}²]" for k in ("loss", "fpe", "aic")}).to_string(
    index=False, formatters={f"{k} [{pos_unit}²]": eha.engineering for k in ("loss", "fpe", "aic")}))

# %%
# NBVAL_CHECK_OUTPUT
print("selstruc pick (AIC):", orders.best)
eha.report("selstruc_orders", list(orders.best), "")

# %% [markdown]
# ## The same code on MATLAB's dryer data
# MathWorks' `iddemo1` (MATLAB 7.11) estimates `arx(ze, [2 2 3])` on the first 300 samples of
# `dryer2` with the means removed. Its published result is printed beside ours.

# %%
raw = np.loadtxt(DRYER_PATH)
dryer = eha.IOData(u=raw[:, 0], y=raw[:, 1], Ts=0.08, input_unit="V", output_unit="V")
dryer_model = eha.arx(dryer[:300].detrend(), na=2, nb=2, nk=3)
print(dryer_model)

# %%
# NBVAL_CHECK_OUTPUT
matlab = {"A": [1, -1.274, 0.3935], "B": [0, 0, 0, 0.06662, 0.04448], "loss": 0.00166284, "FPE": 0.00170718}
print("            ehatools                          MATLAB iddemo1 (published)")
print(f"A      {np.array2string(dryer_model.A, precision=4):32s}  {matlab['A']}")
print(f"B      {np.array2string(dryer_model.B, precision=5):32s}  {matlab['B']}")
print(f"loss   {dryer_model.loss:<32.6g}  {matlab['loss']}")
print(f"FPE    {dryer_model.fpe:<32.6g}  {matlab['FPE']}")

# %% [markdown]
# ## Checks
# The claims of the text, on this run: asserted on the shipped record; on another record a finding
# that does not hold is printed as a warning with the number and what to try.

# %%
# the paper's published loss and FPE follow the paper-era definition
assert np.isclose(paper.FPE, paper.LOSS * (1 + 2 * paper.N_PARAMS / paper.N_ESTIMATION), rtol=1e-6)
# MATLAB's published dryer result (iddemo1): A, B, loss and FPE
assert np.allclose(dryer_model.A, matlab["A"], atol=5e-4) and np.allclose(dryer_model.B, matlab["B"], atol=5e-6), "dryer: not MATLAB's A, B"
assert np.isclose(dryer_model.loss, matlab["loss"], rtol=5e-6) and np.isclose(dryer_model.fpe, matlab["FPE"], rtol=5e-6), "dryer: not MATLAB's loss, FPE"
# the loss against the no-change predictor y(t-1) and the mean predictor, on the same rows: a model
# no better than either has learnt nothing from the input
naive = eha.persistence_loss(est, model.nmax)
finding(model.loss < min(naive, np.var(est.y)),
            f"loss {model.loss:.3g} is not below the loss of predicting no change, {naive:.3g} (mean of "
            f"(y(t) - y(t-1))^2), and var(y) = {np.var(est.y):.3g}: check the orders, the delay nk and the data",
            strict=is_shipped(RECORD))
print("checks done")
