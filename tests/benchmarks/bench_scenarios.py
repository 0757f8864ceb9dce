"""Benchmark: gains x scenarios on the emulator -- one batch (serial, 2 processes, Dask) vs a per-scenario loop.

Run ``python tests/benchmarks/bench_scenarios.py [n_scenarios] [n_dask_scenarios]``
(defaults 16 and 65).  All in the same process and run: the 1560 gain sets of
``paper.D_LARGE``, unit step (1 cm) from mid-stroke, 10 s (200 samples of
Ts = 0.05 s), all effects on, scenarios from
:func:`ehatools.uncertainty.sample_scenarios` (LHS, seed 0).

1. baseline: a per-scenario loop of the single-params call
   ``run_closed_loop(gains, params=s)``;
2. ``run_scenarios(gains, scenarios)`` serial (chunks in this process);
3. the same with ``executor=ProcessPoolExecutor(2)``;
4. if dask.distributed is installed (``pip install -e .[distributed]``): 1560 x
   n_dask_scenarios (>= 10^5 runs with the default 65) on a
   ``LocalCluster(n_workers=2, threads_per_worker=1)`` through ``Client.get_executor()``
   against the serial batch of the same scenarios.

Every parallel result is checked bit-identical to the serial one.  Besides the wall-clock
times the script prints the CPU time of this process (serial runs) and of the worker processes
(parallel runs, psutil), the wall time each worker spent per CPU second, Dask's task stream
(tasks, compute time, idle time between tasks per worker) and the load average: the CPU work
of a chunk is the same in every executor, so a parallel run that gains less than 2x on 2 cores
waited for the CPU (other processes' load) or idled between tasks -- the script says which.
"""

import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

try:                      # installed with dask.distributed (the extra "distributed")
    import psutil
except ImportError:       # then the workers' CPU is not measured (NaN)
    psutil = None

from ehatools import paper
from ehatools.emulated_loop import run_closed_loop
from ehatools.scenarios import run_scenarios
from ehatools.uncertainty import sample_scenarios

__all__ = []


def _children_cpu():
    """User + system CPU time [s] of this process's child processes (the pool's or cluster's workers)."""
    if psutil is None:
        return float("nan")
    total = 0.0
    for child in psutil.Process().children(recursive=True):
        try:
            c = child.cpu_times()
            total += c.user + c.system
        except psutil.NoSuchProcess:
            pass
    return total


def _timed(f):
    """(result, wall [s], CPU of this process [s], CPU of the child processes [s]) of f()."""
    t0, c0, w0 = time.perf_counter(), time.process_time(), _children_cpu()
    out = f()
    return out, time.perf_counter() - t0, time.process_time() - c0, _children_cpu() - w0


def _task_stream(stream):
    """Per-worker (tasks, compute [s], idle between its tasks [s]) from ``client.get_task_stream()``."""
    rows = []
    for w in sorted({s["worker"] for s in stream}):
        spans = sorted((st["start"], st["stop"]) for s in stream if s["worker"] == w
                       for st in s["startstops"] if st["action"] == "compute")
        rows.append((len(spans), sum(b - a for a, b in spans), sum(b[0] - a[1] for a, b in zip(spans, spans[1:]))))
    return rows


def _parallel_line(name, t, cpu_w, t_ser, c_ser):
    return (f"{name:36s}: {t:7.1f} s  ({t_ser / t:.2f} x serial; workers' CPU {cpu_w:.1f} s = "
            f"{cpu_w / c_ser:.2f} x the serial CPU, {2 * t / cpu_w:.2f} s wall per CPU second per worker)")


def main(n_scen=16, n_dask=65):
    print(f"load average at start (1, 5, 15 min): {os.getloadavg()} on {os.cpu_count()} cores")
    gains = paper.D_LARGE.gains
    scen = sample_scenarios(n_scen, seed=0)
    run_scenarios(gains[:2], scen[:2], duration=0.5)           # warm-up (caches, imports)
    loop, t_loop, c_loop, _ = _timed(lambda: np.array([run_closed_loop(gains, params=s).ise for s in scen]))
    ser, t_ser, c_ser, _ = _timed(lambda: run_scenarios(gains, scen))
    assert np.allclose(ser.ise, loop, rtol=1e-12, atol=0), "batch differs from the per-scenario loop"
    with ProcessPoolExecutor(2) as ex:
        run_scenarios(gains[:2], scen[:2], duration=0.5, executor=ex, chunk_size=1)   # start the workers
        par, t_par, _, w_par = _timed(lambda: run_scenarios(gains, scen, executor=ex))
    assert np.array_equal(par.ise, ser.ise), "process-pool batch differs from the serial batch"
    runs = len(gains) * n_scen
    print(f"{len(gains)} gain sets x {n_scen} scenarios = {runs} closed loops of 10 s (200 samples), "
          f"{ser.settings['method']} integrator")
    print(f"per-scenario loop of run_closed_loop(gains, params=s)  : {t_loop:7.1f} s  (CPU {c_loop:.1f} s)")
    print(f"one batch, serial                                      : {t_ser:7.1f} s  (CPU {c_ser:.1f} s; "
          f"{t_loop / t_ser:.2f} x the loop wall, {c_loop / c_ser:.2f} x CPU)")
    print(_parallel_line("one batch, ProcessPoolExecutor(2)                     ", t_par, w_par, t_ser, c_ser))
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
    print(f"load average before the {runs_d}-run part: {os.getloadavg()}")
    ser_d, t_ser_d, c_ser_d, _ = _timed(lambda: run_scenarios(gains, scen_d))
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        # every worker process loads the compiled core (numba's on-disk cache) before the timing
        warm = client.run(lambda: (lambda t0: (run_scenarios(gains[:2], scen_d[:2], duration=0.5,
                                                               chunk_size=1), time.perf_counter() - t0)[1])(
            time.perf_counter()))
        ex = client.get_executor()
        client.get_task_stream()                                     # start recording
        das, t_das, c_main, w_das = _timed(lambda: run_scenarios(gains, scen_d, executor=ex))
        stream = _task_stream(client.get_task_stream())
    assert np.array_equal(das.ise, ser_d.ise), "Dask batch differs from the serial batch"
    print(f"{runs_d} closed loops of 10 s ({n_dask} scenarios), {das.settings['n_chunks']} chunks of "
          f"{das.settings['chunk_size']} columns on an executor")
    print(f"one batch, serial                                      : {t_ser_d:7.1f} s  (CPU {c_ser_d:.1f} s)")
    print(_parallel_line("one batch, Dask LocalCluster(2 workers, 1 thread each)", t_das, w_das, t_ser_d, c_ser_d))
    print(f"  Dask: first call per worker (compiled core from the cache) {[round(v, 2) for v in warm.values()]} s "
          f"(before the timing); this process (client, scheduler, nannies) used {c_main:.1f} s CPU")
    for i, (k, comp, idle) in enumerate(stream):
        print(f"  Dask task stream, worker {i}: {k} tasks, compute {comp:.1f} s, idle between its tasks {idle:.2f} s")
    comp = sum(r[1] for r in stream)
    print(f"  cause: the workers' CPU is {w_das / c_ser_d:.2f} x the serial CPU (same work per chunk); the tasks' "
          f"compute wall {comp:.1f} s is {comp / w_das:.2f} x the workers' CPU (waiting for a core); idle "
          f"between tasks {sum(r[2] for r in stream):.2f} s")
    print(f"load average at end (1, 5, 15 min): {os.getloadavg()}")


if __name__ == "__main__":
    args = [int(a) for a in sys.argv[1:]]
    main(*args)
