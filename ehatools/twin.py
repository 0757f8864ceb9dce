"""The emulated rig a notebook runs on: the shipped rig, or the emulator calibrated on a user's record.

:func:`emulated_rig` turns a notebook's ``CALIBRATION`` setting into an :class:`EmulatedRig`, so
notebooks 05-08 run their nonlinear checks, rig experiments and scenarios on the rig the record
comes from (:func:`ehatools.calibrate`), not on a fixed one; :func:`notebook_setup` is their
common first step: the record, its model, the units and the rig, from the parameters cell.
"""

from __future__ import annotations

from dataclasses import dataclass
import warnings

import numpy as np

from ._checks import length_unit
from .calibration import Calibration, CalibrationWarning, calibrate
from .defaults import TS, U_LIMITS
from .iodata import IOData
from .measurement import LENGTH_UNITS, cm_per_unit
from .params import EHAParams
from .notebook.findings import finding, is_shipped
from .pid import PID
from .record import Identification, identify, is_inner_loop, load_record, reference_name, unit_labels
from .timeaxis import DEFAULT_TOLERANCE
from .uncertainty import UncertaintyModel

__all__ = ["EmulatedRig", "emulated_rig", "CALIBRATION_KEYS", "NO_COMMAND", "NotebookSetup", "notebook_setup",
           "controller_weights"]

#: Why a record without a command channel has no emulated rig (:attr:`NotebookSetup.no_rig`).
NO_COMMAND = ("a hydraulic twin needs the valve command, which this record does not have (only the set point and "
              "the position)")

#: The keys of a notebook's ``CALIBRATION`` mapping (``free`` is required).
CALIBRATION_KEYS = ("free", "bounds", "estimation", "validation", "max_nfev", "stroke", "position_offset", "profile")


@dataclass(frozen=True, eq=False)
class EmulatedRig:
    """The nonlinear emulator a notebook's rig runs use.

    Attributes
    ----------
    params : EHAParams
        The rig's parameters [field units].
    Ts : float
        Its sample interval [s].
    calibration : Calibration or None
        The calibration on the user's record; None for the shipped rig (``EHAParams()``, the rig
        that made ``data/eha_multisine.csv``).
    label : str
        ``"emulated rig"`` or ``"calibrated emulator"``, for a notebook's text and figure titles.
    command_unit : str
        Unit of the command its PID sends: V for the shipped rig; the record's command unit for a
        calibrated twin (whose ``command_gain`` [V per command unit] turns it into valve volts).
    position_unit : str
        Unit of its positions and gains: cm for the shipped rig; the record's (cm, mm or m) for a
        calibrated twin.
    """

    params: EHAParams
    Ts: float
    calibration: Calibration | None
    label: str
    command_unit: str = "V"
    position_unit: str = "cm"

    def run_kw(self) -> dict:
        """``params=``, ``Ts=``, ``command_unit=`` and ``position_unit=`` for :func:`ehatools.run_closed_loop`.

        Returns
        -------
        dict
            ``{"params": EHAParams, "Ts": float [s], "command_unit": str, "position_unit": str}``.
        """
        return {"params": self.params, "Ts": self.Ts, "command_unit": self.command_unit,
                "position_unit": self.position_unit}

    def uncertainty(self) -> UncertaintyModel:
        """The scenario ranges: from the calibration's intervals where there is one, else the defaults.

        Returns
        -------
        UncertaintyModel
        """
        if self.calibration is None:
            return UncertaintyModel()
        return UncertaintyModel.from_calibration(self.calibration)


def emulated_rig(data, calibration=None, controller=None, reference=None, progress=None):
    """The rig for ``data``: the shipped one, or the emulator calibrated on the record.

    Parameters
    ----------
    data : IOData
        The record the notebook identified its model on (positions in cm, mm or m for a
        calibration; the twin's runs answer in the record's unit).
    calibration : dict, optional
        The notebook's ``CALIBRATION`` setting: ``{"free": [...], "bounds": {name: [low, high]},
        "estimation": [first, last], "validation": [first, last], "max_nfev": n, "stroke": m,
        "position_offset": value or "estimate", "profile": bool}`` (``free`` required; bounds
        [field unit], ranges 1-based inclusive samples, ``stroke`` the cylinder's stroke [m],
        ``position_offset`` the record's reading at the retracted stop [position unit], fixed or
        estimated; ``profile`` False skips the profile check). None: no calibration.
    controller : dict or PID, optional
        The controller of a closed-loop record (the notebook's ``CONTROLLER``).
    reference : str or int, optional
        The reference column of a closed-loop record.
    progress : bool or None
        A progress bar over the calibration's cost evaluations.

    Returns
    -------
    EmulatedRig or None
        With ``calibration``: the calibrated emulator at the record's Ts.  Without: the shipped rig
        when ``data`` is sampled at its Ts (0.05 s), otherwise None (there is no rig to run on).

    Notes
    -----
    The calibration's caveats (:class:`ehatools.calibration.CalibrationWarning`: no convergence,
    a record that determines no twin, residuals that are not white) are printed as the notebook's
    findings, ``WARNING: ...`` (:func:`ehatools.notebook.finding`), not raised as warnings.

    Raises
    ------
    ValueError
        ``calibration`` not a mapping, with an unknown key or without ``free``; a record whose
        positions are not in a length unit; everything :func:`ehatools.calibrate` rejects.
    """
    if calibration is None:
        if np.isclose(data.Ts, TS, rtol=1e-6):
            return EmulatedRig(EHAParams(), TS, None, "emulated rig")
        return None
    if not hasattr(calibration, "keys"):
        raise ValueError(f"CALIBRATION must be a mapping with the keys {CALIBRATION_KEYS}, "
                         f"got {type(calibration).__name__}")
    unknown = sorted(set(calibration) - set(CALIBRATION_KEYS))
    if unknown:
        raise ValueError(f"CALIBRATION: unknown key(s) {unknown}; known: {CALIBRATION_KEYS}")
    if "free" not in calibration:
        raise ValueError("CALIBRATION: 'free' (the parameters to fit) is required")
    # checked before the fit (calibrate would say it too, after reading the record)
    unit = length_unit(data.output_unit, LENGTH_UNITS, "CALIBRATION", " (a file without units: set POSITION_UNIT)")
    kw = {}
    for key in ("estimation", "validation"):
        if calibration.get(key) is not None:
            kw[key] = tuple(calibration[key])
    for key in ("max_nfev", "position_offset", "profile"):
        if key in calibration:
            kw[key] = calibration[key]
    if "profile" in kw and not isinstance(kw["profile"], bool):
        raise ValueError(f"CALIBRATION: 'profile' must be true or false, got {kw['profile']!r}")
    if "stroke" in calibration:
        stroke = calibration["stroke"]
        if isinstance(stroke, bool) or not isinstance(stroke, (int, float)) or not np.isfinite(stroke) or stroke <= 0:
            raise ValueError(f"CALIBRATION: 'stroke' must be the cylinder's stroke, a positive number of metres, "
                             f"got {stroke!r}")
        kw["params"] = EHAParams(stroke=float(stroke))
    bounds = {k: tuple(v) for k, v in (calibration.get("bounds") or {}).items()}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", CalibrationWarning)
        cal = calibrate(data, free=tuple(calibration["free"]), bounds=bounds or None, controller=controller,
                        reference=reference if controller is not None else None, progress=progress, **kw)
    for w in caught:                 # the calibration's caveats, printed as a notebook's findings
        if issubclass(w.category, CalibrationWarning):
            finding(False, str(w.message))
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    label = ("emulator at its starting values (the record determines no twin)" if cal.insensitive
             else "calibrated emulator")
    return EmulatedRig(cal.params, float(data.Ts), cal, label, unit_labels(data)[1], unit)


@dataclass(frozen=True, eq=False)
class NotebookSetup:
    """What a rig notebook starts from: the record, its model, the units and the emulated rig.

    Attributes
    ----------
    data : IOData
        The record (:func:`ehatools.load_record`).
    idn : Identification
        Its ARX model, identified as in every notebook (:func:`ehatools.identify`).
    rig : EmulatedRig or None
        :func:`emulated_rig` of the record; None where there is no rig to run on.
    shipped : bool
        The record is the shipped one (:func:`ehatools.notebook.is_shipped`): its regression values apply.
    units : (str, str)
        The position and command units of the labels (:func:`ehatools.unit_labels`).
    reference : str or None
        The key in ``data.extra`` of a closed-loop record's reference (``COLUMNS["reference"]``,
        read by :func:`ehatools.record.reference_name`); None for an open-loop record, and for a
        record without a command (its reference is the model's input).
    no_rig : str
        Why there is no emulated rig ("" where there is one): for a record without a command
        channel, that a hydraulic twin needs the valve command.
    weights : dict
        The set-point weights ``{"b": ..., "c": ...}`` [-] of ``CONTROLLER`` (a 2-DOF PID), which
        every design on this record keeps (pass ``**setup.weights`` to the simulations and
        tuners); empty for a PID on the error or no controller.
    """

    data: IOData
    idn: Identification
    rig: EmulatedRig | None
    shipped: bool
    units: tuple
    reference: object
    no_rig: str = ""
    weights: dict = None

    def __post_init__(self):
        object.__setattr__(self, "weights", dict(self.weights or {}))

    @property
    def inner_loop(self) -> bool:
        """Whether the record has no command channel: the model is the inner closed loop r -> y
        (:func:`ehatools.record.is_inner_loop`), the design an outer loop around it."""
        return is_inner_loop(self.data)

    @property
    def can_emulate(self) -> bool:
        """Whether the notebook's emulator parts can run (``rig is not None``; why not: ``no_rig``)."""
        return self.rig is not None

    @property
    def orders(self) -> tuple:
        """``(na, nb, nk)`` of the model (``idn.orders``)."""
        return self.idn.orders

    @property
    def model(self):
        """The identified ARX model (``idn.model``)."""
        return self.idn.model

    @property
    def emulator(self) -> bool:
        """Whether there is an emulated rig (``rig is not None``)."""
        return self.rig is not None

    def per_unit(self, gains_per_cm):
        """Gains (or gain bounds) given per cm, as the paper's, in the record's position unit.

        Parameters
        ----------
        gains_per_cm : array_like, shape (3,), (n, 3) or (3, 2)
            Kp [V/cm], Ki [V/(cm s)], Kd [V s/cm], or a box of their bounds: every gain is per
            position unit, so all scale alike.

        Returns
        -------
        numpy.ndarray
            The same gains per the record's position unit (times cm per unit, e.g. 0.1 for mm); as
            they are where the unit is not a length (a record without units).  The command unit is
            taken as it is: exact for a command in V, a start only for one in another unit (no
            conversion is known).
        """
        g = np.asarray(gains_per_cm, dtype=float)
        unit = self.units[0]
        return g * cm_per_unit(unit) if unit in LENGTH_UNITS else g.copy()

    def check_u_limits(self, u_limits) -> bool:
        """Warn where the command limits are the paper valve's +-10 V but the record's command is not in V.

        Parameters
        ----------
        u_limits : (float, float)
            The notebook's ``U_LIMITS`` [command unit].

        Returns
        -------
        bool
            True where the limits fit the record's unit as far as can be told (the command is in V, or
            the limits were set); otherwise False, with a printed ``WARNING`` (:func:`ehatools.notebook.finding`).
            For a record without a command the outer loop's command is the set point [position unit],
            so the default +-10 V limits are always flagged.
        """
        unit = self.units[1]
        default = tuple(float(v) for v in u_limits) == tuple(float(v) for v in U_LIMITS)
        if self.inner_loop:
            return finding(not default,
                           f"U_LIMITS = {tuple(u_limits)} is the paper valve's range in V, but this record has no "
                           f"command: the outer loop's command is the set point, in {unit!r}; set U_LIMITS to the "
                           f"set point's range (within the stroke)")
        return finding(unit == "V" or not default,
                       f"U_LIMITS = {tuple(u_limits)} is the paper valve's range in V, but this record's command is "
                       f"in {unit!r}: set U_LIMITS to the command's own range (the limits clip every simulated "
                       f"command and are drawn on the command axes)")

    def design(self, u_limits=U_LIMITS, references=None, box=None, controller=None):
        """Where this notebook designs: the paper's settings on the shipped record, proposed ones elsewhere.

        Parameters
        ----------
        u_limits : (float, float)
            The notebook's ``U_LIMITS`` [command unit], simulated on a user's record.
        references : dict, optional
            The notebook's ``REFERENCES`` [position unit, Hz]; None or the paper's: sized from the
            record on a user's record.
        box : array_like, shape (3, 2), optional
            The notebook's ``BOX`` per cm; None or notebook 06's default: proposed on a user's record.
        controller : dict or PID, optional
            The notebook's ``CONTROLLER``: the centre of the space of an open-loop-unstable plant.

        Returns
        -------
        DesignPlan
            :func:`ehatools.plan.design_plan` for this record, its model and units; the stroke of a
            calibrated twin (in the record's unit) caps and checks the references.
        """
        from .plan import design_plan

        unit = self.units[0]
        per_unit = cm_per_unit(unit) if unit in LENGTH_UNITS else 1.0
        reference = self.reference
        if reference is None and any(k.lower() == "r" for k in self.data.extra):   # a reference column, no CONTROLLER
            reference = reference_name(self.data)
        stroke = None
        if self.rig is not None and self.rig.calibration is not None and unit in LENGTH_UNITS:
            stroke = self.rig.params.stroke / LENGTH_UNITS[unit]
        return design_plan(self.model, self.shipped, self.data, self.units, u_limits, references, box,
                           controller, reference, stroke, per_unit)

    def summary(self) -> str:
        """One line on the model and the rig.

        Returns
        -------
        str
            The model's orders, its Ts [s] and the rig's label, e.g. ``"ARX331, Ts = 0.05 s; rig: emulated rig"``;
            for a record without a command, ``"; model: the inner closed loop r -> y"`` after it.
        """
        return (f"ARX{''.join(map(str, self.orders))}, Ts = {self.model.Ts:g} s; "
                f"rig: {self.rig.label if self.emulator else 'none'}"
                + ("; model: the inner closed loop r -> y" if self.inner_loop else ""))


def notebook_setup(path, columns=None, Ts=None, position_unit=None, orders=(3, 3, 1), estimation=None,
                   validation=None, offset="keep", controller=None, calibration=None, progress=None, *, read=None,
                   scale=None, time_tolerance=DEFAULT_TOLERANCE, resample=None):
    """The record, its model, units and rig from a notebook's parameters (notebooks 05-08).

    Parameters
    ----------
    path, columns, Ts, position_unit
        ``RECORD``, ``COLUMNS``, ``TS`` [s], ``POSITION_UNIT``: as :func:`ehatools.load_record`.
    orders, estimation, validation, offset
        ``ORDERS``, ``ESTIMATION``, ``VALIDATION`` (1-based inclusive samples), ``OFFSET``: as
        :func:`ehatools.identify`.
    controller, calibration
        ``CONTROLLER``, ``CALIBRATION``: as :func:`emulated_rig`.
    progress : bool or None
        A progress bar over a calibration's cost evaluations.
    read, scale, time_tolerance, resample
        ``READ``, ``SCALE``, ``TIME_TOLERANCE`` [fraction of Ts], ``RESAMPLE``: as
        :func:`ehatools.load_record`.

    Returns
    -------
    NotebookSetup

    Raises
    ------
    ValueError
        Everything :func:`ehatools.load_record`, :func:`ehatools.identify` and :func:`emulated_rig`
        reject, named by them; a ``controller`` with a record whose reference column is not found
        (:func:`ehatools.record.reference_name`: ``COLUMNS["reference"]``, else ``"r"`` or the only
        extra column).
    """
    data = load_record(path, columns, Ts=Ts, position_unit=position_unit, read=read, scale=scale,
                       time_tolerance=time_tolerance, resample=resample)
    idn = identify(data, orders, estimation, validation, offset=offset)
    weights = controller_weights(controller)
    if is_inner_loop(data):
        if controller is not None:
            raise ValueError("CONTROLLER is set, but the record has no command channel (COLUMNS names a reference and "
                             "no input): the rig's controller cannot be checked without its command; set "
                             "CONTROLLER = None")
        return NotebookSetup(data, idn, None, is_shipped(path), unit_labels(data), None, NO_COMMAND)
    # the key of the reference in data.extra (a headerless file's index becomes "column <index>"), so a
    # notebook reads it as data.extra[setup.reference]; None for an open-loop record
    reference = None if controller is None else reference_name(data, (columns or {}).get("reference"))
    rig = emulated_rig(data, calibration, controller, reference=reference, progress=progress)
    no_rig = "" if rig is not None else (f"this data has Ts = {data.Ts:.6g} s and no CALIBRATION; the shipped "
                                         f"emulator runs at Ts = {TS} s")
    return NotebookSetup(data, idn, rig, is_shipped(path), unit_labels(data), reference, no_rig, weights)


def controller_weights(controller) -> dict:
    """The set-point weights of a ``CONTROLLER`` setting, for the designs to keep.

    Parameters
    ----------
    controller : dict, PID, control.TransferFunction or None
        The notebook's ``CONTROLLER`` (a dict of gains may hold ``"b"`` and ``"c"`` [-]).

    Returns
    -------
    dict
        ``{"b": float, "c": float}`` for a 2-DOF PID (a weight not 1); ``{}`` otherwise.

    Raises
    ------
    ValueError
        A weight that is not a finite number >= 0 (as :class:`ehatools.pid.PID`).
    """
    if isinstance(controller, dict) and ({"b", "c"} & set(controller)):
        pid = PID(0.0, 0.0, 0.0, 1.0, b=controller.get("b", 1.0), c=controller.get("c", 1.0))
    elif isinstance(controller, PID):
        pid = controller
    else:
        return {}
    return {"b": pid.b, "c": pid.c} if pid.two_dof else {}
