"""Physical and measurement parameters of the paper's EHA rig (:class:`EHAParams`).

Every field carries its unit and its primary source.  The parameters are read
by the measurement chain (:mod:`ehatools.measurement`) and the emulator
(:mod:`ehatools.emulator`); they live here so that neither imports the other
for them.  :func:`orifice_sqrt` is the regularised orifice square root that
both the flow-gain calibration here and the emulator's flow equation use.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
import math

import numpy as np

from .defaults import U_MAX

__all__ = ["EHAParams", "orifice_sqrt"]


def _f(default, unit, source):
    return field(default=default, metadata={"unit": unit, "source": source})


@dataclass(frozen=True)
class EHAParams:
    """Physical and measurement parameters of the paper's EHA rig.

    Every field carries its unit and its source in ``metadata`` (see
    :meth:`table`).  Defaults are the workbook's nominal parameters, the paper's rig.

    Raises
    ------
    ValueError
        If a value is non-finite or outside its physical range; the message
        names the field.
    """

    bore: float = _f(0.063, "m", "paper: cylinder 63/30/300 mm")
    rod: float = _f(0.030, "m", "paper: cylinder 63/30/300 mm")
    stroke: float = _f(0.300, "m", "paper: cylinder 63/30/300 mm; 300 mm draw-wire sensor")
    hose_volume: float = _f(0.4e-3, "m^3", "assumed: two 0.2 L lines valve-cylinder, added to the chamber volumes (Merritt 1967, Hydraulic Control Systems: V_t includes the line volumes)")
    mass: float = _f(10.0, "kg", "assumed: piston+rod 3-4 kg (estimate for the paper's 63/30/300 mm cylinder) plus ~6.5 kg fixture/sensor carriage")
    supply_pressure: float = _f(70e5, "Pa", "paper: valve rated at 70 bar; paper: 100 bar pressure transducer (supply <= 100 bar)")
    rated_flow: float = _f(40.0 / 60000.0, "m^3/s", "paper: 4WREE6 40 L/min at 70 bar (taken as the rated point; Bosch Rexroth data sheet RE 29105)")
    rated_dp: float = _f(70e5, "Pa", "paper: 4WREE6 40 L/min at 70 bar (taken as the rated point; Bosch Rexroth data sheet RE 29105)")
    dp_lam: float = _f(1e5, "Pa", "modelling choice: laminar regularisation of the orifice square root")
    bulk_modulus: float = _f(0.7e9, "Pa", "Merritt 1967, Hydraulic Control Systems: effective beta_e of mineral oil with entrained air 0.5-1.0 GPa below 100 bar")
    density: float = _f(870.0, "kg/m^3", "Merritt 1967, Hydraulic Control Systems: mineral oil 870 kg/m^3")
    leakage: float = _f(1e-12, "m^3/(s Pa)", "Jelali & Kroll 2003, Hydraulic Servo-systems: leakage coefficient C_T 1e-13..1e-11 m^3/(s Pa)")
    viscous_friction: float = _f(1000.0, "N s/m", "Jelali & Kroll 2003, Hydraulic Servo-systems: viscous friction 500-3000 N s/m")
    coulomb_friction: float = _f(200.0, "N", "Jelali & Kroll 2003, Hydraulic Servo-systems: Coulomb friction 100-400 N")
    friction_vs: float = _f(0.01, "m/s", "modelling choice: tanh smoothing velocity of Coulomb friction")
    valve_tau: float = _f(0.015, "s", "Bosch Rexroth data sheet RE 29105: 4WREE6 step response tens of ms; assumed tau_v 10-20 ms (Jelali & Kroll 2003: first-order valve model)")
    u_max: float = _f(U_MAX, "V", "RE 29105: command +-10 V")
    daq_range: float = _f(10.0, "V", "NI PCI-6221: +-10 V input and output range")
    daq_bits: int = _f(16, "bit", "NI PCI-6221: 16-bit ADC and DAC (LSB 0.305 mV)")
    sensor_span: float = _f(10.0, "V", "choice: draw-wire sensor output 0..10 V over 0..stroke")
    sensor_noise: float = _f(5e-5, "m", "assumed: draw-wire sensor noise, 0.05 mm standard deviation")
    load_force: float = _f(0.0, "N", "rig-specific: constant external force on the piston, positive against positive motion (a hanging weight m g on an axis whose positive direction is up); 0 on the paper's horizontal rig")
    valve_offset: float = _f(0.0, "V", "rig-specific: valve null offset, the valve voltage at which the spool is centred (Jelali & Kroll 2003: null shift of servo valves)")
    command_gain: float = _f(1.0, "V per command unit", "rig-specific: valve volts per unit of the record's command column; 1 for a command recorded in valve volts")

    def __post_init__(self):
        for f in fields(self):
            v = getattr(self, f.name)
            if (isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating))
                    or not math.isfinite(v)):
                raise ValueError(f"EHAParams.{f.name} must be a finite number (int or float, not bool), "
                                 f"got {v!r} of type {type(v).__name__}")
        positive = ("bore", "stroke", "mass", "supply_pressure", "rated_flow", "rated_dp", "dp_lam",
                    "bulk_modulus", "density", "friction_vs", "valve_tau", "u_max", "daq_range",
                    "sensor_span", "command_gain")
        for name in positive:
            if getattr(self, name) <= 0:
                raise ValueError(f"EHAParams.{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("rod", "hose_volume", "leakage", "viscous_friction", "coulomb_friction", "sensor_noise"):
            if getattr(self, name) < 0:
                raise ValueError(f"EHAParams.{name} must be >= 0, got {getattr(self, name)!r}")
        if self.rod >= self.bore:
            raise ValueError(f"EHAParams.rod ({self.rod}) must be smaller than bore ({self.bore})")
        if int(self.daq_bits) != self.daq_bits or not 2 <= self.daq_bits <= 32:
            raise ValueError(f"EHAParams.daq_bits must be an integer in 2..32, got {self.daq_bits!r}")
        if self.sensor_span > self.daq_range:
            raise ValueError(f"EHAParams.sensor_span ({self.sensor_span} V) exceeds daq_range ({self.daq_range} V)")

    # --- derived quantities -------------------------------------------------
    @property
    def area_bore(self) -> float:
        """Bore-side area A_A [m^2]."""
        return math.pi / 4 * self.bore ** 2

    @property
    def area_rod_side(self) -> float:
        """Rod-side annulus area A_B [m^2]."""
        return math.pi / 4 * (self.bore ** 2 - self.rod ** 2)

    @property
    def area(self) -> float:
        """Effective piston area A_p of the symmetric model, mean of A_A and A_B [m^2]."""
        return 0.5 * (self.area_bore + self.area_rod_side)

    @property
    def total_volume(self) -> float:
        """V_t: both chamber volumes at full stroke plus the hose volume [m^3]."""
        return (self.area_bore + self.area_rod_side) * self.stroke + self.hose_volume

    @property
    def flow_gain(self) -> float:
        """K = Q_N / s(dp_N), flow at x_v = 1 per square-root pressure [m^3/(s Pa^0.5)]."""
        return self.rated_flow / float(orifice_sqrt(self.rated_dp, self.dp_lam))

    @property
    def hydraulic_frequency(self) -> float:
        """omega_h = sqrt(4 beta_e A_p^2 / (V_t m)) [rad/s]."""
        return math.sqrt(4 * self.bulk_modulus * self.area ** 2 / (self.total_volume * self.mass))

    @property
    def lsb(self) -> float:
        """One DAQ code, 2 daq_range / 2**daq_bits [V]."""
        return 2 * self.daq_range / 2 ** int(self.daq_bits)

    def table(self) -> list[dict]:
        """All fields as rows ``{"name", "value", "unit", "source"}`` (for notebooks and sidecars).

        Returns
        -------
        list of dict
            One dict per field, in field order: ``name`` (str), ``value`` (float or int, in the
            field's unit), ``unit`` (str, e.g. ``"m"``, ``"kg"``, ``"Pa"``, ``"m^3/s"``) and
            ``source`` (str, where the value comes from).
        """
        return [{"name": f.name, "value": getattr(self, f.name), "unit": f.metadata["unit"],
                 "source": f.metadata["source"]} for f in fields(self)]


def _document_fields(cls):
    rows = "\n".join(f"    {f.name} : {f.type}, default {f.default!r}\n        [{f.metadata['unit']}] "
                     f"{f.metadata['source']}." for f in fields(cls))
    cls.__doc__ += "\n    Attributes\n    ----------\n" + rows + "\n"
    return cls


_document_fields(EHAParams)


def orifice_sqrt(dp, dp_lam):
    """Regularised signed square root ``dp / (dp**2 + dp_lam**2)**(1/4)``.

    Parameters
    ----------
    dp : array_like
        Pressure drop [Pa].
    dp_lam : float
        Laminar regularisation pressure [Pa]; the slope at 0 is ``dp_lam**-0.5``.

    Returns
    -------
    numpy.ndarray
        ``~ sgn(dp) sqrt(|dp|)`` [Pa^0.5].
    """
    dp = np.asarray(dp, dtype=float)
    return dp / np.sqrt(np.sqrt(dp * dp + dp_lam * dp_lam))


