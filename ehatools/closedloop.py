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

With set-point weights ``b``, ``c`` (the 2-DOF PID, ``u = Cr(z) r - C(z) y``, see
:class:`ehatools.pid.PID`) every row runs through the ``PIDBank.step(e, r)`` loop; stability is
still decided by C(z) alone, and the DC gain is ``P Cr/(1 + P C)`` at z = 1.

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
:class:`ehatools.arxmodel.ARXModel`).  It must be strictly proper (at least one
sample of delay), as every sampled physical plant is.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from . import _linearcore
from ._checks import check_finite, gains_array, is_finite_real, positive_ts
from .defaults import HORIZON, plant_command_unit, plant_position_unit
from .loopalgebra import char_polynomials, deflate_integrator, plant_polynomials, schur_stable
from .metrics import ErrorIntegrals, error_integrals, step_metrics
from .pid import PIDBank
from .response import ClosedLoopResponse
from .criteria import Criteria

__all__ = ["sample_times", "make_reference", "reference_and_load", "simulate_batch", "sweep", "BatchResponse"]

_DIVERGE = 1e12  # |y| bound [x amplitude] beyond which a row counts as diverged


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


def reference_and_load(reference, t, amplitude=1.0, frequency=0.1, phase=0.0, load=None, load_name="load_voltage",
                       load_unit="V"):
    """The reference and the load step of a loop run: ``reference="load"`` is r = 0 and a load from k = 0.

    The one reading of ``reference="load"`` for the model (:func:`simulate_batch`, a load at the
    plant input in the command unit) and the emulator (:func:`ehatools.emulated_loop.run_closed_loop`,
    a load force in N): each side names its load argument for what it is, in its own unit.

    Parameters
    ----------
    reference : {"step", "sine", "load"} or array_like
        Reference kind (:func:`make_reference`) or an array of nt values [position unit].
    t : array_like, shape (nt,)
        Sample times [s].
    amplitude, frequency, phase : float
        Step height or sine amplitude [position unit], sine frequency [Hz], phase [rad]; unused for
        ``"load"``.
    load : float, optional
        The load step [``load_unit``]: required with ``reference="load"``, refused otherwise.
    load_name : str
        The caller's name of the load argument, for the messages.
    load_unit : str
        Its unit, for the messages (``"V"`` on the model, ``"N"`` on the emulator).

    Returns
    -------
    r : numpy.ndarray, shape (nt,)
        The reference [position unit] (zeros for ``"load"``).
    load : numpy.ndarray, shape (nt,), or None
        The load at every sample [``load_unit``]; None without a load.

    Raises
    ------
    ValueError
        A load with another reference, ``"load"`` without one, a load that is not finite or is zero,
        or a bad reference (:func:`make_reference`).
    """
    t = np.asarray(t, dtype=float)
    if not (isinstance(reference, str) and reference == "load"):
        if load is not None:
            raise ValueError(f"{load_name} is the load step of reference='load' [{load_unit}]; got it with "
                             f"reference={reference!r}")
        return make_reference(reference, t, amplitude=amplitude, frequency=frequency, phase=phase), None
    if load is None:
        raise ValueError(f"reference='load' needs the load step as {load_name}= [{load_unit}]")
    if not is_finite_real(load) or load == 0:
        raise ValueError(f"{load_name} must be a finite, non-zero load step [{load_unit}], got {load!r} (a zero "
                         f"load would give y = 0 and ISE = 0 for every gain set)")
    return np.zeros(t.size), np.full(t.size, float(load))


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
    command_unit : str
        The plant's ``input_unit`` (an ARX model's; ``"command unit"`` where a record gave a
        position unit but none for the command), else ``"V"``.

    ``peak_u`` (peak |u| [command unit], inf where not stable) is formed by the simulation even when u is
    not kept; it is None only for a linear ``keep=False, step_info=False`` run (the ISE-only
    path does not form u).
    """

    stable: np.ndarray
    dc_gain: np.ndarray

    def _stable(self) -> np.ndarray:
        return self.stable

    def _set_columns(self) -> dict:
        return {**super()._set_columns(), "stable": self.stable}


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
        U[k] = bank.step(E[k], r[k]) if bank.two_dof else bank.step(E[k])
        x = x @ At
        x += np.multiply.outer(U[k] if load is None else U[k] + load[k], B)
        if not alive.all():
            E[k, ~alive] = np.nan
            U[k, ~alive] = np.nan
    return E, U, alive


def simulate_batch(plant, gains, reference="step", duration=HORIZON, u_limits=None, derivative="backward",
                   N=None, keep=True, amplitude=1.0, frequency=0.1, phase=0.0, step_info=True,
                   method="auto", b=1.0, c=1.0, load_voltage=None):
    """Simulate the unity-feedback PID loop for many gain sets at once.

    Parameters
    ----------
    plant : control.TransferFunction, control.StateSpace or object with ``to_tf()``
        Discrete strictly proper SISO plant, command [V] -> position [cm]; its dt is Ts [s].
    gains : DesignSpace or array_like, shape (n, 3)
        Kp [V/cm], Ki [V/(cm s)], Kd [V s/cm] per configuration.
    reference : {"step", "sine", "load"} or array_like
        Reference kind (see :func:`make_reference`) or an explicit array of nt values [cm].
        ``"load"``: r = 0 and a step load disturbance of ``load_voltage`` [V] at the plant input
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
        Reference parameters [cm], [Hz], [rad] (see :func:`make_reference`); unused for
        ``reference="load"``.
    method : {"auto", "loop"}
        ``"loop"``: every row through the :class:`~ehatools.pid.PIDBank` time loop.
        ``"auto"``: the stable rows through the closed-loop difference equations built from
        the same PIDBank coefficients (exact, ~3x faster), the unstable rows through the
        guarded loop; with ``u_limits``, only the stable rows whose command stays strictly
        inside the limits take the difference equations (they never saturate), the others
        the loop.
    step_info : bool
        Compute :class:`StepMetrics` for a step reference (final value = the exact
        closed-loop DC gain times the amplitude, as ``control.step_info(sys)``).
    b, c : float
        Set-point weights [-] of the proportional and the derivative term, shared by all gain
        sets (:class:`~ehatools.pid.PID`; ``c = 0``: derivative on the measurement).  The
        default ``b = c = 1`` is the PID on the error.  Other weights run every row through the
        PIDBank loop.
    load_voltage : float, optional
        ``reference="load"`` only (and required there): the load step at the plant input [V, the
        plant's command unit]; a load force [N] on the emulator converts with
        :func:`ehatools.linear.load_voltage`.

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
    p = plant_polynomials(plant)
    Ts = p.Ts
    g = gains_array(gains)
    t = sample_times(duration, Ts)
    nt = t.size
    if method not in ("auto", "loop"):
        raise ValueError(f"method must be 'auto' or 'loop', got {method!r}")
    is_load = isinstance(reference, str) and reference == "load"
    r, load = reference_and_load(reference, t, amplitude, frequency, phase, load_voltage, "load_voltage", "V")
    if not is_load and not np.any(r):
        raise ValueError("the reference is zero at every sample (amplitude = 0?): the loop starts at rest, so "
                         "every gain set would give y = 0, ISE = 0 and undefined step metrics; give a non-zero "
                         "amplitude or reference array [position unit]")
    bank = PIDBank(g, Ts, derivative=derivative, N=N, u_limits=u_limits, b=b, c=c)
    n = bank.n
    char = char_polynomials(p.num, p.den, bank)
    char_red = deflate_integrator(char, bank.ki_ts == 0)
    lin_stable = schur_stable(char_red)
    bound = _DIVERGE * max(1.0, np.abs(r).max(), abs(float(load_voltage)) if is_load else 0.0)

    if u_limits is None and method == "auto" and not bank.two_dof:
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
    elif u_limits is not None and method == "auto" and lin_stable.any():
        # a stable row whose unsaturated command stays strictly inside the limits never saturates, so
        # the clamped loop is exactly the linear one: those rows by the difference equations, the rest
        # (saturating or unstable) through the PIDBank time loop
        lo, hi = bank.u_limits
        u0 = PIDBank(g, Ts, derivative=derivative, N=N).step(np.full(n, r[0]))   # the first command (y(0) = 0)
        cand = lin_stable & (u0 > lo) & (u0 < hi)         # rows saturated at the first sample need no linear pass
        inside = np.zeros(n, dtype=bool)
        if cand.any():
            E_l, U_l, _ = _linear_rows(p, bank, char, r, cand, True, load, keep_u=True)
            inside[cand] = ((U_l > lo) & (U_l < hi)).all(axis=0)
        E, U, alive = np.empty((nt, n)), np.empty((nt, n)), np.ones(n, dtype=bool)
        if inside.any():
            E[:, inside], U[:, inside] = E_l[:, inside[cand]], U_l[:, inside[cand]]
        rest = ~inside
        if rest.any():
            sub = PIDBank(g[rest], Ts, derivative=derivative, N=N, u_limits=u_limits)
            E[:, rest], U[:, rest], alive[rest] = _loop_rows(p, sub, r, bound, load)
        with np.errstate(invalid="ignore"):
            peak = np.abs(U).max(axis=0)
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
    num_c1 = deflate_integrator(bank.reference_polynomials()[0], bank.ki_ts == 0).sum(axis=1)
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
                         peak_u=peak_u, reference_kind=reference if isinstance(reference, str) else "array",
                         position_unit=plant_position_unit(plant), command_unit=plant_command_unit(plant))


# ----------------------------------------------------------------------------- sweep

def sweep(plant, space, reference="step", duration=HORIZON, **kw) -> Criteria:
    """Simulate every configuration of a design space and collect its criteria.

    Parameters
    ----------
    plant : control.TransferFunction or object with ``to_tf()``
        Discrete plant, [V] -> [cm].
    space : DesignSpace or array_like, shape (n, 3)
        Gain sets Kp [V/cm], Ki [V/(cm s)], Kd [V s/cm].
    reference : {"step", "sine", "load"} or array_like
        See :func:`make_reference`; ``"load"``: r = 0 and a step load of ``load_voltage`` [V]
        at the plant input from k = 0 (see :func:`simulate_batch`).
    duration : float
        Horizon [s].
    **kw
        Passed to :func:`simulate_batch` (``u_limits``, ``derivative``, ``N``,
        ``amplitude``, ``frequency``, ``phase``, ``step_info``, the set-point weights ``b``, ``c``,
        ``load_voltage`` [V] for ``reference="load"``).

    Returns
    -------
    Criteria
        The table of :meth:`BatchResponse.criteria` (``step_ise``, ``step_iae``, ``step_itae``,
        ``overshoot``, ... for a step; ``sine_ise``, ... for a sine; ``load_ise``, ... for a load),
        aligned with ``space.gains``; ``settings`` holds the reference, the horizon [s] and the
        wall-clock time of the simulation, ``elapsed`` [s].

    Examples
    --------
    ISE of 20 gain sets on the paper's eq. (18) plant, unit step, 10 s:

    >>> import ehatools as eha
    >>> space = eha.DesignSpace(kp_spec=(0.5, 0.1, 0.9), ki_spec=[0.05, 0.07], kd_spec=[0.001, 0.005])
    >>> result = eha.sweep(eha.paper.eq18_tf(), space)
    >>> i = result.best_index("step_ise")
    >>> result.gains[i].tolist(), round(float(result["step_ise"][i]), 4)    # [V/cm ...], [cm² s]
    ([0.9, 0.05, 0.005], 0.1026)
    >>> bool(result.stable.all())
    True
    """
    t0 = time.perf_counter()
    kw.setdefault("keep", False)
    res = simulate_batch(plant, space, reference=reference, duration=duration, **kw)
    elapsed = time.perf_counter() - t0
    table = res.criteria()
    return replace(table, settings={**table.settings, "duration": float(duration), "elapsed": elapsed})


