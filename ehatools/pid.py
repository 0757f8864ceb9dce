"""Discrete PID controller in Simulink's parallel form (the loop of the paper's Fig. 8).

:class:`PID` is one controller (``to_tf`` gives C(z); the derivative forms and units are in its
Notes); :class:`PIDBank` is the vectorised law for many gain sets at once, with anti-windup.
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
    (:mod:`ehatools.closedloop`) and the nonlinear rig loop (:mod:`ehatools.rig`).  For the
    filtered form this is exactly the Simulink recursion ``f = N(Kd e - x_f);
    u = Kp e + x_i + f; x_i += Ki Ts e; x_f += Ts f``.

    Units: with the error in the plant's position unit (e.g. [cm]) and the command in [V], Kp
    is [V/cm], Ki [V/(cm s)], Kd [V s/cm], Ts [s], N [1/s].
    """

    Kp: float
    Ki: float
    Kd: float
    Ts: float
    derivative: str = "backward"
    N: float | None = None
    u_limits: tuple | None = None

    def __post_init__(self):
        for name in ("Kp", "Ki", "Kd"):
            if not is_finite_real(getattr(self, name)):
                raise ValueError(f"PID gain {name} must be a finite number, got {getattr(self, name)!r}")
        lim = _check_common(self.Ts, self.derivative, self.N, self.u_limits)
        object.__setattr__(self, "u_limits", lim)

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

    def bank(self) -> "PIDBank":
        """A one-row :class:`PIDBank` with this controller's settings.

        Returns
        -------
        PIDBank
            ``n = 1`` bank with gains ``[[Kp [V/cm], Ki [V/(cm s)], Kd [V s/cm]]]``, the same
            ``Ts`` [s], derivative form, ``N`` [1/s] and ``u_limits`` [V]; zero states.
        """
        return PIDBank([[self.Kp, self.Ki, self.Kd]], self.Ts, self.derivative, self.N, self.u_limits)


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
    """

    def __init__(self, gains, Ts, derivative="backward", N=None, u_limits=None):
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
        self.ki_ts = ki * self.Ts
        self.reset()

    def reset(self):
        """Zero the controller states (integrator and derivative)."""
        self.x_i = np.zeros(self.n)
        self.x_d = np.zeros(self.n)

    def step(self, e):
        """Advance one sample.

        Parameters
        ----------
        e : array_like, shape (n,)
            Error r - y at this sample [cm].

        Returns
        -------
        numpy.ndarray, shape (n,)
            Command u at this sample [V] (saturated if ``u_limits`` is set).
        """
        e = np.asarray(e, dtype=float)
        if e.shape != (self.n,):
            e = np.broadcast_to(e, (self.n,))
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
