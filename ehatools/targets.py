"""The documented discrete laws of the PID blocks that rigs run, as simulators.

Each law steps one controller: ``step(r, y)`` takes the set point and the process value in the
block's own units and returns its output in the block's output unit.  Where a manual gives only
the continuous law, the discretisation assumed here is named in the class docstring; every
integrator is conditional (clamping: it does not integrate while the output is limited and the
error drives it further), which is how the manuals describe their anti-windup.

:class:`PackageLaw` is the package's own law (:class:`ehatools.pid.PIDBank`): MATLAB's ``pid``,
``pidstd``, ``pid2``, ``pidstd2`` with the formulas the export chooses, and the generated C and ST.
The laws take ``real32=True`` to store states and output in binary32, as PLC blocks computing in
REAL do (the arithmetic in between stays binary64: an approximation of REAL arithmetic).
"""

from __future__ import annotations

import numpy as np

__all__ = ["PackageLaw", "PIDCompactLaw", "FBCtrlPIDLaw", "PIDFixCycleLaw"]


def _store(value, real32):
    return float(np.float32(value)) if real32 else float(value)


def _limit(v, limits):
    if limits is None:
        return v, False, False
    lo, hi = limits
    return min(max(v, lo), hi), v > hi, v < lo


class PackageLaw:
    """The package's PID law (:class:`ehatools.pid.PIDBank`) for one controller.

    Parameters
    ----------
    pid : PID
        The controller, gains in the block's units [output unit per PV unit].
    real32 : bool
        Store states and output in binary32.
    """

    def __init__(self, pid, real32=False):
        self.pid = pid
        self.Ts = pid.Ts
        self.real32 = real32
        self.reset()

    def reset(self):
        """Zero the states."""
        self.bank = self.pid.bank()

    def step(self, r, y):
        """One sample.

        Parameters
        ----------
        r, y : float
            Set point and process value [PV unit].

        Returns
        -------
        float
            Output [output unit].
        """
        u = self.bank.step(np.array([r - y]), np.array([r]) if self.pid.two_dof else None)[0]
        if self.real32:
            self.bank.x_i = self.bank.x_i.astype(np.float32).astype(float)
            self.bank.x_d = self.bank.x_d.astype(np.float32).astype(float)
        return _store(u, self.real32)


class _BlockLaw:
    """What every target block's law holds beside its parameters: its cycle [s], its output limits
    [output unit] (None: none) and its arithmetic (binary32 or not); its states start at zero."""

    def __init__(self, cycle, limits, real32):
        self.Ts = cycle
        self.limits = limits
        self.real32 = real32
        self.reset()


class PIDCompactLaw(_BlockLaw):
    """Siemens PID_Compact: a PIDT1 with anti-windup and set-point weights.

    The law of the S7-1200/S7-1500 PID control function manual (A5E35300227), with ``w`` the set
    point and ``x`` the process value::

        y = Kp [ (b w - x) + 1/(TI s) (w - x) + TD s/(a TD s + 1) (c w - x) ]

    (Retain.CtrlParams.Gain, Ti, Td, TdFiltRatio a, PWeighting b, DWeighting c; Ti = 0 or Td = 0
    switch the part off; the algorithm runs every CtrlParams.Cycle seconds).  The manual does not
    publish the discretisation.  Assumed here: the integral by the rectangle rule
    ``I += Kp h/TI (w - x)`` after the output, and the derivative filter by backward Euler,
    which for a = 0 is the one-cycle difference the manual describes ("the derivative action is
    effective for one cycle only").

    Parameters
    ----------
    gain : float
        Kp [output unit per PV unit].
    ti, td : float
        Integral and derivative action times [s] (0: the part is off).
    a : float
        Derivative delay coefficient TdFiltRatio [-] (derivative delay = a TD).
    b, c : float
        Proportional and derivative set-point weights [-], 0 to 1.
    cycle : float
        Sampling time of the algorithm [s].
    limits : (float, float), optional
        OutputLowerLimit, OutputUpperLimit [output unit].
    real32 : bool
        Store states and output in binary32 (REAL).
    """

    def __init__(self, gain, ti, td, a, b, c, cycle, limits=None, real32=False):
        self.gain, self.ti, self.td, self.a, self.b, self.c = gain, ti, td, a, b, c
        super().__init__(cycle, limits, real32)

    def reset(self):
        """Zero the states."""
        self.i, self.d, self.ed_last = 0.0, 0.0, 0.0

    def step(self, r, y):
        """One sample.

        Parameters
        ----------
        r, y : float
            Set point w and process value x [PV unit].

        Returns
        -------
        float
            Output [output unit].
        """
        h, e, ed = self.Ts, r - y, self.c * r - y
        if self.td > 0:
            tf = self.a * self.td
            self.d = _store((tf * self.d + self.gain * self.td * (ed - self.ed_last)) / (tf + h), self.real32)
        self.ed_last = ed
        v = self.gain * (self.b * r - y) + self.i + self.d
        u, high, low = _limit(v, self.limits)
        di = self.gain * h / self.ti * e if self.ti > 0 else 0.0
        if not ((high and di > 0) or (low and di < 0)):
            self.i = _store(self.i + di, self.real32)
        return _store(u, self.real32)


class FBCtrlPIDLaw(_BlockLaw):
    """Beckhoff TwinCAT FB_CTRL_PID (Tc2_ControllerToolbox), discretised with the trapezoidal rule.

    The transfer function of the Infosys page of FB_CTRL_PID::

        G(s) = Kp ( 1 + 1/(Tn s) + Tv s/(1 + Td s) )

    with fKp, tTn (integral action time), tTv (derivative action time) and tTd (the derivative
    part's damping time, not a derivative time), all times of type TIME (1 ms resolution); tTn = 0
    switches the integral off.  Infosys ("General operating principle" of the ``FB_CTRL_`` blocks)
    states that the toolbox's continuous transfer functions are discretised with the trapezoidal
    rule (Tustin), ``s = 2/h (z - 1)/(z + 1)``.  The anti-reset windup (fOutMinLimit,
    fOutMaxLimit) is modelled as a conditional integrator.

    Parameters
    ----------
    kp : float
        fKp [output unit per PV unit].
    tn, tv, td : float
        tTn, tTv, tTd [s] (as the block holds them: whole milliseconds).
    cycle : float
        tCtrlCycleTime [s].
    limits : (float, float), optional
        fOutMinLimit, fOutMaxLimit [output unit].
    real32 : bool
        Store states and output in binary32 (a toolbox built with FLOAT = REAL).
    """

    def __init__(self, kp, tn, tv, td, cycle, limits=None, real32=False):
        self.kp, self.tn, self.tv, self.td = kp, tn, tv, td
        super().__init__(cycle, limits, real32)

    def reset(self):
        """Zero the states."""
        self.i, self.d, self.e_last = 0.0, 0.0, 0.0

    def step(self, r, y):
        """One sample.

        Parameters
        ----------
        r, y : float
            Set point and actual value [PV unit].

        Returns
        -------
        float
            Output [output unit].
        """
        h, e = self.Ts, r - y
        if self.tv > 0:   # Tustin of Kp Tv s/(1 + Td s): (1 + 2Td/h) d = 2 Kp Tv/h (e - e1) - (1 - 2Td/h) d1
            q = 2.0 * self.td / h
            self.d = _store((2.0 * self.kp * self.tv / h * (e - self.e_last) - (1.0 - q) * self.d) / (1.0 + q),
                            self.real32)
        di = self.kp * h / (2.0 * self.tn) * (e + self.e_last) if self.tn > 0 else 0.0
        u, high, low = _limit(self.kp * e + self.i + di + self.d, self.limits)
        if (high and di > 0) or (low and di < 0):       # anti-reset windup: the integral holds
            u = _limit(self.kp * e + self.i + self.d, self.limits)[0]
        else:
            self.i = _store(self.i + di, self.real32)
        self.e_last = e
        return _store(u, self.real32)


class PIDFixCycleLaw(_BlockLaw):
    """CODESYS Util PID_FIXCYCLE: Y = KP (e + 1/TN ∫e dt + TV de/dt) + Y_OFFSET, cycle CYCLE [s].

    The law and parameters of the CODESYS Util library documentation (PID, PID_FIXCYCLE: KP, TN
    "reset time" [s], TV "rate time" [s], Y_OFFSET, Y_MIN, Y_MAX, CYCLE as REAL seconds).  It has
    no derivative filter.  Assumed here: the integral by the rectangle rule after the output,
    the derivative by the backward difference ``TV (e - e1)/CYCLE``, and the integrator stopped
    while the output is limited (LIMITS_ACTIVE).

    Parameters
    ----------
    kp : float
        KP [output unit per PV unit].
    tn, tv : float
        TN, TV [s].
    cycle : float
        CYCLE [s].
    limits : (float, float), optional
        Y_MIN, Y_MAX [output unit].
    y_offset : float
        Y_OFFSET [output unit].
    real32 : bool
        Store states and output in binary32 (REAL).
    """

    def __init__(self, kp, tn, tv, cycle, limits=None, y_offset=0.0, real32=False):
        self.kp, self.tn, self.tv = kp, tn, tv
        self.y_offset = y_offset
        super().__init__(cycle, limits, real32)

    def reset(self):
        """Zero the states."""
        self.i, self.e_last = 0.0, 0.0

    def step(self, r, y):
        """One sample.

        Parameters
        ----------
        r, y : float
            SET_POINT and ACTUAL [PV unit].

        Returns
        -------
        float
            Y [output unit].
        """
        h, e = self.Ts, r - y
        v = self.kp * (e + self.i + self.tv * (e - self.e_last) / h) + self.y_offset
        u, high, low = _limit(v, self.limits)
        di = h / self.tn * e
        if not ((high and di > 0) or (low and di < 0)):
            self.i = _store(self.i + di, self.real32)
        self.e_last = e
        return _store(u, self.real32)

