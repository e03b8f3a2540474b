"""The kernels of the filters quaternion, tilt_compass, mahony and madgwick: each one's state and
parameter records, its one-sample ``<name>_step`` and its ``run_<name>`` loop (docs/DESIGN.md,
"The fusion core"). Each loop is written out since numba caches neither closures nor functions
passed as arguments.
"""

from __future__ import annotations

import math

import numpy as np

from ..jit import decorator, entry, kernel_module

_PLAIN = globals().get("_PLAIN", False)  # set by load_plain() before this source runs
_jit, _jit_loop, COMPILED = decorator(_PLAIN)
_jit_entry = entry(_PLAIN)  # the one-sample steps: called from Python too
Q = kernel_module(".quat", _PLAIN, __package__)
qmul, qnorm, qintegrate, to_earth, down_in_body = Q.qmul, Q.qnorm, Q.qintegrate, Q.to_earth, Q.down_in_body
from_euler, tilt_compensated_heading = Q.from_euler, Q.tilt_compensated_heading
RULES = kernel_module(".rules", _PLAIN, __package__)
rules, after, STEP, BACKWARDS, DONE = RULES.rules, RULES.after, RULES.STEP, RULES.BACKWARDS, RULES.DONE
I_ACC_BAD, I_MAG_BAD = RULES.I_ACC_BAD, RULES.I_MAG_BAD
MC = kernel_module(".mag_check", _PLAIN, __package__)
mag_check = MC.mag_check

Q_FIELD = ("q", "f8", (4,))  # attitude body -> NED, [w, x, y, z]
BIAS_FIELD = ("bias", "f8", (3,))  # gyro-bias estimate, rad/s
QUATERNION_STATE = np.dtype([Q_FIELD], align=True)
QUATERNION_PARAMS = np.dtype([], align=True)
TILT_COMPASS_STATE = np.dtype([Q_FIELD, ("heading", "f8")], align=True)  # the last magnetic heading, rad
TILT_COMPASS_PARAMS = np.dtype([("use_mag", "f8")], align=True)  # 0: heading 0 (6-axis)
MAHONY_STATE = np.dtype(
    [Q_FIELD, BIAS_FIELD, *MC.FIELDS, ("mag_disturbed", "f8")],  # flags.mag_disturbed
    align=True,
)
MAHONY_PARAMS = np.dtype(
    [
        ("kp", "f8"),  # rad/s per unit error
        ("ki", "f8"),  # rad/s² per unit error
        ("k_mag", "f8"),  # weight of the heading error
        ("bias_learn_g", "f8"),  # g: the bias integrates only while |f| is this close to 1 g
        ("gravity", "f8"),  # m/s²
        ("bias_max", "f8"),  # rad/s, the bias clamp
        ("mag_rejection", "f8"),  # 1: the field check (mag_check)
    ],
    align=True,
)
MADGWICK_STATE = np.dtype([Q_FIELD, BIAS_FIELD], align=True)
MADGWICK_PARAMS = np.dtype([("beta", "f8"), ("zeta", "f8")], align=True)  # rad/s, rad/s²


# ------------------------------------------------------------------ quaternion (quaternion.py)


@_jit_entry
def quaternion_step(S, P, W, dt, gyr, acc, mag, i, acc_ok, mag_ok, v, info):
    """Seed eq. 3.26 solved over the step, eq. 3.27's normalisation."""
    if dt > 0.0:
        q = S[0].q
        q[0], q[1], q[2], q[3] = qintegrate(q[0], q[1], q[2], q[3], gyr[i, 0], gyr[i, 1], gyr[i, 2], dt)
    info[I_ACC_BAD] = 1.0  # neither sensor corrects this filter
    info[I_MAG_BAD] = 1.0


@_jit_loop
def run_quaternion(S, P, t, gyr, acc, mag, speed, has_mag, use_mag, has_speed, max_dt, start, out, info):
    W = np.empty(1)
    for i in range(start, t.shape[0]):
        code, dt, acc_ok, mag_ok = rules(t, gyr, acc, mag, i, has_mag, use_mag, max_dt, info)
        if code == STEP:
            quaternion_step(S, P, W, dt, gyr, acc, mag, i, acc_ok, mag_ok, 0.0, info)
        stop = after(out, i, code, S[0].q, acc_ok, mag_ok, info)
        if stop != DONE:
            return (i if stop == BACKWARDS else i + 1), stop
    return t.shape[0], DONE


# ------------------------------------------------------------------ tilt_compass (tilt_compass.py)


@_jit_entry
def tilt_compass_step(S, P, W, dt, gyr, acc, mag, i, acc_ok, mag_ok, v, info):
    """Roll and pitch from gravity, heading from the tilt-compensated field (seed 6.3)."""
    if not acc_ok:
        return
    s = S[0]
    a0, a1, a2 = acc[i, 0], acc[i, 1], acc[i, 2]
    n = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    dx, dy, dz = -a0 / n, -a1 / n, -a2 / n
    roll = math.atan2(dy, dz)
    pitch = math.asin(min(1.0, max(-1.0, -dx)))
    if mag_ok:
        s.heading = tilt_compensated_heading(mag[i, 0], mag[i, 1], mag[i, 2], roll, pitch)
    elif P[0].use_mag == 0.0:
        s.heading = 0.0
    q = s.q
    q[0], q[1], q[2], q[3] = from_euler(roll, pitch, s.heading)


@_jit_loop
def run_tilt_compass(S, P, t, gyr, acc, mag, speed, has_mag, use_mag, has_speed, max_dt, start, out, info):
    W = np.empty(1)
    for i in range(start, t.shape[0]):
        code, dt, acc_ok, mag_ok = rules(t, gyr, acc, mag, i, has_mag, use_mag, max_dt, info)
        if code == STEP:
            tilt_compass_step(S, P, W, dt, gyr, acc, mag, i, acc_ok, mag_ok, 0.0, info)
        stop = after(out, i, code, S[0].q, acc_ok, mag_ok, info)
        if stop != DONE:
            return (i if stop == BACKWARDS else i + 1), stop
    return t.shape[0], DONE


# ------------------------------------------------------------------ mahony (mahony.py)


@_jit_entry
def mahony_step(S, P, W, dt, gyr, acc, mag, i, acc_ok, mag_ok, v, info):
    """Mahony et al. 2008, explicit complementary filter: the correction a × v (+ k_mag δψ v for the
    field's heading), PI on it, the gyro bias clamped."""
    s, p = S[0], P[0]
    q, b = s.q, s.bias
    qw, qx, qy, qz = q[0], q[1], q[2], q[3]
    ki = p.ki
    vx, vy, vz = down_in_body(qw, qx, qy, qz)
    ex = ey = ez = 0.0
    if acc_ok:
        a0, a1, a2 = acc[i, 0], acc[i, 1], acc[i, 2]
        n = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
        if abs(n - p.gravity) > p.bias_learn_g * p.gravity:
            ki = 0.0  # a sustained acceleration is not gyro bias
        ax, ay, az = -a0 / n, -a1 / n, -a2 / n
        ex += ay * vz - az * vy
        ey += az * vx - ax * vz
        ez += ax * vy - ay * vx
    s.mag_disturbed = 0.0
    if mag_ok:
        h0, h1, h2 = to_earth(qw, qx, qy, qz, mag[i, 0], mag[i, 1], mag[i, 2])
        if p.mag_rejection > 0.0 and not mag_check(s, h0, h1, h2, dt):
            s.mag_disturbed = 1.0
            info[I_MAG_BAD] = 1.0
        elif h0 * h0 + h1 * h1 > 0.0:
            dpsi = p.k_mag * math.atan2(-h1, h0)
            ex += dpsi * vx
            ey += dpsi * vy
            ez += dpsi * vz
    if ki > 0.0 and dt > 0.0:
        lim = p.bias_max
        b[0] = min(lim, max(-lim, b[0] - ki * ex * dt))
        b[1] = min(lim, max(-lim, b[1] - ki * ey * dt))
        b[2] = min(lim, max(-lim, b[2] - ki * ez * dt))
    if dt > 0.0:
        kp = p.kp
        w0, w1, w2 = gyr[i, 0] - b[0] + kp * ex, gyr[i, 1] - b[1] + kp * ey, gyr[i, 2] - b[2] + kp * ez
        q[0], q[1], q[2], q[3] = qintegrate(qw, qx, qy, qz, w0, w1, w2, dt)


@_jit_loop
def run_mahony(S, P, t, gyr, acc, mag, speed, has_mag, use_mag, has_speed, max_dt, start, out, info):
    W = np.empty(1)
    for i in range(start, t.shape[0]):
        code, dt, acc_ok, mag_ok = rules(t, gyr, acc, mag, i, has_mag, use_mag, max_dt, info)
        if code == STEP:
            mahony_step(S, P, W, dt, gyr, acc, mag, i, acc_ok, mag_ok, 0.0, info)
        stop = after(out, i, code, S[0].q, acc_ok, mag_ok, info)
        if stop != DONE:
            return (i if stop == BACKWARDS else i + 1), stop
    return t.shape[0], DONE


# ------------------------------------------------------------------ madgwick (madgwick.py)


@_jit
def madgwick_gradient(qw, qx, qy, qz, a0, a1, a2, mag_ok, m0, m1, m2):
    """Normalised gradient Jᵀ f / |Jᵀ f| of Madgwick 2010 eq. 34 (25, 45-46 with the field)."""
    n = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    ax, ay, az = -a0 / n, -a1 / n, -a2 / n
    f1 = 2.0 * (qx * qz - qw * qy) - ax
    f2 = 2.0 * (qw * qx + qy * qz) - ay
    f3 = 2.0 * (0.5 - qx * qx - qy * qy) - az
    gw = -2.0 * qy * f1 + 2.0 * qx * f2
    gx = 2.0 * qz * f1 + 2.0 * qw * f2 - 4.0 * qx * f3
    gy = -2.0 * qw * f1 + 2.0 * qz * f2 - 4.0 * qy * f3
    gz = 2.0 * qx * f1 + 2.0 * qy * f2
    if mag_ok:
        n = math.sqrt(m0 * m0 + m1 * m1 + m2 * m2)
        mx, my, mz = m0 / n, m1 / n, m2 / n
        h0, h1, h2 = to_earth(qw, qx, qy, qz, mx, my, mz)
        bx = math.sqrt(h0 * h0 + h1 * h1)
        bz = h2
        f4 = 2.0 * bx * (0.5 - qy * qy - qz * qz) + 2.0 * bz * (qx * qz - qw * qy) - mx
        f5 = 2.0 * bx * (qx * qy - qw * qz) + 2.0 * bz * (qw * qx + qy * qz) - my
        f6 = 2.0 * bx * (qw * qy + qx * qz) + 2.0 * bz * (0.5 - qx * qx - qy * qy) - mz
        gw += -2.0 * bz * qy * f4 + (-2.0 * bx * qz + 2.0 * bz * qx) * f5 + 2.0 * bx * qy * f6
        gx += 2.0 * bz * qz * f4 + (2.0 * bx * qy + 2.0 * bz * qw) * f5 + (2.0 * bx * qz - 4.0 * bz * qx) * f6
        gy += (
            (-4.0 * bx * qy - 2.0 * bz * qw) * f4
            + (2.0 * bx * qx + 2.0 * bz * qz) * f5
            + (2.0 * bx * qw - 4.0 * bz * qy) * f6
        )
        gz += (-4.0 * bx * qz + 2.0 * bz * qx) * f4 + (-2.0 * bx * qw + 2.0 * bz * qy) * f5 + 2.0 * bx * qx * f6
    norm = math.sqrt(gw * gw + gx * gx + gy * gy + gz * gz)
    if norm < 1e-15:
        return 0.0, 0.0, 0.0, 0.0
    return gw / norm, gx / norm, gy / norm, gz / norm


@_jit_entry
def madgwick_step(S, P, W, dt, gyr, acc, mag, i, acc_ok, mag_ok, v, info):
    """Madgwick 2010 eq. 42-44, and 47-49 when ζ > 0."""
    if dt <= 0.0:
        return
    s, p = S[0], P[0]
    q, b = s.q, s.bias
    qw, qx, qy, qz = q[0], q[1], q[2], q[3]
    sw = sx = sy = sz = 0.0
    if acc_ok:
        m0 = m1 = m2 = 0.0
        if mag_ok:
            m0, m1, m2 = mag[i, 0], mag[i, 1], mag[i, 2]
        sw, sx, sy, sz = madgwick_gradient(qw, qx, qy, qz, acc[i, 0], acc[i, 1], acc[i, 2], mag_ok, m0, m1, m2)
        zeta = p.zeta
        if zeta > 0.0:
            _, e1, e2, e3 = qmul(qw, -qx, -qy, -qz, sw, sx, sy, sz)
            b[0] = b[0] + 2.0 * zeta * e1 * dt
            b[1] = b[1] + 2.0 * zeta * e2 * dt
            b[2] = b[2] + 2.0 * zeta * e3 * dt
    dw, dx, dy, dz = qmul(qw, qx, qy, qz, 0.0, gyr[i, 0] - b[0], gyr[i, 1] - b[1], gyr[i, 2] - b[2])
    beta = p.beta
    dw = 0.5 * dw - beta * sw
    dx = 0.5 * dx - beta * sx
    dy = 0.5 * dy - beta * sy
    dz = 0.5 * dz - beta * sz
    q[0], q[1], q[2], q[3] = qnorm(qw + dw * dt, qx + dx * dt, qy + dy * dt, qz + dz * dt)


@_jit_loop
def run_madgwick(S, P, t, gyr, acc, mag, speed, has_mag, use_mag, has_speed, max_dt, start, out, info):
    W = np.empty(1)
    for i in range(start, t.shape[0]):
        code, dt, acc_ok, mag_ok = rules(t, gyr, acc, mag, i, has_mag, use_mag, max_dt, info)
        if code == STEP:
            madgwick_step(S, P, W, dt, gyr, acc, mag, i, acc_ok, mag_ok, 0.0, info)
        stop = after(out, i, code, S[0].q, acc_ok, mag_ok, info)
        if stop != DONE:
            return (i if stop == BACKWARDS else i + 1), stop
    return t.shape[0], DONE
