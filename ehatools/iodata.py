"""Validated single-input single-output identification data.

:class:`IOData` is the one container the identification functions
(:mod:`ehatools.arx`, :mod:`ehatools.validation`) accept.  It plays the role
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

import io
import re
from pathlib import Path

import numpy as np

__all__ = ["IOData", "read_csv", "parse_column_name"]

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
    """Return ``x`` as a 1-D float array or raise ValueError naming ``name``."""
    try:
        a = np.array(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"column '{name}': values are not numeric ({exc})") from None
    if a.ndim != 1:
        raise ValueError(f"column '{name}': expected a 1-D signal, got shape {a.shape}")
    bad = np.flatnonzero(~np.isfinite(a))
    if bad.size:
        i = int(bad[0])
        raise ValueError(f"column '{name}': row {i} is not a finite number ({float(a[i])}); "
                         f"{bad.size} non-finite value(s) in total")
    a.setflags(write=False)
    return a


def _check_ts(Ts):
    try:
        Ts = float(Ts)
    except (TypeError, ValueError):
        raise ValueError(f"Ts must be a number [s], got {Ts!r}") from None
    if not np.isfinite(Ts) or Ts <= 0:
        raise ValueError(f"Ts must be a finite positive sampling time [s], got {Ts!r}")
    return Ts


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
        self.Ts = _check_ts(Ts)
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
    def from_arrays(cls, u, y, Ts, **kw):
        """Build from arrays; same arguments as :class:`IOData`.

        Parameters
        ----------
        u, y : array_like
            Input [input_unit] and output [output_unit] samples.
        Ts : float
            Sampling time [s].
        **kw
            Keyword arguments of :class:`IOData`.

        Returns
        -------
        IOData
        """
        return cls(u, y, Ts, **kw)

    @classmethod
    def from_frame(cls, df, input="u", output="y", time="time", Ts=None, rtol=1e-6, meta=None):
        """Build from a pandas DataFrame whose labels may carry ``[unit]``.

        Parameters
        ----------
        df : pandas.DataFrame
            One column per signal.  Labels are matched by the name before the
            bracket, case-insensitively (``"U [V]"`` matches ``input="u"``).
        input, output : str
            Names of the input and output columns.
        time : str or None
            Name of the time column [s].  If the frame has no such column (or
            ``time`` is None), ``Ts`` must be given.
        Ts : float, optional
            Sampling time [s].  With a time column it is only checked against
            the mean step (relative tolerance ``rtol``).
        rtol : float
            Uniform-sampling tolerance: every time step must lie within
            ``rtol * Ts`` of the median step.
        meta : dict, optional
            Metadata to attach.

        Returns
        -------
        IOData
            Other numeric columns end up in ``extra``.

        Raises
        ------
        ValueError
            Missing column (the columns found are listed), non-numeric cell
            (row and column named), non-uniform or non-increasing time (the
            first offending row and its step are named), missing ``Ts``.
        """
        import pandas as pd

        cols = {}
        for label in df.columns:
            name, unit = parse_column_name(label)
            key = name.lower()
            if key in cols:
                raise ValueError(f"column name '{name}' appears twice (labels {cols[key][0]!r} and {label!r})")
            cols[key] = (label, name, unit)
        found = [str(c) for c in df.columns]

        def column(name):
            key = str(name).lower()
            if key not in cols:
                raise ValueError(f"column '{name}' not found; columns found: {found}")
            label, nm, unit = cols[key]
            values = pd.to_numeric(df[label], errors="coerce").to_numpy(dtype=float)
            raw = df[label].to_numpy()
            bad = np.flatnonzero(np.isnan(values) & pd.notna(raw))
            if bad.size:
                i = int(bad[0])
                raise ValueError(f"column '{nm}': row {i} is not numeric ({raw[i]!r})")
            return nm, unit, values

        in_name, in_unit, u = column(input)
        out_name, out_unit, y = column(output)
        used = {str(input).lower(), str(output).lower()}
        time_unit, t0 = "s", 0.0
        if time is not None and str(time).lower() in cols:
            used.add(str(time).lower())
            t_name, t_unit, t = column(time)
            time_unit = t_unit or "s"
            Ts = _uniform_step(t, t_name, Ts, rtol)
            t0 = float(t[0])
        elif Ts is None:
            raise ValueError(f"no time column '{time}' among {found}: give Ts [s] explicitly")
        extra, extra_units = {}, {}
        for key, (label, nm, unit) in cols.items():
            if key not in used:
                _, _, extra[nm] = column(nm)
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


def _uniform_step(t, name, Ts, rtol):
    """Check that ``t`` [s] is uniformly sampled and return the mean step [s]."""
    if t.size < 2:
        raise ValueError(f"time column '{name}' needs at least 2 samples, got {t.size}")
    dt = np.diff(t)
    med = float(np.median(dt))
    if not med > 0:
        raise ValueError(f"time column '{name}' is not increasing (median step {med:.6g})")
    off = np.flatnonzero(np.abs(dt - med) > rtol * med)
    if off.size:
        i = int(off[0]) + 1
        raise ValueError(f"time column '{name}' is not uniformly sampled: row {i} has step "
                         f"dt = {dt[i - 1]:.6g} (t = {t[i - 1]:.6g} -> {t[i]:.6g}), median step {med:.6g}, "
                         f"tolerance rtol*Ts = {rtol * med:.3g}")
    mean = float((t[-1] - t[0]) / (t.size - 1))
    if Ts is not None:
        Ts = _check_ts(Ts)
        if abs(Ts - mean) > rtol * mean:
            raise ValueError(f"Ts = {Ts:g} given but the time column '{name}' has step {mean:.6g}")
    return mean


def read_csv(path, input="u", output="y", time="time", Ts=None, rtol=1e-6, **kw):
    """Read an identification record from a CSV file (the file is never modified).

    Parameters
    ----------
    path : str or path-like
        CSV file: optional leading ``#`` comment lines (``# key: value`` pairs
        are kept in ``meta``), then a header row such as
        ``time [s],u [V],y [cm],r [cm]``, then numeric rows.
    input, output, time : str
        Column names (matched case-insensitively before any ``[unit]``).
    Ts : float, optional
        Sampling time [s]; required only if there is no time column.
    rtol : float
        Uniform-sampling tolerance (see :meth:`IOData.from_frame`).
    **kw
        Passed to :func:`pandas.read_csv` (e.g. ``sep``).

    Returns
    -------
    IOData

    Raises
    ------
    ValueError
        Empty file, no header, unparsable CSV, or any error of
        :meth:`IOData.from_frame` (rows are counted from 0 after the header;
        the message also gives the line number in the file).
    """
    import pandas as pd

    text = Path(path).read_text(encoding="utf-8")
    lines = text.splitlines(keepends=True)
    meta, n_comment = {}, 0
    for line in lines:
        s = line.strip()
        if s.startswith("#"):
            n_comment += 1
            body = s[1:].strip()
            if ":" in body:
                k, v = body.split(":", 1)
                meta[k.strip()] = v.strip()
        elif not s:
            n_comment += 1
        else:
            break
    body = "".join(lines[n_comment:])
    if not body.strip():
        raise ValueError(f"{path}: no header row and no data (empty file)")
    try:
        df = pd.read_csv(io.StringIO(body), dtype=str, keep_default_na=False, **kw)
    except (pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise ValueError(f"{path}: malformed CSV ({exc})") from None
    df = df.apply(lambda c: c.str.strip().replace("", np.nan))
    try:
        return IOData.from_frame(df, input=input, output=output, time=time, Ts=Ts,
                                 rtol=rtol, meta=meta)
    except ValueError as exc:
        msg = str(exc)
        m = re.search(r"row (\d+)", msg)
        if m:
            msg += f" (file line {int(m.group(1)) + n_comment + 2})"
        raise ValueError(f"{path}: {msg}") from None
