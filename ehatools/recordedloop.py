"""Closed-loop validation: a model simulated in the loop with a record's controller.

:func:`compare_closed_loop` validates a model on a record taken under a known controller (loop
model and controller check in its Notes); :func:`check_controller` compares the controller spec
with the recorded command; :func:`controller_tf` turns a spec into C(z).  A PID spec may carry
set-point weights ``b`` and ``c`` (the 2-DOF PID of :class:`ehatools.pid.PID`,
``u = Cr(z) r - C(z) y``; ``c = 0`` is the derivative on the measurement).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from ._checks import is_finite_real
from .arxmodel import ARXModel
from .iodata import IOData
from .metrics import fit_percent
from .pid import PID
from .record import Identification, is_inner_loop, reference_signal

__all__ = ["controller_tf", "controller_pair", "ControllerMismatchWarning", "ClosedLoopCompare", "check_controller",
           "compare_closed_loop"]


class ControllerMismatchWarning(UserWarning):
    """The controller spec does not reproduce the record's command within the tolerance."""


def controller_tf(controller, Ts):
    """The controller of a closed-loop record as a discrete ``control.TransferFunction``.

    Parameters
    ----------
    controller : dict, PID or control.TransferFunction
        ``{"Kp": ..., "Ki": ..., "Kd": ...}`` (missing gains are 0; optional
        ``"derivative"``, ``"N"`` and the set-point weights ``"b"``, ``"c"`` [-] as
        :class:`ehatools.pid.PID`), gains in
        [input_unit/output_unit], [input_unit/(output_unit s)], [input_unit s/output_unit];
        ``{"num": [...], "den": [...]}``, C(z) by its coefficients in descending powers of z at
        the record's Ts (the form a TOML params file can hold);
        a :class:`~ehatools.pid.PID`; or a discrete SISO transfer function with ``dt = Ts``.
    Ts : float
        Sampling time of the record [s].

    Returns
    -------
    control.TransferFunction
        C(z), ``dt = Ts``, modes cancelled by the gains removed (a pure P is a static gain): the
        feedback part, which acts on the error for ``b = c = 1`` (a 2-DOF spec's reference path:
        :func:`controller_pair`).

    Raises
    ------
    ValueError
        Unknown keys, non-numeric gains, a continuous or differently sampled transfer
        function, or a non-SISO one.
    """
    import control as ct

    if isinstance(controller, dict) and {"num", "den"} & set(controller):
        unknown = sorted(set(controller) - {"num", "den"})
        if unknown or not {"num", "den"} <= set(controller):
            raise ValueError(f"CONTROLLER: a transfer function needs exactly the keys 'num' and 'den' "
                             f"(coefficients in descending powers of z), got {sorted(controller)}")
        try:
            num, den = (np.atleast_1d(np.asarray(controller[k], dtype=float)) for k in ("num", "den"))
        except (TypeError, ValueError):
            raise ValueError(f"CONTROLLER: num and den must be lists of numbers, got {controller!r}") from None
        if num.ndim != 1 or den.ndim != 1 or not (np.isfinite(num).all() and np.isfinite(den).all()) \
                or not np.any(den):
            raise ValueError(f"CONTROLLER: num and den must be finite 1-D coefficient lists, den not all 0; "
                             f"got {controller!r}")
        if np.trim_zeros(num, "f").size > np.trim_zeros(den, "f").size:
            raise ValueError("CONTROLLER: C(z) = num/den is improper (numerator degree above the denominator's)")
        return ct.tf(num, den, Ts)
    if isinstance(controller, dict):
        controller = _pid_from_dict(controller, Ts)
    if isinstance(controller, PID):
        if abs(controller.Ts - Ts) > 1e-9 * Ts:
            raise ValueError(f"CONTROLLER: the PID has Ts = {controller.Ts:g} s but the record Ts = {Ts:g} s")
        if controller.Ki == 0 and controller.Kd == 0:
            return ct.tf([float(controller.Kp)], [1.0], Ts)
        return ct.minreal(controller.to_tf(), verbose=False)
    if isinstance(controller, (ct.TransferFunction, ct.StateSpace)):
        sys = ct.tf(controller)
        if not sys.issiso():
            raise ValueError("CONTROLLER: the transfer function must be SISO")
        if sys.dt is None or isinstance(sys.dt, bool) or not sys.dt > 0 or abs(sys.dt - Ts) > 1e-9 * Ts:
            raise ValueError(f"CONTROLLER: a discrete transfer function with dt = Ts = {Ts:g} s is needed, "
                             f"got dt = {sys.dt!r}")
        return sys
    raise ValueError(f"CONTROLLER must be a dict of gains (Kp, Ki, Kd), a PID or a discrete transfer "
                     f"function, got {type(controller).__name__}")


def _pid_from_dict(controller, Ts):
    unknown = sorted(set(controller) - {"Kp", "Ki", "Kd", "derivative", "N", "b", "c"})
    if unknown:
        raise ValueError(f"CONTROLLER: unknown key(s) {unknown}; use Kp, Ki, Kd (derivative, N and the set-point "
                         f"weights b, c optional)")
    gains = {k: controller.get(k, 0.0) for k in ("Kp", "Ki", "Kd")}
    return PID(**gains, Ts=Ts, derivative=controller.get("derivative", "backward"), N=controller.get("N"),
               b=controller.get("b", 1.0), c=controller.get("c", 1.0))


def controller_pair(controller, Ts):
    """The feedback part C(z) and the reference path Cr(z) of a controller spec: ``u = Cr r - C y``.

    Parameters
    ----------
    controller : dict, PID or control.TransferFunction
        See :func:`controller_tf`; a PID (or a dict of gains) with set-point weights ``b``, ``c``
        [-] is a two-degree-of-freedom controller.
    Ts : float
        Sampling time of the record [s].

    Returns
    -------
    C : control.TransferFunction
        :func:`controller_tf`'s C(z) [input_unit/output_unit], ``dt = Ts``.
    Cr : control.TransferFunction or None
        ``b Kp + Ki Ts/(z - 1) + c D(z)`` (:meth:`ehatools.pid.PID.to_tf2`'s first entry, modes
        cancelled by the gains removed) for a spec with ``b`` or ``c`` not 1; None for a
        controller on the error (``Cr = C``).

    Raises
    ------
    ValueError
        As :func:`controller_tf`.
    """
    import control as ct

    if isinstance(controller, dict) and not ({"num", "den"} & set(controller)):
        controller = _pid_from_dict(controller, Ts)
    C = controller_tf(controller, Ts)
    if not (isinstance(controller, PID) and controller.two_dof):
        return C, None
    num, den = controller.bank().reference_polynomials()
    return C, ct.minreal(ct.tf(num[0], den, Ts), verbose=False)


def _two_input(Cr, C, Ts):
    """``u = Cr r - C y`` as one state-space system with inputs (r, y)."""
    import control as ct

    a, b = ct.ss(Cr), ct.ss(C)
    na, nb = a.nstates, b.nstates
    A = np.zeros((na + nb, na + nb))
    A[:na, :na], A[na:, na:] = a.A, b.A
    B = np.zeros((na + nb, 2))
    B[:na, 0], B[na:, 1] = np.asarray(a.B)[:, 0], np.asarray(b.B)[:, 0]
    Cm = np.hstack([np.asarray(a.C).reshape(1, na), -np.asarray(b.C).reshape(1, nb)])
    D = np.array([[float(np.asarray(a.D).ravel()[0]), -float(np.asarray(b.D).ravel()[0])]])
    return ct.ss(A, B, Cm, D, Ts)


def _forced_with_initial(sys, T, U, target, initial):
    """Simulate ``sys`` with inputs ``U`` (n_in, nt); with ``initial="estimate"`` the initial state
    is the least-squares fit of output 0 to ``target``.  Returns (outputs (n_out, nt), x0)."""
    import control as ct

    ss = ct.ss(sys)
    out = np.atleast_2d(ct.forced_response(ss, T, U).outputs)
    nx = ss.nstates
    x0 = np.zeros(nx)
    if initial == "estimate" and nx:
        free = [np.atleast_2d(ct.forced_response(ss, T, np.zeros_like(U), X0=np.eye(nx)[j]).outputs)
                for j in range(nx)]
        F0 = np.column_stack([f[0] for f in free])
        x0, *_ = np.linalg.lstsq(F0, target - out[0], rcond=None)
        out = out + sum(x0[j] * free[j] for j in range(nx))
    return out, x0


def check_controller(controller, data, reference=None, initial="estimate"):
    """How well a controller spec reproduces a record's command: u vs C(r - y) (``Cr r - C y`` for a 2-DOF PID).

    Parameters
    ----------
    controller : dict, PID or control.TransferFunction
        See :func:`controller_tf`; with set-point weights ``b``, ``c`` the command is
        ``Cr(z) r - C(z) y`` (:func:`controller_pair`).
    data : IOData
        The closed-loop record: command ``u`` [input_unit], position ``y`` [output_unit], and
        the reference in ``data.extra`` [output_unit].
    reference : str, int or None
        The reference signal (see :func:`ehatools.record.reference_name`; None: ``"r"``, else the
        record's only extra signal).
    initial : {"estimate", "zero"}
        Controller initial state (an integrator holds the steady command at the start).

    Returns
    -------
    fit : float
        ``100 (1 - ||u - uhat|| / ||u - mean(u)||)`` [%] with ``uhat = C(r - y)`` (or ``Cr r - C y``).
    rms : float
        RMS of ``u - uhat`` [input_unit].
    """
    if not isinstance(data, IOData):
        raise ValueError(f"data must be an IOData record (ehatools.read_csv / load_record), got {type(data).__name__}")
    if initial not in ("estimate", "zero"):
        raise ValueError(f"initial must be 'estimate' or 'zero', got {initial!r}")
    if is_inner_loop(data):
        raise ValueError("check_controller: the record has no command channel (its input is the set point), so "
                         "there is no recorded command to check a controller against")
    C, Cr = controller_pair(controller, data.Ts)
    r = reference_signal(data, reference)
    if Cr is None:
        uhat, _ = _forced_with_initial(C, data.t - data.t0, (r - data.y)[None, :], data.u, initial)
    else:
        uhat, _ = _forced_with_initial(_two_input(Cr, C, data.Ts), data.t - data.t0, np.vstack([r, data.y]),
                                       data.u, initial)
    mismatch = data.u - uhat[0]
    fit = fit_percent(data.u, uhat[0], data.input_name)
    return float(fit), float(np.sqrt(np.mean(mismatch ** 2)))


@dataclass(frozen=True, eq=False)
class ClosedLoopCompare:
    """Result of :func:`compare_closed_loop`.

    Attributes
    ----------
    fit : float
        ``100 (1 - ||y - yhat|| / ||y - mean(y)||)`` [%], the formula of ``compare``.
    t : numpy.ndarray
        Sample times [time_unit].
    r, y, yhat : numpy.ndarray
        Recorded reference, measured and simulated position [output_unit].
    u, uhat : numpy.ndarray
        Recorded and simulated command [input_unit].
    controller : control.TransferFunction
        The controller's feedback part C(z) used.
    command_fit : float
        Fit of ``C(r - y)`` (measured r, y) to the recorded command [%].
    command_rms : float
        RMS of ``u - C(r - y)`` [input_unit].
    command_tolerance : float
        Least ``command_fit`` accepted [%].
    controller_consistent : bool
        ``command_fit >= command_tolerance``.
    initial : str
        ``"estimate"`` or ``"zero"``.
    input_level, output_level : float
        ``u0`` [input_unit], ``y0`` [output_unit] used.
    output_name, output_unit, input_unit, time_unit : str
        Labels for plots.
    reference_controller : control.TransferFunction or None
        The reference path Cr(z) of a 2-DOF PID (``u = Cr r - C y``); None for a controller on
        the error.
    """

    fit: float
    t: np.ndarray
    r: np.ndarray
    y: np.ndarray
    yhat: np.ndarray
    u: np.ndarray
    uhat: np.ndarray
    controller: object
    command_fit: float
    command_rms: float
    command_tolerance: float
    controller_consistent: bool
    initial: str
    input_level: float
    output_level: float
    output_name: str = "y"
    output_unit: str = ""
    input_unit: str = ""
    time_unit: str = "s"
    reference_controller: object = None


def compare_closed_loop(model, data, controller, reference=None, initial="estimate", input_level=None,
                        output_level=0.0, command_tolerance=50.0, on_mismatch="warn"):
    """Validate a model on a closed-loop record: simulate it in the loop with the record's controller.

    Parameters
    ----------
    model : ARXModel or Identification
        The model [output_unit/input_unit]; an :class:`Identification` also supplies
        ``input_level`` and ``output_level``.
    data : IOData
        The raw closed-loop record (validation range): command ``u`` [input_unit], position
        ``y`` [output_unit], reference in ``data.extra`` [output_unit].
    controller : dict, PID or control.TransferFunction
        The controller the record was taken under (see :func:`controller_tf`).
    reference : str, int or None
        The reference signal (see :func:`ehatools.record.reference_name`); default None: the
        signal ``"r"``, else the record's only extra signal (a ``COLUMNS["reference"]`` column).
    initial : {"estimate", "zero"}
        Loop initial state: least squares on the measured output (``compare``'s default) or 0.
    input_level : float, optional
        ``u0`` [input_unit] in ``y = y0 + G (u - u0)``; default ``model.u_offset``.
    output_level : float
        ``y0`` [output_unit]; default 0.
    command_tolerance : float
        Least fit [%] of ``C(r - y)`` to the recorded command for the controller spec to count
        as consistent with the record (default 50).
    on_mismatch : {"warn", "raise"}
        A spec below the tolerance: :class:`ControllerMismatchWarning` (the comparison is still
        made and flagged) or ``ValueError``.

    Returns
    -------
    ClosedLoopCompare

    Raises
    ------
    ValueError
        Bad arguments, model and data with different Ts, a constant output, no reference
        signal, an unstable closed loop, or (``on_mismatch="raise"``) a controller mismatch.

    Notes
    -----
    The model is simulated in the loop with the controller, driven by the recorded reference,
    and compared with the measured output by the fit of :func:`ehatools.validation.compare`,
    ``100 (1 - ||y - yhat|| / ||y - mean(y)||)``.  Closed-loop model (unity feedback, as the
    paper's Fig. 8)::

        y = y0 + G(q) (u - u0),    u = C(q) (r - y)

    with ``G = B/A`` the identified model, ``u0`` its input level (``model.u_offset`` or the
    removed input mean) and ``y0`` its output level (the removed output mean, else 0).  The
    loop is built and simulated by python-control (``interconnect``, ``forced_response``); for
    PID gains ``C`` is :meth:`ehatools.pid.PID.to_tf`, the same controller
    :func:`ehatools.closedloop.simulate_batch` simulates.  A PID with set-point weights ``b``,
    ``c`` runs as ``u = Cr(q) r - C(q) y`` (:meth:`ehatools.pid.PID.to_tf2`); the stage's
    cascade ``u = kv (kp (r - y) - dy/dt)``, for example, is the 2-DOF PD ``Kp = kv kp``,
    ``Kd = kv``, ``b = 1``, ``c = 0``.  With ``initial="estimate"`` (as
    ``compare``'s default) the loop's initial state is the least-squares one, so a record that
    starts at rest away from zero is not penalised for the start-up transient of a zero state.

    Controller check: before it is used, the controller spec is checked against the record
    itself.  ``C(r - y)`` computed from the *measured* r and y (controller initial state
    estimated the same way) must reproduce the recorded command ``u`` with a fit of at least
    ``command_tolerance`` percent (default 50 %: the mismatch's norm at most half the command's
    variation).  A mismatch is never silently used: it is reported in the result
    (``command_fit``, ``command_rms`` in the input's unit, ``controller_consistent``) and by a
    :class:`ControllerMismatchWarning` naming the measured mismatch, or, with
    ``on_mismatch="raise"``, by a ``ValueError``.
    """
    import control as ct

    if isinstance(model, Identification):
        input_level = model.input_level if input_level is None else input_level
        output_level = model.output_level if output_level == 0.0 else output_level
        model = model.model
    if not isinstance(model, ARXModel):
        raise ValueError(f"model must be an ARXModel or Identification, got {type(model).__name__}")
    if not isinstance(data, IOData):
        raise ValueError(f"data must be an IOData record (ehatools.read_csv / load_record), got {type(data).__name__}")
    if not (is_finite_real(command_tolerance) and 0 <= command_tolerance <= 100):
        raise ValueError(f"command_tolerance must be a fit in [0, 100] %, got {command_tolerance!r}")
    if initial not in ("estimate", "zero"):
        raise ValueError(f"initial must be 'estimate' or 'zero', got {initial!r}")
    if on_mismatch not in ("warn", "raise"):
        raise ValueError(f"on_mismatch must be 'warn' or 'raise', got {on_mismatch!r}")
    if abs(model.Ts - data.Ts) > 1e-9 * data.Ts:
        raise ValueError(f"compare_closed_loop: the model has Ts = {model.Ts:g} s but the data Ts = {data.Ts:g} s")
    if np.ptp(data.y) == 0:
        raise ValueError(f"output '{data.output_name}' is constant: the fit is undefined")
    if model.nk < 1:
        raise ValueError(f"compare_closed_loop: the model has no input delay (nk = {model.nk}); a loop around a "
                         "plant with direct feedthrough is algebraic, use nk >= 1")
    u0 = model.u_offset if input_level is None else float(input_level)
    y0 = float(output_level)
    r = reference_signal(data, reference)
    C, Cr = controller_pair(controller, data.Ts)
    cfit, crms = check_controller(C if Cr is None else controller, data, reference, initial)
    consistent = cfit >= command_tolerance
    if not consistent:
        msg = (f"the controller {_describe(controller)} does not reproduce the record's command: "
               f"C(r - y) fits the recorded '{data.input_name}' by {cfit:.1f} % (tolerance "
               f"{command_tolerance:g} %), RMS mismatch {crms:.4g} {data.input_unit}".rstrip())
        if on_mismatch == "raise":
            raise ValueError(msg)
        warnings.warn(msg + "; the closed-loop comparison uses the spec as given", ControllerMismatchWarning,
                      stacklevel=2)

    Ts = data.Ts
    G = ct.ss(model.to_tf())
    G = ct.ss(G.A, G.B, G.C, G.D, Ts, inputs="v", outputs="y")
    if Cr is None:
        Cs = ct.ss(C)
        Cs = ct.ss(Cs.A, Cs.B, Cs.C, Cs.D, Ts, inputs="e", outputs="u")
        loop = ct.interconnect([G, Cs, ct.summing_junction(inputs=["r", "-y"], output="e", dt=Ts),
                                ct.summing_junction(inputs=["u", "-u0"], output="v", dt=Ts)],
                               inplist=["r", "u0"], outlist=["y", "u"])
    else:
        Cs = _two_input(Cr, C, Ts)
        Cs = ct.ss(Cs.A, Cs.B, Cs.C, Cs.D, Ts, inputs=["r", "y"], outputs="u")
        loop = ct.interconnect([G, Cs, ct.summing_junction(inputs=["u", "-u0"], output="v", dt=Ts)],
                               inplist=["r", "u0"], outlist=["y", "u"])
    rho = float(np.max(np.abs(np.linalg.eigvals(loop.A)))) if loop.nstates else 0.0
    if rho >= 1.0:
        raise ValueError(f"compare_closed_loop: the model in the loop with {_describe(controller)} is unstable "
                         f"(largest closed-loop |pole| = {rho:.6g} >= 1)")
    T = data.t - data.t0
    U = np.vstack([r - y0, np.full(data.N, u0)])
    out, _ = _forced_with_initial(loop, T, U, data.y - y0, initial)
    yhat = out[0] + y0
    fit = fit_percent(data.y, yhat, data.output_name)
    return ClosedLoopCompare(fit=float(fit), t=data.t, r=r, y=data.y, yhat=yhat, u=data.u, uhat=out[1],
                             controller=C, command_fit=cfit, command_rms=crms,
                             command_tolerance=float(command_tolerance), controller_consistent=bool(consistent),
                             initial=initial, input_level=u0, output_level=y0, output_name=data.output_name,
                             output_unit=data.output_unit, input_unit=data.input_unit, time_unit=data.time_unit,
                             reference_controller=Cr)


def _describe(controller):
    if isinstance(controller, dict):
        return "{" + ", ".join(f"{k}={v!r}" for k, v in controller.items()) + "}"
    if isinstance(controller, PID):
        weights = f", b={controller.b:g}, c={controller.c:g}" if controller.two_dof else ""
        return f"PID(Kp={controller.Kp:g}, Ki={controller.Ki:g}, Kd={controller.Kd:g}{weights})"
    return "C(z) = " + " ".join(str(controller).split())
