"""Compiled core of the rig emulator (private; used by :mod:`ehatools.emulator` only).

The right-hand side of :func:`ehatools.emulator.rhs`, written per column as scalar code,
and integrated over each sample interval by the L-stable Rosenbrock-W method ROS34PW2
(J. Rang and L. Angermann, "New Rosenbrock W-methods of order 3 for partial
differential algebraic equations of index 1", BIT Numer. Math. 45 (2005) 761-787),
with a fixed number of steps per interval and the analytic Jacobian.  The whole
sampled loop (sensor, PID law, DAC, plant) runs here for every column, so a run has
no per-sample Python overhead.

Every function is compiled by numba with its on-disk cache, so a fresh kernel loads
the machine code instead of compiling it again.
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["N_CONSTS", "step_columns", "run_columns"]

N_CONSTS = 16   # rows of the constants array, in the order of emulator._consts_one

# ROS34PW2 (Rang & Angermann 2005, Table 4): stages k_i solve
#   (I - h g J) k_i = h f(x + sum_j a_ij k_j) + h J sum_j c_ij k_j,   x+ = x + sum_i b_i k_i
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

_jit = numba.njit(cache=True, fastmath=False, nogil=True)


@_jit
def _rhs(xp, vp, pl, xv, u, d, c, j, friction, lag):
    """Derivatives of column j's state; the same equations and contact rule as emulator.rhs."""
    ps, kq, dlam, area, mass = c[0, j], c[1, j], c[2, j], c[3, j], c[4, j]
    gam, ct, stroke = c[8, j], c[9, j], c[12, j]
    sg = 1.0 if xv > 0 else (-1.0 if xv < 0 else 0.0)
    dp = ps - sg * pl
    q = (kq * xv) * (dp / math.sqrt(math.sqrt(dp * dp + dlam * dlam)))
    force = area * pl - d - c[13, j]
    if friction:
        force = force - c[5, j] * vp - c[6, j] * math.tanh(vp * c[7, j])
    acc = force / mass
    if (xp >= stroke and vp >= 0 and force > 0) or (xp <= 0 and vp <= 0 and force < 0):
        acc = 0.0
    dxv = ((c[15, j] * u - c[14, j]) * c[10, j] - xv) * c[11, j] if lag else 0.0
    return vp, acc, gam * (q - ct * pl - area * vp), dxv


@_jit
def _jacobian(xp, vp, pl, xv, u, d, c, j, friction, lag):
    """The non-zero entries (j11, j12, j21, j22, j23, j33) of the Jacobian of _rhs."""
    ps, kq, dlam, area, mass = c[0, j], c[1, j], c[2, j], c[3, j], c[4, j]
    gam, ct = c[8, j], c[9, j]
    sg = 1.0 if xv > 0 else (-1.0 if xv < 0 else 0.0)
    dp = ps - sg * pl
    r2 = dp * dp + dlam * dlam
    s = dp / math.sqrt(math.sqrt(r2))
    ds = (0.5 * dp * dp + dlam * dlam) / (r2 * math.sqrt(math.sqrt(r2)))     # d s / d dp
    j11 = 0.0
    if friction:
        th = math.tanh(vp * c[7, j])
        j11 = -(c[5, j] + c[6, j] * c[7, j] * (1.0 - th * th)) / mass
    j12 = area / mass
    j21 = -gam * area
    j22 = gam * (-kq * abs(xv) * ds - ct)
    j23 = gam * kq * s
    j33 = -c[11, j] if lag else 0.0
    return j11, j12, j21, j22, j23, j33


@_jit
def _solve(hg, jac, r0, r1, r2, r3):
    """Solve (I - hg J) k = r for the Jacobian's structure (rows x_p, v_p, P_L, x_v)."""
    j11, j12, j21, j22, j23, j33 = jac
    k3 = r3 / (1.0 - hg * j33)
    a11, a12 = 1.0 - hg * j11, -hg * j12
    a21, a22 = -hg * j21, 1.0 - hg * j22
    b2 = r2 + hg * j23 * k3
    det = a11 * a22 - a12 * a21
    k1 = (r1 * a22 - a12 * b2) / det
    k2 = (a11 * b2 - a21 * r1) / det
    k0 = r0 + hg * k1
    return k0, k1, k2, k3


@_jit
def _jv(jac, v0, v1, v2, v3):
    """J v for the Jacobian's structure."""
    j11, j12, j21, j22, j23, j33 = jac
    return v1, j11 * v1 + j12 * v2, j21 * v1 + j22 * v2 + j23 * v3, j33 * v3


@_jit
def _project(x, c, j):
    """The stops and the pressure bound of emulator._project, on column j."""
    stroke, ps = c[12, j], c[0, j]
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
def _ros_step(x, u, d, h, c, j, friction, lag, scale):
    """One ROS34PW2 step of length h [s] on column j's state x (4,), in place."""
    x0, x1, x2, x3 = x[0], x[1], x[2], x[3]
    jac = _jacobian(x0, x1, x2, x3, u, d, c, j, friction, lag)
    hg = h * _G
    f = _rhs(x0, x1, x2, x3, u, d, c, j, friction, lag)
    k10, k11, k12, k13 = _solve(hg, jac, h * f[0], h * f[1], h * f[2], h * f[3])
    # stage 2
    f = _rhs(x0 + _A21 * k10, x1 + _A21 * k11, x2 + _A21 * k12, x3 + _A21 * k13, u, d, c, j, friction, lag)
    w = _jv(jac, _C21 * k10, _C21 * k11, _C21 * k12, _C21 * k13)
    k20, k21, k22, k23 = _solve(hg, jac, h * (f[0] + w[0]), h * (f[1] + w[1]), h * (f[2] + w[2]),
                                h * (f[3] + w[3]))
    # stage 3
    f = _rhs(x0 + _A31 * k10 + _A32 * k20, x1 + _A31 * k11 + _A32 * k21, x2 + _A31 * k12 + _A32 * k22,
             x3 + _A31 * k13 + _A32 * k23, u, d, c, j, friction, lag)
    w = _jv(jac, _C31 * k10 + _C32 * k20, _C31 * k11 + _C32 * k21, _C31 * k12 + _C32 * k22,
            _C31 * k13 + _C32 * k23)
    k30, k31, k32, k33 = _solve(hg, jac, h * (f[0] + w[0]), h * (f[1] + w[1]), h * (f[2] + w[2]),
                                h * (f[3] + w[3]))
    # stage 4 (a_4 = e_3: evaluated at x + k3)
    f = _rhs(x0 + k30, x1 + k31, x2 + k32, x3 + k33, u, d, c, j, friction, lag)
    w = _jv(jac, _C41 * k10 + _C42 * k20 + _C43 * k30, _C41 * k11 + _C42 * k21 + _C43 * k31,
            _C41 * k12 + _C42 * k22 + _C43 * k32, _C41 * k13 + _C42 * k23 + _C43 * k33)
    k40, k41, k42, k43 = _solve(hg, jac, h * (f[0] + w[0]), h * (f[1] + w[1]), h * (f[2] + w[2]),
                                h * (f[3] + w[3]))
    # the embedded solution's difference, sum_i (b_i - bhat_i) k_i, scaled per state
    e0 = _E1 * k10 + _E2 * k20 + _E3 * k30 + _E4 * k40
    e1 = _E1 * k11 + _E2 * k21 + _E3 * k31 + _E4 * k41
    e2 = _E1 * k12 + _E2 * k22 + _E3 * k32 + _E4 * k42
    e3 = _E1 * k13 + _E2 * k23 + _E3 * k33 + _E4 * k43
    err = max(abs(e0) * scale[0], abs(e1) * scale[1], abs(e2) * scale[2], abs(e3) * scale[3])
    x[0] = x0 + _B1 * k10 + _B2 * k20 + _B3 * k30 + _B4 * k40
    x[1] = x1 + _B1 * k11 + _B2 * k21 + _B3 * k31 + _B4 * k41
    x[2] = x2 + _B1 * k12 + _B2 * k22 + _B3 * k32 + _B4 * k42
    x[3] = x3 + _B1 * k13 + _B2 * k23 + _B3 * k33 + _B4 * k43
    x_inf = (c[15, j] * u - c[14, j]) * c[10, j]
    if not lag:
        x[3] = x_inf
    else:        # eq. (9)'s exact solution runs monotonically from x_v to x_inf: keep the step inside
        x[3] = min(max(x[3], min(x3, x_inf)), max(x3, x_inf))
    _project(x, c, j)
    return err


@_jit
def _interval(x, u, d, Ts, h0, c, j, friction, lag, scale, max_steps, xs):
    """Advance column j over one sample interval Ts [s] with error-controlled steps.

    h0 is the first trial step [s], xs a scratch (4,) for the trial step; returns (the next interval's first trial step, steps tried),
    steps = -1 if the state is not finite, -2 if max_steps were not enough.  Every interval starts
    with a new command, so the next one starts with the step this one's first step asked for.
    """
    if not lag:
        x[3] = (c[15, j] * u - c[14, j]) * c[10, j]
    t_end = Ts
    if lag:
        # the spool follows x_v(t) = x_inf + (x_v0 - x_inf) exp(-t/tau_v); where it crosses zero inside
        # the interval the orifice flow has a kink (the sign of x_v): a step ends there
        x_inf = (c[15, j] * u - c[14, j]) * c[10, j]
        if x[3] * x_inf < 0:
            t_cross = math.log((x[3] - x_inf) / (-x_inf)) / c[11, j]
            if t_cross < Ts:
                t_end = t_cross
    t = 0.0
    h = min(h0, Ts)
    h_start = -1.0
    steps = 0
    while t < Ts:
        if steps >= max_steps:
            return h, -2
        stop = t_end if t < t_end else Ts
        last = t + h >= stop * (1.0 - 1e-12)
        hh = stop - t if last else h
        for i in range(4):
            xs[i] = x[i]
        err = _ros_step(xs, u, d, hh, c, j, friction, lag, scale)
        steps += 1
        if not (err <= 1.0):
            if not math.isfinite(err):
                if hh < 1e-14 * Ts:
                    return h, -1
                h = 0.25 * hh
            else:
                h = hh * max(0.2, 0.9 * err ** (-1.0 / 3.0))
            continue
        for i in range(4):
            x[i] = xs[i]
        t = stop if last else t + hh
        grow = 0.9 * err ** (-1.0 / 3.0) if err > 0 else 5.0
        h_new = hh * min(5.0, grow)
        if last and hh < h:      # a step cut short by the interval's end keeps the trial step it had
            h_new = max(h_new, h)
        if h_start < 0:
            h_start = h_new
        h = h_new
    ok = math.isfinite(x[0]) and math.isfinite(x[1]) and math.isfinite(x[2]) and math.isfinite(x[3])
    return h_start, steps if ok else -1


@_jit
def step_columns(x, u, d, Ts, h, c, friction, lag, scale, max_steps):
    """One sample interval for every column of x (4, n), in place.

    h (n,) holds each column's trial step [s] and is updated.  Returns (first bad column, its
    status: -1 not finite, -2 too many steps), or (-1, 0).
    """
    xs = np.empty(4)
    trial = np.empty(4)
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
    (gain [V/m], lsb [V], half codes, u_max [V]); pid (7, n) = feedthrough, ki*Ts, a_d, b_d,
    c_d, lo, hi (lo > hi: no limits); rec (7, n, N) out: u_cmd, u, y, x_p, v_p, P_L, x_v.
    scale (4, n): 1 / (tolerance x state scale); h0 (n,) first trial steps [s].
    Returns (column, sample, status) of the first failure (status -1: a state is not finite, -2: the
    step limit), or (-1, -1, 0); and the number of accepted and rejected steps.
    """
    n, N = r.shape
    gain, lsb, half, umax = meas[0], meas[1], meas[2], meas[3]
    xs = np.empty(4)
    trial = np.empty(4)
    total = 0
    shared = z.shape[0] == 1
    for j in range(n):
        for i in range(4):
            xs[i] = x[i, j]
        xi = 0.0
        xd = 0.0
        ft, kits, ad, bd, cd, lo, hi = pid[0, j], pid[1, j], pid[2, j], pid[3, j], pid[4, j], pid[5, j], pid[6, j]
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
            rec[0, j, k] = ucmd
            rec[1, j, k] = ua
            rec[2, j, k] = y
            for i in range(4):
                rec[3 + i, j, k] = xs[i]
            h, steps = _interval(xs, ua, d[j, k], Ts, h, c, j, friction, lag, sj, max_steps, trial)
            if steps < 0:
                return j, k, steps, total
            total += steps
        for i in range(4):
            x[i, j] = xs[i]
    return -1, -1, 0, total
