"""Grey-box calibration of the emulator to a user's record (:func:`calibrate`).

The emulator (:mod:`ehatools.emulator`, the paper's eqs. (1)-(9)) becomes a twin of the
rig a record comes from: the ``free`` fields of :class:`~ehatools.params.EHAParams` are
fitted by an **output-error** criterion, i.e. by simulating the whole record (not by
one-step prediction), with bounded nonlinear least squares
(``scipy.optimize.least_squares``, trust-region reflective).  The anchors are MATLAB's
``nlgreyest`` / ``idnlgrey`` (bounds, fixed parameters, several experiments in one cost,
covariance from the Jacobian, ``findstates`` for the initial state); what they leave to
the user -- which parameters the data cannot determine, and why -- is reported here in
the record's terms (:attr:`Calibration.reasons`).

The simulation
    * **Open-loop record** (``controller=None``): the recorded command drives the
      emulator, ``u`` [command unit] -> valve volts ``command_gain * u``.
    * **Closed-loop record** (``controller`` given): the recorded reference drives the
      emulator inside the loop with the controller, as
      :func:`ehatools.recordedloop.compare_closed_loop` does for the linear model; the loop
      runs compiled (:class:`ehatools.pid.PIDBank`).
    * Positions are absolute (0 .. stroke) in the record's unit; ``length_scale`` is the
      record's position unit in metres (taken from ``data.output_unit`` for m, cm, mm).
    * The fitted simulations run without sensor noise and without DAQ quantisation
      (a deterministic output-error model; the quantiser would make the cost piecewise
      constant).  Saturation of the command stays in.
    * **Initial state** (``x0="estimate"``): at rest, ``v_p = 0``, spool centred, the load
      pressure holding the load (``P_L = load_force / A_p``), and the initial position
      estimated with the parameters, one per experiment (as ``findstates``), from the
      first measured sample.  ``x0="first"``: the position is the first sample, not
      estimated.  Or give the state ``(x_p [m], v_p [m/s], P_L [Pa], x_v [-])``.

The Jacobian
    Forward differences, every perturbed parameter set one column of **one** emulator
    batch (:class:`ehatools.emulator.ParamColumns`), steps of 1e-3 of each parameter's
    scale.

Covariance and the identifiability rule (:mod:`ehatools.identifiability`)
    ``cov = s^2 (J^T J)^-1`` with ``s^2 = SSR / (N - p)``; each parameter judged by its own
    marginal interval, its sensitivity, the record's structure and, with ``profile=True``, its
    profile.  The profile's re-fit here: Gauss-Newton steps on the fit's own Jacobian, from the
    others' conditional means (the linearised profile path), every point of every parameter in
    one emulator batch per step, the lowest cost kept (a re-fit that stops early overstates the
    rise).  The residuals' whiteness is checked on the validation range (the estimation range
    without one).

The record's position zero and the stroke
    The emulator's position runs 0 .. ``params.stroke`` (the retracted stop at 0).  A record
    whose zero lies elsewhere gives ``position_offset`` [position unit], the record's reading
    at the emulator's zero (``x_p = (y - position_offset) length_scale``), fixed or
    ``"estimate"``.  A record outside the stroke by less than 5 sigma of its own noise (sigma
    from its second differences, ``MAD / 0.6745 / sqrt(6)``) or 0.1 % of the stroke is
    accepted (the simulation starts on the stop); farther out it is refused.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
import math
import time
import warnings

import numpy as np
import pandas as pd
from scipy.optimize import least_squares

from ._checks import finite_real, integer, is_finite_real, length_unit
from .emulator import COMMON_FIELDS, ParamColumns, held_pressure, run_loop, run_open_loop
from .identifiability import (CHI2_95, SENSITIVITY_LIMIT, Whiteness, covariance, directions, noise_sigma,
                              parameter_report, profile_check, profile_points, screen, whiteness)
from .progress import progress_bar
from .iodata import IOData
from .measurement import LENGTH_UNITS, M_TO_CM
from .metrics import fit_percent
from .params import EHAParams
from .pid import PID, PIDBank
from .record import reference_name, reference_signal, sample_range

__all__ = ["calibrate", "Calibration", "CalibrationWarning", "DEFAULT_BOUNDS", "STROKE_SLACK"]

#: How far a record may lie outside the stroke: (noise sigmas, share of the stroke) [-, -].
STROKE_SLACK = (5.0, 1e-3)
_PROFILE_STEPS = 4    # Gauss-Newton steps of each profile point's re-fit [-]

#: Default bounds of the free parameters, as (low, high) factors of the starting value for the
#: positive fields, or absolute [field unit] for the signed ones and those that may be zero.
DEFAULT_BOUNDS = {
    "rated_flow": ("x", 0.02, 50.0), "mass": ("x", 0.01, 100.0), "bulk_modulus": ("x", 0.05, 5.0),
    "valve_tau": ("x", 0.05, 20.0), "supply_pressure": ("x", 0.1, 5.0), "command_gain": ("x", 0.01, 100.0),
    "coulomb_friction": ("abs", 0.0, 5000.0), "viscous_friction": ("abs", 0.0, 1e5),
    "leakage": ("abs", 0.0, 1e-9), "load_force": ("abs", -1e5, 1e5), "valve_offset": ("abs", -5.0, 5.0),
}
#: Typical magnitudes [field unit] of the fields that may be zero: the fit's scale of them, and the least
#: size of a sensitivity's change (:func:`ehatools.identifiability.screen`).
_SCALE = {"coulomb_friction": 100.0, "viscous_friction": 1000.0, "leakage": 1e-12, "load_force": 1000.0,
          "valve_offset": 0.1}
_STEP = 1e-3          # forward-difference step, share of each parameter's scale
#: The Rosenbrock tolerances of the calibration's simulations (x_p [m], v_p [m/s], P_L [Pa]): a tenth of
#: the emulator's default, so that the forward differences of the Jacobian see a parameter's effect and not
#: the adaptive step control's (each perturbed column chooses its own steps).
_ATOL = (3e-8, 3e-6, 1e9)
_MIN_PER_PARAM = 10   # samples per estimated parameter, at least


class CalibrationWarning(UserWarning):
    """A calibration that did not converge, or whose report has a caveat (the message says which)."""


@dataclass(frozen=True)
class _Experiment:
    data: IOData
    drive: np.ndarray          # reference [cm] (closed loop) or command [command unit] (open loop)
    y: np.ndarray              # measured position [record unit]
    first: int                 # 0-based first sample of the estimation range
    last: int                  # 0-based last sample (inclusive)


@dataclass(frozen=True, eq=False)
class Calibration:
    """The calibrated emulator of a record and what the record determines.

    Attributes
    ----------
    params : EHAParams
        The starting parameters with the free fields set to their estimates.
    free : tuple of str
        The fitted fields.
    estimates : dict
        ``{name: value}`` [field unit].
    ci95 : dict
        ``{name: (lo, hi)}`` 95 % intervals from the Jacobian's covariance [field unit]; infinite
        for a parameter the record does not determine at all.
    std : dict
        ``{name: standard error}`` [field unit].
    covariance : numpy.ndarray, shape (p, p)
        Covariance of the free parameters, in the order of ``free`` [products of field units].
    correlation : pandas.DataFrame
        Correlations of the free parameters [-].
    identifiable : dict
        ``{name: bool}`` by the rule of :mod:`ehatools.identifiability` (interval, sensitivity, structure, profile).
    reasons : dict
        ``{name: str}``: the report line of each free parameter, in the record's terms.
    fit : float
        Estimation fit [%], compare's ``100 (1 - ||y - yhat|| / ||y - mean(y)||)`` of ``data``'s
        estimation range.
    validation_fit : float or None
        The same on the validation range, simulated from the record's start [%].
    sigma : float
        Residual standard deviation [position unit].
    x0 : tuple of numpy.ndarray
        Initial state of each experiment ``(x_p [m], v_p [m/s], P_L [Pa], x_v [-])``.
    history : pandas.DataFrame
        One row per cost evaluation: ``evaluation``, ``cost`` (half the sum of squares
        [position unit²]) and the free parameters [field unit].
    converged : bool
        Whether ``least_squares`` met a tolerance (not the evaluation budget).
    message : str
        ``least_squares``' reason for stopping.
    n_evaluations : int
        Cost evaluations (each one simulation) [-].
    elapsed : float
        Wall time of the fit and its checks (the profile) [s].
    controller : PID or None
        The loop of a closed-loop record [command unit / position unit].
    length_scale : float
        The record's position unit [m].
    position_unit : str
        The record's position unit.
    report : tuple of str
        The identifiability report, one line per parameter, then the caveats.
    estimation : (int, int)
        The estimation range of ``data``, 1-based inclusive [samples].
    validation : (int, int) or None
        The validation range [samples].
    reference : str, int or None
        The ``data.extra`` key of a closed-loop record's reference (:func:`ehatools.record.reference_name`);
        None in open loop.
    sensitivity : dict
        ``{name: points}``: how far a change of the parameter by its tolerance moves the simulated
        position, ``100 ||dy|| / ||y - mean(y)||`` [% of the record's motion, i.e. fit points at most].
    insensitive : bool
        No free parameter reaches :data:`ehatools.identifiability.SENSITIVITY_LIMIT`: the record determines no twin.
    profiles : dict
        ``{name: ehatools.identifiability.Profile}`` of the parameters the profile checked (those
        whose interval and sensitivity pass); empty with ``profile=False``.
    whiteness : ehatools.identifiability.Whiteness or None
        The residuals' autocorrelation on the validation range (the estimation range without one).
    position_offset : float
        The record's reading at the emulator's zero position [position unit].
    position_offset_ci95 : (float, float) or None
        Its 95 % interval when estimated; None when fixed [position unit].
    """

    params: EHAParams
    free: tuple
    estimates: dict
    ci95: dict
    std: dict
    covariance: np.ndarray
    correlation: pd.DataFrame
    identifiable: dict
    reasons: dict
    fit: float
    validation_fit: float | None
    sigma: float
    x0: tuple
    history: pd.DataFrame
    converged: bool
    message: str
    n_evaluations: int
    elapsed: float
    controller: PID | None
    length_scale: float
    position_unit: str
    report: tuple
    estimation: tuple = field(default=(1, 1))
    validation: tuple | None = None
    reference: str | int | None = None
    sensitivity: dict = field(default_factory=dict)
    insensitive: bool = False
    profiles: dict = field(default_factory=dict)
    whiteness: Whiteness | None = None
    position_offset: float = 0.0
    position_offset_ci95: tuple | None = None

    def simulate(self, data, x0=None, noise=False, seed=0):
        """The calibrated emulator on a record: its command (open loop) or its reference in the loop.

        Parameters
        ----------
        data : IOData
            A record of the same kind as the calibration's (with the reference column for a
            closed-loop calibration).
        x0 : array_like, shape (4,), optional
            Initial state [m, m/s, Pa, -]; default at rest at the first measured sample, the load held.
        noise : bool
            Add the sensor noise of ``params`` (seeded by ``seed``).
        seed : int
            Sensor-noise seed.

        Returns
        -------
        ehatools.emulator.EmulatorRun
            The run, with ``r``, ``y`` and ``e`` in the record's position unit (``x_p`` in m).
        """
        exp = _experiment(data, None, self.controller, self.length_scale, self.params, self.reference,
                          self.position_offset)
        x = (_rest_state(self.params, _inside(exp.y[0] - self.position_offset, self.length_scale, self.params))
             if x0 is None else np.asarray(x0, float))
        return _run(self.params, exp, self.controller, self.length_scale, x, len(exp.y), noise=noise,
                    seed=seed, full=True, offset=self.position_offset)

    def to_frame(self) -> pd.DataFrame:
        """One row per free parameter: estimate, 95 % interval, half-width, identifiable, reason.

        Returns
        -------
        pandas.DataFrame
            Columns ``parameter``, ``unit``, ``start``, ``estimate``, ``ci95_low``, ``ci95_high``,
            ``half_width [%]`` (of the estimate), ``identifiable``, ``reason``.
        """
        units = {f.name: f.metadata["unit"] for f in fields(EHAParams)}
        rows = []
        for k in self.free:
            lo, hi = self.ci95[k]
            est = self.estimates[k]
            hw = 0.5 * (hi - lo)
            rows.append({"parameter": k, "unit": units[k], "start": float(self.history[k].iloc[0]),
                         "estimate": est, "ci95_low": lo, "ci95_high": hi,
                         "half_width [%]": 100 * hw / abs(est) if est != 0 else math.inf,
                         "identifiable": self.identifiable[k], "reason": self.reasons[k]})
        return pd.DataFrame(rows)

    def summary(self, title="calibrated emulator") -> str:
        """The calibration in a few lines: fits, the report, convergence.

        Parameters
        ----------
        title : str
            What the first line calls the result (a notebook's calibration of the user's record,
            or another fit such as the read-back of eq. (18)).

        Returns
        -------
        str
        """
        kind = "closed-loop" if self.controller is not None else "open-loop"
        if self.insensitive:
            title = f"{title}: NOT DETERMINED by this record"
        lines = [f"{title} ({kind} record, {len(self.free)} free parameters, "
                 f"{self.n_evaluations} simulations, {self.elapsed:.1f} s): estimation fit {self.fit:.2f} %"
                 + ("" if self.validation_fit is None else f", validation fit {self.validation_fit:.2f} %")]
        if not self.converged:
            lines.append(f"NOT CONVERGED: {self.message}")
        lines += list(self.report)
        return "\n".join(lines)


# ----------------------------------------------------------------------------------- checks

def _free_names(free, params):
    names = {f.name for f in fields(EHAParams)}
    if isinstance(free, str):
        free = (free,)
    try:
        free = tuple(free)
    except TypeError:
        raise ValueError(f"free must be a sequence of EHAParams field names, got {free!r}") from None
    if not free:
        raise ValueError("free: name at least one EHAParams field to fit")
    for k in free:
        if not isinstance(k, str) or k not in names:
            raise ValueError(f"free: {k!r} is not an EHAParams field (fields: {', '.join(sorted(names))})")
        if k in COMMON_FIELDS:     # the measurement chain and the stroke the positions are measured in
            raise ValueError(f"free: {k!r} is a setting of the measurement chain or the stroke, not a "
                             f"calibration parameter; set it in params")
    if len(set(free)) != len(free):
        raise ValueError(f"free: a name is given twice in {free!r}")
    return free


def _bounds(free, params, bounds):
    bounds = {} if bounds is None else dict(bounds)
    for k in bounds:
        if k not in free:
            raise ValueError(f"bounds: {k!r} is not one of the free parameters {free}")
    lo, hi = [], []
    for k in free:
        start = float(getattr(params, k))
        if k in bounds:
            try:
                a, b = (float(v) for v in bounds[k])
            except (TypeError, ValueError):
                raise ValueError(f"bounds[{k!r}] must be (low, high), got {bounds[k]!r}") from None
        else:
            kind, a, b = DEFAULT_BOUNDS.get(k, ("x", 0.1, 10.0))
            if kind == "x":
                a, b = a * start, b * start
        if not (math.isfinite(a) and math.isfinite(b) and a < b):
            raise ValueError(f"bounds[{k!r}] = ({a!r}, {b!r}): need finite low < high")
        for v in (a, b):
            try:
                replace(params, **{k: v})
            except ValueError as exc:
                raise ValueError(f"bounds[{k!r}]: the bound {v!r} is outside the field's physical range ({exc})") \
                    from None
        if not a <= start <= b:
            raise ValueError(f"the starting value {k} = {start!r} lies outside its bounds [{a!r}, {b!r}]; "
                             f"start inside them (params) or widen them (bounds)")
        lo.append(a)
        hi.append(b)
    return np.array(lo), np.array(hi)


def _length_scale(data, length_scale):
    """The record's position unit in metres: ``length_scale``, or the unit's (:data:`~ehatools.measurement.LENGTH_UNITS`)."""
    if length_scale is None:
        return LENGTH_UNITS[length_unit(data.output_unit, LENGTH_UNITS, "calibrate",
                                        ": give length_scale, the position unit in metres")]
    if not (is_finite_real(length_scale) and length_scale > 0):
        raise ValueError(f"length_scale must be a positive number of metres per position unit, got {length_scale!r}")
    return float(length_scale)


def _controller(controller, Ts):
    if controller is None:
        return None
    if isinstance(controller, PID):
        return controller
    if isinstance(controller, dict):
        extra = set(controller) - {"Kp", "Ki", "Kd", "b", "c"}
        if extra:
            raise ValueError(f"controller: the calibration runs PID controllers {{'Kp', 'Ki', 'Kd'}} (set-point "
                             f"weights 'b', 'c' optional); got the keys {sorted(extra)}")
        Kp, Ki, Kd = (finite_real(controller.get(k, 0.0), f"controller[{k!r}]") for k in ("Kp", "Ki", "Kd"))
        return PID(Kp, Ki, Kd, Ts, b=controller.get("b", 1.0), c=controller.get("c", 1.0))
    raise ValueError(f"controller must be None (open loop), a PID or a dict {{'Kp', 'Ki', 'Kd'}}; "
                     f"got {type(controller).__name__}")


def _slack(y, length_scale, params):
    """How far [m] a record may lie outside 0 .. stroke (:data:`STROKE_SLACK`)."""
    n_sigma, share = STROKE_SLACK
    return max(n_sigma * noise_sigma(y) * length_scale, share * params.stroke)


def _inside(y, length_scale, params):
    """A position [record unit, offset removed] as emulator metres, moved onto the stroke."""
    return float(np.clip(y * length_scale, 0.0, params.stroke))


def _experiment(data, span, controller, length_scale, params, reference=None, offset=0.0, check=True):
    """One record as the fit sees it: its drive, its positions and ``span`` (1-based inclusive samples, None: all).

    ``offset`` [record unit] is the record's reading at the emulator's zero; with ``check`` the
    positions must lie on the stroke, within :func:`_slack`.
    """
    if not isinstance(data, IOData):
        raise ValueError(f"data must be an IOData record (ehatools.read_csv / load_record), got {type(data).__name__}")
    first, last = (0, data.N - 1) if span is None else (span[0] - 1, span[1] - 1)
    if span is not None:
        sample_range(data, span, "estimation")
    if controller is not None:
        try:
            r = reference_signal(data, reference)
        except ValueError as exc:
            raise ValueError(f"controller is given, so the record must have a reference column: {exc}") from None
        drive = np.asarray(r, dtype=float) * length_scale * M_TO_CM
    else:
        drive = np.asarray(data.u, dtype=float)
    y = np.asarray(data.y, dtype=float)
    if check:
        pos = (y - offset) * length_scale
        slack = _slack(y, length_scale, params)
        if pos.min() < -slack or pos.max() > params.stroke + slack:
            i = int(np.argmin(pos)) if pos.min() < -slack else int(np.argmax(pos))
            raise ValueError(f"the record's positions {pos.min():.4g} .. {pos.max():.4g} m (sample {i + 1}: "
                             f"{pos[i]:.4g} m) lie outside the stroke 0 .. {params.stroke:g} m by more than "
                             f"{slack:.3g} m (5 sigma of the record's noise, or 0.1 % of the stroke): set the "
                             f"stroke (EHAParams.stroke, CALIBRATION's 'stroke'), the record's zero "
                             f"(position_offset) or length_scale (positions are 0 at the retracted stop)")
    return _Experiment(data, drive, y, first, last)


# ------------------------------------------------------------------------------ simulation

def _rest_state(p, x_p):
    """At rest at x_p [m]: still, the load held (eha.emulator.held_pressure), the spool centred."""
    return np.array([x_p, 0.0, held_pressure(p), 0.0])


def _run(p, exp, controller, length_scale, x0, stop, noise=False, seed=0, full=False, offset=0.0):
    """Simulate experiment ``exp`` to ``stop`` (exclusive), one column per parameter set.

    By default from the first sample of its estimation span, returning the simulated positions
    [record unit] and the piston paths [m]; ``full=True`` runs one parameter set from the record's
    first sample and returns the whole :class:`~ehatools.emulator.EmulatorRun`, in the record's unit.

    ``offset`` [record unit], scalar or one per parameter set: the record's reading at the emulator's
    zero; the reference of a closed loop is moved by it, and the simulated position returned with it.
    """
    ps = list(p) if isinstance(p, (list, tuple)) else [p]
    n = len(ps)
    params = ps[0] if n == 1 else ParamColumns(ps, np.arange(n))
    x0 = np.asarray(x0, dtype=float).reshape(4, -1)
    off = np.broadcast_to(np.asarray(offset, dtype=float), (n,))
    drive = exp.drive[0 if full else exp.first:stop]
    if controller is None:
        bank = None
    else:
        g = np.array([controller.Kp, controller.Ki, controller.Kd]) / (length_scale * M_TO_CM)
        bank = PIDBank(np.tile(g, (n, 1)), controller.Ts, derivative=controller.derivative, N=controller.N,
                       b=controller.b, c=controller.c)
        if np.any(off != 0):
            shift = off * length_scale * M_TO_CM
            drive = drive[None, :] - shift[:, None] if np.any(off != off[0]) or n > 1 else drive - shift[0]
    if bank is None:
        run = run_open_loop(params, np.broadcast_to(drive, (n, drive.shape[-1])), exp.data.Ts, x0=x0, noise=noise,
                            quantise=False, seed=seed, atol=_ATOL)
    else:
        run = run_loop(bank, drive, exp.data.Ts, params, n=n, x0=x0, noise=noise, quantise=False, seed=seed,
                       atol=_ATOL)
    to_rec = 1.0 / (length_scale * M_TO_CM)
    if not full:
        return run.y * to_rec + off[:, None], run.x_p
    r = None if controller is None else exp.drive[:stop] * to_rec
    y = run.y[0] * to_rec + off[0]
    return replace(run, y=y, r=r, e=None if r is None else r - y, u=run.u[0], u_cmd=run.u_cmd[0],
                   x_p=run.x_p[0], v_p=run.v_p[0], P_L=run.P_L[0], x_v=run.x_v[0])


# --------------------------------------------------------------------------------- the fit

def calibrate(data, params=EHAParams(), free=("rated_flow", "load_force", "valve_offset", "coulomb_friction"),
              bounds=None, controller=None, estimation=None, validation=None, experiments=None, x0="estimate",
              seed=0, length_scale=None, reference=None, max_nfev=60, noise=False, progress=None,
              position_offset=0.0, profile=True):
    """Calibrate the emulator's ``free`` parameters to a record by output-error least squares.

    Parameters
    ----------
    data : IOData
        The record: command ``u`` [command unit], position ``y`` [position unit], and for
        a closed-loop record the reference in ``data.extra``.
    params : EHAParams
        The starting emulator; its fixed fields (geometry, stroke, supply, measurement chain) are what is
        known.
    free : sequence of str
        The fields to fit [-].
    bounds : dict, optional
        ``{name: (low, high)}`` [field unit]; default :data:`DEFAULT_BOUNDS`.  Each bound must be a
        valid value of the field, and the starting value must lie inside.
    controller : dict or PID, optional
        ``{"Kp", "Ki", "Kd"}`` [command unit / position unit, ... per s, ... s] of a closed-loop
        record, with optional set-point weights ``"b"``, ``"c"`` [-] (the 2-DOF PID of
        :class:`~ehatools.pid.PID`, acting on the recorded reference); None: an open-loop record,
        driven by its recorded command.
    estimation, validation : (int, int), optional
        1-based inclusive sample ranges of ``data`` (default: the whole record; no validation).
    experiments : sequence of IOData, optional
        Further records of the same rig and kind, each fitted whole, in one cost with ``data``.
    x0 : {"estimate", "first"} or array_like, shape (4,)
        The initial state (see the module docstring) [m, m/s, Pa, -].
    seed : int
        Sensor-noise seed of the fitted simulations (used with ``noise=True`` only).
    length_scale : float, optional
        The record's position unit in metres; default from ``data.output_unit`` (m, cm, mm).
    reference : str, int or None
        The reference signal of a closed-loop record (:func:`ehatools.record.reference_name`);
        default ``"r"``, or the record's only extra column; ignored in open loop.
    max_nfev : int
        Budget of cost evaluations of ``least_squares`` [-].
    noise : bool
        Simulate with sensor noise in the fit (default False, a deterministic model).
    progress : bool or None
        A progress bar over the cost evaluations (:func:`ehatools.progress.progress_bar`; None: in
        a notebook or terminal, silent in tests).
    position_offset : float or "estimate"
        The record's reading at the emulator's zero position (the retracted stop) [position unit]:
        fixed (default 0, positions absolute), or ``"estimate"``, fitted with the others, within
        the values that keep the record on the stroke.
    profile : bool
        Check each interval that passes by the profile of the cost (:mod:`ehatools.identifiability`); False
        skips it (faster; the flags then rest on the linearised intervals alone).

    Returns
    -------
    Calibration

    Raises
    ------
    ValueError
        A ``free`` name that is no field (or a measurement-chain field); a bound outside the
        field's physical range, or a start outside its bounds; a record too short for the number
        of parameters (fewer than 10 samples each); ``controller`` for a record without a
        reference column; positions outside the stroke by more than :data:`STROKE_SLACK`; a
        ``position_offset`` that is neither a finite number nor ``"estimate"``; ``max_nfev`` not a
        whole number >= 1, or a controller gain that is not a finite number; a simulation at
        the start that diverges or rests on an end stop throughout.

    Warns
    -----
    CalibrationWarning
        The fit stopped on its evaluation budget (``converged`` False, the reason in ``message``);
        the record determines no twin (:attr:`Calibration.insensitive`); the residuals on the
        validation range are not white (the twin's structure does not fit the record).
    """
    if not isinstance(params, EHAParams):
        raise ValueError(f"params must be an EHAParams, got {type(params).__name__}")
    if not isinstance(data, IOData):
        raise ValueError(f"data must be an IOData record (ehatools.read_csv / load_record), got {type(data).__name__}")
    free = _free_names(free, params)
    max_nfev = integer(max_nfev, "max_nfev", minimum=1)
    lo, hi = _bounds(free, params, bounds)
    ls = _length_scale(data, length_scale)
    ctrl = _controller(controller, data.Ts)
    est_off = isinstance(position_offset, str) and position_offset == "estimate"
    if not est_off and not is_finite_real(position_offset):
        raise ValueError(f"position_offset must be a finite number [position unit] or 'estimate', "
                         f"got {position_offset!r}")
    records = [data] + list(experiments or ())
    for i, ex in enumerate(records[1:]):
        if not isinstance(ex, IOData):
            raise ValueError(f"experiments[{i}] must be an IOData record, got {type(ex).__name__}")
    if est_off:
        # the offsets that keep every record on the stroke (with its slack), and a start inside them
        stroke = params.stroke / ls                              # [position unit]
        off_lo = max(float(np.max(r.y)) - stroke - _slack(r.y, ls, params) / ls for r in records)
        off_hi = min(float(np.min(r.y)) + _slack(r.y, ls, params) / ls for r in records)
        if off_lo > off_hi:
            raise ValueError(f"the records span more than the stroke ({params.stroke:g} m = {stroke:.4g} "
                             f"{data.output_unit or 'position units'}): no position_offset puts them on it; "
                             f"set the stroke or length_scale")
        off0 = float(np.clip(0.0, off_lo, off_hi))
    else:
        off0 = float(position_offset)
    exps = [_experiment(data, estimation, ctrl, ls, params, reference, off0, check=not est_off)]
    ref = reference_name(data, reference) if ctrl is not None else None    # the key found, kept in the result
    for ex in records[1:]:
        exps.append(_experiment(ex, None, ctrl, ls, params, reference, off0, check=not est_off))
    if validation is not None:
        sample_range(data, validation, "validation")
    est_x0 = isinstance(x0, str) and x0 == "estimate"
    if isinstance(x0, str) and x0 not in ("estimate", "first"):
        raise ValueError(f"x0 must be 'estimate', 'first' or a state (x_p, v_p, P_L, x_v), got {x0!r}")
    given = None if isinstance(x0, str) else np.asarray(x0, dtype=float)
    if given is not None and given.shape != (4,):
        raise ValueError(f"x0 must be one state (x_p [m], v_p [m/s], P_L [Pa], x_v [-]), got shape {given.shape}")
    nf, n_o = len(free), int(est_off)
    n_x = len(exps) if est_x0 else 0
    p = nf + n_o + n_x
    n_res = sum(e.last - e.first + 1 for e in exps)
    if n_res < _MIN_PER_PARAM * p:
        raise ValueError(f"the record is too short: {n_res} samples in the estimation for {p} estimated "
                         f"parameters ({nf} free + {n_o} position offset + {n_x} initial positions); need at "
                         f"least {_MIN_PER_PARAM * p}")
    scale = np.array([abs(getattr(params, k)) if getattr(params, k) != 0 else _SCALE.get(k, 1.0) for k in free])
    o_scale = max(float(np.ptp(data.y)), 1e-12)                 # the offset in units of the record's range of positions
    xs = (np.array([_inside(e.y[e.first] - off0, ls, params) for e in exps]) if est_x0 else np.zeros(0))
    th0 = np.concatenate([np.array([getattr(params, k) for k in free]) / scale,
                          [off0 / o_scale] if est_off else [], xs / 1e-3])
    lb = np.concatenate([lo / scale, [off_lo / o_scale] if est_off else [], np.full(n_x, 0.0)])
    ub = np.concatenate([hi / scale, [off_hi / o_scale] if est_off else [], np.full(n_x, params.stroke / 1e-3)])
    units = np.concatenate([scale, [o_scale] if est_off else [], np.full(n_x, 1e-3)])   # physical per scaled

    def unpack(th):
        vals = th[:nf] * scale
        q = replace(params, **{k: float(v) for k, v in zip(free, vals)})
        off = float(th[nf] * o_scale) if est_off else off0
        return q, off, th[nf + n_o:] * 1e-3

    def x0_of(q, off, xp, i):
        if given is not None:
            return given
        e = exps[i]
        return _rest_state(q, xp[i] if est_x0 else _inside(e.y[e.first] - off, ls, q))

    def simulate_sets(thetas):
        """Residuals of several parameter vectors, one emulator batch per experiment: (n_sets, n_res)."""
        sets = [unpack(t) for t in thetas]
        offs = np.array([off for _, off, _ in sets])
        out = []
        for i, e in enumerate(exps):
            X0 = np.stack([x0_of(q, off, xp, i) for q, off, xp in sets], axis=1)
            yhat, _ = _run([q for q, _, _ in sets], e, ctrl, ls, X0, e.last + 1, offset=offs)
            out.append(yhat - e.y[e.first:e.last + 1])
        return np.concatenate(out, axis=1)

    failed = np.full(n_res, 1e3 * float(np.ptp(exps[0].y)) + 1.0)   # a failed trial: a huge cost

    def residuals(th):
        try:
            return simulate_sets([th])[0]
        except ValueError:
            return failed

    def jacobian(th, rows, r0, ubs):
        """Forward differences of the components ``rows`` of th, one emulator batch."""
        steps = np.where(th[rows] + _STEP <= ubs, _STEP, -_STEP)
        pert = []
        for j, st in zip(rows, steps):
            t = th.copy()
            t[j] += st
            pert.append(t)
        try:
            R = simulate_sets(pert)
        except ValueError as exc:
            raise ValueError(f"the emulator fails at a perturbed parameter set near {unpack(th)[0]!r}: {exc}") \
                from None
        return ((R - r0[None, :]) / steps[:, None]).T

    history = []
    cache = {}

    def fun(th):
        key = th.tobytes()
        if key not in cache:
            try:
                res = simulate_sets([th])[0]
            except ValueError as exc:
                if not history:
                    raise ValueError(f"the emulator at the starting parameters fails: {exc}") from None
                res = failed
            cache.clear()
            cache[key] = res
            q, _, _ = unpack(th)
            history.append({"evaluation": len(history), "cost": 0.5 * float(res @ res),
                            **{k: float(getattr(q, k)) for k in free}})
            bar.update(1)
            bar.set_postfix_str(f"cost {history[-1]['cost']:.4g}")
        return cache[key]

    every = np.arange(p)

    def jac(th):
        return jacobian(th, every, fun(th), ub)

    # the start: a simulation that runs, and does not rest on a stop throughout
    q0, o0, xp0 = unpack(th0)
    for i, e in enumerate(exps):
        try:
            _, xpath = _run(q0, e, ctrl, ls, x0_of(q0, o0, xp0, i), e.last + 1, offset=o0)
        except ValueError as exc:
            raise ValueError(f"the emulator at the starting parameters fails on experiment {i}: {exc}") from None
        on_stop = np.mean((xpath[0] <= 1e-9) | (xpath[0] >= params.stroke - 1e-9))
        if on_stop >= 0.9:
            raise ValueError(f"the emulator at the starting parameters rests on an end stop for {100 * on_stop:.0f} % "
                             f"of experiment {i}: check the command path (command_gain, valve_offset, the sign "
                             f"of the command), the stroke, position_offset and length_scale")
    t0 = time.perf_counter()
    bar = progress_bar(max_nfev, "calibrate", progress, unit="evaluation")
    with bar:
        sol = least_squares(fun, th0, jac=jac, bounds=(lb, ub), x_scale="jac", max_nfev=max_nfev, method="trf",
                            ftol=1e-6, xtol=1e-6)
    converged = sol.status > 0
    if not converged:
        warnings.warn(f"calibrate did not converge: {sol.message} (max_nfev = {max_nfev}); the estimates are "
                      f"those of the last iterate", CalibrationWarning, stacklevel=2)
    q, off, xp = unpack(sol.x)
    r = fun(sol.x)
    J = jac(sol.x)
    ssr = float(r @ r)
    dof = max(n_res - p, 1)
    s2 = ssr / dof
    Jp = J / units[None, :]                                            # d residual / d physical value
    c = covariance(Jp, s2)
    cov, corr = c.covariance, c.correlation
    est = {k: float(getattr(q, k)) for k in free}
    sd = {k: float(math.sqrt(cov[i, i])) for i, k in enumerate(free)}
    ci = {k: (est[k] - 1.96 * sd[k], est[k] + 1.96 * sd[k]) for k in free}
    corr_df = pd.DataFrame(corr[:nf, :nf], index=list(free), columns=list(free))
    off_ci = None
    if est_off:
        sd_o = math.sqrt(cov[nf, nf])
        off_ci = (off - 1.96 * sd_o, off + 1.96 * sd_o)

    # 1. the interval, 2. the sensitivity, 3. the structure
    motion = math.sqrt(sum(float(np.sum((e.y[e.first:e.last + 1] - e.y[e.first:e.last + 1].mean()) ** 2))
                           for e in exps))
    screened = screen(est, sd, Jp[:, :nf], motion, directions([e.y[e.first:e.last + 1] for e in exps]),
                      typical=_SCALE)
    sens, insensitive = screened.sensitivity, screened.insensitive

    # 4. the profile of every parameter whose interval and sensitivity pass: each parameter fixed at its two
    # points, the others re-fitted by Gauss-Newton steps on the fit's own Jacobian (started on the linearised
    # profile path, the others' conditional means), all points of all parameters in one emulator batch per step
    profiles = {}
    checked = [i for i, k in enumerate(free) if k in screened.for_profile] if profile else []
    if checked and not insensitive:
        fields_units = {f.name: f.metadata["unit"] for f in fields(EHAParams)}
        pts = {i: profile_points(est[free[i]], sd[free[i]], (lo[i], hi[i])) for i in checked}
        thetas, fixed, best = [], [], []
        for i in checked:
            others = np.array([j for j in range(p) if j != i])
            for value, _ in pts[i]:
                th = sol.x.copy()
                th[i] = value / scale[i]
                shift = cov[others, i] / cov[i, i] * (value - est[free[i]]) / units[others]
                shift[~np.isfinite(shift)] = 0.0
                th[others] = np.clip(sol.x[others] + shift, lb[others], ub[others])
                thetas.append(th)
                fixed.append(i)
                best.append(math.inf)
        active = list(range(len(thetas)))
        for step in range(_PROFILE_STEPS + 1):
            try:
                R = simulate_sets([thetas[n] for n in active])
            except ValueError:
                R = np.stack([residuals(thetas[n]) for n in active])
            still = []
            for row, n in enumerate(active):
                prev = best[n]
                best[n] = min(prev, float(R[row] @ R[row]))
                rise = (best[n] - ssr) / s2
                # a point is settled once it is flat (more steps only lower it) or its cost stops falling
                if step == _PROFILE_STEPS or rise < CHI2_95 or prev - best[n] < 0.01 * (best[n] - ssr):
                    continue
                i = fixed[n]
                others = np.array([j for j in range(p) if j != i])
                d = np.linalg.lstsq(J[:, others], R[row], rcond=1e-10)[0]
                thetas[n][others] = np.clip(thetas[n][others] - d, lb[others], ub[others])
                still.append(n)
            active = still
            if not active:
                break
        for m, i in enumerate(checked):
            rises = [(best[2 * m + s] - ssr) / s2 for s in (0, 1)]
            profiles[free[i]] = profile_check(free[i], est[free[i]], sd[free[i]], pts[i], rises,
                                              threshold=CHI2_95, unit=fields_units[free[i]])
    x0s = tuple(x0_of(q, off, xp, i) for i in range(len(exps)))
    e0 = exps[0]
    fit = fit_percent(e0.y[e0.first:e0.last + 1], r[:e0.last - e0.first + 1] + e0.y[e0.first:e0.last + 1])
    vfit = None
    white = None
    if validation is not None:
        a, b = validation
        start = e0.first if e0.first < a - 1 else a - 1
        ev = replace(e0, first=start)
        xv0 = x0s[0] if start == e0.first else _rest_state(q, _inside(e0.y[start] - off, ls, q))
        yv, _ = _run(q, ev, ctrl, ls, xv0, b, offset=off)
        yv = yv[0][a - 1 - start:]
        vfit = fit_percent(e0.y[a - 1:b], yv)
        if b - a + 1 >= 50:
            white = whiteness(e0.y[a - 1:b] - yv, first=a)
    elif e0.last - e0.first + 1 >= 50:
        white = whiteness(-r[:e0.last - e0.first + 1], first=e0.first + 1)
    verdict = parameter_report(screened, profiles, est, sd, corr_df, Jp[:, :nf], s2, q, data.Ts,
                               {k: (lo[i], hi[i]) for i, k in enumerate(free)},
                               unit=data.output_unit or "position unit", converged=converged, message=sol.message,
                               typical=_SCALE)
    extra = []
    if est_off:
        unit = data.output_unit or "position unit"
        extra.append(f"position_offset: {off:.4g} {unit} +- {1.96 * sd_o:.3g} {unit}"
                     + (" (not determined by this record: the emulator's chamber volumes are those of mid-stroke, so "
                        "the record's zero shows only where the record reaches an end stop)"
                        if not (math.isfinite(sd_o) and 1.96 * sd_o <= 0.001 * params.stroke / ls) else "") + ".")
    if insensitive:
        msg = (f"this record hardly depends on any free parameter: a change of each by its tolerance moves the "
               f"simulated position by at most {max(sens.values()):.2g} % of the record's motion (the least that "
               f"counts: {SENSITIVITY_LIMIT:g} %); the loop makes the position follow the reference whatever the "
               f"rig, so the record determines no twin, and none is claimed (a record with the loop opened, a "
               f"lower gain or faster reference moves would)")
        extra.append(msg[0].upper() + msg[1:] + ".")
        warnings.warn(f"calibrate: {msg}", CalibrationWarning, stacklevel=2)
    if white is not None and not white.white:
        where = "validation" if validation is not None else "estimation"
        msg = (f"the residuals on the {where} range (samples {white.range[0]}-{white.range[1]}) are not white: "
               f"{white.outside} of lags 1-25 lie outside the 99 % band +-{white.band:.3g} (MATLAB resid); the "
               f"twin's structure does not fit the record (another kind of axis, or dynamics or friction the "
               f"emulator does not have), and the intervals are optimistic")
        extra.append(msg[0].upper() + msg[1:] + ".")
        warnings.warn(f"calibrate: {msg}", CalibrationWarning, stacklevel=2)
    elapsed = time.perf_counter() - t0
    return Calibration(params=q, free=free, estimates=est, ci95=ci, std=sd, covariance=cov[:nf, :nf],
                       correlation=corr_df, identifiable=verdict.identifiable, reasons=verdict.reasons, fit=fit, validation_fit=vfit,
                       sigma=math.sqrt(s2), x0=x0s, history=pd.DataFrame(history), converged=converged,
                       message=str(sol.message), n_evaluations=int(sol.nfev), elapsed=elapsed, controller=ctrl,
                       length_scale=ls, position_unit=data.output_unit or "position unit",
                       report=verdict.lines + tuple(extra), estimation=(e0.first + 1, e0.last + 1),
                       validation=None if validation is None else tuple(validation), reference=ref,
                       sensitivity=sens, insensitive=insensitive, profiles=profiles, whiteness=white,
                       position_offset=off, position_offset_ci95=off_ci)
