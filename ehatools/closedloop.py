"""Batch closed-loop simulation of a discrete plant under PID control, and sweeps.

The loop is the paper's Fig. 8: unity feedback, the PID (:mod:`ehatools.pid`)
in the forward path, ``e = r - y``, ``u = C(z) e``, ``y = G(z) u``.  All gain
configurations are simulated at once, a time loop over the samples and numpy
over the configurations, in one of two exact ways that share the controller
definition of :class:`ehatools.pid.PIDBank`:

* with saturation (or ``method="loop"``): the plant in state space, shared by
  all configurations, driven by ``PIDBank.step`` (clamping anti-windup);
* linear loop (default): the closed-loop difference equation
  ``char(q) e = den_G(q) den_C(q) r`` per configuration, with ``C(z)`` from
  ``PIDBank.polynomials()``; ~3x faster, equal to the loop to ~1e-12.

Horizon and sums: samples ``k = 0 .. nt-1`` with ``nt = duration/Ts`` and
``t = k*Ts``; ISE (eq. 19) is ``sum_k e(k)^2 Ts``, IAE ``sum_k |e(k)| Ts``,
ITAE ``sum_k t_k |e(k)| Ts``.

Stability: exact for the linear loop, by a batched Schur-Cohn test of the
closed-loop characteristic polynomial (all roots strictly inside the unit
circle; with Ki = 0 the integrator's uncontrollable mode z = 1 is removed).
A configuration is ``stable`` when that holds and the simulated output stayed
bounded: rows whose ``|y|`` exceeds 1e12 times the reference are frozen (no
overflow; NaN from there on in the kept arrays).  Unstable rows get
ISE = IAE = ITAE = inf and NaN step metrics.  With saturation the linear test is
the local (small-signal) criterion.

Error integrals and step metrics are those of :mod:`ehatools.metrics`.  Step
metrics follow ``control.step_info``; the final value is the exact closed-loop
DC gain times the step (as ``step_info(sys)``), while
:func:`ehatools.metrics.step_metrics` on bare arrays defaults to the last sample
(as ``step_info(y, T)``).  Plots of the results: :mod:`ehatools.plots`.

Plants: a discrete SISO ``control.TransferFunction``/``StateSpace`` with a
numeric ``dt`` [s], or any object with ``.to_tf()`` returning one (e.g.
:class:`ehatools.arx.ARXModel`).  It must be strictly proper (at least one
sample of delay), as every sampled physical plant is.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from . import _linearcore
from ._checks import check_finite, discrete_siso, gains_array, positive_ts
from .defaults import HORIZON
from .metrics import ErrorIntegrals, error_integrals, step_metrics
from .pid import PIDBank
from .response import ClosedLoopResponse

__all__ = [
    "sample_times", "make_reference", "simulate_batch", "sweep", "BatchResponse", "SweepResult",
    "schur_stable", "closed_loop_poles", "loop_polynomials", "LoopPolynomials", "deflate_integrator",
]

_DIVERGE = 1e12  # |y| bound [x amplitude] beyond which a row counts as diverged


# ----------------------------------------------------------------------------- plant

@dataclass(frozen=True)
class _Plant:
    num: np.ndarray   # numerator, descending powers of z, aligned to len(den), den[0] = 1
    den: np.ndarray
    Ts: float
    sys: object

    def ss(self):
        """(A, B, C) of a state-space realisation (python-control's)."""
        import control as ct

        s = ct.ss(self.sys)
        return (np.asarray(s.A, float), np.asarray(s.B, float)[:, 0], np.asarray(s.C, float)[0, :])


def _plant(plant):
    """Check and normalise a strictly proper discrete SISO plant."""
    sys, num, den, dt = discrete_siso(plant)
    if num.size >= den.size:
        raise ValueError(f"plant must be strictly proper (at least one sample delay): numerator degree "
                         f"{num.size - 1} >= denominator degree {den.size - 1}")
    num = np.concatenate([np.zeros(den.size - num.size), num]) / den[0]
    return _Plant(num, den / den[0], dt, sys)


# ----------------------------------------------------------------------------- reference

def sample_times(duration, Ts):
    """Sample instants of a horizon: ``t = k*Ts`` for ``k = 0 .. duration/Ts - 1``.

    Parameters
    ----------
    duration : float
        Horizon [s]; a whole number (>= 2) of samples.
    Ts : float
        Sampling time [s].

    Returns
    -------
    numpy.ndarray
        The sample times [s].

    Raises
    ------
    ValueError
        If ``Ts`` or ``duration`` is not finite and positive, or the horizon is not a
        whole number (>= 2) of samples.
    """
    Ts = positive_ts(Ts)
    duration = positive_ts(duration, "duration")
    nt = int(round(duration / Ts))
    if nt < 2 or abs(nt * Ts - duration) > 1e-9 * max(1.0, duration):
        raise ValueError(f"duration={duration} s must be a whole number (>= 2) of samples Ts={Ts} s")
    return np.arange(nt) * Ts


def make_reference(kind, t, amplitude=1.0, frequency=0.1, phase=0.0, offset=0.0):
    """Reference signal r(t) for the closed loop.

    Parameters
    ----------
    kind : {"step", "sine"} or array_like
        ``"step"``: ``offset + amplitude`` from k = 0 on.  ``"sine"``:
        ``offset + amplitude*sin(2 pi frequency t + phase)``.  An array is
        returned unchanged (after a length check).
    t : array_like
        Sample times [s].
    amplitude : float
        Step height or sine amplitude [position unit of the plant, e.g. cm]; default 1.
    frequency : float
        Sine frequency [Hz]; default 0.1 Hz (one period in the 10 s horizon).
    phase : float
        Sine phase [rad]; default 0 (the sine starts at 0, so no initial jump).
    offset : float
        Constant added [position unit]; default 0.

    Returns
    -------
    numpy.ndarray
        r at the sample times [position unit].

    Raises
    ------
    ValueError
        Unknown ``kind``, an array of the wrong length, or a non-finite value
        (a reference parameter, or an array sample -- the first bad one is named).
    """
    t = np.asarray(t, dtype=float)
    if not isinstance(kind, str):
        r = np.asarray(kind, dtype=float)
        if r.shape != t.shape:
            raise ValueError(f"reference array has shape {r.shape}, expected {t.shape} (one value per sample)")
        return check_finite(r, "reference array")
    for name, value in (("amplitude", amplitude), ("frequency", frequency), ("phase", phase), ("offset", offset)):
        if not np.isfinite(value):
            raise ValueError(f"reference {name} must be finite, got {value!r}")
    if kind == "step":
        return np.full_like(t, offset + amplitude)
    if kind == "sine":
        return offset + amplitude * np.sin(2 * np.pi * frequency * t + phase)
    raise ValueError(f"reference kind must be 'step', 'sine' or an array, got {kind!r}")


# ----------------------------------------------------------------------------- simulation

@dataclass(frozen=True, kw_only=True)
class BatchResponse(ClosedLoopResponse):
    """Closed-loop responses of n gain sets on the linear plant.

    A :class:`ehatools.response.ClosedLoopResponse` (``to_frame()``, ``plot()``): ``t`` and
    ``r`` (nt,), ``gains`` (n, 3), ``y``, ``u``, ``e`` (n, nt) -- None if ``keep=False`` --,
    ``integrals`` (inf where not stable) and ``step`` (final value = DC gain x amplitude,
    step references only).

    Attributes
    ----------
    stable : numpy.ndarray of bool, shape (n,)
        Linear closed-loop poles strictly inside the unit circle (Schur-Cohn test on
        the characteristic polynomial) and no divergence in the simulation.
    dc_gain : numpy.ndarray, shape (n,)
        Closed-loop DC gain r -> y [-] (NaN where unstable).
    position_unit : str
        The plant's ``output_unit`` (an ARX model's), else ``"cm"``.
    peak_u : numpy.ndarray, shape (n,) or None
        Peak controller command max_k |u(k)| [V] (inf where not stable); None for a linear
        ``keep=False, step_info=False`` run (the fast ISE-only path does not form u).  A
        property reading ``peak_command``.
    peak_command : numpy.ndarray, shape (n,) or None
        The peak max_k |u(k)| [V] stored by the simulation (``peak_u`` returns it; the base
        class derives peak_u from u, which a ``keep=False`` run does not keep).
    """

    stable: np.ndarray
    dc_gain: np.ndarray
    # stored, not derived from u: the ISE-only and keep=False paths do not keep u (the base
    # class's peak_u property is replaced by this field's value)
    peak_command: np.ndarray | None = field(default=None, repr=False)

    @property
    def peak_u(self) -> np.ndarray | None:
        """Peak controller command ``max_k |u(k)|`` [V] per gain set, inf where not stable; None
        for a ``keep=False, step_info=False`` run (see the class docstring)."""
        return self.peak_command

    def _set_columns(self) -> dict:
        return {**super()._set_columns(), "stable": self.stable}


def _char_poly(num_g, den_g, bank):
    """Closed-loop characteristic polynomials den_G den_C + num_G num_C, rows (n, m+1), monic."""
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


def _deflate_unused_integrator(p, bank):
    """:func:`deflate_integrator` of the rows whose integrator is never driven (Ki = 0)."""
    return deflate_integrator(p, bank.ki_ts == 0)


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
    p = _plant(plant)
    bank = PIDBank(gains_array(gains), p.Ts, derivative=derivative, N=N)
    char = _deflate_unused_integrator(_char_poly(p.num, p.den, bank), bank)
    return np.array([np.roots(row) for row in char])


def _linear_rows(p, bank, char, r, rows, want_u, load=None, keep_u=True):
    """Exact linear loop for (stable) rows via the closed-loop difference equations, time-major.

    e = S(z) r with S = den_G den_C / char; den_C = (z-1)(z-a_d) is common to all rows, so
    S's numerator is too.  The recursion over the samples, then u = num_C(z)/den_C(z) e and
    its peak, run compiled (:mod:`ehatools._linearcore`).  All coefficients come from the
    PIDBank.  Returns E, U (nt, ns) and peak |u| (ns,); U is None without want_u and keep_u,
    the peak None without want_u.
    """
    from scipy.signal import lfilter

    num_c, den_c = bank.polynomials()
    P = char[rows]
    m = P.shape[1] - 1
    F = lfilter(np.convolve(p.den, den_c), [1.0], r)   # S numerator applied to r, (nt,)
    if load is not None:                               # e = -P S d for a load d at the plant input
        F = F - lfilter(np.convolve(p.num, den_c), [1.0], load)
    coef = np.ascontiguousarray(P[:, m:0:-1].T)        # row i multiplies e(k - m + i)
    E, U, peak = _linearcore.error_and_command(coef, np.ascontiguousarray(F, dtype=float),
                                               np.ascontiguousarray(num_c[rows]), float(den_c[1]),
                                               float(den_c[2]), bool(want_u), bool(keep_u))
    return E, (U if want_u and keep_u else None), (peak if want_u else None)


def _loop_rows(p, bank, r, bound, load=None):
    """Time loop with PIDBank.step (saturation, anti-windup), plant in state space shared by all rows.

    Rows whose |y| exceeds ``bound`` are frozen from that sample on (their E, U there are NaN).
    Returns E, U (nt, n), alive.
    """
    A, B, C = p.ss()
    n, nt = bank.n, r.size
    x = np.zeros((n, A.shape[0]))
    alive = np.ones(n, dtype=bool)
    At = A.T.copy()
    E = np.empty((nt, n))
    U = np.empty((nt, n))
    for k in range(nt):
        yk = x @ C
        esc = np.abs(yk) > bound
        if esc.any():               # freeze diverging rows before anything overflows
            alive &= ~esc
            x[esc] = 0.0
            bank.x_i[esc] = 0.0
            bank.x_d[esc] = 0.0
            yk[esc] = 0.0
        np.subtract(r[k], yk, out=E[k])
        U[k] = bank.step(E[k])
        x = x @ At
        x += np.multiply.outer(U[k] if load is None else U[k] + load[k], B)
        if not alive.all():
            E[k, ~alive] = np.nan
            U[k, ~alive] = np.nan
    return E, U, alive


def simulate_batch(plant, gains, reference="step", duration=HORIZON, u_limits=None, derivative="backward",
                   N=None, keep=True, amplitude=1.0, frequency=0.1, phase=0.0, step_info=True,
                   method="auto"):
    """Simulate the unity-feedback PID loop for many gain sets at once.

    Parameters
    ----------
    plant : control.TransferFunction, control.StateSpace or object with ``to_tf()``
        Discrete strictly proper SISO plant, command [V] -> position [cm]; its dt is Ts [s].
    gains : DesignSpace or array_like, shape (n, 3)
        Kp [V/cm], Ki [V/(cm s)], Kd [V s/cm] per configuration.
    reference : {"step", "sine", "load"} or array_like
        Reference kind (see :func:`make_reference`) or an explicit array of nt values [cm].
        ``"load"``: r = 0 and a step load disturbance of ``amplitude`` [V] at the plant input
        from k = 0 on, ``y = P (u + d)`` (the hanging-load case); e = -y, so ISE/IAE/ITAE are
        those of y; no step metrics.
    duration : float
        Horizon [s]; samples k = 0 .. duration/Ts - 1.
    u_limits : (float, float), optional
        Command saturation [V] with clamping anti-windup.
    derivative, N
        Derivative form and filter coefficient [1/s], see :mod:`ehatools.pid`.
    keep : bool
        Return the y, u, e arrays (n, nt); a row that diverged (|y| beyond 1e12 times the
        reference) is NaN from that sample on (and flagged in ``stable``).  False saves memory in large sweeps.
    amplitude, frequency, phase
        Reference parameters [cm], [Hz], [rad] (see :func:`make_reference`); for
        ``reference="load"`` the load step [V].
    method : {"auto", "loop"}
        ``"loop"``: every row through the :class:`~ehatools.pid.PIDBank` time loop
        (always used with ``u_limits``).  ``"auto"`` without saturation: the stable rows
        through the closed-loop difference equations built from the same PIDBank
        coefficients (exact, ~3x faster), the unstable rows through the guarded loop.
    step_info : bool
        Compute :class:`StepMetrics` for a step reference (final value = the exact
        closed-loop DC gain times the amplitude, as ``control.step_info(sys)``).

    Returns
    -------
    BatchResponse

    Raises
    ------
    ValueError
        A plant that is not discrete, SISO and strictly proper; gains not (n, 3) real
        numbers; a horizon that is not a whole number of samples; a reference that is
        zero at every sample (nothing would move).
    """
    p = _plant(plant)
    Ts = p.Ts
    g = gains_array(gains)
    t = sample_times(duration, Ts)
    nt = t.size
    if method not in ("auto", "loop"):
        raise ValueError(f"method must be 'auto' or 'loop', got {method!r}")
    is_load = isinstance(reference, str) and reference == "load"
    if is_load:
        if not np.isfinite(amplitude):
            raise ValueError(f"load amplitude must be finite [V], got {amplitude!r}")
        if amplitude == 0:
            raise ValueError("load amplitude is 0 V: every gain set would give y = 0 and ISE = 0; give a non-zero "
                             "load step [V]")
        r, load = np.zeros(nt), np.full(nt, float(amplitude))
    else:
        r = make_reference(reference, t, amplitude=amplitude, frequency=frequency, phase=phase)
        if not np.any(r):
            raise ValueError("the reference is zero at every sample (amplitude = 0?): the loop starts at rest, so "
                             "every gain set would give y = 0, ISE = 0 and undefined step metrics; give a non-zero "
                             "amplitude or reference array [position unit]")
        load = None
    bank = PIDBank(g, Ts, derivative=derivative, N=N, u_limits=u_limits)
    n = bank.n
    char = _char_poly(p.num, p.den, bank)
    char_red = _deflate_unused_integrator(char, bank)
    lin_stable = schur_stable(char_red)
    bound = _DIVERGE * max(1.0, np.abs(r).max(), abs(float(amplitude)) if is_load else 0.0)

    if u_limits is None and method == "auto":
        # exact linear loop: stable rows by the closed-loop difference equations; unstable rows,
        # when kept, by the guarded PIDBank loop so that the divergence can be plotted
        E = np.zeros((nt, n))
        alive = np.ones(n, dtype=bool)
        want_u = keep or step_info       # the command is needed for u itself or for peak |u|
        U = np.zeros((nt, n)) if keep else None
        peak = np.zeros(n) if want_u else None
        if lin_stable.all():
            E, U, peak = _linear_rows(p, bank, char, r, lin_stable, want_u, load, keep_u=keep)
        elif lin_stable.any():
            E[:, lin_stable], u_s, peak_s = _linear_rows(p, bank, char, r, lin_stable, want_u, load, keep_u=keep)
            if keep:
                U[:, lin_stable] = u_s
            if want_u:
                peak[lin_stable] = peak_s
        bad = ~lin_stable
        if keep and bad.any():
            sub = PIDBank(g[bad], Ts, derivative=derivative, N=N)
            E[:, bad], U[:, bad], alive[bad] = _loop_rows(p, sub, r, bound, load)
    else:
        E, U, alive = _loop_rows(p, bank, r, bound, load)
        with np.errstate(invalid="ignore"):
            peak = np.abs(U).max(axis=0)
    # With saturation the linear poles are a local criterion (around the equilibrium the
    # saturation is inactive); boundedness is the numerical guard in both cases.
    stable = lin_stable & alive
    raw = error_integrals(t, np.where(alive[None, :], E, 0.0) if not alive.all() else E, axis=0)
    integ = ErrorIntegrals(*(np.where(stable, v, np.inf) for v in (raw.ise, raw.iae, raw.itae)))

    dc = np.full(n, np.nan)
    num_c1 = _deflate_unused_integrator(bank.polynomials()[0], bank).sum(axis=1)
    dc[lin_stable] = p.num.sum() * num_c1[lin_stable] / char_red[lin_stable].sum(axis=1)  # T(z=1)

    peak_u = None if peak is None else np.where(stable, peak, np.inf)

    step = None
    if step_info and isinstance(reference, str) and reference == "step":
        Ytm = r[:, None] - E
        if not stable.all():
            Ytm = np.where(stable[None, :], Ytm, 0.0)
        step = step_metrics(t, Ytm, final_value=np.where(stable, dc * amplitude, np.nan), reference=r[-1],
                            axis=0)
    y, u, e = (None, None, None) if not keep else ((r[:, None] - E).T, U.T, E.T)
    return BatchResponse(t=t, r=r, gains=g, y=y, u=u, e=e, stable=stable, dc_gain=dc, integrals=integ, step=step,
                         peak_command=peak_u, position_unit=getattr(plant, "output_unit", "") or "cm")


# ----------------------------------------------------------------------------- sweep

@dataclass(frozen=True)
class SweepResult:
    """ISE and metrics of every configuration of a design space.

    Attributes
    ----------
    gains : numpy.ndarray, shape (n, 3)
        Kp [V/cm], Ki [V/(cm s)], Kd [V s/cm], aligned with ``space.gains``.
    ise, iae, itae : numpy.ndarray, shape (n,)
        [cm² s], [cm s], [cm s²]; inf where not stable.
    stable : numpy.ndarray of bool, shape (n,)
    rise_time, settling_time, overshoot, steady_state_error : numpy.ndarray or None
        Step metrics [s], [s], [%], [cm] (step reference only; NaN where not stable).
    reference : str
        Reference kind.
    duration : float
        Horizon [s].
    elapsed : float
        Wall-clock time of the simulation [s].
    peak_u : numpy.ndarray or None
        Peak controller command max_k |u(k)| [V] per configuration (inf where not stable); None
        with ``step_info=False`` (the ISE-only path).
    position_unit : str
        The swept plant's output unit (an ARX model's ``output_unit``), else ``"cm"``.
    """

    gains: np.ndarray
    ise: np.ndarray
    iae: np.ndarray
    itae: np.ndarray
    stable: np.ndarray
    rise_time: np.ndarray | None
    settling_time: np.ndarray | None
    overshoot: np.ndarray | None
    steady_state_error: np.ndarray | None
    reference: str
    duration: float
    elapsed: float
    peak_u: np.ndarray | None = None
    position_unit: str = "cm"

    @property
    def best_index(self) -> int:
        """Index of the configuration with the least ISE."""
        if not np.isfinite(self.ise).any():
            raise ValueError("no stable configuration in the sweep")
        return int(np.argmin(self.ise))

    @property
    def best(self) -> np.ndarray:
        """Gains (Kp, Ki, Kd) with the least ISE."""
        return self.gains[self.best_index].copy()

    def to_frame(self, position_unit=None, input_unit="V"):
        """The sweep as a ``pandas.DataFrame``, one row per configuration (units in column names).

        Parameters
        ----------
        position_unit : str, optional
            The plant output's unit; default the swept plant's (:attr:`position_unit`).
        input_unit : str
            The command's unit (default ``"V"``).

        Returns
        -------
        pandas.DataFrame
            One row per gain set with columns ``Kp [V/cm]``, ``Ki [V/(cm s)]``, ``Kd [V s/cm]``,
            ``ISE [cm² s]``, ``IAE [cm s]``, ``ITAE [cm s²]``, ``stable`` (bool) and, when step
            metrics were computed, ``rise time [s]``, ``settling time [s]``, ``overshoot [%]`` and
            ``steady-state error [cm]`` (shown for the defaults; the units follow the arguments);
            ``peak |u| [V]`` when known.
        """
        import pandas as pd

        x, c = self.position_unit if position_unit is None else position_unit, input_unit
        cols = {f"Kp [{c}/{x}]": self.gains[:, 0], f"Ki [{c}/({x} s)]": self.gains[:, 1],
                f"Kd [{c} s/{x}]": self.gains[:, 2], f"ISE [{x}² s]": self.ise, f"IAE [{x} s]": self.iae,
                f"ITAE [{x} s²]": self.itae, "stable": self.stable}
        if self.rise_time is not None:
            cols.update({"rise time [s]": self.rise_time, "settling time [s]": self.settling_time,
                         "overshoot [%]": self.overshoot, f"steady-state error [{x}]": self.steady_state_error})
        if self.peak_u is not None:
            cols["peak |u| [V]"] = self.peak_u
        return pd.DataFrame(cols)


def sweep(plant, space, reference="step", duration=HORIZON, **kw) -> SweepResult:
    """Simulate every configuration of a design space and collect ISE and metrics.

    Parameters
    ----------
    plant : control.TransferFunction or object with ``to_tf()``
        Discrete plant, [V] -> [cm].
    space : DesignSpace or array_like, shape (n, 3)
        Gain sets Kp [V/cm], Ki [V/(cm s)], Kd [V s/cm].
    reference : {"step", "sine", "load"} or array_like
        See :func:`make_reference`; ``"load"``: r = 0 and a step load of ``amplitude`` [V]
        (default 1 V) at the plant input from k = 0 (see :func:`simulate_batch`).
    duration : float
        Horizon [s].
    **kw
        Passed to :func:`simulate_batch` (``u_limits``, ``derivative``, ``N``,
        ``amplitude``, ``frequency``, ``phase``, ``step_info``).

    Returns
    -------
    SweepResult

    Examples
    --------
    ISE of 20 gain sets on the paper's eq. (18) plant, unit step, 10 s:

    >>> import numpy as np
    >>> import ehatools as eha
    >>> space = eha.DesignSpace(kp_spec=(0.5, 0.1, 0.9), ki_spec=[0.05, 0.07], kd_spec=[0.001, 0.005])
    >>> result = eha.sweep(eha.paper.eq18_tf(), space)
    >>> best = int(np.argmin(result.ise))
    >>> result.gains[best].tolist(), round(float(result.ise[best]), 4)    # [V/cm ...], [cm² s]
    ([0.9, 0.05, 0.005], 0.1026)
    >>> bool(result.stable.all())
    True
    """
    t0 = time.perf_counter()
    kw.setdefault("keep", False)
    res = simulate_batch(plant, space, reference=reference, duration=duration, **kw)
    elapsed = time.perf_counter() - t0
    sm = res.step
    return SweepResult(
        res.gains, res.integrals.ise, res.integrals.iae, res.integrals.itae, res.stable,
        None if sm is None else sm.rise_time, None if sm is None else sm.settling_time,
        None if sm is None else sm.overshoot, None if sm is None else sm.steady_state_error,
        reference if isinstance(reference, str) else "array", float(duration), elapsed, res.peak_u,
        res.position_unit)


# ----------------------------------------------------------------------------- loop polynomials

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
        The controller bank the coefficients come from.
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


def loop_polynomials(plant, gains, derivative="backward", N=None) -> LoopPolynomials:
    """Plant, controller and closed-loop polynomials of the PID loop for every gain set.

    Parameters
    ----------
    plant : control.TransferFunction, control.StateSpace or object with ``to_tf()``
        Discrete strictly proper SISO plant, command [V] -> position [cm]; its dt is Ts [s].
    gains : DesignSpace, array_like of shape (n, 3), PID or PIDBank
        Kp [V/cm], Ki [V/(cm s)], Kd [V s/cm].  A :class:`~ehatools.pid.PID` or
        :class:`~ehatools.pid.PIDBank` brings its own ``Ts`` [s], derivative form and ``N``
        [1/s] (then ``derivative``/``N`` are ignored); its Ts must equal the plant's.
    derivative, N
        Derivative form and filter coefficient [1/s], see :mod:`ehatools.pid`.

    Returns
    -------
    LoopPolynomials

    Raises
    ------
    ValueError
        A continuous-time, MIMO or not strictly proper plant (names ``plant``); gains of the wrong
        shape or non-finite; a PID/PIDBank whose Ts differs from the plant's (names ``gains``).
    """
    from .pid import PID

    p = _plant(plant)
    if isinstance(gains, (PID, PIDBank)):
        ctrl = gains.bank() if isinstance(gains, PID) else gains
        if abs(ctrl.Ts - p.Ts) > 1e-12 * p.Ts:
            raise ValueError(f"gains: the PID's Ts = {ctrl.Ts} s differs from the plant's Ts = {p.Ts} s")
        bank = PIDBank(ctrl.gains, p.Ts, derivative=ctrl.derivative, N=ctrl.N)
    else:
        bank = PIDBank(gains_array(gains), p.Ts, derivative=derivative, N=N)
    num_c, den_c = bank.polynomials()
    char = _deflate_unused_integrator(_char_poly(p.num, p.den, bank), bank)
    return LoopPolynomials(p.num, p.den, num_c, den_c, char, bank.ki_ts == 0, schur_stable(char), p.Ts, bank)
