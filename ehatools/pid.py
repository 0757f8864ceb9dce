"""Discrete PID controller in Simulink's parallel form (the loop of the paper's Fig. 8).

:class:`PID` is one controller (``to_tf`` gives C(z), ``to_tf2`` the two-degree-of-freedom pair;
the derivative forms, set-point weights and units are in its Notes); :class:`PIDBank` is the
vectorised law for many gain sets at once, with anti-windup.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._checks import check_finite, is_finite_real, positive_ts, real_array

__all__ = ["PID", "PIDBank"]

_DERIVATIVES = ("backward", "filtered")


def _check_common(Ts, derivative, N, u_limits):
    positive_ts(Ts)
    if derivative not in _DERIVATIVES:
        raise ValueError(f"derivative must be one of {_DERIVATIVES}, got {derivative!r}")
    if derivative == "filtered":
        if N is None or not np.isfinite(N):
            raise ValueError("derivative='filtered' needs a finite filter coefficient N [1/s]")
        if not (0 < N * Ts < 2):
            raise ValueError(
                f"filtered derivative: need 0 < N*Ts < 2 for a stable filter (pole 1 - N*Ts), "
                f"got N={N}, Ts={Ts}, N*Ts={N * Ts:g}")
    elif N is not None:
        raise ValueError("N is only used with derivative='filtered'")
    if u_limits is not None:
        lo, hi = (float(v) for v in u_limits)
        if not lo < hi:
            raise ValueError(f"u_limits must be (lo, hi) with lo < hi [V], got {u_limits!r}")
        return (lo, hi)
    return None


def _check_weights(b, c):
    """The set-point weights (b, c) as floats: finite and non-negative."""
    out = []
    for name, w in (("b", b), ("c", c)):
        if not is_finite_real(w) or float(w) < 0:
            raise ValueError(f"set-point weight {name} must be a finite number >= 0 (1: the error, 0: the "
                             f"measurement only), got {w!r}")
        out.append(float(w))
    return tuple(out)


def _derivative_coefficients(kd, Ts, derivative, N):
    """(a_d, b_d, c_d, d_d) of the derivative state, elementwise in ``kd``."""
    kd = np.asarray(kd, dtype=float)
    if derivative == "backward":
        # x_d(k) = e(k-1):  Kd (e(k) - x_d)/Ts
        return 0.0, np.ones_like(kd), -kd / Ts, kd / Ts
    # Simulink Forward-Euler filter: x_d = x_f
    return 1.0 - N * Ts, Ts * N * kd, np.full_like(kd, -N), N * kd


@dataclass(frozen=True)
class PID:
    """One discrete parallel PID controller.

    Parameters
    ----------
    Kp : float
        Proportional gain [command unit per position unit, e.g. V/cm].
    Ki : float
        Integral gain [V/(cm s)]; Forward-Euler integrator ``Ki*Ts/(z-1)``.
    Kd : float
        Derivative gain [V s/cm].
    Ts : float
        Sampling time [s].
    derivative : {"backward", "filtered"}
        Derivative discretisation (see Notes).
    N : float, optional
        Derivative filter coefficient [1/s], only for ``"filtered"``; needs ``0 < N*Ts < 2``.
    u_limits : (float, float), optional
        Command saturation (lo, hi) [V], with clamping anti-windup in :class:`PIDBank`.
        Not part of :meth:`to_tf` (which is the linear controller).
    b, c : float
        Set-point weights [-] of the proportional and the derivative term (MATLAB ``pid2``,
        Siemens PID_Compact's b and c): the proportional term acts on ``b*r - y``, the derivative
        on ``c*r - y``, the integral on ``r - y``.  ``b = c = 1`` (default) is the PID on the
        error; ``c = 0`` is the derivative on the measurement.  Both finite and >= 0.

    Notes
    -----
    The controller sits in the forward path of a unity-feedback loop (the paper's Fig. 8),
    ``u = C(z) e`` with ``e = r - y``.  Parallel form with a Forward-Euler integrator
    (Simulink's default)::

        C(z) = Kp + Ki*Ts/(z - 1) + D(z)

    and one of two derivative terms:

    ``derivative="backward"`` (default)
        ``D(z) = Kd*(z - 1)/(Ts*z)``, the backward difference ``Kd*(e(k) - e(k-1))/Ts``.  This
        is the default because Simulink's filtered derivative with its often-quoted ``N = 100``
        has its filter pole at ``z = 1 - N*Ts = -4`` for the paper's ``Ts = 0.05 s``: an
        *unstable* controller.  The backward difference is the ``N -> infinity`` limit of the
        Backward-Euler filter and is always stable.
    ``derivative="filtered"``
        Simulink's Forward-Euler filtered derivative ``D(z) = Kd*N/(1 + N*Ts/(z - 1))`` with
        filter coefficient ``N`` [1/s]; it requires ``0 < N*Ts < 2`` (filter pole ``1 - N*Ts``
        inside the unit circle), otherwise :class:`ValueError`.

    Both derivative variants are a first-order state ``x_d`` with
    ``x_d(k+1) = a_d*x_d(k) + b_d*e(k)`` and output contribution ``c_d*x_d(k)``, so a single
    kernel (:class:`PIDBank`) serves every gain set, the linear batch simulation
    (:mod:`ehatools.closedloop`) and the loop on the nonlinear emulator (:mod:`ehatools.emulated_loop`).  For the
    filtered form this is exactly the Simulink recursion ``f = N(Kd e - x_f);
    u = Kp e + x_i + f; x_i += Ki Ts e; x_f += Ts f``.

    Units: with the error in the plant's position unit (e.g. [cm]) and the command in [V], Kp
    is [V/cm], Ki [V/(cm s)], Kd [V s/cm], Ts [s], N [1/s].

    **Two degrees of freedom** (set-point weights ``b``, ``c``; MATLAB ``pid2``)::

        u = Kp (b r - y) + Ki Ts/(z - 1) (r - y) + D(z) (c r - y) = Cr(z) r - C(z) y

    with ``Cr(z) = b Kp + Ki Ts/(z - 1) + c D(z)``.  The feedback part ``C(z)`` (:meth:`to_tf`)
    is the 1-DOF controller, so the weights leave the loop's poles and margins unchanged; they
    shape the response to the reference, ``y/r = P Cr/(1 + P C)``.  :meth:`to_tf2` gives
    ``[Cr, -C]`` as MATLAB's ``tf(pid2(...))`` does (inputs r and y).
    """

    Kp: float
    Ki: float
    Kd: float
    Ts: float
    derivative: str = "backward"
    N: float | None = None
    u_limits: tuple | None = None
    b: float = 1.0
    c: float = 1.0

    def __post_init__(self):
        for name in ("Kp", "Ki", "Kd"):
            if not is_finite_real(getattr(self, name)):
                raise ValueError(f"PID gain {name} must be a finite number, got {getattr(self, name)!r}")
        lim = _check_common(self.Ts, self.derivative, self.N, self.u_limits)
        object.__setattr__(self, "u_limits", lim)
        b, c = _check_weights(self.b, self.c)
        object.__setattr__(self, "b", b)
        object.__setattr__(self, "c", c)

    @property
    def two_dof(self) -> bool:
        """Whether a set-point weight differs from 1 (the law then needs r as well as e)."""
        return self.b != 1.0 or self.c != 1.0

    def to_tf(self):
        """The linear controller C(z) as a ``control.TransferFunction`` with ``dt = Ts`` [s].

        Returns
        -------
        control.TransferFunction
            ``Kp + Ki Ts/(z-1) + D(z)`` (saturation is not included).
        """
        import control as ct

        a, b, c, d = _derivative_coefficients(self.Kd, self.Ts, self.derivative, self.N)
        integ = ct.tf([self.Ki * self.Ts], [1, -1], self.Ts)
        deriv = ct.tf([float(d), float(c * b - d * a)], [1, -a], self.Ts)  # d + c b/(z - a)
        return integ + deriv + self.Kp

    def to_tf2(self):
        """The two-degree-of-freedom controller ``u = Cr(z) r - C(z) y`` as a 1x2 transfer function.

        Returns
        -------
        control.TransferFunction
            Inputs ``(r, y)`` [position unit], output ``u`` [command unit], ``dt = Ts`` [s]:
            ``[Cr(z), -C(z)]`` with ``Cr = b Kp + Ki Ts/(z-1) + c D(z)`` and ``C`` = :meth:`to_tf`,
            the order of MATLAB's ``tf(pid2(...))``.  For ``b = c = 1`` both entries are ``C``
            up to the sign.
        """
        import control as ct

        num, den = self.bank().reference_polynomials()
        cr = ct.tf(num[0], den, self.Ts)
        cy = self.to_tf()
        return ct.tf([[list(cr.num[0][0]), list(-cy.num[0][0])]], [[list(cr.den[0][0]), list(cy.den[0][0])]],
                     self.Ts, inputs=["r", "y"], outputs=["u"])

    def bank(self) -> "PIDBank":
        """A one-row :class:`PIDBank` with this controller's settings.

        Returns
        -------
        PIDBank
            ``n = 1`` bank with gains ``[[Kp [V/cm], Ki [V/(cm s)], Kd [V s/cm]]]``, the same
            ``Ts`` [s], derivative form, ``N`` [1/s], ``u_limits`` [V] and set-point weights
            ``b``, ``c`` [-]; zero states.
        """
        return PIDBank([[self.Kp, self.Ki, self.Kd]], self.Ts, self.derivative, self.N, self.u_limits,
                       b=self.b, c=self.c)


class PIDBank:
    """Vectorised discrete PID law for ``n`` gain sets at once.

    Parameters
    ----------
    gains : array_like, shape (n, 3)
        Rows of (Kp [V/cm], Ki [V/(cm s)], Kd [V s/cm]).
    Ts : float
        Sampling time [s].
    derivative : {"backward", "filtered"}
        Derivative discretisation (see :class:`PID`).
    N : float, optional
        Filter coefficient [1/s] for ``"filtered"`` (``0 < N*Ts < 2``).
    u_limits : (float, float), optional
        Command limits (lo, hi) [V].  The command is clipped, and the
        integrator is CLAMPED (as Simulink's clamping anti-windup): it does not
        integrate in a sample where the unsaturated command lies outside the
        limits and the integrator input ``Ki*e`` has the same sign as the
        excess (i.e. would drive it further into saturation).
    b, c : float
        Set-point weights [-] of the proportional and the derivative term, shared by every gain set
        (see :class:`PID`): settings of the rig's controller, not tuned.  ``b = c = 1`` (default)
        is the PID on the error; otherwise :meth:`step` needs the reference ``r`` too.

    Attributes
    ----------
    gains : numpy.ndarray, shape (n, 3)
    n : int
        Number of gain sets.
    x_i, x_d : numpy.ndarray, shape (n,)
        Integrator state [V] and derivative state ([cm] for "backward": last
        error; [V] for "filtered": filter state).

    Notes
    -----
    The law per sample k, with the error e(k) [cm]::

        v    = Kp e + x_i + c_d x_d + d_d e          # unsaturated command [V]
        u    = clip(v, lo, hi)
        x_i += Ki Ts e      (unless clamped)
        x_d  = a_d x_d + b_d e

    "backward": a_d = 0, b_d = 1, c_d = -Kd/Ts, d_d = Kd/Ts;
    "filtered": a_d = 1 - N Ts, b_d = N Ts Kd, c_d = -N, d_d = N Kd.

    With set-point weights (``b`` or ``c`` not 1) the proportional and derivative terms take
    their own errors, formed from ``e = r - y`` and ``r``::

        e_p  = e - (1 - b) r                          # = b r - y
        e_d  = e - (1 - c) r                          # = c r - y
        v    = Kp e_p + x_i + c_d x_d + d_d e_d
        x_d  = a_d x_d + b_d e_d                      # the integrator still takes e
    """

    def __init__(self, gains, Ts, derivative="backward", N=None, u_limits=None, b=1.0, c=1.0):
        g = np.atleast_2d(real_array(gains, "gains (Kp, Ki, Kd)"))
        if g.ndim != 2 or g.shape[1] != 3:
            raise ValueError(f"gains must have shape (n, 3) (Kp, Ki, Kd), got {np.shape(gains)}")
        check_finite(g, "gains", "row {}", columns=("Kp", "Ki", "Kd"))
        self.u_limits = _check_common(Ts, derivative, N, u_limits)
        self.gains = g
        self.n = g.shape[0]
        self.Ts = float(Ts)
        self.derivative = derivative
        self.N = N
        kp, ki, kd = g.T
        self.a_d, self.b_d, self.c_d, d_d = _derivative_coefficients(kd, self.Ts, derivative, N)
        self.feedthrough = kp + d_d          # direct term of C(z) [V/cm]
        self.kp = kp
        self.d_d = d_d
        self.ki_ts = ki * self.Ts
        self.b, self.c = _check_weights(b, c)
        self.two_dof = self.b != 1.0 or self.c != 1.0
        self.reset()

    def reset(self):
        """Zero the controller states (integrator and derivative)."""
        self.x_i = np.zeros(self.n)
        self.x_d = np.zeros(self.n)

    def step(self, e, r=None):
        """Advance one sample.

        Parameters
        ----------
        e : array_like, shape (n,)
            Error r - y at this sample [cm].
        r : array_like, shape (n,), optional
            Reference at this sample [cm]; needed (and only used) with set-point weights
            (``b`` or ``c`` not 1).

        Returns
        -------
        numpy.ndarray, shape (n,)
            Command u at this sample [V] (saturated if ``u_limits`` is set).

        Raises
        ------
        ValueError
            A bank with set-point weights stepped without ``r``.
        """
        e = np.asarray(e, dtype=float)
        if e.shape != (self.n,):
            e = np.broadcast_to(e, (self.n,))
        if self.two_dof:
            if r is None:
                raise ValueError(f"PIDBank with set-point weights b={self.b:g}, c={self.c:g} needs the "
                                 f"reference: step(e, r)")
            r = np.asarray(r, dtype=float)
            e_p = e - (1.0 - self.b) * r
            e_d = e - (1.0 - self.c) * r
            v = self.kp * e_p + self.x_i + self.c_d * self.x_d + self.d_d * e_d
            self.x_d = self.a_d * self.x_d + self.b_d * e_d
        else:
            v = self.feedthrough * e + self.x_i + self.c_d * self.x_d
            self.x_d = self.a_d * self.x_d + self.b_d * e
        di = self.ki_ts * e
        if self.u_limits is None:
            self.x_i = self.x_i + di
            return v
        lo, hi = self.u_limits
        u = np.clip(v, lo, hi)
        clamp = ((v > hi) & (di > 0)) | ((v < lo) & (di < 0))
        self.x_i = self.x_i + np.where(clamp, 0.0, di)
        return u

    def polynomials(self):
        """C(z) of every gain set as polynomials in z (descending powers), saturation ignored.

        Returns
        -------
        num : numpy.ndarray, shape (n, 3)
            Numerators [V/cm]: ``d(z-1)(z-a_d) + Ki Ts (z-a_d) + c_d b_d (z-1)``
            with ``d`` the direct term ``Kp + d_d``.
        den : numpy.ndarray, shape (3,)
            The common denominator ``(z - 1)(z - a_d)``.
        """
        a = float(self.a_d)
        den = np.array([1.0, -(1.0 + a), a])
        cb = self.c_d * self.b_d
        num = (self.feedthrough[:, None] * den[None, :]
               + self.ki_ts[:, None] * np.array([0.0, 1.0, -a])[None, :]
               + cb[:, None] * np.array([0.0, 1.0, -1.0])[None, :])
        return num, den

    def reference_polynomials(self):
        """The reference path Cr(z) of every gain set (set-point weights b, c), saturation ignored.

        Returns
        -------
        num : numpy.ndarray, shape (n, 3)
            Numerators [V/cm] of ``Cr = b Kp + Ki Ts/(z-1) + c D(z)`` over the common
            denominator: ``(b Kp + c d_d)(z-1)(z-a_d) + Ki Ts (z-a_d) + c c_d b_d (z-1)``.
            Equal to :meth:`polynomials`' for ``b = c = 1``.
        den : numpy.ndarray, shape (3,)
            ``(z - 1)(z - a_d)``, as :meth:`polynomials`.
        """
        if not self.two_dof:
            return self.polynomials()
        a = float(self.a_d)
        den = np.array([1.0, -(1.0 + a), a])
        direct = self.b * self.kp + self.c * self.d_d
        cb = self.c * self.c_d * self.b_d
        num = (direct[:, None] * den[None, :]
               + self.ki_ts[:, None] * np.array([0.0, 1.0, -a])[None, :]
               + cb[:, None] * np.array([0.0, 1.0, -1.0])[None, :])
        return num, den
