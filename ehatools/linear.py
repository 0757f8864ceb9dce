"""Linear models of an emulator scenario: Jacobian at the operating point, ZOH at Ts.

For the frequency-domain criteria (Ms, margins, :func:`ehatools.margins.loop_margins`)
on each scenario of :mod:`ehatools.uncertainty`, the nonlinear emulator
(:func:`ehatools.emulator.rhs`) is linearised at an operating point x0
(default mid-stroke at rest, ``P_L = 0``, ``x_v = 0``, ``u = 0``):

    dx/dt = A dx + B du,   A = d rhs/dx,  B = d rhs/du   (central differences)
    y = C x,               C = [100, 0, 0, 0]            (metres -> centimetres; 1000 for mm, 1 for m)

The valve lag is the state ``x_v`` (eq. (9)), so it is inside A and B.  The
model is then discretised with a zero-order hold at Ts (``control.c2d``,
method ``"zoh"``): the sampled loop of :func:`ehatools.emulator.run_loop`
measures ``y_k`` at ``t_k`` and holds the command computed from it over
``[t_k, t_k + Ts)`` (DAC output at the sample instant, as on the NI PCI-6221
with software timing): there is no further whole-sample DAQ delay, so the ZOH
model has the one-sample delay of the sampled loop and nothing more.

Friction: the smoothed Coulomb term ``F_c tanh(v/v_s)`` has the slope
``F_c/v_s`` at ``v = 0``; ``friction="local"`` keeps it (the local Jacobian),
``friction="viscous"`` keeps only ``b`` (the slope of the friction law away from
rest, what a moving piston sees), ``friction=False`` drops both.  Up to
``0.5 pi/Ts`` the three agree to within 10 % (nominal parameters; tested): the damping
acts mostly on the hydraulic resonance (~1000 rad/s), far above.

Measurement effects (noise, quantisation, saturation) are not in the linear model.
"""

from __future__ import annotations

import numpy as np
import control as ct

from dataclasses import replace

from .emulator import held_pressure, rhs
from .params import EHAParams
from .measurement import M_TO_CM, cm_per_unit

__all__ = ["linearise", "load_voltage", "FRICTION_MODES"]

FRICTION_MODES = ("local", "viscous", False)


def linearise(params: EHAParams = EHAParams(), Ts=0.05, x0=None, friction="local",
              position_unit="cm") -> ct.StateSpace:
    """Discrete linear model command [V] -> measured position [cm, or position_unit] of one emulator scenario.

    Parameters
    ----------
    params : EHAParams
        Emulator scenario (parameters).
    Ts : float
        Sample interval [s].
    x0 : array_like, shape (4,), optional
        Operating point x_p [m], v_p [m/s], P_L [Pa], x_v [-] (default mid-stroke at rest, the load
        pressure holding ``load_force``); the command there is ``u0 = (x_v u_max + valve_offset) /
        command_gain`` [command unit] (the spool at rest).
    friction : {"local", "viscous", False}
        Friction in the Jacobian (module docstring).
    position_unit : {"cm", "mm", "m"}
        Unit of the output (default cm, the emulator's).

    Returns
    -------
    control.StateSpace
        Discrete (dt = Ts) SISO model, states deviations of x_p [m], v_p [m/s], P_L [Pa],
        x_v [-]; input [V]; output [position_unit].

    Raises
    ------
    ValueError
        Ts not finite positive, a bad ``x0`` or ``friction``.
    """
    if not (isinstance(Ts, (int, float)) and np.isfinite(Ts) and Ts > 0):
        raise ValueError(f"Ts must be a finite positive number of seconds, got {Ts!r}")
    if friction not in FRICTION_MODES:
        raise ValueError(f"friction must be one of {FRICTION_MODES}, got {friction!r}")
    A, B, _ = _jacobian(params, x0, friction)
    C = np.array([[M_TO_CM / cm_per_unit(position_unit), 0.0, 0.0, 0.0]])
    sysc = ct.ss(A, B.reshape(4, 1), C, [[0.0]])
    return ct.c2d(sysc, Ts, method="zoh")


def _jacobian(params, x0, friction):
    """(A, B_u, B_d) of the emulator's right-hand side at x0 (central differences): the state,
    command [V] and disturbance force [N] derivatives."""
    p = params if friction != "viscous" else replace(params, coulomb_friction=0.0)
    x = np.array((p.stroke / 2, 0.0, held_pressure(p), 0.0) if x0 is None else x0, dtype=float)
    if x.shape != (4,) or not np.all(np.isfinite(x)) or not 0 < x[0] < p.stroke:
        raise ValueError(f"x0 must be 4 finite states with the piston strictly inside the stroke, got {x0!r}")
    u0 = (x[3] * p.u_max + p.valve_offset) / p.command_gain     # the command that holds the spool at x_v
    scale = np.array([1e-7, 1e-6, 1.0, 1e-7])
    use_f = friction is not False
    A = np.empty((4, 4))
    for j in range(4):
        dx = np.zeros(4)
        dx[j] = scale[j]
        A[:, j] = ((rhs((x + dx)[:, None], u0, 0.0, p, use_f) - rhs((x - dx)[:, None], u0, 0.0, p, use_f))[:, 0]
                   / (2 * scale[j]))
    du = 1e-3
    B = ((rhs(x[:, None], u0 + du, 0.0, p, use_f) - rhs(x[:, None], u0 - du, 0.0, p, use_f)) / (2 * du))
    dd = 1.0
    Bd = ((rhs(x[:, None], u0, dd, p, use_f) - rhs(x[:, None], u0, -dd, p, use_f)) / (2 * dd))[:, 0]
    return A, B, Bd


def load_voltage(force, params: EHAParams = EHAParams(), x0=None, friction="local"):
    """The valve-input load [V] of the linear loop that stands for a load force [N] on the emulator.

    The model's ``reference="load", load_voltage=d`` (:func:`ehatools.closedloop.simulate_batch`)
    adds ``d`` [V] to the command at the plant input (``y = P (u + d)``); the emulator's
    ``reference="load", load_force=F`` (:func:`ehatools.emulated_loop.run_closed_loop`; or
    ``disturbance=F``) is a force [N] on the piston that opposes positive motion.  Both drive
    the integrating plant at a steady velocity; ``d = F g_F / g_u`` gives the same one, with
    ``g_u`` and ``g_F`` the steady-state piston velocities per V and per N of the linearised emulator
    (:func:`linearise`'s Jacobian without the position state, whose A is invertible).

    Parameters
    ----------
    force : float or array_like
        Load force [N] (positive opposes positive motion).
    params : EHAParams
        Emulator scenario (parameters).
    x0, friction
        Operating point and friction of the linearisation, as in :func:`linearise`.

    Returns
    -------
    float or numpy.ndarray
        The equivalent load at the valve input [V] (negative for a positive force).

    Raises
    ------
    ValueError
        A non-finite force, or as :func:`linearise`.
    """
    f = np.asarray(force, dtype=float)
    if not np.all(np.isfinite(f)):
        raise ValueError(f"force must be finite [N], got {force!r}")
    if friction not in FRICTION_MODES:
        raise ValueError(f"friction must be one of {FRICTION_MODES}, got {friction!r}")
    A, B, Bd = _jacobian(params, x0, friction)
    Ar = A[1:, 1:]                                  # velocity, load pressure, spool: no integrator
    g_u = -np.linalg.solve(Ar, B[1:, 0])[0]         # steady velocity per V [m/s/V]
    g_f = -np.linalg.solve(Ar, Bd[1:])[0]           # steady velocity per N [m/s/N]
    out = f * (g_f / g_u)
    return float(out) if out.ndim == 0 else out
