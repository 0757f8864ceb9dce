"""Uncertainty model of the rig: parameter ranges and seeded scenario sampling.

No real rig is the nominal :class:`~ehatools.emulator.EHAParams`.  This module
gives a range to each parameter that drifts from rig to rig or from day to day,
and samples n scenarios (``EHAParams``) from them with a seeded quasi-Monte
Carlo design (``scipy.stats.qmc``: Latin hypercube or scrambled Sobol).  The
nominal rig is one point inside the ranges (checked).

Default ranges (:data:`DEFAULT_RANGES`) and where they come from:

=================  ====================  ============  ==========================================
parameter          range                 distribution  source
=================  ====================  ============  ==========================================
mass               7 .. 20 kg            uniform       assumption: piston+rod ~3.5 kg plus 3.5 to
                                                       16.5 kg of fixture/sensor carriage; the load
                                                       mass changes with the fixture (the rig's
                                                       own value is not published)
supply_pressure    55 .. 75 bar          uniform       the paper: 70 bar (the 4WREE6 rated point);
                                                       sag of the supply under flow (Jelali & Kroll
                                                       2003); the width is our assumption
bulk_modulus       0.3 .. 1.0 GPa        Beta(1.5, 3)  Merritt 1967: entrained air lowers the
                                         skewed low    effective bulk modulus far below the oil's;
                                                       Jelali & Kroll 2003 (air content); the
                                                       skew towards low values is our choice
rated_flow         36 .. 44 L/min        uniform       valve flow gain: the paper's 40 L/min at
                   (flow gain +-10 %)                  70 bar (4WREE6, Rexroth RE 29105); the
                                                       +-10 % band is our assumption
valve_tau          10 .. 25 ms           uniform       RE 29105: step response in the tens of ms;
                                                       the range is our assumption
viscous_friction   500 .. 3000 N s/m     uniform       Jelali & Kroll 2003 (friction of hydraulic
                                                       cylinders)
coulomb_friction   100 .. 400 N          uniform       Jelali & Kroll 2003; seal wear and
                                                       temperature
leakage            1e-13 .. 1e-11        log-uniform   Merritt 1967 (total leakage coefficient);
                   m^3/(s Pa)                          Jelali & Kroll 2003
=================  ====================  ============  ==========================================

The flow gain is varied through ``rated_flow`` (``K = Q_N / s(dp_N)``); the other
fields (geometry, measurement chain) stay nominal.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
import math

import numpy as np
from scipy import stats
from scipy.stats import qmc

from ._checks import integer
from .params import EHAParams

__all__ = ["Range", "UncertaintyModel", "DEFAULT_RANGES", "sample_scenarios", "one_at_a_time",
           "DISTRIBUTIONS"]

DISTRIBUTIONS = ("uniform", "loguniform", "beta_low")
_BETA_LOW = (1.5, 3.0)      # Beta(a, b) shape of "beta_low": mode at 20 % of the range, mean at 33 %
_POSITIVE = {"bore", "stroke", "mass", "supply_pressure", "rated_flow", "rated_dp", "dp_lam",
             "bulk_modulus", "density", "friction_vs", "valve_tau", "u_max", "daq_range", "sensor_span"}
_SIGNED = {"load_force", "valve_offset"}   # fields that may be negative (a force, a null offset)


@dataclass(frozen=True)
class Range:
    """Range of one rig parameter.

    Parameters
    ----------
    low, high : float
        Bounds in the parameter's unit (the unit of the ``EHAParams`` field).
    distribution : {"uniform", "loguniform", "beta_low"}
        How a uniform design coordinate maps onto [low, high]: linearly, in
        log, or through the quantile function of Beta(1.5, 3) (skewed towards
        ``low``: mode at 20 %, mean at 33 % of the range).
    source : str
        Where the range comes from.
    """

    low: float
    high: float
    distribution: str = "uniform"
    source: str = ""

    def ppf(self, q):
        """Map design coordinates q in [0, 1] onto the range (the quantile function).

        Parameters
        ----------
        q : array_like
            Coordinates in [0, 1] [-].

        Returns
        -------
        numpy.ndarray
            Parameter values [unit of the field].
        """
        q = np.asarray(q, dtype=float)
        if self.distribution == "uniform":
            return self.low + q * (self.high - self.low)
        if self.distribution == "loguniform":
            return np.exp(math.log(self.low) + q * (math.log(self.high) - math.log(self.low)))
        return self.low + stats.beta.ppf(q, *_BETA_LOW) * (self.high - self.low)


DEFAULT_RANGES = {
    "mass": Range(7.0, 20.0, "uniform", "assumption: fixture changes (piston+rod ~3.5 kg plus fixture)"),
    "supply_pressure": Range(55e5, 75e5, "uniform",
                             "the paper: 70 bar; supply sag, Jelali & Kroll 2003; width assumed"),
    "bulk_modulus": Range(0.3e9, 1.0e9, "beta_low",
                          "Merritt 1967 (entrained air); Jelali & Kroll 2003; skew assumed"),
    "rated_flow": Range(36.0 / 60000.0, 44.0 / 60000.0, "uniform",
                        "the paper: 4WREE6 40 L/min at 70 bar; +-10 % assumed"),
    "valve_tau": Range(0.010, 0.025, "uniform", "RE 29105: step response in the tens of ms; range assumed"),
    "viscous_friction": Range(500.0, 3000.0, "uniform", "Jelali & Kroll 2003"),
    "coulomb_friction": Range(100.0, 400.0, "uniform", "Jelali & Kroll 2003"),
    "leakage": Range(1e-13, 1e-11, "loguniform", "Merritt 1967; Jelali & Kroll 2003"),
}


@dataclass(frozen=True, eq=False)
class UncertaintyModel:
    """Ranges of rig parameters around a nominal rig.

    Parameters
    ----------
    ranges : dict of str -> Range
        One :class:`Range` per varied ``EHAParams`` field (units of the field).
    nominal : EHAParams
        The nominal rig; every varied value of it must lie inside its range.

    Raises
    ------
    ValueError
        A name that is no ``EHAParams`` field, a bound that is not finite, an
        inverted or empty range, a non-physical bound (``mass <= 0``,
        ``bulk_modulus <= 0``, negative friction or leakage, ...), a log-uniform
        range with ``low <= 0``, an unknown distribution, or a nominal value outside
        its range; the message names the parameter.
    """

    ranges: dict = field(default_factory=lambda: dict(DEFAULT_RANGES))
    nominal: EHAParams = field(default_factory=EHAParams)

    def __post_init__(self):
        names = {f.name for f in fields(EHAParams)}
        if not self.ranges:
            raise ValueError("ranges: need at least one parameter range")
        for name, rg in self.ranges.items():
            if name not in names:
                raise ValueError(f"ranges: {name!r} is not an EHAParams field")
            if name == "daq_bits":
                raise ValueError("ranges: daq_bits is an integer setting of the DAQ, not an uncertain parameter")
            if not isinstance(rg, Range):
                raise ValueError(f"ranges[{name!r}] must be a Range, got {type(rg).__name__}")
            lo, hi = rg.low, rg.high
            if not (isinstance(lo, (int, float)) and isinstance(hi, (int, float))
                    and math.isfinite(lo) and math.isfinite(hi)):
                raise ValueError(f"ranges[{name!r}]: bounds must be finite numbers, got ({lo!r}, {hi!r})")
            if not lo < hi:
                raise ValueError(f"ranges[{name!r}]: low ({lo!r}) must be smaller than high ({hi!r})")
            if name in _POSITIVE and lo <= 0:
                raise ValueError(f"ranges[{name!r}]: {name} must be > 0 (non-physical low bound {lo!r})")
            if lo < 0 and name not in _SIGNED:
                raise ValueError(f"ranges[{name!r}]: {name} must be >= 0 (non-physical low bound {lo!r})")
            if rg.distribution not in DISTRIBUTIONS:
                raise ValueError(f"ranges[{name!r}]: distribution {rg.distribution!r} is not one of "
                                 f"{DISTRIBUTIONS}")
            if rg.distribution == "loguniform" and lo <= 0:
                raise ValueError(f"ranges[{name!r}]: a log-uniform range needs low > 0, got {lo!r}")
            nom = getattr(self.nominal, name)
            if not lo <= nom <= hi:
                raise ValueError(f"ranges[{name!r}]: the nominal {name} = {nom!r} lies outside "
                                 f"[{lo!r}, {hi!r}]")
            try:     # each bound must give a valid rig on its own (e.g. rod < bore)
                replace(self.nominal, **{name: float(lo)})
                replace(self.nominal, **{name: float(hi)})
            except ValueError as exc:
                raise ValueError(f"ranges[{name!r}]: {exc}") from None

    @classmethod
    def from_calibration(cls, cal, ranges=None) -> "UncertaintyModel":
        """The uncertainty of a calibrated rig: its data-determined intervals, the rest as by default.

        Every identifiable free parameter of the calibration varies over its 95 % interval
        (uniform); every other parameter of ``ranges`` keeps its range, moved with the nominal
        value (scaled by calibrated / default value for the positive fields, so a rig with 60 % of
        the default flow varies by the same relative band around its own).  Free parameters that
        are not identifiable and have no default range stay at their estimates.

        Parameters
        ----------
        cal : ehatools.calibration.Calibration
            A calibration (its ``params``, ``identifiable`` and ``ci95``).
        ranges : dict of str -> Range, optional
            The ranges of the parameters the calibration did not determine; default
            :data:`DEFAULT_RANGES`.

        Returns
        -------
        UncertaintyModel
            Nominal ``cal.params``.

        Raises
        ------
        ValueError
            ``cal`` without ``params``, ``identifiable`` and ``ci95``; an interval outside a
            field's physical range.
        """
        if not all(hasattr(cal, a) for a in ("params", "identifiable", "ci95")):
            raise ValueError(f"cal must be a Calibration (ehatools.calibrate), got {type(cal).__name__}")
        base = dict(DEFAULT_RANGES) if ranges is None else dict(ranges)
        default = EHAParams()
        out = {}
        for name, rg in base.items():
            if cal.identifiable.get(name):
                continue
            ref, val = getattr(default, name), getattr(cal.params, name)
            k = val / ref if ref > 0 and val > 0 else 1.0
            out[name] = Range(rg.low * k, rg.high * k, rg.distribution,
                              rg.source + ("" if k == 1.0 else f"; moved with the calibrated value (x {k:.3g})"))
        for name, ok in cal.identifiable.items():
            if ok:
                lo, hi = cal.ci95[name]
                if name in _POSITIVE or name not in _SIGNED:
                    lo = max(lo, 0.0 if name not in _POSITIVE else 1e-12 * abs(hi))
                out[name] = Range(float(lo), float(hi), "uniform", "calibration: 95 % interval from the record")
        return cls(ranges=out, nominal=cal.params)

    @property
    def names(self) -> tuple:
        """The varied parameters, in order (the design's columns)."""
        return tuple(self.ranges)

    def values(self, q):
        """Parameter values of design points.

        Parameters
        ----------
        q : array_like, shape (n, d)
            Design points in [0, 1]^d, one column per :attr:`names` [-].

        Returns
        -------
        numpy.ndarray, shape (n, d)
            Values in the fields' units.
        """
        q = np.atleast_2d(np.asarray(q, dtype=float))
        if q.shape[1] != len(self.ranges) or np.any((q < 0) | (q > 1)) or not np.all(np.isfinite(q)):
            raise ValueError(f"q must be an (n, {len(self.ranges)}) array in [0, 1]")
        return np.column_stack([rg.ppf(q[:, j]) for j, rg in enumerate(self.ranges.values())])

    def scenarios(self, values) -> tuple:
        """EHAParams for rows of parameter values.

        Parameters
        ----------
        values : array_like, shape (n, len(names)) or (len(names),)
            One row per scenario, one column per uncertain field in the order of ``names``,
            each in that field's unit (kg, Pa, m^3/s, s, N s/m, N, m^3/(s Pa)).

        Returns
        -------
        tuple of EHAParams
            The nominal rig with those fields replaced, one per row.
        """
        return tuple(replace(self.nominal, **{k: float(v) for k, v in zip(self.names, row)})
                     for row in np.atleast_2d(values))


def sample_scenarios(n, model: UncertaintyModel | None = None, seed=0, method="lhs") -> tuple:
    """n rig scenarios from a seeded quasi-Monte Carlo design over the ranges.

    Parameters
    ----------
    n : int
        Number of scenarios [-] (a power of 2 for ``method="sobol"``).
    model : UncertaintyModel, optional
        Ranges and nominal rig (default :data:`DEFAULT_RANGES` around ``EHAParams()``).
    seed : int
        Seed of the design (the same seed gives the same scenarios).
    method : {"lhs", "sobol"}
        ``scipy.stats.qmc.LatinHypercube`` or scrambled ``scipy.stats.qmc.Sobol``.

    Returns
    -------
    tuple of EHAParams
        The n scenarios.

    Raises
    ------
    ValueError
        n not a positive integer (or not a power of 2 for Sobol), an unknown method.
    """
    model = UncertaintyModel() if model is None else model
    if not isinstance(model, UncertaintyModel):
        raise ValueError(f"model must be an UncertaintyModel (or None), got {type(model).__name__}")
    seed = integer(seed, "seed", minimum=0)
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n must be a positive integer number of scenarios, got {n!r}")
    d = len(model.ranges)
    if method == "lhs":
        q = qmc.LatinHypercube(d, rng=np.random.default_rng(seed)).random(int(n))
    elif method == "sobol":
        m = int(n).bit_length() - 1
        if 2 ** m != n:
            raise ValueError(f"method='sobol' needs n a power of 2 (balance of the sequence), got {n}")
        q = qmc.Sobol(d, scramble=True, rng=np.random.default_rng(seed)).random_base2(m)
    else:
        raise ValueError(f"method must be 'lhs' or 'sobol', got {method!r}")
    return model.scenarios(model.values(q))


def one_at_a_time(model: UncertaintyModel | None = None) -> dict:
    """Scenarios for a one-at-a-time sensitivity study: each parameter at its low and its high bound.

    Parameters
    ----------
    model : UncertaintyModel, optional
        Ranges and nominal rig.

    Returns
    -------
    dict
        ``{name: (EHAParams at low, EHAParams at high)}`` with every other field nominal.
    """
    model = UncertaintyModel() if model is None else model
    return {name: (replace(model.nominal, **{name: float(rg.low)}), replace(model.nominal, **{name: float(rg.high)}))
            for name, rg in model.ranges.items()}
