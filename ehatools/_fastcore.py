"""Compiled core of the emulator (private; used by :mod:`ehatools.emulator` only).

The right-hand side of :func:`ehatools.emulator.rhs`, written per column as scalar code.
Within a sample interval the command is held, so the spool follows eq. (9)'s exact
solution; (x_p, v_p, P_L) are integrated by the L-stable Rosenbrock-W method ROS34PW2
(J. Rang and L. Angermann, "New Rosenbrock W-methods of order 3 for partial
differential algebraic equations of index 1", BIT Numer. Math. 45 (2005) 761-787) in its
non-autonomous form, with the analytic Jacobian and error-controlled steps per column.
The whole sampled loop (sensor, PID law, DAC, plant) runs here for every column, so a
run has no per-sample Python overhead.

Every function is compiled by numba with its on-disk cache, so a fresh kernel loads
the machine code instead of compiling it again.
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["N_CONSTS", "C_PS", "C_KQ", "C_DP_LAM", "C_AREA", "C_MASS", "C_VISCOUS", "C_COULOMB", "C_INV_VS",
           "C_GAMMA", "C_LEAKAGE", "C_INV_UMAX", "C_INV_TAU", "C_STROKE", "C_LOAD_FORCE", "C_VALVE_OFFSET",
           "C_COMMAND_GAIN", "PID_FT", "PID_KI_TS", "PID_A_D", "PID_B_D", "PID_C_D", "PID_LO", "PID_HI",
           "PID_X_I", "PID_X_D", "PID_KP", "PID_D_D", "PID_WB", "PID_WC", "PID_R0", "PID_ROWS_1DOF",
           "PID_ROWS_2DOF", "M_GAIN", "M_LSB", "M_HALF", "M_UMAX", "N_MEAS", "REC_U_CMD", "REC_U", "REC_Y",
           "REC_STATES", "N_REC", "step_columns", "run_columns"]

# Rows of the constants array c (N_CONSTS, n), one column per state column (emulator._consts_one gives
# them in this order).  Module-level ints: numba compiles them as constants.
C_PS, C_KQ, C_DP_LAM, C_AREA, C_MASS = 0, 1, 2, 3, 4  # P_s [Pa], K [m^3/(s Pa^0.5)], dp_lam [Pa], A_p [m^2], m [kg]
C_VISCOUS, C_COULOMB, C_INV_VS = 5, 6, 7                    # b [N s/m], F_c [N], 1/v_s [s/m]
C_GAMMA, C_LEAKAGE = 8, 9                                   # 4 beta_e / V_t [Pa/m^3], C_T [m^3/(s Pa)]
C_INV_UMAX, C_INV_TAU, C_STROKE = 10, 11, 12                # 1/u_max [1/V], 1/tau_v [1/s], stroke [m]
C_LOAD_FORCE, C_VALVE_OFFSET, C_COMMAND_GAIN = 13, 14, 15   # constant load [N], null offset [V], [V/unit]
N_CONSTS = 16

# Rows of the PID array pid (PID_ROWS_1DOF or PID_ROWS_2DOF, n), one column per gain set: the
# coefficients of PIDBank (feedthrough, ki*Ts, a_d, b_d, c_d), the command limits (lo > hi: none), the
# controller's states x_i, x_d (read at the start, written at the end), and for a 2-DOF PID kp, d_d,
# the weights 1 - b, 1 - c and the reference origin r0 [cm].
PID_FT, PID_KI_TS, PID_A_D, PID_B_D, PID_C_D, PID_LO, PID_HI, PID_X_I, PID_X_D = range(9)
PID_KP, PID_D_D, PID_WB, PID_WC, PID_R0 = range(9, 14)
PID_ROWS_1DOF, PID_ROWS_2DOF = 9, 14

# Entries of the measurement chain's array meas: sensor gain [V/m], ADC step [V], half the codes, u_max [V].
M_GAIN, M_LSB, M_HALF, M_UMAX = range(4)
N_MEAS = 4

# Rows of the record rec (N_REC, n, N): requested and applied command [V], measurement [cm], then the
# four states x_p, v_p, P_L, x_v from row REC_STATES on.
REC_U_CMD, REC_U, REC_Y, REC_STATES = 0, 1, 2, 3
N_REC = 7

# ROS34PW2 (Rang & Angermann 2005, Table 4): stages k_i solve
#   (I - h g J) k_i = h f(t + alpha_i h, x + sum_j a_ij k_j) + h J sum_j c_ij k_j + gamma_i h^2 f_t,
#   x+ = x + sum_i b_i k_i
_G = 4.3586652150845900e-01
_A21 = 8.7173304301691801e-01
_A31, _A32 = 8.4457060015369423e-01, -1.1299064236484185e-01
_C21 = -8.7173304301691801e-01
_C31, _C32 = -9.0338057013044082e-01, 5.4180672388095326e-02
_C41, _C42, _C43 = 2.4212380706095346e-01, -1.2232505839045147e+00, 5.4526025533510214e-01
_B1, _B2, _B3, _B4 = 2.4212380706095346e-01, -1.2232505839045147e+00, 1.5452602553351020e+00, _G
# the embedded order-2 solution bhat (same table); E = b - bhat
_E1 = _B1 - 3.7810903145819369e-01
_E2 = _B2 - (-9.6042292212423178e-02)
_E3 = _B3 - 0.5
_E4 = _B4 - 2.1793326075422950e-01
# the non-autonomous terms: stage times alpha_i = sum_j a_ij, and gamma_i = sum_j c_ij + g (gamma_1 = g,
# gamma_4 = 0 to rounding, so stage 4 has no f_t term)
_ALPHA2, _ALPHA3 = _A21, _A31 + _A32
_GS2, _GS3 = _C21 + _G, _C31 + _C32 + _G

_jit = numba.njit(cache=True, fastmath=False, nogil=True)


@_jit
def _spool(t, xv0, x_inf, inv_tau):
    """Eq. (9)'s exact solution: the spool [-] at time t [s] into the interval, from xv0 towards x_inf."""
    return x_inf + (xv0 - x_inf) * math.exp(-t * inv_tau)


@_jit
def _rhs(xp, vp, pl, xv, sg, d, c, j, friction, jac):
    """Derivatives of column j's (x_p, v_p, P_L) at spool xv of sign sg: the equations and contact
    rule of emulator.rhs.  With jac, also the non-zero entries (j11, j12, j21, j22, j2v) of the
    Jacobian, j2v = d(dP_L/dt)/dx_v, from the same square roots and tanh (else zeros)."""
    ps, kq, dlam, area, mass = c[C_PS, j], c[C_KQ, j], c[C_DP_LAM, j], c[C_AREA, j], c[C_MASS, j]
    gam, ct, stroke = c[C_GAMMA, j], c[C_LEAKAGE, j], c[C_STROKE, j]
    dp = ps - sg * pl
    r2 = dp * dp + dlam * dlam
    root4 = math.sqrt(math.sqrt(r2))
    s = dp / root4
    force = area * pl - d - c[C_LOAD_FORCE, j]
    th = 0.0
    if friction:
        th = math.tanh(vp * c[C_INV_VS, j])
        force = force - c[C_VISCOUS, j] * vp - c[C_COULOMB, j] * th
    acc = force / mass
    blocked = (xp >= stroke and vp >= 0 and force > 0) or (xp <= 0 and vp <= 0 and force < 0)
    if blocked:
        acc = 0.0
    f2 = gam * ((kq * xv) * s - ct * pl - area * vp)
    if not jac:
        return vp, acc, f2, 0.0, 0.0, 0.0, 0.0, 0.0
    ds = (0.5 * dp * dp + dlam * dlam) / (r2 * root4)     # d s / d dp
    j11, j12 = 0.0, 0.0                    # against a stop the acceleration row is zero
    if not blocked:
        j11 = -(c[C_VISCOUS, j] + c[C_COULOMB, j] * c[C_INV_VS, j] * (1.0 - th * th)) / mass if friction else 0.0
        j12 = area / mass
    return vp, acc, f2, j11, j12, -gam * area, gam * (-kq * sg * xv * ds - ct), gam * kq * s


@_jit
def _project(x, c, j):
    """The stops and the pressure bound of emulator._project, on column j."""
    stroke, ps = c[C_STROKE, j], c[C_PS, j]
    if x[0] <= 0.0:
        x[0] = 0.0
        if x[1] < 0:
            x[1] = 0.0
    elif x[0] >= stroke:
        x[0] = stroke
        if x[1] > 0:
            x[1] = 0.0
    if x[2] > ps:
        x[2] = ps
    elif x[2] < -ps:
        x[2] = -ps


@_jit
def _solve(r0, r1, r2, hg, lu):
    """Solve (I - hg J) k = r for J's structure: lu = the (v_p, P_L) block of I - hg J and
    1 / its determinant; the x_p row is k0 = r0 + hg k1."""
    a11, a12, a21, a22, inv = lu
    k1 = (r1 * a22 - a12 * r2) * inv
    k2 = (a11 * r2 - a21 * r1) * inv
    return r0 + hg * k1, k1, k2


@_jit
def _ros_step(x, t, h, xv0, x_inf, inv_tau, sg, d, c, j, friction, scale):
    """One ROS34PW2 step of length h [s] from t [s] on column j's (x_p, v_p, P_L) = x[:3], in place.

    The spool is eq. (9)'s exact solution (_spool), of sign sg over the step, so the plant is the
    non-autonomous 3-state ODE y' = f(t, y): the stages are evaluated at t + alpha_i h and carry
    gamma_i h^2 f_t, with f_t = df/dx_v dx_v/dt at t.  Returns the scaled error estimate.
    """
    x0, x1, x2 = x[0], x[1], x[2]
    xv = _spool(t, xv0, x_inf, inv_tau)
    f0, f1, f2, j11, j12, j21, j22, j2v = _rhs(x0, x1, x2, xv, sg, d, c, j, friction, True)
    hg = h * _G
    a11, a12, a21, a22 = 1.0 - hg * j11, -hg * j12, -hg * j21, 1.0 - hg * j22
    lu = (a11, a12, a21, a22, 1.0 / (a11 * a22 - a12 * a21))
    ft = h * h * j2v * (x_inf - xv) * inv_tau            # h^2 f_t, on the P_L row only
    # stage i: (I - h g J) k_i = h f(t + alpha_i h, y + sum a_ij k_j) + h J sum c_ij k_j + gamma_i h^2 f_t
    r0, r1, r2 = h * f0, h * f1, h * f2 + _G * ft
    k10, k11, k12 = _solve(r0, r1, r2, hg, lu)
    # stage 2
    f0, f1, f2 = _rhs(x0 + _A21 * k10, x1 + _A21 * k11, x2 + _A21 * k12,
                      _spool(t + _ALPHA2 * h, xv0, x_inf, inv_tau), sg, d, c, j, friction, False)[:3]
    w1, w2 = _C21 * k11, _C21 * k12
    r0, r1, r2 = h * (f0 + w1), h * (f1 + j11 * w1 + j12 * w2), h * (f2 + j21 * w1 + j22 * w2) + _GS2 * ft
    k20, k21, k22 = _solve(r0, r1, r2, hg, lu)
    # stage 3
    f0, f1, f2 = _rhs(x0 + _A31 * k10 + _A32 * k20, x1 + _A31 * k11 + _A32 * k21, x2 + _A31 * k12 + _A32 * k22,
                      _spool(t + _ALPHA3 * h, xv0, x_inf, inv_tau), sg, d, c, j, friction, False)[:3]
    w1, w2 = _C31 * k11 + _C32 * k21, _C31 * k12 + _C32 * k22
    r0, r1, r2 = h * (f0 + w1), h * (f1 + j11 * w1 + j12 * w2), h * (f2 + j21 * w1 + j22 * w2) + _GS3 * ft
    k30, k31, k32 = _solve(r0, r1, r2, hg, lu)
    # stage 4 (a_4 = e_3: evaluated at y + k3, t + h; gamma_4 = 0: no f_t term)
    f0, f1, f2 = _rhs(x0 + k30, x1 + k31, x2 + k32, _spool(t + h, xv0, x_inf, inv_tau), sg, d, c, j, friction,
                      False)[:3]
    w1, w2 = _C41 * k11 + _C42 * k21 + _C43 * k31, _C41 * k12 + _C42 * k22 + _C43 * k32
    r0, r1, r2 = h * (f0 + w1), h * (f1 + j11 * w1 + j12 * w2), h * (f2 + j21 * w1 + j22 * w2)
    k40, k41, k42 = _solve(r0, r1, r2, hg, lu)
    # the embedded solution's difference, sum_i (b_i - bhat_i) k_i, scaled per state
    e0 = _E1 * k10 + _E2 * k20 + _E3 * k30 + _E4 * k40
    e1 = _E1 * k11 + _E2 * k21 + _E3 * k31 + _E4 * k41
    e2 = _E1 * k12 + _E2 * k22 + _E3 * k32 + _E4 * k42
    x[0] = x0 + _B1 * k10 + _B2 * k20 + _B3 * k30 + _B4 * k40
    x[1] = x1 + _B1 * k11 + _B2 * k21 + _B3 * k31 + _B4 * k41
    x[2] = x2 + _B1 * k12 + _B2 * k22 + _B3 * k32 + _B4 * k42
    _project(x, c, j)
    return max(abs(e0) * scale[0], abs(e1) * scale[1], abs(e2) * scale[2])


@_jit
def _sign(v):
    return 1.0 if v > 0 else (-1.0 if v < 0 else 0.0)


@_jit
def _interval(x, u, d, Ts, h0, c, j, friction, lag, scale, max_steps, xs):
    """Advance column j over one sample interval Ts [s] with error-controlled steps.

    The spool follows eq. (9) exactly, x_v(t) = x_inf + (x_v0 - x_inf) exp(-t/tau_v) (with no
    valve lag, x_v = x_inf); where it crosses zero inside the interval the orifice flow has a kink
    (the sign of x_v), and a step ends there.  h0 is the first trial step [s], xs a scratch (3,)
    for the trial step; returns (the next interval's first trial step, steps tried), steps = -1 if
    the state is not finite, -2 if max_steps were not enough.  Every interval starts with a new
    command, so the next one starts with the step this one's first step asked for.
    """
    inv_tau = c[C_INV_TAU, j]
    x_inf = (c[C_COMMAND_GAIN, j] * u - c[C_VALVE_OFFSET, j]) * c[C_INV_UMAX, j]
    xv0 = x[3] if lag else x_inf
    sg1 = _sign(xv0) if xv0 != 0 else _sign(x_inf)      # the spool's sign before and after a crossing
    sg2 = _sign(x_inf) if x_inf != 0 else sg1
    t_end = Ts
    if xv0 * x_inf < 0:
        t_cross = math.log((xv0 - x_inf) / (-x_inf)) / inv_tau
        if t_cross < Ts:
            t_end = t_cross
    t = 0.0
    h = min(h0, Ts)
    h_start = -1.0
    steps = 0
    while t < Ts:
        if steps >= max_steps:
            return h, -2
        first = t < t_end
        stop = t_end if first else Ts
        last = t + h >= stop * (1.0 - 1e-12)
        hh = stop - t if last else h
        for i in range(3):
            xs[i] = x[i]
        err = _ros_step(xs, t, hh, xv0, x_inf, inv_tau, sg1 if first else sg2, d, c, j, friction, scale)
        steps += 1
        if not (err <= 1.0):
            if not math.isfinite(err):
                if hh < 1e-14 * Ts:
                    return h, -1
                h = 0.25 * hh
            else:
                h = hh * max(0.2, 0.9 * err ** (-1.0 / 3.0))
            continue
        for i in range(3):
            x[i] = xs[i]
        t = stop if last else t + hh
        grow = 0.9 * err ** (-1.0 / 3.0) if err > 0 else 5.0
        h_new = hh * min(5.0, grow)
        if last and hh < h:      # a step cut short by the interval's end keeps the trial step it had
            h_new = max(h_new, h)
        if h_start < 0:
            h_start = h_new
        h = h_new
    x[3] = _spool(Ts, xv0, x_inf, inv_tau)
    ok = math.isfinite(x[0]) and math.isfinite(x[1]) and math.isfinite(x[2]) and math.isfinite(x[3])
    return h_start, steps if ok else -1


@_jit
def step_columns(x, u, d, Ts, h, c, friction, lag, scale, max_steps):
    """One sample interval for every column of x (4, n), in place.

    h (n,) holds each column's trial step [s] and is updated.  Returns (first bad column, its
    status: -1 not finite, -2 too many steps), or (-1, 0).
    """
    xs = np.empty(4)
    trial = np.empty(3)
    for j in range(x.shape[1]):
        for i in range(4):
            xs[i] = x[i, j]
        h[j], steps = _interval(xs, u[j], d[j], Ts, h[j], c, j, friction, lag, scale[:, j], max_steps, trial)
        for i in range(4):
            x[i, j] = xs[i]
        if steps < 0:
            return j, steps
    return -1, 0


@_jit
def _quantise(volts, lsb, half, clip):
    code = np.rint(volts / lsb)
    if clip:
        if code < -half:
            code = -half
        elif code > half - 1:
            code = half - 1
    return code * lsb


@_jit
def run_columns(x, r, d, z, Ts, h0, c, meas, pid, closed, friction, lag, noise, quantise, saturate,
                rec, scale, max_steps):
    """The sampled loop of emulator.run_loop over N samples for every column.

    x (4, n) initial states (advanced in place to the end); r, d (n, N) reference [cm] (or the
    open-loop command [V]) and disturbance [N]; z (1 or n, N) sensor noise [V]; meas =
    (gain [V/m], lsb [V], half codes, u_max [V]) at M_GAIN .. M_UMAX; pid (PID_ROWS_1DOF, n) = feedthrough,
    ki*Ts, a_d, b_d, c_d, lo, hi (lo > hi: no limits), x_i, x_d (the controller's states: read at the
    start, written at the end) at PID_FT .. PID_X_D; a 2-DOF PID (set-point weights b, c) adds the rows
    kp, d_d, 1 - b, 1 - c and the reference origin r0 [cm] (PID_KP .. PID_R0, pid (PID_ROWS_2DOF, n)): its
    proportional and derivative terms take e - (1 - b)(r - r0) and e - (1 - c)(r - r0), as
    PIDBank.step; rec (N_REC, n, N) out: u_cmd, u, y, x_p, v_p, P_L, x_v.
    scale (3, n): 1 / tolerance of (x_p, v_p, P_L); h0 (n,) first trial steps [s].
    Returns (column, sample, status) of the first failure (status -1: a state is not finite, -2: the
    step limit), or (-1, -1, 0); and the number of accepted and rejected steps.
    """
    n, N = r.shape
    gain, lsb, half, umax = meas[M_GAIN], meas[M_LSB], meas[M_HALF], meas[M_UMAX]
    xs = np.empty(4)
    trial = np.empty(3)
    total = 0
    shared = z.shape[0] == 1
    two_dof = pid.shape[0] > PID_ROWS_1DOF
    for j in range(n):
        for i in range(4):
            xs[i] = x[i, j]
        ft, kits, ad, bd, cd = pid[PID_FT, j], pid[PID_KI_TS, j], pid[PID_A_D, j], pid[PID_B_D, j], pid[PID_C_D, j]
        lo, hi = pid[PID_LO, j], pid[PID_HI, j]
        xi = pid[PID_X_I, j]
        xd = pid[PID_X_D, j]
        kp, dd, wb, wc, r0 = 0.0, 0.0, 0.0, 0.0, 0.0
        if two_dof:
            kp, dd, wb, wc, r0 = pid[PID_KP, j], pid[PID_D_D, j], pid[PID_WB, j], pid[PID_WC, j], pid[PID_R0, j]
        zj = 0 if shared else j
        h = h0[j]
        sj = scale[:, j]
        for k in range(N):
            volts = xs[0] * gain
            if noise:
                volts = volts + z[zj, k]
            if quantise:
                volts = _quantise(volts, lsb, half, True)
            y = volts / gain * 100.0
            if closed:
                e = r[j, k] - y
                if two_dof:
                    e_p = e - wb * (r[j, k] - r0)
                    e_d = e - wc * (r[j, k] - r0)
                    v = kp * e_p + xi + cd * xd + dd * e_d
                    xd = ad * xd + bd * e_d
                else:
                    v = ft * e + xi + cd * xd
                    xd = ad * xd + bd * e
                di = kits * e
                if lo <= hi:
                    ucmd = min(max(v, lo), hi)
                    if not ((v > hi and di > 0) or (v < lo and di < 0)):
                        xi = xi + di
                else:
                    ucmd = v
                    xi = xi + di
            else:
                ucmd = r[j, k]
            ua = ucmd
            if saturate:
                ua = min(max(ua, -umax), umax)
            if quantise:
                ua = _quantise(ua, lsb, half, saturate)
            rec[REC_U_CMD, j, k] = ucmd
            rec[REC_U, j, k] = ua
            rec[REC_Y, j, k] = y
            for i in range(4):
                rec[REC_STATES + i, j, k] = xs[i]
            h, steps = _interval(xs, ua, d[j, k], Ts, h, c, j, friction, lag, sj, max_steps, trial)
            if steps < 0:
                return j, k, steps, total
            total += steps
        for i in range(4):
            x[i, j] = xs[i]
        pid[PID_X_I, j] = xi
        pid[PID_X_D, j] = xd
    return -1, -1, 0, total
