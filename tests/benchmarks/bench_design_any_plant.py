"""Benchmark: Steps 1-7 in the space proposed from the plant against a brute-force log grid (issue 28).

Run ``python tests/benchmarks/bench_design_any_plant.py``.  For each plant a closed-loop record in
metres at 1 kHz is made (``tests/test_any_plant.py``: a P loop, a multisine reference, 1 µm sensor
noise), an ARX221 model is identified on it as the notebooks do (``eha.notebook.notebook_setup``), and
``setup.design(U_LIMITS)`` proposes the spaces, the references (10 % of the record's reference span)
and the command limits (+-10 V).  Then, on the identified model, with the same step reference and
amplitude and the command limits in every run:

* Steps 1-7: ``eha.tune`` on the proposed D and D' (its defaults: the box of D', up to 10 rounds);
* the brute force: a log grid of each gain over four decades around the proposal's centre
  (centre/100 .. centre x 100, ``N_GRID`` points, plus 0 for Ki and Kd), no other constraints;
* for reference: the P loop that made the record, and the paper's Table 2 step gains per cm,
  converted to V/m.

Prints, per plant, each design's step ISE [m² s] and its ratio to the brute-force best; the target
is a ratio <= 1.5 for Steps 1-7 with a stable loop on the model.  The plants: the positioning stage
(integrator + 2 ms lag, 0.01 m/(V s), P loop 39 000 V/m) and a self-regulating axis (two lags, 20 ms
and 5 ms, 0.01 m/V, P loop 3000 V/m).  "Steps 1-7 without the command limits" is tuned on the
unsaturated model and then run with the limits, as the notebooks did before they simulated U_LIMITS.
"""

import os
import sys
import time

import control as ct
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

import ehatools as eha                                                    # noqa: E402
from ehatools import paper                                                # noqa: E402
from test_any_plant import STAGE_KP, STAGE_LIMITS, stage_plant, stage_record   # noqa: E402

__all__ = []

DURATION = 1.0      # [s] horizon of every step run
N_GRID = 25         # log-grid points per gain


def study(name, plant, kp, span, path):
    """Steps 1-7 and the brute force on the model identified from a record of ``plant``."""
    stage_record(path, plant=plant, kp=kp, span=span)
    setup = eha.notebook.notebook_setup(path, {"reference": "r"}, orders=(2, 2, 1), controller={"Kp": kp})
    plan = setup.design(STAGE_LIMITS)
    kw = dict(reference="step", duration=DURATION, **plan.sim_kw("step"))
    t0 = time.perf_counter()
    steps = eha.tune(setup.model, plan.space, plan.large_space, **kw)
    t_steps = time.perf_counter() - t0
    c = np.asarray(plan.proposal.centre)
    axes = [np.geomspace(c[0] / 100, c[0] * 100, N_GRID)] + [np.r_[0.0, np.geomspace(v / 100, v * 100, N_GRID)]
                                                            for v in c[1:]]
    grid = np.array(np.meshgrid(*axes, indexing="ij")).reshape(3, -1).T
    t0 = time.perf_counter()
    brute = eha.sweep(setup.model, grid, step_info=False, **kw)["step_ise"]
    t_brute = time.perf_counter() - t0
    best = int(np.argmin(brute))
    unsaturated = eha.tune(setup.model, plan.space, plan.large_space, reference="step", duration=DURATION,
                           amplitude=plan.references["step"]["amplitude"])     # the design without U_LIMITS
    others = {"the record's P loop": [kp, 0.0, 0.0], "Table 2 step (paper, per m)": np.asarray(paper.TABLE2["step"]) * 100,
              "Steps 1-7 without the command limits": unsaturated.gains}
    ise_o = eha.sweep(setup.model, np.array(list(others.values())), step_info=False, **kw)["step_ise"]
    stable = bool(eha.loop_margins(setup.model, [steps.gains]).stable[0])
    print(f"\n{name}: {plan.proposal.kind} model, step {plan.references['step']['amplitude']:.4g} m, "
          f"limits {STAGE_LIMITS} V, {DURATION:g} s")
    print(f"  brute force ({len(grid)} gain sets, {t_brute:.1f} s): ISE {brute[best]:.4e} m² s at "
          f"{np.round(grid[best], 4).tolist()}")
    print(f"  Steps 1-7 ({steps.n_evaluations} evaluations, {t_steps:.1f} s): ISE {steps.cost:.4e} m² s at "
          f"{np.round(steps.gains, 4).tolist()}, stable on the model: {stable}; ratio {steps.cost / brute[best]:.3f}")
    for (label, g), v in zip(others.items(), ise_o):
        print(f"  {label} {np.round(g, 4).tolist()}: ISE {v:.4e} m² s; ratio {v / brute[best]:.3f}")
    return steps.cost / brute[best], stable


if __name__ == "__main__":
    tmp = os.environ.get("TMPDIR", "/tmp")
    lag = ct.c2d(ct.tf([0.01], [0.02 * 0.005, 0.025, 1.0]), 1e-3, "zoh")
    results = {"positioning stage": study("positioning stage", stage_plant(), STAGE_KP, 0.18,
                                          os.path.join(tmp, "bench_stage.csv")),
               "self-regulating axis": study("self-regulating axis", lag, 3000.0, 0.05,
                                             os.path.join(tmp, "bench_lag.csv"))}
    print("\nratio of Steps 1-7 to the brute-force best (target <= 1.5, stable):")
    for k, (ratio, stable) in results.items():
        print(f"  {k:22s} {ratio:.3f}  stable {stable}")
    print(f"load average {os.getloadavg()[0]:.1f}")
