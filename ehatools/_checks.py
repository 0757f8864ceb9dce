"""Shared input checks of the ehatools package (private).

This is the only module whose private helpers other ehatools modules may
import (``tests/test_imports.py`` enforces it).  It sits at the bottom of the
import order (data checks -> models/metrics -> simulation -> tuning -> plots):
it imports numpy only, at module level.

Every check raises :class:`DataError`, a :class:`ValueError` that may carry
the row and column of the offending value, so callers (e.g.
:func:`ehatools.iodata.read_csv`, which turns a row into a file line) never
have to parse a message.
"""

from __future__ import annotations

import math
import numbers
import operator

import numpy as np

__all__ = [
    "DataError", "is_finite_real", "finite_real", "positive_ts", "integer", "check_finite", "real_array",
    "gains_array", "discrete_siso", "check_bounded", "constraint_bounds",
    "box_bounds", "noise_seeds", "length_unit", "unit_name",
]

class DataError(ValueError):
    """A ValueError that knows where the bad value is.

    Parameters
    ----------
    message : str
        The user-facing message (names the problem and where it is).
    row : int, optional
        0-based row (sample) of the bad value.
    column : str, optional
        Column (signal) name of the bad value.
    """

    def __init__(self, message, row=None, column=None):
        super().__init__(message)
        self.row = row
        self.column = column


def is_finite_real(value) -> bool:
    """True for a finite real scalar (int, float, numpy int/float incl. float32; not bool, str, complex).

    Parameters
    ----------
    value : object
        Anything.

    Returns
    -------
    bool
    """
    if isinstance(value, (bool, np.bool_)):
        return False
    return np.ndim(value) == 0 and np.asarray(value).dtype.kind in "iuf" and bool(np.isfinite(value))


def finite_real(value, name, unit=""):
    """``value`` as a float, or DataError if it is not a finite real scalar.

    Parameters
    ----------
    value : object
        The value to check.
    name : str
        Its name in the message.
    unit : str, optional
        Its unit in the message (e.g. ``"s"``).

    Returns
    -------
    float
    """
    if not is_finite_real(value):
        u = f" [{unit}]" if unit else ""
        raise DataError(f"{name} must be a finite real number{u} (not bool, complex or text), "
                        f"got {value!r} of type {type(value).__name__}")
    return float(value)


def positive_ts(Ts, name="Ts"):
    """The package's one sampling-time check: a finite real scalar > 0 [s].

    Parameters
    ----------
    Ts : object
        Sampling time to check [s].
    name : str
        Its name in the message.

    Returns
    -------
    float
        ``Ts`` as a float [s] (numpy float32 and integers are accepted; bool, complex and
        text are refused).
    """
    if not (is_finite_real(Ts) and Ts > 0):
        raise DataError(f"{name} must be a finite number > 0 [s] (real, not bool, complex or text), got {Ts!r}")
    return float(Ts)


def integer(value, name, minimum=None):
    """``value`` as an int, or DataError if it is not a whole number (bool refused, 3.0 accepted).

    Parameters
    ----------
    value : object
        The value to check.
    name : str
        Its name in the message (e.g. ``"max_lag"``).
    minimum : int, optional
        Smallest accepted value.

    Returns
    -------
    int
    """
    if isinstance(value, (bool, np.bool_)):
        ok = False
    elif isinstance(value, numbers.Integral):
        ok = True
    else:
        ok = is_finite_real(value) and float(value).is_integer()
    if not ok:
        raise DataError(f"{name} must be a whole number, got {value!r}")
    n = operator.index(value) if isinstance(value, numbers.Integral) else int(value)
    if minimum is not None and n < minimum:
        raise DataError(f"{name} must be >= {minimum}, got {n}")
    return n


def noise_seeds(seed, n, name="seed"):
    """One sensor-noise seed for every configuration, or one seed per configuration.

    Parameters
    ----------
    seed : int, None, numpy.random.SeedSequence, BitGenerator, Generator or sequence of int
        An int (or None, fresh entropy; or anything else ``numpy.random.default_rng``
        takes but a sequence) seeds one noise sequence shared by all ``n`` configurations;
        a sequence of ``n`` non-negative ints gives each its own.
    n : int
        Number of configurations (gain sets) [-].
    name : str
        Its name in the message.

    Returns
    -------
    int, None, the numpy seed object or numpy.ndarray of int, shape (n,)
    """
    if seed is None or isinstance(seed, (np.random.SeedSequence, np.random.BitGenerator, np.random.Generator)):
        return seed
    if np.ndim(seed) == 0:
        return integer(seed, name, minimum=0)
    if isinstance(seed, (str, bytes)) or np.ndim(seed) != 1 or len(seed) != n:
        raise DataError(f"{name} must be one whole number or one per gain set ({n}), got shape {np.shape(seed)}")
    out = [integer(v, f"{name}[{i}]", minimum=0) for i, v in enumerate(list(seed))]
    big = [i for i, v in enumerate(out) if v >= 2 ** 64]
    if big:
        raise DataError(f"{name}[{big[0]}] must be < 2**64, got {out[big[0]]}")
    return np.array(out, dtype=np.uint64)


def check_finite(values, where, index="sample {}", column=None, columns=None):
    """Raise the package's one non-finite report, or return ``values`` as a float array.

    The message names the first non-finite entry and how many there are in total:
    ``"<where>: sample 5 is not finite (nan); 3 non-finite value(s) in total"``.

    Parameters
    ----------
    values : array_like
        Real values (any shape).  Complex values are refused (not truncated).
    where : str
        What the values are (e.g. ``"column 'y'"``, ``"reference array"``).
    index : str
        Format of the position in the message, ``{}`` standing for the index
        (``"sample {}"``, ``"row {}"``, ``"predicted[{}]"``).
    column : str, optional
        Column name carried by the :class:`DataError`.
    columns : sequence of str, optional
        For 2-D values: names of the columns, so that the message reads
        ``"<where>: row 0, column Ki is not finite ..."``.

    Returns
    -------
    numpy.ndarray
        ``values`` as float.
    """
    a = real_array(values, where)
    bad = ~np.isfinite(a)
    if bad.any():
        pos = tuple(int(p) for p in np.argwhere(np.atleast_1d(bad))[0])
        v = np.atleast_1d(a)[pos]
        if columns is not None and len(pos) == 2:
            column = str(columns[pos[1]])
            loc = f"{pos[0]}, column {column}"
        elif len(pos) == 2 and index.startswith("row"):
            loc = f"{pos[0]}, column {pos[1]}"
        else:
            loc = ", ".join(map(str, pos))
        raise DataError(f"{where}: {index.format(loc)} is not finite ({float(v)!r}); "
                        f"{int(bad.sum())} non-finite value(s) in total", row=pos[0], column=column)
    return a


def real_array(values, where):
    """``values`` as a float array; DataError for complex or non-numeric values (no ComplexWarning).

    Parameters
    ----------
    values : array_like
        Values to convert.
    where : str
        What they are, for the message.

    Returns
    -------
    numpy.ndarray
    """
    if not isinstance(values, np.ndarray):
        try:   # convert first, so that a list holding one complex number is seen as complex too
            values = np.asarray(values)
        except (TypeError, ValueError) as exc:
            raise DataError(f"{where}: values are not numeric ({exc})") from None
    if np.iscomplexobj(values):
        raise DataError(f"{where}: values must be real, got complex values")
    try:
        return np.asarray(values, dtype=float)
    except (TypeError, ValueError) as exc:
        raise DataError(f"{where}: values are not numeric ({exc})") from None


def gains_array(gains):
    """An ``(n, 3)`` float array of PID gains Kp, Ki, Kd from a DesignSpace or array.

    Parameters
    ----------
    gains : DesignSpace or array_like, shape (3,) or (n, 3)
        Kp [V/position unit], Ki [V/(position unit s)], Kd [V s/position unit].

    Returns
    -------
    numpy.ndarray, shape (n, 3)
        n >= 1 (an empty set of gains is refused).
    """
    if hasattr(gains, "gains") and not isinstance(gains, np.ndarray):
        gains = gains.gains
    g = real_array(gains, "gains (Kp, Ki, Kd)")
    g = np.atleast_2d(g)
    if g.ndim != 2 or g.shape[1] != 3:
        raise DataError(f"gains must be a DesignSpace or an (n, 3) array of Kp, Ki, Kd; got shape {np.shape(gains)}")
    if g.shape[0] == 0:
        raise DataError("gains: no gain sets (shape (0, 3)); give at least one (Kp, Ki, Kd)")
    return g


def discrete_siso(plant, where="plant"):
    """(sys, num, den, dt) of a discrete SISO plant.

    Parameters
    ----------
    plant : control.TransferFunction, control.StateSpace or object with ``to_tf()``
        The plant.
    where : str
        Caller's name, for the message.

    Returns
    -------
    sys : control.TransferFunction or control.StateSpace
    num, den : numpy.ndarray
        Polynomials in z (descending, leading zeros trimmed, not normalised).
    dt : float
        Sampling time [s].
    """
    import control as ct

    sys = plant.to_tf() if hasattr(plant, "to_tf") else plant
    if not isinstance(sys, (ct.TransferFunction, ct.StateSpace)):
        raise DataError(f"{where}: plant must be a control.TransferFunction/StateSpace or have .to_tf(), "
                        f"got {type(plant)}")
    if not sys.issiso():
        raise DataError(f"{where}: plant must be SISO")
    dt = sys.dt
    if dt is None or isinstance(dt, bool) or not dt > 0:
        raise DataError(f"{where}: plant must be discrete with a numeric sampling time dt [s], got dt={dt!r}")
    tf = sys if isinstance(sys, ct.TransferFunction) else ct.tf(sys)
    num = np.trim_zeros(np.atleast_1d(np.asarray(tf.num[0][0], dtype=float)).ravel(), "f")
    den = np.trim_zeros(np.atleast_1d(np.asarray(tf.den[0][0], dtype=float)).ravel(), "f")
    if num.size == 0:
        raise DataError(f"{where}: plant has a zero numerator")
    return sys, num, den, float(dt)


def unit_name(value, name):
    """``value`` if it is a non-empty unit name, else DataError.

    Parameters
    ----------
    value : object
        The unit name to check (e.g. ``"V"``).
    name : str
        Its argument's name in the message (e.g. ``"command_unit"``).

    Returns
    -------
    str
    """
    if not isinstance(value, str) or not value:
        raise DataError(f"{name} must be a non-empty unit name, got {value!r}")
    return value


def check_bounded(model, values, where, limit=math.inf):
    """Raise DataError if a simulation of ``model`` is non-finite or exceeds ``limit``.

    Parameters
    ----------
    model : object with ``poles()``
        The simulated model (its largest pole modulus is named in the message).
    values : array_like
        Simulated values, the sample along axis 0 [output unit].
    where : str
        Caller's name, for the message.
    limit : float
        Largest accepted magnitude [output unit]; default: only non-finite values are refused.
    """
    values = np.asarray(values)
    with np.errstate(invalid="ignore"):
        bad = ~np.isfinite(values) | (np.abs(values) > limit)
    if values.ndim > 1:
        bad = bad.reshape(values.shape[0], -1).any(axis=1)
    if not bad.any():
        return
    k = int(np.flatnonzero(bad)[0])
    poles = model.poles()
    rho = float(np.max(np.abs(poles))) if poles.size else 0.0
    what = "overflows (non-finite)" if math.isinf(limit) else f"exceeds {limit:.3g} in magnitude"
    raise DataError(f"{where}: the model's simulation diverges (largest |pole| = {rho:.6g}"
                    f"{' > 1, unstable' if rho > 1 else ''}): the output {what} at sample {k} "
                    f"of {values.shape[0]}", row=k)


def constraint_bounds(constraints, known=None, where="constraints"):
    """The package's one check of upper bounds ``{constraint name: bound}``.

    The rule (every tuner, evaluator and :meth:`ehatools.criteria.Criteria.feasible` uses it):
    names are strings other than ``"cost"`` (and, with ``known``, one of those names); a bound
    is a finite real number -- int, float or numpy int/float incl. float32; bool, text and
    complex are refused; NaN is refused; an infinite bound is refused with the advice to drop
    the constraint (it would bound nothing, and its scaled violation would be undefined).

    Parameters
    ----------
    constraints : mapping or None
        ``{name: upper bound}``, each bound in its criterion's unit.
    known : collection of str, optional
        Accepted names (e.g. :data:`ehatools.criteria.CRITERIA`); default any string.
    where : str
        Name of the argument, for the message.

    Returns
    -------
    dict
        ``{name: float}`` in the given order (empty for None).
    """
    if constraints is None:
        return {}
    if not hasattr(constraints, "items"):
        raise DataError(f"{where} must be a dict {{criterion: upper bound}}, got {type(constraints).__name__}")
    out = {}
    for name, bound in constraints.items():
        if not isinstance(name, str) or name == "cost":
            raise DataError(f"{where}: constraint names must be strings other than 'cost', got {name!r}")
        if known is not None and name not in known:
            raise DataError(f"{where}: unknown criterion {name!r}; known: {sorted(known)}")
        if isinstance(bound, (bool, np.bool_)) or not (np.ndim(bound) == 0
                                                        and np.asarray(bound).dtype.kind in "iuf"):
            raise DataError(f"{where}: constraint {name!r}: bound must be a finite real number "
                            f"(not bool, complex or text), got {bound!r}")
        b = float(bound)
        if math.isnan(b):
            raise DataError(f"{where}: constraint {name!r}: bound must be finite, got NaN")
        if math.isinf(b):
            raise DataError(f"{where}: constraint {name!r}: bound must be finite, got {b}; "
                            f"to leave {name!r} unbounded, drop the constraint")
        out[name] = b
    return out


def box_bounds(bounds, where="bounds", d=None, open_high=False, strict=False):
    """The package's one check of a box ``(low, high)`` per gain.

    Parameters
    ----------
    bounds : array_like, shape (d, 2)
        Lowest and highest value per axis [unit of that gain].
    where : str
        Name of the argument, for the message.
    d : int, optional
        Required number of axes (e.g. 3 for Kp, Ki, Kd); default any d >= 1.
    open_high : bool
        Accept ``high = inf`` (a box open above); otherwise every entry must be finite.
    strict : bool
        Require ``low < high`` (an axis of positive width); otherwise ``low <= high``.

    Returns
    -------
    numpy.ndarray, shape (d, 2)
    """
    b = real_array(bounds, where)
    if b.ndim != 2 or b.shape[1] != 2 or b.shape[0] < 1 or (d is not None and b.shape[0] != d):
        n = "d" if d is None else str(d)
        raise DataError(f"{where} must have shape ({n}, 2) = (low, high) per gain, got shape {b.shape}")
    finite = np.isfinite(b[:, 0]).all() and (~np.isnan(b[:, 1])).all() and (
        open_high and (b[:, 1] > -np.inf).all() or np.isfinite(b[:, 1]).all())
    if not finite or np.any(b[:, 1] < b[:, 0]) or (strict and np.any(b[:, 1] == b[:, 0])):
        rel = "<" if strict else "<="
        fin = "finite low and high (high may be inf)" if open_high else "finite"
        raise DataError(f"{where} must be {fin} with low {rel} high per gain, got {b.tolist()}")
    return b


def length_unit(unit, lengths, where, advice=""):
    """A record's position unit, if it is a length: the package's one check of it.

    Parameters
    ----------
    unit : str or None
        The record's position unit (``IOData.output_unit``); surrounding blanks are ignored.
    lengths : mapping of str to float
        The known lengths and their size [m] (:data:`ehatools.measurement.LENGTH_UNITS`).
    where : str
        Who needs the length, for the message (e.g. ``"CALIBRATION"``, ``"calibrate"``).
    advice : str
        What the user can do instead, appended to the message.

    Returns
    -------
    str
        The unit, stripped: a key of ``lengths``.
    """
    unit = (unit or "").strip()
    if unit not in lengths:
        raise DataError(f"{where} needs the record's positions in a length unit, one of {tuple(lengths)}; "
                        f"this record's are in {unit!r}{advice}")
    return unit
