"""Emulator speed and accuracy: the Rosenbrock default against the RK4 reference, timed in one run.

Usage::

    python tests/benchmarks/bench_emulator.py            # every figure (about 5 minutes on 2 cores)
    python tests/benchmarks/bench_emulator.py --quick    # smaller accuracy and scenario runs
    python tests/benchmarks/bench_emulator.py --only accuracy,d_large

Figures (each with its baseline timed in the same run, ratios printed):

* ``d_large``: ``run_closed_loop(paper.D_LARGE.gains)``, 1560 gain sets, 10 s step, one process,
  ``method="rosenbrock"`` against ``method="rk4"``, each timed as the best of 3 calls; D'''s step ISE
  against RK4's, per gain set, beside RK4's own spread when its trajectory moves by 0.2 to about 220 nm (the
  ISE is taken on the quantised measurement), and the same at tighter Rosenbrock tolerances.
* ``accuracy``: 20 seeded open-loop runs of 10 s (piecewise-constant commands within +-10 V from
  mid-stroke, away from the stops, friction and valve lag on, no noise or quantisation) against
  ``scipy.integrate.solve_ivp`` (LSODA, rtol 1e-10) on the same right-hand side, ZOH per interval.
* ``scenarios``: 1560 gain sets x 16 scenarios in one serial batch against the per-scenario loop
  with ``method="rk4"``.
* ``long_run``: one open-loop run of 16 060 samples at Ts = 0.02 s (the HangingLoad record's
  length), after warm-up, against RK4.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.integrate import solve_ivp

import ehatools as eha
from ehatools import emulator
from timing import best_of  # tests/benchmarks/timing.py, beside this script

P = eha.EHAParams()
#: Rosenbrock tolerances (x_p [m], v_p [m/s], P_L [Pa]) tighter than emulator.ROSENBROCK_ATOL: the
#: trade-off between the D' speed-up and how closely its noisy step ISE follows RK4's
TIGHTER = ((3e-8, 3e-6, 1e9), (3e-9, 3e-7, 1e9), (3e-10, 3e-8, 1e9))


def _timed(fn, *args, **kw):
    t0 = time.perf_counter()
    out = fn(*args, **kw)
    return out, time.perf_counter() - t0


def bench_d_large():
    gains = eha.paper.D_LARGE.gains
    eha.run_closed_loop(gains[:2])                                    # load the compiled core
    t_ros, ros = best_of(lambda: eha.run_closed_loop(gains), 3)
    t_rk4, rk4 = best_of(lambda: eha.run_closed_loop(gains, method="rk4"), 3)
    rel = np.abs(ros.integrals.ise / rk4.integrals.ise - 1)
    print(f"d_large: D' x 10 s step, 1560 runs: rosenbrock {t_ros:.2f} s, rk4 {t_rk4:.2f} s (each the best of 3) "
          f"-> {t_rk4 / t_ros:.1f}x (target >= 10x)")
    print(f"  step ISE vs rk4, with noise and quantisation: max rel {rel.max():.2e}, median {np.median(rel):.1e}, "
          f"{int((rel > 1e-4).sum())} of {rel.size} sets > 1e-4; {int((np.abs(ros.y - rk4.y) > 0).any(axis=1).sum())} "
          f"sets with a flipped ADC code, max |dx_p| {np.abs(ros.x_p - rk4.x_p).max() * 1e4:.2f} um")
    for atol in TIGHTER:
        t_tight, tight = best_of(lambda: eha.run_closed_loop(gains, atol=atol), 3)
        rel_t = np.abs(tight.integrals.ise / rk4.integrals.ise - 1)
        print(f"  tighter atol={atol}: {t_tight:.2f} s -> {t_rk4 / t_tight:.1f}x rk4; {int((rel_t > 1e-4).sum())} of "
              f"{rel_t.size} sets > 1e-4 (max rel {rel_t.max():.2e}), max |dx_p| "
              f"{np.abs(tight.x_p - rk4.x_p).max() * 1e4:.3f} um")
    quiet = {"noise": False, "quantise": False}
    ros0 = eha.run_closed_loop(gains, effects=quiet)
    rk40 = eha.run_closed_loop(gains, effects=quiet, method="rk4")
    _ise_conditioning(gains, rk4, rk40)
    rel0 = np.abs(ros0.integrals.ise / rk40.integrals.ise - 1)
    print(f"  step ISE vs rk4, no noise or quantisation: max rel {rel0.max():.2e} (target <= 1e-4); "
          f"max |dx_p| {np.abs(ros0.x_p - rk40.x_p).max() * 1e4:.4f} um")


def _ise_conditioning(gains, rk4, rk4_quiet):
    """How far RK4's own noisy, quantised step ISE moves when its trajectory moves by nanometres.

    The ISE is taken on the measured (quantised) position, so a trajectory difference far below one
    ADC code can flip a code and change the gain set's ISE by more than 1e-4.  RK4 started with a
    small piston velocity v_p(0) (the reference and the operating point unchanged) shows how close
    to RK4's trajectory another integrator would have to stay; the move of x_p is measured without
    noise and quantisation.
    """
    quiet = {"noise": False, "quantise": False}
    lsb_um = P.lsb / (P.sensor_span / P.stroke) * 1e6
    for v0 in (1e-4, 1e-3, 1e-2, 1e-1):
        x0 = np.array([P.stroke / 2, v0, emulator.held_pressure(P), 0.0])
        moved = eha.run_closed_loop(gains, method="rk4", x0=x0)
        move_nm = np.abs(eha.run_closed_loop(gains, method="rk4", x0=x0, effects=quiet).x_p - rk4_quiet.x_p).max() * 1e7
        rel = np.abs(moved.integrals.ise / rk4.integrals.ise - 1)
        flipped = int((np.abs(moved.y - rk4.y) > 0).any(axis=1).sum())
        print(f"  conditioning: rk4 from v_p(0) = {v0:g} m/s (x_p moved by at most {move_nm:.3g} nm without noise; "
              f"one ADC code is {lsb_um:.2f} um): {int((rel > 1e-4).sum())} of {rel.size} sets > 1e-4 (max rel "
              f"{rel.max():.2e}), {flipped} sets with a flipped code")
    n_sub = 2 * emulator.substeps(P, 0.05)
    finer = eha.run_closed_loop(gains, method="rk4", n_sub=n_sub)
    move_nm = np.abs(eha.run_closed_loop(gains, method="rk4", n_sub=n_sub, effects=quiet).x_p - rk4_quiet.x_p).max() * 1e7
    rel = np.abs(finer.integrals.ise / rk4.integrals.ise - 1)
    print(f"  conditioning: rk4 with twice the substeps ({n_sub}; x_p moved by at most {move_nm:.3g} nm without noise): "
          f"{int((rel > 1e-4).sum())} of {rel.size} sets > 1e-4 (max rel {rel.max():.2e}), "
          f"{int((np.abs(finer.y - rk4.y) > 0).any(axis=1).sum())} sets with a flipped code")


def _commands(seed, n_samples, Ts):
    """Piecewise-constant commands within +-10 V, held 0.1-0.5 s, steered back towards mid-stroke."""
    rng = np.random.default_rng(seed)
    u = np.empty(n_samples)
    x, v_full = 0.0, P.rated_flow / P.area                 # crude position estimate [m], full-command speed
    k = 0
    while k < n_samples:
        hold = int(rng.integers(2, 11))
        level = rng.uniform(-10, 10)
        if abs(x) > 0.06 and np.sign(level) == np.sign(x):
            level = -level
        u[k:k + hold] = level
        x += level / 10 * v_full * hold * Ts
        k += hold
    return u


def _reference(u, Ts, x0):
    def f(t, s, uk):
        return emulator.rhs(s.reshape(4, 1), uk, 0.0, P).ravel()

    out = [np.array(x0, float)]
    for uk in u:
        sol = solve_ivp(f, (0.0, Ts), out[-1], method="LSODA", rtol=1e-10, atol=[1e-13, 1e-12, 1e-4, 1e-13],
                        args=(float(uk),))
        out.append(sol.y[:, -1])
    return np.array(out)


def bench_accuracy(n_runs=20, duration=10.0):
    Ts = 0.05
    n = int(round(duration / Ts))
    worst = []
    t_ref = 0.0
    seed = -1
    while len(worst) < n_runs:
        seed += 1
        u = _commands(seed, n, Ts)
        ref, dt = _timed(_reference, u, Ts, (P.stroke / 2, 0.0, 0.0, 0.0))
        t_ref += dt
        if ref[:, 0].min() < 0.01 or ref[:, 0].max() > P.stroke - 0.01:
            print(f"  seed {seed}: comes within 1 cm of a stop ({ref[:, 0].min():.3f}..{ref[:, 0].max():.3f} m), "
                  f"replaced by the next seed")
            continue
        run = emulator.run_open_loop(P, u, Ts, noise=False, quantise=False)
        rk4 = emulator.run_open_loop(P, u, Ts, noise=False, quantise=False, method="rk4")
        worst.append((np.abs(run.x_p - ref[:-1, 0]).max(), np.abs(rk4.x_p - ref[:-1, 0]).max()))
    w = np.array(worst) * 1e6
    print(f"accuracy: {len(w)} open-loop runs of {duration:g} s (seeds 0..{seed}) against LSODA (rtol 1e-10, {t_ref:.0f} s): "
          f"max |dx_p| rosenbrock {w[:, 0].max():.3f} um (median {np.median(w[:, 0]):.3f}), rk4 {w[:, 1].max():.3f} um "
          f"(target <= 1 um)")


def bench_scenarios(n_scenarios=16):
    gains = eha.paper.D_LARGE.gains
    scen = eha.sample_scenarios(n_scenarios, seed=1)
    batch, t_batch = _timed(eha.run_scenarios, gains, list(scen))
    t0 = time.perf_counter()
    loop = [eha.run_closed_loop(gains, params=s, method="rk4") for s in scen]
    t_loop = time.perf_counter() - t0
    ise = np.stack([r.integrals.ise for r in loop])
    rel = np.abs(batch.integrals.ise / ise - 1)
    print(f"scenarios: 1560 x {n_scenarios} scenarios, serial batch {t_batch:.2f} s, per-scenario rk4 loop "
          f"{t_loop:.2f} s -> {t_loop / t_batch:.1f}x (target >= 5x); ISE median rel diff {np.median(rel):.1e}")


def bench_long_run():
    Ts, n = 0.02, 16060
    u = 2.0 * np.sin(2 * np.pi * 0.2 * np.arange(n) * Ts)
    emulator.run_open_loop(P, u[:10], Ts)                                  # warm-up
    best, _ = best_of(lambda: emulator.run_open_loop(P, u, Ts), 3)
    _, t_rk4 = _timed(emulator.run_open_loop, P, u, Ts, method="rk4")
    print(f"long_run: one open-loop run of {n} samples at Ts = {Ts} s: rosenbrock {best * 1e3:.1f} ms "
          f"(best of 3; target <= 50 ms), rk4 {t_rk4:.1f} s -> {t_rk4 / best:.0f}x")


BENCHES = {"d_large": bench_d_large, "accuracy": bench_accuracy, "scenarios": bench_scenarios,
           "long_run": bench_long_run}


def main(argv=None):
    import os
    print(f"load average at the start: {os.getloadavg()[0]:.1f} (2 cores)")
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="5 accuracy runs, 4 scenarios")
    ap.add_argument("--only", default=",".join(BENCHES), help="comma-separated figures (%(default)s)")
    args = ap.parse_args(argv)
    for name in args.only.split(","):
        if args.quick and name == "accuracy":
            bench_accuracy(5)
        elif args.quick and name == "scenarios":
            bench_scenarios(4)
        else:
            BENCHES[name]()
    print(f"load average at the end: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
