"""Benchmark: the batched rig loop over D' (1560 gain sets) vs a per-configuration solve_ivp loop.

Run ``python tests/benchmarks/bench_rig.py [n_baseline]``.  Both run in the same
process: a unit step (1 cm) from mid-stroke, 10 s (200 samples of Ts = 0.05 s),
all effects on (sensor noise, quantisation, saturation, friction, valve lag).

* batch: :func:`ehatools.emulated_loop.run_closed_loop` on all of ``paper.D_LARGE`` at
  once (RK4 substeps on (4, 1560) state arrays);
* baseline: the naive loop, one configuration at a time, the same PIDBank,
  sensor and DAC, and ``scipy.integrate.solve_ivp`` (LSODA, rtol 1e-6,
  atol 1e-9 m ...) per sample interval.  A sample of ``n_baseline``
  configurations (default 4, spread over D') is timed and scaled to 1560.

Prints both times, the ratio and the largest ISE difference on the sample.
"""

import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

from ehatools import paper
from ehatools.emulator import rhs
from ehatools.params import EHAParams
from ehatools.measurement import dac, sensor
from ehatools.pid import PIDBank
from ehatools.emulated_loop import run_closed_loop

__all__ = []


def baseline_ise(gains, params=EHAParams(), Ts=0.05, duration=10.0, seed=0):
    """ISE [cm^2 s] of one gain set by the per-sample solve_ivp loop."""
    nt = int(round(duration / Ts))
    rng = np.random.default_rng(seed)
    bank = PIDBank([gains], Ts, u_limits=(-params.u_max, params.u_max))
    f = lambda t, x, uk: rhs(x.reshape(4, 1), uk, 0.0, params).ravel()
    x = np.array([params.stroke / 2, 0.0, 0.0, 0.0])
    op = x[0] * 100
    ise = 0.0
    for _ in range(nt):
        y = sensor(x[:1], params, rng, common_noise=True)[0] - op
        e = 1.0 - y
        ise += e * e * Ts
        u = dac(bank.step([e]), params)[0]
        x = solve_ivp(f, (0.0, Ts), x, method="LSODA", rtol=1e-6,
                      atol=[1e-9, 1e-7, 1.0, 1e-9], args=(u,)).y[:, -1]
    return ise


def main(n_baseline=4):
    gains = paper.D_LARGE.gains
    run_closed_loop(gains[:2], duration=0.5)                     # warm-up (caches, imports)
    t0 = time.perf_counter()
    res = run_closed_loop(gains, reference="step", amplitude=1.0, duration=10.0)
    t_batch = time.perf_counter() - t0
    idx = np.linspace(0, len(gains) - 1, n_baseline).round().astype(int)
    t0 = time.perf_counter()
    ise_base = np.array([baseline_ise(gains[i]) for i in idx])
    t_sample = time.perf_counter() - t0
    t_base = t_sample / n_baseline * len(gains)
    print(f"configurations: {len(gains)}, 10 s each (200 samples), step 1 cm, all effects on")
    print(f"batch  run_closed_loop        : {t_batch:8.2f} s")
    print(f"baseline solve_ivp per sample : {t_base:8.1f} s  (measured {t_sample:.1f} s on {n_baseline} configurations, scaled)")
    print(f"speed-up                      : {t_base / t_batch:8.0f} x")
    print(f"largest |ISE batch - ISE baseline| on the sample: {np.abs(res.ise[idx] - ise_base).max():.2e} cm^2 s "
          f"(ISE {res.ise[idx].min():.4f}..{res.ise[idx].max():.4f})")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 4)
