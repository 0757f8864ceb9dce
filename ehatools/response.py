"""One response protocol for every simulated or emulated run.

:class:`Response` is the base of the package's time responses: the linear batch loop
(:class:`ehatools.closedloop.BatchResponse`), the PID loop on the emulator
(:class:`ehatools.emulated_loop.EmulatedLoopResponse`) and the raw emulator record
(:class:`ehatools.emulator.EmulatorRun`).  Like python-control's ``TimeResponseData``
they go from a result to a table or a figure in one call: :meth:`Response.to_frame`
and :meth:`Response.plot`.

Orientation (a single convention, used by every response)
---------------------------------------------------------
Time runs along the **last** axis.  A signal (``y``, ``u``, ``e``, and ``r`` when it
differs per set) has shape ``(..., n_sets, n_samples)``: one row per set (a gain set of
a batch, a command column of an emulator run), optional leading axes first (e.g.
scenarios).  A single open-loop run may drop the set axis: shape ``(n_samples,)``.
``t`` has shape ``(n_samples,)``; a reference common to every set has shape
``(n_samples,)``, any other broadcasts against ``y`` from the right (a reference per
scenario is ``(n_scenarios, 1, n_samples)``).  Per-set results (error integrals, step metrics, flags) have shape
``(..., n_sets)``.  Gains are ``(n_sets, 3)``: Kp, Ki, Kd.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .metrics import ErrorIntegrals, StepMetrics
from .criteria import Criteria, inf_where_unstable

__all__ = ["Response", "ClosedLoopResponse"]


@dataclass(frozen=True, kw_only=True)
class Response:
    """Sampled response of one or more sets, time along the last axis (see the module docstring).

    Attributes
    ----------
    t : numpy.ndarray, shape (n_samples,)
        Sample times [s].
    r : numpy.ndarray or None
        Reference [position unit], shape (n_samples,) if common to every set, else broadcastable
        to ``y``'s shape; None for an open-loop run.
    y : numpy.ndarray or None, shape (..., n_sets, n_samples)
        Output (position) [position unit]; None if the signals were not kept.
    u : numpy.ndarray or None, shape (..., n_sets, n_samples)
        Command [command unit].
    e : numpy.ndarray or None, shape (..., n_sets, n_samples)
        Error r - y [position unit]; None for an open-loop run.
    integrals : ErrorIntegrals or None
        ISE [unit² s], IAE [unit s], ITAE [unit s²] per set, shape (..., n_sets).
    step : StepMetrics or None
        Step metrics per set (step references only).
    peak_u : numpy.ndarray or None, shape (..., n_sets)
        Peak command ``max_k |u(k)|`` per set [command unit]; when not given, ``np.abs(u).max(axis=-1)``
        (None if u was not kept either).
    reference_kind : str or None
        ``"step"``, ``"sine"``, ``"load"`` or ``"array"`` (the prefix of the criteria's names in
        :meth:`criteria`); None for an open-loop run.
    position_unit : str
        Unit of the positions (default ``"cm"``).
    command_unit : str
        Unit of the command (default ``"V"``, the valve command; an identified model's
        input unit in :func:`ehatools.simulate_batch`).
    """

    t: np.ndarray
    r: np.ndarray | None
    y: np.ndarray | None
    u: np.ndarray | None
    e: np.ndarray | None
    integrals: ErrorIntegrals | None = None
    step: StepMetrics | None = None
    peak_u: np.ndarray | None = None
    reference_kind: str | None = None
    position_unit: str = "cm"
    command_unit: str = "V"

    #: Names of the axes before time, innermost last (``to_frame`` columns); more leading axes
    #: than names get ``axis0``, ``axis1``, ...
    axes: ClassVar[tuple] = ("set",)

    # ------------------------------------------------------------------ shape
    @property
    def n_samples(self) -> int:
        """Number of samples [-]."""
        return int(np.shape(self.t)[0])

    @property
    def set_shape(self) -> tuple:
        """Shape of the axes before time, ``(..., n_sets)``; () for a run without a set axis."""
        kept = [s for s in (self.y, self.u, self.e, self.r) if s is not None and np.ndim(s) > 1]
        if kept:
            return tuple(np.shape(kept[0])[:-1])
        if self.integrals is not None and np.ndim(self.integrals.ise):
            return tuple(np.shape(self.integrals.ise))
        return ()

    @property
    def n_sets(self) -> int:
        """Number of sets (rows of the innermost axis before time) [-]; 1 without a set axis."""
        shape = self.set_shape
        return int(shape[-1]) if shape else 1

    @property
    def Ts(self) -> float:
        """Sample interval [s]."""
        return float(self.t[1] - self.t[0])

    @property
    def ise(self) -> np.ndarray:
        """ISE = sum_k e(k)^2 Ts per set [position unit² s] (the paper's eq. (19))."""
        if self.integrals is None:
            raise ValueError(f"{type(self).__name__}: no error integrals (an open-loop run has no error)")
        return self.integrals.ise

    def __post_init__(self):
        if self.peak_u is None and self.u is not None:
            object.__setattr__(self, "peak_u", np.abs(self.u).max(axis=-1))

    def _stable(self) -> np.ndarray:
        """Per set: the loop stayed stable (here: finite error integrals, or True without them)."""
        if self.integrals is not None:
            return np.isfinite(self.integrals.ise)
        return np.ones(self.set_shape, dtype=bool)

    def criteria(self) -> Criteria:
        """The run's per-set results as a :class:`ehatools.criteria.Criteria`.

        Names: ``<kind>_ise``, ``<kind>_iae``, ``<kind>_itae`` with ``<kind>`` the reference kind
        (``step``, ``sine``, ``load``; ``array`` for a reference given as an array, also a closed-loop
        emulator run without a kind); for a step ``overshoot``, ``rise_time``,
        ``settling_time``, ``steady_state_error`` and ``peak_u``, else ``<kind>_peak_u``; an
        open-loop run has only ``peak_u``.  Unstable sets and events not reached within the
        horizon are inf.

        Returns
        -------
        Criteria
            With the axes of the per-set results (``("set",)``, or ``("scenario", "set")``).
        """
        kind = self.reference_kind or ("array" if self.integrals is not None else None)
        stable = self._stable()
        v = {}
        if self.integrals is not None:
            for name in ("ise", "iae", "itae"):
                v[f"{kind}_{name}"] = inf_where_unstable(getattr(self.integrals, name), stable)
        if self.step is not None:
            for name in ("overshoot", "rise_time", "settling_time", "steady_state_error"):
                v[name] = inf_where_unstable(getattr(self.step, name), stable)
        if self.peak_u is not None:
            v["peak_u" if kind in ("step", None) else f"{kind}_peak_u"] = inf_where_unstable(self.peak_u, stable)
        gains = getattr(self, "gains", None)
        axes = tuple(self._axis_names(np.ndim(stable)))
        settings = {"reference": kind, "duration": self.n_samples * self.Ts}
        return Criteria(None if gains is None else np.asarray(gains, dtype=float), v, stable, settings,
                        self.position_unit, axes or ("set",), self.command_unit)

    # ------------------------------------------------------------------ hooks for subclasses
    def _set_columns(self) -> dict:
        """Per-set columns of :meth:`to_frame`: ``{name [unit]: array (n_sets,) or (..., n_sets)}``."""
        return {}

    def _extra_signals(self) -> dict:
        """Further signals of :meth:`to_frame`: ``{name [unit]: array shaped like y}``."""
        return {}

    def _set_labels(self) -> list:
        """Legend label of each of the n_sets sets."""
        return [f"set {i}" for i in range(self.n_sets)]

    # ------------------------------------------------------------------ table and figure
    def _axis_names(self, ndim: int) -> list:
        names = list(self.axes[-ndim:]) if ndim else []
        return [f"axis{i}" for i in range(ndim - len(names))] + names

    def _signals(self) -> dict:
        pu = self.position_unit
        signals = {f"r [{pu}]": self.r, f"y [{pu}]": self.y, f"u [{self.command_unit}]": self.u, f"e [{pu}]": self.e,
                   **self._extra_signals()}
        return {k: np.asarray(v, dtype=float) for k, v in signals.items() if v is not None}

    def to_frame(self):
        """The response in long format: one row per sample per set.

        Returns
        -------
        pandas.DataFrame
            Columns: one integer index column per axis before time (``set``, or e.g.
            ``scenario`` and ``set``), the per-set columns of the response type (e.g.
            ``Kp [V/cm]``), ``time [s]``, then the signals with their units in the names:
            ``r``, ``y``, ``e`` [position unit], ``u`` [command unit] and the type's further signals.
            Rows run through the samples of set 0 first.

        Raises
        ------
        ValueError
            If no per-sample signal was kept (e.g. ``simulate_batch(..., keep=False)``).
        """
        import pandas as pd

        signals = self._signals()
        if all(k.startswith("r [") for k in signals):
            raise ValueError(f"{type(self).__name__}: no signals were kept (simulated with keep=False?)")
        lead = self.set_shape or (1,)
        ns, nsets = self.n_samples, int(np.prod(lead))
        cols = {}
        index = np.unravel_index(np.arange(nsets), lead)
        for name, idx in zip(self._axis_names(len(lead)), index):
            cols[name] = np.repeat(idx, ns)
        for name, values in self._set_columns().items():
            cols[name] = np.repeat(np.broadcast_to(np.asarray(values), lead).ravel(), ns)
        cols["time [s]"] = np.tile(np.asarray(self.t, dtype=float), nsets)
        for name, values in signals.items():
            cols[name] = np.broadcast_to(values, lead + (ns,)).ravel()
        return pd.DataFrame(cols)

    def _rows(self, signal) -> np.ndarray:
        return np.asarray(signal, dtype=float).reshape(-1, self.n_samples)

    def _labels(self) -> list:
        """One label per row of :meth:`_rows` (leading axes flattened, set fastest)."""
        lead = self.set_shape
        labels = self._set_labels()
        if len(lead) <= 1:
            return labels
        names = self._axis_names(len(lead))[:-1]
        outer = np.unravel_index(np.arange(int(np.prod(lead[:-1]))), lead[:-1])
        prefixes = [", ".join(f"{n} {int(i[j])}" for n, i in zip(names, outer)) for j in range(outer[0].size)]
        return [f"{p}: {lab}" for p in prefixes for lab in labels]

    def plot(self, ax=None, sets=None, u_limits=None, labels=None, command_unit=None):
        """Reference and outputs (top), commands (bottom), with :func:`ehatools.plots.plot_response`.

        Parameters
        ----------
        ax : pair of matplotlib Axes, optional
            (position axes, command axes); created if None.
        sets : int or sequence of int, optional
            Rows to draw (leading axes flattened, the set index fastest); default all.
        u_limits : (float, float), optional
            Command limits [command unit], drawn as dotted lines.
        labels : sequence of str, optional
            Legend label of each row drawn, in the order of ``sets``; default the rows' own
            (``"set 0"``, ...; a closed-loop response's gains, e.g. ``"Kp=1.2, Ki=0.1, Kd=0"``).
        command_unit : str, optional
            Unit on the command axis; default the response's ``command_unit`` (give a record's
            unit for parameters whose ``command_gain`` turns the record's command into valve volts).

        Returns
        -------
        numpy.ndarray of two matplotlib Axes

        Raises
        ------
        ValueError
            If the signals were not kept, a set index is out of range, or ``labels`` does not
            give one label per row drawn.
        """
        from .plots import plot_response

        if self.y is None:
            raise ValueError(f"{type(self).__name__}: no signals were kept (simulated with keep=False?)")
        y = self._rows(self.y)
        rows = np.arange(y.shape[0]) if sets is None else np.atleast_1d(np.asarray(sets, dtype=int))
        if rows.size == 0 or rows.min() < -y.shape[0] or rows.max() >= y.shape[0]:
            raise ValueError(f"sets must index the {y.shape[0]} row(s) of the response, got {sets!r}")
        r = None
        if self.r is not None:
            rr = self._rows(np.broadcast_to(self.r, np.shape(self.y)))[rows]
            r = rr[0] if np.all(rr == rr[0]) else None          # drawn when common to the rows shown
        u = None if self.u is None else self._rows(self.u)[rows]
        if labels is None:
            own = self._labels()
            labels = [own[i] for i in rows]
        elif isinstance(labels, str) or len(labels) != rows.size:
            raise ValueError(f"labels must give one label per row drawn ({rows.size}), got {labels!r}")
        return plot_response(self.t, y[rows], r=r, u=u, ax=ax, label=list(labels),
                             position_unit=self.position_unit, u_limits=u_limits,
                             command_unit=self.command_unit if command_unit is None else command_unit)


@dataclass(frozen=True, kw_only=True)
class ClosedLoopResponse(Response):
    """Closed-loop responses of the PID loop for n gain sets (the base of the loop responses).

    Attributes
    ----------
    gains : numpy.ndarray, shape (n_sets, 3)
        Kp [command unit/position unit], Ki [command unit/(position unit s)], Kd [command unit s/
        position unit] per set.
    """

    gains: np.ndarray

    def _set_columns(self) -> dict:
        pu, cu = self.position_unit, self.command_unit
        g = np.asarray(self.gains, dtype=float)
        return {f"Kp [{cu}/{pu}]": g[:, 0], f"Ki [{cu}/({pu} s)]": g[:, 1], f"Kd [{cu} s/{pu}]": g[:, 2]}

    def _set_labels(self) -> list:
        return [f"Kp={kp:.4g}, Ki={ki:.4g}, Kd={kd:.4g}" for kp, ki, kd in np.asarray(self.gains, dtype=float)]
