"""The twin of a record: the emulator that stands for the rig the record comes from.

The twin is the shipped emulator for the shipped record (which it made), or the emulator
calibrated on a user's record (:func:`ehatools.calibrate`).  :func:`twin_of` turns a
``CALIBRATION`` setting into a :class:`Twin`, so that the nonlinear checks, experiments and
scenarios of notebooks 05-10 run on the emulator of the record's rig, not on a fixed one (the
notebooks get it from :func:`ehatools.notebook.notebook_setup`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._checks import length_unit
from .calibration import Calibration, calibrate
from .defaults import TS
from .measurement import LENGTH_UNITS
from .params import EHAParams
from .record import unit_labels
from .uncertainty import UncertaintyModel

__all__ = ["Twin", "twin_of", "CALIBRATION_KEYS", "NO_COMMAND"]

#: Why a record without a command channel has no twin.
NO_COMMAND = ("a hydraulic twin needs the valve command, which this record does not have (only the set point and "
              "the position)")

#: The keys of a notebook's ``CALIBRATION`` mapping (``free`` is required).
CALIBRATION_KEYS = ("free", "bounds", "estimation", "validation", "max_nfev", "stroke", "position_offset", "profile")


@dataclass(frozen=True, eq=False)
class Twin:
    """The twin of a record: the emulator a notebook's experiments run on.

    Attributes
    ----------
    params : EHAParams
        The emulator's parameters [field units].
    Ts : float
        Its sample interval [s].
    calibration : Calibration or None
        The calibration on the user's record; None for the shipped emulator (``EHAParams()``, the
        one that made ``data/eha_multisine.csv``).
    label : str
        ``"shipped emulator"`` or ``"calibrated emulator"``, for a notebook's text and figure titles.
    command_unit : str
        Unit of the command its PID sends: V for the shipped emulator; the record's command unit for a
        calibrated twin (whose ``command_gain`` [V per command unit] turns it into valve volts).
    position_unit : str
        Unit of its positions and gains: cm for the shipped emulator; the record's (cm, mm or m) for a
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


def twin_of(data, calibration=None, controller=None, reference=None, progress=None):
    """The twin of ``data``: the shipped emulator, or the emulator calibrated on the record.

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
    Twin or None
        With ``calibration``: the calibrated emulator at the record's Ts.  Without: the shipped
        emulator when ``data`` is sampled at its Ts (0.05 s), otherwise None (no twin to run on).

    Warns
    -----
    CalibrationWarning
        The calibration's caveats (no convergence, a record that determines no twin, residuals that
        are not white); a notebook's setup prints them as its findings.

    Raises
    ------
    ValueError
        ``calibration`` not a mapping, with an unknown key or without ``free``; a record whose
        positions are not in a length unit; everything :func:`ehatools.calibrate` rejects.
    """
    if calibration is None:
        if np.isclose(data.Ts, TS, rtol=1e-6):
            return Twin(EHAParams(), TS, None, "shipped emulator")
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
    cal = calibrate(data, free=tuple(calibration["free"]), bounds=bounds or None, controller=controller,
                    reference=reference if controller is not None else None, progress=progress, **kw)
    label = ("emulator at its starting values (the record determines no twin)" if cal.insensitive
             else "calibrated emulator")
    return Twin(cal.params, float(data.Ts), cal, label, unit_labels(data)[1], unit)
