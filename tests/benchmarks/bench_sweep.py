"""Benchmark: batch sweep of D' (1560 configurations) vs a per-configuration python-control loop.

Run ``python tests/benchmarks/bench_sweep.py``.  Both computations run in the
same process on eq. (18), a unit step and a 10 s horizon (200 samples of
Ts = 0.05 s).  The baseline builds each closed loop with ``ct.feedback(C*G, 1)``
and simulates it with ``ct.step_response``; ISE = sum(e^2) Ts over the same
samples.  The batch is timed twice: ISE only (``step_info=False``), and with the
step metrics and the peak command |u| of every gain set (the default, what
notebooks 03, 04 and 06 use).  The batch time is the best of several repeats;
the baseline is timed once (it takes seconds).  Prints both times (wall clock and
this process's CPU time), the ratios, the largest ISE difference and the load
average: on a shared machine the wall-clock times move with the others' load.
"""

import os
import time

import control as ct
import numpy as np

from ehatools import paper
from ehatools.closedloop import sweep
from ehatools.pid import PID

__all__ = []


def baseline(G, gains, duration=10.0):
    """ISE [cm^2 s] per configuration by the plain python-control loop."""
    Ts = G.dt
    t = np.arange(int(round(duration / Ts))) * Ts
    ise = np.empty(len(gains))
    for i, (kp, ki, kd) in enumerate(gains):
        cl = ct.feedback(PID(kp, ki, kd, Ts).to_tf() * G, 1)
        _, y = ct.step_response(cl, T=t)
        ise[i] = np.sum((1.0 - y) ** 2) * Ts
    return ise


def _best(f, repeats):
    """(result, best wall time [s], CPU time of that repeat [s]) of ``repeats`` calls."""
    best = (np.inf, np.inf)
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        out = f()
        best = min(best, (time.perf_counter() - t0, time.process_time() - c0))
    return out, *best


def main(repeats=21):
    print(f"load average at start (1, 5, 15 min): {os.getloadavg()} on {os.cpu_count()} cores")
    G = paper.eq18_tf()
    space = paper.D_LARGE
    sweep(G, space)  # warm-up (loads the compiled kernels)
    res, t_step, c_step = _best(lambda: sweep(G, space), repeats)
    res_ise, t_ise, c_ise = _best(lambda: sweep(G, space, step_info=False), repeats)
    assert "peak_u" in res and "overshoot" in res, "the step sweep must include peak |u|"
    t0, c0 = time.perf_counter(), time.process_time()
    ise_ref = baseline(G, space.gains)
    t_loop, c_loop = time.perf_counter() - t0, time.process_time() - c0
    dmax = np.max(np.abs(res["step_ise"] - ise_ref))
    print(f"configurations          : {len(space)} (D', eq. 18, unit step, 10 s)")
    print(f"per-configuration loop  : {t_loop:8.3f} s  (CPU {c_loop:.3f} s; ct.feedback + ct.step_response)")
    for name, t, c in (("batch sweep, ISE only  ", t_ise, c_ise),
                       ("batch sweep + step info", t_step, c_step)):
        print(f"{name} : {t * 1e3:8.2f} ms (best of {repeats}; CPU {c * 1e3:.2f} ms)  ratio {t_loop / t:7.0f}x "
              f"(CPU {c_loop / c:.0f}x)")
    print("  (step info = rise and settling time, overshoot, steady-state error and peak |u| per gain set)")
    print(f"max |ISE batch - ISE loop| = {dmax:.2e} cm^2 s; best gains {res.best('step_ise')} (loop: {space.gains[np.argmin(ise_ref)]})")
    print(f"load average at end (1, 5, 15 min): {os.getloadavg()}")
    assert np.allclose(res["step_ise"], ise_ref, rtol=1e-9, atol=1e-12), "ISE disagree"
    assert np.array_equal(res["step_ise"], res_ise["step_ise"])


if __name__ == "__main__":
    main()
