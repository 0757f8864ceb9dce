"""Benchmark: gains x scenarios on the emulator -- one batch (serial, 2 processes, Dask) vs a per-scenario loop.

Run ``python tests/benchmarks/bench_scenarios.py [n_scenarios] [n_dask_scenarios]``
(defaults 16 and 65).  All in the same process and run: the 1560 gain sets of
``paper.D_LARGE``, unit step (1 cm) from mid-stroke, 10 s (200 samples of
Ts = 0.05 s), all effects on, scenarios from
:func:`ehatools.uncertainty.sample_scenarios` (LHS, seed 0).

1. baseline: a per-scenario loop of the single-params call
   ``run_closed_loop(gains, params=s)``;
2. ``run_closed_loop(gains, params=scenarios)`` serial (chunks in this process);
3. the same with ``executor=ProcessPoolExecutor(2)``;
4. if dask.distributed is installed (``pip install -e .[distributed]``): 1560 x
   n_dask_scenarios (>= 10^5 runs with the default 65) on a
   ``LocalCluster(n_workers=2, threads_per_worker=1)`` through
   ``Client.get_executor()`` against the serial batch.

Every parallel result is checked bit-identical to the serial one.  Wall-clock times are
printed with this process's CPU time for the serial runs and the load average: on a
shared machine the wall-clock ratios move with the other processes' load.
"""

import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from ehatools import paper
from ehatools.rig import run_closed_loop
from ehatools.uncertainty import sample_scenarios

__all__ = []


_CPU = {}


def _timed(f):
    t0, c0 = time.perf_counter(), time.process_time()
    out = f()
    _CPU[id(out)] = time.process_time() - c0          # CPU time of this process (serial runs)
    return out, time.perf_counter() - t0


def main(n_scen=16, n_dask=65):
    print(f"load average at start (1, 5, 15 min): {os.getloadavg()} on {os.cpu_count()} cores")
    gains = paper.D_LARGE.gains
    scen = sample_scenarios(n_scen, seed=0)
    run_closed_loop(gains[:2], params=scen[:2], duration=0.5)           # warm-up (caches, imports)
    loop, t_loop = _timed(lambda: np.array([run_closed_loop(gains, params=s).ise for s in scen]))
    ser, t_ser = _timed(lambda: run_closed_loop(gains, params=scen))
    assert np.allclose(ser.ise, loop, rtol=1e-12, atol=0), "batch differs from the per-scenario loop"
    with ProcessPoolExecutor(2) as ex:
        run_closed_loop(gains[:2], params=scen[:1], duration=0.5, executor=ex)   # start the workers
        par, t_par = _timed(lambda: run_closed_loop(gains, params=scen, executor=ex))
    assert np.array_equal(par.ise, ser.ise), "process-pool batch differs from the serial batch"
    runs = len(gains) * n_scen
    print(f"{len(gains)} gain sets x {n_scen} scenarios = {runs} closed loops of 10 s (200 samples), "
          f"substeps {ser.n_sub.min()}..{ser.n_sub.max()} per sample")
    c_loop, c_ser = _CPU[id(loop)], _CPU[id(ser)]
    print(f"per-scenario loop of run_closed_loop(gains, params=s) : {t_loop:7.1f} s  (CPU {c_loop:.1f} s)")
    print(f"one batch, serial                                      : {t_ser:7.1f} s  (CPU {c_ser:.1f} s; "
          f"{t_loop / t_ser:.2f} x the loop wall, {c_loop / c_ser:.2f} x CPU)")
    print(f"one batch, ProcessPoolExecutor(2)                      : {t_par:7.1f} s  ({t_loop / t_par:.2f} x "
          f"the loop; {t_ser / t_par:.2f} x serial)")
    if n_dask < 1:
        print(f"load average at end (1, 5, 15 min): {os.getloadavg()}")
        return
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        print("dask.distributed not installed: Dask part skipped (pip install -e .[distributed])")
        return
    scen_d = sample_scenarios(n_dask, seed=1)
    runs_d = len(gains) * n_dask
    ser_d, t_ser_d = _timed(lambda: run_closed_loop(gains, params=scen_d))
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        ex = client.get_executor()
        run_closed_loop(gains[:2], params=scen_d[:2], duration=0.5, executor=ex)
        das, t_das = _timed(lambda: run_closed_loop(gains, params=scen_d, executor=ex))
    assert np.array_equal(das.ise, ser_d.ise), "Dask batch differs from the serial batch"
    print(f"{runs_d} closed loops of 10 s ({n_dask} scenarios), serial batch : {t_ser_d:7.1f} s")
    print(f"{runs_d} closed loops of 10 s, Dask LocalCluster 2 workers    : {t_das:7.1f} s  "
          f"({t_ser_d / t_das:.2f} x serial)")
    print(f"load average at end (1, 5, 15 min): {os.getloadavg()}")


if __name__ == "__main__":
    args = [int(a) for a in sys.argv[1:]]
    main(*args)
