"""A rig's record: load it and identify it the same way everywhere.

:func:`load_record` reads a record with the workbook's column mapping (``COLUMNS``);
:func:`sample_range` turns the workbook's 1-based inclusive ranges into slices; :func:`identify`
fits the ARX model every notebook uses (offset choices in its docstring).  Closed-loop
validation of such a record: :mod:`ehatools.recordedloop`.

A record without a command channel (only the set point r and the position y: the loop closed
inside the rig's own controller) is read with the reference as the model's input
(:func:`load_record` with ``COLUMNS`` naming a ``"reference"`` but no ``"input"``): its model is
the inner closed loop r -> y, and :func:`is_inner_loop` tells a notebook so.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ._checks import DataError, is_finite_real
from .arxmodel import ARXModel, arx
from .faults import fault_warning
from .filetype import describe, sniff
from .formats import open_record
from .iodata import IOData, parse_column_name, read_csv
from .timeaxis import DEFAULT_TOLERANCE, RESAMPLE_METHODS, TimeGrid, check_grid
from .timeaxis import resample as resample_channels

__all__ = ["OFFSETS", "READ_KEYS", "SCALE_KEYS", "SHIPPED_RECORD", "Identification",
           "load_record", "INNER_LOOP_KEY", "is_inner_loop", "inner_loop_note", "unit_labels",
           "reference_name", "reference_signal", "sample_range", "identify"]

OFFSETS = ("keep", "remove", "estimate")
_COLUMN_KEYS = ("time", "input", "output", "reference")
#: The keys of a ``READ`` dict (a text record's options, :func:`ehatools.read_csv`).
READ_KEYS = ("skip", "header", "comment", "sep", "decimal", "encoding", "usecols", "ts_pattern")
#: The keys of one ``SCALE`` entry: ``value = scale * raw + offset``, in ``unit``.
SCALE_KEYS = ("scale", "offset", "unit")
_AUTO_METHODS = {"input": "hold", "reference": "hold", "output": "linear"}
_TIME_UNITS = {"": 1.0, "s": 1.0, "sec": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6, "ns": 1e-9}
#: ``IOData.meta`` key of a record read without a command: its input is the set point (value: the
#: reference column's name), and its model is the inner closed loop r -> y.
INNER_LOOP_KEY = "ehatools input role"


# ---------------------------------------------------------------------------------- loading

#: The workbook's shipped record: its regression values (and the paper's comparisons) are for this file
#: (:func:`ehatools.notebook.is_shipped`).
SHIPPED_RECORD = Path(__file__).resolve().parent.parent / "data" / "eha_multisine.csv"


def load_record(path, columns=None, Ts=None, position_unit=None, *, read=None, scale=None,
                time_tolerance=DEFAULT_TOLERANCE, resample=None, **csv_kw):
    """Read a rig record, in any supported format, with the workbook's column mapping.

    The format is chosen by the file's content (:func:`ehatools.filetype.sniff`): CSV/TXT through
    :func:`ehatools.read_csv`; MAT v4/v5/v7.3, HDF5, TDMS and MDF4 through
    :func:`ehatools.formats.open_record`.  The file is only read, never written.

    Parameters
    ----------
    path : str or path-like
        The record file (``RECORD``).
    columns : dict, optional
        ``{"time": ..., "input": ..., "output": ..., "reference": ...}`` (``COLUMNS``).  A text file:
        column names (files with a header) or 0-based indices (headerless files).  A binary file:
        channel paths as the file names them (``"rec.pos"``, ``"group/channel"``, a list of parts
        where a name holds the separator; see :mod:`ehatools.formats`).  Missing keys: ``"time"``,
        ``"u"``, ``"y"``; a binary file's channels with their own time (TDMS waveform, MDF4, a
        Structure with time, dSPACE ``X``) need no ``"time"``.  ``"time": None``: no time channel
        (then give ``Ts``).  The ``reference`` (closed-loop records) is kept in ``extra``.
        A ``reference`` without ``input`` (or with ``"input": None``) is a record without a command
        channel: the reference is read as the input, so the model is the inner closed loop r -> y
        (:func:`is_inner_loop`), in position per position.
    Ts : float, optional
        Sampling time [s] of a record without a time axis, the expected Ts of one with, or the
        raster to ``resample`` onto (``TS``).
    position_unit : str, optional
        Unit of the output (and the reference) where the file gives none (``POSITION_UNIT``).  A file
        (or a ``scale`` entry) that gives another unit is refused.
    read : dict, optional
        A text record's options (``READ``), keys :data:`READ_KEYS`: ``skip`` (preamble lines),
        ``header`` (0-based line of the header row, or None), ``comment`` (prefix), ``sep``,
        ``decimal``, ``encoding``, ``usecols`` (columns to read) and ``ts_pattern`` (a regular
        expression whose first group is the sampling interval [s] in a preamble line).  See
        :func:`ehatools.read_csv`.
    scale : dict, optional
        Per-channel scalings (``SCALE``): ``{"output": {"scale": 30.0, "offset": 0.0, "unit": "mm"}, ...}``
        for the roles ``input``, ``output``, ``reference`` or an extra signal's name (a text record's
        other columns, e.g. ``"Force"``); ``value = scale * raw + offset``
        [unit per raw unit, unit], and the signal's unit becomes ``unit`` (kept if not given).
    time_tolerance : float
        Largest accepted deviation of a time stamp from the grid ``t0 + k*Ts``, a fraction of Ts
        [-] (default 0.01: 1 %); see :func:`ehatools.timeaxis.check_grid`.
    resample : None, "auto" or dict
        Channels at different rates: None refuses them (each rate named); ``"auto"`` resamples
        onto the raster ``Ts`` holding the last value of the input and the reference (commands)
        and interpolating the output linearly (low-pass filtered first where the raster is
        coarser); a dict ``{"input": "hold", "output": "linear", ...}`` chooses per role.
    **csv_kw
        Further :func:`~ehatools.iodata.read_csv` arguments of a text record (``rtol``, ``names``).

    Returns
    -------
    IOData
        ``meta`` says where the time came from (``"time source"``), the largest stamp deviation
        (``"time max deviation [s]"``), any resampling (``"resampled"``) and scaling
        (``"scaled"``), and the file's format (``"format"``).

    Raises
    ------
    ValueError
        An unknown key in ``columns``, ``read`` or ``scale`` (the known keys are listed); a missing
        or ambiguous channel (the candidates are listed); a ``reference`` that is not in the file;
        ``"input": None`` without a ``reference``;
        a ``position_unit`` that contradicts the file; an empty channel; channels of different
        lengths on one time axis; channels at different rates without ``resample``; a time axis
        with a gap, a repeat, a reorder or stamps off the grid (the sample is named); a MATLAB
        object only MATLAB can decode (what to export is said); any read_csv error.
    ImportError
        The reader of the file's format is not installed (the pip package is named).
    """
    if columns is not None and not hasattr(columns, "items"):
        raise ValueError(f"columns must be a dict {{key: column name or index}} with keys {sorted(_COLUMN_KEYS)}, "
                         f"got {type(columns).__name__} {columns!r}")
    columns = dict(columns or {})
    unknown = sorted(set(columns) - set(_COLUMN_KEYS))
    if unknown:
        raise ValueError(f"COLUMNS: unknown key(s) {unknown}; known keys are {list(_COLUMN_KEYS)}")
    inner = "reference" in columns and columns.get("input") is None
    if "input" in columns and columns["input"] is None and not inner:
        raise ValueError(f"{path}: COLUMNS['input'] = None (no command recorded) needs COLUMNS['reference'], the set "
                         f"point: the record is then modelled as the inner closed loop r -> y")
    read = _options(read, READ_KEYS, "READ")
    scale = _scalings(scale)
    if resample is not None and resample != "auto" and not hasattr(resample, "items"):
        raise ValueError(f"resample must be None, 'auto' or a dict {{role: method}} with methods "
                         f"{RESAMPLE_METHODS}, got {resample!r}")
    fmt = sniff(path)
    if inner:                  # no command: the set point is read as the model's input
        cols = {k: v for k, v in columns.items() if k != "reference"}
        cols["input"] = columns["reference"]
    else:
        cols = columns
    if fmt == "text":
        if resample is not None:
            raise ValueError(f"{path}: resample applies to binary records whose channels have their own rates; "
                             f"a text record has one time column")
        tolerance = None if "rtol" in csv_kw else time_tolerance     # an explicit rtol: read_csv's step check
        kw = {k: cols[k] for k in ("time", "input", "output") if k in cols}
        data = read_csv(path, Ts=Ts, **kw, **read, time_tolerance=tolerance, **csv_kw)
        if inner and "input" not in columns and _extra_key(data, "u") is not None:
            inner = False      # the file has read_csv's default command column "u": a record with a command
            kw = {k: columns[k] for k in ("time", "input", "output") if k in columns}
            data = read_csv(path, Ts=Ts, **kw, **read, time_tolerance=tolerance, **csv_kw)
        data.meta.setdefault("format", describe(fmt))
    else:
        if read or csv_kw:
            raise ValueError(f"{path}: READ options {sorted(set(read) | set(csv_kw))} apply to text records, but this "
                             f"is {describe(fmt)}; leave READ out (channels are named in COLUMNS)")
        data = _load_binary(path, cols, Ts, time_tolerance, resample)
    if inner:
        data.meta[INNER_LOOP_KEY] = data.input_name
        if position_unit is not None and data.input_unit and data.input_unit != position_unit:
            raise ValueError(f"{path}: POSITION_UNIT = {position_unit!r} but the file's reference column is in "
                             f"{data.input_unit!r}")
    elif "reference" in columns and _extra_key(data, columns["reference"]) is None:
        raise ValueError(f"{path}: COLUMNS['reference'] = {columns['reference']!r} is not a column of the file; "
                         f"the columns besides time, input and output are {list(data.extra)}")
    if inner and "reference" in scale:     # the set point is the input of a record without a command
        if "input" in scale:
            raise ValueError(f"{path}: SCALE gives both 'input' and 'reference', but the record has no command "
                             f"channel: its input is the reference {columns['reference']!r}; scale it as 'reference'")
        scale = {("input" if k == "reference" else k): v for k, v in scale.items()}
    if scale:
        data = _scaled(data, scale, columns, path)
    if position_unit is not None:
        if data.output_unit and data.output_unit != position_unit:
            raise ValueError(f"{path}: POSITION_UNIT = {position_unit!r} but the file's output column is in "
                             f"{data.output_unit!r}" + (" (from SCALE)" if "output" in scale else ""))
        data.output_unit = data.output_unit or str(position_unit)
        if "reference" in columns and not inner:
            name = _extra_key(data, columns["reference"])
            if name is not None and not data.extra_units.get(name):
                data.extra_units[name] = str(position_unit)
    if inner:
        data.input_unit = data.input_unit or data.output_unit
    return data


def _options(value, keys, name):
    if value is None:
        return {}
    if not hasattr(value, "items"):
        raise ValueError(f"{name} must be a dict with keys {list(keys)}, got {type(value).__name__} {value!r}")
    unknown = sorted(set(value) - set(keys))
    if unknown:
        raise ValueError(f"{name}: unknown key(s) {unknown}; known keys are {list(keys)}")
    return dict(value)


def _scalings(scale):
    """``SCALE`` checked: {role: {"scale": float, "offset": float, "unit": str or None}}."""
    if scale is None:
        return {}
    if not hasattr(scale, "items"):
        raise ValueError(f"SCALE must be a dict {{role or extra signal: {{'scale': ..., 'offset': ..., "
                         f"'unit': ...}}}}, got {type(scale).__name__} {scale!r}")
    out = {}
    for role, entry in scale.items():
        entry = _options(entry, SCALE_KEYS, f"SCALE['{role}']")
        k = entry.get("scale", 1.0)
        b = entry.get("offset", 0.0)
        if not (is_finite_real(k) and k != 0):
            raise ValueError(f"SCALE['{role}']['scale'] must be a finite number != 0 [unit per raw unit], got {k!r}")
        if not is_finite_real(b):
            raise ValueError(f"SCALE['{role}']['offset'] must be a finite number [unit], got {b!r}")
        unit = entry.get("unit")
        if unit is not None and not isinstance(unit, str):
            raise ValueError(f"SCALE['{role}']['unit'] must be a string such as 'mm', got {unit!r}")
        out[role] = {"scale": float(k), "offset": float(b), "unit": unit}
    return out


def _scaled(data, scale, columns, path):
    """``data`` with ``scale * raw + offset`` applied to the roles of ``scale``, units recorded."""
    def apply(role, x, unit):
        s = scale[role]
        new_unit = unit if s["unit"] is None else s["unit"]
        notes[role] = f"{s['scale']:g} * raw [{unit or '-'}] + {s['offset']:g} -> [{new_unit or '-'}]"
        return s["scale"] * x + s["offset"], new_unit

    notes = {}
    u, in_unit = (apply("input", data.u, data.input_unit) if "input" in scale else (data.u, data.input_unit))
    y, out_unit = (apply("output", data.y, data.output_unit) if "output" in scale else (data.y, data.output_unit))
    extra, extra_units = dict(data.extra), dict(data.extra_units)
    for role in scale:
        if role in ("input", "output"):
            continue
        name = _extra_key(data, columns.get("reference", "r") if role == "reference" else role)
        if name is None:
            raise ValueError(f"{path}: SCALE[{role!r}]: the record has no such signal; SCALE's keys are 'input', "
                             f"'output', 'reference' (COLUMNS['reference']) or one of the extra signals "
                             f"{list(data.extra)}")
        extra[name], extra_units[name] = apply(role, data.extra[name], data.extra_units.get(name, ""))
    meta = dict(data.meta, scaled=notes)
    return IOData(u, y, data.Ts, t0=data.t0, input_name=data.input_name, output_name=data.output_name,
                  input_unit=in_unit, output_unit=out_unit, time_unit=data.time_unit, meta=meta, extra=extra,
                  extra_units=extra_units)


def _load_binary(path, columns, Ts, tolerance, resample):
    """An IOData from the channels of a binary record that ``columns`` names."""
    rec = open_record(path)
    specs = {"input": columns.get("input", "u"), "output": columns.get("output", "y")}
    if columns.get("reference") is not None:
        specs["reference"] = columns["reference"]
    chans = {role: rec.channel(spec, f"COLUMNS['{role}']") for role, spec in specs.items()}
    for role, ch in chans.items():
        if ch.n_samples == 0:
            raise DataError(f"{path}: COLUMNS['{role}'] = channel '{ch.name}' is empty (0 samples)", column=ch.name)
    meta = dict(rec.meta)
    tspec = columns.get("time", "time")
    tch = None
    if "time" in columns and tspec is not None:
        tch = rec.channel(tspec, "COLUMNS['time']")
    elif "time" not in columns and not any(ch.time is not None or ch.Ts is not None for ch in chans.values()):
        names = {c.parts[-1].lower() for c in rec.channels}
        if "time" in names:
            tch = rec.channel("time", "the time channel")
    own = any(ch.time is not None or ch.Ts is not None for ch in chans.values())
    if tch is not None or (Ts is not None and (tspec is None or not own)):
        if tch is None:
            grid = TimeGrid(0.0, float(Ts), 0)
            meta["time source"], n = "Ts given", None
        else:
            factor = _TIME_UNITS.get(tch.unit.strip())
            if factor is None:
                raise DataError(f"{path}: time channel '{tch.name}' is in '{tch.unit}'; known time units are "
                                f"{sorted(k for k in _TIME_UNITS if k)}", column=tch.name)
            t = tch.values * factor if factor != 1.0 else tch.values
            grid = check_grid(t, Ts, tolerance, where=f"{path}: time channel '{tch.name}'")
            meta["time source"], n = f"channel '{tch.name}'", tch.n_samples
        lengths = {role: ch.n_samples for role, ch in chans.items()}
        if n is None:
            n = lengths["input"]
        if any(v != n for v in lengths.values()):
            what = ", ".join(f"{role} '{chans[role].name}' {v}" for role, v in lengths.items())
            head = f"time '{tch.name}' has {n} samples, " if tch is not None else ""
            raise DataError(f"{path}: channels of different lengths on one time axis: {head}{what} samples; "
                            f"name channels of one group/raster (eha.list_channels shows their lengths)")
        grid = TimeGrid(grid.t0, grid.Ts, n, grid.max_deviation, grid.worst_sample, tolerance)
        values = {role: ch.values for role, ch in chans.items()}
    else:
        grid, values = _own_time(path, chans, Ts, tolerance, resample, meta)
    meta["time max deviation [s]"] = grid.max_deviation
    ref = chans.get("reference")
    # the reference is kept under the name COLUMNS gives it, so that reference_name finds it by that name
    ref_key = None if ref is None else (specs["reference"] if isinstance(specs["reference"], str) else ref.parts[-1])
    try:
        return IOData(values["input"], values["output"], grid.Ts, t0=grid.t0, input_name=chans["input"].parts[-1],
                      output_name=chans["output"].parts[-1], input_unit=chans["input"].unit,
                      output_unit=chans["output"].unit, meta=meta,
                      extra=None if ref is None else {ref_key: values["reference"]},
                      extra_units=None if ref is None else {ref_key: ref.unit})
    except DataError as exc:
        raise DataError(f"{path}: {exc}", row=exc.row, column=exc.column) from None


def _stamps(ch):
    """A channel's own stamps [s] (a TDMS waveform's grid written out)."""
    return ch.time if ch.time is not None else ch.t0 + ch.Ts * np.arange(ch.n_samples)


def _own_time(path, chans, Ts, tolerance, resample, meta):
    """The grid and values of channels that carry their own time (one axis, or resampled onto Ts)."""
    missing = [f"{role} '{ch.name}'" for role, ch in chans.items() if ch.time is None and ch.Ts is None]
    if missing:
        raise DataError(f"{path}: no time axis for {', '.join(missing)}: name a time channel in COLUMNS['time'] "
                        f"or give TS [s] (eha.list_channels shows which channels carry their own time)")
    grids = {}
    for role, ch in chans.items():
        if ch.time is not None:
            grids[role] = check_grid(ch.time, None, tolerance, where=f"{path}: {ch.time_source} of '{ch.name}'")
        else:
            grids[role] = TimeGrid(float(ch.t0), float(ch.Ts), ch.n_samples, 0.0, 0, tolerance)
    first = grids["input"]
    same = all(g.N == first.N and abs(g.t0 - first.t0) <= tolerance * first.Ts
               and abs(g.Ts - first.Ts) * (first.N - 1) <= tolerance * first.Ts for g in grids.values())
    if same and resample is None:
        if Ts is not None and abs(float(Ts) - first.Ts) * (first.N - 1) > tolerance * first.Ts:
            raise DataError(f"{path}: TS = {Ts:g} s given, but the channels' own time steps {first.Ts:.9g} s")
        meta["time source"] = chans["input"].time_source
        dev = max(g.max_deviation for g in grids.values())
        return (TimeGrid(first.t0, first.Ts, first.N, dev, 0, tolerance),
                {role: ch.values for role, ch in chans.items()})
    rates = "; ".join(f"{role} '{ch.name}': {g.N} samples, Ts = {g.Ts:.6g} s ({1 / g.Ts:.6g} Hz), t0 = {g.t0:.6g} s"
                      for (role, ch), g in zip(chans.items(), grids.values()))
    if resample is None:
        raise DataError(f"{path}: the channels are on different time axes ({rates}); give TS (the raster [s]) "
                        f"and resample='auto' (hold the commands, interpolate the measurements) or a dict "
                        f"{{role: 'hold' or 'linear'}} to resample them")
    if Ts is None:
        raise DataError(f"{path}: resample needs the raster: give TS [s] ({rates})")
    methods = dict(_AUTO_METHODS)
    if resample != "auto":
        bad = sorted(set(resample) - set(_AUTO_METHODS))
        if bad:
            raise DataError(f"resample: unknown role(s) {bad}; roles are {list(_AUTO_METHODS)}")
        methods.update(resample)
    grid, values = resample_channels({role: (_stamps(ch), ch.values) for role, ch in chans.items()}, Ts,
                                     {role: methods[role] for role in chans}, where=str(path))
    meta["time source"] = f"raster Ts = {grid.Ts:g} s from t0 = {grid.t0:.6g} s (resampled)"
    meta["resampled"] = {role: f"{methods[role]} from Ts = {grids[role].Ts:.6g} s"
                         + (" (low-pass FIR before decimation)" if methods[role] == "linear"
                            and grids[role].Ts < grid.Ts * (1 - 1e-9) else "")
                         for role in chans}
    return grid, values


def is_inner_loop(data) -> bool:
    """Whether a record has no command channel: its input is the set point (:func:`load_record`).

    Parameters
    ----------
    data : IOData
        The record.

    Returns
    -------
    bool
        True for a record read with ``COLUMNS["reference"]`` and no ``"input"``: its model is the
        inner closed loop r -> y (the loop closed inside the rig's controller), and a design is an
        outer loop around it, its command the set point [position unit].
    """
    return INNER_LOOP_KEY in getattr(data, "meta", {})


def inner_loop_note(data, show=False) -> str:
    """The one line a notebook prints for a record without a command channel ("" for any other record).

    Parameters
    ----------
    data : IOData
        The record.
    show : bool
        Also print it, as ``NOTE: <line>`` (nothing is printed for a record with a command).

    Returns
    -------
    str
        E.g. ``"no command recorded: the model is the inner closed loop r -> y (input 'r' [mm]); the
        design is an outer loop around it, gains in mm/mm, the set point as its command"``.
    """
    if not is_inner_loop(data):
        return ""
    x = data.output_unit or "position unit"
    note = (f"no command recorded: the model is the inner closed loop r -> y (input {data.input_name!r} [{x}]); "
            f"the design is an outer loop around it, gains in {x}/{x}, the set point as its command")
    if show:
        print(f"NOTE: {note}")
    return note


def unit_labels(data):
    """The position and command units of a record, as the notebooks' labels write them.

    Parameters
    ----------
    data : IOData
        The record (``output_unit``, ``input_unit``; either may be empty for a headerless file).

    Returns
    -------
    position : str
        ``data.output_unit``, or ``"position unit"`` where the record has none.
    command : str
        ``data.input_unit``, or ``"command unit"`` where the record has none.

    Examples
    --------
    >>> from ehatools import IOData
    >>> unit_labels(IOData([0.0, 1.0, 0.0], [0.0, 0.1, 0.2], 0.02, output_unit="mm"))
    ('mm', 'command unit')
    """
    return data.output_unit or "position unit", data.input_unit or "command unit"


def reference_name(data, reference=None):
    """The ``data.extra`` key of a closed-loop record's reference.

    Parameters
    ----------
    data : IOData
        The record.
    reference : str, int or None
        Name of the reference column (case-insensitive), or the 0-based index it had in a
        headerless file (read_csv keeps it in ``extra`` as ``"column <index>"``).  None: the
        signal named ``"r"``, else the record's only extra signal (as :func:`load_record` keeps
        a ``COLUMNS["reference"]`` column).

    Returns
    -------
    str
        The key in ``data.extra``.

    Raises
    ------
    ValueError
        If ``data.extra`` holds no such signal, or (``reference=None``) no ``"r"`` and not
        exactly one extra signal (the signals it does hold are listed).

    Examples
    --------
    >>> import numpy as np
    >>> rec = IOData(np.zeros(3), np.zeros(3), 0.02, extra={"column 1": np.ones(3)})
    >>> reference_name(rec), reference_name(rec, 1)
    ('column 1', 'column 1')
    """
    if reference is None:
        name = _extra_key(data, "r")
        if name is not None:
            return name
        if len(data.extra) == 1:
            return next(iter(data.extra))
        raise ValueError(f"no reference column named 'r' in the record and {len(data.extra)} other extra signals "
                         f"{list(data.extra)}; name one (reference=..., or COLUMNS['reference'])")
    name = _extra_key(data, reference)
    if name is None:
        raise ValueError(f"reference column {reference!r} not found in the record; its extra signals are "
                         f"{list(data.extra)} (set COLUMNS['reference'] to one of them)")
    return name


def reference_signal(data, reference=None):
    """The recorded reference of a closed-loop record, from ``data.extra``.

    Parameters
    ----------
    data : IOData
        The record.
    reference : str, int or None
        The reference column, as :func:`reference_name` reads it (None: ``"r"``, else the
        record's only extra signal).

    Returns
    -------
    numpy.ndarray
        The reference [output_unit].

    Raises
    ------
    ValueError
        If ``data.extra`` holds no such signal (the signals it does hold are listed).
    """
    return data.extra[reference_name(data, reference)]


def _extra_key(data, reference):
    """The ``data.extra`` key of a column given by name or by its 0-based index in a headerless
    file (read_csv names such columns ``"column <index>"``), or None."""
    keys = {k.lower(): k for k in data.extra}
    if isinstance(reference, (list, tuple)) and reference:     # a binary record's channel given by its parts
        reference = str(reference[-1])
    if isinstance(reference, numbers.Integral) and not isinstance(reference, bool):
        return keys.get(f"column {int(reference)}")
    if isinstance(reference, str) and reference in data.extra:   # an exact name before a case-only match
        return reference
    return keys.get(str(reference).lower(), keys.get(parse_column_name(reference)[0].lower()))


def sample_range(data, span, name="range"):
    """Samples ``a .. b`` (1-based, inclusive, the workbook's convention) of ``data``.

    Parameters
    ----------
    data : IOData
        The record.
    span : (int, int) or None
        First and last sample, 1-based inclusive; None means the whole record.  The
        paper's ranges 1-1001 and 1001-2000 are ``(1, 1001)`` and ``(1001, 2000)``.
    name : str
        Parameter name used in error messages (e.g. ``"ESTIMATION"``).

    Returns
    -------
    IOData
        ``data[a-1:b]``.

    Raises
    ------
    ValueError
        If ``span`` is not two integers with ``1 <= a < b <= data.N``.
    """
    if span is None:
        return data
    try:
        a, b = span
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be (first, last) sample numbers (1-based), got {span!r}") from None
    if not all(isinstance(v, numbers.Integral) and not isinstance(v, bool) for v in (a, b)):
        raise ValueError(f"{name} must be two integers (1-based sample numbers), got {span!r}")
    if not 1 <= a < b <= data.N:
        raise ValueError(f"{name} = {tuple(span)} must satisfy 1 <= first < last <= N = {data.N} "
                         f"(the record has {data.N} samples)")
    return data[a - 1:b]


# ---------------------------------------------------------------------------------- identify

@dataclass(frozen=True, eq=False)
class Identification:
    """The model of a record and the data it was fitted and is validated on.

    Attributes
    ----------
    model : ARXModel
        The estimated model (``model.u_offset`` [input_unit] set for ``offset="estimate"``).
    estimation, validation : IOData
        The estimation and validation ranges as the model sees them (means removed, each by
        its own, for ``offset="remove"``; raw otherwise).  ``validation`` is None if no
        validation range was given.
    offset : str
        ``"keep"``, ``"remove"`` or ``"estimate"``.
    orders : tuple of int
        ``(na, nb, nk)`` [-, -, samples].
    input_level, output_level : float
        ``u0`` [input_unit] and ``y0`` [output_unit] of the raw signals the model is referred
        to: the estimation means for ``"remove"``; ``(model.u_offset, 0)`` for ``"estimate"``;
        ``(0, 0)`` for ``"keep"``.  :func:`compare_closed_loop` uses them.
    """

    model: ARXModel
    estimation: IOData
    validation: IOData | None
    offset: str
    orders: tuple
    input_level: float
    output_level: float


def identify(data, orders, estimation=None, validation=None, offset="keep", max_fault_share=0.05):
    """Identify an ARX model of a record, as every notebook does it.

    Parameters
    ----------
    data : IOData
        The whole record (input [input_unit], output [output_unit], Ts [s]).
    orders : (int, int, int)
        ``(na, nb, nk)``: poles, zeros + 1, input delay [samples].
    estimation, validation : (int, int), optional
        1-based inclusive sample ranges (see :func:`sample_range`); estimation default the
        whole record, validation default none.
    offset : {"keep", "remove", "estimate"}
        Offset handling: ``"keep"`` (raw signals), ``"remove"`` (means removed, MATLAB
        ``detrend(data, 0)``), ``"estimate"`` (a constant input offset u0 estimated with the
        model, ``arx(..., input_offset=True)``: the steady command an integrating plant needs
        to hold a load).
    max_fault_share : float
        A :class:`ehatools.faults.RecordFaultWarning`, naming the share and the samples, when more
        than this share of the estimation range is saturated or spiky
        (:func:`ehatools.faults.check_record`) [-].

    Returns
    -------
    Identification

    Raises
    ------
    ValueError
        Unknown ``offset``, ``orders`` not three integers, a range outside the record, or any
        error of :func:`ehatools.arxmodel.arx` (orders too large, non-exciting input, ...).
    """
    if offset not in OFFSETS:
        raise ValueError(f"OFFSET must be one of {OFFSETS}, got {offset!r}")
    try:
        na, nb, nk = orders
    except (TypeError, ValueError):
        raise ValueError(f"ORDERS must be three integers (na, nb, nk), got {orders!r}") from None
    est = sample_range(data, estimation, "ESTIMATION")
    val = None if validation is None else sample_range(data, validation, "VALIDATION")
    first, last = (1, data.N) if estimation is None else estimation
    # a set point as the input (no command recorded) rests on its plateaus: only the position's faults count
    fault_warning(data, int(first), int(last), max_fault_share, signals=("y",) if is_inner_loop(data) else ("u", "y"))
    u0 = y0 = 0.0
    if offset == "remove":
        est = est.detrend()
        val = None if val is None else val.detrend()
        u0, y0 = est.u_offset, est.y_offset
    model = arx(est, na, nb, nk, input_offset=(offset == "estimate"))
    if offset == "estimate":
        u0 = model.u_offset
    return Identification(model, est, val, offset, (int(na), int(nb), int(nk)), float(u0), float(y0))
