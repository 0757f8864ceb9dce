"""Measurement chain of the emulator: the command's DAC path and the position sensor.

At every sample instant of :func:`ehatools.emulator.run_loop`:

* **command** (:func:`dac`): the requested valve command is saturated at
  ``+-u_max`` and quantised by the 16-bit DAC;
* **position** (:func:`sensor`): the draw-wire sensor maps 0..stroke onto
  0..``sensor_span`` volts, Gaussian sensor noise (seeded) is added and the
  16-bit ADC quantises over +-10 V (NI PCI-6221, LSB = 20 V / 2**16 =
  0.305 mV, i.e. 9.2 um of stroke).  Measured positions are in centimetres
  [cm] (:data:`M_TO_CM`).

Each effect is switchable.  Both converters use the same code grid: one LSB
is :attr:`ehatools.params.EHAParams.lsb` [V], and a converter that clips
holds the codes ``-2**(daq_bits-1) .. 2**(daq_bits-1) - 1`` (so +10 V itself is
one code above the top).  The converter and sensor settings (``u_max``,
``daq_range``, ``daq_bits``, ``sensor_span``, ``sensor_noise``) are fields of
:class:`ehatools.params.EHAParams`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .params import EHAParams

__all__ = ["dac", "sensor", "M_TO_CM", "LENGTH_UNITS", "cm_per_unit"]

M_TO_CM = 100.0  # measured positions are reported in cm
#: Metres per position unit, for the units a record's output may name.
LENGTH_UNITS = {"m": 1.0, "cm": 0.01, "mm": 1e-3}


def cm_per_unit(position_unit):
    """Centimetres per ``position_unit``, one of :data:`LENGTH_UNITS` (the emulator's loop runs in cm).

    Parameters
    ----------
    position_unit : str
        ``"m"``, ``"cm"`` or ``"mm"``.

    Returns
    -------
    float
        cm per unit [cm/unit].

    Raises
    ------
    ValueError
        Not one of :data:`LENGTH_UNITS` (they are listed).

    Examples
    --------
    >>> cm_per_unit("mm")
    0.1
    """
    if not isinstance(position_unit, str) or position_unit not in LENGTH_UNITS:
        raise ValueError(f"position_unit must be a length the emulator knows, one of {tuple(LENGTH_UNITS)}; "
                         f"got {position_unit!r}")
    return LENGTH_UNITS[position_unit] * M_TO_CM


def _quantise(volts, params: EHAParams, clip=True):
    """Round ``volts`` [V] to the DAQ code grid (LSB ``params.lsb``) and return volts [V].

    With ``clip`` the codes are limited to the converter's range
    ``-2**(daq_bits-1) .. 2**(daq_bits-1) - 1``.
    """
    codes = np.rint(volts / params.lsb)
    if clip:
        half = 2 ** (int(params.daq_bits) - 1)
        codes = np.clip(codes, -half, half - 1)
    return codes * params.lsb


def dac(u, params: EHAParams, saturate=True, quantise=True):
    """Command path: saturation at +-u_max and DAC quantisation.

    Parameters
    ----------
    u : array_like
        Requested valve command [V].
    params : EHAParams
        Emulator parameters (``u_max`` [V], ``daq_range`` [V], ``daq_bits`` [bit]).
    saturate, quantise : bool
        Switch the two effects (without saturation the DAC codes are not clipped either).

    Returns
    -------
    numpy.ndarray
        Command applied to the valve [V].
    """
    u = np.asarray(u, dtype=float)
    if saturate:
        u = np.clip(u, -params.u_max, params.u_max)
    if quantise:
        u = _quantise(u, params, clip=saturate)
    return u


def sensor(x_p, params: EHAParams, rng=None, noise=True, quantise=True, common_noise=False, z=None):
    """Position measurement: draw-wire voltage, noise, ADC quantisation, in cm.

    Parameters
    ----------
    x_p : array_like
        True piston position [m].
    params : EHAParams
        Emulator parameters (``stroke`` [m], ``sensor_span`` [V], ``sensor_noise`` [m],
        ``daq_range`` [V], ``daq_bits`` [bit]).
    rng : numpy.random.Generator, optional
        Source of the sensor noise (required if ``noise``).
    noise, quantise : bool
        Switch sensor noise and ADC quantisation.
    common_noise : bool
        Draw one noise value shared by all elements (the same sensor noise for
        every configuration of a batch) instead of one per element.
    z : array_like, optional
        Standard-normal draws [-], one per element of ``x_p``, used instead of ``rng``
        (each configuration its own noise sequence, as :func:`ehatools.emulator.run_loop`
        with one seed per configuration draws them).

    Returns
    -------
    numpy.ndarray
        Measured position [cm].
    """
    p = params
    gain = p.sensor_span / p.stroke                       # [V/m]
    volts = np.asarray(x_p, dtype=float) * gain
    if noise and p.sensor_noise > 0:
        if z is not None:
            volts = volts + (p.sensor_noise * gain) * np.asarray(z, dtype=float)
        else:
            volts = volts + rng.normal(0.0, p.sensor_noise * gain, size=1 if common_noise else volts.shape)
    if quantise:
        volts = _quantise(volts, p)
    return volts / gain * M_TO_CM
