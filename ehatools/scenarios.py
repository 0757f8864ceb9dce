"""Many scenarios of the emulator: every gain set on each of many parameter sets, in chunks.

:func:`run_scenarios` (level (d) of docs/guide/simulation.md) runs the loop of
:func:`ehatools.emulated_loop.run_closed_loop` for every (scenario, gain set) pair as the
columns of one state array (:class:`ehatools.emulator.ParamColumns`), split into chunks that run
one after another here or on an executor (a process pool, a Dask client's executor).  The
results do not depend on the executor or the chunking: each chunk sums its error integrals row by
row.

The executor's processes are set up here too: a Dask worker starts with glibc's allocator
thresholds fixed, which makes every large array of a chunk a fresh ``mmap``;
the thresholds are raised while a chunk runs.
"""

from __future__ import annotations

import ctypes
import os
import sys
from collections.abc import Sequence
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from ._checks import gains_array, integer, noise_seeds, unit_name
from .closedloop import reference_and_load, sample_times
from .defaults import HORIZON, TS
from .emulated_loop import effect_switches, run_closed_loop
from .emulator import DEFAULT_METHOD, ParamColumns, integrator_method, rosenbrock_atol, scenario_substeps
from .measurement import cm_per_unit
from .metrics import ErrorIntegrals, StepMetrics, error_integrals
from .params import EHAParams
from .progress import progress_bar
from .response import ClosedLoopResponse

__all__ = ["ScenarioResponse", "run_scenarios", "CHUNK_COLUMNS"]

CHUNK_COLUMNS = 4096   # default loop columns (gain set x scenario pairs) per chunk of a scenario batch


@dataclass(frozen=True, kw_only=True)
class ScenarioResponse(ClosedLoopResponse):
    """Closed-loop responses of n gain sets on each of n_s emulator scenarios.

    A :class:`ehatools.response.ClosedLoopResponse` with the axes ``("scenario", "set")``:
    ``t`` and ``r`` (nt,) (deviation from the operating point [position unit]), ``gains`` (n, 3),
    ``integrals``, ``step`` (step references only; overshoot in [%]) and ``peak_u`` [command unit] as
    arrays (n_s, n); ``y`` and ``u`` (n_s, n, nt) with ``traces=True`` only (else None);
    ``criteria()`` gives the table with a scenario axis.

    Attributes
    ----------
    scenarios : tuple of EHAParams
        The n_s scenarios (emulator parameters).
    n_sub : numpy.ndarray of int, shape (n_s,), or None
        ``method="rk4"``: RK4 substeps per sample used for each scenario [-] (its own,
        :func:`ehatools.emulator.substeps`, unless ``n_sub`` was given); None with the
        Rosenbrock method, which chooses its steps per column.
    settings : dict
        The switches and reference settings used.
    """

    scenarios: tuple
    n_sub: np.ndarray | None
    settings: dict

    axes = ("scenario", "set")


_STEP_FIELDS = ("rise_time", "settling_time", "overshoot", "peak", "final_value", "steady_state_error")


_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3        # glibc's mallopt parameters (malloc.h)
_MMAP_DEFAULT = 128 * 1024                          # glibc's static mmap threshold [bytes]
_HEAP_KEEP = 1 << 30                                # thresholds while a chunk runs [bytes]


@contextmanager
def _heap_reuse():
    """Let glibc reuse freed heap memory while a chunk runs, in a process started with fixed thresholds.

    Dask's nanny starts its workers with ``MALLOC_TRIM_THRESHOLD_=65536``
    (``distributed.nanny.pre-spawn-environ``); setting it switches glibc's adaptive mmap
    threshold off, so every array of 128 KiB or more is a fresh ``mmap`` whose pages fault in
    (RK4 on 4096 columns: ~10^6 page faults and 3.7x the CPU time per chunk).  In such a process
    (the variable set) the thresholds are raised for the chunk and put back after it, with a
    ``malloc_trim`` so the worker returns the memory as its configuration asks; elsewhere (serial,
    process pools, non-glibc) nothing changes.  The arithmetic, and so every result, is unaffected.
    """
    env = os.environ.get("MALLOC_TRIM_THRESHOLD_")
    libc = None
    if env is not None and sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None)
            ok = libc.mallopt(_M_MMAP_THRESHOLD, _HEAP_KEEP) and libc.mallopt(_M_TRIM_THRESHOLD, _HEAP_KEEP)
            libc = libc if ok else None
        except (OSError, AttributeError):            # not glibc
            libc = None
    try:
        yield
    finally:
        if libc is not None:
            mmap = os.environ.get("MALLOC_MMAP_THRESHOLD_", str(_MMAP_DEFAULT))
            libc.mallopt(_M_MMAP_THRESHOLD, int(mmap) if mmap.isdigit() else _MMAP_DEFAULT)
            libc.mallopt(_M_TRIM_THRESHOLD, int(env) if env.isdigit() else _MMAP_DEFAULT)
            libc.malloc_trim(0)


def _scenario_chunk(task):
    """One chunk of a scenario batch: columns (gain set, scenario index) -> flat metric arrays."""
    g, scenarios, index, kw, traces = task
    with _heap_reuse():
        res = run_closed_loop(g, params=ParamColumns(scenarios, index), **kw)
    # summed row by row: the integrals of a column do not depend on the chunking
    integrals = error_integrals(res.t, np.ascontiguousarray(res.e), rowwise=True)
    out = {"ise": integrals.ise, "iae": integrals.iae, "itae": integrals.itae,
           "peak_u": res.peak_u}
    if res.step is not None:
        out.update({name: getattr(res.step, name) for name in _STEP_FIELDS})
    if traces:
        out.update(y=res.y, u=res.u)
    return out


def run_scenarios(gains, scenarios, reference="step", duration=HORIZON, Ts=TS, x0=None, amplitude=1.0,
                  frequency=0.1, phase=0.0, disturbance=None, effects=None, seed=0, derivative="backward", N=None,
                  u_limits=None, method=DEFAULT_METHOD, n_sub=None, atol=None, executor=None, chunk_size=None,
                  traces=False, progress=None, command_unit="V", position_unit="cm", b=1.0, c=1.0,
                  load_force=None) -> ScenarioResponse:
    """Run the PID loop of n gain sets on each of n_s emulator scenarios, in chunks, serially or on an executor.

    Every gain set runs on every scenario (loop columns (scenario, gain set)); scenario i's row
    equals ``ehatools.emulated_loop.run_closed_loop(gains, params=scenarios[i], ...)`` (to rounding of the sums), each
    scenario integrated with its own substeps.  The results are bit-identical whatever the
    executor and chunking.

    Parameters
    ----------
    gains : DesignSpace or array_like, shape (n, 3)
        Kp, Ki, Kd per gain set, as in :func:`ehatools.emulated_loop.run_closed_loop` (V/cm by default).
    scenarios : sequence of EHAParams
        The n_s scenarios (e.g. :func:`ehatools.uncertainty.sample_scenarios`).
    reference, duration, Ts, x0, amplitude, frequency, phase, effects, derivative, N, u_limits, method, n_sub, atol,
    command_unit, position_unit, b, c, load_force
        As in :func:`ehatools.emulated_loop.run_closed_loop` (``reference="load"``: a load force step of
        ``load_force`` [N]).
    disturbance : float or array_like, optional
        Disturbance force [N], a scalar or (nt,) (the same in every column).
    seed : int, None, numpy seed object, or sequence of int
        One seed: every gain set and every scenario sees the same noise sequence; one int per
        gain set: gain set j's sequence in every scenario.
    executor : concurrent.futures.Executor, optional
        Runs the chunks (e.g. ``ProcessPoolExecutor(2)`` or
        ``dask.distributed.Client(...).get_executor()``); default: one after another here.
    chunk_size : int, optional
        At most this many loop columns per chunk [-], default :data:`CHUNK_COLUMNS` (with an
        executor: at least 8 chunks, for load balance).
    traces : bool
        Keep ``y`` and ``u`` as (n_s, n, nt) arrays (default False: metrics only).
    progress : bool or None
        A progress bar over the runs (:func:`ehatools.progress.progress_bar`; None: in a
        notebook or terminal, silent in tests).

    Returns
    -------
    ScenarioResponse

    Raises
    ------
    ValueError
        As :func:`ehatools.emulated_loop.run_closed_loop`; an empty or malformed scenario sequence, a scenario too stiff
        for the substep cap (its index and parameters are named), a bad executor or chunk size.
    RuntimeError
        A chunk failed on the executor (the chunk's index is named; no partial result).
    """
    kw = dict(reference=reference, duration=duration, Ts=Ts, x0=x0, amplitude=amplitude, frequency=frequency,
              phase=phase, disturbance=disturbance, effects=effect_switches(effects), seed=seed,
              derivative=derivative, N=N, n_sub=n_sub, u_limits=u_limits, method=method, atol=atol,
              command_unit=command_unit, position_unit=position_unit, b=b, c=c, load_force=load_force)
    cm_per_unit(position_unit)                              # checked before any chunk runs
    unit_name(command_unit, "command_unit")
    if isinstance(scenarios, (str, bytes, EHAParams)) or not isinstance(scenarios, Sequence):
        raise ValueError(f"scenarios must be a sequence of EHAParams, got {type(scenarios).__name__} (one "
                         "configuration: run_closed_loop(gains, params=...))")
    scen = tuple(scenarios)
    if not scen:
        raise ValueError("scenarios: an empty sequence; give at least one EHAParams")
    ParamColumns(scen, np.zeros(0, dtype=int))                 # validates the scenarios
    if executor is not None and not callable(getattr(executor, "submit", None)):
        raise ValueError(f"executor must have a submit() method (a concurrent.futures.Executor or a "
                         f"Dask client's executor), got {executor!r}")
    g = gains_array(gains)
    n_s, n_g = len(scen), g.shape[0]
    t = sample_times(kw["duration"], kw["Ts"])
    r, load = reference_and_load(reference, t, amplitude, frequency, phase, load_force, "load_force", "N")
    if load is not None and disturbance is not None:
        raise ValueError("reference='load' is the load force step of `load_force` [N]; give it there, not also "
                         "as disturbance=")
    if kw["disturbance"] is not None and np.ndim(kw["disturbance"]) > 1:
        raise ValueError("disturbance: a scenario batch takes a scalar or an (nt,) force [N], "
                         f"got shape {np.shape(kw['disturbance'])}")
    tolerances = rosenbrock_atol(kw["atol"], integrator_method(kw["method"], kw["n_sub"]))   # before any chunk runs
    rk4 = kw["method"] == "rk4"
    if not rk4:
        subs = np.zeros(n_s, dtype=int)
    elif kw["n_sub"] is None:        # each scenario its own substeps (the stiff-scenario check names it)
        subs = np.array([scenario_substeps([s], kw["Ts"], kw["effects"]["friction"], index0=i) for i, s in enumerate(scen)])
    else:
        subs = np.full(n_s, kw["n_sub"])
    if chunk_size is None:   # on an executor at least 8 chunks (load balance), never above CHUNK_COLUMNS
        chunk_size = CHUNK_COLUMNS if executor is None else max(1, min(CHUNK_COLUMNS, -(-n_s * n_g // 8)))
    chunk_size = integer(chunk_size, "chunk_size (loop columns per chunk)", minimum=1)
    # columns (scenario, gain set), scenario-major, scenarios by non-increasing substeps: in a chunk,
    # each column takes its own scenario's substeps (emulator.step_batch with per-column n_sub)
    order = np.argsort(-subs, kind="stable")
    s_flat = np.repeat(order, n_g)
    g_flat = np.tile(g, (n_s, 1))
    sub_flat = subs[s_flat]
    total = n_s * n_g
    seeds = noise_seeds(kw["seed"], n_g)
    if seeds is None or isinstance(seeds, (np.random.Generator, np.random.BitGenerator)):
        # one draw here, so every chunk (and every scenario) sees the same noise sequence
        seeds = int(np.random.default_rng(seeds).integers(2 ** 63))
    seed_flat = np.tile(seeds, n_s) if isinstance(seeds, np.ndarray) else None   # gain set j's, every scenario
    bounds = [(a, min(a + chunk_size, total)) for a in range(0, total, chunk_size)]
    tasks = [(g_flat[a:b], scen, s_flat[a:b],
              {**kw, "n_sub": sub_flat[a:b] if rk4 else None,
               "seed": seeds if seed_flat is None else seed_flat[a:b]}, traces)
             for a, b in bounds]
    bar = progress_bar(total, f"{n_s} scenarios x {n_g} gain sets", progress, unit="run")
    parts = []
    with bar:
        if executor is None:
            for (a, b), task in zip(bounds, tasks):
                parts.append(_scenario_chunk(task))
                bar.update(b - a)
        else:
            futures = [executor.submit(_scenario_chunk, task) for task in tasks]
            for i, fut in enumerate(futures):
                a, b = bounds[i]
                try:
                    parts.append(fut.result())
                except Exception as exc:
                    for other in futures[i + 1:]:
                        other.cancel()
                    raise RuntimeError(f"scenario batch: chunk {i} of {len(tasks)} (columns {a}..{b - 1}, "
                                       f"scenarios {s_flat[a]}..{s_flat[b - 1]}) failed: "
                                       f"{type(exc).__name__}: {exc}") from exc
                bar.update(b - a)
    back = np.empty(n_s * n_g, dtype=int)                      # flat position of (scenario, gain set)
    back[(s_flat * n_g + np.tile(np.arange(n_g), n_s))] = np.arange(n_s * n_g)
    cat = {k: np.concatenate([p[k] for p in parts])[back] for k in parts[0]}
    shape = lambda a: a.reshape((n_s, n_g) + a.shape[1:])
    integ = ErrorIntegrals(shape(cat["ise"]), shape(cat["iae"]), shape(cat["itae"]))
    step = StepMetrics(*(shape(cat[k]) for k in _STEP_FIELDS)) if "overshoot" in cat else None
    kind = reference if isinstance(reference, str) else "array"
    settings = dict(reference=kind,
                    **{k: kw[k] for k in ("duration", "Ts", "amplitude", "frequency", "phase", "effects",
                                          "derivative", "N", "b", "c", "method")},
                    atol=None if tolerances is None else tolerances.tolist(),
                    seed=seeds.tolist() if isinstance(seeds, np.ndarray) else seeds,
                    disturbance=kw["disturbance"] is not None, load_force=load_force, chunk_size=chunk_size,
                    n_chunks=len(tasks),
                    position_unit=position_unit)
    return ScenarioResponse(t=t, r=r, gains=g, scenarios=scen, y=shape(cat["y"]) if traces else None,
                            u=shape(cat["u"]) if traces else None, e=None, integrals=integ, step=step,
                            peak_u=shape(cat["peak_u"]), reference_kind=kind, n_sub=subs if rk4 else None,
                            command_unit=command_unit, position_unit=position_unit,
                            settings=settings)


