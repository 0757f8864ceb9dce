"""Validated single-input single-output identification data.

:class:`IOData` is the container the identification functions
(:mod:`ehatools.arxmodel`, :mod:`ehatools.validation`) accept.  It plays the role
of MATLAB's ``iddata``: a uniformly sampled input ``u`` and output ``y`` with a
sampling time ``Ts``, names and units.  Every check happens when the object is
built, so bad data fails early with a ValueError that names the column and
row, never later as a NaN in a loss function.

:func:`read_csv` reads the workbook's CSV format::

    # experiment: multisine
    # seed: 3
    time [s],u [V],y [cm],r [cm]
    0.00,0.12,0.000,0.0
    0.05,0.31,0.001,0.0
    ...

Leading ``# key: value`` lines become ``meta``; units in brackets are kept;
columns other than time, input and output are kept in ``extra``.
"""

import re

import numpy as np

from ._checks import DataError, check_finite, positive_ts, real_array
from .filetype import describe, sniff
from .timeaxis import check_grid

__all__ = ["IOData", "read_csv", "read_table", "parse_column_name"]

_UNIT_RE = re.compile(r"^\s*(?P<name>[^\[\]]*?)\s*(?:\[(?P<unit>[^\]]*)\])?\s*$")


def parse_column_name(label):
    """Split a column label like ``"u [V]"`` into name and unit.

    Parameters
    ----------
    label : str
        Column header text.

    Returns
    -------
    name : str
        Text before the bracket, stripped (case preserved).
    unit : str
        Text inside the brackets, or ``""`` when there are none.
    """
    m = _UNIT_RE.match(str(label))
    if m is None:
        return str(label).strip(), ""
    return m.group("name"), (m.group("unit") or "").strip()


def _as_signal(x, name):
    """Return ``x`` as a read-only 1-D float array or raise ValueError naming ``name``."""
    a = np.array(real_array(x, f"column '{name}'"), dtype=float)
    if a.ndim != 1:
        raise DataError(f"column '{name}': expected a 1-D signal, got shape {a.shape}", column=name)
    check_finite(a, f"column '{name}'", "row {}", column=name)
    a.setflags(write=False)
    return a


class IOData:
    """Uniformly sampled SISO input/output record (like MATLAB ``iddata``).

    Parameters
    ----------
    u : array_like
        Input samples [input_unit], 1-D.
    y : array_like
        Output samples [output_unit], 1-D, same length as ``u``.
    Ts : float
        Sampling time [s] (more precisely [time_unit]); finite and > 0.
    t0 : float, optional
        Time of the first sample [time_unit].
    input_name, output_name : str, optional
        Signal names used in messages and plot labels.
    input_unit, output_unit : str, optional
        Units of ``u`` and ``y`` (e.g. ``"V"``, ``"cm"``).
    time_unit : str, optional
        Unit of ``Ts`` and ``t`` (default ``"s"``).
    meta : dict, optional
        Free-form metadata (e.g. the ``# key: value`` lines of a CSV file).
    extra : dict of str -> array_like, optional
        Further signals sampled with ``u`` and ``y`` (e.g. a reference ``r``),
        sliced along with them.  Same length and finiteness rules as ``u``.
    extra_units : dict of str -> str, optional
        Units of the ``extra`` signals.

    Attributes
    ----------
    u, y : numpy.ndarray
        Read-only float arrays [input_unit], [output_unit].
    Ts, t0 : float
        Sampling time and start time [time_unit].
    u_offset, y_offset : float
        Means removed by :meth:`detrend` so far [input_unit], [output_unit]
        (0.0 for raw data).  ``u + u_offset`` is the raw input.
    extra, extra_units, meta : dict
        See Parameters.

    Raises
    ------
    ValueError
        If a signal contains a non-finite value (the first bad row is named),
        the lengths differ, there are fewer than 2 samples, or ``Ts`` is not
        finite and positive.
    """

    def __init__(self, u, y, Ts, *, t0=0.0, input_name="u", output_name="y",
                 input_unit="", output_unit="", time_unit="s", meta=None,
                 extra=None, extra_units=None):
        self.input_name = str(input_name)
        self.output_name = str(output_name)
        self.u = _as_signal(u, self.input_name)
        self.y = _as_signal(y, self.output_name)
        if self.u.size != self.y.size:
            raise ValueError(f"input '{self.input_name}' has {self.u.size} samples but output "
                             f"'{self.output_name}' has {self.y.size}; lengths must be equal")
        if self.u.size < 2:
            raise ValueError(f"at least 2 samples are needed, got {self.u.size}")
        self.Ts = positive_ts(Ts)
        t0 = float(t0)
        if not np.isfinite(t0):
            raise ValueError(f"t0 must be finite [{time_unit}], got {t0!r}")
        self.t0 = t0
        self.input_unit = str(input_unit)
        self.output_unit = str(output_unit)
        self.time_unit = str(time_unit)
        self.meta = dict(meta or {})
        self.extra = {}
        for k, v in (extra or {}).items():
            a = _as_signal(v, k)
            if a.size != self.u.size:
                raise ValueError(f"extra column '{k}' has {a.size} samples, expected {self.u.size}")
            self.extra[str(k)] = a
        self.extra_units = {str(k): str(v) for k, v in (extra_units or {}).items()}
        self.u_offset = 0.0
        self.y_offset = 0.0

    # ------------------------------------------------------------ constructors
    @classmethod
    def from_frame(cls, df, input="u", output="y", time="time", Ts=None, rtol=1e-6, meta=None, time_tolerance=None):
        """Build from a pandas DataFrame whose labels may carry ``[unit]``.

        Parameters
        ----------
        df : pandas.DataFrame
            One column per signal.  Labels are matched by the name before the
            bracket, case-insensitively (``"U [V]"`` matches ``input="u"``).
        input, output : str or int
            Names of the input and output columns, or their 0-based positions
            in ``df`` (an int; a column found by position is named ``u`` / ``y``
            if its label is a number, as in a headerless file).
        time : str, int or None
            Name or position of the time column [s].  If the frame has no such
            column name (or ``time`` is None), ``Ts`` must be given.
        Ts : float, optional
            Sampling time [s].  With a time column it is only checked against
            the mean step (relative tolerance ``rtol``).
        rtol : float
            Uniform-sampling tolerance [-]: every time step must lie within
            ``rtol * Ts`` of the median step, plus the rounding of the time
            values themselves (a few ulp of ``max |t|``, so Unix timestamps at
            1 ms pass).
        meta : dict, optional
            Metadata to attach.
        time_tolerance : float, optional
            Instead of ``rtol``: accept a time column whose every stamp lies within this fraction
            of Ts of the grid ``t0 + k*Ts`` (:func:`ehatools.timeaxis.check_grid`; 0.01 is 1 % of
            Ts) [-].  ``meta`` then records the time's source (``"time source"``) and the largest
            deviation (``"time max deviation [s]"``).

        Returns
        -------
        IOData
            Other numeric columns end up in ``extra``.

        Raises
        ------
        ValueError
            Missing column (the columns found are listed), a column position out
            of range (the position and the column count are named), non-numeric
            cell (row and column named), non-uniform or non-increasing time (the
            first offending row and its step are named), missing ``Ts``.  The
            error is a :class:`ehatools._checks.DataError` carrying ``row``.
        """
        cols = {}
        labels = list(df.columns)
        for label in labels:
            name, unit = parse_column_name(label)
            key = name.lower()
            if key in cols:
                raise DataError(f"column name '{name}' appears twice (labels {cols[key][0]!r} and {label!r})")
            cols[key] = (label, name, unit)
        found = [str(c) for c in labels]

        def key_of(spec, role, default_name):
            """Key into ``cols`` of a column given by name or 0-based position."""
            if isinstance(spec, (int, np.integer)) and not isinstance(spec, bool):
                if not 0 <= spec < len(labels):
                    raise DataError(f"{role}={spec}: column index out of range; the data have "
                                    f"{len(labels)} columns (indices 0..{len(labels) - 1})")
                key = parse_column_name(labels[spec])[0].lower()
                label, nm, unit = cols[key]
                if isinstance(label, (int, np.integer)):      # headerless: name it by its role
                    cols[key] = (label, default_name, unit)
                return key
            name, unit = parse_column_name(spec)       # the header's text works too: "pos [mm]" is "pos"
            key = name.lower()
            if key not in cols:
                raise DataError(f"{role}: column '{spec}' not found; columns found: {found} (names are matched "
                                f"without their [unit], case-insensitively)")
            if unit and cols[key][2] and unit != cols[key][2]:
                raise DataError(f"{role}: column '{spec}' is in '{cols[key][2]}' in the file ({cols[key][0]!r}), "
                                f"not '{unit}'")
            return key

        def column(key):
            label, nm, unit = cols[key]
            return nm, unit, _numeric_column(df[label], nm)

        kin = key_of(input, "input", "u")
        kout = key_of(output, "output", "y")
        in_name, in_unit, u = column(kin)
        out_name, out_unit, y = column(kout)
        used = {kin, kout}
        time_unit, t0 = "s", 0.0
        has_time = time is not None and (not isinstance(time, str) or parse_column_name(time)[0].lower() in cols)
        if has_time:
            kt = key_of(time, "time", "time")
            used.add(kt)
            t_name, t_unit, t = column(kt)
            time_unit = t_unit or "s"
            if time_tolerance is None:
                Ts = _uniform_step(t, t_name, Ts, rtol)
                t0 = float(t[0])
            else:
                bad = np.flatnonzero(~np.isfinite(t))
                if bad.size:
                    raise DataError(f"time column '{t_name}': row {int(bad[0])} is not finite ({t[bad[0]]!r})",
                                    row=int(bad[0]), column=t_name)
                grid = check_grid(t, Ts, time_tolerance, where=f"time column '{t_name}'")
                Ts, t0 = grid.Ts, grid.t0
                meta = dict(meta or {}, **{"time source": f"column '{t_name}'",
                                           "time max deviation [s]": grid.max_deviation})
        elif Ts is None:
            raise DataError(f"no time column '{time}' among {found}: give Ts [s] explicitly")
        elif time_tolerance is not None:
            meta = dict(meta or {}, **{"time source": "Ts given", "time max deviation [s]": 0.0})
        extra, extra_units = {}, {}
        for key, (label, nm, unit) in cols.items():
            if key not in used:
                nm = f"column {label}" if isinstance(label, (int, np.integer)) else nm
                _, _, extra[nm] = column(key)
                extra_units[nm] = unit
        return cls(u, y, Ts, t0=t0, input_name=in_name, output_name=out_name,
                   input_unit=in_unit, output_unit=out_unit, time_unit=time_unit,
                   meta=meta, extra=extra, extra_units=extra_units)

    # ------------------------------------------------------------ properties
    @property
    def N(self):
        """int: number of samples."""
        return self.u.size

    @property
    def t(self):
        """numpy.ndarray: sample times ``t0 + k*Ts`` [time_unit]."""
        return self.t0 + self.Ts * np.arange(self.N)

    def __len__(self):
        return self.N

    def __repr__(self):
        return (f"IOData(N={self.N}, Ts={self.Ts:g} {self.time_unit}, "
                f"input='{self.input_name}' [{self.input_unit}], "
                f"output='{self.output_name}' [{self.output_unit}], extra={list(self.extra)})")

    def _copy_with(self, u, y, t0, extra, du=0.0, dy=0.0):
        new = IOData(u, y, self.Ts, t0=t0, input_name=self.input_name,
                     output_name=self.output_name, input_unit=self.input_unit,
                     output_unit=self.output_unit, time_unit=self.time_unit,
                     meta=self.meta, extra=extra, extra_units=self.extra_units)
        new.u_offset = self.u_offset + du
        new.y_offset = self.y_offset + dy
        return new

    def __getitem__(self, key):
        """Slice by sample: ``data[a:b]`` (0-based, end exclusive, step 1).

        The paper's 1-based inclusive ranges 1-1001 and 1001-2000 are
        ``data[:1001]`` and ``data[1000:]``.  ``t0`` is shifted so that
        ``data[a:b].t == data.t[a:b]``.
        """
        if not isinstance(key, slice):
            raise TypeError(f"IOData supports only slices data[a:b], got {type(key).__name__}")
        start, stop, step = key.indices(self.N)
        if step != 1:
            raise ValueError(f"only contiguous slices (step 1) are allowed, got step {key.step}")
        extra = {k: v[start:stop] for k, v in self.extra.items()}
        return self._copy_with(self.u[start:stop], self.y[start:stop],
                               self.t0 + start * self.Ts, extra)

    def detrend(self):
        """Remove the means of ``u`` and ``y`` (MATLAB ``detrend(data, 0)``).

        Returns
        -------
        IOData
            New object; its ``u_offset`` / ``y_offset`` [input_unit], [output_unit]
            grow by the removed means.  ``extra`` signals are left as they are.
        """
        mu, my = float(self.u.mean()), float(self.y.mean())
        return self._copy_with(self.u - mu, self.y - my, self.t0, self.extra, mu, my)


def _numeric_column(col, name, decimal="."):
    """Float values of a DataFrame column; DataError naming the first non-numeric cell."""
    import pandas as pd

    if col.dtype.kind in "fiu":
        return col.to_numpy(dtype=float)
    raw = col.to_numpy()
    text = col.astype(str).str.strip()
    if decimal != ".":
        text = text.str.replace(decimal, ".", regex=False)
    values = pd.to_numeric(text.where(pd.notna(raw) & (text != ""), None), errors="coerce").to_numpy(dtype=float)
    bad = np.flatnonzero(np.isnan(values) & pd.notna(raw) & (text != "").to_numpy())
    if bad.size:
        i = int(bad[0])
        hint = ""
        if decimal == "." and re.fullmatch(r"\s*[-+]?\d*,\d+\s*", str(raw[i])):
            hint = "; a decimal comma? pass decimal=','"
        raise DataError(f"column '{name}': row {i} is not numeric ({raw[i]!r}){hint}", row=i, column=name)
    return values


def _uniform_step(t, name, Ts, rtol):
    """Check that ``t`` [s] is uniformly sampled and return the mean step [s]."""
    if t.size < 2:
        raise DataError(f"time column '{name}' needs at least 2 samples, got {t.size}", column=name)
    dt = np.diff(t)
    med = float(np.median(dt))
    if not med > 0:
        raise DataError(f"time column '{name}' is not increasing (median step {med:.6g})", column=name)
    # float rounding of the time values themselves (e.g. Unix times ~1.7e9 s): a few ulp of max |t|
    rounding = 4 * np.finfo(float).eps * max(abs(float(t[0])), abs(float(t[-1])))
    tol = rtol * med + rounding
    off = np.flatnonzero(np.abs(dt - med) > tol)
    if off.size:
        i = int(off[0]) + 1
        raise DataError(f"time column '{name}' is not uniformly sampled: row {i} has step "
                        f"dt = {dt[i - 1]:.6g} (t = {t[i - 1]:.6g} -> {t[i]:.6g}), median step {med:.6g}, "
                        f"tolerance rtol*Ts = {tol:.3g}", row=i, column=name)
    mean = float((t[-1] - t[0]) / (t.size - 1))
    if Ts is not None:
        Ts = positive_ts(Ts)
        if abs(Ts - mean) > rtol * mean + rounding / (t.size - 1):
            raise DataError(f"Ts = {Ts:g} given but the time column '{name}' has step {mean:.6g}", column=name)
    return mean


def _is_number(text, decimal):
    try:
        float(text.strip().replace(decimal, ".") if decimal != "." else text.strip())
    except ValueError:
        return False
    return True


_READ_KEYS = ("skip", "header", "comment", "sep", "decimal", "encoding", "usecols", "ts_pattern")


def _preamble_ts(pattern, lines, path):
    """The sampling time [s] read from the preamble lines by ``pattern`` (its first group)."""
    try:
        rx = re.compile(pattern)
    except (re.error, TypeError) as exc:
        raise ValueError(f"{path}: ts_pattern {pattern!r} is not a regular expression ({exc})") from None
    for line in lines:
        m = rx.search(line)
        if m:
            text = m.group(1) if m.groups() else m.group(0)
            try:
                return positive_ts(float(text.strip().replace(",", ".")), f"{path}: the sampling interval {text!r} "
                                                                          f"read by ts_pattern")
            except ValueError:
                raise DataError(f"{path}: ts_pattern {pattern!r} matched {line.strip()!r}, but {text!r} is not a "
                                f"sampling interval > 0 [s]") from None
    raise DataError(f"{path}: ts_pattern {pattern!r} matches none of the {len(lines)} preamble/comment lines; "
                    f"they begin {[ln.strip() for ln in lines[:3]]}")


def _read_frame(path, sep=",", decimal=".", header="infer", encoding="utf-8", skip=0, comment="#", usecols=None,
                ts_pattern=None, **kw):
    """(DataFrame, meta, number of lines before the data's first row, header or None, Ts or None)."""
    import pandas as pd

    fmt = sniff(path)
    if fmt != "text":
        raise ValueError(f"{path}: this is {describe(fmt)}, not text: read it with eha.load_record(path, "
                         f"columns=...), which chooses the reader by content (eha.list_channels(path) lists its "
                         f"channels)")
    if isinstance(header, (int, np.integer)) and not isinstance(header, bool):
        if header < 0:
            raise ValueError(f"{path}: header must be the 0-based line number of the header row, got {header}")
        skip, header = int(header), 0
    if not (isinstance(skip, (int, np.integer)) and not isinstance(skip, bool) and skip >= 0):
        raise ValueError(f"{path}: skip must be a number of preamble lines >= 0, got {skip!r}")
    enc = "utf-8-sig" if str(encoding).lower().replace("_", "-") in ("utf-8", "utf8") else encoding
    meta, n_comment, first, preamble = {}, 0, None, []
    try:
        with open(path, encoding=enc, newline="") as fh:
            for n, line in enumerate(fh):
                s = line.strip()
                if n < skip:                        # a DAQ's preamble: "Key: value" lines
                    preamble.append(line)
                    for mark in (":", "\t", "="):
                        if mark in s:
                            k, v = s.split(mark, 1)
                            meta[k.strip()] = v.strip()
                            break
                    continue
                if comment and s.startswith(comment):
                    n_comment += 1
                    preamble.append(line)
                    body = s[len(comment):].strip()
                    if ":" in body:
                        k, v = body.split(":", 1)
                        meta[k.strip()] = v.strip()
                elif not s:
                    n_comment += 1
                else:
                    first = s
                    break
        if first is None:
            raise ValueError(f"{path}: no header row and no data after {skip + n_comment} preamble/comment lines "
                             f"(empty file)")
        if header == "infer" and "names" not in kw:
            fields = re.split(sep, first) if len(sep) > 1 else first.split(sep)
            header = None if all(_is_number(f, decimal) for f in fields) else 0
        elif "names" in kw:
            header = None
        try:
            df = pd.read_csv(path, sep=sep, decimal=decimal, header=header, skiprows=skip + n_comment,
                             encoding=enc, keep_default_na=False, na_values=[""], skipinitialspace=True,
                             **kw)
        except (pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
            hint = ("; a preamble before the header? pass READ = {'skip': <its number of lines>}"
                    if skip == 0 and "Expected 1 fields" in str(exc) else "")
            raise ValueError(f"{path}: malformed CSV ({exc}){hint}") from None
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path}: the file is not valid {encoding} text ({exc.reason} at byte "
                         f"{exc.start}); pass its encoding, e.g. read_csv(..., encoding='latin-1')") from None
    if df.shape[1] == 1:
        for cand, shown in ((";", "';'"), ("\t", "'\\t'")):
            if cand != sep and cand in first:
                raise ValueError(f"{path}: only one column was found with sep={sep!r}, but the lines contain "
                                 f"{shown}: pass sep={shown}")
    if usecols is not None:
        df = df[[_pick_column(df, c, path) for c in usecols]]
    ts = None if ts_pattern is None else _preamble_ts(ts_pattern, preamble, path)
    if ts is not None:
        meta["Ts from preamble [s]"] = ts
    return df, meta, skip + n_comment, header, ts


def _pick_column(df, spec, path):
    labels = list(df.columns)
    if isinstance(spec, (int, np.integer)) and not isinstance(spec, bool):
        if not 0 <= spec < len(labels):
            raise DataError(f"{path}: usecols: column index {spec} out of range (0..{len(labels) - 1})")
        return labels[spec]
    want = parse_column_name(spec)[0].lower()
    for label in labels:
        if parse_column_name(label)[0].lower() == want:
            return label
    raise DataError(f"{path}: usecols: column {spec!r} not found; columns found: {[str(c) for c in labels]}")


def read_table(path, **read):
    """The columns of a text record as a DataFrame, with its preamble's ``key: value`` lines.

    Parameters
    ----------
    path : str or path-like
        A CSV/TXT file (never modified).
    **read
        The text options of :func:`read_csv`: ``skip``, ``header``, ``comment``, ``sep``,
        ``decimal``, ``encoding``, ``usecols``, ``ts_pattern``.

    Returns
    -------
    frame : pandas.DataFrame
        One column per field, labels as in the file (integers for a headerless file).
    meta : dict
        The preamble's and the comments' ``key: value`` pairs (and ``"Ts from preamble [s]"``).

    Raises
    ------
    ValueError
        As :func:`read_csv`: a binary file (the format it looks like is named), malformed text, ...
    """
    df, meta, *_ = _read_frame(path, **read)
    return df, meta


def read_csv(path, input="u", output="y", time="time", Ts=None, rtol=1e-6, *, sep=",", decimal=".",
             header="infer", encoding="utf-8", skip=0, comment="#", usecols=None, ts_pattern=None,
             time_tolerance=None, **kw):
    """Read an identification record from a CSV file (the file is never modified).

    Parameters
    ----------
    path : str or path-like
        CSV file: optional leading ``#`` comment lines (``# key: value`` pairs
        are kept in ``meta``; a UTF-8 byte-order mark before them is fine), then
        a header row such as ``time [s],u [V],y [cm],r [cm]`` (or none), then
        numeric rows.  A binary file is refused with the format it looks like.
    input, output, time : str or int
        Column names (matched case-insensitively before any ``[unit]``), or
        0-based column positions (``time=0, input=3, output=2``) -- the way to
        map a headerless file.  ``time=None``: no time column (give ``Ts``).
    Ts : float, optional
        Sampling time [s]; required only if there is no time column (or no ``ts_pattern``).
    rtol : float
        Uniform-sampling tolerance [-] (see :meth:`IOData.from_frame`).
    sep : str
        Field separator, e.g. ``";"`` or ``"\t"``.  A file that reads as one
        column but contains ``;`` or a tab is refused with the ``sep=`` to pass.
    decimal : str
        Decimal mark, ``"."`` or ``","``.  A cell such as ``0,5`` read with
        ``decimal="."`` is refused with a hint to pass ``decimal=","``.
    header : "infer", None or int
        ``"infer"``: the first line after the comments is a header unless all
        its fields are numbers (then the file is headerless).  ``None``: no
        header.  An int: the 0-based line of the file that holds the header (the lines before
        it are a preamble, as ``skip``).  Headerless columns are named ``column 0``, ``column 1``, ...;
        the ones mapped by position are named ``time``, ``u`` and ``y``.
    encoding : str
        Text encoding of the file (e.g. ``"latin-1"``); default UTF-8.
    skip : int
        Preamble lines before the header (a DAQ export's ``Header Size: 7`` ...) [lines]; their
        ``key: value`` (or ``key<TAB>value``, ``key=value``) pairs are kept in ``meta``.
    comment : str or None
        Prefix of comment lines after the preamble (default ``"#"``; None: none).
    usecols : sequence of str or int, optional
        Read only these columns (names as ``input``, or 0-based positions), e.g. to leave out a
        ragged text column such as ``Events``.
    ts_pattern : str, optional
        A regular expression whose first group is the sampling interval [s] in a preamble or
        comment line, e.g. ``r"Sampling Interval:\\s*([0-9.eE+-]+)"``; it is ``Ts`` when no ``Ts``
        is given.
    time_tolerance : float, optional
        Check the time column against the grid ``t0 + k*Ts`` with this tolerance, a fraction of
        Ts [-], instead of ``rtol`` (see :meth:`IOData.from_frame`).
    **kw
        Passed to :func:`pandas.read_csv` (e.g. ``names``).

    Returns
    -------
    IOData

    Raises
    ------
    ValueError
        Empty file, no header, unparsable CSV, a binary file (the format it looks like is named),
        a file that is not valid text in ``encoding`` (the file is named), a likely wrong
        ``sep``/``decimal``, a ``ts_pattern`` that matches nothing, or any error of
        :meth:`IOData.from_frame` (rows are counted from 0 after the header; the message also gives
        the line number in the file).

    Examples
    --------
    >>> import ehatools as eha
    >>> data = eha.read_csv("data/HangingLoad.csv", time=0, input=3, output=2)
    >>> data.N, round(data.Ts, 4), list(data.extra)
    (16060, 0.02, ['column 1'])
    """
    df, meta, n_before, header, ts = _read_frame(path, sep=sep, decimal=decimal, header=header, encoding=encoding,
                                                 skip=skip, comment=comment, usecols=usecols,
                                                 ts_pattern=ts_pattern, **kw)
    from_preamble = Ts is None and ts is not None
    if from_preamble:
        Ts = ts
    try:
        if decimal != ".":          # cells pandas left as text: parse them with the decimal mark
            for c in df.columns:
                if df[c].dtype.kind not in "fiu":
                    name, _ = parse_column_name(c)
                    df[c] = _numeric_column(df[c], name, decimal)
        data = IOData.from_frame(df, input=input, output=output, time=time, Ts=Ts,
                                 rtol=rtol, meta=meta, time_tolerance=time_tolerance)
        if from_preamble and data.meta.get("time source") == "Ts given":
            data.meta["time source"] = f"Ts from the preamble (ts_pattern {ts_pattern!r})"
        return data
    except DataError as exc:
        msg = str(exc)
        if exc.row is not None:
            msg += f" (file line {exc.row + n_before + (2 if header is not None else 1)})"
        raise DataError(f"{path}: {msg}", row=exc.row, column=exc.column) from None
