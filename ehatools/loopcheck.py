"""The target's own law in the loop, beside the design: ``check_in_loop``, ``resample`` (MATLAB d2d).

:func:`check_in_loop` runs a unit step (in the design's position unit) three ways on the identified
model, resampled to the target's cycle: the design (the package's PID at the cycle), the target's
law (:mod:`ehatools.targets`, in the block's units through the export's :class:`~ehatools.export.IOScaling`)
and the target's law behind an I/O delay of ``delay`` cycles (a PLC reads its inputs at the start
of a cycle and writes its outputs at the end: one cycle).  With a twin it runs the design
and the delayed target on the nonlinear emulator too (:func:`ehatools.emulator.run_loop`, the same
sensor noise for both).  The result gives the step responses, ISE and overshoot, and their
differences; a difference beyond the tolerances is a :class:`ExportWarning`.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from ._checks import discrete_siso, integer, positive_ts
from .metrics import error_integrals, step_metrics

__all__ = ["ExportWarning", "LoopCheck", "check_in_loop", "resample"]


class ExportWarning(UserWarning):
    """The target's law in the loop differs materially from the design (ISE or overshoot)."""


def resample(plant, Ts, whole_multiple=False):
    """The discrete ``plant`` resampled to ``Ts`` with a zero-order hold, as MATLAB's ``d2d`` (default 'zoh').

    With the state-space realisation (A, B, C, D) at the plant's T, the ZOH equivalent at Ts is
    ``[[A', B'], [0, I]] = [[A, B], [0, I]]^(Ts/T)`` (the matrix power through the principal matrix
    logarithm: the continuous system whose ZOH sampling at T is the plant, sampled at Ts).

    Parameters
    ----------
    plant : control.TransferFunction, control.StateSpace or object with ``to_tf()``
        Discrete SISO plant [position unit per command unit], sample time T [s].
    Ts : float
        New sample time [s].
    whole_multiple : bool
        Where ``Ts = k T`` (k a whole number), take the integer power ``[[A, B], [0, I]]^k``: the
        plant's own samples with the command held over k of them, which exists for any poles and
        equals d2d's result where that exists (the plant of a loop check at a slower cycle).

    Returns
    -------
    control.StateSpace
        The plant at ``Ts`` (the plant itself, as state space, where Ts equals T).

    Raises
    ------
    ValueError
        A pole at z = 0 or on the negative real axis (no continuous equivalent: the principal
        logarithm is not real), named with its value, unless ``whole_multiple`` applies.
    """
    import control as ct
    from scipy.linalg import fractional_matrix_power

    sys, _, _, T = discrete_siso(plant, "resample")
    Ts = positive_ts(Ts)
    ss = ct.ss(sys)
    if np.isclose(Ts, T, rtol=1e-12, atol=0):
        return ss
    A, B = np.asarray(ss.A, dtype=float), np.asarray(ss.B, dtype=float)
    n, m = A.shape[0], B.shape[1]
    M = np.block([[A, B], [np.zeros((m, n)), np.eye(m)]])
    k = round(Ts / T)
    if whole_multiple and k >= 1 and abs(Ts / T - k) < 1e-9:   # the command held over k plant samples
        Mk = np.linalg.matrix_power(M, k)
        return ct.ss(Mk[:n, :n], Mk[:n, n:], ss.C, ss.D, Ts)
    bad = [p for p in np.linalg.eigvals(A) if abs(p.imag) < 1e-12 and p.real <= 1e-12]
    if bad:
        raise ValueError(f"resample: the plant has a pole at z = {bad[0].real:.4g} (zero or negative real): it has no "
                         f"zero-order-hold continuous equivalent to resample from T = {T:g} s to {Ts:g} s")
    Mr = fractional_matrix_power(M, Ts / T)
    if np.max(np.abs(np.imag(Mr))) > 1e-9 * max(1.0, np.max(np.abs(Mr))):
        raise ValueError("resample: the matrix power is complex (a pole with no real logarithm)")
    Mr = np.real(Mr)
    return ct.ss(Mr[:n, :n], Mr[:n, n:], ss.C, ss.D, Ts)


@dataclass(frozen=True)
class LoopCheck:
    """The design and the target's law in the loop.

    Attributes
    ----------
    target : str
        The export's target.
    t : numpy.ndarray
        Sample times [s] at the target's cycle.
    amplitude : float
        Step height [position unit].
    delay : int
        I/O delay of the target's law [cycles].
    y : dict
        Step responses [position unit] on the model: ``"design"``, ``"target"`` (no delay),
        ``"target+delay"``; on the twin (when run): ``"twin design"``, ``"twin target+delay"``.
    u : dict
        The commands [command unit], same keys.
    ise : dict
        ISE [position unit² s] per key.
    overshoot : dict
        Overshoot [%] per key.
    material : tuple of str
        The comparisons whose difference exceeds the tolerances (empty: none).
    units : (str, str)
        Position and command units.
    notes : tuple of str
        The export's notes: what the target cannot represent, whose cost the differences show.
    """

    target: str
    t: np.ndarray
    amplitude: float
    delay: int
    y: dict
    u: dict
    ise: dict
    overshoot: dict
    material: tuple
    units: tuple
    notes: tuple = ()

    def table(self):
        """ISE and overshoot per run, and their differences from the design on the same plant.

        Returns
        -------
        pandas.DataFrame
            Index: the runs; columns ``ISE [unit² s]``, ``overshoot [%]``, ``ΔISE [%]``,
            ``Δovershoot [points]``.
        """
        import pandas as pd

        rows = []
        for key in self.y:
            ref = "twin design" if key.startswith("twin") else "design"
            d_ise = 100 * (self.ise[key] - self.ise[ref]) / self.ise[ref]
            rows.append((key, self.ise[key], self.overshoot[key], d_ise, self.overshoot[key] - self.overshoot[ref]))
        pos, _ = self.units
        return pd.DataFrame(rows, columns=["run", f"ISE [{pos}² s]", "overshoot [%]", "ΔISE [%]",
                                           "Δovershoot [points]"]).set_index("run")

    def summary(self) -> str:
        """One line per run with ISE and overshoot rounded, and the material differences.

        Returns
        -------
        str
        """
        pos, _ = self.units
        lines = [f"{self.target}: {self.amplitude:g} {pos} step, I/O delay {self.delay} cycle(s)"]
        lines += [f"  {n}" for n in self.notes if n.startswith("not representable")]
        for key, (ise, overshoot, d_ise, d_overshoot) in self.table().iterrows():
            lines.append(f"  {key:18s} ISE {ise:.4g} {pos}² s ({d_ise:+.1f} %), "
                         f"overshoot {overshoot:.2f} % ({d_overshoot:+.2f} points)")
        if self.material:
            lines.append("  WARNING: material change: " + "; ".join(self.material))
        return "\n".join(lines)

    def plot(self, ax=None):
        """The step responses, the design solid and the target's dashed.

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Axes to draw in (default: a new figure).

        Returns
        -------
        matplotlib.axes.Axes
        """
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(6.4, 3.2))
        styles = {"design": "-", "target": "--", "target+delay": ":", "twin design": "-", "twin target+delay": "--"}
        for key, y in self.y.items():
            ax.plot(self.t, y, styles[key], label=key, alpha=0.6 if key.startswith("twin") else 1.0)
        ax.axhline(self.amplitude, color="0.6", lw=0.8)
        ax.set_xlabel("time [s]")
        pos, _ = self.units
        ax.set_ylabel(f"position [{pos}]")
        ax.set_title(f"{self.target} beside the design")
        ax.legend(fontsize="small")
        return ax


def _law_controller(export, delay):
    """``f(r, y) -> u`` in the design's units: the target's law through the io scaling, delayed."""
    io, law = export.io, export.law
    law.reset()
    queue = [0.0] * delay

    def control(r, y):
        out = law.step(io.pv_gain * r, io.pv_gain * y)      # deviations: the span offsets cancel
        u = (out - export.law_offset) / io.output_gain
        queue.append(u)
        return queue.pop(0)

    return control


def _design_controller(export):
    bank = export.design.bank()
    two = export.design.two_dof

    def control(r, y):
        return float(bank.step(np.array([r - y]), np.array([r]) if two else None)[0])

    return control


def _model_loop(ss, control, r):
    A, B, C, D = (np.asarray(m, dtype=float) for m in (ss.A, ss.B, ss.C, ss.D))
    x = np.zeros(A.shape[0])
    y, u = np.empty(len(r)), np.empty(len(r))
    for k, rk in enumerate(r):
        y[k] = (C @ x)[0]
        u[k] = control(rk, y[k])
        x = A @ x + B[:, 0] * u[k]
    return y, u


def check_in_loop(export, plant, twin=None, duration=5.0, amplitude=1.0, delay=1, ise_tolerance=0.05,
                  overshoot_tolerance=2.0, seed=0, warn=True) -> LoopCheck:
    """Step responses of the design and of the target's law, on the model and on the twin.

    Parameters
    ----------
    export : Export
        From :func:`ehatools.export.export_pid`.
    plant : control.TransferFunction, control.StateSpace or object with ``to_tf()``
        The identified discrete model [position unit per command unit], resampled to the cycle
        (:func:`resample`).  It must be strictly proper (the loop has no algebraic loop).
    twin : Twin, optional
        The twin (:func:`ehatools.twin_of`); None: the model only.
    duration : float
        Horizon [s].
    amplitude : float
        Step height [position unit].
    delay : int
        I/O delay of the target in cycles (>= 0; 1: a PLC's input and output images).
    ise_tolerance : float
        Relative ISE difference from the design above which the change is material [-].
    overshoot_tolerance : float
        Overshoot difference above which the change is material [percentage points].
    seed : int
        Sensor-noise seed of the twin runs (the same for the design and the target).
    warn : bool
        Issue an :class:`ExportWarning` for a material change.

    Returns
    -------
    LoopCheck

    Raises
    ------
    ValueError
        A negative delay; a plant with a direct feedthrough; a plant that cannot be resampled.
    """
    delay = integer(delay, "delay", minimum=0)
    h = export.cycle
    ss = resample(plant, h, whole_multiple=True)
    if np.any(np.asarray(ss.D) != 0):
        raise ValueError("check_in_loop: the plant has a direct feedthrough (D != 0); the loop needs a strictly "
                         "proper model")
    n = int(round(positive_ts(duration, "duration") / h))
    t = np.arange(n) * h
    r = np.full(n, float(amplitude))
    runs = {"design": _design_controller(export), "target": _law_controller(export, 0),
            "target+delay": _law_controller(export, delay)}
    y, u = {}, {}
    for key, control in runs.items():
        y[key], u[key] = _model_loop(ss, control, r)
    if twin is not None:
        from .emulator import run_loop
        from .measurement import cm_per_unit

        position_unit, _, _, _ = export.units
        f = cm_per_unit(position_unit)
        op = twin.params.stroke / 2 * 100.0                      # mid-stroke [cm]
        for key, make in (("twin design", lambda: _design_controller(export)),
                          ("twin target+delay", lambda: _law_controller(export, delay))):
            control, k = make(), [0]

            def step(e, control=control, k=k):
                rk = r[min(k[0], n - 1)]
                k[0] += 1
                return np.array([control(rk, rk - e[0] / f)])

            run = run_loop(step, op + r * f, h, twin.params, n=1, seed=seed)
            y[key] = (run.y[0] - op) / f
            u[key] = run.u_cmd[0]
    ise = {key: float(error_integrals(t, r - v).ise) for key, v in y.items()}
    over = {key: float(step_metrics(t, v, final_value=amplitude, reference=amplitude).overshoot)
            for key, v in y.items()}
    material = []
    for key in y:
        ref = "twin design" if key.startswith("twin") else "design"
        if key == ref:
            continue
        d_ise = (ise[key] - ise[ref]) / ise[ref]
        d_over = over[key] - over[ref]
        if abs(d_ise) > ise_tolerance or abs(d_over) > overshoot_tolerance:
            material.append(f"{key}: ISE {100 * d_ise:+.1f} %, overshoot {d_over:+.2f} points")
    position_unit, command_unit, _, _ = export.units
    check = LoopCheck(target=export.target, t=t, amplitude=float(amplitude), delay=delay, y=y, u=u, ise=ise,
                      overshoot=over, material=tuple(material), units=(position_unit, command_unit),
                      notes=export.notes)
    if warn and material:
        warnings.warn(f"{export.target} in the loop differs materially from the design: {'; '.join(material)}",
                      ExportWarning, stacklevel=2)
    return check
