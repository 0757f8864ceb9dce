"""The per-gain-set table of criteria, :class:`Criteria`, and the criteria's names and units.

Every per-gain-set result of the package is read from a :class:`Criteria`: a sweep, the loop
criteria of :func:`ehatools.criteria.evaluate_criteria`, the margins, the scenario criteria of
:func:`ehatools.robust.scenario_criteria` (with a scenario axis) and ``Response.criteria()``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from ._checks import constraint_bounds

__all__ = ["CRITERIA", "RESPONSE_CRITERIA", "criterion_unit", "gain_columns", "Criteria", "inf_where_unstable"]

#: Criterion name -> (unit, group) of :func:`ehatools.criteria.evaluate_criteria`.  Every one can be
#: a cost or carry an upper bound; a lower bound on a margin is an upper bound on
#: ``inverse_gain_margin`` (1/GM) or on ``negative_phase_margin`` (-PM).  Units for positions in cm.
CRITERIA = {
    "step_ise": ("cm² s", "step"), "step_iae": ("cm s", "step"), "step_itae": ("cm s²", "step"),
    "overshoot": ("%", "step"),
    "rise_time": ("s", "step"), "settling_time": ("s", "step"), "peak_u": ("V", "step"),
    "sine_ise": ("cm² s", "sine"),
    "load_ise": ("cm² s", "load"), "load_iae": ("cm s", "load"), "load_peak_u": ("V", "load"),
    "Ms": ("", "margins"), "Mt": ("", "margins"), "gain_margin": ("", "margins"),
    "phase_margin": ("deg", "margins"), "inverse_gain_margin": ("", "margins"),
    "negative_phase_margin": ("deg", "margins"), "noise_gain": ("V/cm", "margins"),
}

#: Further names a response's table can hold (``Response.criteria()``): the error integrals and
#: the peak command of a sine, load or array-reference run, and the step's steady-state error.
RESPONSE_CRITERIA = {
    "sine_iae": "cm s", "sine_itae": "cm s²", "sine_peak_u": "V", "load_itae": "cm s²",
    "array_ise": "cm² s", "array_iae": "cm s", "array_itae": "cm s²", "array_peak_u": "V",
    "steady_state_error": "cm",
}


def criterion_unit(name, position_unit="cm"):
    """Unit of a criterion for a plant whose position is in ``position_unit``.

    Parameters
    ----------
    name : str
        Criterion name (:data:`CRITERIA` or :data:`RESPONSE_CRITERIA`, units given for cm).
    position_unit : str
        The plant's output unit (e.g. an ARX model's ``output_unit``).

    Returns
    -------
    str
        E.g. ``criterion_unit("step_ise", "mm") == "mm² s"``, ``criterion_unit("noise_gain", "mm") == "V/mm"``.

    Raises
    ------
    ValueError
        An unknown name.
    """
    if name in CRITERIA:
        unit = CRITERIA[name][0]
    elif name in RESPONSE_CRITERIA:
        unit = RESPONSE_CRITERIA[name]
    else:
        raise ValueError(f"criterion_unit: unknown criterion {name!r}; known: {sorted({**CRITERIA, **RESPONSE_CRITERIA})}")
    return re.sub(r"(?<![A-Za-z])cm(?![A-Za-z])", lambda _: position_unit, unit)


def gain_columns(gains, position_unit="cm"):
    """The gain columns of a table: ``{"Kp [V/cm]": ..., "Ki [V/(cm s)]": ..., "Kd [V s/cm]": ...}``.

    Parameters
    ----------
    gains : numpy.ndarray, shape (n, 3)
        Kp, Ki, Kd [V/position unit, V/(position unit s), V s/position unit].
    position_unit : str
        The position unit in the column names.

    Returns
    -------
    dict
    """
    x = position_unit
    return {f"Kp [V/{x}]": gains[:, 0], f"Ki [V/({x} s)]": gains[:, 1], f"Kd [V s/{x}]": gains[:, 2]}


@dataclass(frozen=True)
class Criteria:
    """Criteria of n gain sets, optionally on each of several scenarios: one table per result.

    Read a criterion by name, ``c["step_ise"]``; every value array has the shape of ``stable``,
    ``(n,)`` or, with a scenario axis, ``(n_scenarios, n)``.

    Attributes
    ----------
    gains : numpy.ndarray, shape (n, 3), or None
        Kp [V/cm], Ki [V/(cm s)], Kd [V s/cm]; None for an open-loop run.
    values : dict
        Criterion name (:data:`CRITERIA`, :data:`RESPONSE_CRITERIA`) -> array, never NaN.  Unstable
        or failed loops: inf for every criterion (also overshoot and times; a rise or settling
        time not reached within the horizon is inf too), except ``gain_margin``/``phase_margin``,
        which keep their frequency-response values (their ``inverse_``/``negative_`` forms are inf).
    stable : numpy.ndarray of bool
        Closed loop stable (linear loop: Schur-Cohn test; emulator: the run stayed bounded, and
        the scenario's linear loop stable where ``Ms`` is asked for).
    settings : dict
        The settings the criteria were computed with (horizon [s], amplitudes, ...).
    position_unit : str
        The plant's output unit; :func:`criterion_unit` gives each criterion's unit with it.
    axes : tuple of str
        Names of the value arrays' axes: ``("set",)`` or ``("scenario", "set")``.
    """

    gains: np.ndarray | None
    values: dict
    stable: np.ndarray
    settings: dict = field(default_factory=dict)
    position_unit: str = "cm"
    axes: tuple = ("set",)

    def __getitem__(self, name):
        if name not in self.values:
            raise KeyError(f"criterion {name!r} was not computed; computed: {sorted(self.values)}")
        return self.values[name]

    def __contains__(self, name):
        return name in self.values

    @property
    def names(self) -> list:
        """The criteria computed, in their order."""
        return list(self.values)

    def feasible(self, constraints):
        """Where the loop is stable and every upper bound holds.

        Parameters
        ----------
        constraints : dict of str -> float
            Upper bounds by criterion name (``{name: bound}``, each in its criterion's unit).

        Returns
        -------
        numpy.ndarray of bool, shape of ``stable``

        Raises
        ------
        ValueError
            A bound that is not a finite real number, or a criterion this table does not hold.
        """
        cons = constraint_bounds(constraints, known={**CRITERIA, **RESPONSE_CRITERIA})
        missing = [k for k in cons if k not in self.values]
        if missing:
            raise ValueError(f"constraints: criterion {missing[0]!r} is not in this table; it holds {self.names}")
        ok = np.asarray(self.stable, dtype=bool).copy()
        for k, b in cons.items():
            ok &= self.values[k] <= b
        return ok

    def best_index(self, cost, constraints=None) -> int:
        """Index of the gain set with the least ``cost`` among the feasible ones.

        Parameters
        ----------
        cost : str
            Criterion to minimise.
        constraints : dict of str -> float, optional
            Upper bounds (:meth:`feasible`); default none (every stable gain set counts).

        Returns
        -------
        int

        Raises
        ------
        ValueError
            ``cost`` not in the table, a table with a scenario axis (aggregate over the scenarios
            first, :func:`ehatools.robust.aggregate`), or no stable and feasible gain set with a
            finite cost.
        """
        if cost not in self.values:
            raise ValueError(f"cost: criterion {cost!r} is not in this table; it holds {self.names}")
        if len(self.axes) != 1:
            raise ValueError(f"best: this table has the axes {self.axes}; aggregate over the scenarios first "
                             "(ehatools.robust.aggregate)")
        ok = self.feasible(constraints or {}) & np.isfinite(self.values[cost])
        if not ok.any():
            what = f"meets {dict(constraints)}" if constraints else "is stable with a finite cost"
            raise ValueError(f"best: no gain set of {ok.size} {what} ({cost!r})")
        idx = np.flatnonzero(ok)
        return int(idx[np.argmin(self.values[cost][idx])])

    def best(self, cost, constraints=None) -> np.ndarray:
        """Gains (Kp, Ki, Kd) with the least ``cost`` among the feasible gain sets.

        Parameters
        ----------
        cost : str
            Criterion to minimise.
        constraints : dict of str -> float, optional
            Upper bounds (:meth:`feasible`).

        Returns
        -------
        numpy.ndarray, shape (3,)
            [V/cm, V/(cm s), V s/cm] (a copy).

        Raises
        ------
        ValueError
            As :meth:`best_index`, or a table without gains.
        """
        if self.gains is None:
            raise ValueError("best: this table has no gains (an open-loop run)")
        return self.gains[self.best_index(cost, constraints)].copy()

    def to_frame(self):
        """The table as a ``pandas.DataFrame``, one row per gain set (per scenario and gain set).

        Returns
        -------
        pandas.DataFrame
            Index columns ``scenario`` (with a scenario axis), the gain columns (units in the
            names), one column per criterion ``name [unit]`` and ``stable``.
        """
        import pandas as pd

        shape = np.shape(self.stable)
        cols = {}
        if len(shape) > 1:
            lead = np.unravel_index(np.arange(int(np.prod(shape))), shape)
            for name, idx in zip(self.axes, lead):
                cols[name] = idx
        if self.gains is not None:
            cols.update({k: np.broadcast_to(v, shape).ravel()
                         for k, v in gain_columns(self.gains, self.position_unit).items()})
        for k, v in self.values.items():
            unit = criterion_unit(k, self.position_unit)
            cols[f"{k} [{unit}]" if unit else k] = np.asarray(v).ravel()
        cols["stable"] = np.asarray(self.stable).ravel()
        return pd.DataFrame(cols)


def inf_where_unstable(values, stable):
    """A criterion with inf where the loop is not stable or the value is NaN.

    Parameters
    ----------
    values : array_like
        The criterion [its unit]; NaN for an event not reached within the horizon.
    stable : array_like of bool
        Broadcastable to ``values``.

    Returns
    -------
    numpy.ndarray of float
    """
    a = np.asarray(values, dtype=float)
    return np.where(stable & ~np.isnan(a), a, np.inf)
