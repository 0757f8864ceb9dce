"""Check that the notebooks print the same numbers from a binary copy of a record as from its CSV.

Writes a MAT-file copy of ``data/HangingLoad.csv`` (variables ``t``, ``r``, ``y``, ``u``) to a temporary
folder, runs notebooks 01 and 02 with ``examples/hanging_load.toml`` on the CSV and on the copy, and
compares the text outputs of every cell marked ``# NBVAL_CHECK_OUTPUT``.  The CSV itself is only read.

    python tests/check_binary_copy.py            # exit status 0: identical outputs; 1: a difference

It runs the notebooks in ``notebooks/`` as built (``python notebooks/build.py``); ``.ci/run`` calls it
after the main job.  It takes about a minute on two cores (four notebook runs), so it is not a pytest test.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = ("01_identification", "02_validation")
MAT_COLUMNS = {"time": "t", "reference": "r", "output": "y", "input": "u"}


def write_mat_copy(folder):
    """``data/HangingLoad.csv`` as a MAT-file v5 in ``folder``; its path."""
    import pandas as pd
    import scipy.io as sio

    t, r, y, u = pd.read_csv(ROOT / "data" / "HangingLoad.csv", header=None).to_numpy().T
    path = Path(folder) / "HangingLoad.mat"
    sio.savemat(path, {"t": t, "r": r, "y": y, "u": u})
    return path


def checked_outputs(executed):
    """{cell index: printed text} of the cells marked ``# NBVAL_CHECK_OUTPUT`` of an executed notebook (stdout,
    results and errors; not stderr, whose warnings name the kernel's temporary files)."""
    import nbformat

    nb = nbformat.read(executed, as_version=4)
    out = {}
    for i, cell in enumerate(nb.cells):
        if cell.cell_type == "code" and "# NBVAL_CHECK_OUTPUT" in cell.source:
            texts = []
            for o in cell.outputs:
                if o.output_type == "stream" and o.name == "stdout":   # stderr holds the kernel's temp paths
                    texts.append(o.text)
                elif "data" in o and "text/plain" in o.data:
                    texts.append(o.data["text/plain"])
                elif o.output_type == "error":
                    texts.append(f"{o.ename}: {o.evalue}")
            out[i] = "".join(texts)
    return out


def main() -> int:
    from ehatools.notebook.parameters import read_params
    from ehatools.notebook.runner import run_workbook

    start = time.perf_counter()
    paths = [ROOT / "notebooks" / f"{name}.ipynb" for name in NOTEBOOKS]
    base = read_params(ROOT / "examples" / "hanging_load.toml")
    with tempfile.TemporaryDirectory() as tmp:
        mat = write_mat_copy(tmp)
        results = {}
        for label, extra in (("csv", {}), ("mat", {"RECORD": str(mat), "COLUMNS": MAT_COLUMNS})):
            runs = run_workbook(Path(tmp) / label, paths, jobs=2, parameters={**base, **extra})
            failed = [r for r in runs if r.error]
            if failed:
                print(f"{label}: {failed[0].path.name} FAILED: {failed[0].error}")
                return 1
            results[label] = {r.source.name: checked_outputs(r.executed) for r in runs}
    bad = 0
    for name, cells in results["csv"].items():
        for i, text in cells.items():
            other = results["mat"][name].get(i)
            if other != text:
                bad += 1
                print(f"{name} cell {i}: the MAT copy prints\n{other}\n-- the CSV prints\n{text}")
    n = sum(len(c) for c in results["csv"].values())
    print(f"{n} checked cells of {', '.join(NOTEBOOKS)}: {n - bad} identical, {bad} different "
          f"(MAT copy vs CSV; {time.perf_counter() - start:.0f} s)")
    return 1 if bad or n == 0 else 0


if __name__ == "__main__":
    sys.exit(main())
