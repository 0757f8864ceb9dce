"""Objectives of PID tuning for many gain sets at once: every criterion, the tuners' contract.

:func:`evaluate_criteria` gathers every criterion of :data:`~ehatools.table.CRITERIA` into a
:class:`~ehatools.table.Criteria` table, which :func:`ehatools.evaluate.evaluator` wraps in the tuners'
contract ``evaluate(gains (m, 3)) -> {"cost": (m,), "<constraint>": (m,), ...}``; :func:`violation` and
:func:`parse_evaluation` are the shared constraint helpers.  The margins: :mod:`ehatools.margins`.
"""

from __future__ import annotations

import numpy as np

from ._checks import constraint_bounds
from .defaults import plant_command_unit, plant_position_unit
from .closedloop import sweep
from .loopalgebra import loop_polynomials
from .margins import loop_margins
from .table import CRITERIA, Criteria

__all__ = ["evaluate_criteria", "check_constraints", "violation", "parse_evaluation"]


def _check_names(names, where):
    bad = [k for k in names if k not in CRITERIA]
    if bad:
        raise ValueError(f"{where}: unknown criterion {bad[0]!r}; known: {sorted(CRITERIA)}")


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
    for k, b in constraints.items():
        v = np.asarray(values[k], float).ravel()
        with np.errstate(invalid="ignore"):
            total = total + np.where(np.isnan(v), np.inf, np.maximum((v - b) / max(abs(b), 1.0), 0.0))
    if "cost" in values:
        total = np.where(np.isfinite(np.asarray(values["cost"], float).ravel()), total, np.inf)
    return total


def evaluate_criteria(plant, gains, which=None, duration=10.0, step_amplitude=1.0, sine_amplitude=1.0,
             sine_frequency=0.1, load=1.0, derivative="backward", N=None, u_limits=None, b=1.0, c=1.0) -> Criteria:
    """Evaluate loop criteria of many gain sets in one batch per experiment.

    Step (r = ``step_amplitude``), sine (``sine_amplitude`` at ``sine_frequency``) and load
    (r = 0, ``load`` V at the plant input) responses by :func:`ehatools.closedloop.sweep` (the
    linear discrete loop), and :func:`loop_margins`.  Only the groups needed for ``which`` are run.

    Parameters
    ----------
    plant : control.TransferFunction or object with ``to_tf()``
        Discrete plant, [V] -> [cm].
    gains : DesignSpace or array_like, shape (n, 3)
        Kp [V/cm], Ki [V/(cm s)], Kd [V s/cm].
    which : str or iterable of str, optional
        Criterion name or names (:data:`CRITERIA`); default all.
    duration : float
        Horizon of the simulations [s].
    step_amplitude, sine_amplitude : float
        Reference step [cm] and sine amplitude [cm].
    sine_frequency : float
        Sine frequency [Hz].
    load : float
        Load step at the plant input [V].
    derivative, N
        Derivative form and filter coefficient [1/s] (:mod:`ehatools.pid`).
    u_limits : (float, float), optional
        Command saturation of the step, sine and load simulations [command unit] (a rig's valve
        range); the margins stay those of the linear loop.  None: unsaturated.
    b, c : float
        Set-point weights [-] of the rig's PID (:class:`ehatools.pid.PID`): settings kept for
        every gain set; they shape the step and sine responses, not the load response or the
        margins (which depend on the feedback part C(z) only).

    Returns
    -------
    Criteria

    Raises
    ------
    ValueError
        Unknown criterion name (names ``which``), or as :func:`loop_margins` / ``sweep``.
    """
    names = list(CRITERIA) if which is None else [which] if isinstance(which, str) else list(which)
    _check_names(names, "which")
    groups = {CRITERIA[k][1] for k in names}
    pid = dict(derivative=derivative, N=N)
    weights = {} if (b, c) == (1.0, 1.0) else dict(b=b, c=c)
    lp = loop_polynomials(plant, gains, **pid)
    g = lp.bank.gains
    stable = lp.stable
    v = {}
    sim = dict(pid) if u_limits is None else dict(pid, u_limits=u_limits)
    if "step" in groups:
        v.update(sweep(plant, g, "step", duration=duration, amplitude=step_amplitude, **sim, **weights).values)
    if "sine" in groups:
        v.update(sweep(plant, g, "sine", duration=duration, amplitude=sine_amplitude,
                       frequency=sine_frequency, step_info=False, **sim, **weights).values)
    if "load" in groups:
        v.update(sweep(plant, g, "load", duration=duration, load_voltage=load, **sim).values)
    if "margins" in groups:
        v.update(loop_margins(plant, g, **pid).criteria().values)
    values = {k: np.asarray(v[k], float) for k in names}
    settings = dict(duration=duration, step_amplitude=step_amplitude, sine_amplitude=sine_amplitude,
                    sine_frequency=sine_frequency, load=load, derivative=derivative, N=N, **weights)
    if u_limits is not None:
        settings["u_limits"] = tuple(float(x) for x in u_limits)
    return Criteria(g.copy(), values, stable.copy(), settings, plant_position_unit(plant), command_unit=plant_command_unit(plant))


def parse_evaluation(values, g, names):
    """The shared parser of the evaluate contract (:class:`ehatools.evaluate.Evaluator`): ``(cost (m,), constraints (m, k))``.

    ``values`` must be a mapping with ``"cost"`` and every name in ``names``, each of m values.
    The cost may be ``inf`` (an unstable or failed run), never NaN or ``-inf``; a constraint value
    may be NaN only where the cost is not finite.  Every ValueError names the gain set.

    Parameters
    ----------
    values : mapping
        What ``evaluate(g)`` returned [criterion units].
    g : numpy.ndarray, shape (m, d)
        The gain sets evaluated [gain units].
    names : list of str
        Constraint names expected.

    Returns
    -------
    F : numpy.ndarray, shape (m,)
        Cost [its unit].
    C : numpy.ndarray, shape (m, len(names))
        Constraint values [their units].
    """
    m = g.shape[0]
    try:
        keys = set(values.keys())
    except AttributeError:
        keys = "the key 'cost'" + (f" and the constraints {names}" if names else "")
        raise ValueError(f"evaluate must return a mapping with {keys}, got {type(values).__name__} "
                         f"for gain set {g[0].tolist()}") from None
    missing = [k for k in ["cost"] + names if k not in keys]
    if missing:
        raise ValueError(f"evaluate returned no {missing} for the gain sets starting {g[0].tolist()} "
                         f"(keys {sorted(map(str, keys))})")
    cols = {}
    for k in ["cost"] + names:
        a = np.asarray(values[k], dtype=float).ravel()
        if a.shape != (m,):
            raise ValueError(f"evaluate returned {a.size} values of {k!r} for {m} gain sets "
                             f"(starting {g[0].tolist()})")
        cols[k] = a
    F = cols["cost"]
    bad = np.flatnonzero(np.isnan(F) | (F == -np.inf))
    if bad.size:
        raise ValueError(f"evaluate returned cost {F[bad[0]]} for gain set {g[bad[0]].tolist()}: "
                         "return inf for an unstable or failed run")
    C = np.column_stack([cols[n] for n in names]) if names else np.empty((m, 0))
    bad = np.argwhere(np.isnan(C) & np.isfinite(F)[:, None])
    if bad.size:
        i, j = bad[0]
        raise ValueError(f"evaluate returned NaN for {names[j]!r} at gain set {g[i].tolist()} with a finite cost")
    return F, C
