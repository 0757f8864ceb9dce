"""The designed PID in the parameters of the block a rig runs: ``export_pid``, ``IOScaling``, the CLI.

The package's PID (:class:`ehatools.pid.PID`: parallel form, Forward-Euler integrator, backward or
Forward-Euler filtered derivative, clamping anti-windup, set-point weights b and c) is::

    u = Kp (b r - y) + Ki Ts/(z - 1) (r - y) + D(z) (c r - y)
    D(z) = Kd (z - 1)/(Ts z)                 (backward)
    D(z) = Kd N/(1 + N Ts/(z - 1))           (filtered)

:func:`export_pid` converts it for one target (:data:`TARGETS`), in the block's units
(:class:`IOScaling`) and at the block's cycle, and returns an :class:`Export`: the parameters to
type in (value, unit, meaning), what the target cannot represent, and the target's own law
(:mod:`ehatools.targets`) for the loop check (:func:`ehatools.loopcheck.check_in_loop`).

Command line: ``ehatools-export gains.toml --out build/`` (or ``python -m ehatools.export``) prints
the parameter table and writes the C and ST code (:mod:`ehatools.codegen`).
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass, field

from ._checks import finite_real, positive_ts
from .pid import PID
from .targets import FBCtrlPIDLaw, PackageLaw, PIDCompactLaw, PIDFixCycleLaw

__all__ = ["TARGETS", "IOScaling", "Parameter", "Export", "export_pid", "resample_pid", "main"]

#: The targets :func:`export_pid` converts for.
TARGETS = ("matlab_pid", "matlab_pidstd", "matlab_pid2", "matlab_pidstd2", "siemens_pid_compact",
           "beckhoff_fb_ctrl_pid", "codesys_pid_fixcycle", "c", "st")
_MS = 1e-3                       # TIME resolution of TwinCAT [s]
_SIEMENS_MIN_CYCLE = 1e-3        # shortest cyclic-interrupt OB of an S7-1200 [s]
_REAL_MAX = 3.4028234663852886e38
_TIME_ROUNDING = "(TIME's 1 ms resolution)"


def _span(values, what):
    try:
        a, b, c, d = values
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be 4 numbers (lo, hi in the design's unit, lo, hi in the block's), "
                         f"got {values!r}") from None
    a, b, c, d = (finite_real(v, what) for v in (a, b, c, d))
    if not (b > a and d > c):
        raise ValueError(f"{what}: both spans must be positive (hi > lo), got {values!r}")
    return (a, b, c, d)


def _gain(span):
    """Block units per design unit of a span ``(lo, hi, block_lo, block_hi)``; 1 for None."""
    if span is None:
        return 1.0
    lo, hi, block_lo, block_hi = span
    return (block_hi - block_lo) / (hi - lo)


@dataclass(frozen=True)
class IOScaling:
    """Affine maps between the design's units and the block's: the sensor and the output span.

    Parameters
    ----------
    sensor : (float, float, float, float), optional
        ``(y_lo, y_hi, pv_lo, pv_hi)``: the positions y_lo..y_hi [position unit] read as the
        process value pv_lo..pv_hi [pv_unit], e.g. ``(0, 30, 0, 10)`` for a 0-300 mm sensor on
        0-10 V with positions in cm, or ``(0, 30, 0, 100)`` for a PV in %.  None: the PV is the
        position.
    output : (float, float, float, float), optional
        ``(u_lo, u_hi, out_lo, out_hi)``: the commands u_lo..u_hi [command unit] written as the
        block outputs out_lo..out_hi [output_unit], e.g. ``(-10, 10, -100, 100)`` for +-10 V as
        +-100 %, or ``(-10, 10, 4, 20)`` for a 4-20 mA output.  None: the output is the command.
    pv_unit, output_unit : str
        The block's PV and output units (None: the design's where there is no span, else the
        labels "PV unit" and "output unit").

    Raises
    ------
    ValueError
        A span that is not positive (hi <= lo on either side) or not finite.
    """

    sensor: tuple | None = None
    output: tuple | None = None
    pv_unit: str | None = None
    output_unit: str | None = None

    def __post_init__(self):
        if self.sensor is not None:
            object.__setattr__(self, "sensor", _span(self.sensor, "io sensor span"))
        if self.output is not None:
            object.__setattr__(self, "output", _span(self.output, "io output span"))

    @classmethod
    def from_dict(cls, spec) -> "IOScaling":
        """An IOScaling from a dict (a TOML table) or an IOScaling.

        Parameters
        ----------
        spec : dict, IOScaling or None
            Keys ``sensor``, ``output``, ``pv_unit``, ``output_unit`` as the constructor's.

        Returns
        -------
        IOScaling
        """
        if spec is None:
            return cls()
        if isinstance(spec, cls):
            return spec
        if not isinstance(spec, dict):
            raise ValueError(f"io must be a dict or an IOScaling, got {type(spec).__name__}")
        unknown = set(spec) - {"sensor", "output", "pv_unit", "output_unit"}
        if unknown:
            raise ValueError(f"io: unknown keys {sorted(unknown)} (sensor, output, pv_unit, output_unit)")
        return cls(**{k: tuple(v) if k in ("sensor", "output") and v is not None else v for k, v in spec.items()})

    @property
    def pv_gain(self) -> float:
        """PV units per position unit [pv_unit/position unit] (1 without a sensor span)."""
        return _gain(self.sensor)

    @property
    def pv_range(self):
        """``(pv_lo, pv_hi)`` of the sensor span [pv_unit], or None without one."""
        if self.sensor is None:
            return None
        _, _, pv_lo, pv_hi = self.sensor
        return (pv_lo, pv_hi)

    @property
    def output_gain(self) -> float:
        """Output units per command unit [output_unit/command unit] (1 without an output span)."""
        return _gain(self.output)

    @property
    def output_offset(self) -> float:
        """The block output at a zero command [output_unit] (e.g. 12 mA for +-10 V on 4-20 mA)."""
        if self.output is None:
            return 0.0
        u_lo, _, out_lo, _ = self.output
        return out_lo - self.output_gain * u_lo

    def pv(self, y):
        """Process value [pv_unit] of a position ``y`` [position unit].

        Parameters
        ----------
        y : float or array_like
            Position [position unit].

        Returns
        -------
        float or numpy.ndarray
        """
        if self.sensor is None:
            return y
        y_lo, _, pv_lo, _ = self.sensor
        return pv_lo + self.pv_gain * (y - y_lo)

    def position(self, pv):
        """Position [position unit] of a process value ``pv`` [pv_unit] (the inverse of :meth:`pv`).

        Parameters
        ----------
        pv : float or array_like
            Process value [pv_unit].

        Returns
        -------
        float or numpy.ndarray
        """
        if self.sensor is None:
            return pv
        y_lo, _, pv_lo, _ = self.sensor
        return y_lo + (pv - pv_lo) / self.pv_gain

    def out(self, u):
        """Block output [output_unit] of a command ``u`` [command unit].

        Parameters
        ----------
        u : float or array_like
            Command [command unit].

        Returns
        -------
        float or numpy.ndarray
        """
        return self.output_offset + self.output_gain * u if self.output is not None else u

    def command(self, out):
        """Command [command unit] of a block output ``out`` [output_unit] (the inverse of :meth:`out`).

        Parameters
        ----------
        out : float or array_like
            Block output [output_unit].

        Returns
        -------
        float or numpy.ndarray
        """
        return (out - self.output_offset) / self.output_gain if self.output is not None else out


@dataclass(frozen=True)
class Parameter:
    """One parameter to type into the target.

    Attributes
    ----------
    name : str
        The target's own name (e.g. ``Retain.CtrlParams.Ti``).
    value : float or str
        Its value (a number, or a keyword such as ``'ForwardEuler'``).
    unit : str
        Its unit (``-`` for none).
    meaning : str
        What it is, in the target's documentation's words.
    """

    name: str
    value: object
    unit: str
    meaning: str


@dataclass(frozen=True)
class Export:
    """A PID converted for one target.

    Attributes
    ----------
    target : str
        One of :data:`TARGETS`.
    parameters : tuple of Parameter
        What to type in, in the block's units.
    notes : tuple of str
        What the target cannot represent, the discretisation assumed, the roundings.
    exact : bool
        The target's law is the design's at the cycle (up to REAL rounding): no loop difference
        is expected but that of the I/O delay.
    design : PID
        The design at the target's cycle, in the design's units.
    block : PID
        The same in the block's units (gains [output unit per PV unit], limits [output unit]).
    law : object
        The target's discrete law in the block's units (:mod:`ehatools.targets`).
    law_offset : float
        The output offset the law itself adds [output unit] (CODESYS's Y_OFFSET; 0 elsewhere).
    io : IOScaling
        The scaling.
    cycle : float
        The target's cycle [s].
    units : (str, str, str, str)
        Position, command, PV and output units.
    measurement_range : (float, float) or None
        The sensor's PV span [pv_unit]: the generated code's fault guard range.
    """

    target: str
    parameters: tuple
    notes: tuple
    exact: bool
    design: PID
    block: PID
    law: object
    law_offset: float
    io: IOScaling
    cycle: float
    units: tuple
    measurement_range: tuple | None = field(default=None)

    def table(self):
        """The parameters as a table.

        Returns
        -------
        pandas.DataFrame
            Columns ``parameter``, ``value``, ``unit``, ``meaning``.
        """
        import pandas as pd

        return pd.DataFrame([(p.name, p.value, p.unit, p.meaning) for p in self.parameters],
                            columns=["parameter", "value", "unit", "meaning"])

    def text(self) -> str:
        """The parameters and the notes as plain text, numbers with 6 significant digits.

        Returns
        -------
        str
        """
        lines = [f"{self.target} at a cycle of {self.cycle:g} s "
                 f"({'exact' if self.exact else 'not exact: see the notes'})"]
        for p in self.parameters:
            value = f"{p.value:.6g}" if isinstance(p.value, float) else str(p.value)
            lines.append(f"  {p.name:34s} {value:>14s} {p.unit:14s} {p.meaning}")
        lines += [f"  NOTE: {n}" for n in self.notes]
        return "\n".join(lines)

    def write_code(self, folder, name="eha_pid", force=False, rate_limit=None, real="LREAL"):
        """Write the C99 and ST code of the block-unit controller (:func:`ehatools.codegen.write_code`).

        Parameters
        ----------
        folder : str or os.PathLike
            The output folder.
        name : str
            C prefix / ST function block name.
        force : bool
            Overwrite existing files.
        rate_limit : float, optional
            Largest output change per cycle [output unit].
        real : {"LREAL", "REAL"}
            The ST's floating-point type.

        Returns
        -------
        GeneratedCode
        """
        from .codegen import pid_program, write_code

        _, _, pv_unit, output_unit = self.units
        program = pid_program(self.block, name=name, measurement_range=self.measurement_range,
                              rate_limit=rate_limit, units=(pv_unit, output_unit))
        return write_code(program, folder, force=force, real=real)


def _not_exact(exact, target, what, notes):
    if exact:
        raise ValueError(f"target {target!r} cannot represent {what} (exact=True)")
    notes.append(f"not representable: {what}")


def _ms(value, name, target, exact, notes):
    """``value`` [s] rounded to TIME's 1 ms, with a note (or, exact, a ValueError) where it changes."""
    rounded = round(value / _MS) * _MS
    if not math.isclose(rounded, value, rel_tol=1e-9, abs_tol=1e-12):
        _not_exact(exact, target, f"{name} = {value * 1e3:.6g} ms, rounded to {rounded * 1e3:.0f} ms "
                                  f"{_TIME_ROUNDING}", notes)
    return rounded


def resample_pid(pid, Ts):
    """The PID re-discretised for the sample time ``Ts`` as MATLAB's ``d2d`` does by default ('zoh').

    The zero-order-hold resampling of C(z) (:func:`ehatools.loopcheck.resample`) acts on each
    state: the Forward-Euler integrator ``Ki T/(z - 1)`` becomes ``Ki Ts/(z - 1)`` exactly (Ki is
    kept), and the Forward-Euler filter's pole ``a = 1 - N T`` becomes ``a^(Ts/T)``, which is a
    Forward-Euler filter at Ts with ``N' = (1 - a^(Ts/T))/Ts`` and ``Kd' = N Kd/N'`` (its direct
    term N Kd kept).  A pole at z <= 0 (the backward difference, or ``N T >= 1``) has no ZOH
    equivalent: those derivatives keep Kd and N at the new Ts, and the note says so.

    Parameters
    ----------
    pid : PID
        The design at its Ts [s].
    Ts : float
        The new sample time [s].

    Returns
    -------
    PID
        The controller at ``Ts`` (``pid`` itself at its own Ts); Kp, Ki, limits and weights kept.
    str or None
        What was done, for the export's notes; None at the same Ts.

    Raises
    ------
    ValueError
        A filter kept at a ``Ts`` where ``N Ts >= 2`` (unstable).
    """
    Ts = positive_ts(Ts, "cycle")
    if math.isclose(Ts, pid.Ts, rel_tol=1e-12):
        return pid, None
    head = f"re-discretised for the cycle {Ts:g} s (the record's Ts = {pid.Ts:g} s) as MATLAB d2d 'zoh': Ki kept"
    kd, n = pid.Kd, pid.N
    if pid.derivative == "filtered" and pid.Kd != 0:
        a = 1.0 - pid.N * pid.Ts
        if a > 0:
            n = (1.0 - a ** (Ts / pid.Ts)) / Ts
            kd = pid.N * pid.Kd / n
            note = f"{head}, the filter pole {a:.6g} -> {a ** (Ts / pid.Ts):.6g}: N = {n:.6g} 1/s, Kd = {kd:.6g}"
        else:
            if not pid.N * Ts < 2:
                raise ValueError(f"cycle {Ts:g} s cannot run the filtered derivative N = {pid.N:g} 1/s (N h = "
                                 f"{pid.N * Ts:g} >= 2: the Forward-Euler filter is unstable; its pole 1 - N T = "
                                 f"{a:g} at the design's T has no zero-order-hold equivalent to resample)")
            note = (f"{head}; the filter pole 1 - N Ts = {a:.6g} <= 0 has no zero-order-hold equivalent: Kd and N "
                    f"kept")
    elif pid.derivative == "backward" and pid.Kd != 0:
        note = f"{head}; the backward difference (pole z = 0) has no zero-order-hold equivalent: Kd kept"
    else:
        note = head
    return PID(pid.Kp, pid.Ki, kd, Ts, pid.derivative, n, pid.u_limits, b=pid.b, c=pid.c), note


def export_pid(controller, target, io=None, cycle=None, exact=False, position_unit="cm",
               command_unit="V") -> Export:
    """Convert the package's PID for ``target``, in the block's units and at its cycle.

    Parameters
    ----------
    controller : PID
        The design (gains [command unit per position unit], Ts [s] the record's).
    target : str
        One of :data:`TARGETS`:

        ``matlab_pid``, ``matlab_pid2``
            MATLAB ``pid``/``pid2``: Kp + Ki IF(z) + Kd/(Tf + DF(z)); IFormula ForwardEuler,
            DFormula ForwardEuler (filtered, Tf = 1/N) or BackwardEuler (backward, Tf = 0).
            A 2-DOF controller on ``matlab_pid`` is given as ``pid2``.
        ``matlab_pidstd``, ``matlab_pidstd2``
            MATLAB ``pidstd``/``pidstd2``: Kp (1 + IF(z)/Ti + Td/(Td/N + DF(z))), Ti = Kp/Ki,
            Td = Kd/Kp, N = Td/Tf (Inf for the backward derivative).
        ``siemens_pid_compact``
            PID_Compact (:class:`ehatools.targets.PIDCompactLaw`): Gain, Ti, Td, TdFiltRatio
            a = 1/N (pidstd's N), PWeighting b, DWeighting c, Cycle >= 1 ms.
        ``beckhoff_fb_ctrl_pid``
            FB_CTRL_PID (:class:`ehatools.targets.FBCtrlPIDLaw`), trapezoidal: fKp = Kp - Ki h/2,
            tTn = fKp/Ki, tTv = Kd/fKp, tTd = 1/N - h/2 (backward: h/2), which make its Tustin law
            the design's; times at 1 ms resolution.
        ``codesys_pid_fixcycle``
            PID_FIXCYCLE (:class:`ehatools.targets.PIDFixCycleLaw`): KP, TN = Kp/Ki, TV = Kd/Kp,
            CYCLE; no derivative filter.
        ``c``, ``st``
            The generated code (:mod:`ehatools.codegen`): the package's law itself.
    io : IOScaling or dict, optional
        The sensor and output spans (:class:`IOScaling`); None: the block works in the design's
        units.
    cycle : float, optional
        The block's cycle h [s]; default the controller's Ts.  The design is re-discretised for it
        as MATLAB's ``d2d`` does by default, with a zero-order hold (:func:`resample_pid`; the model
        of the loop check likewise, :func:`ehatools.loopcheck.resample`).
    exact : bool
        Raise where the target cannot represent the design exactly (a discretisation, a filter,
        a weight, a TIME rounding); False (default) converts as closely as it can and says so in
        ``notes``.
    position_unit, command_unit : str
        The design's units (the record's), for the table.

    Returns
    -------
    Export

    Raises
    ------
    ValueError
        An unknown target; a cycle the target cannot run (Siemens below 1 ms, Beckhoff not whole
        milliseconds) or with N h >= 2; a non-positive span; Kp = 0 for a standard-form target;
        with ``exact``, any feature the target cannot represent (named).
    """
    if target not in TARGETS:
        raise ValueError(f"unknown target {target!r}; one of {', '.join(TARGETS)}")
    if not isinstance(controller, PID):
        raise ValueError(f"controller must be an ehatools.PID, got {type(controller).__name__}")
    io = IOScaling.from_dict(io)
    h = controller.Ts if cycle is None else positive_ts(cycle, "cycle")
    notes = []
    design, note = resample_pid(controller, h)
    if note:
        notes.append(note)
    p = design
    g = io.output_gain / io.pv_gain
    kp, ki, kd = p.Kp * g, p.Ki * g, p.Kd * g
    limits = None if p.u_limits is None else tuple(io.output_gain * v for v in p.u_limits)
    block = PID(kp, ki, kd, h, p.derivative, p.N, limits, b=p.b, c=p.c)
    pv_u = io.pv_unit or (position_unit if io.sensor is None else "PV unit")      # a span without a name
    out_u = io.output_unit or (command_unit if io.output is None else "output unit")
    units = (position_unit, command_unit, pv_u, out_u)
    gain_u, int_u, der_u = f"{out_u}/{pv_u}", f"{out_u}/({pv_u} s)", f"{out_u} s/{pv_u}"
    if io.output_offset != 0 and target != "codesys_pid_fixcycle":
        notes.append(f"the output span has an offset of {io.output_offset:g} {out_u} at zero command: the output "
                     f"channel's scaling must add it (the parameters below are offset-free)")
    filtered = p.derivative == "filtered" and p.Kd != 0
    par = []
    law, law_offset, is_exact = PackageLaw(block), 0.0, True
    lim_par = [] if limits is None else [("lower output limit", limits[0]), ("upper output limit", limits[1])]

    if target.startswith("matlab_"):
        std = "std" in target
        two = target.endswith("2") or p.two_dof
        if p.two_dof and not target.endswith("2"):
            notes.append(f"set-point weights b = {p.b:g}, c = {p.c:g}: given for MATLAB {'pidstd2' if std else 'pid2'}")
        dformula = "ForwardEuler" if p.derivative == "filtered" else "BackwardEuler"
        if std:
            if kp == 0:
                raise ValueError(f"target {target!r}: the standard form needs Kp != 0, got Kp = {kp:g}")
            n_std = kd * p.N / kp if p.derivative == "filtered" else math.inf
            par += [Parameter("Kp", kp, gain_u, "proportional gain"),
                    Parameter("Ti", kp / ki if ki != 0 else math.inf, "s", "integrator time"),
                    Parameter("Td", kd / kp, "s", "derivative time"),
                    Parameter("N", n_std, "-", "derivative filter divisor (Inf: no filter)")]
        else:
            par += [Parameter("Kp", kp, gain_u, "proportional gain"), Parameter("Ki", ki, int_u, "integrator gain"),
                    Parameter("Kd", kd, der_u, "derivative gain"),
                    Parameter("Tf", 1.0 / p.N if p.derivative == "filtered" else 0.0, "s", "derivative filter time")]
        if two:
            par += [Parameter("b", p.b, "-", "setpoint weight on proportional term"),
                    Parameter("c", p.c, "-", "setpoint weight on derivative term")]
        par += [Parameter("Ts", h, "s", "sample time"), Parameter("IFormula", "ForwardEuler", "-", "integrator formula"),
                Parameter("DFormula", dformula, "-", "derivative filter formula")]
        if limits is not None:
            notes.append(f"limits {limits[0]:g}..{limits[1]:g} {out_u} with clamping: the Simulink PID Controller "
                         f"block's output saturation and anti-windup method 'clamping' (a pid object has none)")
    elif target in ("c", "st"):
        par += [Parameter("Kp", kp, gain_u, "proportional gain"), Parameter("Ki", ki, int_u, "integral gain"),
                Parameter("Kd", kd, der_u, "derivative gain"), Parameter("Ts", h, "s", "call period")]
        if p.derivative == "filtered":
            par.append(Parameter("N", p.N, "1/s", "Forward-Euler derivative filter coefficient"))
        par += [Parameter(n, v, out_u, n) for n, v in lim_par]
        if p.two_dof:
            par += [Parameter("b", p.b, "-", "proportional set-point weight"),
                    Parameter("c", p.c, "-", "derivative set-point weight")]
        notes.append("the generated code takes r and y in the PV unit and returns the output in the output unit; "
                     "call it every Ts")
    else:
        if kp <= 0:
            raise ValueError(f"target {target!r}: the standard form needs Kp > 0, got Kp = {kp:g}")
        if target == "siemens_pid_compact":
            if h < _SIEMENS_MIN_CYCLE:
                raise ValueError(f"target {target!r} cannot run a cycle of {h:g} s: its cyclic interrupt OB runs "
                                 f"every 1 ms at the shortest")
            for name, w in (("b", p.b), ("c", p.c)):
                if w > 1:
                    _not_exact(exact, target, f"set-point weight {name} = {w:g} > 1 (PID_Compact takes 0.0-1.0)",
                               notes)
            b, c = min(p.b, 1.0), min(p.c, 1.0)
            ti = kp / ki if ki != 0 else 0.0
            td = kd / kp
            a = kp / (kd * p.N) if filtered else 0.0
            if filtered:
                _not_exact(exact, target, "the Forward-Euler derivative filter (PID_Compact's discretisation is "
                                          "not published; assumed: backward Euler, a = 1/N)", notes)
            if out_u != "%" or (limits is not None and (limits[0] < -100 or limits[1] > 100)):
                notes.append("PID_Compact's Output is in % (-100..100; Output_PER: +-27648): give io an output "
                             "span onto %")
            par += [Parameter("Retain.CtrlParams.Gain", kp, gain_u, "active proportional gain"),
                    Parameter("Retain.CtrlParams.Ti", ti, "s", "active integral action time (0: off)"),
                    Parameter("Retain.CtrlParams.Td", td, "s", "active derivative action time (0: off)"),
                    Parameter("Retain.CtrlParams.TdFiltRatio", a, "-", "active derivative delay coefficient a"),
                    Parameter("Retain.CtrlParams.PWeighting", b, "-", "active proportional action weighting"),
                    Parameter("Retain.CtrlParams.DWeighting", c, "-", "active derivative action weighting"),
                    Parameter("Retain.CtrlParams.Cycle", h, "s", "active sampling time of the PID algorithm")]
            par += [Parameter(f"Config.Output{'Lower' if 'lower' in n else 'Upper'}Limit", v, out_u, n)
                    for n, v in lim_par]
            notes.append("PID_Compact computes in REAL (binary32)")
            law = PIDCompactLaw(kp, ti, td, a, b, c, h, limits, real32=True)
            is_exact = not filtered and p.b <= 1 and p.c <= 1
        elif target == "beckhoff_fb_ctrl_pid":
            if h < _MS or not math.isclose(round(h / _MS) * _MS, h, rel_tol=1e-9):
                raise ValueError(f"target {target!r} cannot run a cycle of {h:g} s: tCtrlCycleTime is a TIME of "
                                 f"whole milliseconds (>= 1 ms)")
            if p.two_dof:
                _not_exact(exact, target, f"set-point weights b = {p.b:g}, c = {p.c:g} (FB_CTRL_PID acts on "
                                          f"e = w - x; given as b = c = 1)", notes)
            fkp = kp - ki * h / 2
            if fkp <= 0:
                raise ValueError(f"target {target!r}: fKp = Kp - Ki h/2 = {fkp:g} <= 0: the trapezoidal "
                                 f"integrator's direct term exceeds Kp at this cycle")
            tn = _ms(fkp / ki, "tTn", target, exact, notes) if ki != 0 else 0.0
            tv = _ms(kd / fkp, "tTv", target, exact, notes) if kd != 0 else 0.0
            td = _ms(1.0 / p.N - h / 2 if filtered else h / 2, "tTd", target, exact, notes) if kd != 0 else 0.0
            if kd != 0 and td == 0:
                notes.append("tTd rounds to 0 ms: the trapezoidal derivative's pole is at z = -1 (it rings at "
                             "the Nyquist frequency)")
            par += [Parameter("stParams.tCtrlCycleTime", h, "s (TIME)", "controller cycle time"),
                    Parameter("stParams.tTaskCycleTime", h, "s (TIME)", "task cycle time (called every cycle)"),
                    Parameter("stParams.fKp", fkp, gain_u, "proportional gain (Kp - Ki h/2)"),
                    Parameter("stParams.tTn", tn, "s (TIME)", "integral action time (0: off)"),
                    Parameter("stParams.tTv", tv, "s (TIME)", "derivative action time"),
                    Parameter("stParams.tTd", td, "s (TIME)", "damping time of the derivative part")]
            par += [Parameter(f"stParams.fOut{'Min' if 'lower' in n else 'Max'}Limit", v, out_u, n)
                    for n, v in lim_par]
            notes.append("FB_CTRL_PID discretises with the trapezoidal rule: fKp is Kp less the integrator's "
                         "direct term Ki h/2, and tTd = 1/N - h/2 (backward: h/2) gives the design's derivative")
            law = FBCtrlPIDLaw(fkp, tn, tv, td, h, limits)
            is_exact = not p.two_dof and not any(_TIME_ROUNDING in n for n in notes)
        else:   # codesys_pid_fixcycle
            if filtered:
                _not_exact(exact, target, f"the derivative filter N = {p.N:g} 1/s (PID_FIXCYCLE has none)", notes)
            if p.two_dof:
                _not_exact(exact, target, f"set-point weights b = {p.b:g}, c = {p.c:g} (PID_FIXCYCLE acts on "
                                          f"e = SET_POINT - ACTUAL)", notes)
            if ki == 0:
                notes.append("Ki = 0: TN is set to the largest REAL (no integral action)")
            tn = kp / ki if ki != 0 else _REAL_MAX
            par += [Parameter("KP", kp, gain_u, "proportionality constant P"),
                    Parameter("TN", tn, "s", "reset time I"),
                    Parameter("TV", kd / kp, "s", "rate time, derivative time D"),
                    Parameter("CYCLE", h, "s", "time between two calls"),
                    Parameter("Y_OFFSET", io.output_offset, out_u, "offset for manipulated variable")]
            par += [Parameter("Y_MIN" if "lower" in n else "Y_MAX", v + io.output_offset, out_u, n)
                    for n, v in lim_par]
            notes.append("PID_FIXCYCLE computes in REAL (binary32); its discretisation is not published: assumed "
                         "rectangle integral and backward-difference derivative")
            law_offset = io.output_offset
            lim = None if limits is None else (limits[0] + law_offset, limits[1] + law_offset)
            law = PIDFixCycleLaw(kp, tn, kd / kp, h, lim, law_offset, real32=True)
            is_exact = not filtered and not p.two_dof
    return Export(target=target, parameters=tuple(par), notes=tuple(notes), exact=is_exact, design=design,
                  block=block, law=law, law_offset=law_offset, io=io, cycle=h, units=units, measurement_range=io.pv_range)


def _controller_from_toml(cfg, where):
    try:
        gains = cfg["gains"]
        return PID(float(gains["Kp"]), float(gains["Ki"]), float(gains["Kd"]), float(cfg["Ts"]),
                   cfg.get("derivative", "backward"), cfg.get("N"),
                   tuple(cfg["u_limits"]) if cfg.get("u_limits") is not None else None,
                   b=float(cfg.get("b", 1.0)), c=float(cfg.get("c", 1.0)))
    except KeyError as exc:
        raise ValueError(f"{where}: missing {exc.args[0]!r} (need Ts and [gains] Kp, Ki, Kd)") from None


def main(argv=None):
    """``ehatools-export``: convert the PID of a TOML file, print its table and write the code.

    The TOML file holds ``Ts`` [s], ``derivative``, ``N`` [1/s], ``u_limits`` [command unit],
    ``b``, ``c``, ``position_unit``, ``command_unit``, ``target``, ``cycle`` [s], a ``[gains]``
    table (Kp, Ki, Kd) and an ``[io]`` table (:class:`IOScaling`'s keys)::

        Ts = 0.05
        target = "siemens_pid_compact"
        u_limits = [-10.0, 10.0]
        [gains]
        Kp = 0.968
        Ki = 0.04
        Kd = 0.0091
        [io]
        sensor = [0.0, 30.0, 0.0, 300.0]
        pv_unit = "mm"
        output = [-10.0, 10.0, -100.0, 100.0]
        output_unit = "%"

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default: ``sys.argv[1:]``): ``FILE.toml``, ``--target``, ``--cycle``,
        ``--exact``, ``--out FOLDER``, ``--name``, ``--force``.

    Returns
    -------
    int
        The exit status: 0, or 2 after an error (printed, naming the problem).
    """
    import tomllib

    ap = argparse.ArgumentParser(prog="ehatools-export", description=main.__doc__.split("\n")[0])
    ap.add_argument("toml", help="the gains, Ts and io")
    ap.add_argument("--target", choices=TARGETS, help="overrides the file's target")
    ap.add_argument("--cycle", type=float, help="the block's cycle [s] (default: the file's, else Ts)")
    ap.add_argument("--exact", action="store_true", help="fail where the target cannot represent the design")
    ap.add_argument("--out", help="folder for the C and ST code (not written without it)")
    ap.add_argument("--name", default="eha_pid", help="the code's name (C prefix, ST function block)")
    ap.add_argument("--force", action="store_true", help="overwrite existing code files")
    args = ap.parse_args(argv)
    try:
        with open(args.toml, "rb") as f:
            cfg = tomllib.load(f)
        pid = _controller_from_toml(cfg, args.toml)
        target = args.target or cfg.get("target", "c")
        ex = export_pid(pid, target, io=cfg.get("io"), cycle=args.cycle or cfg.get("cycle"), exact=args.exact,
                        position_unit=cfg.get("position_unit", "cm"), command_unit=cfg.get("command_unit", "V"))
        print(ex.text())
        if args.out:
            code = ex.write_code(args.out, name=args.name, force=args.force)
            print(f"wrote {', '.join(code.files)} to {args.out}")
    except (ValueError, OSError, tomllib.TOMLDecodeError) as exc:
        print(f"ehatools-export: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
