"""Nonlinear emulator of the paper's electro-hydraulic rig (eqs. (1)-(9)).

The plant is the paper's symmetric load-pressure model of a valve-controlled
cylinder, with the states

    x = [x_p, v_p, P_L, x_v]   piston position [m], velocity [m/s],
                               load pressure [Pa], spool position [-] (-1..1)

and the equations

    dx_p/dt = v_p                                                   (1)
    m dv_p/dt = A_p P_L - F_f(v_p) - d_u                            (4)
    V_t/(4 beta_e) dP_L/dt = Q_L - C_T P_L - A_p v_p                (6)
    Q_L = K x_v s(P_s - sgn(x_v) P_L)                               (7)
    dx_v/dt = (k_v u - x_v) / tau_v                                 (9)

with eq. (9)'s ``+ k_v u`` sign (eq. (10) of the paper prints ``- k_v/tau_v u``,
a sign typo) and ``k_v = 1/u_max`` so that full command ``u = 10 V`` opens the
spool fully (``x_v = 1``).  The paper's extra flow ``Q_S`` in eq. (7) is not
defined there and is taken as zero.

Modelling choices (all switchable or documented here):

* **Orifice.**  ``s(dp) = dp / (dp**2 + dp_lam**2)**(1/4)`` is a signed square
  root with a laminar regularisation: it equals ``sgn(dp) sqrt(|dp|)`` for
  ``|dp| >> dp_lam`` and is linear with the finite slope ``1/sqrt(dp_lam)``
  near zero, so the Jacobian stays bounded when the valve pressure drop
  vanishes (piston held against a stop) or reverses (flow back to supply).
  The flow gain is calibrated with the same function:
  ``K = Q_N / s(dp_N)``, so full command at the rated drop gives exactly the
  rated flow (4WREE6, 40 L/min at 70 bar).
* **Friction.**  ``F_f = b v + F_c tanh(v / v_s)``: viscous plus Coulomb,
  smoothed by tanh (no chattering; no Stribeck term).
* **End stops.**  Inelastic stops at 0 and ``stroke``: after every integrator
  substep the position is projected onto ``[0, stroke]`` and a velocity that
  points into the stop is set to zero (impact); while the piston rests on a
  stop and the net force pushes into it, the RHS sets the acceleration to
  zero (contact), so the load pressure builds up against the stop instead of
  leaking through the projection.  The piston never passes a stop.
* **Pressure bound.**  After every substep ``P_L`` is projected onto
  ``[-P_s, P_s]`` (the chamber pressures of a valve-controlled cylinder lie
  between tank and supply; the relief valve).  With the regularised orifice
  this bound is reached only against a stop.
* **Effective area.**  The paper's model has one piston area.  For the
  single-rod 63/30 mm cylinder ``A_p`` is the mean of the bore area
  ``A_A = 3.117e-3 m^2`` and the annulus ``A_B = 2.410e-3 m^2``
  (``A_p = 2.764e-3 m^2``), and ``V_t`` is the sum of both chamber volumes at
  full stroke plus the hose volume (eq. (6) at mid-stroke).

Integrator (``method``): by default the compiled Rosenbrock-W method of
:mod:`ehatools._fastcore`, in which the spool follows eq. (9)'s exact solution over
each interval (the command is held) and (x_p, v_p, P_L) take error-controlled steps
(:data:`ROSENBROCK_ATOL`).  The reference ``method="rk4"``: fixed-step classical
Runge-Kutta (RK4) with ``n_sub`` substeps per sample interval, vectorised over
configurations (state arrays ``(4, n)``; the sampled record :class:`EmulatorRun` is
(n, N), the orientation of :mod:`ehatools.response`).
Scenario batches: a :class:`ParamColumns` gives each column its own emulator
parameters (the RHS constants become (n,) arrays) and ``n_sub`` may be an array,
each column taking its own substeps (:func:`step_batch`).
The substep is sized from the fastest eigenvalue of the Jacobian over the
operating envelope (:func:`fastest_eigenvalue`), ``h |lambda|max <= 2``,
inside RK4's stability region (2.78 on the real axis, 2.83 on the imaginary).

Sampling: the command is held over each sample interval (zero-order hold).
The measurement chain at the sample instants -- saturation and 16-bit DAC on
the command, the draw-wire sensor with noise and 16-bit ADC on the position,
measured positions in centimetres [cm] -- is :mod:`ehatools.measurement`;
:func:`run_open_loop` drives the emulator through it with a command, :func:`run_loop` closes a
loop through it with any controller law (the engine beneath
:func:`ehatools.emulated_loop.run_closed_loop`); docs/guide/simulation.md has the table of the
levels of simulation.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import lru_cache
import math

import numpy as np

from . import _fastcore
from ._checks import DataError, check_finite, noise_seeds, positive_ts
from ._fastcore import (C_AREA, C_COMMAND_GAIN, C_COULOMB, C_DP_LAM, C_GAMMA, C_INV_TAU, C_INV_UMAX, C_INV_VS, C_KQ,
                        C_LEAKAGE, C_LOAD_FORCE, C_MASS, C_PS, C_STROKE, C_VALVE_OFFSET, C_VISCOUS, M_GAIN, M_HALF,
                        M_LSB, M_UMAX, N_CONSTS, N_MEAS, N_REC, PID_A_D, PID_B_D, PID_C_D, PID_D_D, PID_FT, PID_HI,
                        PID_KI_TS, PID_KP, PID_LO, PID_R0, PID_ROWS_1DOF, PID_ROWS_2DOF, PID_WB, PID_WC, PID_X_D,
                        PID_X_I)
from .measurement import dac, sensor
from .pid import PIDBank
from .metrics import error_integrals
from .response import Response
from .params import EHAParams, orifice_sqrt

__all__ = [
    "rhs", "orifice_sqrt", "fastest_eigenvalue", "substeps",
    "step_batch", "run_open_loop", "run_loop", "EmulatorRun", "MAX_SUBSTEPS", "ParamColumns",
    "scenario_substeps", "COMMON_FIELDS", "METHODS", "DEFAULT_METHOD", "ROSENBROCK_ATOL", "MAX_STEPS",
    "held_pressure", "integrator_method", "rosenbrock_atol",
]

#: The emulator's integrators: "rosenbrock", the compiled error-controlled ROS34PW2 (default), and
#: "rk4", the fixed-step classical Runge-Kutta reference (numpy, substeps from the fastest eigenvalue).
METHODS = ("rosenbrock", "rk4")
DEFAULT_METHOD = "rosenbrock"


def integrator_method(method, n_sub=None):
    """Check an emulator integrator name (and that RK4 substeps come only with ``"rk4"``).

    Parameters
    ----------
    method : str
        One of :data:`METHODS`.
    n_sub : int or array_like of int, optional
        RK4 substeps per sample, if given.

    Returns
    -------
    str
        ``method``.
    """
    if not isinstance(method, str) or method not in METHODS:
        raise DataError(f"method must be one of {METHODS}, got {method!r}")
    if method == "rosenbrock" and n_sub is not None:
        raise DataError("n_sub (RK4 substeps per sample) applies to method='rk4' only; the Rosenbrock "
                        "method chooses its own steps")
    return method


def rosenbrock_atol(atol, method):
    """Check the Rosenbrock step control's tolerances ``atol`` given with integrator ``method``.

    Parameters
    ----------
    atol : array_like of 3 float, or None
        Tolerances for (x_p [m], v_p [m/s], P_L [Pa]); None for the default.
    method : str
        The integrator, already checked by :func:`integrator_method`.

    Returns
    -------
    numpy.ndarray of shape (3,), or None
        The tolerances [m, m/s, Pa], or None where none were given.
    """
    if atol is None:
        return None
    if method != "rosenbrock":
        raise DataError(f"atol (the Rosenbrock step control's tolerances) applies to method='rosenbrock' only, "
                        f"got method={method!r}")
    try:
        a = np.asarray(atol, dtype=float)
    except (TypeError, ValueError):
        raise DataError(f"atol must be 3 positive tolerances for (x_p [m], v_p [m/s], P_L [Pa]), got {atol!r}") \
            from None
    if a.shape != (3,) or not np.all(np.isfinite(a)) or np.any(a <= 0):
        raise DataError(f"atol must be 3 positive tolerances for (x_p [m], v_p [m/s], P_L [Pa]), got {atol!r}")
    return a


MAX_SUBSTEPS = 2000  # RK4 substeps per sample beyond which the parameters are refused as too stiff
# Why 2000: one RK4 substep of one configuration costs about 0.1 ms here (measured: 1000 substeps of one
# sample in 0.11 s), so 2000 substeps are about 0.2 s per sample, 45 s for a 10 s run at Ts = 0.05 s.
# A stiffer configuration (e.g. a 0.05 kg moving mass: about 1e4 substeps, over 200 s per run) is refused up front
# with the cause named, instead of running for minutes.  The nominal parameters need 42.
_STATE_NAMES = ("x_p", "v_p", "P_L", "x_v")

#: Error weights of the Rosenbrock step control: the largest accepted local error estimate per step
#: for x_p [m], v_p [m/s] and P_L [Pa].  The position is what the sensor samples, and in open loop it
#: integrates the velocity's error, so both are held tight; the load pressure
#: is left to the L-stable method, which damps its stiff transient (the hydraulic mode, far above the
#: sampling rate) instead of resolving it.  The spool x_v follows eq. (9)'s exact solution.
ROSENBROCK_ATOL = (3e-7, 3e-5, 1e9)
#: Rosenbrock steps within one sample interval beyond which a column is refused as too stiff.
MAX_STEPS = 100_000


def _fast_consts(p, n):
    """The RHS constants as a contiguous (N_CONSTS, n) array, one column per state column (rows
    :data:`ehatools._fastcore.C_PS` ...)."""
    c = _consts(p)
    return np.ascontiguousarray(np.stack([np.broadcast_to(np.asarray(v, dtype=float), (n,)) for v in c]))


def _error_scale(n, atol=None):
    """1 / atol (checked by :func:`rosenbrock_atol`; default :data:`ROSENBROCK_ATOL`) per integrated
    state (x_p, v_p, P_L) and column, (3, n)."""
    a = np.asarray(ROSENBROCK_ATOL if atol is None else atol, dtype=float)
    return np.array(np.broadcast_to((1.0 / a)[:, None], (3, n)), order="C")   # writable: one compiled signature


def _rosenbrock_interval(x, u, d, Ts, p, h, consts, scale, friction, valve_lag):
    """One sample interval of every column of x (4, n), in place; h (n,) trial steps [s], updated."""
    u, d = np.require(u, float, "CW"), np.require(d, float, "CW")   # a read-only view: another signature
    j, status = _fastcore.step_columns(x, u, d, Ts, h, consts, friction, valve_lag, scale, MAX_STEPS)
    if j >= 0:
        _integration_failure(p, j, status, None)
    return x


def _integration_failure(p, j, status, k):
    where = f"column {j}" + ("" if k is None else f", sample {k}")
    if isinstance(p, ParamColumns):
        where += f" (scenario {int(p.index[j])}: {p.scenarios[int(p.index[j])]!r})"
    if status == -2:
        raise ValueError(f"the parameters make the ODE too stiff for the Rosenbrock integrator at {where}: "
                         f"more than MAX_STEPS = {MAX_STEPS} steps in one sample interval; choose physical "
                         f"values (mass, valve_tau, friction_vs, bulk_modulus/total_volume)")
    raise ValueError(f"the emulator's state became non-finite at {where}; check the parameters and the "
                     f"command (a diverging simulation)")


@lru_cache(maxsize=64)
def _consts_one(p: EHAParams):
    """The RHS constants of one parameter set: a tuple of N_CONSTS floats in the rows of the compiled
    core's constants array (``_fastcore.C_PS`` ...)."""
    c = [0.0] * N_CONSTS
    c[C_PS], c[C_KQ], c[C_DP_LAM], c[C_AREA], c[C_MASS] = p.supply_pressure, p.flow_gain, p.dp_lam, p.area, p.mass
    c[C_VISCOUS], c[C_COULOMB], c[C_INV_VS] = p.viscous_friction, p.coulomb_friction, 1.0 / p.friction_vs
    c[C_GAMMA], c[C_LEAKAGE] = 4 * p.bulk_modulus / p.total_volume, p.leakage
    c[C_INV_UMAX], c[C_INV_TAU], c[C_STROKE] = 1.0 / p.u_max, 1.0 / p.valve_tau, p.stroke
    c[C_LOAD_FORCE], c[C_VALVE_OFFSET], c[C_COMMAND_GAIN] = p.load_force, p.valve_offset, p.command_gain
    return tuple(c)


def _consts(p):
    return p.consts if isinstance(p, ParamColumns) else _consts_one(p)


#: Fields every scenario of a :class:`ParamColumns` batch must share: the measurement chain
#: (sensor, DAC) and the stroke act on all columns at once.
COMMON_FIELDS = ("stroke", "u_max", "daq_range", "daq_bits", "sensor_span", "sensor_noise")


class ParamColumns:
    """Emulator parameters per state column: column j is integrated with ``scenarios[index[j]]``.

    The scenario batch of :func:`ehatools.scenarios.run_scenarios`: the constants of
    :func:`rhs` become arrays of shape (n,) (one value per column), so gain sets
    times scenarios run as one state array (4, n).  Column j of a batch gives the
    same floating-point result as a run with ``scenarios[index[j]]`` alone (the
    RHS is elementwise).

    Parameters
    ----------
    scenarios : sequence of EHAParams
        The scenarios (emulator parameters) [-].
    index : array_like of int, shape (n,)
        Scenario of each column [-].

    Raises
    ------
    ValueError
        If a scenario is not an :class:`EHAParams`, an index is out of range, or the
        scenarios differ in one of :data:`COMMON_FIELDS` (the field is named).
    """

    def __init__(self, scenarios, index):
        scen = tuple(scenarios)
        if not scen:
            raise ValueError("scenarios: need at least one EHAParams")
        for i, s in enumerate(scen):
            if not isinstance(s, EHAParams):
                raise ValueError(f"scenarios[{i}] must be an EHAParams, got {type(s).__name__}")
        for name in COMMON_FIELDS:
            vals = {getattr(s, name) for s in scen}
            if len(vals) > 1:
                raise ValueError(f"scenarios differ in {name} ({sorted(vals)}); the measurement chain and "
                                 f"the stroke ({', '.join(COMMON_FIELDS)}) must be common to a batch")
        idx = np.asarray(index)
        if idx.ndim != 1 or not np.issubdtype(idx.dtype, np.integer) or (idx.size and (
                idx.min() < 0 or idx.max() >= len(scen))):
            raise ValueError(f"index must be a 1-D integer array in 0..{len(scen) - 1}, got {index!r}")
        self.scenarios, self.index = scen, idx
        per = np.array([_consts_one(s) for s in scen]).T          # (N_CONSTS, n_scenarios)
        common = {C_INV_UMAX, C_STROKE}                            # 1/u_max and stroke: scalars
        self.consts = tuple(float(per[i, 0]) if i in common else per[i][idx] for i in range(per.shape[0]))
        ref = scen[0]
        for name in COMMON_FIELDS:
            setattr(self, name, getattr(ref, name))
        self.lsb = ref.lsb
        self.supply_pressure = self.consts[C_PS]

    def __len__(self):
        return self.index.size

    def head(self, k):
        """The first k columns.

        Parameters
        ----------
        k : int
            Number of leading columns to keep [-].

        Returns
        -------
        ParamColumns
            A ParamColumns whose per-column constants are views of this one's.
        """
        new = object.__new__(ParamColumns)
        new.__dict__.update(self.__dict__)
        new.index = self.index[:k]
        new.consts = tuple(c[:k] if isinstance(c, np.ndarray) else c for c in self.consts)
        new.supply_pressure = new.consts[C_PS]
        return new


def scenario_substeps(scenarios, Ts: float, friction: bool = True, max_substeps: int = MAX_SUBSTEPS,
                      index0: int = 0) -> int:
    """RK4 substeps for a batch of scenarios: those of the stiffest one.

    The default of :func:`run_loop` on a :class:`ParamColumns` without ``n_sub``: every
    column then takes the substeps the stiffest scenario needs (:func:`substeps`), a
    smaller step than the others need, never a larger one.
    (:func:`ehatools.scenarios.run_scenarios` instead passes each column its own
    scenario's substeps, :func:`step_batch` with an ``n_sub`` array.)

    Parameters
    ----------
    scenarios : sequence of EHAParams
    Ts : float
        Sample interval [s].
    friction : bool
        Whether friction is in the model.
    max_substeps : int
        Largest accepted substeps per sample [-].
    index0 : int
        Index of the first scenario in the messages [-] (for a slice of a larger batch).

    Returns
    -------
    int
        Substeps per sample interval [-].

    Raises
    ------
    ValueError
        If a scenario needs more than ``max_substeps``: the message names the
        scenario's index and its parameters.
    """
    n = 1
    for i, s in enumerate(scenarios):
        try:
            n = max(n, substeps(s, Ts, friction, max_substeps=max_substeps))
        except ValueError as exc:
            raise ValueError(f"scenario {index0 + i} is too stiff: {exc}; scenario {index0 + i} = {s!r}") from None
    return n


def rhs(x, u, d, params: EHAParams, friction: bool = True):
    """State derivative of eqs. (1), (4), (6)-(9), vectorised over columns.

    Parameters
    ----------
    x : numpy.ndarray, shape (4, n)
        States x_p [m], v_p [m/s], P_L [Pa], x_v [-].
    u : array_like, shape (n,) or scalar
        Valve command [V] (already saturated if saturation is wanted).
    d : array_like, shape (n,) or scalar
        External disturbance force d_u [N] (opposes positive motion, eq. (4)).
    params : EHAParams or ParamColumns
        Emulator parameters (a :class:`ParamColumns` gives each column its own scenario).
    friction : bool
        Include viscous and Coulomb friction.

    Returns
    -------
    numpy.ndarray, shape (4, n)
        Derivatives [m/s, m/s^2, Pa/s, 1/s].
    """
    (ps, kq, dp_lam, area, mass, b, fc, inv_vs, gamma, ct, inv_umax, inv_tau, stroke, f_load, u_off,
     k_cmd) = _consts(params)
    xp, vp, pl, xv = x[0], x[1], x[2], x[3]
    out = np.empty(np.shape(x))
    dp = ps - np.sign(xv) * pl
    q = (kq * xv) * orifice_sqrt(dp, dp_lam)                    # eq. (7)
    force = area * pl - d - f_load
    if friction:
        force = force - b * vp - fc * np.tanh(vp * inv_vs)
    out[0] = vp
    out[1] = force / mass
    # contact: against a stop and pushed into it, the stop takes the force (no acceleration);
    # only a column at a stop can be blocked, so the mask is built only when one is there
    if xp.size and (xp.max() >= stroke or xp.min() <= 0):
        blocked = ((xp >= stroke) & (vp >= 0) & (force > 0)) | ((xp <= 0) & (vp <= 0) & (force < 0))
        if blocked.any():
            out[1][blocked] = 0.0
    out[2] = gamma * (q - ct * pl - area * vp)
    out[3] = ((k_cmd * np.asarray(u) - u_off) * inv_umax - xv) * inv_tau
    return out


def fastest_eigenvalue(params: EHAParams, friction: bool = True) -> float:
    """Largest Jacobian eigenvalue modulus of :func:`rhs` over the operating envelope.

    The Jacobian is taken by central differences at mid-stroke, v_p in
    {0, +-0.5 m/s}, P_L in {0, +-0.5 P_s, +-0.99 P_s}, x_v in {0, +-0.5, +-1}
    (with the matching steady command u = x_v u_max).

    Parameters
    ----------
    params : EHAParams
    friction : bool
        Include friction (its tanh slope at v = 0 is the fastest mode of the nominal parameters).

    Returns
    -------
    float
        max |lambda| [1/s].
    """
    p = params
    grid = np.array(np.meshgrid([0.0], [0.0, 0.5, -0.5],
                                p.supply_pressure * np.array([0, 0.5, -0.5, 0.99, -0.99]),
                                [0.0, 0.5, -0.5, 1.0, -1.0], indexing="ij")).reshape(4, -1)
    grid[0] = p.stroke / 2
    scale = np.array([1e-6, 1e-6, 1.0, 1e-6])
    n = grid.shape[1]
    jac = np.empty((n, 4, 4))
    u = grid[3] * p.u_max
    for j in range(4):
        dx = np.zeros((4, 1))
        dx[j] = scale[j]
        jac[:, :, j] = ((rhs(grid + dx, u, 0.0, p, friction) - rhs(grid - dx, u, 0.0, p, friction))
                        / (2 * scale[j])).T
    return float(np.abs(np.linalg.eigvals(jac)).max())


@lru_cache(maxsize=64)
def substeps(params: EHAParams, Ts: float, friction: bool = True, h_lambda: float = 2.0,
             max_substeps: int = MAX_SUBSTEPS) -> int:
    """Number of RK4 substeps per sample interval so that ``h |lambda|max <= h_lambda``.

    Parameters
    ----------
    params : EHAParams
    Ts : float
        Sample interval [s].
    friction : bool
        Whether friction is in the model (it sets the fastest mode).
    h_lambda : float
        Target step times the fastest eigenvalue modulus [-].
    max_substeps : int
        Largest accepted number of substeps per sample [-] (default :data:`MAX_SUBSTEPS`).

    Returns
    -------
    int
        Substeps per sample interval [-] (the nominal parameters at Ts = 0.05 s: 42).

    Raises
    ------
    ValueError
        If more than ``max_substeps`` substeps would be needed: the parameters make the
        ODE too stiff for the explicit integrator (the message names the fastest
        eigenvalue and the substep count).
    """
    lam = fastest_eigenvalue(params, friction)
    n = max(1, math.ceil(Ts * lam / h_lambda))
    if n > max_substeps:
        raise ValueError(
            f"the parameters make the ODE too stiff for the RK4 integrator: the fastest eigenvalue "
            f"|lambda| = {lam:.4g} 1/s needs {n} substeps per sample (Ts = {Ts:g} s, h |lambda| <= "
            f"{h_lambda:g}), more than max_substeps = {max_substeps} (roughly {n * 1e-4:.2g} s of computing per "
            f"sample and configuration); choose physical values (e.g. mass "
            f"= {params.mass!r} kg, valve_tau = {params.valve_tau!r} s, friction_vs = "
            f"{params.friction_vs!r} m/s, bulk_modulus/total_volume) or a smaller Ts")
    return n


def _default_substeps(p, Ts, friction):
    if isinstance(p, ParamColumns):
        return scenario_substeps(p.scenarios, Ts, friction)
    return substeps(p, Ts, friction)


def _project(x, p: EHAParams):
    xp, vp, pl = x[0], x[1], x[2]
    low, high = xp <= 0.0, xp >= p.stroke
    if low.any() or high.any():
        x[0] = np.clip(xp, 0.0, p.stroke)
        x[1] = np.where((low & (vp < 0)) | (high & (vp > 0)), 0.0, vp)
    np.clip(pl, -p.supply_pressure, p.supply_pressure, out=x[2])
    return x


def step_batch(x, u, Ts, params: EHAParams, d=0.0, n_sub=None, friction=True, valve_lag=True,
               method=DEFAULT_METHOD):
    """Advance the emulator over one sample interval with the command held (ZOH).

    Parameters
    ----------
    x : numpy.ndarray, shape (4, n)
        States x_p [m], v_p [m/s], P_L [Pa], x_v [-] at the start of the interval.
    u : array_like, shape (n,) or scalar
        Valve command held over the interval [V].
    Ts : float
        Sample interval [s].
    params : EHAParams or ParamColumns
        Emulator parameters (one per column with :class:`ParamColumns`).
    d : array_like, shape (n,) or scalar
        Disturbance force held over the interval [N].
    n_sub : int or array_like of int, shape (n,), optional
        ``method="rk4"`` only: RK4 substeps; default :func:`substeps`.  An array gives each
        column its own substeps (sorted non-increasing); column j then equals a run with ``n_sub[j]``.
    friction : bool
        Include friction.
    valve_lag : bool
        If False the spool follows the command instantly
        (``x_v = (command_gain u - valve_offset)/u_max``).
    method : {"rosenbrock", "rk4"}
        Integrator (:data:`METHODS`): the error-controlled Rosenbrock-W method (default) or
        the fixed-step RK4 reference.

    Returns
    -------
    numpy.ndarray, shape (4, n)
        States at the end of the interval (a new array).

    Raises
    ------
    ValueError
        An unknown ``method``, ``n_sub`` given with ``method="rosenbrock"``, or a column whose
        state is not finite or that needs more than :data:`MAX_STEPS` steps (named).
    """
    p = params
    if integrator_method(method, n_sub) == "rosenbrock":
        x = np.array(x, dtype=float, copy=True)
        n = x.shape[1]
        u = np.ascontiguousarray(np.broadcast_to(np.asarray(u, dtype=float), (n,)))
        d = np.ascontiguousarray(np.broadcast_to(np.asarray(d, dtype=float), (n,)))
        return _rosenbrock_interval(x, u, d, float(Ts), p, np.full(n, float(Ts)), _fast_consts(p, n),
                                    _error_scale(n), friction, valve_lag)
    if n_sub is None:
        n_sub = _default_substeps(p, Ts, friction)
    if np.ndim(n_sub) == 1:
        return _step_columns(x, u, Ts, p, d, n_sub, friction, valve_lag)
    h = Ts / n_sub
    x = np.array(x, dtype=float, copy=True)
    u = np.broadcast_to(np.asarray(u, dtype=float), x.shape[1:])
    if not valve_lag:
        x[3] = _spool(u, p)
    for _ in range(n_sub):
        _rk4_step(x, u, d, p, h, friction, valve_lag)
    return x


def _spool(u, p):
    """Spool position without valve lag: (command_gain u - valve_offset) / u_max [-]."""
    c = _consts(p)
    return (c[C_COMMAND_GAIN] * u - c[C_VALVE_OFFSET]) / p.u_max


def _rk4_step(x, u, d, p, h, friction, valve_lag):
    """One classical RK4 substep of length h [s] on the states x (4, n), in place; then, without
    valve lag, the spool set to u/u_max, and the states projected onto their limits."""
    k1 = rhs(x, u, d, p, friction)
    k2 = rhs(x + 0.5 * h * k1, u, d, p, friction)
    k3 = rhs(x + 0.5 * h * k2, u, d, p, friction)
    k4 = rhs(x + h * k3, u, d, p, friction)
    x += (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
    if not valve_lag:
        x[3] = _spool(u, p)
    _project(x, p)


def _step_columns(x, u, Ts, p, d, n_sub, friction, valve_lag):
    """step_batch with substeps per column: column j takes n_sub[j] RK4 steps of Ts/n_sub[j].

    The columns are sorted by non-increasing n_sub, so at substep i the active columns are
    the prefix of those with n_sub > i (views, no copies); each column goes through exactly
    the operations of a run with its own scalar n_sub.
    """
    n_sub = np.asarray(n_sub)
    x = np.array(x, dtype=float, copy=True)
    if (n_sub.shape != x.shape[1:] or not np.issubdtype(n_sub.dtype, np.integer) or n_sub.size == 0
            or n_sub.min() < 1 or np.any(n_sub[1:] > n_sub[:-1])):
        raise ValueError(f"n_sub per column must be positive integers of shape {x.shape[1:]}, sorted "
                         f"non-increasing; got {n_sub!r}")
    h_all = Ts / n_sub
    u = np.broadcast_to(np.asarray(u, dtype=float), x.shape[1:])
    d = np.broadcast_to(np.asarray(d, dtype=float), x.shape[1:])
    if not valve_lag:
        x[3] = _spool(u, p)
    active = np.searchsorted(-n_sub, -np.arange(int(n_sub[0])), side="left")   # columns with n_sub > i
    cache = {}
    for k in active:
        if k not in cache:
            cache[k] = (p.head(k) if isinstance(p, ParamColumns) else p, h_all[:k], u[:k], d[:k])
        pk, h, uk, dk = cache[k]
        _rk4_step(x[:, :k], uk, dk, pk, h, friction, valve_lag)
    return x


def held_pressure(params):
    """The load pressure that holds the constant load force at rest, ``load_force / A_p`` [Pa].

    Bounded by the supply pressure ``+-P_s`` (the emulator's pressure bound): parameters whose supply
    cannot hold its load starts at the bound, and the load then moves the piston.

    Parameters
    ----------
    params : EHAParams or ParamColumns
        One configuration, or one per column.

    Returns
    -------
    float or numpy.ndarray, shape (n,)
        [Pa]; one value per column for a :class:`ParamColumns`.
    """
    if isinstance(params, ParamColumns):
        c = params.consts
        return np.clip(c[C_LOAD_FORCE] / c[C_AREA], -c[C_PS], c[C_PS])
    return float(np.clip(params.load_force / params.area, -params.supply_pressure, params.supply_pressure))


def _x0_array(x0, n, p: EHAParams):
    if x0 is None:               # mid-stroke at rest, the constant load held
        x = np.zeros((4, n))
        x[0], x[2] = p.stroke / 2, held_pressure(p)
        return x
    x0 = np.asarray(x0, dtype=float)
    if x0.shape[0] != 4:
        raise ValueError(f"x0 must have 4 states (x_p, v_p, P_L, x_v), got shape {x0.shape}")
    x = np.broadcast_to(x0.reshape(4, -1), (4, n)).copy()
    for i, name in enumerate(_STATE_NAMES):
        if not np.all(np.isfinite(x[i])):
            raise ValueError(f"x0: state {name} is not finite ({x0.reshape(4, -1)[i]})")
    if np.any(x[0] < 0) or np.any(x[0] > p.stroke):
        raise ValueError(f"x0: position must lie in [0, {p.stroke}] m")
    if np.any(np.abs(x[2]) > p.supply_pressure):
        raise ValueError(f"x0: load pressure P_L must lie in [-P_s, P_s] = +-{np.min(p.supply_pressure):g} Pa, "
                         f"got {x0.reshape(4, -1)[2]}")
    return x


@dataclass(frozen=True, kw_only=True)
class EmulatorRun(Response):
    """Sampled record of an emulator run, a :class:`ehatools.response.Response`.

    Arrays are (n, N) for n configurations (one row per configuration, time along the
    last axis, the package's one orientation) and (N,) for an open-loop run of a 1-D command.

    Attributes
    ----------
    t : numpy.ndarray, shape (N,)
        Sample instants [s].
    r : numpy.ndarray or None
        Reference [cm] as given, (N,) or (n, N) (closed loop only).
    y : numpy.ndarray
        Measured position at t_k [cm].
    u : numpy.ndarray
        Command applied over [t_k, t_k+Ts) after saturation and DAC [V].
    e : numpy.ndarray or None
        Error r - y the controller saw [cm] (closed loop only).
    integrals : ErrorIntegrals or None
        ISE [cm² s], IAE [cm s], ITAE [cm s²] of ``e`` (closed loop only).
    u_cmd : numpy.ndarray
        Requested command [V].
    x_p, v_p, P_L, x_v : numpy.ndarray
        True states at t_k [m, m/s, Pa, -].
    x_end : numpy.ndarray, shape (4, n)
        State after the last interval.
    """

    u_cmd: np.ndarray
    x_p: np.ndarray
    v_p: np.ndarray
    P_L: np.ndarray
    x_v: np.ndarray
    x_end: np.ndarray

    def _extra_signals(self) -> dict:
        return {"u_cmd [V]": self.u_cmd, "x_p [m]": self.x_p, "v_p [m/s]": self.v_p, "P_L [Pa]": self.P_L,
                "x_v [-]": self.x_v}


def _per_sample(arr, N, n, name):
    """``arr`` as an (n, N) array: scalar, (N,) shared by every configuration, or (n, N)."""
    if arr is None:
        return np.zeros((n, N))
    a = check_finite(arr, name)
    if a.ndim == 0:
        return np.full((n, N), float(a))
    if a.ndim == 1 and a.shape[0] == N:
        return np.broadcast_to(a, (n, N))
    if a.shape == (n, N):
        return a
    raise ValueError(f"{name} must be a scalar, shape ({N},) or ({n}, {N}) (configurations x samples); "
                     f"got {a.shape}")


def run_loop(controller, r, Ts, params: EHAParams = EHAParams(), n=1, x0=None, disturbance=None,
             noise=True, quantise=True, saturate=True, friction=True, valve_lag=True, seed=0,
             n_sub=None, method=DEFAULT_METHOD, atol=None, reference_origin=0.0):
    """Sampled feedback loop on the emulator for n configurations at once, with any controller law.

    The engine beneath :func:`ehatools.emulated_loop.run_closed_loop`, which runs PID gains in the
    record's units as deviations from an operating point; here the controller is any law and the
    positions are absolute [cm].  At each sample k: ``y_k`` = sensor(x(t_k)); ``u_k`` = dac(controller(r_k - y_k))
    (:func:`ehatools.measurement.sensor`, :func:`ehatools.measurement.dac`);
    the state is advanced over one interval with ``u_k`` and the disturbance held.

    Parameters
    ----------
    controller : PIDBank or callable
        A :class:`ehatools.pid.PIDBank` of n gain sets (or its ``step`` method), whose law then
        runs compiled with the plant; or any ``controller(e) -> u`` with e of shape (n,) [cm]
        and u [V].  An open-loop run (a command, no controller) is :func:`run_open_loop`.
    r : array_like, shape (N,) or (n, N)
        Reference position [cm]; (N,) is shared by every configuration.
    Ts : float
        Sample interval [s].
    params : EHAParams or ParamColumns
        Emulator parameters; a :class:`ParamColumns` of n columns runs each column on its own
        scenario (default substeps: the stiffest scenario's, :func:`scenario_substeps`).
    n : int
        Number of configurations (rows of the record).
    x0 : array_like, shape (4,) or (4, n), optional
        Initial state [m, m/s, Pa, -]; default mid-stroke at rest, with the load pressure that
        holds a constant ``load_force`` (:func:`held_pressure`; 0 without a load).
    disturbance : array_like, optional
        d_u [N], scalar, (N,) or (n, N), held over each interval.
    noise, quantise, saturate, friction, valve_lag : bool
        Switch sensor noise, ADC/DAC quantisation, command saturation, friction, valve lag.
    seed : int, None, numpy.random.SeedSequence / Generator, or sequence of int
        Seed of the sensor noise.  One int (or None, or a numpy seed object): all n
        configurations see the same noise
        sequence (common random numbers: differences between configurations come from
        the configurations, and a batch row equals a single run).  n ints: configuration
        i sees the sequence of ``seed[i]`` (independent repeated experiments), and its
        row equals the single run with ``seed=seed[i]``.
    n_sub : int or array_like of int, shape (n,), optional
        ``method="rk4"`` only: RK4 substeps per interval (per column, sorted non-increasing, see
        :func:`step_batch`).
    method : {"rosenbrock", "rk4"}
        Integrator, see :func:`step_batch`.
    atol : sequence of 3 float, optional
        ``method="rosenbrock"`` only: the step control's tolerances for (x_p [m], v_p [m/s],
        P_L [Pa]); default :data:`ROSENBROCK_ATOL`.
    reference_origin : float
        Position [cm] from which a 2-DOF PIDBank's set-point weights measure the reference: its
        proportional and derivative terms take ``e - (1 - b)(r - reference_origin)`` and
        ``e - (1 - c)(r - reference_origin)`` (the operating point, so that the weights act on
        the reference's deviation as in the linear loop).  Unused by a 1-DOF controller.

    Returns
    -------
    EmulatorRun
        Arrays of shape (n, N); ``e = r - y`` and its integrals.

    Raises
    ------
    ValueError
        No controller (None: use :func:`run_open_loop`); ``Ts`` not finite and positive; a non-finite
        sample of ``r`` or ``disturbance`` (the first one is named); an ``x0`` that is not finite, outside the stroke, or
        with ``|P_L| > P_s``; a seed sequence of the wrong length or with a negative entry; an
        unknown ``method``; ``atol`` with ``method="rk4"``, or not 3 positive numbers; a column that
        diverges or is too stiff (named).
    """
    if controller is None:
        raise ValueError("controller is None: an open-loop run (a command [V], no controller) is "
                         "run_open_loop(params, u, Ts)")
    return _run(controller, r, Ts, params, n, x0, disturbance, noise, quantise, saturate, friction, valve_lag, seed,
                n_sub, method, atol, reference_origin)


def _run(controller, r, Ts, params, n, x0, disturbance, noise, quantise, saturate, friction, valve_lag, seed,
         n_sub, method, atol, reference_origin=0.0):
    """The sampled loop of :func:`run_loop` and :func:`run_open_loop` (``controller=None``: ``r`` is the
    command [V])."""
    p = params
    Ts = positive_ts(Ts)
    method = integrator_method(method, n_sub)
    atol = rosenbrock_atol(atol, method)
    scale = _error_scale(n, atol) if method == "rosenbrock" else None
    r_given = check_finite(r, "r")
    N = r_given.shape[-1]
    r = _per_sample(r_given, N, n, "r")
    d = _per_sample(disturbance, N, n, "disturbance")
    if isinstance(p, ParamColumns) and len(p) != n:
        raise ValueError(f"params has {len(p)} columns, the loop has n = {n}")
    bank = controller if isinstance(controller, PIDBank) else getattr(controller, "__self__", None)
    if not (isinstance(bank, PIDBank) and (controller is bank or controller == bank.step)):
        bank = None
    if bank is not None and bank.n != n:
        raise ValueError(f"the PIDBank has {bank.n} gain sets, the loop has n = {n}")
    seed = noise_seeds(seed, n)
    if method == "rosenbrock" and (controller is None or bank is not None):
        return _run_compiled(bank, controller is None, r, r_given, d, Ts, p, n, x0, noise, quantise, saturate,
                             friction, valve_lag, seed, scale, float(reference_origin))
    weighted = bank is not None and bank.two_dof        # the law needs r beside e
    if bank is not None:
        controller = bank.step
    if method == "rosenbrock":
        h = np.full(n, Ts)
        consts = _fast_consts(p, n)

        def advance(x, u, dk):
            return _rosenbrock_interval(x, np.ascontiguousarray(u, dtype=float),
                                        np.ascontiguousarray(dk, dtype=float), Ts, p, h, consts, scale, friction,
                                        valve_lag)
    else:
        if n_sub is None:
            n_sub = _default_substeps(p, Ts, friction)

        def advance(x, u, dk):
            return step_batch(x, u, Ts, p, dk, n_sub, friction, valve_lag, method="rk4")
    z = _noise_draws(seed, N) if noise and p.sensor_noise > 0 else None
    x = _x0_array(x0, n, p)
    rec = {k: np.empty((n, N)) for k in ("u_cmd", "u", "y") + _STATE_NAMES}
    for k in range(N):
        y = sensor(x[0], p, None, z is not None, quantise, z=None if z is None else z[:, k])
        if controller is None:
            u_cmd = r[:, k]
        elif weighted:
            u_cmd = controller(r[:, k] - y, r[:, k] - reference_origin)
        else:
            u_cmd = np.broadcast_to(controller(r[:, k] - y), (n,))
        u = dac(u_cmd, p, saturate, quantise)
        for i, name in enumerate(_STATE_NAMES):
            rec[name][:, k] = x[i]
        rec["y"][:, k], rec["u_cmd"][:, k], rec["u"][:, k] = y, u_cmd, u
        x = advance(x, np.broadcast_to(u, (n,)), d[:, k])
    return _emulator_run(controller is None, r, r_given, rec, x, N, Ts)


def _emulator_run(open_loop, r, r_given, rec, x, N, Ts):
    t = np.arange(N) * Ts
    if open_loop:
        return EmulatorRun(t=t, r=None, e=None, x_end=x, **rec)
    e = r - rec["y"]
    return EmulatorRun(t=t, r=r_given, e=e, integrals=error_integrals(t, e), x_end=x, **rec)


def _run_compiled(bank, open_loop, r, r_given, d, Ts, p, n, x0, noise, quantise, saturate, friction, valve_lag,
                  seed, scale, reference_origin=0.0):
    """:func:`_run` with the PID law (or the open-loop command), sensor, DAC and plant compiled."""
    N = r.shape[1]
    gain = p.sensor_span / p.stroke
    noisy = bool(noise and p.sensor_noise > 0)
    z = _noise_draws(seed, N) if noisy else np.zeros((1, N))
    z = np.ascontiguousarray((p.sensor_noise * gain) * z)
    pid = np.zeros((PID_ROWS_2DOF if bank is not None and bank.two_dof else PID_ROWS_1DOF, n))
    pid[PID_LO], pid[PID_HI] = 1.0, -1.0                            # lo > hi: no command limits
    if bank is not None and bank.two_dof:
        pid[PID_KP], pid[PID_D_D], pid[PID_WB], pid[PID_WC], pid[PID_R0] = (bank.kp, bank.d_d, 1.0 - bank.b,
                                                                           1.0 - bank.c, reference_origin)
    if bank is not None:
        pid[PID_FT], pid[PID_KI_TS], pid[PID_A_D], pid[PID_B_D], pid[PID_C_D] = (bank.feedthrough, bank.ki_ts,
                                                                               bank.a_d, bank.b_d, bank.c_d)
        if bank.u_limits is not None:
            pid[PID_LO], pid[PID_HI] = bank.u_limits
        pid[PID_X_I], pid[PID_X_D] = bank.x_i, bank.x_d
    x = _x0_array(x0, n, p)
    rec = np.empty((N_REC, n, N))
    meas = np.empty(N_MEAS)
    meas[M_GAIN], meas[M_LSB], meas[M_HALF], meas[M_UMAX] = gain, p.lsb, 2.0 ** (int(p.daq_bits) - 1), p.u_max
    # writable C arrays (copied only where needed): a read-only view (a broadcast command) would compile a
    # second signature
    j, k, status, _ = _fastcore.run_columns(
        x, np.require(r, float, "CW"), np.require(d, float, "CW"), z, float(Ts),
        np.full(n, float(Ts)), _fast_consts(p, n), meas, pid, not open_loop, friction, valve_lag, noisy,
        quantise, saturate, rec, scale, MAX_STEPS)
    if j >= 0:
        _integration_failure(p, j, status, k)
    if bank is not None:
        bank.x_i, bank.x_d = pid[PID_X_I].copy(), pid[PID_X_D].copy()
    names = ("u_cmd", "u", "y") + _STATE_NAMES
    return _emulator_run(open_loop, r, r_given, dict(zip(names, rec)), x, N, Ts)


def _noise_draws(seed, N):
    """The sensor's standard-normal draws [-]: (1, N) for one seed, the one sequence every configuration
    sees; (n, N) for one seed per configuration (an array), each row the draws a single run makes."""
    if isinstance(seed, np.ndarray):
        return np.stack([np.random.default_rng(s).standard_normal(N) for s in seed])
    return np.random.default_rng(seed).standard_normal(N)[None, :]


def run_open_loop(params: EHAParams, u, Ts, x0=None, disturbance=None, noise=True, quantise=True,
                  saturate=True, friction=True, valve_lag=True, seed=0, n_sub=None,
                  method=DEFAULT_METHOD, atol=None) -> EmulatorRun:
    """Open-loop run of the emulator with a zero-order-held command (level (a) of the simulation table).

    At each sample k: ``y_k`` = sensor(x(t_k)), ``u_k`` = dac(u[k]) (saturation and DAC,
    :func:`ehatools.measurement.dac`), and the state is advanced over one interval with ``u_k`` and
    the disturbance held.

    Parameters
    ----------
    params : EHAParams or ParamColumns
        Emulator parameters; a :class:`ParamColumns` of n columns runs each row of ``u`` on its own
        scenario.
    u : array_like, shape (N,) or (n, N)
        Requested valve command at the sample instants [V], one row per configuration.
    Ts : float
        Sample interval [s].
    x0, disturbance, noise, quantise, saturate, friction, valve_lag, seed, n_sub, method, atol
        As in :func:`run_loop` (initial state [m, m/s, Pa, -], disturbance force [N], switches,
        noise seed, RK4 substeps [-], integrator, Rosenbrock tolerances [m, m/s, Pa]).

    Returns
    -------
    EmulatorRun
        Arrays of shape (N,) for a 1-D ``u``, else (n, N); ``r``, ``e`` and ``integrals`` are None.

    Raises
    ------
    ValueError
        As :func:`run_loop` (a non-finite command sample is named).
    """
    u = np.asarray(u, dtype=float)
    n = 1 if u.ndim == 1 else u.shape[0]
    run = _run(None, u, Ts, params, n, x0, disturbance, noise, quantise, saturate, friction, valve_lag, seed,
               n_sub, method, atol)
    if u.ndim == 1:
        run = replace(run, **{k: getattr(run, k)[0] for k in ("y", "u", "u_cmd") + _STATE_NAMES})
    return run
