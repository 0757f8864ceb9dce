"""The algebra of the discrete PID loop C(z) P(z): polynomials, closed-loop poles, stability.

The loop is the paper's Fig. 8 (unity feedback, ``e = r - y``), the loop that
:func:`ehatools.closedloop.simulate_batch` simulates and :func:`ehatools.margins.loop_margins`
analyses.  With Ki = 0 the factor ``z - 1`` cancels in C(z): that mode is removed from the
characteristic polynomial (:func:`deflate_integrator`).

With set-point weights ``b``, ``c`` (the 2-DOF PID of :class:`ehatools.pid.PID`,
``u = Cr(z) r - C(z) y``) the reference reaches the output through ``y/r = P Cr/(1 + P C)``;
the characteristic polynomial, hence stability and the margins, depend on the feedback part
C(z) only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._checks import discrete_siso, gains_array
from .pid import PID, PIDBank

__all__ = ["PlantPolynomials", "plant_polynomials", "char_polynomials", "deflate_integrator", "schur_stable",
           "closed_loop_poles", "LoopPolynomials", "loop_polynomials"]


@dataclass(frozen=True)
class PlantPolynomials:
    """A strictly proper discrete SISO plant P(z) as normalised polynomials.

    Attributes
    ----------
    num : numpy.ndarray
        Numerator in descending powers of z, aligned to ``len(den)`` [position unit per V].
    den : numpy.ndarray
        Denominator, ``den[0] = 1``.
    Ts : float
        Sampling time [s].
    sys : control.TransferFunction or control.StateSpace
        The plant as given (after ``to_tf()``).
    """

    num: np.ndarray
    den: np.ndarray
    Ts: float
    sys: object

    def ss(self):
        """A state-space realisation of the plant (python-control's).

        Returns
        -------
        A, B, C : numpy.ndarray
            (m, m), (m,) and (m,): x(k+1) = A x(k) + B u(k), y(k) = C x(k).
        """
        import control as ct

        s = ct.ss(self.sys)
        return (np.asarray(s.A, float), np.asarray(s.B, float)[:, 0], np.asarray(s.C, float)[0, :])


def plant_polynomials(plant) -> PlantPolynomials:
    """Check and normalise a strictly proper discrete SISO plant.

    Parameters
    ----------
    plant : control.TransferFunction, control.StateSpace or object with ``to_tf()``
        Discrete plant, command [V] -> position [cm]; its dt is Ts [s].

    Returns
    -------
    PlantPolynomials

    Raises
    ------
    ValueError
        A continuous-time or MIMO plant, or one that is not strictly proper.
    """
    sys, num, den, dt = discrete_siso(plant)
    if num.size >= den.size:
        raise ValueError(f"plant must be strictly proper (at least one sample delay): numerator degree "
                         f"{num.size - 1} >= denominator degree {den.size - 1}")
    num = np.concatenate([np.zeros(den.size - num.size), num]) / den[0]
    return PlantPolynomials(num, den / den[0], dt, sys)


def char_polynomials(num_g, den_g, bank):
    """Closed-loop characteristic polynomials ``den_G den_C + num_G num_C`` of every gain set.

    Parameters
    ----------
    num_g, den_g : numpy.ndarray
        Plant polynomials (:class:`PlantPolynomials`: aligned, ``den_g[0] = 1``).
    bank : PIDBank
        The controllers (:meth:`ehatools.pid.PIDBank.polynomials`).

    Returns
    -------
    numpy.ndarray, shape (n, m+1)
        Monic rows, descending powers of z; not deflated (see :func:`deflate_integrator`).
    """
    num_c, den_c = bank.polynomials()
    pd = np.convolve(den_g, den_c)
    pn = np.zeros((bank.n, pd.size))
    for j in range(3):
        pn[:, j:j + num_g.size] += num_c[:, [j]] * num_g[None, :]
    return pd[None, :] + pn


def deflate_integrator(p, rows):
    """Remove the root z = 1 of the chosen rows of a polynomial array.

    With Ki = 0 the factor (z - 1) of den_C cancels in C(z); it is an uncontrollable mode, not
    a closed-loop pole.  Synthetic division by (z - 1) (a cumulative sum), and a root at z = 0
    appended to keep the shape.

    Parameters
    ----------
    p : array_like, shape (n, m+1)
        Polynomial coefficients per row, descending powers of z (dimensionless).
    rows : array_like of bool, shape (n,)
        Rows to deflate (those whose Ki is 0).

    Returns
    -------
    numpy.ndarray, shape (n, m+1)
        A copy with the chosen rows divided by (z - 1) and multiplied by z.
    """
    p = np.array(p, dtype=float, copy=True)
    rows = np.asarray(rows, dtype=bool)
    if rows.any():
        q = np.cumsum(p[rows], axis=1)[:, :-1]
        p[rows] = np.concatenate([q, np.zeros((q.shape[0], 1))], axis=1)
    return p


def schur_stable(p):
    """Whether every row polynomial has all roots strictly inside the unit circle (Schur-Cohn).

    Parameters
    ----------
    p : array_like, shape (n, m+1)
        Polynomial coefficients, descending powers of z, leading coefficient non-zero.

    Returns
    -------
    numpy.ndarray of bool, shape (n,)
        True where all reflection coefficients of the step-down recursion have modulus < 1,
        which holds exactly when all roots lie in |z| < 1.
    """
    p = np.atleast_2d(np.asarray(p, dtype=float)).copy()
    if np.any(p[:, 0] == 0):
        raise ValueError("schur_stable: leading coefficients must be non-zero")
    ok = np.isfinite(p).all(axis=1)
    p = np.where(ok[:, None], p / np.where(p[:, [0]] == 0, 1.0, p[:, [0]]), 0.0)
    p[:, 0] = 1.0
    for m in range(p.shape[1] - 1, 0, -1):
        k = p[:, m].copy()
        ok &= np.abs(k) < 1.0
        k = np.where(ok, k, 0.0)
        q = (p[:, :m + 1] - k[:, None] * p[:, m::-1]) / (1.0 - k * k)[:, None]
        p = q[:, :m]
    return ok


def closed_loop_poles(plant, gains, derivative="backward", N=None):
    """Closed-loop poles of the linear PID loop for every gain set.

    Parameters
    ----------
    plant : control.TransferFunction or object with ``to_tf()``
        Discrete plant [V] -> [cm].
    gains : DesignSpace or array_like, shape (n, 3)
        Kp [V/cm], Ki [V/(cm s)], Kd [V s/cm].
    derivative, N
        See :mod:`ehatools.pid`.

    Returns
    -------
    numpy.ndarray, complex, shape (n, m)
        Roots of the characteristic polynomial (z-plane, dimensionless).  For Ki = 0 the
        integrator's cancelled mode z = 1 is replaced by a placeholder root z = 0.
    """
    p = plant_polynomials(plant)
    bank = PIDBank(gains_array(gains), p.Ts, derivative=derivative, N=N)
    char = deflate_integrator(char_polynomials(p.num, p.den, bank), bank.ki_ts == 0)
    return np.array([np.roots(row) for row in char])


@dataclass(frozen=True)
class LoopPolynomials:
    """The polynomials of the discrete loop C(z) P(z) that :func:`simulate_batch` simulates.

    Attributes
    ----------
    plant_num, plant_den : numpy.ndarray
        P(z) in descending powers of z, ``plant_den[0] = 1``, ``plant_num`` aligned to its length
        (position unit per V).
    controller_num : numpy.ndarray, shape (n, 3)
        C(z) numerators [V per position unit] (:meth:`ehatools.pid.PIDBank.polynomials`).
    controller_den : numpy.ndarray, shape (3,)
        The common C(z) denominator ``(z - 1)(z - a_d)``.
    char : numpy.ndarray, shape (n, m+1)
        Closed-loop characteristic polynomials ``den_P den_C + num_P num_C``; for Ki = 0 the
        integrator's cancelled root z = 1 is replaced by z = 0 (see :func:`closed_loop_poles`).
    ki_zero : numpy.ndarray of bool, shape (n,)
        Rows with Ki = 0 (their C(z) numerator and denominator share the factor z - 1).
    stable : numpy.ndarray of bool, shape (n,)
        Schur-Cohn test of ``char``: all closed-loop poles strictly inside the unit circle.
    Ts : float
        Sampling time [s].
    bank : PIDBank
        The controller bank the coefficients come from (with its set-point weights b, c).
    reference_num : numpy.ndarray, shape (n, 3)
        Numerators [V per position unit] of the reference path Cr(z) over ``controller_den``
        (:meth:`ehatools.pid.PIDBank.reference_polynomials`); equal to ``controller_num`` for
        ``b = c = 1``.  The closed loop r -> y is ``plant_num reference_num / char``.
    """

    plant_num: np.ndarray
    plant_den: np.ndarray
    controller_num: np.ndarray
    controller_den: np.ndarray
    char: np.ndarray
    ki_zero: np.ndarray
    stable: np.ndarray
    Ts: float
    bank: PIDBank
    reference_num: np.ndarray


def loop_polynomials(plant, gains, derivative="backward", N=None, b=1.0, c=1.0) -> LoopPolynomials:
    """Plant, controller and closed-loop polynomials of the PID loop for every gain set.

    Parameters
    ----------
    plant : control.TransferFunction, control.StateSpace or object with ``to_tf()``
        Discrete strictly proper SISO plant, command [V] -> position [cm]; its dt is Ts [s].
    gains : DesignSpace, array_like of shape (n, 3), PID or PIDBank
        Kp [V/cm], Ki [V/(cm s)], Kd [V s/cm].  A :class:`~ehatools.pid.PID` or
        :class:`~ehatools.pid.PIDBank` brings its own ``Ts`` [s], derivative form, ``N``
        [1/s] and set-point weights (then ``derivative``/``N``/``b``/``c`` are ignored); its Ts
        must equal the plant's.
    derivative, N
        Derivative form and filter coefficient [1/s], see :mod:`ehatools.pid`.
    b, c : float
        Set-point weights [-] of the proportional and the derivative term (:class:`~ehatools.pid.PID`);
        they change ``reference_num`` only, not the poles.

    Returns
    -------
    LoopPolynomials

    Raises
    ------
    ValueError
        A continuous-time, MIMO or not strictly proper plant (names ``plant``); gains of the wrong
        shape or non-finite; a PID/PIDBank whose Ts differs from the plant's (names ``gains``).
    """
    p = plant_polynomials(plant)
    if isinstance(gains, (PID, PIDBank)):
        ctrl = gains.bank() if isinstance(gains, PID) else gains
        if abs(ctrl.Ts - p.Ts) > 1e-12 * p.Ts:
            raise ValueError(f"gains: the PID's Ts = {ctrl.Ts} s differs from the plant's Ts = {p.Ts} s")
        bank = PIDBank(ctrl.gains, p.Ts, derivative=ctrl.derivative, N=ctrl.N, b=ctrl.b, c=ctrl.c)
    else:
        bank = PIDBank(gains_array(gains), p.Ts, derivative=derivative, N=N, b=b, c=c)
    num_c, den_c = bank.polynomials()
    char = deflate_integrator(char_polynomials(p.num, p.den, bank), bank.ki_ts == 0)
    return LoopPolynomials(p.num, p.den, num_c, den_c, char, bank.ki_ts == 0, schur_stable(char), p.Ts, bank,
                           bank.reference_polynomials()[0])
