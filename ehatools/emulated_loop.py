"""One PID loop on the nonlinear emulator: many gain sets on one emulated configuration at once.

The loop is the paper's Fig. 11 on the emulator: at every sample the
position is measured (draw-wire sensor, noise, 16-bit ADC), the PID law of
:class:`ehatools.pid.PIDBank` -- the same law as in the linear simulation of
:mod:`ehatools.closedloop` -- computes the command, which is saturated at
+-10 V (with the PIDBank's clamping anti-windup), quantised by the DAC and held
over the sample interval while the emulator integrates the nonlinear plant
(:func:`ehatools.emulator.run_loop`, the engine beneath :func:`run_closed_loop`).

Positions are deviations from the operating point ``x0`` (default mid-stroke)
in centimetres, so that a response is comparable with the linear model's
(eq. (18) starts from 0).  :func:`run_closed_loop` runs one emulated configuration
(level (b) of docs/guide/simulation.md); many scenarios at once are
:func:`ehatools.scenarios.run_scenarios`.  Every nonlinearity can be switched off on its
own (``effects={"noise": False}``, names in :data:`EFFECTS`); see :func:`effects_study`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from ._checks import finite_real, gains_array, unit_name
from .closedloop import reference_and_load, sample_times
from .defaults import HORIZON, TS
from .emulator import (DEFAULT_METHOD, EmulatorRun, ParamColumns, held_pressure, integrator_method, rosenbrock_atol,
                       run_loop)
from .measurement import M_TO_CM, cm_per_unit
from .metrics import error_integrals, step_metrics
from .params import EHAParams
from .pid import PIDBank
from .response import ClosedLoopResponse

__all__ = ["EmulatedLoopResponse", "run_closed_loop", "effect_switches", "effects_study",
           "EFFECTS"]

EFFECTS = ("noise", "quantise", "saturate", "friction", "valve_lag")


@dataclass(frozen=True, kw_only=True)
class EmulatedLoopResponse(ClosedLoopResponse):
    """Closed-loop responses of n gain sets on the emulator.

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


def run_closed_loop(gains, reference="step", duration=HORIZON, params: EHAParams = EHAParams(), Ts=TS,
                    x0=None, amplitude=1.0, frequency=0.1, phase=0.0, disturbance=None, effects=None, seed=0,
                    derivative="backward", N=None, u_limits=None, method=DEFAULT_METHOD,
                    n_sub=None, atol=None, command_unit="V", position_unit="cm", b=1.0, c=1.0,
                    load_force=None) -> EmulatedLoopResponse:
    """Run the PID loop on the emulator for n gain sets at once.

    Parameters
    ----------
    gains : DesignSpace or array_like, shape (n, 3)
        Kp [command unit/position unit], Ki [.../(position unit s)], Kd [... s/position unit] per
        gain set (V/cm by default).
    reference : {"step", "sine", "load"} or array_like
        Reference deviation from the operating point [position unit]
        (:func:`ehatools.closedloop.make_reference`).  ``"load"``: r = 0 and a step of load force
        ``load_force`` [N] from k = 0 on (the model's ``reference="load"`` takes the load at the
        valve input, ``load_voltage`` [V]; :func:`ehatools.linear.load_voltage` converts).
    duration : float
        Horizon [s]; samples k = 0 .. duration/Ts - 1.
    params : EHAParams
        Emulator parameters (several scenarios at once: :func:`ehatools.scenarios.run_scenarios`).
    Ts : float
        Sample interval [s].
    x0 : array_like, shape (4,), optional
        Operating point (x_p [m], v_p [m/s], P_L [Pa], x_v [-]); default mid-stroke at rest, the
        load pressure holding the constant ``params.load_force`` (:func:`ehatools.emulator.held_pressure`).
    amplitude, frequency, phase : float
        Reference step height / sine amplitude [position unit], sine frequency [Hz], phase [rad];
        unused for ``"load"``.
    disturbance : array_like, optional
        Disturbance force d_u [N] (opposes positive motion): scalar, (nt,) or (n, nt), held over
        each interval; beside a reference (a load step alone: ``reference="load"`` with ``load_force``).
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
        record's unit for parameters whose ``params.command_gain`` turns it into valve volts (the
        twin, :meth:`ehatools.twin.Twin.run_kw`).
    position_unit : {"cm", "mm", "m"}
        Unit of the positions of the gains, the reference, the amplitude and the response (default
        cm, the emulator's own): a twin of a record in mm runs with gains per mm and answers in
        mm, ISE in mm² s (the loop runs in cm, with the gains converted).
    b, c : float
        Set-point weights [-] of the PID's proportional and derivative terms (the 2-DOF PID of
        :class:`ehatools.pid.PID`; ``c = 0``: derivative on the measurement), acting on the
        reference's deviation from the operating point.  Default 1: the PID on the error.
    load_force : float, optional
        ``reference="load"`` only (and required there): the step of load force [N] on the piston from
        k = 0 on, added to the constant ``params.load_force`` the operating point holds.

    Returns
    -------
    EmulatedLoopResponse

    Raises
    ------
    ValueError
        Bad gains, reference, effects or x0; a sequence of scenarios as ``params`` (use
        :func:`ehatools.scenarios.run_scenarios`); a seed sequence of the wrong length or with a negative entry
        (named).

    Examples
    --------
    One gain set on the emulator, a 1 cm step for 2 s (40 samples of Ts = 0.05 s):

    >>> import ehatools as eha
    >>> run = eha.run_closed_loop([0.6, 0.05, 0.001], duration=2.0)
    >>> run.y.shape                                   # (gain sets, samples)
    (1, 40)
    >>> round(float(run.integrals.ise[0]), 4)         # [cm² s]
    0.3544
    """
    if not isinstance(params, (EHAParams, ParamColumns)):
        raise ValueError(f"params must be one EHAParams, got {type(params).__name__}; run several scenarios "
                         "with ehatools.scenarios.run_scenarios(gains, scenarios, ...)")
    on = effect_switches(effects)
    unit_name(command_unit, "command_unit")
    tolerances = rosenbrock_atol(atol, integrator_method(method, n_sub))
    f = cm_per_unit(position_unit)           # the loop runs in cm: gains per unit / f, positions * f
    g = gains_array(gains)
    n = g.shape[0]
    t = sample_times(duration, Ts)
    r, load = reference_and_load(reference, t, amplitude, frequency, phase, load_force, "load_force", "N")
    if load is not None:
        if disturbance is not None:
            raise ValueError("reference='load' is the load force step of `load_force` [N]; give it there, not "
                             "also as disturbance=")
        disturbance = load
    held = x0 is None
    x0 = np.array((params.stroke / 2, 0.0, 0.0, 0.0) if held else x0, dtype=float)
    if x0.shape != (4,):
        raise ValueError(f"x0 must be one operating point of 4 states, got shape {x0.shape}")
    op = x0[0] * M_TO_CM                   # [cm]
    if u_limits is None:
        u_limits = (-params.u_max, params.u_max)
    lo, hi = (finite_real(v, "u_limits", "V") for v in u_limits)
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
                    atol=None if tolerances is None else tolerances.tolist(), position_unit=position_unit,
                    load_force=load_force)
    return EmulatedLoopResponse(t=t, r=r, gains=g, y=y, x_p=(run.x_p * M_TO_CM - op) / f, u=run.u, e=e,
                       integrals=integ, step=step, reference_kind=kind, operating_point=op / f, settings=settings,
                       run=run, command_unit=command_unit, position_unit=position_unit)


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
        ``{"all": EmulatedLoopResponse, "no <effect>": EmulatedLoopResponse, ...}``.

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
