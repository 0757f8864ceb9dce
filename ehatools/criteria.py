"""The criteria of gain sets: their names and units, the :class:`Criteria` table, and the constraint rule.

Every per-gain-set result of the package is read from a :class:`Criteria`: a sweep, the loop
criteria of :func:`ehatools.evaluate.evaluate_criteria`, the margins, the scenario criteria of
:func:`ehatools.robust.robust_sweep`'s ``per_scenario`` (with a scenario axis) and ``Response.criteria()``.
:data:`CRITERIA` names the criteria and gives their units; :func:`check_constraints` and
:func:`violation` are the one check of upper bounds on them and the one scaled violation that
ranks gain sets breaking them.  What computes the criteria sits above this module (the simulations,
:mod:`ehatools.margins`, :mod:`ehatools.evaluate`), so that each of them can build the table.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from ._checks import constraint_bounds
from .defaults import plant_command_unit

__all__ = ["CRITERIA", "RESPONSE_CRITERIA", "LABELS", "REFERENCE_KINDS", "GAIN_NAMES", "criterion_unit",
           "criterion_label", "split_kind", "gain_units", "gain_columns", "criteria_units", "Criteria",
           "inf_where_unstable", "check_constraints", "constraint_scales", "violation", "violation_of"]

#: Criterion name -> (unit, group) of :func:`ehatools.evaluate.evaluate_criteria`.  Every one can be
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

#: The reference kinds that prefix a criterion's name (``step_ise``, ``load_iae``, ...).
REFERENCE_KINDS = ("step", "sine", "load", "array")

#: The gains' names: the columns of every tuning history and the keys of :func:`gain_units`
#: (d = 3; other d: g0, g1, ...).
GAIN_NAMES = ("Kp", "Ki", "Kd")

#: Readable name of each criterion, or of its part after a reference kind's prefix
#: (``"load_iae"`` reads ``"load IAE"``), for table columns and slider readouts.
LABELS = {
    "ise": "ISE", "iae": "IAE", "itae": "ITAE", "peak_u": "peak |u|", "overshoot": "overshoot",
    "rise_time": "rise time", "settling_time": "settling time", "steady_state_error": "steady-state error",
    "Ms": "Ms", "Mt": "Mt", "gain_margin": "GM", "phase_margin": "PM", "inverse_gain_margin": "1/GM",
    "negative_phase_margin": "-PM", "noise_gain": "noise gain",
}


def _units(unit, position_unit, command_unit):
    """``unit`` (written for cm and V) with the plant's position and command units put in."""
    return re.sub(r"(?<![A-Za-z])(cm|V)(?![A-Za-z])", lambda m: position_unit if m[1] == "cm" else command_unit,
                  unit)


def split_kind(name):
    """A criterion's name split at its reference kind's prefix.

    Parameters
    ----------
    name : str
        A criterion name.

    Returns
    -------
    (str or None, str)
        ``("load", "iae")`` for ``"load_iae"``; ``(None, name)`` for a name without a kind's prefix.
    """
    kind, sep, rest = name.partition("_")
    return (kind, rest) if sep and kind in REFERENCE_KINDS and rest in LABELS else (None, name)


def criterion_unit(name, position_unit="cm", command_unit="V"):
    """Unit of a criterion for a plant whose position is in ``position_unit``.

    Parameters
    ----------
    name : str
        Criterion name (:data:`CRITERIA` or :data:`RESPONSE_CRITERIA`, units given for cm and V).
    position_unit : str
        The plant's output unit (e.g. an ARX model's ``output_unit``).
    command_unit : str
        The plant's input unit (the valve command's, V on the emulator).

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
        unit, _ = CRITERIA[name]
    elif name in RESPONSE_CRITERIA:
        unit = RESPONSE_CRITERIA[name]
    else:
        raise ValueError(f"criterion_unit: unknown criterion {name!r}; known: {sorted({**CRITERIA, **RESPONSE_CRITERIA})}")
    return _units(unit, position_unit, command_unit)


def criterion_label(name, kind=None, unit=True, position_unit="cm", command_unit="V"):
    """Readable name of a criterion, with its unit in brackets: ``"step ISE [cm² s]"``.

    Parameters
    ----------
    name : str
        Criterion name (:data:`CRITERIA` or :data:`RESPONSE_CRITERIA`).
    kind : str, optional
        The reference kind of the run the criterion comes from: its prefix is left out
        (``criterion_label("sine_ise", kind="sine") == "ISE [cm² s]"``).
    unit : bool
        Append `` [unit]`` (nothing for a criterion without a unit, e.g. Ms).
    position_unit, command_unit : str
        As :func:`criterion_unit`.

    Returns
    -------
    str

    Raises
    ------
    ValueError
        An unknown name.
    """
    u = criterion_unit(name, position_unit, command_unit)
    prefix, rest = split_kind(name)
    label = LABELS.get(rest, rest) if prefix in (None, kind) else f"{prefix} {LABELS[rest]}"
    return f"{label} [{u}]" if unit and u else label


def gain_units(position_unit="cm", command_unit="V"):
    """Units of the PID gains for a plant of the given position and command units.

    Parameters
    ----------
    position_unit, command_unit : str
        The plant's output and input units.

    Returns
    -------
    dict
        ``{"Kp": "V/cm", "Ki": "V/(cm s)", "Kd": "V s/cm"}`` for the defaults.
    """
    x, u = position_unit, command_unit
    return dict(zip(GAIN_NAMES, (f"{u}/{x}", f"{u}/({x} s)", f"{u} s/{x}")))


def gain_columns(gains, position_unit="cm", command_unit="V"):
    """The gain columns of a table: ``{"Kp [V/cm]": ..., "Ki [V/(cm s)]": ..., "Kd [V s/cm]": ...}``.

    Parameters
    ----------
    gains : numpy.ndarray, shape (n, 3)
        Kp, Ki, Kd [V/position unit, V/(position unit s), V s/position unit].
    position_unit, command_unit : str
        The position and command units in the column names.

    Returns
    -------
    dict
    """
    return {f"{k} [{u}]": gains[:, j] for j, (k, u) in enumerate(gain_units(position_unit, command_unit).items())}


def criteria_units(plant, cost, constraints=(), position_unit=None, command_unit=None):
    """Units of a cost criterion, its constraints and the gains for a plant.

    Parameters
    ----------
    plant : object with ``output_unit``, or None
        The plant (its ``output_unit``; cm where it has none, and for None).
    cost : str
        Cost criterion (:data:`CRITERIA`).
    constraints : iterable of str
        Constrained criteria.
    position_unit, command_unit : str, optional
        The units, where given (a rig run's); default the plant's (its ``output_unit``, cm where it has
        none; its ``input_unit``, as :func:`ehatools.simulate_batch` labels it, V for a transfer function).

    Returns
    -------
    dict
        ``{"cost": unit, name: unit, ..., "Kp": ..., "Ki": ..., "Kd": ...}``.
    """
    x = position_unit or getattr(plant, "output_unit", "") or "cm"
    c = command_unit or plant_command_unit(plant)
    return {"cost": criterion_unit(cost, x, c), **{k: criterion_unit(k, x, c) for k in constraints},
            **gain_units(x, c)}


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
    command_unit : str
        The plant's input unit (an identified model's, ``"V"`` for the rig and eq. (18)): the
        unit of the gains' and the commands' "V" in :func:`criterion_unit`.
    """

    gains: np.ndarray | None
    values: dict
    stable: np.ndarray
    settings: dict = field(default_factory=dict)
    position_unit: str = "cm"
    axes: tuple = ("set",)
    command_unit: str = "V"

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

    @property
    def kind(self):
        """The reference kind of the run the table comes from (``settings["reference"]``), or None."""
        kind = self.settings.get("reference")
        return kind if isinstance(kind, str) else None

    def lookup(self, name):
        """The table's name for ``name``: itself, or with the table's reference kind as prefix.

        Parameters
        ----------
        name : str
            A criterion name, or its part after the kind's prefix (``"ise"`` finds ``"sine_ise"``
            in a sine run's table; ``"peak_u"`` finds ``"peak_u"`` or ``"sine_peak_u"``).

        Returns
        -------
        str or None
            None where the table holds neither (e.g. ``"rise_time"`` of a sine run).
        """
        if name in self.values:
            return name
        full = f"{self.kind}_{name}" if self.kind else None
        return full if full in self.values else None

    def join(self, *others):
        """One table with the criteria of this table and of ``others`` (e.g. a step, a sine and a load run).

        Parameters
        ----------
        *others : Criteria
            Tables of the same gain sets (same gains, axes and position unit), with names of their own.

        Returns
        -------
        Criteria
            Stable where every table is; ``settings``: ``{"parts": [each table's settings]}``.

        Raises
        ------
        ValueError
            Another gain grid, shape, axes or position unit, or a name held by two tables (named).
        """
        values, stable = dict(self.values), np.asarray(self.stable, dtype=bool).copy()
        for i, other in enumerate(others):
            if not isinstance(other, Criteria):
                raise ValueError(f"join: argument {i} is a {type(other).__name__}, not a Criteria")
            same = (np.shape(other.stable) == stable.shape and other.axes == self.axes
                    and other.position_unit == self.position_unit and other.command_unit == self.command_unit
                    and (self.gains is None) == (other.gains is None)
                    and (self.gains is None or np.array_equal(self.gains, other.gains)))
            if not same:
                raise ValueError(f"join: table {i} is not of the same gain sets (gains, shape "
                                 f"{np.shape(other.stable)}, axes {other.axes}, units {other.position_unit!r}, "
                                 f"{other.command_unit!r}) as this one (shape {stable.shape}, axes {self.axes}, "
                                 f"{self.position_unit!r}, {self.command_unit!r})")
            clash = [k for k in other.values if k in values]
            if clash:
                raise ValueError(f"join: criterion {clash[0]!r} of table {i} is already in the table")
            values.update(other.values)
            stable &= np.asarray(other.stable, dtype=bool)
        settings = {"parts": [self.settings, *(o.settings for o in others)]}
        return Criteria(None if self.gains is None else self.gains.copy(), values, stable, settings,
                        self.position_unit, self.axes, self.command_unit)

    def to_frame(self, which=None, labels=False, with_gains=True, command_unit=None, position_unit=None):
        """The table as a ``pandas.DataFrame``, one row per gain set (per scenario and gain set).

        Parameters
        ----------
        which : sequence of str, optional
            The criteria to put in, in this order (:meth:`lookup` names: ``"ise"`` is the table's
            ``<kind>_ise``); default all, in the table's order.
        labels : bool
            Readable column names, ``"step ISE [cm² s]"`` (:func:`criterion_label`, the table's
            reference kind left out: ``"ISE [cm² s]"`` of a step run); default the criteria's names,
            ``"step_ise [cm² s]"``.
        with_gains : bool
            Put in the gain columns.
        command_unit : str, optional
            The command's unit in the column names; default the table's :attr:`command_unit`.
        position_unit : str, optional
            The position's unit in the column names; default the table's :attr:`position_unit`
            (a notebook passes its record's label, e.g. ``"position unit"`` for a record without
            units, so that it finds the columns by the names it prints).

        Returns
        -------
        pandas.DataFrame
            Index columns ``scenario`` (with a scenario axis), the gain columns (units in the
            names), one column per criterion and ``stable``.

        Raises
        ------
        ValueError
            A name of ``which`` the table does not hold.
        """
        import pandas as pd

        names = self.names if which is None else [which] if isinstance(which, str) else list(which)
        found = [self.lookup(k) for k in names]
        if None in found:
            raise ValueError(f"to_frame: criterion {names[found.index(None)]!r} is not in this table; "
                             f"it holds {self.names}")
        shape = np.shape(self.stable)
        pu = self.position_unit if position_unit is None else position_unit
        command_unit = self.command_unit if command_unit is None else command_unit
        cols = {}
        if len(shape) > 1:
            lead = np.unravel_index(np.arange(int(np.prod(shape))), shape)
            for name, idx in zip(self.axes, lead):
                cols[name] = idx
        if self.gains is not None and with_gains:
            cols.update({k: np.broadcast_to(v, shape).ravel()
                         for k, v in gain_columns(self.gains, pu, command_unit).items()})
        for k in found:
            if labels:
                col = criterion_label(k, self.kind, position_unit=pu, command_unit=command_unit)
            else:
                unit = criterion_unit(k, pu, command_unit)
                col = f"{k} [{unit}]" if unit else k
            cols[col] = np.asarray(self.values[k]).ravel()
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


def check_constraints(constraints):
    """Validate ``{criterion name: upper bound}``; returns a dict of floats.

    The package's one rule (:func:`ehatools._checks.constraint_bounds`): names from
    :data:`CRITERIA`; each bound a finite real number (bool and text refused; an infinite
    bound is refused with the advice to drop the constraint).

    Parameters
    ----------
    constraints : dict or None
        Upper bounds in the criterion's unit (see :data:`CRITERIA`).

    Returns
    -------
    dict

    Raises
    ------
    ValueError
        Not a mapping, an unknown criterion name or a bound that is NaN, infinite or not a
        real number (the constraint is named).
    """
    return constraint_bounds(constraints, known=CRITERIA)


def constraint_scales(constraints):
    """The bounds of ``constraints`` and the scales of their violations, ``max(|b|, 1)``.

    A value ``v`` of a constrained criterion is ``(v - b) / max(|b|, 1)`` in scaled units: 0 on
    the bound, positive beyond it (:func:`violation` sums the positive parts).

    Parameters
    ----------
    constraints : mapping
        ``{name: upper bound}``, already checked [criterion units].

    Returns
    -------
    b : numpy.ndarray, shape (k,)
        The bounds, in the order of ``constraints`` [criterion units].
    s : numpy.ndarray, shape (k,)
        Their scales [criterion units].
    """
    b = np.array([float(v) for v in constraints.values()], dtype=float)
    return b, np.maximum(np.abs(b), 1.0)


def violation(values, constraints):
    """The package's one scaled violation: ``sum_k max((v_k - b_k) / max(|b_k|, 1), 0)`` per row.

    Every "least violating" choice in ehatools (:func:`ehatools.tuning.tune`,
    :func:`ehatools.adaptive.tune_adaptive`, :func:`ehatools.baselines.constrained_optimum`)
    ranks by it.  Dividing by ``max(|b|, 1)`` makes the terms comparable across units while a
    bound near 0 does not blow them up.  A NaN constraint value counts as an infinite violation,
    and so does a non-finite ``values["cost"]`` (an unstable or failed run), if present.

    Parameters
    ----------
    values : mapping
        ``{name: array (m,)}`` with every constrained name [criterion units] (and optionally
        ``"cost"``).
    constraints : mapping
        ``{name: upper bound}``, already checked (:func:`check_constraints` or
        :func:`ehatools._checks.constraint_bounds`).

    Returns
    -------
    numpy.ndarray, shape (m,)
        0 where every bound holds [-].

    Examples
    --------
    >>> violation({"overshoot": [4.0, 7.5], "Ms": [1.2, 2.0]}, {"overshoot": 5.0, "Ms": 1.6}).tolist()
    [0.0, 0.75]
    """
    names = list(constraints) + (["cost"] if "cost" in values else [])
    if not names:
        raise ValueError("violation: no constraints and no 'cost' to size the result")
    total = np.zeros(np.asarray(values[names[0]], float).size)
    bounds, scales = constraint_scales(constraints)
    for k, b, s in zip(constraints, bounds, scales):
        v = np.asarray(values[k], float).ravel()
        with np.errstate(invalid="ignore"):
            total = total + np.where(np.isnan(v), np.inf, np.maximum((v - b) / s, 0.0))
    if "cost" in values:
        total = np.where(np.isfinite(np.asarray(values["cost"], float).ravel()), total, np.inf)
    return total


def violation_of(cost, values, constraints):
    """:func:`violation` of m evaluations held as arrays, as the tuners log them.

    Parameters
    ----------
    cost : array_like, shape (m,)
        Observed costs (inf: unstable or failed) [cost unit].
    values : array_like, shape (m, k)
        Observed constrained criteria, columns in the order of ``constraints`` [their units].
    constraints : mapping
        ``{name: upper bound}``, already checked.

    Returns
    -------
    numpy.ndarray, shape (m,)
        0 where every bound holds and the cost is finite [-].
    """
    return violation({"cost": cost, **dict(zip(constraints, np.asarray(values, float).T))}, constraints)
