"""The numbers the guide quotes, read from committed files at build time, never retyped.

Each entry of :data:`QUOTES` names a committed file (a notebook, whose outputs are searched, or a
benchmark result file) and a regular expression whose first group is the number. ``docs/conf.py``
passes :func:`substitutions` to MyST, so a guide page writes ``{{ nb01_loss }}`` and the site shows
what the committed file says. A quote that no longer matches stops the build (and
``tests/test_docs.py``) with the file and the pattern, instead of showing a stale number.

Generated fragments (the tuner benchmark's table, built from its CSVs) are written by
:func:`write_fragments` into ``docs/_quoted/`` (not committed) and included by the guide.
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

__all__ = ["REPO", "QUOTES", "FRAGMENT_QUOTES", "TUNER_TABLE_FILES", "source_text", "quote", "substitutions", "fragments", "write_fragments"]

REPO = Path(__file__).resolve().parent.parent

_NB = "notebooks/{}.ipynb"
N01, N02, N03, N04 = (_NB.format(n) for n in ("01_identification", "02_validation", "03_design_space_sweep",
                                               "04_rbf_metamodel"))
N05, N06 = _NB.format("05_simulation_vs_experiment"), _NB.format("06_constrained_design")
N07, N09 = _NB.format("07_tuning_in_few_experiments"), _NB.format("09_twin_calibration")
BT = "tests/benchmarks/results/bench_tuners.log"
HL = "tests/benchmarks/results/workbook_hanging_load.txt"
NUM = r"(-?[0-9][0-9.e+-]*)"

#: key -> (file relative to the repository root, regex whose first group is the quoted text)
QUOTES = {
    # notebook 01: the identified ARX331 and MATLAB's dryer
    "nb01_A": (N01, r"A\(q\) = (1 - 0\.4\S* q\^-1 [^\n]*)"),
    "nb01_B": (N01, r"B\(q\) = (0\.09\S* q\^-1 [^\n]*)"),
    "nb01_loss": (N01, r"Loss function " + NUM + r" and FPE"),
    "nb01_fpe": (N01, r"Loss function \S+ and FPE " + NUM),
    "nb01_dryer_loss": (N01, r"\nloss\s+" + NUM),
    "nb01_dryer_fpe": (N01, r"\nFPE\s+" + NUM),
    # notebook 02: validation
    "nb02_fit": (N02, r"fit, initial condition estimated:\s+" + NUM),
    "nb02_fit_zero": (N02, r"fit, zero initial condition:\s+" + NUM),
    "nb02_fit_means_removed": (N02, r"fit with the means removed:\s+" + NUM),
    "nb02_poles": (N02, r"poles \(z != 0\)\s+(\S+, \S+, \S+)\s*\n"),
    "nb02_poles_eq18": (N02, r"paper eq\. \(18\)\s*\npoles \(z != 0\)\s+(\S+, \S+, \S+)\s*\n"),
    # notebook 04: the picks of the metamodels and brute force, and their regret
    "nb04_pick_step": (N04, r"\n2\s+identified ARX331\s+step\s+brute force on D'\s+(\S+\s+\S+\s+\S+)"),
    "nb04_pick_sine_paper": (N04, r"\n4\s+identified ARX331\s+sine\s+paper settings\s+(\S+\s+\S+\s+\S+)"),
    "nb04_pick_sine_scaled": (N04, r"\n5\s+identified ARX331\s+sine\s+scaled default\s+(\S+\s+\S+\s+\S+)"),
    "nb04_regret_table2": (N04, r"regret \[%\]\s*\n(?:.*\n){3}3\s+\S+\s+(\S+)"),
    "nb04_regret_table2_eq18": (N04, r"regret \[%\]\s*\n(?:.*\n){11}11\s+\S+\s+(\S+)"),
    "nb04_regret_scaled_sine": (N04, r"regret \[%\]\s*\n(?:.*\n){5}5\s+\S+\s+(\S+)"),
    # notebook 03: Table 1's counts and the overshoot over D'
    "nb03_D": (N03, r"D \(Table 1\)\s+" + NUM + r" configurations"),
    "nb03_D_large": (N03, r"D' \(Table 1\)\s+" + NUM + r" configurations"),
    "nb03_overshoot": (N03, r"overshoot ([0-9.]+\.\.[0-9.]+) % for"),
    # notebook 05: eq. (18) read back, and simulation against the emulator
    "nb09_eq18_gain": (N09, r"eq\. \(18\): velocity gain " + NUM),
    "nb09_eq18_pair": (N09, r"eq\. \(18\): velocity gain \S+ cm/\(s V\), pair " + NUM + " Hz"),
    "nb09_flow": (N09, r"flow at full command " + NUM + " L/min"),
    "nb09_flow10": (N09, r"flow at full command \S+ L/min, i\.e\. " + NUM + " L/min at 10 bar"),
    "nb09_mass": (N09, r"needs m = " + NUM + " t"),
    "nb09_beta": (N09, r"or beta_e = " + NUM + " MPa"),
    "nb09_pinned_fit": (N09, r"emulator, pair pinned\s+\S+\s+\S+\s+\S+\s+\S+\s+" + NUM),
    "nb09_free_fit": (N09, r"emulator, free\s+\S+\s+\S+\s+\S+\s+\S+\s+" + NUM),
    "nb09_pinned_gain": (N09, r"emulator, pair pinned\s+" + NUM),
    "nb09_free_gain": (N09, r"emulator, free\s+" + NUM),
    "nb09_load_pressure": (N09, r"then " + NUM + " bar of load pressure"),
    "nb09_valve_tau": (N09, r"valve_tau: " + NUM + " s"),
    "nb05_agree_step": (N05, r"step: all effects " + NUM + " %"),
    "nb05_agree_sine": (N05, r"sine: all effects " + NUM + " %"),
    # notebook 06: the constrained optimum on the wide box
    "nb06_n": (N06, NUM + r" gain sets; stable"),
    "nb06_feasible": (N06, r"feasible " + NUM + "%"),
    "nb06_gains": (N06, r"constrained optimum: (Kp = [^,]+, Ki = [^,]+, Kd = [^,]+ V s/cm)"),
    "nb06_ise": (N06, r"constrained optimum: Kp[^\n]*step ISE " + NUM),
    "nb06_unc_ms": (N06, r"unconstrained best of the grid:[^\n]*Ms " + NUM),
    "nb06_unc_overshoot": (N06, r"unconstrained best of the grid:[^\n]*overshoot " + NUM + " %"),
    # notebook 07: tuning in few experiments on the shipped emulator, and the peers on the model
    "nb07_gains": (N07, r"recommended \(Kp, Ki, Kd\): \[([^\]]+)\]"),
    "nb07_ise": (N07, r"shipped emulator step ISE: tune_adaptive " + NUM),
    "nb07_ise_table2": (N07, r"Table 2's gains " + NUM + " cm² s \\(ratio"),
    "nb07_unstable": (N07, r"trials unstable on the identified model: " + NUM),
    "nb07_breaking": (N07, r"constraint-breaking trials: " + NUM),
    "nb07_steps_evals": (N07, r"Steps 1-7 on the shipped emulator: " + NUM + " evaluations"),
    "nb07_steps_gains": (N07, r"Steps 1-7 on the shipped emulator: [^\n]*at \[([^\]]+)\]"),
    "nb07_steps_ise": (N07, r"Steps 1-7 on the shipped emulator: [^\n]*best feasible ISE " + NUM),
    "nb07_regrets": (N07, r"(median regret against J\* on the identified model[^\n]*\n(?:  [^\n]*\n)+)"),
    # the tuner benchmark's first run (tests/benchmarks/bench_tuners.py, 20 seeds)
    "bt_a_J": (BT, r"\[a\] ground truth (J\* = \S+ cm² s at \(Kp, Ki, Kd\) = \[[^\]]+\])"),
    "bt_b_J": (BT, r"\[b\] ground truth (J\* = \S+ cm² s at \(Kp, Ki, Kd\) = \[[^\]]+\])"),
    "bt_c_J": (BT, r"\[c\] ground truth (J\* = \S+ cm² s at \(Kp, Ki, Kd\) = \[[^\]]+\])"),
    "bt_a_feasible": (BT, r"\[a\] ground truth [^\n]*feasible share of the grid " + NUM + " %"),
    # the whole workbook on data/HangingLoad.csv (tests/benchmarks/workbook_record.py examples/hanging_load.toml)
    "hl_u0": (HL, r"input level u0 = " + NUM + " command unit"),
    "hl_open_fit": (HL, r"===== 02_validation[\s\S]*?fit, initial condition estimated:\s+" + NUM),
    "hl_means_removed": (HL, r"fit with the means removed:\s+" + NUM),
    "hl_closed_fit": (HL, r"closed-loop fit:\s+" + NUM),
    "hl_command_fit": (HL, r"controller check: C\(r - y\) fits the recorded command by " + NUM),
    "hl_command_rms": (HL, r"controller check: [^\n]*RMS mismatch " + NUM),
    "hl_p_law": (HL, r"the recorded command as a P law: (u = [^\n]*?) command unit[ \n]"),
    "hl_nb06_feasible": (HL, r"===== 06_constrained_design[\s\S]*?gain sets; stable \S+; feasible " + NUM + "%"),
    "hl_nb06_gains": (HL, r"===== 06_constrained_design[\s\S]*?constrained optimum: (Kp = [^,]+, Ki = [^,]+, "
                          r"Kd = [^,]+ s/cm), step ISE"),
    "hl_nb06_ise": (HL, r"===== 06_constrained_design[\s\S]*?constrained optimum: Kp[^\n]*step ISE " + NUM),
    "hl_table2_ise": (HL, r"Table 2 sine \(paper\): model ISE " + NUM),
    "hl_table2_ms": (HL, r"Table 2 sine \(paper\): model ISE \S+, Ms " + NUM),
    "hl_opt_emu_ise": (HL, r"constrained optimum: model ISE [^\n]*emulator ISE " + NUM),
    "hl_opt_emu_overshoot": (HL, r"constrained optimum: model ISE [^\n]*overshoot " + NUM + " %"),
    "hl_opt_emu_peak": (HL, r"constrained optimum: model ISE [^\n]*peak \|u\| " + NUM),
    "hl_table2_emu_ise": (HL, r"Table 2 sine \(paper\): model ISE [^\n]*emulator ISE " + NUM),
    "hl_table2_emu_overshoot": (HL, r"Table 2 sine \(paper\): model ISE [^\n]*overshoot " + NUM + " %"),
    "hl_nb07_gains": (HL, r"recommended \(Kp, Ki, Kd\): \[([^\]]+)\]"),
    "hl_nb07_observed": (HL, r"===== 07[\s\S]*?observed (ISE [^\n]*)\n"),
    "hl_nb07_unstable": (HL, r"===== 07[\s\S]*?trials unstable on the identified model: " + NUM),
    "hl_nb07_breaking": (HL, r"===== 07[\s\S]*?constraint-breaking trials: " + NUM),
    "hl_steps_evals": (HL, r"Steps 1-7 on the calibrated emulator: " + NUM + " evaluations"),
    "hl_steps_ise": (HL, r"Steps 1-7 on the calibrated emulator: [^\n]*best feasible ISE " + NUM),
    "hl_nb08_feasible": (HL, r"feasible on the nominal twin: " + NUM + "%"),
    "hl_nb08_median_opt": (HL, r"nominal-optimal  nominal ISE [^\n]*median ISE " + NUM),
    "hl_nb08_median_t2": (HL, r"Table 2 \(sine\)   nominal ISE [^\n]*median ISE " + NUM),
    "hl_nb08_over_opt": (HL, r"nominal-optimal  nominal ISE [^\n]*breaks overshoot <= 5 %: " + NUM + "%"),
    "hl_nb08_over_t2": (HL, r"Table 2 \(sine\)   nominal ISE [^\n]*breaks overshoot <= 5 %: " + NUM + "%"),
    "hl_nb08_supply": (HL, r"supply_pressure   nominal-optimal\s+\+?" + NUM + " %"),
    "hl_nb08_leakage": (HL, r"leakage           nominal-optimal\s+\+?" + NUM + " %"),
    "hl_cal_val": (HL, r"calibrated emulator: closed-loop validation fit " + NUM),
    "hl_cal_arx": (HL, r"ARX model on the same split: closed-loop validation fit " + NUM),
    "hl_cal_est": (HL, r"calibrated emulator \(closed-loop record, 5 free[^\n]*estimation fit " + NUM),
    "hl_cal_corr": (HL, r"load_force: [^\n]*[Cc]orrelated " + NUM + " with valve_offset"),
    "hl_agree": (HL, r"WARNING: simulation and calibrated emulator agree by only " + NUM + " %"),
}


#: The tuner benchmark's table: the result CSVs of the commands its page lists, in order (a row of an earlier
#: file wins: the (c) rows of the run up to n = 100 and Steps 1-7 with a noise draw per experiment, then skopt,
#: then the first run). Named, not found by age: a fresh clone's files all have the checkout's time.
TUNER_TABLE_FILES = ("bench_tuners_c100.csv", "bench_tuners_c_steps.csv", "bench_tuners_skopt.csv",
                     "bench_tuners.csv")

#: quotes used by :func:`fragments` (a literal block of several lines), not as ``{{ key }}``
FRAGMENT_QUOTES = ("nb07_regrets",)


def source_text(path: str) -> str:
    """The searchable text of a committed file: a notebook's outputs (streams and plain text), or a file's
    text.

    Parameters
    ----------
    path : str
        Relative to the repository root.

    Returns
    -------
    str
        The text.

    Raises
    ------
    ValueError
        If the file is missing.
    """
    file = REPO / path
    if not file.is_file():
        raise ValueError(f"quoted source {path} does not exist")
    if file.suffix != ".ipynb":
        return file.read_text(encoding="utf-8")
    parts = []
    for cell in json.loads(file.read_text(encoding="utf-8"))["cells"]:
        for out in cell.get("outputs", []):
            text = out.get("text") if out.get("output_type") == "stream" else out.get("data", {}).get("text/plain")
            if text:
                parts.append("".join(text) if isinstance(text, list) else text)
    return "\n".join(parts)


_CACHE: dict[str, str] = {}


def quote(key: str) -> str:
    """The text quoted under ``key``, read from its file.

    Parameters
    ----------
    key : str
        A key of :data:`QUOTES`.

    Returns
    -------
    str
        The pattern's first group in the file's text.

    Raises
    ------
    ValueError
        If the key is unknown, the file is missing or the pattern no longer matches.
    """
    if key not in QUOTES:
        raise ValueError(f"no quote named {key!r} in docs/quoted.py")
    path, pattern = QUOTES[key]
    if path not in _CACHE:
        _CACHE[path] = source_text(path)
    hit = re.search(pattern, _CACHE[path])
    if hit is None:
        raise ValueError(f"quote {key!r}: {pattern!r} no longer matches {path}; update the page or the pattern")
    return hit.group(1)


def substitutions() -> dict[str, str]:
    """Every quote, for MyST's substitutions.

    Returns
    -------
    dict
        key -> quoted text.
    """
    return {key: quote(key) for key in QUOTES}


def _bench_tuners():
    import importlib.util

    path = REPO / "tests" / "benchmarks" / "bench_tuners.py"
    spec = importlib.util.spec_from_file_location("bench_tuners", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("bench_tuners", module)
    spec.loader.exec_module(module)
    return module


def fragments() -> dict[str, str]:
    """Generated fragments of the guide, from committed benchmark results.

    Returns
    -------
    dict
        file name -> Markdown: ``bench_tuners_table.md``, the tuner benchmark's table from the CSVs
        of :data:`TUNER_TABLE_FILES` in ``tests/benchmarks/results/``; ``nb07_regrets.txt``, notebook 07's regret lines (a quote of
        several lines, for a literal block).
    """
    results = REPO / "tests" / "benchmarks" / "results"
    table = _bench_tuners().markdown_table([str(results / name) for name in TUNER_TABLE_FILES])
    return {"bench_tuners_table.md": table + "\n",
            **{f"{key}.txt": quote(key) for key in FRAGMENT_QUOTES}}


def write_fragments(outdir: Path | str) -> None:
    """Write :func:`fragments` into ``outdir`` (a file whose text is unchanged is not rewritten).

    Parameters
    ----------
    outdir : str or Path
        The fragments' folder (``docs/_quoted``).
    """
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    for name, text in fragments().items():
        file = outdir / name
        if not file.is_file() or file.read_text(encoding="utf-8") != text:
            file.write_text(text, encoding="utf-8")
