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
(eq. (18) starts from 0).  Every nonlinearity can be switched off on its own
(``noise``, ``quantise``, ``saturate``, ``friction``, ``valve_lag``); see
:func:`effects_study`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ._checks import gains_array
from .closedloop import make_reference, sample_times
from .defaults import HORIZON, TS
from .emulator import EHAParams, EmulatorRun, run_loop
from .measurement import M_TO_CM
from .metrics import error_integrals, step_metrics
from .pid import PIDBank
from .response import ClosedLoopResponse

__all__ = ["RigResponse", "run_closed_loop", "effects_study", "EFFECTS"]

EFFECTS = ("noise", "quantise", "saturate", "friction", "valve_lag")


@dataclass(frozen=True, kw_only=True)
class RigResponse(ClosedLoopResponse):
    """Closed-loop responses of n gain sets on the emulated rig.

    A :class:`ehatools.response.ClosedLoopResponse` (``to_frame()``, ``plot()``): ``t`` and
    ``r`` (nt,), ``gains`` (n, 3), ``y`` (the measured position), ``u`` (the command applied
    after saturation and DAC [V]) and ``e = r - y`` (n, nt); positions are deviations from
    the operating point [cm].  ``integrals`` are over k = 0 .. duration/Ts - 1; ``step``
    (step references only) has final value = the step amplitude.

    Attributes
    ----------
    x_p : numpy.ndarray, shape (n, nt)
        True piston position, deviation from the operating point [cm].
    operating_point : float
        x0 position [cm].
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


def run_closed_loop(gains, reference="step", duration=HORIZON, params: EHAParams = EHAParams(), Ts=TS,
                    x0=None, amplitude=1.0, frequency=0.1, phase=0.0, disturbance=None, noise=True,
                    quantise=True, saturate=True, friction=True, valve_lag=True, seed=0,
                    derivative="backward", N=None, n_sub=None, u_limits=None) -> RigResponse:
    """Run the PID loop on the emulated rig for n gain sets at once.

    Parameters
    ----------
    gains : DesignSpace or array_like, shape (n, 3)
        Kp [V/cm], Ki [V/(cm s)], Kd [V s/cm] per gain set.
    reference : {"step", "sine"} or array_like
        Reference deviation from the operating point [cm]
        (:func:`ehatools.closedloop.make_reference`).
    duration : float
        Horizon [s]; samples k = 0 .. duration/Ts - 1.
    params : EHAParams
        Rig parameters.
    Ts : float
        Sample interval [s].
    x0 : array_like, shape (4,), optional
        Operating point (x_p [m], v_p [m/s], P_L [Pa], x_v [-]); default mid-stroke at rest.
    amplitude, frequency, phase : float
        Reference step height / sine amplitude [cm], sine frequency [Hz], phase [rad].
    disturbance : array_like, optional
        Disturbance force d_u [N]: scalar, (nt,) or (n, nt), held over each interval.
    noise, quantise, saturate, friction, valve_lag : bool
        Sensor noise, ADC/DAC quantisation, +-u_max saturation (with the PID's clamping
        anti-windup), friction, valve lag.
    seed : int
        Seed of the sensor noise (the same noise sequence for every gain set).
    derivative, N
        PID derivative form and filter coefficient [1/s], see :class:`ehatools.pid.PIDBank`.
    n_sub : int, optional
        RK4 substeps per sample (default from the fastest eigenvalue).
    u_limits : (float, float), optional
        Command limits of the PID (clamping anti-windup) [V], within the valve's
        ``(-params.u_max, params.u_max)`` (the default); ignored with ``saturate=False``.

    Returns
    -------
    RigResponse

    Examples
    --------
    One gain set on the emulated rig, a 1 cm step for 2 s (40 samples of Ts = 0.05 s):

    >>> import ehatools as eha
    >>> run = eha.run_closed_loop([0.6, 0.05, 0.001], duration=2.0)
    >>> run.y.shape                                   # (gain sets, samples)
    (1, 40)
    >>> round(float(run.integrals.ise[0]), 4)         # [cm^2 s]
    0.3544
    """
    g = gains_array(gains)
    n = g.shape[0]
    t = sample_times(duration, Ts)
    r = make_reference(reference, t, amplitude=amplitude, frequency=frequency, phase=phase)
    x0 = np.array((params.stroke / 2, 0.0, 0.0, 0.0) if x0 is None else x0, dtype=float)
    if x0.shape != (4,):
        raise ValueError(f"x0 must be one operating point of 4 states, got shape {x0.shape}")
    op = x0[0] * M_TO_CM
    if u_limits is None:
        u_limits = (-params.u_max, params.u_max)
    lo, hi = (float(v) for v in u_limits)
    if not (-params.u_max <= lo < hi <= params.u_max):
        raise ValueError(f"u_limits = {tuple(u_limits)} must satisfy -u_max <= low < high <= u_max with the "
                         f"valve's u_max = {params.u_max:g} V")
    bank = PIDBank(g, Ts, derivative=derivative, N=N, u_limits=(lo, hi) if saturate else None)
    run = run_loop(bank.step, op + r, Ts, params, n=n, x0=x0, disturbance=disturbance, noise=noise,
                   quantise=quantise, saturate=saturate, friction=friction, valve_lag=valve_lag,
                   seed=seed, n_sub=n_sub)
    y = run.y - op
    e = r[None, :] - y
    integ = error_integrals(t, e)
    step = None
    if isinstance(reference, str) and reference == "step":
        step = step_metrics(t, y, final_value=np.full(n, amplitude), reference=amplitude)
    settings = dict(reference=reference if isinstance(reference, str) else "array", duration=duration,
                    Ts=Ts, amplitude=amplitude, frequency=frequency, phase=phase, noise=noise,
                    quantise=quantise, saturate=saturate, friction=friction, valve_lag=valve_lag,
                    seed=seed, derivative=derivative, N=N, disturbance=disturbance is not None)
    return RigResponse(t=t, r=r, gains=g, y=y, x_p=run.x_p * M_TO_CM - op, u=run.u, e=e,
                       integrals=integ, step=step, operating_point=op, settings=settings, run=run)


def effects_study(gains, effects=EFFECTS, **kw) -> dict:
    """The loop with all effects, then with each effect switched off alone.

    Parameters
    ----------
    gains : array_like, shape (n, 3)
        Kp [V/cm], Ki [V/(cm s)], Kd [V s/cm].
    effects : sequence of str
        Switch names from :data:`EFFECTS`.
    **kw
        Further arguments of :func:`run_closed_loop` (reference, amplitude, ...).

    Returns
    -------
    dict
        ``{"all": RigResponse, "no <effect>": RigResponse, ...}``.
    """
    bad = [e for e in effects if e not in EFFECTS]
    if bad:
        raise ValueError(f"unknown effects {bad}; choose from {EFFECTS}")
    out = {"all": run_closed_loop(gains, **kw)}
    for name in effects:
        out[f"no {name}"] = run_closed_loop(gains, **{**kw, name: False})
    return out
