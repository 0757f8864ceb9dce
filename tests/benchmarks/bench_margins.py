"""Benchmark: ehatools.margins on D' (1560 gain sets) vs a per-configuration python-control loop.

Run ``python tests/benchmarks/bench_margins.py [n_baseline]``.  Both run in the same process on
eq. (18), backward-difference derivative:

* batch: :func:`ehatools.margins.loop_margins` on all of ``paper.D_LARGE`` at once (Ms, Mt, gain and
  phase margins with their crossovers, noise gain), best of 21 runs (the machine is shared);
* baseline: per configuration, ``ct.stability_margins(L)`` (gain/phase margins, polynomial
  method) plus ``ct.frequency_response`` of S and T on the same number of frequencies for Ms and
  Mt, and the noise gain from ``ct.impulse_response`` of -C/(1+CP) -- the loop a user would
  write.  ``n_baseline`` configurations (default 100, spread over D') are timed and scaled to 1560.

Prints both times, the ratio and the largest relative differences on the sample.
"""

import sys
import time
import warnings

import control as ct
import numpy as np

from ehatools import paper
from ehatools.margins import frequency_grid, loop_margins
from ehatools.pid import PID

__all__ = []


def baseline(P, gains, w):
    """(Ms, Mt, gm, pm, noise) of one gain set with python-control."""
    C = PID(*gains, P.dt).to_tf()
    L = C * P
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gm, pm, _, _, _, _ = ct.stability_margins(L)
    S = ct.feedback(1, L)
    T = ct.feedback(L, 1)
    Ms = np.abs(ct.frequency_response(S, w).complex).max()
    Mt = np.abs(ct.frequency_response(T, w).complex).max()
    _, h = ct.impulse_response(-ct.feedback(C, P), T=np.arange(2000) * P.dt)
    return Ms, Mt, gm, pm, np.sqrt(np.sum((np.ravel(h) * P.dt) ** 2))


def main(n_baseline=100):
    P = paper.eq18_tf()
    g = paper.D_LARGE.gains
    loop_margins(P, g)
    times = []
    for _ in range(21):
        t0 = time.perf_counter()
        m = loop_margins(P, g)
        times.append(time.perf_counter() - t0)
    t_batch = min(times)
    idx = np.linspace(0, len(g) - 1, n_baseline).round().astype(int)
    w = frequency_grid(P.dt)
    t0 = time.perf_counter()
    ref = np.array([baseline(P, g[i], w) for i in idx])
    t_base = (time.perf_counter() - t0) * len(g) / n_baseline
    rel = lambda a, b: np.max(np.abs(a - b) / np.abs(b))
    print(f"margins on D' (1560 gain sets), eq. (18): {t_batch * 1e3:.1f} ms (best of 21; median "
          f"{np.median(times) * 1e3:.1f} ms)")
    print(f"python-control loop ({n_baseline} timed, scaled to 1560): {t_base:.2f} s")
    print(f"ratio: {t_base / t_batch:.0f}x")
    print(f"max rel. difference on the sample: Ms {rel(m.Ms[idx], ref[:, 0]):.1e} (baseline on the grid only), "
          f"Mt {rel(m.Mt[idx], ref[:, 1]):.1e}, PM {rel(m.phase_margin[idx], ref[:, 3]):.1e}, "
          f"noise gain {rel(m.noise_gain[idx], ref[:, 4]):.1e}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 100)
