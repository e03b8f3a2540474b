"""The dcm filter's kernel (:mod:`.dcm`): the sketch's loop as named routines (Matrix_update,
Normalize, Drift_correction, the still-period offset)."""

from __future__ import annotations

import math

import numpy as np

from ..jit import decorator, entry, kernel_module

_PLAIN = globals().get("_PLAIN", False)  # set by load_plain() before this source runs
_jit, _jit_loop, COMPILED = decorator(_PLAIN)
_jit_entry = entry(_PLAIN)
Q = kernel_module(".quat", _PLAIN, __package__)
tilt_compensated_heading, dcm_to_quat = Q.tilt_compensated_heading, Q.dcm_to_quat
RULES = kernel_module(".rules", _PLAIN, __package__)
rules, after, STEP, BACKWARDS, DONE = RULES.rules, RULES.after, RULES.STEP, RULES.BACKWARDS, RULES.DONE
I_ACC_BAD, I_REASON, R_DCM_WEIGHT0 = RULES.I_ACC_BAD, RULES.I_REASON, RULES.R_DCM_WEIGHT0

DCM_STATE = np.dtype(
    [
        ("R", "f8", (9,)),  # the DCM body -> NED, row-major
        ("offset", "f8", (3,)),  # rad/s, gyro offset from the first still block
        ("found", "f8"),  # 1: the offset is found
        ("still_n", "f8"),  # the current still block: samples,
        ("still_g", "f8", (3,)),  # sums of the rate,
        ("still_g2", "f8", (3,)),  # of its squares,
        ("still_a", "f8", (3,)),  # of the specific force,
        ("still_a2", "f8", (3,)),  # of its squares,
        ("still_norm", "f8"),  # of its norm,
        ("still_t", "f8"),  # and its length, s
        ("omega_P", "f8", (3,)),  # rad/s, the proportional correction
        ("omega_I", "f8", (3,)),  # rad/s, the integral one
        ("weight", "f8"),  # the accelerometer's weight (0..1)
        ("err_rp", "f8", (3,)),  # the roll/pitch error
        ("err_yaw", "f8", (3,)),  # the yaw error
        ("mag_heading", "f8"),  # rad, the last compass heading (NaN: none)
        ("rest", "f8"),  # flags.rest: the last block was still
    ],
    align=True,
)
DCM_PARAMS = np.dtype(
    [
        ("kp_rollpitch", "f8"),  # rad/s per count·rad
        ("ki_rollpitch", "f8"),  # per 20 ms step
        ("kp_yaw", "f8"),  # rad/s per rad
        ("ki_yaw", "f8"),  # per 20 ms step
        ("gravity", "f8"),  # m/s², 1 g
        ("centripetal", "f8"),  # 1: Accel_adjust with a speed
        ("still_window", "f8"),  # s, still block length (0: no offset)
        ("still_gyro_std", "f8"),  # rad/s
        ("still_acc_std", "f8"),  # m/s²
        ("still_max_offset", "f8"),  # rad/s
        ("speed", "f8"),  # m/s, the held speed (DcmFilter.set_speed)
    ],
    align=True,
)

SKETCH_DT = 0.02  # dcm.SKETCH_DT
SKETCH_COUNTS_PER_G = 256.0
STILL_G_TOLERANCE = 0.1


@_jit
def still_clear(s):
    s.still_n = s.still_norm = s.still_t = 0.0
    for k in range(3):
        s.still_g[k] = s.still_g2[k] = s.still_a[k] = s.still_a2[k] = 0.0


@_jit
def dcm_detect_still(s, p, dt, g0, g1, g2, acc_ok, a0, a1, a2):
    """DcmFilter._detect_still: blocks of still_window seconds; the first still one gives the offset."""
    if not acc_ok or dt <= 0.0:
        still_clear(s)
        s.rest = 0.0
        return
    sg, sg2, sa, sa2 = s.still_g, s.still_g2, s.still_a, s.still_a2
    s.still_n += 1.0
    rate, force = (g0, g1, g2), (a0, a1, a2)
    for k in range(3):
        sg[k] += rate[k]
        sg2[k] += rate[k] * rate[k]
        sa[k] += force[k]
        sa2[k] += force[k] * force[k]
    s.still_norm += math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    s.still_t += dt
    if s.still_t < p.still_window:
        return
    # dcm.still_block_offset
    n = s.still_n
    still = n >= 2
    o0 = o1 = o2 = 0.0
    if still:
        gstd = p.still_gyro_std
        astd = p.still_acc_std
        for k in range(3):
            mg = sg[k] / n
            mf = sa[k] / n
            if sg2[k] / n - mg * mg > gstd * gstd or sa2[k] / n - mf * mf > astd * astd:
                still = False
    g = p.gravity
    if still and abs(s.still_norm / n - g) > STILL_G_TOLERANCE * g:
        still = False
    if still:
        o0, o1, o2 = sg[0] / n, sg[1] / n, sg[2] / n
        if math.sqrt(o0 * o0 + o1 * o1 + o2 * o2) > p.still_max_offset:
            still = False
    s.rest = 1.0 if still else 0.0
    if still and s.found == 0.0:
        s.offset[0], s.offset[1], s.offset[2] = o0, o1, o2
        s.found = 1.0
        for k in range(3):
            s.omega_I[k] = 0.0  # the offset now carries the bias the integral was learning
    still_clear(s)


@_jit_entry
def dcm_step(S, P, W, dt, gyr, acc, mag, i, acc_ok, mag_ok, v, info):
    """The sketch's loop: still offset, Accel_adjust, Matrix_update, Normalize, Drift_correction."""
    s, p = S[0], P[0]
    a0 = a1 = a2 = 0.0
    if acc_ok:
        a0, a1, a2 = acc[i, 0], acc[i, 1], acc[i, 2]
    if p.still_window > 0.0:
        dcm_detect_still(s, p, dt, gyr[i, 0], gyr[i, 1], gyr[i, 2], acc_ok, a0, a1, a2)
    off = s.offset
    g0, g1, g2 = gyr[i, 0] - off[0], gyr[i, 1] - off[1], gyr[i, 2] - off[2]
    if acc_ok and p.centripetal > 0.0 and v != 0.0:
        # Accel_adjust in specific force: f_y −= V Ω_z, f_z += V Ω_y, Ω = ω + Ω_I
        a1 = a1 - v * (g2 + s.omega_I[2])
        a2 = a2 + v * (g1 + s.omega_I[1])
    dcm_matrix_update(s, g0, g1, g2, dt)
    dcm_normalize(s.R)
    dcm_drift_correction(s, p, dt, acc_ok, a0, a1, a2, mag_ok, mag, i, info)


@_jit
def dcm_matrix_update(s, g0, g1, g2, dt):
    """Matrix_update: R ← R + R [Ω dt]×, Ω = ω + Ω_I + Ω_P (the sketch's OUTPUTMODE 1)."""
    wi, wp, R = s.omega_I, s.omega_P, s.R
    w0 = (g0 + wi[0] + wp[0]) * dt
    w1 = (g1 + wi[1] + wp[1]) * dt
    w2 = (g2 + wi[2] + wp[2]) * dt
    for r in range(3):
        j = 3 * r
        x, y, z = R[j], R[j + 1], R[j + 2]
        R[j] = x + (y * w2 - z * w1)
        R[j + 1] = y + (-x * w2 + z * w0)
        R[j + 2] = z + (x * w1 - y * w0)


@_jit
def dcm_normalize(R):
    """Normalize: split the orthogonality error of rows 1 and 2, rebuild row 3 as their cross
    product, rescale each row by the Taylor step ½ (3 − r·r)."""
    error = -0.5 * (R[0] * R[3] + R[1] * R[4] + R[2] * R[5])
    t00 = R[0] + error * R[3]
    t01 = R[1] + error * R[4]
    t02 = R[2] + error * R[5]
    t10 = R[3] + error * R[0]
    t11 = R[4] + error * R[1]
    t12 = R[5] + error * R[2]
    t20 = t01 * t12 - t02 * t11
    t21 = t02 * t10 - t00 * t12
    t22 = t00 * t11 - t01 * t10
    k0 = 0.5 * (3.0 - (t00 * t00 + t01 * t01 + t02 * t02))
    k1 = 0.5 * (3.0 - (t10 * t10 + t11 * t11 + t12 * t12))
    k2 = 0.5 * (3.0 - (t20 * t20 + t21 * t21 + t22 * t22))
    R[0], R[1], R[2] = k0 * t00, k0 * t01, k0 * t02
    R[3], R[4], R[5] = k1 * t10, k1 * t11, k1 * t12
    R[6], R[7], R[8] = k2 * t20, k2 * t21, k2 * t22


@_jit
def dcm_drift_correction(s, p, dt, acc_ok, a0, a1, a2, mag_ok, mag, i, info):
    """Drift_correction: the roll/pitch error a × R₃ weighted by |a|'s distance from 1 g, the yaw
    error from the tilt-compensated compass heading; Ω_P = Kp e, Ω_I += Ki e dt / 20 ms."""
    R, wp, wi, erp, eyaw = s.R, s.omega_P, s.omega_I, s.err_rp, s.err_yaw
    ki_scale = dt / SKETCH_DT
    for k in range(3):
        wp[k] = 0.0
    if acc_ok:
        g = p.gravity
        c = SKETCH_COUNTS_PER_G / g
        b0, b1, b2 = -a0 * c, -a1 * c, -a2 * c  # the sketch's Accel_Vector: −f in counts
        magnitude = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2) / g
        weight = min(max(1.0 - 2.0 * abs(1.0 - magnitude), 0.0), 1.0)
        s.weight = weight
        e0 = b1 * R[8] - b2 * R[7]
        e1 = b2 * R[6] - b0 * R[8]
        e2 = b0 * R[7] - b1 * R[6]
        erp[0], erp[1], erp[2] = e0, e1, e2
        kp = p.kp_rollpitch * weight
        ki = p.ki_rollpitch * weight * ki_scale
        wp[0], wp[1], wp[2] = e0 * kp, e1 * kp, e2 * kp
        wi[0] = wi[0] + e0 * ki
        wi[1] = wi[1] + e1 * ki
        wi[2] = wi[2] + e2 * ki
        if weight == 0.0:
            info[I_ACC_BAD] = 1.0
            info[I_REASON] = R_DCM_WEIGHT0
    else:
        s.weight = 0.0
        for k in range(3):
            erp[k] = 0.0
    if mag_ok:
        roll = math.atan2(R[7], R[8])
        pitch = -math.asin(max(-1.0, min(1.0, R[6])))
        h = tilt_compensated_heading(mag[i, 0], mag[i, 1], mag[i, 2], roll, pitch)
        s.mag_heading = h
        course = R[0] * math.sin(h) - R[3] * math.cos(h)
        kp = p.kp_yaw
        ki = p.ki_yaw * ki_scale
        for k in range(3):
            e = R[6 + k] * course
            eyaw[k] = e
            wp[k] = wp[k] + e * kp
            wi[k] = wi[k] + e * ki
    else:
        for k in range(3):
            eyaw[k] = 0.0


@_jit
def dcm_speed(speed, i, has_speed, p):
    """The speed for sample i: the per-sample array, else the held one (DcmFilter.set_speed)."""
    if not has_speed:
        return p.speed
    v = speed[i]
    return v if math.isfinite(v) else 0.0


@_jit_loop
def run_dcm(S, P, t, gyr, acc, mag, speed, has_mag, use_mag, has_speed, max_dt, start, out, info):
    W = np.empty(1)
    for i in range(start, t.shape[0]):
        code, dt, acc_ok, mag_ok = rules(t, gyr, acc, mag, i, has_mag, use_mag, max_dt, info)
        if code == STEP:
            dcm_step(S, P, W, dt, gyr, acc, mag, i, acc_ok, mag_ok, dcm_speed(speed, i, has_speed, P[0]), info)
        stop = after(out, i, code, dcm_to_quat(S[0].R, 0), acc_ok, mag_ok, info)
        if stop != DONE:
            return (i if stop == BACKWARDS else i + 1), stop
    return t.shape[0], DONE
