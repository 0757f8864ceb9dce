"""Calibration: speed and fits on HangingLoad (both splits, ARX221 in the same run), recovery on emulator records.

Usage::

    python tests/benchmarks/bench_calibrate.py              # every figure (a few minutes on 2 cores)
    python tests/benchmarks/bench_calibrate.py --only hanging_load
    python tests/benchmarks/bench_calibrate.py --only recovery --seeds 0,1,2

Figures:

* ``hanging_load``: ``eha.calibrate`` on data/HangingLoad.csv with the settings of
  examples/hanging_load.toml's ``[CALIBRATION]`` table, on the split 1-12000 / 12001-16060 and on the
  example's split 1-8000 / 8001-16060; wall time of each calibration (the target: <= 60 s on the
  estimation range 1-12000), the calibrated emulator's closed-loop validation fit and ARX221's
  (offset estimated, in the recorded loop, ``compare_closed_loop``) on the same split.
* ``recovery``: the shipped rig with known perturbed rated_flow, coulomb_friction, valve_offset
  and load_force (seeds), closed-loop multisine (Kp = 1 V/cm, 1500 samples, Ts = 0.05 s) and an
  open-loop record: estimate error, 95 % half-width, coverage and the identifiability flag of
  each parameter.
"""

from __future__ import annotations

import argparse
import sys
import time
import tomllib
import warnings
from pathlib import Path

import numpy as np

import ehatools as eha

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))
from test_calibration import FREE, record, truth  # noqa: E402  (the tests' records, one definition)


def hanging_load():
    cfg = tomllib.loads((ROOT / "examples" / "hanging_load.toml").read_text())
    cal_cfg = cfg["CALIBRATION"]
    cols = cfg["COLUMNS"]
    data = eha.load_record(ROOT / "data" / "HangingLoad.csv", columns=cols, position_unit=cfg["POSITION_UNIT"])
    params = eha.EHAParams(**cal_cfg.get("params", {}))
    bounds = {k: tuple(v) for k, v in cal_cfg.get("bounds", {}).items()}
    ctrl = dict(cfg["CONTROLLER"])
    for est, val in (((1, 12000), (12001, 16060)), ((1, 8000), (8001, 16060))):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", eha.ControllerMismatchWarning)
            idn = eha.identify(data, tuple(cfg["ORDERS"]), est, val, offset="estimate")
            arx_fit = eha.compare_closed_loop(idn, eha.sample_range(data, val), ctrl, reference="column 1").fit
        t0 = time.perf_counter()
        with warnings.catch_warnings(record=True) as w:
            warnings.simplefilter("always", eha.calibration.CalibrationWarning)
            cal = eha.calibrate(data, params=params, free=tuple(cal_cfg["free"]), bounds=bounds, controller=ctrl,
                                estimation=est, validation=val, reference="column 1")
        wall = time.perf_counter() - t0
        print(f"HangingLoad {est[0]}-{est[1]} / {val[0]}-{val[1]}: calibration {wall:.1f} s "
              f"({cal.n_evaluations} simulations, converged {cal.converged}); estimation fit {cal.fit:.2f} %; "
              f"calibrated emulator: closed-loop validation fit {cal.validation_fit:.2f} %; "
              f"ARX221 (same run): {arx_fit:.2f} %" + "".join(f"\n  warning: {x.message}" for x in w))
        print("  " + cal.summary().replace("\n", "\n  "))


def recovery(seeds, N):
    for loop in ("closed", "open"):
        for seed in seeds:
            pt = truth(seed)
            d = record(pt, loop, seed, N=N)
            t0 = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", eha.calibration.CalibrationWarning)
                cal = eha.calibrate(d, free=FREE, controller={"Kp": 1.0} if loop == "closed" else None)
            print(f"recovery, {loop} loop, seed {seed}, {N} samples: {time.perf_counter() - t0:.1f} s, "
                  f"converged {cal.converged}, fit {cal.fit:.2f} %")
            for k in FREE:
                tv, e = getattr(pt, k), cal.estimates[k]
                lo, hi = cal.ci95[k]
                hw = 0.5 * (hi - lo)
                err = f"{e - tv:+.4f} V" if k == "valve_offset" else f"{100 * (e - tv) / tv:+.2f} %"
                w = f"+-{hw:.4f} V" if k == "valve_offset" else f"+-{100 * hw / abs(e):.3g} %"
                print(f"  {k:17s} true {tv:10.5g}  estimate {e:10.5g}  error {err:>9s}  95 % {w:>10s}  "
                      f"covers {lo <= tv <= hi}  identifiable {cal.identifiable[k]}")
            rho = cal.correlation.loc["rated_flow", "coulomb_friction"]
            print(f"  corr(rated_flow, coulomb_friction) = {rho:+.3f}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", default="hanging_load,recovery")
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--samples", type=int, default=1500)
    a = ap.parse_args(argv)
    only = a.only.split(",")
    if "hanging_load" in only:
        hanging_load()
    if "recovery" in only:
        recovery([int(s) for s in a.seeds.split(",")], a.samples)


if __name__ == "__main__":
    main()
