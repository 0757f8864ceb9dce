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
# and zeros against the unit circle beside the paper's eq. (18) (Fig. 7). Every statement about
# stability, the integrator and minimum phase below is computed, not typed in.

# %%
import numpy as np
import pandas as pd
import ehatools as eha
from ehatools import paper

eha.use_workbook_style()

# %% tags=["parameters"]
CSV_PATH = "../data/eha_multisine.csv"
ORDERS = (3, 3, 1)
ESTIMATION = (1, 1001)
VALIDATION = (1001, 2000)
REMOVE_MEANS = False     # as in notebook 01
INITIAL = "estimate"     # compare's initial condition: "estimate" (MATLAB's default) or "zero"
MAX_LAG = 25

# %%
data = eha.read_csv(CSV_PATH)
est = data[ESTIMATION[0] - 1:ESTIMATION[1]]
val = data[VALIDATION[0] - 1:VALIDATION[1]]
if REMOVE_MEANS:
    est, val = est.detrend(), val.detrend()
model = eha.arx(est, *ORDERS)
print(model)

# %% [markdown]
# ## Simulated vs measured on the validation half (Fig. 6)
# Fit $= 100\,(1 - \lVert y-\hat y\rVert / \lVert y-\bar y\rVert)$ with $\hat y$ a pure simulation.
# An integrating model is sensitive to the initial condition, so both choices are shown.
#
#
# With zero initial conditions the simulated piston starts at 0 cm while the measured one sits at
# ~15 cm; an integrator never forgets that offset, hence the large negative fit.

# %%
cmp = eha.compare(model, val, initial=INITIAL)
cmp_zero = eha.compare(model, val, initial="zero")
eha.plot_compare(cmp);

# %%
# NBVAL_CHECK_OUTPUT
print(f"fit, initial condition estimated: {cmp.fit:6.2f} %")
print(f"fit, zero initial condition:      {cmp_zero.fit:6.2f} %")
print(f"paper (Fig. 6):                   {paper.FIT_PERCENT:6.2f} %")

# %%
assert cmp.fit > 90.0, (f"validation fit {cmp.fit:.1f} % is poor for a model to design on: check the orders, "
                        "the split, whether the input mean should be removed (REMOVE_MEANS), and the data")

# %% [markdown]
# **Why the means stay in.** The same estimation and validation with each half's means removed
# (what MATLAB's demos do): the input mean of each half is real motion of an integrating plant, and
# removing it makes the simulation drift.

# %%
# NBVAL_CHECK_OUTPUT
est_d, val_d = est.detrend(), val.detrend()
fit_detrended = eha.compare(eha.arx(est_d, *ORDERS), val_d).fit
print(f"input means removed: estimation {est.u.mean():+.4f} V, validation {val.u.mean():+.4f} V")
print(f"fit with the means removed: {fit_detrended:6.2f} %   (kept: {cmp.fit:6.2f} %)")

# %% [markdown]
# ## Residual analysis (Fig. 5)
# One-step prediction errors on the validation half: their autocorrelation (lags 0–25) and
# their cross-correlation with the input (lags −25…25), with MATLAB's 99 % bands.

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
# The paper reports its correlations as "mostly within the range of confidence interval"; ours are
# too. The lags outside the bands (listed above) say the residuals are not quite white: the sensor
# noise and the 16-bit quantisation enter the equation error of an ARX model as coloured noise, which
# an ARX structure cannot model. That also biases the two fast poles (see the pole-zero map), while
# the integrator stays at z = 1.

# %%
assert res.auto_inside > 0.5 and res.cross_inside > 0.5, "the paper's claim: mostly within the bands"

# %% [markdown]
# ## Poles and zeros against the unit circle (Fig. 7)

# %%
eha.plot_pzmap([model, paper.eq18_tf()], labels=["ehatools ARX331", "paper eq. (18)"]);

# %%
# NBVAL_CHECK_OUTPUT
facts, facts18 = eha.model_facts(model), eha.model_facts(paper.eq18_tf())
table = pd.DataFrame({"ehatools ARX331": facts.summary(), "paper eq. (18)": facts18.summary()})
table

# %%
def describe(f):
    kind = "marginally stable (a pole on the unit circle)" if f.marginally_stable else (
        "stable" if f.stable else "unstable")
    return (f"{kind}; {'an integrator at z = 1' if f.integrator else 'no integrator'}; "
            f"{'minimum phase' if f.minimum_phase else 'non-minimum phase'}")

print("ehatools ARX331:", describe(facts))
print("paper eq. (18): ", describe(facts18))
assert facts18.integrator and facts18.marginally_stable and facts18.minimum_phase, (
    "eq. (18) as the paper describes it (Fig. 7): marginally stable, one pole on the unit circle, minimum phase")
