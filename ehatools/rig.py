"""Closed-loop PID "experiments" on the nonlinear rig emulator, many gain sets at once.

The loop is the paper's Fig. 11 on the emulated rig: at every sample the
position is measured (draw-wire sensor, noise, 16-bit ADC), the PID law of
:class:`ehatools.pid.PIDBank` -- the same law as in the linear simulation of
:mod:`ehatools.closedloop` -- computes the command, which is saturated at
+-10 V (with the PIDBank's clamping anti-windup), quantised by the DAC and held
over the sample interval while :func:`ehatools.emulator.step_batch` integrates
the nonlinear plant.

Positions are deviations from the operating point ``x0`` (default mid-stroke)
in centimetres, so that a response is comparable with the linear model's
(eq. (18) starts from 0).  :func:`run_closed_loop` runs one rig, :func:`run_scenarios`
every gain set on each of many rig scenarios.  Every nonlinearity can be switched off on its
own (``effects={"noise": False}``, names in :data:`EFFECTS`); see :func:`effects_study`.
"""

from __future__ import annotations

import ctypes
import os
import sys
from collections.abc import Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np

from ._checks import DEFAULT_METHOD, gains_array, integrator_method, noise_seeds, rosenbrock_atol
from .closedloop import make_reference, sample_times
from .defaults import HORIZON, TS
from .emulator import EHAParams, EmulatorRun, ParamColumns, held_pressure, run_loop, scenario_substeps
from .measurement import M_TO_CM, cm_per_unit
from .metrics import ErrorIntegrals, StepMetrics, error_integrals, step_metrics
from .pid import PIDBank
from .progress import progress_bar
from .response import ClosedLoopResponse

__all__ = ["RigResponse", "ScenarioResponse", "run_closed_loop", "run_scenarios", "effect_switches", "effects_study",
           "EFFECTS", "CHUNK_COLUMNS"]

CHUNK_COLUMNS = 4096   # default loop columns (gain set x scenario pairs) per chunk of a scenario batch

EFFECTS = ("noise", "quantise", "saturate", "friction", "valve_lag")


@dataclass(frozen=True, kw_only=True)
class RigResponse(ClosedLoopResponse):
    """Closed-loop responses of n gain sets on the emulated rig.

    A :class:`ehatools.response.ClosedLoopResponse` (``to_frame()``, ``plot()``): ``t`` and
    ``r`` (nt,), ``gains`` (n, 3), ``y`` (the measured position), ``u`` (the command applied
    after saturation and DAC [command unit]) and ``e = r - y`` (n, nt); positions are deviations
    from the operating point [position unit: cm unless ``position_unit`` says otherwise].
    ``integrals`` are over k = 0 .. duration/Ts - 1; ``step`` (step references only) has final
    value = the step amplitude.

    Attributes
    ----------
    x_p : numpy.ndarray, shape (n, nt)
        True piston position, deviation from the operating point [position unit].
    operating_point : float
        x0 position [position unit].
    settings : dict
        The switches and reference settings used.
    run : EmulatorRun
        The raw emulator record (absolute positions, states in SI units, arrays (n, nt)).
    """

    x_p: np.ndarray
    operating_point: float
    settings: dict
    run: EmulatorRun = field(repr=False)

    def _extra_signals(self) -> dict:
        return {f"x_p [{self.position_unit}]": self.x_p}


def _check_command_unit(command_unit):
    if not isinstance(command_unit, str) or not command_unit:
        raise ValueError(f"command_unit must be a non-empty unit name, got {command_unit!r}")


def effect_switches(effects=None) -> dict:
    """Every effect's switch: all on, except those a mapping switches off.

    Parameters
    ----------
    effects : dict of str -> bool, optional
        ``{name: on}`` for names of :data:`EFFECTS` (sensor noise, ADC/DAC quantisation, the
        +-u_max saturation with the PID's clamping anti-windup, friction, valve lag), e.g.
        ``{"noise": False}``; default every effect on.

    Returns
    -------
    dict
        ``{name: bool}`` for every name of :data:`EFFECTS`.

    Raises
    ------
    ValueError
        Not a mapping, an unknown name or a switch that is not True or False (named).
    """
    out = dict.fromkeys(EFFECTS, True)
    if effects is None:
        return out
    if not isinstance(effects, Mapping):
        raise ValueError(f"effects must be a dict {{name: True/False}} over {EFFECTS}, got {type(effects).__name__}")
    bad = [k for k in effects if k not in EFFECTS]
    if bad:
        raise ValueError(f"effects: unknown effect {bad[0]!r}; choose from {EFFECTS}")
    for k, v in effects.items():
        if not isinstance(v, (bool, np.bool_)):
            raise ValueError(f"effects[{k!r}] must be True or False, got {v!r}")
        out[k] = bool(v)
    return out


def _reference_and_load(reference, t, amplitude, frequency, phase, disturbance):
    """(r (nt,), disturbance) of a run: ``reference="load"`` is r = 0 and a load force step of
    ``amplitude`` [N] from k = 0."""
    if isinstance(reference, str) and reference == "load":
        if disturbance is not None:
            raise ValueError("reference='load' is the load step of `amplitude` [N]; give it there, not also "
                             "as disturbance=")
        if not (np.isfinite(amplitude) and amplitude != 0):
            raise ValueError(f"load amplitude must be a finite, non-zero force [N], got {amplitude!r}")
        return np.zeros(t.size), np.full(t.size, float(amplitude))
    return make_reference(reference, t, amplitude=amplitude, frequency=frequency, phase=phase), disturbance


def run_closed_loop(gains, reference="step", duration=HORIZON, params: EHAParams = EHAParams(), Ts=TS,
                    x0=None, amplitude=1.0, frequency=0.1, phase=0.0, disturbance=None, effects=None, seed=0,
                    derivative="backward", N=None, u_limits=None, method=DEFAULT_METHOD,
                    n_sub=None, atol=None, command_unit="V", position_unit="cm", b=1.0, c=1.0) -> RigResponse:
    """Run the PID loop on the emulated rig for n gain sets at once.

    Parameters
    ----------
    gains : DesignSpace or array_like, shape (n, 3)
        Kp [command unit/position unit], Ki [.../(position unit s)], Kd [... s/position unit] per
        gain set (V/cm by default).
    reference : {"step", "sine", "load"} or array_like
        Reference deviation from the operating point [position unit]
        (:func:`ehatools.closedloop.make_reference`).  ``"load"``: r = 0 and a step load force
        of ``amplitude`` [N] from k = 0 on (the linear side's ``reference="load"`` takes the
        load at the valve input in V; :func:`ehatools.linear.load_voltage` converts).
    duration : float
        Horizon [s]; samples k = 0 .. duration/Ts - 1.
    params : EHAParams
        Rig parameters (several scenarios at once: :func:`run_scenarios`).
    Ts : float
        Sample interval [s].
    x0 : array_like, shape (4,), optional
        Operating point (x_p [m], v_p [m/s], P_L [Pa], x_v [-]); default mid-stroke at rest, the
        load pressure holding the rig's constant ``load_force`` (:func:`ehatools.emulator.held_pressure`).
    amplitude, frequency, phase : float
        Reference step height / sine amplitude [position unit] (the load force [N] for ``"load"``), sine
        frequency [Hz], phase [rad].
    disturbance : array_like, optional
        Disturbance force d_u [N] (opposes positive motion): scalar, (nt,) or (n, nt), held over
        each interval; beside a reference (a load step alone: ``reference="load"``).
    effects : dict of str -> bool, optional
        Effects switched off, e.g. ``{"noise": False, "friction": False}``
        (:func:`effect_switches`; default every effect of :data:`EFFECTS` on).
    seed : int, None, numpy.random.SeedSequence / Generator, or sequence of int
        Seed of the sensor noise: one int (or None, or a numpy seed object), the same noise
        sequence for every gain set; one int per gain set, each gain set its own sequence
        (repeated experiments; gain set i's row equals the single run with ``seed=seed[i]``).
        A list or tuple is always read as one seed per gain set.
    derivative, N
        PID derivative form and filter coefficient [1/s], see :class:`ehatools.pid.PIDBank`.
    u_limits : (float, float), optional
        Command limits of the PID (clamping anti-windup) [V], within the valve's
        ``(-params.u_max, params.u_max)`` (the default); ignored with the saturation off.
    method : {"rosenbrock", "rk4"}
        Integrator of the plant (:data:`ehatools.emulator.METHODS`): the compiled,
        error-controlled Rosenbrock-W method (default; the whole loop runs compiled) or the
        fixed-step RK4 reference.
    n_sub : int or array of int, optional
        ``method="rk4"`` only: RK4 substeps per sample (default from the fastest eigenvalue;
        per column: see :func:`ehatools.emulator.step_batch`).
    atol : (float, float, float), optional
        ``method="rosenbrock"`` only: the step control's tolerances for (x_p [m], v_p [m/s],
        P_L [Pa]); default :data:`ehatools.emulator.ROSENBROCK_ATOL`.
    command_unit : str
        Unit of the PID's command, for the response's labels: V (default) for the valve; a
        record's unit for a rig whose ``params.command_gain`` turns it into valve volts (a
        calibrated twin, :meth:`ehatools.twin.Twin.run_kw`).
    position_unit : {"cm", "mm", "m"}
        Unit of the positions of the gains, the reference, the amplitude and the response (default
        cm, the emulator's own): a twin of a record in mm runs with gains per mm and answers in
        mm, ISE in mm² s (the loop runs in cm, with the gains converted).
    b, c : float
        Set-point weights [-] of the PID's proportional and derivative terms (the 2-DOF PID of
        :class:`ehatools.pid.PID`; ``c = 0``: derivative on the measurement), acting on the
        reference's deviation from the operating point.  Default 1: the PID on the error.

    Returns
    -------
    RigResponse

    Raises
    ------
    ValueError
        Bad gains, reference, effects or x0; a sequence of scenarios as ``params`` (use
        :func:`run_scenarios`); a seed sequence of the wrong length or with a negative entry
        (named).

    Examples
    --------
    One gain set on the emulated rig, a 1 cm step for 2 s (40 samples of Ts = 0.05 s):

    >>> import ehatools as eha
    >>> run = eha.run_closed_loop([0.6, 0.05, 0.001], duration=2.0)
    >>> run.y.shape                                   # (gain sets, samples)
    (1, 40)
    >>> round(float(run.integrals.ise[0]), 4)         # [cm² s]
    0.3544
    """
    if not isinstance(params, (EHAParams, ParamColumns)):
        raise ValueError(f"params must be one EHAParams, got {type(params).__name__}; run several scenarios "
                         "with ehatools.rig.run_scenarios(gains, scenarios, ...)")
    on = effect_switches(effects)
    _check_command_unit(command_unit)
    tolerances = rosenbrock_atol(atol, integrator_method(method, n_sub))
    f = cm_per_unit(position_unit)           # the loop runs in cm: gains per unit / f, positions * f
    g = gains_array(gains)
    n = g.shape[0]
    t = sample_times(duration, Ts)
    r, disturbance = _reference_and_load(reference, t, amplitude, frequency, phase, disturbance)
    held = x0 is None
    x0 = np.array((params.stroke / 2, 0.0, 0.0, 0.0) if held else x0, dtype=float)
    if x0.shape != (4,):
        raise ValueError(f"x0 must be one operating point of 4 states, got shape {x0.shape}")
    op = x0[0] * M_TO_CM                   # [cm]
    if u_limits is None:
        u_limits = (-params.u_max, params.u_max)
    lo, hi = (float(v) for v in u_limits)
    if not (-params.u_max <= lo < hi <= params.u_max):
        raise ValueError(f"u_limits = {tuple(u_limits)} must satisfy -u_max <= low < high <= u_max with the "
                         f"valve's u_max = {params.u_max:g} V")
    bank = PIDBank(g / f, Ts, derivative=derivative, N=N, u_limits=(lo, hi) if on["saturate"] else None,
                   b=b, c=c)
    if held:     # at rest, the load pressure holding a constant load force (per column in a scenario batch)
        x0 = np.broadcast_to(x0.reshape(4, 1), (4, n)).copy()
        x0[2] = held_pressure(params)
    run = run_loop(bank, op + r * f, Ts, params, n=n, x0=x0, disturbance=disturbance, seed=seed, n_sub=n_sub,
                   method=method, atol=atol, reference_origin=op, **on)
    y = (run.y - op) / f
    e = r[None, :] - y
    integ = error_integrals(t, e)
    step = None
    kind = reference if isinstance(reference, str) else "array"
    if kind == "step":
        step = step_metrics(t, y, final_value=np.full(n, amplitude), reference=amplitude)
    settings = dict(reference=kind, duration=duration, Ts=Ts, amplitude=amplitude, frequency=frequency, phase=phase,
                    effects=on, seed=seed if np.ndim(seed) == 0 else [int(s) for s in seed], derivative=derivative,
                    N=N, b=bank.b, c=bank.c, disturbance=disturbance is not None, method=method,
                    atol=None if tolerances is None else tolerances.tolist(), position_unit=position_unit)
    return RigResponse(t=t, r=r, gains=g, y=y, x_p=(run.x_p * M_TO_CM - op) / f, u=run.u, e=e,
                       integrals=integ, step=step, reference_kind=kind, operating_point=op / f, settings=settings,
                       run=run, command_unit=command_unit, position_unit=position_unit)


@dataclass(frozen=True, kw_only=True)
class ScenarioResponse(ClosedLoopResponse):
    """Closed-loop responses of n gain sets on each of n_s rig scenarios.

    A :class:`ehatools.response.ClosedLoopResponse` with the axes ``("scenario", "set")``:
    ``t`` and ``r`` (nt,) (deviation from the operating point [position unit]), ``gains`` (n, 3),
    ``integrals``, ``step`` (step references only; overshoot in [%]) and ``peak_u`` [command unit] as
    arrays (n_s, n); ``y`` and ``u`` (n_s, n, nt) with ``traces=True`` only (else None);
    ``criteria()`` gives the table with a scenario axis.

    Attributes
    ----------
    scenarios : tuple of EHAParams
        The n_s rig scenarios.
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
    # the integrals of eq. (19) as error_integrals defines them, summed row by row over C-ordered
    # rows (pairwise summation of each row alone): error_integrals' einsum/tensordot (BLAS) round
    # by the batch size, so the results would depend on the chunking (~1e-16 relative)
    e = np.ascontiguousarray(res.e)
    ae = np.abs(e)
    Ts = kw["Ts"]
    with np.errstate(over="ignore", invalid="ignore"):
        ise, iae, itae = (e * e).sum(axis=1) * Ts, ae.sum(axis=1) * Ts, (ae * res.t).sum(axis=1) * Ts
    bad = ~(np.isfinite(ise) & np.isfinite(iae) & np.isfinite(itae))
    ise, iae, itae = (np.where(bad, np.inf, v) for v in (ise, iae, itae))
    out = {"ise": ise, "iae": iae, "itae": itae,
           "peak_u": res.peak_u}
    if res.step is not None:
        out.update({name: getattr(res.step, name) for name in _STEP_FIELDS})
    if traces:
        out.update(y=res.y, u=res.u)
    return out


def run_scenarios(gains, scenarios, reference="step", duration=HORIZON, Ts=TS, x0=None, amplitude=1.0,
                  frequency=0.1, phase=0.0, disturbance=None, effects=None, seed=0, derivative="backward", N=None,
                  u_limits=None, method=DEFAULT_METHOD, n_sub=None, atol=None, executor=None, chunk_size=None,
                  traces=False, progress=None, command_unit="V", position_unit="cm", b=1.0, c=1.0) -> ScenarioResponse:
    """Run the PID loop of n gain sets on each of n_s rig scenarios, in chunks, serially or on an executor.

    Every gain set runs on every scenario (loop columns (scenario, gain set)); scenario i's row
    equals ``run_closed_loop(gains, params=scenarios[i], ...)`` (to rounding of the sums), each
    scenario integrated with its own substeps.  The results are bit-identical whatever the
    executor and chunking.

    Parameters
    ----------
    gains : DesignSpace or array_like, shape (n, 3)
        Kp, Ki, Kd per gain set, as in :func:`run_closed_loop` (V/cm by default).
    scenarios : sequence of EHAParams
        The n_s rig scenarios (e.g. :func:`ehatools.uncertainty.sample_scenarios`).
    reference, duration, Ts, x0, amplitude, frequency, phase, effects, derivative, N, u_limits, method, n_sub, atol,
    command_unit, position_unit, b, c
        As in :func:`run_closed_loop` (``reference="load"``: a load force step of ``amplitude`` [N]).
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
        As :func:`run_closed_loop`; an empty or malformed scenario sequence, a scenario too stiff
        for the substep cap (its index and parameters are named), a bad executor or chunk size.
    RuntimeError
        A chunk failed on the executor (the chunk's index is named; no partial result).
    """
    kw = dict(reference=reference, duration=duration, Ts=Ts, x0=x0, amplitude=amplitude, frequency=frequency,
              phase=phase, disturbance=disturbance, effects=effect_switches(effects), seed=seed,
              derivative=derivative, N=N, n_sub=n_sub, u_limits=u_limits, method=method, atol=atol,
              command_unit=command_unit, position_unit=position_unit, b=b, c=c)
    cm_per_unit(position_unit)                              # checked before any chunk runs
    _check_command_unit(command_unit)
    if isinstance(scenarios, (str, bytes, EHAParams)) or not isinstance(scenarios, Sequence):
        raise ValueError(f"scenarios must be a sequence of EHAParams, got {type(scenarios).__name__} (one rig: "
                         "run_closed_loop(gains, params=...))")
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
    r, _ = _reference_and_load(reference, t, amplitude, frequency, phase, disturbance)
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
    if isinstance(chunk_size, bool) or not (isinstance(chunk_size, (int, np.integer)) and chunk_size >= 1):
        raise ValueError(f"chunk_size must be a positive integer of columns, got {chunk_size!r}")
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
                    disturbance=kw["disturbance"] is not None, chunk_size=chunk_size, n_chunks=len(tasks),
                    position_unit=position_unit)
    return ScenarioResponse(t=t, r=r, gains=g, scenarios=scen, y=shape(cat["y"]) if traces else None,
                            u=shape(cat["u"]) if traces else None, e=None, integrals=integ, step=step,
                            peak_u=shape(cat["peak_u"]), reference_kind=kind, n_sub=subs if rk4 else None,
                            command_unit=command_unit, position_unit=position_unit,
                            settings=settings)


def effects_study(gains, which=EFFECTS, **kw) -> dict:
    """The loop with all effects, then with each effect switched off alone.

    Parameters
    ----------
    gains : array_like, shape (n, 3)
        Kp [V/cm], Ki [V/(cm s)], Kd [V s/cm] (per ``position_unit`` where given).
    which : sequence of str
        Effects from :data:`EFFECTS` to switch off in turn.
    **kw
        Further arguments of :func:`run_closed_loop` (reference, amplitude, ...; ``effects``
        switches effects off in every run).

    Returns
    -------
    dict
        ``{"all": RigResponse, "no <effect>": RigResponse, ...}``.

    Raises
    ------
    ValueError
        An unknown effect name (named).
    """
    bad = [e for e in which if e not in EFFECTS]
    if bad:
        raise ValueError(f"which: unknown effects {bad}; choose from {EFFECTS}")
    base = effect_switches(kw.pop("effects", None))
    out = {"all": run_closed_loop(gains, effects=base, **kw)}
    for name in which:
        out[f"no {name}"] = run_closed_loop(gains, effects={**base, name: False}, **kw)
    return out
