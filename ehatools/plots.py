"""Plot helpers of the workbook: every figure the package draws.

Each ``plot_xxx(..., ax=None)`` draws on the given axes (or creates a figure),
labels its axes with units and returns the axes.  matplotlib is imported inside
the functions, so the compute modules (which never import this one) need no
display.

* identification (:mod:`ehatools.validation`): :func:`plot_io` (Fig. 4),
  :func:`plot_compare` (Fig. 6), :func:`plot_resid` (Fig. 5), :func:`plot_pzmap` (Fig. 7);
* closed loop (:mod:`ehatools.closedloop`, :mod:`ehatools.emulated_loop`):
  :func:`plot_ise_maps`, :func:`plot_response`, :func:`plot_overlay`
  (simulation vs experiment, Figs. 12-13);
* tuning (:mod:`ehatools.tuning`, :mod:`ehatools.metrics`): :func:`plot_tuning`,
  :func:`plot_parity` (predicted vs simulated, with the relative errors);
* criteria (:mod:`ehatools.criteria`, :mod:`ehatools.baselines`): :func:`plot_pareto`;
* tuners compared (:mod:`ehatools.adaptive`, :mod:`ehatools.peers`): :func:`plot_convergence`.
"""

from __future__ import annotations

import numpy as np

from .defaults import U_LIMITS
from .metrics import pareto_front, relative_errors
from .validation import model_facts

__all__ = ["plot_io", "plot_compare", "plot_resid", "plot_pzmap", "plot_ise_maps", "plot_response",
           "plot_overlay", "plot_tuning", "plot_parity", "plot_pareto", "plot_loop", "plot_convergence"]


def _label(name, unit):
    return f"{name} [{unit}]" if unit else name


# ====================================================================== identification
def plot_io(data, ax=None):
    """Plot input and output against time on two stacked axes (paper Fig. 4).

    Parameters
    ----------
    data : IOData
        Record to show.
    ax : sequence of 2 matplotlib Axes, optional
        Output axes first, input second; created if None.

    Returns
    -------
    numpy.ndarray of Axes
        ``[ax_y, ax_u]``.
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(2, 1, sharex=True, figsize=(7, 4.5))
    axes = np.asarray(ax)
    t = data.t
    axes[0].plot(t, data.y, lw=0.8)
    axes[0].set_ylabel(_label(data.output_name, data.output_unit))
    axes[0].set_title("Input and output signals")
    axes[1].step(t, data.u, where="post", lw=0.8)
    axes[1].set_ylabel(_label(data.input_name, data.input_unit))
    axes[1].set_xlabel(f"time [{data.time_unit}]")
    return axes


def plot_compare(result, ax=None):
    """Plot measured vs simulated output, fit in the legend (paper Fig. 6).

    Parameters
    ----------
    result : CompareResult
        From :func:`compare`.
    ax : matplotlib Axes, optional

    Returns
    -------
    matplotlib Axes
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(7, 3.5))
    ax.plot(result.t, result.y, color="0.5", lw=1.2, label="measured")
    ax.plot(result.t, result.yhat, lw=0.9,
            label=f"simulated (IC: {result.initial}), fit {result.fit:.2f} %")
    ax.set_xlabel(f"time [{result.time_unit}]")
    ax.set_ylabel(_label(result.output_name, result.output_unit))
    ax.legend(loc="best")
    return ax


def plot_resid(result, ax=None):
    """Plot residual auto- and input-residual cross-correlation with bands (Fig. 5).

    Parameters
    ----------
    result : ResidResult
        From :func:`resid`.
    ax : sequence of 2 matplotlib Axes, optional
        Autocorrelation axes first, cross-correlation second; created if None.

    Returns
    -------
    numpy.ndarray of Axes
        ``[ax_auto, ax_cross]``.
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(2, 1, figsize=(7, 5))
    axes = np.asarray(ax)
    for ax, lags, c, band, title in (
            (axes[0], result.lags, result.auto, result.auto_band,
             f"Autocorrelation of residuals for output {result.output_name}"),
            (axes[1], result.cross_lags, result.cross, result.cross_band,
             f"Cross-correlation of input {result.input_name} and residuals")):
        ax.stem(lags, c, basefmt=" ")
        ax.axhspan(-band, band, color="C1", alpha=0.2, label="99 % confidence band")
        ax.set_title(title)
        ax.set_xlabel("lag [samples]")
        ax.set_ylabel("normalised correlation [-]")
        ax.legend(loc="upper right")
    return axes


def plot_pzmap(models, labels=None, ax=None):
    """Overlay pole-zero maps (poles x, zeros o) with the unit circle (Fig. 7).

    Parameters
    ----------
    models : ARXModel, control.TransferFunction, or a list of them
    labels : list of str, optional
        Legend labels, one per model.
    ax : matplotlib Axes, optional

    Returns
    -------
    matplotlib Axes
    """
    import matplotlib.pyplot as plt

    if not isinstance(models, (list, tuple)):
        models = [models]
    labels = labels or [f"model {i + 1}" for i in range(len(models))]
    if len(labels) != len(models):
        raise ValueError(f"{len(labels)} labels for {len(models)} models")
    if ax is None:
        _, ax = plt.subplots(figsize=(5, 5))
    th = np.linspace(0, 2 * np.pi, 400)
    ax.plot(np.cos(th), np.sin(th), "k:", lw=0.8)
    for i, (m, lab) in enumerate(zip(models, labels)):
        f = model_facts(m)
        ax.plot(f.poles.real, f.poles.imag, "x", color=f"C{i}", ms=8, label=f"{lab} poles")
        ax.plot(f.zeros.real, f.zeros.imag, "o", mfc="none", color=f"C{i}", ms=8,
                label=f"{lab} zeros")
    ax.set_aspect("equal")
    ax.set_xlabel("Re(z) [-]")
    ax.set_ylabel("Im(z) [-]")
    ax.set_title("Pole-zero map")
    ax.legend(loc="best", fontsize="small")
    return ax


# ====================================================================== closed loop
def plot_ise_maps(result, space, ax=None, log=True, cmap="viridis", position_unit="cm", input_unit="V"):
    """ISE heat maps over Kp x Kd, one panel per Ki value.

    Parameters
    ----------
    result : Criteria or array_like
        Sweep of ``space`` (:func:`ehatools.closedloop.sweep`: its one ``<reference>_ise``
        criterion is drawn), or an ISE vector [cm² s] aligned with ``space.gains``.
    space : DesignSpace
        The grid the sweep ran on.
    ax : sequence of matplotlib Axes, optional
        One per Ki value; created if None.
    log : bool
        Colour by log10(ISE) (default) or ISE.
    cmap : str
        Matplotlib colour map.
    position_unit, input_unit : str
        Units of the plant output and the command, for the gain and ISE labels
        (default ``"cm"``, ``"V"``).

    Returns
    -------
    numpy.ndarray of matplotlib Axes
    """
    import matplotlib.pyplot as plt

    if hasattr(result, "values") and hasattr(result, "names"):
        names = [k for k in result.names if k.endswith("_ise")]
        if len(names) != 1:
            raise ValueError(f"result: a sweep table with one ISE criterion is needed, got {result.names}")
        result = result[names[0]]
    ise = np.asarray(result, dtype=float)
    grid = space.reshape(ise)  # (nKp, nKi, nKd)
    nki = space.shape[1]
    if ax is None:
        _, ax = plt.subplots(1, nki, figsize=(3.2 * nki + 1, 3.2), squeeze=False, sharey=True)
        ax = ax[0]
    axes = np.atleast_1d(np.asarray(ax, dtype=object))
    if axes.size != nki:
        raise ValueError(f"ax: need {nki} axes (one per Ki value), got {axes.size}")
    finite = grid[np.isfinite(grid)]
    vals = np.log10(finite) if log else finite
    vmin, vmax = (vals.min(), vals.max()) if vals.size else (0, 1)
    best = np.unravel_index(np.argmin(np.where(np.isfinite(grid), grid, np.inf)), grid.shape) if vals.size else None
    for j, ax in enumerate(axes):
        g = grid[:, j, :].T  # rows Kd, cols Kp
        with np.errstate(divide="ignore"):
            img = np.where(np.isfinite(g), np.log10(np.where(np.isfinite(g), g, 1.0)) if log else g, np.nan)
        im = ax.pcolormesh(space.kp, space.kd, np.ma.masked_invalid(img), shading="nearest",
                           vmin=vmin, vmax=vmax, cmap=cmap)
        if best is not None and best[1] == j:          # best: (Kp, Ki, Kd) indices of the least ISE
            i_kp, _, i_kd = best
            ax.plot(space.kp[i_kp], space.kd[i_kd], "r*", ms=12, label="least ISE")
            ax.legend(loc="upper right", fontsize="small")
        ax.set_title(f"Ki = {space.ki[j]:.4g} {input_unit}/({position_unit} s)")
        ax.set_xlabel(f"Kp [{input_unit}/{position_unit}]")
        if j == 0:
            ax.set_ylabel(f"Kd [{input_unit} s/{position_unit}]")
    ise_label = f"ISE [{position_unit}² s]"
    axes[0].figure.colorbar(im, ax=list(axes), label=f"log10 {ise_label}" if log else ise_label)
    return axes


def _position_command_axes(ax, name):
    """The (position, command) axes pair: given, or a new figure with a 2:1 split."""
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(2, 1, sharex=True, figsize=(7, 4.5), gridspec_kw={"height_ratios": [2, 1]})
    ax = np.asarray(ax, dtype=object).ravel()
    if ax.size != 2:
        raise ValueError(f"{name}: give two axes (position, command), got {ax.size}")
    return ax


def _finish_position_command(ax, position_unit, u_limits, ls, command_unit="V"):
    """Unit labels of the pair and the command limits [command unit] as horizontal lines of style ``ls``."""
    if u_limits is not None:
        for v in u_limits:
            ax[1].axhline(v, color="gray", ls=ls)
    ax[0].set_ylabel(f"position [{position_unit}]")
    ax[1].set_ylabel(f"command [{command_unit}]")
    ax[1].set_xlabel("time [s]")


def plot_response(t, y, r=None, u=None, ax=None, label="y", position_unit="cm", u_limits=None, command_unit="V"):
    """Closed-loop response: reference and output (top), command (bottom).

    Parameters
    ----------
    t : array_like, shape (nt,)
        Time [s].
    y : array_like, shape (nt,) or (m, nt)
        Output(s) [position unit].
    r : array_like, shape (nt,), optional
        Reference [position unit].
    u : array_like, shape (nt,) or (m, nt), optional
        Command(s) [command unit].
    ax : pair of matplotlib Axes, optional
        (output axes, command axes); created if None.
    label : str or list of str
        Legend label(s) of the output row(s).
    position_unit : str
        Unit shown on the output axis.
    u_limits : (float, float), optional
        Command limits [command unit], drawn as dotted lines.
    command_unit : str
        Unit shown on the command axis (default V, the rig's valve command).

    Returns
    -------
    numpy.ndarray of two matplotlib Axes
    """
    ax = _position_command_axes(ax, "ax")
    t = np.asarray(t, dtype=float)
    ys = np.atleast_2d(y)
    labels = [label] if isinstance(label, str) else list(label)
    if len(labels) != ys.shape[0]:
        labels = [f"{labels[0]} {i}" for i in range(ys.shape[0])]
    if r is not None:
        ax[0].step(t, r, "k--", where="post", label="reference")
    for yi, lab in zip(ys, labels):
        ax[0].step(t, yi, where="post", label=lab)
    ax[0].legend(fontsize="small")
    if u is not None:
        for ui in np.atleast_2d(u):
            ax[1].step(t, ui, where="post")
    _finish_position_command(ax, position_unit, u_limits, ":", command_unit)
    return ax


def _series(name, values, nt):
    """A 1-D float series of nt samples, or a ValueError naming it."""
    v = np.asarray(values, dtype=float)
    if v.shape != (nt,):
        raise ValueError(f"{name} has shape {v.shape}, expected ({nt},): one value per sample of t")
    return v


def plot_overlay(t, responses, r=None, u=None, ax=None, position_unit="cm", u_limits="valve", command_unit="V"):
    """Overlay of several responses to one reference, e.g. simulation vs experiment (Figs. 12-13).

    Top: the reference (dashed black) and every position response; bottom: the
    valve commands of the responses that have one, in the same colour, and the
    command limits (dashed grey).

    Parameters
    ----------
    t : array_like, shape (nt,)
        Sample times [s], common to all series.
    responses : dict of str -> array_like, shape (nt,)
        Position response per legend label [position unit], e.g.
        ``{"simulation (linear)": y_sim, "experiment (rig)": y_rig}``.
    r : array_like, shape (nt,), optional
        Reference [position unit].
    u : dict of str -> array_like, shape (nt,), optional
        Valve command per label [command unit]; its labels must be labels of ``responses``.
    ax : pair of matplotlib Axes, optional
        (position axes, command axes); created if None.
    position_unit : str
        Unit of the positions, shown on the axis (default cm).
    u_limits : (float, float), None or "valve"
        Command limits drawn [command unit]; None for none; ``"valve"`` (default): the rig's
        +-10 V where ``command_unit`` is V, else none.
    command_unit : str
        Unit of the commands, shown on the axis (default V, the rig's valve command).

    Returns
    -------
    numpy.ndarray of two matplotlib Axes
        (position axes, command axes).

    Raises
    ------
    ValueError
        If a series does not have one value per sample of ``t``, ``responses`` is
        empty, or ``u`` names a label that is not in ``responses``.
    """
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise ValueError(f"t must be 1-D with >= 2 samples, got shape {t.shape}")
    if not isinstance(responses, dict) or not responses:
        raise ValueError("responses must be a non-empty dict label -> position array")
    u = {} if u is None else dict(u)
    unknown = [k for k in u if k not in responses]
    if unknown:
        raise ValueError(f"u has labels {unknown} that are not in responses {list(responses)}")
    ys = {k: _series(f"responses[{k!r}]", v, t.size) for k, v in responses.items()}
    us = {k: _series(f"u[{k!r}]", v, t.size) for k, v in u.items()}
    r = None if r is None else _series("r", r, t.size)
    if isinstance(u_limits, str):
        if u_limits != "valve":
            raise ValueError(f"u_limits must be (low, high), None or 'valve', got {u_limits!r}")
        u_limits = U_LIMITS if command_unit == "V" else None
    ax = _position_command_axes(ax, "ax")
    if r is not None:
        ax[0].plot(t, r, "k--", lw=1.0, label="reference")
    for i, (lab, y) in enumerate(ys.items()):
        ax[0].plot(t, y, color=f"C{i}", label=lab)
        if lab in us:
            ax[1].step(t, us[lab], where="post", color=f"C{i}", label=lab)
    ax[0].legend(fontsize="small")
    _finish_position_command(ax, position_unit, u_limits, "--", command_unit)
    return ax


# ====================================================================== tuning
def plot_tuning(result, ax=None, position_unit="cm"):
    """Verified ISE of the RBF pick and best training ISE per round.

    Parameters
    ----------
    result : TuningResult
        A result of :func:`ehatools.tuning.tune` (its ``info["rounds"]``).
    ax : matplotlib Axes, optional
    position_unit : str
        The plant output's unit, for the ISE label (default ``"cm"``: ISE in cm² s).

    Returns
    -------
    matplotlib Axes
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(5, 3.2))
    rounds = result.info["rounds"]
    idx = [rr.index for rr in rounds]
    ax.plot(idx, [rr.verified for rr in rounds], "o-", label="RBF pick (verified)")
    ax.plot(idx, [rr.predicted for rr in rounds], "x--", label="RBF pick (predicted)")
    ax.plot(idx, [rr.train_best_ise for rr in rounds], "s:", label="best of D (simulated)")
    ax.set_xlabel("round [-]")
    ax.set_ylabel(f"ISE [{position_unit}² s]")
    ax.set_xticks(idx)
    ax.legend(fontsize="small")
    return ax


def plot_parity(predicted, actual, ax=None, label="ISE", unit="cm² s", log=False,
                predicted_name="predicted", actual_name="simulated"):
    """Parity plot: predicted against actual values with the line y = x.

    The title gives the largest and the mean relative error
    (:func:`ehatools.metrics.relative_errors`).

    Parameters
    ----------
    predicted : array_like, shape (n,)
        Predicted values, e.g. the RBF network's ISE [unit].
    actual : array_like, shape (n,)
        Actual values, e.g. the simulated ISE [unit]; finite and non-zero.
    ax : matplotlib Axes, optional
        Created if None.
    label : str
        Name of the quantity on the axes (default "ISE").
    unit : str
        Its unit, shown on both axes (default cm² s).
    log : bool
        Log-log axes (for values spanning decades; all values must then be > 0).
    predicted_name, actual_name : str
        Words for the two axes (default "predicted", "simulated").

    Returns
    -------
    matplotlib Axes

    Raises
    ------
    ValueError
        From :func:`~ehatools.metrics.relative_errors` (lengths differ, non-finite or
        zero actual values), or if ``log`` and a value is <= 0.
    """
    import matplotlib.pyplot as plt

    err = relative_errors(predicted, actual)
    p = np.asarray(predicted, dtype=float).ravel()
    a = np.asarray(actual, dtype=float).ravel()
    if log:
        for name, v in ((predicted_name, p), (actual_name, a)):
            if np.any(v <= 0):
                i = int(np.flatnonzero(v <= 0)[0])
                raise ValueError(f"log=True needs positive values; {name} value [{i}] = {float(v[i])!r}")
    if ax is None:
        _, ax = plt.subplots(figsize=(4.5, 4.5))
    ax.scatter(a, p, s=14, alpha=0.7, label=f"{p.size} points")
    lo, hi = min(a.min(), p.min()), max(a.max(), p.max())
    ax.plot([lo, hi], [lo, hi], "k--", lw=0.8, label="y = x")
    if log:
        ax.set_xscale("log")
        ax.set_yscale("log")
    ax.set_xlabel(f"{actual_name} {label} [{unit}]")
    ax.set_ylabel(f"{predicted_name} {label} [{unit}]")
    ax.set_title(f"relative error: max {100 * err.max:.3g} %, mean {100 * err.mean:.3g} %")
    ax.legend(loc="upper left", fontsize="small")
    return ax


def plot_pareto(x, y, feasible=None, marks=None, ax=None, xlabel=("Ms", ""), ylabel=None,
                logy=True, xlim=None, position_unit="cm"):
    """A cloud of gain sets in two criteria, its Pareto front, and marked designs.

    Parameters
    ----------
    x, y : array_like, shape (n,)
        The two criteria to minimise (e.g. Ms [-] and step ISE [cm² s]); non-finite points are
        not drawn.
    feasible : array_like of bool, shape (n,), optional
        Points meeting the other constraints, drawn darker; the front is drawn for all points
        and, dashed, for the feasible ones.
    marks : dict, optional
        ``{label: (x, y)}`` designs to mark (baselines, the constrained optimum).
    ax : matplotlib.axes.Axes, optional
    xlabel, ylabel : (str, str)
        Name and unit of each axis; ``ylabel`` default ``("step ISE", "<position unit>² s")``.
    logy : bool
        Logarithmic y axis.
    xlim : (float, float), optional
        x range shown.
    position_unit : str
        The plant's output unit for the default ``ylabel`` (e.g. ``Criteria.position_unit``).

    Returns
    -------
    matplotlib.axes.Axes
    """
    import matplotlib.pyplot as plt

    if ylabel is None:   # the ISE's unit, as ehatools.criteria.criterion_unit("step_ise", position_unit)
        ylabel = ("step ISE", f"{position_unit}² s")
    if ax is None:
        _, ax = plt.subplots(figsize=(5.6, 3.8))
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    ax.scatter(x[ok], y[ok], s=3, color="0.8", label="gain sets", rasterized=True)
    f = pareto_front(x, y)
    ax.plot(x[f], y[f], color="C0", lw=1.5, drawstyle="steps-post", label="Pareto front (all)")
    if feasible is not None:
        feas = np.asarray(feasible, bool) & ok
        ax.scatter(x[feas], y[feas], s=3, color="0.45", label="meets the other bounds", rasterized=True)
        xf = np.where(feas, x, np.inf)
        ff = pareto_front(xf, np.where(feas, y, np.inf))
        ax.plot(x[ff], y[ff], color="C1", lw=1.5, ls="--", drawstyle="steps-post", label="Pareto front (feasible)")
    markers = "o*sD^vP<>X"
    for k, (label, (mx, my)) in enumerate((marks or {}).items()):
        if np.isfinite(mx) and np.isfinite(my):
            ax.plot(mx, my, markers[k % len(markers)], ms=8 if k else 7, mec="k", label=label, zorder=5)
    if logy:
        ax.set_yscale("log")
    if xlim is not None:
        ax.set_xlim(*xlim)
    ax.set_xlabel(_label(*xlabel))
    ax.set_ylabel(_label(*ylabel))
    ax.legend(fontsize="x-small", loc="best")
    return ax


# ====================================================================== the final loop

def plot_loop(plant, gains, ax=None, n_points=600, position_unit="cm", input_unit="V"):
    """The loop at one gain set in frequency: Bode of L = C P with GM and PM, and the gang of four.

    Left: |L| and its phase with the gain margin (at the phase crossover) and the phase margin
    (at the gain crossover) marked.  Right: |S|, |T|, |PS| and |CS| with Ms marked.  Everything
    here comes from python-control (``frequency_response``, ``stability_margins``), independently of
    :func:`ehatools.margins.loop_margins`, so a notebook can set the two side by side.

    Parameters
    ----------
    plant : ARXModel or control.TransferFunction
        Discrete plant P(z) [position unit / input unit].
    gains : array_like, shape (3,)
        Kp, Ki, Kd [input unit / position unit, ... / (position unit s), ... s / position unit].
    ax : sequence of three matplotlib Axes, optional
        (magnitude of L, phase of L, gang of four); default a new figure.
    n_points : int
        Frequencies on (0, pi/Ts] [-], log-spaced from 1e-3 of Nyquist.
    position_unit, input_unit : str
        Unit labels.

    Returns
    -------
    numpy.ndarray of Axes, shape (3,)
    """
    import control as ct
    import matplotlib.pyplot as plt

    from .pid import PID

    P = plant.to_tf() if hasattr(plant, "to_tf") else plant
    Ts = float(P.dt)
    g = np.asarray(gains, dtype=float).reshape(-1)
    if g.shape != (3,):
        raise ValueError(f"plot_loop: gains must be one set (Kp, Ki, Kd), got shape {np.shape(gains)}")
    C = PID(*g, Ts).to_tf()
    w = np.geomspace(1e-3 * np.pi / Ts, np.pi / Ts, n_points)
    L = ct.frequency_response(C * P, w).complex.ravel()
    Pw = ct.frequency_response(P, w).complex.ravel()
    Cw = ct.frequency_response(C, w).complex.ravel()
    S = 1.0 / (1.0 + L)
    if ax is None:
        fig = plt.figure(figsize=(11, 4))
        grid = fig.add_gridspec(2, 2)
        a0 = fig.add_subplot(grid[0, 0])
        ax = np.array([a0, fig.add_subplot(grid[1, 0], sharex=a0), fig.add_subplot(grid[:, 1])], dtype=object)
    ax = np.asarray(ax, dtype=object).ravel()
    if ax.size != 3:
        raise ValueError(f"plot_loop: give three axes (|L|, phase of L, gang of four), got {ax.size}")
    mag, ph, g4 = ax
    mag.loglog(w, np.abs(L))
    mag.axhline(1.0, color="gray", lw=0.8, ls=":")
    ph.semilogx(w, np.degrees(np.unwrap(np.angle(L))))
    ph.axhline(-180.0, color="gray", lw=0.8, ls=":")
    gms, pms, sms, w_pcs, w_gcs, w_sms = (np.atleast_1d(v) for v in ct.stability_margins(C * P, returnall=True))
    pc = w_pcs > 0                  # python-control reports the integrator's w = 0 as a phase crossover
    L_nyq = complex((C * P)(-1.0))  # ... and misses one at the Nyquist frequency, where L is real
    if abs(L_nyq.imag) <= 1e-9 * max(1.0, abs(L_nyq)) and L_nyq.real < 0:
        gms, w_pcs = np.append(gms, -1.0 / L_nyq.real), np.append(w_pcs, np.pi / Ts)
        pc = np.append(pc, True)
    if (pc & (gms > 1)).any():      # the upper gain margin (|L| < 1 there), as ``margins`` reports it
        pc &= gms > 1
    k = int(np.argmin(np.where(pc, gms, np.inf)))
    gm, w_pc = (float(gms[k]), float(w_pcs[k])) if pc.any() else (np.inf, np.nan)
    pm, w_gc = (float(pms.min()), float(w_gcs[np.argmin(pms)])) if pms.size else (np.inf, np.nan)
    sm, w_sm = (float(sms.min()), float(w_sms[np.argmin(sms)])) if sms.size else (0.0, np.nan)
    if np.isfinite(gm) and np.isfinite(w_pc):
        mag.vlines(w_pc, 1.0 / gm, 1.0, color="C3", lw=2, label=f"GM {gm:.2f} ({20 * np.log10(gm):.1f} dB)")
    if np.isfinite(pm) and np.isfinite(w_gc):
        ph.vlines(w_gc, -180.0, -180.0 + pm, color="C2", lw=2, label=f"PM {pm:.1f} deg")
    mag.set(ylabel="|L| [-]", title="L = C P")
    ph.set(xlabel="frequency [rad/s]", ylabel="phase of L [deg]")
    for a in (mag, ph):
        if a.get_legend_handles_labels()[0]:
            a.legend(fontsize=7)
    for name, val in (("|S|", S), ("|T|", L * S), (f"|PS| [{position_unit}/{input_unit}]", Pw * S),
                      (f"|CS| [{input_unit}/{position_unit}]", Cw * S)):
        g4.loglog(w, np.abs(val), label=name)
    if sm > 0:
        g4.plot([w_sm if w_sm > 0 else w[0]], [1.0 / sm], "kv", label=f"Ms {1.0 / sm:.2f}")
    g4.set(xlabel="frequency [rad/s]", ylabel="magnitude", title="gang of four")
    g4.legend(fontsize=7)
    return ax


# ====================================================================== convergence of tuners

def plot_convergence(traces, ax=None, reference=None, reference_label="J* (model, brute force + polish)",
                     ylabel=("best feasible step ISE", "cm² s"), step=False):
    """Best-so-far cost against the number of experiments, on log axes where the data allow.

    Parameters
    ----------
    traces : dict
        ``{label: best-so-far cost per experiment}`` [the cost's unit]; ``inf`` (nothing feasible
        yet) and values <= 0 cannot be drawn on a log axis and are left out.  The first trace is
        drawn thicker.
    ax : matplotlib.axes.Axes, optional
    reference : float, optional
        A target cost drawn as a dotted line [the cost's unit] (not drawn if not finite).
    reference_label : str
        The reference's legend entry.
    ylabel : (str, str)
        Name and unit of the y axis.
    step : bool
        Draw each trace as a staircase (a tuner's history) instead of a line (a median).

    Returns
    -------
    matplotlib.axes.Axes
        x (experiments [-]) is logarithmic; y is logarithmic if anything drawn is positive,
        otherwise linear with a note that no run was feasible (a log axis with no positive
        value cannot be drawn at all).
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(5.6, 3.4))
    drawn = []
    for k, (label, trace) in enumerate(traces.items()):
        v = np.asarray(trace, float).ravel()
        v = np.where(np.isfinite(v) & (v > 0), v, np.nan)
        n = np.arange(1, v.size + 1)
        kw = {"lw": 2 if k == 0 else 1, "label": label}
        ax.step(n, v, where="post", **kw) if step else ax.plot(n, v, **kw)
        drawn.append(v[np.isfinite(v)])
    ref_ok = reference is not None and np.isfinite(reference) and reference > 0
    if ref_ok:
        ax.axhline(reference, color="k", ls=":", lw=1, label=reference_label)
    positive = any(d.size for d in drawn) or ref_ok
    if not any(d.size for d in drawn):      # nothing sets the x range: a log axis needs a positive one
        ax.set_xlim(1, max([len(np.ravel(t)) for t in traces.values()] + [2]))
    ax.set_xscale("log")
    if positive:
        ax.set_yscale("log")
    else:
        ax.text(0.5, 0.5, "no feasible run: nothing to draw", transform=ax.transAxes, ha="center", va="center")
    ax.set_xlabel("experiments [-]")
    ax.set_ylabel(_label(*ylabel))
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    return ax
