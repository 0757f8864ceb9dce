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
# # 03 · Design-space sweep: the ISE of every PID gain set
#
# The paper's Steps 1–2: put a discrete PID in the unity-feedback loop of Fig. 8, simulate every
# gain set of Table 1's spaces D (540) and D′ (1560), and compute the ISE of eq. (19). We do it for
# the model identified in notebook 01 and for the paper's eq. (18), for a step and a sine reference,
# all configurations at once. On a user's record the identified model is swept over a space
# proposed from it instead (`setup.design`), in the record's units and with its command limits;
# Table 1 stays the paper's, on eq. (18).

# %%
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
OFFSET = "keep"          # as in notebook 01: "keep", "remove" or "estimate"
DURATION = 10.0          # simulation horizon [s]
STEP_AMPLITUDE = 1.0     # step reference [position unit]
SINE = dict(amplitude=1.0, frequency=0.1)   # sine reference [position unit], [Hz]
DERIVATIVE = "backward"  # or "filtered" (then set FILTER_N)
FILTER_N = None          # derivative filter coefficient N [1/s] of "filtered", with N*Ts < 2
TAU_C = 0.2              # SIMC closed-loop time constant [s] for the proposed space (None: tight, tau_c = theta)
U_LIMITS = (-10.0, 10.0) # command range [command unit], simulated on a user's record; the paper valve: +-10 V

# %% [markdown]
# ## The plants
# The identified model (by the same call as notebook 01) and the paper's eq. (18). Eq. (18) maps the
# valve command [V] to position [cm]; ours maps the record's command to its position, in the record's
# units, and each plant's results below carry its own units. `setup.design` decides where the
# identified model is designed: Table 1 on the shipped record, a space proposed from the model on
# any other (printed with its units, references and command limits).

# %%
setup = notebook_setup(RECORD, COLUMNS, TS, POSITION_UNIT, ORDERS, ESTIMATION, offset=OFFSET,
                           read=READ, scale=SCALE, time_tolerance=TIME_TOLERANCE, resample=RESAMPLE)
data, model, (pos_unit, cmd_unit) = setup.data, setup.model, setup.units   # the units of every label below
record_plan = setup.design(U_LIMITS, {"step": dict(amplitude=STEP_AMPLITUDE), "sine": SINE})
setup.check_u_limits(U_LIMITS)                # a WARNING where U_LIMITS is +-10 V but the command is not in V
ident_name = "identified ARX" + "".join(map(str, ORDERS))
plants = {ident_name: model, "paper eq. (18)": paper.eq18_tf()}
spaces = {ident_name: (record_plan.space, record_plan.large_space), "paper eq. (18)": (paper.D, paper.D_LARGE)}
print(model)
print(record_plan.describe())

# %% [markdown]
# ## Table 1, read as MATLAB colon ranges
# `start:step:end` gives `start + k·step` up to `end`; D has 27·2·10 gain sets, D′ 39·4·10.

# %%
# NBVAL_CHECK_OUTPUT
for space, count in [(paper.D, paper.D_COUNT), (paper.D_LARGE, paper.D_LARGE_COUNT)]:
    print(f"{space.name:14s} {len(space):5d} configurations (paper: {count}); "
          f"Kp {space.kp[0]:.4g}..{space.kp[-1]:.4g}, Ki {np.round(space.ki, 4)}, Kd {space.kd[0]:.4g}..{space.kd[-1]:.4g}")
assert (len(paper.D), len(paper.D_LARGE)) == (paper.D_COUNT, paper.D_LARGE_COUNT)

# %% [markdown]
# ## The PID and the loop
# Parallel form, Forward-Euler integrator (Simulink's default) and a backward-difference derivative:
#
# $$C(z) = K_p + K_i\,\frac{T_s}{z-1} + K_d\,\frac{z-1}{T_s z}.$$
# (Simulink's filtered derivative with
# the often-quoted N = 100 has its filter pole at $1 - N T_s = -4$ at Ts = 0.05 s: unstable.)

# %%
print(eha.PID(*paper.TABLE2["step"], Ts=paper.TS, derivative=DERIVATIVE, N=FILTER_N).to_tf())

# %% [markdown]
# ## The sweep
# The paper's criterion (eq. 19), with IAE, ITAE and step metrics beside it:
#
# $$\mathrm{ISE} = \sum_{k=0}^{K-1} e(k)^2\,T_s,\qquad e(k)=r(k)-y(k),\quad K=\text{DURATION}/T_s.$$

# %%
sim_kw = lambda p, r: record_plan.sim_kw(r) if p == ident_name else eha.plan.PAPER_REFERENCES[r]   # eq. (18): the paper's
sweeps = {(pname, ref, space.name): eha.sweep(plants[pname], space, reference=ref, duration=DURATION,
                                              derivative=DERIVATIVE, N=FILTER_N, **sim_kw(pname, ref))
          for pname in plants for ref in ("step", "sine") for space in spaces[pname]}

# %%
# NBVAL_CHECK_OUTPUT
rows = []
for (pname, ref, sname), s in sweeps.items():
    if not s.stable.any():                    # no best to show: reported below the table
        continue
    kp, ki, kd = s.best(f"{ref}_ise")
    ise = s[f"{ref}_ise"]
    rows.append({"plant": pname, "reference": ref, "space": sname, "stable": f"{s.stable.sum()}/{s.stable.size}",
                 f"least ISE [{s.position_unit}² s]": round(float(ise.min()), 5), "ISE range": f"{np.min(ise):.3g}..{np.max(ise):.3g}",
                 "Kp": round(kp, 4), "Ki": round(ki, 4), "Kd": round(kd, 4)})
best_table = pd.DataFrame(rows)   # a record in another unit than eq. (18)'s: two ISE columns, blank where n/a
for (pname, ref, sname), s in sweeps.items():
    finding(s.stable.any(), f"{pname} / {ref} / {sname}: none of its {s.stable.size} gain sets is stable "
                "on this plant (the model may not fit the record: see notebook 02)", strict=setup.shipped)
eha.blank_missing(best_table)

# %% [markdown]
# ## The ISE surface over D′ (step reference)
# One panel per Ki; the red star marks the least ISE.

# %%
eha.plot_ise_maps(sweeps[ident_name, "step", record_plan.large_space.name], record_plan.large_space, position_unit=pos_unit,
                  input_unit=cmd_unit);

# %%
eha.plot_ise_maps(sweeps["paper eq. (18)", "step", paper.D_LARGE.name], paper.D_LARGE, position_unit="cm", input_unit="V");

# %% [markdown]
# On the shipped record, over Table 1's spaces the ISE falls monotonically with Kp and Kd and rises
# with Ki, on both plants: the least ISE sits at a corner of the grid (the table above says where it
# sits for this record). The spaces lie in the region where a
# stiffer loop always tracks better; nothing inside them trades speed against damping.
# The step metrics of the whole space show how gentle these loops are. Many of them do not settle
# into the 2 % band within the horizon: the small Ki leaves a slow integral tail.

# %%
# NBVAL_CHECK_OUTPUT
s = sweeps[ident_name, "step", record_plan.large_space.name]
def span(x, unit):  # inf = the event did not happen within the horizon
    ok = np.isfinite(x)
    return f"{x[ok].min():.2f}..{x[ok].max():.2f} {unit} for {ok.sum()} of {ok.size}" if ok.any() else f"none of {ok.size}"
print(f"identified model over D' ({DURATION:g} s horizon): overshoot {span(s['overshoot'], '%')}")
print(f"rise time (10-90 %) {span(s['rise_time'], 's')}; settled in the 2 % band {span(s['settling_time'], 's')}")

# %% [markdown]
# ## A design space for a new plant
# Table 1 fits only the paper's rig. For another plant, `propose_space` centres a space on
# Skogestad's SIMC tuning, of an integrating process $k' e^{-\theta s}/s$ or of a self-regulating one
# $k e^{-\theta s}/(\tau_1 s + 1)$, fitted from the model (here with the closed-loop time constant
# `TAU_C`; the spaces that `setup.design` proposes use the tight $\tau_c = \theta$).

# %%
proposal = eha.propose_space(model, tau_c=TAU_C)
print(f"{proposal.kind} plant: k' = {proposal.k_prime:.4g} {pos_unit}/({cmd_unit} s), theta = {proposal.theta:.4g} s, "
      f"tau_c = {proposal.tau_c:.4g} s")
print(f"SIMC centre: Kp = {proposal.centre[0]:.3f} {cmd_unit}/{pos_unit}, Ki = {proposal.centre[1]:.4f} {cmd_unit}/({pos_unit} s), "
      f"Kd = {proposal.centre[2]:.4f} {cmd_unit} s/{pos_unit}")
for name, sp in [("D", proposal.space), ("D'", proposal.large_space)]:
    print(f"proposed {name:2s}: {len(sp):4d} configurations; " + ", ".join(
        f"{g} {v.min():.4g}..{v.max():.4g} ({v.size})" for g, v in zip(("Kp", "Ki", "Kd"), (sp.kp, sp.ki, sp.kd))))

# %%
s_new = eha.sweep(model, proposal.large_space, reference="step", duration=DURATION, derivative=DERIVATIVE, N=FILTER_N,
                  **record_plan.sim_kw("step"))
i_new = s_new.best_index("step_ise") if s_new.stable.any() else None   # None: no stable gain set
if finding(s_new.stable.any(), f"none of the {s_new.stable.size} gain sets of the tight proposal (TAU_C = "
               f"{TAU_C}) is stable on this plant: the designs use setup.design's space (above)", strict=setup.shipped):
    print(f"proposed D': {s_new.stable.sum()}/{s_new.stable.size} stable, least ISE {s_new['step_ise'][i_new]:.4f} "
          f"{pos_unit}² s at {np.round(s_new.gains[i_new], 4)}, overshoot there {s_new['overshoot'][i_new]:.1f} %")
    eha.plot_ise_maps(s_new, proposal.large_space, position_unit=pos_unit, input_unit=cmd_unit);

# %% [markdown]
# ## Timing (not compared by the regression tests)

# %%
for key, s in sweeps.items():
    print(f"{' / '.join(key):45s} {len(s.gains):5d} configurations in {1e3 * s.settings['elapsed']:6.1f} ms")

# %% [markdown]
# ## Checks
# The claims of the text, on this run: asserted on the shipped record; on another record a finding
# that does not hold is printed as a warning with the number and what to try.

# %%
unstable = {k: int((~s.stable).sum()) for k, s in sweeps.items() if not s.stable.all()}
finding(not unstable, f"some gain sets give unstable loops on this plant ({unstable}): notebook 04 drops them "
            "before it fits a metamodel", strict=setup.shipped)
print("checks done")
