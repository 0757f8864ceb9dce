"""Benchmark: batch sweep of D' (1560 configurations) vs a per-configuration python-control loop.

Run ``python tests/benchmarks/bench_sweep.py``.  Both computations run in the
same process on eq. (18), a unit step and a 10 s horizon (200 samples of
Ts = 0.05 s).  The baseline builds each closed loop with ``ct.feedback(C*G, 1)``
and simulates it with ``ct.step_response``; ISE = sum(e^2) Ts over the same
samples.  The batch time is the best of several repeats; the baseline is timed
once (it takes seconds).  Prints both times, the ratio, and the largest ISE
difference.
"""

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


def main(repeats=7):
    G = paper.eq18_tf()
    space = paper.D_LARGE
    sweep(G, space)  # warm-up
    times, times_ise = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = sweep(G, space)
        times.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        res_ise = sweep(G, space, step_info=False)
        times_ise.append(time.perf_counter() - t0)
    t0 = time.perf_counter()
    ise_ref = baseline(G, space.gains)
    t_loop = time.perf_counter() - t0
    dmax = np.max(np.abs(res.ise - ise_ref))
    print(f"configurations          : {len(space)} (D', eq. 18, unit step, 10 s)")
    print(f"per-configuration loop  : {t_loop:8.3f} s  (ct.feedback + ct.step_response)")
    print(f"batch sweep, ISE only   : {min(times_ise) * 1e3:8.2f} ms (best of {repeats})  ratio {t_loop / min(times_ise):7.0f}x")
    print(f"batch sweep + step info : {min(times) * 1e3:8.2f} ms (best of {repeats})  ratio {t_loop / min(times):7.0f}x")
    print(f"max |ISE batch - ISE loop| = {dmax:.2e} cm^2 s; best gains {res.best} (loop: {space.gains[np.argmin(ise_ref)]})")
    assert np.allclose(res.ise, ise_ref, rtol=1e-9, atol=1e-12), "ISE disagree"
    assert np.array_equal(res.ise, res_ise.ise)


if __name__ == "__main__":
    main()
