"""Collect what the notebooks print, and compare two snapshots line by line.

A change that should leave the shipped results alone (a merge, a rename, a refactoring) is checked
by collecting the printed text of every numbered notebook's code cells (stdout and text results)
before and after it, and comparing the two.  Lines that report a time are left out of the
comparison.  Run from the repository root::

    python notebooks/printed_numbers.py collect notebooks build/before.json
    python notebooks/build.py --execute
    python notebooks/printed_numbers.py collect notebooks build/after.json
    python notebooks/printed_numbers.py compare build/before.json build/after.json

``compare`` prints, per notebook, the lines only in the first snapshot (``-``) and only in the
second (``+``), and exits 1 when there are any.  A line that left one notebook and appears in
another (a cell moved between notebooks) is listed as moved (``>``) and is not a difference.
"""
import json
import re
import sys
from pathlib import Path

import nbformat

TIMING = re.compile(r"\b\d+(\.\d+)?\s*(s|ms|µs)\b.*(took|time|in )|(took|time|elapsed|seconds)"
                    r"|\bin\s+\d+(\.\d+)?\s*(s|ms|µs)\b|, \d+(\.\d+)? s\)|: \d+(\.\d+)? s;", re.I)


def texts(nb):
    """The non-empty printed lines of a notebook's code cells, in order."""
    out = []
    for cell in nb.cells:
        if cell.cell_type != "code":
            continue
        for o in cell.get("outputs", []):
            if o.get("output_type") == "stream" and o.get("name") == "stdout":
                out.extend(o["text"].splitlines())
            elif o.get("output_type") in ("execute_result", "display_data"):
                t = o.get("data", {}).get("text/plain")
                if t and not t.startswith("<Figure") and "Widget" not in t:
                    out.extend(t.splitlines())
    return [l.rstrip() for l in out if l.strip()]


def collect(folder, dest):
    """Write ``{notebook name: lines}`` of the numbered notebooks in ``folder`` to ``dest`` (JSON)."""
    res = {p.name: texts(nbformat.read(p, as_version=4)) for p in sorted(Path(folder).glob("[0-9]*.ipynb"))}
    Path(dest).write_text(json.dumps(res, indent=1))


def compare(a, b):
    """Print the lines that differ between two snapshots; return their count (moved lines excluded)."""
    A, B = json.loads(Path(a).read_text()), json.loads(Path(b).read_text())
    names = sorted(set(A) | set(B))
    gone, new = {}, {}
    for name in names:
        la, lb = A.get(name, []), B.get(name, [])
        sa, sb = set(la), set(lb)
        gone[name] = [l for l in la if l not in sb and not TIMING.search(l)]
        new[name] = [l for l in lb if l not in sa and not TIMING.search(l)]
    arrived = {l: n for n in names for l in B.get(n, [])}
    left = {l for n in names for l in A.get(n, [])}
    bad = 0
    for name in names:
        moved = [l for l in gone[name] if l in arrived and arrived[l] != name]
        g = [l for l in gone[name] if l not in arrived or arrived[l] == name]
        n_ = [l for l in new[name] if l not in left]
        print(f"== {name}: {len(A.get(name, []))} -> {len(B.get(name, []))} lines; {len(g)} gone, {len(n_)} new, "
              f"{len(moved)} moved out")
        for l in moved[:40]:
            print(f"  > {arrived[l]}: " + l[:150])
        for l in g[:40]:
            print("  - " + l[:160])
        for l in n_[:40]:
            print("  + " + l[:160])
        bad += len(g) + len(n_)
    return bad


if __name__ == "__main__":
    if len(sys.argv) != 4 or sys.argv[1] not in ("collect", "compare"):
        sys.exit(__doc__)
    if sys.argv[1] == "collect":
        collect(sys.argv[2], sys.argv[3])
    else:
        sys.exit(1 if compare(sys.argv[2], sys.argv[3]) else 0)
