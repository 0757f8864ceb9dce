"""Benchmark: ehatools.read_csv against plain pandas.read_csv on a 10^6-row file (issue 11, item 9).

Both read the same file in the same run; the ratio is ehatools / pandas (best of ``--repeat`` runs
each).  The baseline is ``pandas.read_csv(path, comment="#")`` -- pandas' C parser turning the
file into float columns, without any of ehatools' checks.  ehatools does the same parse and then
its checks: every cell numeric and finite, time strictly uniform (the first offending row named),
units and ``# key: value`` metadata kept.

The file is written into a temporary folder (never into data/).

    python tests/benchmarks/bench_read_csv.py            # 10^6 rows
    python tests/benchmarks/bench_read_csv.py --rows 100000 --repeat 3
"""

import argparse
from pathlib import Path
import tempfile

import numpy as np
import pandas as pd

from ehatools import read_csv
from timing import best_of  # tests/benchmarks/timing.py, beside this script


def write_file(path, rows, Ts=0.05, seed=0):
    rng = np.random.default_rng(seed)
    df = pd.DataFrame({"time [s]": np.arange(rows) * Ts, "u [V]": rng.standard_normal(rows),
                       "y [cm]": rng.standard_normal(rows).cumsum() * 0.01, "r [cm]": rng.standard_normal(rows)})
    with open(path, "w", encoding="utf-8") as fh:
        fh.write("# experiment: benchmark\n# seed: 0\n")
        df.to_csv(fh, index=False, float_format="%.6f")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=1_000_000)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "big.csv"
        write_file(path, a.rows)
        size = path.stat().st_size / 1e6
        t_pd, df = best_of(lambda: pd.read_csv(path, comment="#"), a.repeat)
        t_eha, d = best_of(lambda: read_csv(path), a.repeat)
    assert d.N == len(df) == a.rows
    np.testing.assert_array_equal(d.u, df["u [V]"].to_numpy())
    print(f"file: {a.rows} rows, {size:.1f} MB (best of {a.repeat})")
    print(f"pandas.read_csv   {t_pd:.3f} s")
    print(f"ehatools.read_csv {t_eha:.3f} s")
    print(f"ratio ehatools/pandas = {t_eha / t_pd:.2f} (target <= 2)")


if __name__ == "__main__":
    main()
