"""The arithmetic of the filters quaternion, tilt_compass, madgwick and dcm (and the batch loops of
mahony and ekf), as scalar code that numba compiles; the same source loads as plain Python too
(:func:`reference_module`; and as the fallback without numba).

Each filter is one ``<name>_step(S, P, W, dt, gyr, acc, mag, i, acc_ok, mag_ok, v, info)`` over
sample ``i`` (made of named routines where the method has them: the dcm's Matrix_update, Normalize,
Drift_correction), and one ``run_<name>`` loop that applies the shared input rules
(:mod:`.rules`) around it. :class:`~.compiled.KernelFilter` calls the step for ``update`` and the
loop for ``run``. A filter's state is one float64 array ``S`` and its parameters one float64 array
``P`` (layouts below), the scratch space ``W``; ``v`` is the forward speed (m/s).

The loops differ only in the step they call: numba caches neither closures nor functions passed
as arguments, so each is written out. Functions compile on first call only (per filter) and are
cached on disk, keyed by every kernel source (:mod:`.jit`), so a filter nobody runs costs nothing.
"""

from __future__ import annotations

import math

import numpy as np

from .jit import (  # noqa: F401
    BACKWARDS,
    BROKEN,
    DONE,
    I_ACC_BAD,
    I_DT,
    I_GAP,
    I_MAG_BAD,
    I_SKIPPED,
    I_T_PREV,
    decorator,
    entry,
    kernel_module,
    load_plain,
)

_PLAIN = globals().get("_PLAIN", False)  # set by load_plain() before this source runs
_jit, _jit_loop, COMPILED = decorator(_PLAIN)
_jit_entry = entry(_PLAIN)  # the one-sample steps: called from Python too
Q = kernel_module("quat", _PLAIN)
qmul, qnorm, qexp, qintegrate = Q.qmul, Q.qnorm, Q.qexp, Q.qintegrate
to_earth, down_in_body, from_euler, tilt_compensated_heading, dcm_to_quat = (
    Q.to_earth,
    Q.down_in_body,
    Q.from_euler,
    Q.tilt_compensated_heading,
    Q.dcm_to_quat,
)
RULES = kernel_module("rules", _PLAIN)
rules, after = RULES.rules, RULES.after
SKIP, STEP, BACK, I_REASON, N_INFO = RULES.SKIP, RULES.STEP, RULES.BACK, RULES.I_REASON, RULES.N_INFO
(
    R_NONE,
    R_SKIPPED,
    R_GAP,
    R_ACC_UNUSABLE,
    R_DCM_WEIGHT0,
    R_EKF_ACC_AGAIN,
    R_EKF_ACC_GATE,
    R_EKF_MAG_RESET,
    R_EKF_MAG_GATE,
    R_EKF_MAG_DIST,
) = (
    RULES.R_NONE,
    RULES.R_SKIPPED,
    RULES.R_GAP,
    RULES.R_ACC_UNUSABLE,
    RULES.R_DCM_WEIGHT0,
    RULES.R_EKF_ACC_AGAIN,
    RULES.R_EKF_ACC_GATE,
    RULES.R_EKF_MAG_RESET,
    RULES.R_EKF_MAG_GATE,
    RULES.R_EKF_MAG_DIST,
)


# -- state layouts. Quaternion-state filters: q at 0..3, then their own.
S_Q = 0
S_BIAS = 4  # mahony, madgwick, ekf: gyro bias (rad/s)
N_STATE_QUATERNION = 4
S_HEADING = 4  # tilt_compass: the last magnetic heading
N_STATE_TILT = 5
N_STATE_BIAS = 7  # madgwick
S_MAHONY_MAG = 7  # 5: the field check's state (mag_check)
S_MAHONY_DIST = 12  # flags.mag_disturbed
N_STATE_MAHONY = 13
# ekf
S_P = 7  # 36: error-state covariance, row-major 6 x 6
S_DT_EST = 43
S_ACC_REJ = 44  # s outside the accelerometer gate
S_MAG_REJ = 45
S_MAG_DIST = 46  # flags.mag_disturbed (kept across skipped samples)
S_MAG_NORM = 47  # learned field strength (the magnetometer's units; 0: none yet)
S_EKF_MAG = 48  # 5: the field check's state (mag_check)
N_STATE_EKF = 53
# dcm
D_R = 0  # 9: the DCM, row-major
D_OFFSET = 9  # 3: gyro offset from a still period
D_FOUND = 12
D_SUMS = 13  # 14: still-block sums
D_STILL_T = 27
D_OMEGA_P = 28  # 3
D_OMEGA_I = 31  # 3
D_WEIGHT = 34
D_ERR_RP = 35  # 3
D_ERR_YAW = 38  # 3
D_MAG_HEADING = 41
D_REST = 42  # flags.rest
N_STATE_DCM = 43

# -- parameter layouts
TP_USE_MAG = 0  # tilt_compass
N_PARAMS_TILT = 1
MP_KP, MP_KI, MP_KMAG, MP_LEARN_G, MP_GRAVITY, MP_BIAS_MAX, MP_MAG_REJ = range(7)  # mahony
N_PARAMS_MAHONY = 7
GP_BETA, GP_ZETA = range(2)  # madgwick
N_PARAMS_MADGWICK = 2
(
    EP_GYRO_NOISE,
    EP_BIAS_WALK,
    EP_ACC_NOISE,
    EP_ACC_MOTION,
    EP_MAG_NOISE,
    EP_MAG_DIST,
    EP_GATE_ACC,
    EP_GATE_MAG,
    EP_ACC_TIMEOUT,
    EP_MAG_TIMEOUT,
    EP_LEARN_G,
    EP_GRAVITY,
    EP_LEARN_RATE,
    EP_MAG_FIELD,
    EP_MAG_REJ,
) = range(15)  # ekf
N_PARAMS_EKF = 15
EKF_MAG_NORM_TAU = 10.0  # s, time constant of the learned field strength
(
    DP_KP_RP,
    DP_KI_RP,
    DP_KP_YAW,
    DP_KI_YAW,
    DP_GRAVITY,
    DP_CENTRIPETAL,
    DP_STILL_WINDOW,
    DP_STILL_GYRO_STD,
    DP_STILL_ACC_STD,
    DP_STILL_MAX_OFFSET,
    DP_SPEED,
) = range(11)  # dcm; DP_SPEED: the held speed
N_PARAMS_DCM = 11

SKETCH_DT = 0.02  # dcm.SKETCH_DT
SKETCH_COUNTS_PER_G = 256.0
STILL_G_TOLERANCE = 0.1


# ------------------------------------------------------------------ scalar rotation helpers
# Scalar forms of rotation.py's per-sample kernels (the tests check them against it).


@_jit
def get_q(S):
    return S[S_Q], S[S_Q + 1], S[S_Q + 2], S[S_Q + 3]


@_jit
def set_q(S, w, x, y, z):
    S[S_Q] = w
    S[S_Q + 1] = x
    S[S_Q + 2] = y
    S[S_Q + 3] = z


# ------------------------------------------------------------------ quaternion (quaternion.py)


@_jit_entry
def quaternion_step(S, P, W, dt, gyr, acc, mag, i, acc_ok, mag_ok, v, info):
    """Seed eq. 3.26 solved over the step, eq. 3.27's normalisation."""
    if dt > 0.0:
        w, x, y, z = get_q(S)
        w, x, y, z = qintegrate(w, x, y, z, gyr[i, 0], gyr[i, 1], gyr[i, 2], dt)
        set_q(S, w, x, y, z)
    info[I_ACC_BAD] = 1.0  # neither sensor corrects this filter
    info[I_MAG_BAD] = 1.0


@_jit_loop
def run_quaternion(S, P, t, gyr, acc, mag, speed, has_mag, use_mag, has_speed, max_dt, start, out, info):
    W = np.empty(1)
    for i in range(start, t.shape[0]):
        code, dt, acc_ok, mag_ok = rules(t, gyr, acc, mag, i, has_mag, use_mag, max_dt, info)
        if code == STEP:
            quaternion_step(S, P, W, dt, gyr, acc, mag, i, acc_ok, mag_ok, 0.0, info)
        stop = after(out, i, code, get_q(S), acc_ok, mag_ok, info)
        if stop != DONE:
            return (i if stop == BACKWARDS else i + 1), stop
    return t.shape[0], DONE


# ------------------------------------------------------------------ tilt_compass (tilt_compass.py)


@_jit_entry
def tilt_compass_step(S, P, W, dt, gyr, acc, mag, i, acc_ok, mag_ok, v, info):
    """Roll and pitch from gravity, heading from the tilt-compensated field (seed 6.3)."""
    if not acc_ok:
        return
    a0, a1, a2 = acc[i, 0], acc[i, 1], acc[i, 2]
    n = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    dx, dy, dz = -a0 / n, -a1 / n, -a2 / n
    roll = math.atan2(dy, dz)
    pitch = math.asin(min(1.0, max(-1.0, -dx)))
    if mag_ok:
        S[S_HEADING] = tilt_compensated_heading(mag[i, 0], mag[i, 1], mag[i, 2], roll, pitch)
    elif P[TP_USE_MAG] == 0.0:
        S[S_HEADING] = 0.0
    w, x, y, z = from_euler(roll, pitch, S[S_HEADING])
    set_q(S, w, x, y, z)


@_jit_loop
def run_tilt_compass(S, P, t, gyr, acc, mag, speed, has_mag, use_mag, has_speed, max_dt, start, out, info):
    W = np.empty(1)
    for i in range(start, t.shape[0]):
        code, dt, acc_ok, mag_ok = rules(t, gyr, acc, mag, i, has_mag, use_mag, max_dt, info)
        if code == STEP:
            tilt_compass_step(S, P, W, dt, gyr, acc, mag, i, acc_ok, mag_ok, 0.0, info)
        stop = after(out, i, code, get_q(S), acc_ok, mag_ok, info)
        if stop != DONE:
            return (i if stop == BACKWARDS else i + 1), stop
    return t.shape[0], DONE


# ------------------------------------------------------------------ the field check (mahony, ekf)
# The magnetic-disturbance check the default filter makes, for mahony and ekf (issue 20).
#
# As in the default filter ([VQF] magnetic disturbance rejection, ``decoupled_kernel.mag_update``): the
# field's norm and dip in the earth frame are compared with a learned reference; outside
# ``MC_NORM_TH`` (share of the norm) or ``MC_DIP_TH`` the field is disturbed and the heading is not
# corrected from it; it is trusted again after ``MC_MIN_UNDIST`` within the thresholds, when the
# reference follows it with ``MC_REF_TAU``; after ``MC_MAX_REJECT`` of rejection in a row the field is
# taken as the new reference (the heading is never frozen for ever). The first field is the first
# reference. The thresholds are the default filter's defaults.
#
# Two departures, both because these filters carry the attitude the dip is measured with: the first
# reference follows the field fully for ``MC_FIRST_T`` (a filter started from a wrong attitude
# converges meanwhile, and a reference taken at the wrong attitude would reject the right one
# afterwards); and after ``MC_MAX_REJECT`` of rejection in a row the field is trusted again with the
# reference left as it was (VQF resumes slowed corrections then; the default filter also adopts a
# homogeneous new field as the reference, which these filters do not).
#
# ``mag_check`` keeps five floats in the filter's state: norm, dip, rejected s, undisturbed s, s
# since the first field (norm 0: none yet).
MC_NORM_TH = 0.1  # decoupled: mag_norm_th
MC_DIP_TH = math.radians(10.0)
MC_MIN_UNDIST = 0.5
MC_MAX_REJECT = 60.0
MC_REF_TAU = 20.0
MC_FIRST_T = 5.0


@_jit
def mag_check(S, b, h0, h1, h2, dt):
    """Is the earth-frame field h trusted? (the check above, on its state at S[b:b+5])"""
    n = math.sqrt(h0 * h0 + h1 * h1 + h2 * h2)
    if not n > 0.0:
        return False
    dip = math.asin(max(-1.0, min(1.0, h2 / n)))
    if S[b] <= 0.0 or S[b + 4] < MC_FIRST_T:
        S[b], S[b + 1], S[b + 2], S[b + 3] = n, dip, 0.0, MC_MIN_UNDIST
        S[b + 4] += dt
        return True
    if abs(n - S[b]) < MC_NORM_TH * S[b] and abs(dip - S[b + 1]) < MC_DIP_TH:
        S[b + 3] += dt
        if S[b + 3] >= MC_MIN_UNDIST:
            k = min(1.0, dt / MC_REF_TAU)
            S[b] += k * (n - S[b])
            S[b + 1] += k * (dip - S[b + 1])
            S[b + 2] = 0.0
            return True
        return False
    S[b + 3] = 0.0
    S[b + 2] += dt
    return S[b + 2] >= MC_MAX_REJECT


# ------------------------------------------------------------------ mahony (mahony.py)


@_jit_entry
def mahony_step(S, P, W, dt, gyr, acc, mag, i, acc_ok, mag_ok, v, info):
    """Mahony et al. 2008, explicit complementary filter: the correction a × v (+ k_mag δψ v for the
    field's heading), PI on it, the gyro bias clamped."""
    qw, qx, qy, qz = get_q(S)
    ki = P[MP_KI]
    vx, vy, vz = down_in_body(qw, qx, qy, qz)
    ex = ey = ez = 0.0
    if acc_ok:
        a0, a1, a2 = acc[i, 0], acc[i, 1], acc[i, 2]
        n = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
        if abs(n - P[MP_GRAVITY]) > P[MP_LEARN_G] * P[MP_GRAVITY]:
            ki = 0.0  # a sustained acceleration is not gyro bias
        ax, ay, az = -a0 / n, -a1 / n, -a2 / n
        ex += ay * vz - az * vy
        ey += az * vx - ax * vz
        ez += ax * vy - ay * vx
    S[S_MAHONY_DIST] = 0.0
    if mag_ok:
        h0, h1, h2 = to_earth(qw, qx, qy, qz, mag[i, 0], mag[i, 1], mag[i, 2])
        if P[MP_MAG_REJ] > 0.0 and not mag_check(S, S_MAHONY_MAG, h0, h1, h2, dt):
            S[S_MAHONY_DIST] = 1.0
            info[I_MAG_BAD] = 1.0
        elif h0 * h0 + h1 * h1 > 0.0:
            dpsi = P[MP_KMAG] * math.atan2(-h1, h0)
            ex += dpsi * vx
            ey += dpsi * vy
            ez += dpsi * vz
    if ki > 0.0 and dt > 0.0:
        lim = P[MP_BIAS_MAX]
        S[S_BIAS] = min(lim, max(-lim, S[S_BIAS] - ki * ex * dt))
        S[S_BIAS + 1] = min(lim, max(-lim, S[S_BIAS + 1] - ki * ey * dt))
        S[S_BIAS + 2] = min(lim, max(-lim, S[S_BIAS + 2] - ki * ez * dt))
    if dt > 0.0:
        kp = P[MP_KP]
        w, x, y, z = qintegrate(
            qw,
            qx,
            qy,
            qz,
            gyr[i, 0] - S[S_BIAS] + kp * ex,
            gyr[i, 1] - S[S_BIAS + 1] + kp * ey,
            gyr[i, 2] - S[S_BIAS + 2] + kp * ez,
            dt,
        )
        set_q(S, w, x, y, z)


@_jit_loop
def run_mahony(S, P, t, gyr, acc, mag, speed, has_mag, use_mag, has_speed, max_dt, start, out, info):
    W = np.empty(1)
    for i in range(start, t.shape[0]):
        code, dt, acc_ok, mag_ok = rules(t, gyr, acc, mag, i, has_mag, use_mag, max_dt, info)
        if code == STEP:
            mahony_step(S, P, W, dt, gyr, acc, mag, i, acc_ok, mag_ok, 0.0, info)
        stop = after(out, i, code, get_q(S), acc_ok, mag_ok, info)
        if stop != DONE:
            return (i if stop == BACKWARDS else i + 1), stop
    return t.shape[0], DONE


# ------------------------------------------------------------------ madgwick (madgwick.py)


@_jit
def madgwick_gradient(qw, qx, qy, qz, a0, a1, a2, mag_ok, m0, m1, m2):
    """Normalised gradient Jᵀ f / |Jᵀ f| of Madgwick 2010 eq. 34 (madgwick.madgwick_gradient)."""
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
    """Madgwick 2010 eq. 42-44, and 47-49 when ζ > 0 (madgwick.madgwick_step)."""
    if dt <= 0.0:
        return
    qw, qx, qy, qz = get_q(S)
    sw = sx = sy = sz = 0.0
    if acc_ok:
        m0 = m1 = m2 = 0.0
        if mag_ok:
            m0, m1, m2 = mag[i, 0], mag[i, 1], mag[i, 2]
        sw, sx, sy, sz = madgwick_gradient(qw, qx, qy, qz, acc[i, 0], acc[i, 1], acc[i, 2], mag_ok, m0, m1, m2)
        zeta = P[GP_ZETA]
        if zeta > 0.0:
            _, e1, e2, e3 = qmul(qw, -qx, -qy, -qz, sw, sx, sy, sz)
            S[S_BIAS] = S[S_BIAS] + 2.0 * zeta * e1 * dt
            S[S_BIAS + 1] = S[S_BIAS + 1] + 2.0 * zeta * e2 * dt
            S[S_BIAS + 2] = S[S_BIAS + 2] + 2.0 * zeta * e3 * dt
    dw, dx, dy, dz = qmul(
        qw, qx, qy, qz, 0.0, gyr[i, 0] - S[S_BIAS], gyr[i, 1] - S[S_BIAS + 1], gyr[i, 2] - S[S_BIAS + 2]
    )
    beta = P[GP_BETA]
    dw = 0.5 * dw - beta * sw
    dx = 0.5 * dx - beta * sx
    dy = 0.5 * dy - beta * sy
    dz = 0.5 * dz - beta * sz
    w, x, y, z = qnorm(qw + dw * dt, qx + dx * dt, qy + dy * dt, qz + dz * dt)
    set_q(S, w, x, y, z)


@_jit_loop
def run_madgwick(S, P, t, gyr, acc, mag, speed, has_mag, use_mag, has_speed, max_dt, start, out, info):
    W = np.empty(1)
    for i in range(start, t.shape[0]):
        code, dt, acc_ok, mag_ok = rules(t, gyr, acc, mag, i, has_mag, use_mag, max_dt, info)
        if code == STEP:
            madgwick_step(S, P, W, dt, gyr, acc, mag, i, acc_ok, mag_ok, 0.0, info)
        stop = after(out, i, code, get_q(S), acc_ok, mag_ok, info)
        if stop != DONE:
            return (i if stop == BACKWARDS else i + 1), stop
    return t.shape[0], DONE


# ------------------------------------------------------------------ dcm (dcm.py)


@_jit
def dcm_detect_still(S, P, dt, g0, g1, g2, acc_ok, a0, a1, a2):
    """DcmFilter._detect_still: blocks of still_window seconds; the first still one gives the offset."""
    s = D_SUMS
    if not acc_ok or dt <= 0.0:
        for k in range(14):
            S[s + k] = 0.0
        S[D_STILL_T] = 0.0
        S[D_REST] = 0.0
        return
    S[s] += 1.0
    S[s + 1] += g0
    S[s + 2] += g1
    S[s + 3] += g2
    S[s + 4] += g0 * g0
    S[s + 5] += g1 * g1
    S[s + 6] += g2 * g2
    S[s + 7] += a0
    S[s + 8] += a1
    S[s + 9] += a2
    S[s + 10] += a0 * a0
    S[s + 11] += a1 * a1
    S[s + 12] += a2 * a2
    S[s + 13] += math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    S[D_STILL_T] += dt
    if S[D_STILL_T] < P[DP_STILL_WINDOW]:
        return
    # dcm.still_block_offset
    n = S[s]
    still = n >= 2
    o0 = o1 = o2 = 0.0
    if still:
        gstd = P[DP_STILL_GYRO_STD]
        astd = P[DP_STILL_ACC_STD]
        for k in range(3):
            mg = S[s + 1 + k] / n
            mf = S[s + 7 + k] / n
            if S[s + 4 + k] / n - mg * mg > gstd * gstd or S[s + 10 + k] / n - mf * mf > astd * astd:
                still = False
    g = P[DP_GRAVITY]
    if still and abs(S[s + 13] / n - g) > STILL_G_TOLERANCE * g:
        still = False
    if still:
        o0, o1, o2 = S[s + 1] / n, S[s + 2] / n, S[s + 3] / n
        if math.sqrt(o0 * o0 + o1 * o1 + o2 * o2) > P[DP_STILL_MAX_OFFSET]:
            still = False
    S[D_REST] = 1.0 if still else 0.0
    if still and S[D_FOUND] == 0.0:
        S[D_OFFSET] = o0
        S[D_OFFSET + 1] = o1
        S[D_OFFSET + 2] = o2
        S[D_FOUND] = 1.0
        for k in range(3):
            S[D_OMEGA_I + k] = 0.0  # the offset now carries the bias the integral was learning
    for k in range(14):
        S[s + k] = 0.0
    S[D_STILL_T] = 0.0


@_jit_entry
def dcm_step(S, P, W, dt, gyr, acc, mag, i, acc_ok, mag_ok, v, info):
    """The sketch's loop: still offset, Accel_adjust, Matrix_update, Normalize, Drift_correction."""
    a0 = a1 = a2 = 0.0
    if acc_ok:
        a0, a1, a2 = acc[i, 0], acc[i, 1], acc[i, 2]
    if P[DP_STILL_WINDOW] > 0.0:
        dcm_detect_still(S, P, dt, gyr[i, 0], gyr[i, 1], gyr[i, 2], acc_ok, a0, a1, a2)
    g0 = gyr[i, 0] - S[D_OFFSET]
    g1 = gyr[i, 1] - S[D_OFFSET + 1]
    g2 = gyr[i, 2] - S[D_OFFSET + 2]
    if acc_ok and P[DP_CENTRIPETAL] > 0.0 and v != 0.0:
        # Accel_adjust in specific force: f_y −= V Ω_z, f_z += V Ω_y, Ω = ω + Ω_I
        a1 = a1 - v * (g2 + S[D_OMEGA_I + 2])
        a2 = a2 + v * (g1 + S[D_OMEGA_I + 1])
    dcm_matrix_update(S, g0, g1, g2, dt)
    dcm_normalize(S)
    dcm_drift_correction(S, P, dt, acc_ok, a0, a1, a2, mag_ok, mag, i, info)


@_jit
def dcm_matrix_update(S, g0, g1, g2, dt):
    """Matrix_update: R ← R + R [Ω dt]×, Ω = ω + Ω_I + Ω_P (the sketch's OUTPUTMODE 1)."""
    w0 = (g0 + S[D_OMEGA_I] + S[D_OMEGA_P]) * dt
    w1 = (g1 + S[D_OMEGA_I + 1] + S[D_OMEGA_P + 1]) * dt
    w2 = (g2 + S[D_OMEGA_I + 2] + S[D_OMEGA_P + 2]) * dt
    for r in range(3):
        j = D_R + 3 * r
        x, y, z = S[j], S[j + 1], S[j + 2]
        S[j] = x + (y * w2 - z * w1)
        S[j + 1] = y + (-x * w2 + z * w0)
        S[j + 2] = z + (x * w1 - y * w0)


@_jit
def dcm_normalize(S):
    """Normalize: split the orthogonality error of rows 1 and 2, rebuild row 3 as their cross
    product, rescale each row by the Taylor step ½ (3 − r·r)."""
    R = D_R
    error = -0.5 * (S[R] * S[R + 3] + S[R + 1] * S[R + 4] + S[R + 2] * S[R + 5])
    t00 = S[R] + error * S[R + 3]
    t01 = S[R + 1] + error * S[R + 4]
    t02 = S[R + 2] + error * S[R + 5]
    t10 = S[R + 3] + error * S[R]
    t11 = S[R + 4] + error * S[R + 1]
    t12 = S[R + 5] + error * S[R + 2]
    t20 = t01 * t12 - t02 * t11
    t21 = t02 * t10 - t00 * t12
    t22 = t00 * t11 - t01 * t10
    k0 = 0.5 * (3.0 - (t00 * t00 + t01 * t01 + t02 * t02))
    k1 = 0.5 * (3.0 - (t10 * t10 + t11 * t11 + t12 * t12))
    k2 = 0.5 * (3.0 - (t20 * t20 + t21 * t21 + t22 * t22))
    S[R], S[R + 1], S[R + 2] = k0 * t00, k0 * t01, k0 * t02
    S[R + 3], S[R + 4], S[R + 5] = k1 * t10, k1 * t11, k1 * t12
    S[R + 6], S[R + 7], S[R + 8] = k2 * t20, k2 * t21, k2 * t22


@_jit
def dcm_drift_correction(S, P, dt, acc_ok, a0, a1, a2, mag_ok, mag, i, info):
    """Drift_correction: the roll/pitch error a × R₃ weighted by |a|'s distance from 1 g, the yaw
    error from the tilt-compensated compass heading; Ω_P = Kp e, Ω_I += Ki e dt / 20 ms."""
    R = D_R
    ki_scale = dt / SKETCH_DT
    for k in range(3):
        S[D_OMEGA_P + k] = 0.0
    if acc_ok:
        g = P[DP_GRAVITY]
        c = SKETCH_COUNTS_PER_G / g
        b0, b1, b2 = -a0 * c, -a1 * c, -a2 * c  # the sketch's Accel_Vector: −f in counts
        magnitude = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2) / g
        weight = min(max(1.0 - 2.0 * abs(1.0 - magnitude), 0.0), 1.0)
        S[D_WEIGHT] = weight
        e0 = b1 * S[R + 8] - b2 * S[R + 7]
        e1 = b2 * S[R + 6] - b0 * S[R + 8]
        e2 = b0 * S[R + 7] - b1 * S[R + 6]
        S[D_ERR_RP], S[D_ERR_RP + 1], S[D_ERR_RP + 2] = e0, e1, e2
        kp = P[DP_KP_RP] * weight
        ki = P[DP_KI_RP] * weight * ki_scale
        S[D_OMEGA_P], S[D_OMEGA_P + 1], S[D_OMEGA_P + 2] = e0 * kp, e1 * kp, e2 * kp
        S[D_OMEGA_I] = S[D_OMEGA_I] + e0 * ki
        S[D_OMEGA_I + 1] = S[D_OMEGA_I + 1] + e1 * ki
        S[D_OMEGA_I + 2] = S[D_OMEGA_I + 2] + e2 * ki
        if weight == 0.0:
            info[I_ACC_BAD] = 1.0
            info[I_REASON] = R_DCM_WEIGHT0
    else:
        S[D_WEIGHT] = 0.0
        for k in range(3):
            S[D_ERR_RP + k] = 0.0
    if mag_ok:
        roll = math.atan2(S[R + 7], S[R + 8])
        pitch = -math.asin(max(-1.0, min(1.0, S[R + 6])))
        h = tilt_compensated_heading(mag[i, 0], mag[i, 1], mag[i, 2], roll, pitch)
        S[D_MAG_HEADING] = h
        course = S[R] * math.sin(h) - S[R + 3] * math.cos(h)
        kp = P[DP_KP_YAW]
        ki = P[DP_KI_YAW] * ki_scale
        for k in range(3):
            e = S[R + 6 + k] * course
            S[D_ERR_YAW + k] = e
            S[D_OMEGA_P + k] = S[D_OMEGA_P + k] + e * kp
            S[D_OMEGA_I + k] = S[D_OMEGA_I + k] + e * ki
    else:
        for k in range(3):
            S[D_ERR_YAW + k] = 0.0


@_jit
def dcm_speed(speed, i, has_speed, P):
    """The speed for sample i: the per-sample array, else the held one (DcmFilter.set_speed)."""
    if not has_speed:
        return P[DP_SPEED]
    v = speed[i]
    return v if math.isfinite(v) else 0.0


@_jit_loop
def run_dcm(S, P, t, gyr, acc, mag, speed, has_mag, use_mag, has_speed, max_dt, start, out, info):
    W = np.empty(1)
    for i in range(start, t.shape[0]):
        code, dt, acc_ok, mag_ok = rules(t, gyr, acc, mag, i, has_mag, use_mag, max_dt, info)
        if code == STEP:
            dcm_step(S, P, W, dt, gyr, acc, mag, i, acc_ok, mag_ok, dcm_speed(speed, i, has_speed, P), info)
        stop = after(out, i, code, dcm_to_quat(S, D_R), acc_ok, mag_ok, info)
        if stop != DONE:
            return (i if stop == BACKWARDS else i + 1), stop
    return t.shape[0], DONE


# ------------------------------------------------------------------ ekf (ekf.py)
# Scratch space in W (so the loop allocates nothing per sample).
W_A = 0  # 36: a 6 x 6 matrix
W_B = 36  # 36
W_C = 72  # 36
W_PHT = 108  # 18: P Hᵀ (6 x 3) or P[:, :3] Hr (6)
W_K = 126  # 18: gain (6 x 3) or (6)
W_S = 144  # 9: innovation covariance (3 x 3)
W_SI = 153  # 9: its inverse
N_WORK_EKF = 162


@_jit
def sym6(S, p):
    """P ← ½ (P + Pᵀ) for the 6 x 6 matrix at S[p:p+36]."""
    for r in range(6):
        for c in range(r + 1, 6):
            m = 0.5 * (S[p + 6 * r + c] + S[p + 6 * c + r])
            S[p + 6 * r + c] = m
            S[p + 6 * c + r] = m
    # the diagonal is unchanged by symmetrising


@_jit
def ekf_correct(S, dx0, dx1, dx2, dx3, dx4, dx5):
    """Fold the error into the state: q ← q ⊗ exp(δθ/2)... (ekf._apply_correction)."""
    w, x, y, z = get_q(S)
    ew, ex, ey, ez = qexp(dx0, dx1, dx2)
    w, x, y, z = qmul(w, x, y, z, ew, ex, ey, ez)
    w, x, y, z = qnorm(w, x, y, z)
    set_q(S, w, x, y, z)
    S[S_BIAS] = S[S_BIAS] + dx3
    S[S_BIAS + 1] = S[S_BIAS + 1] + dx4
    S[S_BIAS + 2] = S[S_BIAS + 2] + dx5


@_jit
def ekf_predict(S, P, W, dt, g0, g1, g2):
    """Time update (seed eq. 7.5, 7.6; ekf.ekf_predict): q ← q ⊗ exp((ω − b) dt / 2),
    P ← A P Aᵀ + Q with A = [[Φ, −I dt], [0, I]], Φ = exp(−[(ω − b) dt]×)."""
    wx, wy, wz = g0 - S[S_BIAS], g1 - S[S_BIAS + 1], g2 - S[S_BIAS + 2]
    dw, dx, dy, dz = qexp(wx * dt, wy * dt, wz * dt)
    w, x, y, z = get_q(S)
    w, x, y, z = qmul(w, x, y, z, dw, dx, dy, dz)
    w, x, y, z = qnorm(w, x, y, z)
    set_q(S, w, x, y, z)
    # Φ = R(dq)ᵀ, row-major in W_A[0:9]
    F = W_A
    w, x, y, z = dw, dx, dy, dz
    W[F + 0], W[F + 1], W[F + 2] = 1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)
    W[F + 3], W[F + 4], W[F + 5] = 2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x)
    W[F + 6], W[F + 7], W[F + 8] = 2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)
    # B = A P and P = B Aᵀ, A = [[Φ, −dt I], [0, I]] (the zero blocks skipped)
    B = W_B
    p = S_P
    for r in range(6):
        for c in range(6):
            if r < 3:
                W[B + 6 * r + c] = (
                    W[F + 3 * r] * S[p + c]
                    + W[F + 3 * r + 1] * S[p + 6 + c]
                    + W[F + 3 * r + 2] * S[p + 12 + c]
                    - dt * S[p + 6 * (r + 3) + c]
                )
            else:
                W[B + 6 * r + c] = S[p + 6 * r + c]
    for r in range(6):
        for c in range(6):
            if c < 3:
                S[p + 6 * r + c] = (
                    W[B + 6 * r] * W[F + 3 * c]
                    + W[B + 6 * r + 1] * W[F + 3 * c + 1]
                    + W[B + 6 * r + 2] * W[F + 3 * c + 2]
                    - dt * W[B + 6 * r + c + 3]
                )
            else:
                S[p + 6 * r + c] = W[B + 6 * r + c]
    qg = P[EP_GYRO_NOISE] * P[EP_GYRO_NOISE] * dt
    qb = P[EP_BIAS_WALK] * P[EP_BIAS_WALK] * dt
    for k in range(3):
        S[p + 7 * k] += qg
        S[p + 7 * (k + 3)] += qb


@_jit
def ekf_joseph(S, W, var, ncols):
    """P ← (I − K H) P (I − K H)ᵀ + var K Kᵀ with H = W_C's first ``ncols`` rows... written for the
    Schmidt ("considered bias") updates: K at W_K (6 x ncols), H at W_C (ncols x 6)."""
    p = S_P
    A = W_A
    B = W_B
    # A = I − K H
    for r in range(6):
        for c in range(6):
            acc = 0.0
            for k in range(ncols):
                acc += W[W_K + ncols * r + k] * W[W_C + 6 * k + c]
            W[A + 6 * r + c] = (1.0 if r == c else 0.0) - acc
    # B = A P
    for r in range(6):
        for c in range(6):
            acc = 0.0
            for k in range(6):
                acc += W[A + 6 * r + k] * S[p + 6 * k + c]
            W[B + 6 * r + c] = acc
    # P = B Aᵀ + var K Kᵀ
    for r in range(6):
        for c in range(6):
            acc = 0.0
            for k in range(6):
                acc += W[B + 6 * r + k] * W[A + 6 * c + k]
            kk = 0.0
            for k in range(ncols):
                kk += W[W_K + ncols * r + k] * W[W_K + ncols * c + k]
            S[p + 6 * r + c] = acc + var * kk


@_jit
def ekf_update_acc(S, W, a0, a1, a2, var, gate, learn):
    """Gravity-direction update (seed eq. 7.7-7.9; ekf.ekf_update_acc); returns the normalised
    innovation (the update is skipped beyond ``gate`` > 0)."""
    p = S_P
    n = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    w, x, y, z = get_q(S)
    d0, d1, d2 = down_in_body(w, x, y, z)
    ux, uy, uz = -d0, -d1, -d2
    nu0, nu1, nu2 = a0 / n - ux, a1 / n - uy, a2 / n - uz
    # H = [[u]×, 0] (3 x 6) in W_C
    H = W_C
    for k in range(18):
        W[H + k] = 0.0
    W[H + 1], W[H + 2] = -uz, uy
    W[H + 6], W[H + 8] = uz, -ux
    W[H + 12], W[H + 13] = -uy, ux
    # PHt = P Hᵀ (6 x 3)
    for r in range(6):
        for c in range(3):
            acc = 0.0
            for k in range(3):  # H's columns 3-5 are zero
                acc += S[p + 6 * r + k] * W[H + 6 * c + k]
            W[W_PHT + 3 * r + c] = acc
    # S = H PHt + var I (3 x 3)
    for r in range(3):
        for c in range(3):
            acc = 0.0
            for k in range(3):
                acc += W[H + 6 * r + k] * W[W_PHT + 3 * k + c]
            W[W_S + 3 * r + c] = acc + (var if r == c else 0.0)
    inv3(W, W_S, W_SI)
    Si = W_SI
    # d = √(νᵀ S⁻¹ ν)
    v0 = nu0 * W[Si] + nu1 * W[Si + 3] + nu2 * W[Si + 6]
    v1 = nu0 * W[Si + 1] + nu1 * W[Si + 4] + nu2 * W[Si + 7]
    v2 = nu0 * W[Si + 2] + nu1 * W[Si + 5] + nu2 * W[Si + 8]
    dist = math.sqrt(max(0.0, v0 * nu0 + v1 * nu1 + v2 * nu2))
    if gate > 0.0 and dist > gate:
        return dist
    # K = PHt S⁻¹ (6 x 3)
    for r in range(6):
        for c in range(3):
            acc = 0.0
            for k in range(3):
                acc += W[W_PHT + 3 * r + k] * W[Si + 3 * k + c]
            W[W_K + 3 * r + c] = acc
    if learn:
        # P ← P − (K H) P
        A = W_A
        for r in range(6):
            for c in range(6):
                acc = 0.0
                for k in range(3):
                    acc += W[W_K + 3 * r + k] * W[H + 6 * k + c]
                W[A + 6 * r + c] = acc
        B = W_B
        for r in range(6):
            for c in range(6):
                acc = 0.0
                for k in range(3):  # K H has zero columns 3-5
                    acc += W[A + 6 * r + k] * S[p + 6 * k + c]
                W[B + 6 * r + c] = acc
        for k in range(36):
            S[p + k] = S[p + k] - W[B + k]
    else:
        for k in range(9, 18):
            W[W_K + k] = 0.0  # the bias only "considered" (Schmidt)
        ekf_joseph(S, W, var, 3)
    dx = W[W_A : W_A + 6]  # K ν (A is free again)
    for r in range(6):
        dx[r] = W[W_K + 3 * r] * nu0 + W[W_K + 3 * r + 1] * nu1 + W[W_K + 3 * r + 2] * nu2
    ekf_correct(S, dx[0], dx[1], dx[2], dx[3], dx[4], dx[5])
    sym6(S, p)
    return dist


@_jit
def inv3(W, s, o):
    """ekf._inv3: inverse of the symmetric 3 x 3 matrix at W[s:s+9] by cofactors, into W[o:o+9]."""
    a, b, c = W[s], W[s + 1], W[s + 2]
    d, e, f = W[s + 3], W[s + 4], W[s + 5]
    g, h, i = W[s + 6], W[s + 7], W[s + 8]
    A, B, C = e * i - f * h, -(d * i - f * g), d * h - e * g
    det = a * A + b * B + c * C
    W[o], W[o + 1], W[o + 2] = A / det, -(b * i - c * h) / det, (b * f - c * e) / det
    W[o + 3], W[o + 4], W[o + 5] = B / det, (a * i - c * g) / det, -(a * f - c * d) / det
    W[o + 6], W[o + 7], W[o + 8] = C / det, -(a * h - b * g) / det, (a * e - b * d) / det


@_jit
def ekf_update_heading(S, W, m0, m1, m2, noise_var, gate, learn):
    """Magnetometer heading update (seed eq. 7.7-7.9, scalar; ekf.ekf_update_heading); returns the
    normalised innovation (inf: the field has no horizontal part, not used)."""
    p = S_P
    w, x, y, z = get_q(S)
    h0, h1, h2 = to_earth(w, x, y, z, m0, m1, m2)
    hh = h0 * h0 + h1 * h1
    if not hh > 1e-12 * (m0 * m0 + m1 * m1 + m2 * m2):
        return math.inf
    nu = math.atan2(-h1, h0)
    r0, r1, r2 = down_in_body(w, x, y, z)
    # PHt = P[:, :3] Hr (6)
    for r in range(6):
        W[W_PHT + r] = S[p + 6 * r] * r0 + S[p + 6 * r + 1] * r1 + S[p + 6 * r + 2] * r2
    s = r0 * W[W_PHT] + r1 * W[W_PHT + 1] + r2 * W[W_PHT + 2] + noise_var / hh
    dist = abs(nu) / math.sqrt(s)
    if gate > 0.0 and dist > gate:
        return dist
    for r in range(6):
        W[W_K + r] = W[W_PHT + r] / s
    if learn:
        for r in range(6):
            for c in range(6):
                S[p + 6 * r + c] = S[p + 6 * r + c] - W[W_K + r] * W[W_PHT + c]
    else:
        for r in range(3, 6):
            W[W_K + r] = 0.0  # the bias only considered, as in ekf_update_acc
        for k in range(6):
            W[W_C + k] = 0.0
        W[W_C], W[W_C + 1], W[W_C + 2] = r0, r1, r2
        ekf_joseph(S, W, noise_var / hh, 1)
    ekf_correct(S, W[W_K] * nu, W[W_K + 1] * nu, W[W_K + 2] * nu, W[W_K + 3] * nu, W[W_K + 4] * nu, W[W_K + 5] * nu)
    sym6(S, p)
    return dist


@_jit
def ekf_forget_cross(S):
    """Zero the covariance between attitude and bias."""
    for r in range(3):
        for c in range(3, 6):
            S[S_P + 6 * r + c] = 0.0
            S[S_P + 6 * c + r] = 0.0


@_jit
def ekf_gate_clock(rejected_s, d, gate, dt):
    """EkfFilter._gate_clock."""
    if gate <= 0.0 or d <= gate:
        return 0.0
    return rejected_s + dt if math.isfinite(d) else rejected_s


@_jit_entry
def ekf_step(S, P, W, dt, gyr, acc, mag, i, acc_ok, mag_ok, v, info):
    """EkfFilter._step: predict, gated accelerometer and heading updates, timeouts."""
    if dt > 0.0:
        S[S_DT_EST] = dt
        ekf_predict(S, P, W, dt, gyr[i, 0], gyr[i, 1], gyr[i, 2])
    bandwidth = 0.5 / S[S_DT_EST]
    g = P[EP_GRAVITY]
    w0, w1, w2 = gyr[i, 0] - S[S_BIAS], gyr[i, 1] - S[S_BIAS + 1], gyr[i, 2] - S[S_BIAS + 2]
    lr = P[EP_LEARN_RATE]
    slow = lr <= 0.0 or w0 * w0 + w1 * w1 + w2 * w2 <= lr * lr
    learn = slow
    if acc_ok:
        a0, a1, a2 = acc[i, 0], acc[i, 1], acc[i, 2]
        dev = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2) - g
        var = (P[EP_ACC_NOISE] * P[EP_ACC_NOISE] * bandwidth + P[EP_ACC_MOTION] * P[EP_ACC_MOTION] + dev * dev) / (
            g * g
        )
        gate = P[EP_GATE_ACC]
        if P[EP_GATE_ACC] > 0.0 and S[S_ACC_REJ] >= P[EP_ACC_TIMEOUT]:
            # ekf.ekf_forget_tilt: widen the attitude variance to the accelerometer's disagreement
            n = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
            w, x, y, z = get_q(S)
            d0, d1, d2 = down_in_body(w, x, y, z)
            c = -(a0 * d0 + a1 * d1 + a2 * d2) / n
            angle = math.acos(min(1.0, max(-1.0, c)))
            ekf_forget_cross(S)
            for k in range(3):
                S[S_P + 7 * k] += angle * angle
            S[S_ACC_REJ] = 0.0
            gate = 0.0
            info[I_REASON] = R_EKF_ACC_AGAIN
        learn = slow and abs(dev) <= P[EP_LEARN_G] * g
        d = ekf_update_acc(S, W, a0, a1, a2, var, gate, learn)
        S[S_ACC_REJ] = ekf_gate_clock(S[S_ACC_REJ], d, P[EP_GATE_ACC], dt)
        if gate > 0.0 and d > gate:
            info[I_ACC_BAD] = 1.0
            info[I_REASON] = R_EKF_ACC_GATE
    S[S_MAG_DIST] = 0.0
    if mag_ok:
        m0, m1, m2 = mag[i, 0], mag[i, 1], mag[i, 2]
        n = math.sqrt(m0 * m0 + m1 * m1 + m2 * m2)
        if S[S_MAG_NORM] <= 0.0:
            S[S_MAG_NORM] = n
        scale = S[S_MAG_NORM] / P[EP_MAG_FIELD]
        var = (P[EP_MAG_NOISE] * P[EP_MAG_NOISE] * bandwidth + P[EP_MAG_DIST] * P[EP_MAG_DIST]) * scale * scale
        gate = P[EP_GATE_MAG]
        trusted = True
        if P[EP_MAG_REJ] > 0.0:
            w, x, y, z = get_q(S)
            h0, h1, h2 = to_earth(w, x, y, z, m0, m1, m2)
            trusted = mag_check(S, S_EKF_MAG, h0, h1, h2, dt)
        if not trusted:
            d = math.nan  # the field is disturbed (mag_check): no heading update
            info[I_MAG_BAD] = 1.0
            S[S_MAG_DIST] = 1.0
            if info[I_REASON] == R_NONE:
                info[I_REASON] = R_EKF_MAG_DIST
        else:
            d = ekf_update_heading(S, W, m0, m1, m2, var, gate, learn)
        S[S_MAG_REJ] = ekf_gate_clock(S[S_MAG_REJ], d, gate, dt)
        if math.isfinite(d) and (gate <= 0.0 or d <= gate):
            S[S_MAG_NORM] = S[S_MAG_NORM] + min(1.0, dt / EKF_MAG_NORM_TAU) * (n - S[S_MAG_NORM])
        if math.isfinite(d) and gate > 0.0 and d > gate:
            if S[S_MAG_REJ] >= P[EP_MAG_TIMEOUT]:
                # ekf.ekf_reset_heading: take the changed field as north
                w, x, y, z = get_q(S)
                h0, h1, _ = to_earth(w, x, y, z, m0, m1, m2)
                nu = math.atan2(-h1, h0)
                w, x, y, z = qmul(math.cos(0.5 * nu), 0.0, 0.0, math.sin(0.5 * nu), w, x, y, z)
                w, x, y, z = qnorm(w, x, y, z)
                set_q(S, w, x, y, z)
                ekf_forget_cross(S)
                S[S_MAG_REJ] = 0.0
                if info[I_REASON] == R_NONE:
                    info[I_REASON] = R_EKF_MAG_RESET
            else:
                info[I_MAG_BAD] = 1.0
                S[S_MAG_DIST] = 1.0
                if info[I_REASON] == R_NONE:
                    info[I_REASON] = R_EKF_MAG_GATE
        elif not math.isfinite(d):
            info[I_MAG_BAD] = 1.0


@_jit_loop
def run_ekf(S, P, t, gyr, acc, mag, speed, has_mag, use_mag, has_speed, max_dt, start, out, info):
    W = np.empty(N_WORK_EKF)
    for i in range(start, t.shape[0]):
        code, dt, acc_ok, mag_ok = rules(t, gyr, acc, mag, i, has_mag, use_mag, max_dt, info)
        if code == STEP:
            ekf_step(S, P, W, dt, gyr, acc, mag, i, acc_ok, mag_ok, 0.0, info)
        stop = after(out, i, code, get_q(S), acc_ok, mag_ok, info)
        if stop != DONE:
            return (i if stop == BACKWARDS else i + 1), stop
    return t.shape[0], DONE


RUNS = {
    "quaternion": "run_quaternion",
    "tilt_compass": "run_tilt_compass",
    "mahony": "run_mahony",
    "madgwick": "run_madgwick",
    "dcm": "run_dcm",
    "ekf": "run_ekf",
}


def reference_module():
    """This source loaded again as plain Python (no numba)."""
    return load_plain(__name__, __file__)
