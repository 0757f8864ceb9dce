"""The identification experiment that makes ``data/eha_multisine.csv``.

As on the paper's rig, the piston is held around mid-stroke by a stabilising
proportional loop (the plant integrates, so open-loop data would drift into a
stop), and the reference carries a multisine:

    r(t) = r0 + a * sum_i sin(2 pi f_i t + phi_i)          [cm]
    u_k  = dac(K_stab (r_k - y_k))                          [V]

with the phases ``phi_i`` drawn uniformly from [0, 2 pi); the phases and the
sensor noise use the two children of ``numpy.random.SeedSequence(seed).spawn(2)``.  The record keeps the command actually
applied to the valve (after saturation and DAC quantisation), the measured
position and the reference.  The emulator is :mod:`ehatools.emulator`.

Regenerate the shipped file with::

    python -m ehatools.experiment --out build/eha_multisine.csv

which writes ``build/eha_multisine.csv`` (the default ``--out``) and its JSON
sidecar, byte for byte identical to ``data/eha_multisine.csv`` and
``data/eha_multisine.json`` (the test suite checks it; compare them with
``cmp``).  The command refuses to overwrite an existing file unless ``--force``
is given, and it never writes into the package's own ``data/`` folder, which
holds the shipped originals, unless a maintainer passes
``--maintainer-overwrite-data`` (which also allows overwriting them there).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field, fields
import json
from pathlib import Path
import sys

import numpy as np

from ._checks import integer, positive_ts
from .defaults import TS
from .emulator import EmulatorRun, run_loop
from .measurement import M_TO_CM
from .params import EHAParams

__all__ = ["MultisineDesign", "Experiment", "multisine", "identification_experiment", "format_csv",
           "write_experiment", "main", "REGENERATE", "DATA_DIR"]

REGENERATE = "python -m ehatools.experiment --out build/eha_multisine.csv"
#: The experiment's integrator: the shipped record was made with the RK4 reference and regenerates
#: byte for byte with it.
METHOD = "rk4"
#: Provenance written to the JSON sidecar only, so that the CSV of the shipped record stays as it was made.
SIDECAR_ONLY_KEYS = ("integrator",)
#: Rig fields listed in the CSV header only when they differ from their neutral default (the paper's rig
#: has no load force, no null offset and commands in valve volts); the sidecar lists every field.
SIDECAR_ONLY_FIELDS = ("load_force", "valve_offset", "command_gain")
DATA_DIR = Path(__file__).resolve().parent.parent / "data"   # the shipped originals
_FREQS = (0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.7, 1.0, 1.3, 1.6, 2.0)


@dataclass(frozen=True)
class MultisineDesign:
    """Settings of the identification experiment.

    Attributes
    ----------
    frequencies : tuple of float
        Multisine frequencies [Hz] (0.05-2 Hz, all multiples of 0.05 Hz, so the
        signal has a period of 20 s and the 100 s record holds 5 periods).
    amplitude : float
        Amplitude of each sine [cm].
    k_stab : float
        Gain of the stabilising P loop [V/cm].
    n_samples : int
        Record length [samples].
    Ts : float
        Sample interval [s].
    offset : float or None
        Operating point r0 [cm]; None means mid-stroke.
    seed : int
        Seed of the phases and of the sensor noise.
    """

    frequencies: tuple = _FREQS
    amplitude: float = 1.5
    k_stab: float = 1.0
    n_samples: int = 2000
    Ts: float = TS
    offset: float | None = None
    seed: int = 0

    def __post_init__(self):
        positive_ts(self.Ts, "MultisineDesign.Ts")
        f = np.asarray(self.frequencies, dtype=float)
        if f.ndim != 1 or f.size == 0 or np.any(f <= 0) or np.any(f >= 0.5 / self.Ts):
            raise ValueError(f"MultisineDesign.frequencies must be in (0, Nyquist) Hz, got {self.frequencies}")
        for name in ("amplitude", "k_stab"):
            if not getattr(self, name) > 0:
                raise ValueError(f"MultisineDesign.{name} must be > 0, got {getattr(self, name)!r}")
        integer(self.n_samples, "MultisineDesign.n_samples", minimum=2)


def multisine(t, frequencies, amplitude, seed=0):
    """Sum of sines with seeded random phases.

    Parameters
    ----------
    t : array_like
        Time [s].
    frequencies : sequence of float
        Frequencies [Hz].
    amplitude : float
        Amplitude of each component [same unit as the result].
    seed : int or numpy.random.SeedSequence
        Seed of the phases (uniform on [0, 2 pi)).

    Returns
    -------
    numpy.ndarray
        The signal at ``t``.
    """
    f = np.asarray(frequencies, dtype=float)
    phases = np.random.default_rng(seed).uniform(0.0, 2 * np.pi, f.size)
    t = np.asarray(t, dtype=float)
    return amplitude * np.sin(2 * np.pi * f[:, None] * t[None, :] + phases[:, None]).sum(axis=0)


@dataclass(frozen=True)
class Experiment:
    """Result of :func:`identification_experiment`.

    Attributes
    ----------
    t : numpy.ndarray
        Time [s].
    u : numpy.ndarray
        Valve command applied (after saturation and DAC) [V].
    y : numpy.ndarray
        Measured position [cm].
    r : numpy.ndarray
        Reference [cm].
    run : EmulatorRun
        The full emulator record (true states included).
    design : MultisineDesign
    params : EHAParams
    method : str
        The emulator's integrator ("rk4" for the shipped record).
    """

    t: np.ndarray
    u: np.ndarray
    y: np.ndarray
    r: np.ndarray
    run: EmulatorRun = field(repr=False)
    design: MultisineDesign
    params: EHAParams
    method: str = "rk4"

    def metadata(self) -> dict:
        """The provenance written into the CSV header and the JSON sidecar.

        Returns
        -------
        dict
            JSON-serialisable provenance: ``title``; ``Ts`` [s]; ``n_samples``; ``columns``
            (time [s], u [V], y [cm], r [cm]) and ``units``; ``input`` (description);
            ``frequencies_Hz`` [Hz]; ``amplitude_cm`` [cm]; ``k_stab_V_per_cm`` [V/cm];
            ``operating_point_cm`` [cm]; ``seed``; ``regenerate`` (command); ``emulator``
            (description); ``integrator`` (the emulator's ``method``, sidecar only); ``params``:
            ``{name: {"value", "unit", "source"}}`` from :meth:`ehatools.emulator.EHAParams.table`
            (values in the stated units).
        """
        d = self.design
        return {
            "title": "EHA identification experiment on the ehatools emulator (not measured data)",
            "Ts": d.Ts, "n_samples": int(d.n_samples),
            "columns": ["time [s]", "u [V]", "y [cm]", "r [cm]"],
            "units": {"time": "s", "u": "V", "y": "cm", "r": "cm"},
            "input": "multisine reference around the operating point, stabilising P loop u = k_stab (r - y)",
            "frequencies_Hz": list(d.frequencies), "amplitude_cm": d.amplitude,
            "k_stab_V_per_cm": d.k_stab, "operating_point_cm": float(self.r_offset),
            "seed": int(d.seed), "regenerate": REGENERATE,
            "emulator": "ehatools.emulator (RK4, ZOH, noise, 16-bit DAC/ADC quantisation, saturation)",
            "integrator": self.method,
            "params": {row["name"]: {"value": row["value"], "unit": row["unit"], "source": row["source"]}
                       for row in self.params.table()},
        }

    @property
    def r_offset(self) -> float:
        """Operating point r0 [cm]."""
        return _operating_point(self.design, self.params)


def _operating_point(design: MultisineDesign, params: EHAParams) -> float:
    """r0 [cm]: ``design.offset``, or mid-stroke if it is None."""
    return params.stroke / 2 * M_TO_CM if design.offset is None else float(design.offset)


def identification_experiment(design: MultisineDesign = MultisineDesign(), params: EHAParams = EHAParams(),
                              method: str = METHOD) -> Experiment:
    """Run the identification experiment on the emulator.

    Parameters
    ----------
    design : MultisineDesign
        Excitation and loop settings.
    params : EHAParams
        Emulator parameters.
    method : {"rk4", "rosenbrock"}
        The emulator's integrator (default :data:`METHOD`, with which the shipped record was made).

    Returns
    -------
    Experiment
    """
    r0 = _operating_point(design, params)
    t = np.arange(design.n_samples) * design.Ts
    phase_seed, noise_seed = np.random.SeedSequence(design.seed).spawn(2)
    r = r0 + multisine(t, design.frequencies, design.amplitude, phase_seed)
    x0 = (r0 / M_TO_CM, 0.0, 0.0, 0.0)
    run = run_loop(lambda e: design.k_stab * e, r, design.Ts, params, n=1, x0=x0, seed=noise_seed,
                   method=method)
    return Experiment(t=t, u=run.u[0], y=run.y[0], r=r, run=run, design=design, params=params, method=method)


def format_csv(exp: Experiment) -> str:
    """The CSV text: ``# key: value`` comment lines, a header, fixed-decimal rows.

    Time is printed with 2 decimals, u, y and r with 6 (finer than one DAC/ADC
    code, 0.305 mV and 9.2e-4 cm, so the quantised values are kept exactly).

    Parameters
    ----------
    exp : Experiment
        The experiment to write (time [s], u [V], y [cm], r [cm]).

    Returns
    -------
    str
        The file's text, LF line endings, ending with a newline.
    """
    md = exp.metadata()
    lines = []
    neutral = {f.name: f.default for f in fields(EHAParams) if f.name in SIDECAR_ONLY_FIELDS}
    for key, val in md.items():
        if key in SIDECAR_ONLY_KEYS:
            continue
        if key == "params":
            for name, row in val.items():
                if name in neutral and row["value"] == neutral[name]:
                    continue
                lines.append(f"# param.{name}: {row['value']!r} [{row['unit']}] ({row['source']})")
        else:
            lines.append(f"# {key}: {val if isinstance(val, str) else json.dumps(val)}")
    lines.append("time [s],u [V],y [cm],r [cm]")
    for row in zip(exp.t, exp.u, exp.y, exp.r):
        lines.append("%.2f,%.6f,%.6f,%.6f" % tuple(0.0 if abs(v) < 5e-7 else v for v in row))
    return "\n".join(lines) + "\n"


def write_experiment(exp: Experiment, path, force: bool = False,
                     maintainer_overwrite_data: bool = False) -> tuple[Path, Path]:
    """Write the CSV and its JSON sidecar (same name, ``.json``).

    Parameters
    ----------
    exp : Experiment
    path : str or pathlib.Path
        CSV path; parent directories are created.  Not inside :data:`DATA_DIR`
        (the package's ``data/`` folder) unless ``maintainer_overwrite_data``.
    force : bool
        Overwrite existing files.
    maintainer_overwrite_data : bool
        Allow writing into :data:`DATA_DIR` and overwriting the shipped files there.

    Returns
    -------
    (pathlib.Path, pathlib.Path)
        The CSV and JSON paths.

    Raises
    ------
    ValueError
        If the path lies in :data:`DATA_DIR` and ``maintainer_overwrite_data`` is False.
    FileExistsError
        If a target exists and neither ``force`` nor (in data/) ``maintainer_overwrite_data`` is True.
    """
    csv_path = Path(path)
    json_path = csv_path.with_suffix(".json")
    force = _check_target(csv_path, force, maintainer_overwrite_data)
    csv_path.parent.mkdir(parents=True, exist_ok=True)
    csv_path.write_bytes(format_csv(exp).encode("utf-8"))
    json_path.write_bytes((json.dumps(exp.metadata(), indent=2) + "\n").encode("utf-8"))
    return csv_path, json_path


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m ehatools.experiment", description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="build/eha_multisine.csv", help="CSV path (default %(default)s)")
    ap.add_argument("--force", action="store_true", help="overwrite existing files")
    ap.add_argument("--maintainer-overwrite-data", action="store_true",
                    help=f"allow writing into (and overwriting in) the shipped data folder {DATA_DIR}")
    return ap


def _in_data_dir(csv_path: Path) -> bool:
    return csv_path.resolve().parent.is_relative_to(DATA_DIR)


def _check_target(csv_path: Path, force: bool, maintainer_overwrite_data: bool) -> bool:
    """Refuse data/ targets (unless the maintainer flag) and existing files (unless forced); the force to use."""
    if _in_data_dir(csv_path):
        if not maintainer_overwrite_data:
            raise ValueError(f"{csv_path} is in the package's data folder {DATA_DIR}, which holds the shipped "
                             f"originals; write elsewhere (default build/eha_multisine.csv) and compare, or pass "
                             f"--maintainer-overwrite-data (maintainer_overwrite_data=True) to replace them")
        force = True
    for p in (csv_path, csv_path.with_suffix(".json")):
        if p.exists() and not force:
            raise FileExistsError(f"{p} exists; pass --force (force=True) to overwrite it")
    return force


def main(argv=None) -> int:
    """Command line: ``python -m ehatools.experiment [--out PATH] [--force] [--maintainer-overwrite-data]``.

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        0 on success; 2 if a target file exists and ``--force`` was not given, or
        the target is in the package's data folder without ``--maintainer-overwrite-data``.
    """
    args = _parser().parse_args(argv)
    try:
        _check_target(Path(args.out), args.force, args.maintainer_overwrite_data)  # before the (5 s) experiment
        csv_path, json_path = write_experiment(identification_experiment(), args.out, args.force,
                                               args.maintainer_overwrite_data)
    except (FileExistsError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {csv_path} and {json_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
