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
# # 10 · From gains to the controller
#
# The workbook's gains are three numbers per cm and per volt, for a parallel PID with a
# Forward-Euler integrator at the record's sample time. The rig runs a PID block with its own
# form, units, cycle and discretisation. This notebook converts the gains designed here for the
# block chosen in `TARGET`, in the block's units (`IO`) and at its cycle (`CYCLE`), runs the
# block's own law in the loop beside the design (on the identified model and on the twin,
# with the PLC's one-cycle I/O delay), tables the parameters to type in, and writes C and
# Structured Text code of the same law to `build/`.
#
# The forms it converts between (e = r − y; IF, DF the discrete integrator formulas; h the cycle):
#
# $$\text{package (Simulink parallel):}\quad u = K_p(b\,r-y) + K_i\frac{h}{z-1}(r-y) + D(z)(c\,r-y),\qquad
# D(z)=\frac{K_d(z-1)}{h\,z}\ \text{(backward)}\ \text{or}\ \frac{K_dN}{1+Nh/(z-1)}\ \text{(filtered)}$$
#
# $$\text{MATLAB pid:}\ C = K_p + K_i\,IF(z) + \frac{K_d}{T_f + DF(z)},\qquad
# \text{pidstd:}\ C = K_p\Big(1 + \frac{IF(z)}{T_i} + \frac{T_d}{T_d/N + DF(z)}\Big),\quad T_i=\frac{K_p}{K_i},\ T_d=\frac{K_d}{K_p},\ N_{std}=\frac{T_d}{T_f}$$
#
# $$\text{Siemens PID\_Compact:}\ y = K_p\Big[(b w - x) + \frac{1}{T_I s}(w-x) + \frac{T_D s}{a T_D s + 1}(c w - x)\Big],\quad a = 1/N_{std}$$
#
# $$\text{Beckhoff FB\_CTRL\_PID (Tustin):}\ G(s) = K_p\Big(1 + \frac{1}{T_n s} + \frac{T_v s}{1 + T_d s}\Big),\qquad
# \text{CODESYS PID\_FIXCYCLE:}\ Y = K_P\Big(e + \frac{1}{T_N}\int e\,dt + T_V\frac{de}{dt}\Big)$$

# %%
import matplotlib.pyplot as plt
import numpy as np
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
VALIDATION = (1001, 2000)
OFFSET = "keep"          # as in notebook 01: "keep", "remove" or "estimate"
CONTROLLER = None        # a closed-loop record's controller, as in notebook 02; None: an open-loop record
CALIBRATION = None       # calibrate the emulator on the record, as in notebook 09; None: the shipped emulator
DURATION = 10.0                                   # [s] horizon of the design's criteria, as in notebook 06
U_LIMITS = (-10.0, 10.0)                          # command range [command unit]; the paper valve: +-10 V
SEED = 0                                          # sensor-noise seed of every "experiment"
BOX = [[0.1, 6.0], [0.0, 1.0], [0.0, 0.3]]        # Kp, Ki, Kd bounds per cm, as in notebook 06 (converted)
GRID = (16, 6, 11)                                # grid points per gain (coarser than notebook 06's)
CONSTRAINTS = {"overshoot": 5.0, "Ms": 1.6}       # upper bounds [%], [-]
TARGET = "siemens_pid_compact"   # one of eha.TARGETS
CYCLE = 0.01                     # the block's cycle [s] (None: the record's Ts)
CHECK_DURATION = 3.0             # horizon of the loop check's step [s]
DELAY = 1                        # I/O delay in the loop check [cycles] (1: a PLC's input/output images)
IO = {"sensor": [0.0, 30.0, 0.0, 300.0], "pv_unit": "mm",          # positions [cm] 0-30 read as 0-300 mm
      "output": [-10.0, 10.0, -100.0, 100.0], "output_unit": "%"}  # commands -10..10 written as -100..100 %
CODE_DIR = "build"               # where the C and ST code go (relative to this notebook)
CODE_NAME = "eha_pid"            # the C prefix and the ST function block's name

# %% [markdown]
# ## The model, the twin and the gains to convert
# The same call as notebooks 05–08 (`notebook_setup`). The gains are designed here, on this
# record: the least step ISE subject to `CONSTRAINTS` on a grid of notebook 06's box
# (`eha.constrained_optimum`, without the polish). On the shipped record, Table 2's sine gains are
# converted beside them as the paper's reference. `IO`'s sensor span is given in cm and converted
# to the record's length unit.

# %%
setup = notebook_setup(RECORD, COLUMNS, TS, POSITION_UNIT, ORDERS, ESTIMATION, VALIDATION, OFFSET,
                           CONTROLLER, CALIBRATION,
                           read=READ, scale=SCALE, time_tolerance=TIME_TOLERANCE, resample=RESAMPLE)
model, (pos_unit, cmd_unit) = setup.model, setup.units
setup.check_u_limits(U_LIMITS)
io = setup.io_in_record_units(IO)   # the sensor span's positions (in cm) in the record's unit
print(setup.summary())
print(setup.capabilities())

# %%
opt = eha.constrained_optimum(model, setup.per_unit(BOX), "step_ise", CONSTRAINTS, shape=GRID, polish=False,
                              which=tuple(CONSTRAINTS), duration=DURATION, progress=False)
g = opt.gains
print(f"{'constrained optimum':22s} Kp = {g[0]:.4g} {cmd_unit}/{pos_unit}, Ki = {g[1]:.4g} {cmd_unit}/({pos_unit} s), "
      f"Kd = {g[2]:.4g} {cmd_unit} s/{pos_unit}")
design_pid = eha.PID(*opt.gains, model.Ts, u_limits=U_LIMITS)

# %% [markdown]
# ## The parameters to type in
# `eha.export_pid` converts the PID for `TARGET`: the gains scale by the output span over the
# sensor span, $K' = K\,\frac{\Delta\text{out}/\Delta u}{\Delta\text{PV}/\Delta y}$; the times
# $T_i = K_p/K_i$ and $T_d = K_d/K_p$ are unit-free ratios. At a cycle other than the record's the
# design and the model are re-discretised as MATLAB's `d2d` does by default, with a zero-order hold
# (`eha.resample_pid`, `eha.resample`): $[[A', B'], [0, I]] = [[A, B], [0, I]]^{h/T_s}$. What the
# block cannot represent is listed under the table.

# %%
exported = eha.export_pid(design_pid, TARGET, io=io, cycle=CYCLE, position_unit=pos_unit, command_unit=cmd_unit)
print(exported.text())

# %%
exported.table()

# %% [markdown]
# ## The block's law in the loop
# `eha.check_in_loop` runs a unit step with the design (the package's law at the cycle), with the
# block's own law (`eha.targets`; where the manual leaves the discretisation open its docstring
# names the one assumed) and with that law behind `DELAY` cycles of I/O delay; on the twin
# the design and the delayed block, with the same sensor noise. A difference of more than 5 % in
# ISE or 2 points of overshoot is a material change: the summary ends in a WARNING line (outside
# a notebook, `check_in_loop` issues an `eha.ExportWarning`).

# %%
loop_check = eha.check_in_loop(exported, model, twin=setup.twin, duration=CHECK_DURATION, delay=DELAY, seed=SEED, warn=False)
print(loop_check.summary())                   # a material change ends in a WARNING line
loop_check.plot()
plt.show()

# %% [markdown]
# ## Every target beside the design
# The same step on the model for every target at `CYCLE` (a target that cannot run it is named):
# the law's difference alone (no delay) and with the delay.

# %%
deltas = {}                                         # target: (exact law, ΔISE no delay, ΔISE delay, Δovershoot)
for target in eha.TARGETS:
    try:
        ex = eha.export_pid(design_pid, target, io=io, cycle=CYCLE, position_unit=pos_unit, command_unit=cmd_unit)
    except ValueError as err:
        print(f"{target}: {err}")
        continue
    tab = eha.check_in_loop(ex, model, duration=CHECK_DURATION, delay=DELAY, warn=False).table()
    exact, d0, d1, dov = deltas[target] = (ex.exact, tab.loc["target", "ΔISE [%]"], tab.loc["target+delay", "ΔISE [%]"],
                                         tab.loc["target+delay", "Δovershoot [points]"])
    print(f"{target:22s} exact law: {str(exact):5s}  ΔISE {d0:+6.2f} % (no delay), {d1:+6.2f} % "
          f"(delay {DELAY}), Δovershoot {dov:+5.2f} points")

# %%
# NBVAL_CHECK_OUTPUT
print(f"{TARGET}: {len(exported.parameters)} parameters, exact law: {exported.exact}; the {DELAY}-cycle delay costs "
      f"{loop_check.table().loc['target+delay', 'ΔISE [%]']:+.0f} % ISE on the model")
exact_laws_agree = finding(all(abs(d0) < 0.5 for exact, d0, _, _ in deltas.values() if exact), "a law the export calls exact "
                              "differs from the design by 0.5 % ISE or more on the model", strict=setup.shipped)

# %% [markdown]
# ## The paper's gains, with the derivative filter a PLC block would add
# Table 2's sine gains with a Forward-Euler filter N = 15 1/s, converted for every PLC block:
# PID_FIXCYCLE has no filter, PID_Compact's discretisation differs, and FB_CTRL_PID's times are
# whole milliseconds.

# %%
if setup.shipped:   # the paper's gains are the shipped record's (they were tuned on its rig)
    g = setup.per_unit(paper.TABLE2["sine"])
    print(f"{'Table 2 sine (paper)':22s} Kp = {g[0]:.4g} {cmd_unit}/{pos_unit}, Ki = {g[1]:.4g} {cmd_unit}/({pos_unit} s), "
          f"Kd = {g[2]:.4g} {cmd_unit} s/{pos_unit}")
    for target in ("siemens_pid_compact", "beckhoff_fb_ctrl_pid", "codesys_pid_fixcycle"):
        ex = eha.export_pid(eha.PID(*g, model.Ts, "filtered", 15.0, U_LIMITS), target, io=io, cycle=CYCLE,
                            position_unit=pos_unit, command_unit=cmd_unit)
        tab = eha.check_in_loop(ex, model, duration=CHECK_DURATION, delay=0, warn=False).table()
        print(f"{target:22s} ΔISE {tab.loc['target', 'ΔISE [%]']:+.3f} %, Δovershoot "
              f"{tab.loc['target', 'Δovershoot [points]']:+.3f} points; {len(ex.notes)} notes")

# %% [markdown]
# ## The code
# `Export.write_code` writes a C99 header and source and an IEC 61131-3 function block of the
# block-unit law to `CODE_DIR`: `NAME_init`, `NAME_step(s, r, y)`, `NAME_preset(s, u_hold)` (a
# bumpless start: the next output is the holding command), `NAME_fault(s)` (a non-finite or
# out-of-span measurement holds the last output) and `NAME_state_size()`. The notebook rewrites
# its own files (`force=True`); elsewhere nothing is overwritten without `force`.

# %%
code = eha.export_pid(design_pid, "c", io=io, cycle=CYCLE, position_unit=pos_unit,
                      command_unit=cmd_unit).write_code(CODE_DIR, name=CODE_NAME, force=True)
print(f"wrote {', '.join(code.files)} to {CODE_DIR}/")
print(code.files[f"{CODE_NAME}.c"].split(f"double {CODE_NAME}_step")[1][:900])
