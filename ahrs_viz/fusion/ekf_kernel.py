"""The ekf filter's kernel (:mod:`.ekf`): predict, the gated accelerometer and heading updates and
their timeouts as named routines. The matrices' scratch space is the record ``W`` (:data:`EKF_WORK`),
so the loop allocates nothing per sample."""

from __future__ import annotations

import math

import numpy as np

from ..jit import PlainRecords, decorator, entry, kernel_module

_PLAIN = globals().get("_PLAIN", False)  # set by load_plain() before this source runs
_jit, _jit_loop, COMPILED = decorator(_PLAIN)
_jit_entry = entry(_PLAIN)
Q = kernel_module(".quat", _PLAIN, __package__)
qmul, qnorm, qexp, to_earth, down_in_body = Q.qmul, Q.qnorm, Q.qexp, Q.to_earth, Q.down_in_body
RULES = kernel_module(".rules", _PLAIN, __package__)
rules, after, STEP, BACKWARDS, DONE = RULES.rules, RULES.after, RULES.STEP, RULES.BACKWARDS, RULES.DONE
I_ACC_BAD, I_MAG_BAD, I_REASON, R_NONE = RULES.I_ACC_BAD, RULES.I_MAG_BAD, RULES.I_REASON, RULES.R_NONE
R_ACC_AGAIN, R_ACC_GATE = RULES.R_EKF_ACC_AGAIN, RULES.R_EKF_ACC_GATE
R_MAG_RESET, R_MAG_GATE, R_MAG_DIST = RULES.R_EKF_MAG_RESET, RULES.R_EKF_MAG_GATE, RULES.R_EKF_MAG_DIST
MC = kernel_module(".mag_check", _PLAIN, __package__)
mag_check = MC.mag_check

EKF_STATE = np.dtype(
    [
        ("q", "f8", (4,)),  # attitude body -> NED, [w, x, y, z]
        ("bias", "f8", (3,)),  # gyro bias, rad/s
        ("P", "f8", (6, 6)),  # covariance of the error (δθ rad, δb rad/s)
        ("dt_est", "f8"),  # s, the last real dt (the noise bandwidth)
        ("acc_rejected", "f8"),  # s outside the accelerometer gate in a row
        ("mag_rejected", "f8"),  # s outside the heading gate in a row
        ("mag_disturbed", "f8"),  # flags.mag_disturbed
        ("mag_norm", "f8"),  # learned field strength (the magnetometer's unit; 0: none yet)
        *MC.FIELDS,
    ],
    align=True,
)
EKF_PARAMS = np.dtype(
    [
        ("gyro_noise", "f8"),  # rad/s/√Hz
        ("gyro_bias_walk", "f8"),  # rad/s²/√Hz
        ("acc_noise", "f8"),  # m/s²/√Hz
        ("acc_motion", "f8"),  # m/s²
        ("mag_noise", "f8"),  # µT/√Hz at mag_field
        ("mag_disturbance", "f8"),  # µT at mag_field
        ("gate_acc", "f8"),  # σ (0: no gate)
        ("gate_mag", "f8"),  # σ
        ("acc_timeout", "f8"),  # s
        ("mag_timeout", "f8"),  # s
        ("bias_learn_g", "f8"),  # g
        ("gravity", "f8"),  # m/s²
        ("bias_learn_rate", "f8"),  # rad/s (0: no limit)
        ("mag_field", "f8"),  # µT
        ("mag_rejection", "f8"),  # 1: the field check (mag_check)
    ],
    align=True,
)
EKF_WORK = np.dtype(
    [
        ("A", "f8", (3, 3)),
        ("B", "f8", (3, 6)),
        ("H", "f8", (3, 3)),  # the measurement matrix's attitude block (1 or 3 rows used)
        ("PHt", "f8", (6, 3)),  # P Hᵀ
        ("K", "f8", (6, 3)),  # gain
        ("S", "f8", (3, 3)),  # innovation covariance
        ("Si", "f8", (3, 3)),  # its inverse
        ("F", "f8", (3, 3)),  # Φ
        ("dx", "f8", (6,)),  # K ν
    ],
    align=True,
)
MAG_NORM_TAU = 10.0  # s, time constant of the learned field strength


def _new_work():
    return np.zeros(1, EKF_WORK)


def _new_work_plain():  # plain Python reads the fields by attribute
    return PlainRecords(np.zeros(1, EKF_WORK))


new_work = _jit(_new_work) if COMPILED else _new_work_plain


@_jit
def ekf_correct(s, dx0, dx1, dx2, dx3, dx4, dx5):
    """Fold the error into the state: q ← q ⊗ exp(δθ/2), b ← b + δb (ekf._apply_correction)."""
    q, b = s.q, s.bias
    ew, ex, ey, ez = qexp(dx0, dx1, dx2)
    w, x, y, z = qmul(q[0], q[1], q[2], q[3], ew, ex, ey, ez)
    q[0], q[1], q[2], q[3] = qnorm(w, x, y, z)
    b[0] = b[0] + dx3
    b[1] = b[1] + dx4
    b[2] = b[2] + dx5


@_jit
def ekf_predict(s, p, w_, dt, g0, g1, g2):
    """Time update (seed eq. 7.5, 7.6; ekf.ekf_predict): q ← q ⊗ exp((ω − b) dt / 2),
    P ← A P Aᵀ + Q with A = [[Φ, −I dt], [0, I]], Φ = exp(−[(ω − b) dt]×)."""
    q, b, P, F, B = s.q, s.bias, s.P, w_.F, w_.B
    wx, wy, wz = g0 - b[0], g1 - b[1], g2 - b[2]
    dw, dx, dy, dz = qexp(wx * dt, wy * dt, wz * dt)
    w, x, y, z = qmul(q[0], q[1], q[2], q[3], dw, dx, dy, dz)
    q[0], q[1], q[2], q[3] = qnorm(w, x, y, z)
    # Φ = R(dq)ᵀ
    w, x, y, z = dw, dx, dy, dz
    F[0, 0], F[0, 1], F[0, 2] = 1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)
    F[1, 0], F[1, 1], F[1, 2] = 2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x)
    F[2, 0], F[2, 1], F[2, 2] = 2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)
    # by blocks (P symmetric, a: attitude, b: bias): B = (A P)[a, :] = Φ P[a, :] − dt P[b, :], then
    # P_aa ← B_aa Φᵀ − dt B_ab (its upper half, mirrored), P_ab ← B_ab, P_ba ← B_abᵀ, P_bb unchanged
    for r in range(3):
        for c in range(6):
            B[r, c] = F[r, 0] * P[0, c] + F[r, 1] * P[1, c] + F[r, 2] * P[2, c] - dt * P[r + 3, c]
    for r in range(3):
        for c in range(r, 3):
            m = B[r, 0] * F[c, 0] + B[r, 1] * F[c, 1] + B[r, 2] * F[c, 2] - dt * B[r, c + 3]
            P[r, c] = m
            P[c, r] = m
        for c in range(3, 6):
            P[r, c] = B[r, c]
            P[c, r] = B[r, c]
    qg = p.gyro_noise * p.gyro_noise * dt
    qb = p.gyro_bias_walk * p.gyro_bias_walk * dt
    for k in range(3):
        P[k, k] += qg
        P[k + 3, k + 3] += qb


@_jit
def ekf_schmidt(P, w_, var, ncols):
    """The update with the bias only "considered" (Schmidt): Joseph's P ← (I − K H) P (I − K H)ᵀ
    + var K Kᵀ with the gain's bias rows zero, and H's bias columns (H, ncols x 3, and K, 6 x ncols,
    in the scratch record). So with M = I − K_a H_a: P_aa ← M P_aa Mᵀ + var K_a K_aᵀ, P_ab ← M P_ab,
    P_bb unchanged (a ninth of the full product's work, and symmetric by construction)."""
    A, B, K, H = w_.A, w_.B, w_.K, w_.H
    for r in range(3):  # M = I − K_a H_a, in A[:3, :3]
        for c in range(3):
            acc = 0.0
            for k in range(ncols):
                acc += K[r, k] * H[k, c]
            A[r, c] = (1.0 if r == c else 0.0) - acc
    for r in range(3):  # B[:3] = M P[:3] (M P_aa, M P_ab)
        for c in range(6):
            B[r, c] = A[r, 0] * P[0, c] + A[r, 1] * P[1, c] + A[r, 2] * P[2, c]
    for r in range(3):
        for c in range(r, 3):
            kk = 0.0
            for k in range(ncols):
                kk += K[r, k] * K[c, k]
            m = B[r, 0] * A[c, 0] + B[r, 1] * A[c, 1] + B[r, 2] * A[c, 2] + var * kk
            P[r, c] = m
            P[c, r] = m
        for c in range(3, 6):
            P[r, c] = B[r, c]
            P[c, r] = B[r, c]


@_jit
def inv3(M, out):
    """ekf._inv3: inverse of the symmetric 3 x 3 matrix M by cofactors, into out."""
    a, b, c = M[0, 0], M[0, 1], M[0, 2]
    d, e, f = M[1, 0], M[1, 1], M[1, 2]
    g, h, i = M[2, 0], M[2, 1], M[2, 2]
    A, B, C = e * i - f * h, -(d * i - f * g), d * h - e * g
    det = a * A + b * B + c * C
    out[0, 0], out[0, 1], out[0, 2] = A / det, -(b * i - c * h) / det, (b * f - c * e) / det
    out[1, 0], out[1, 1], out[1, 2] = B / det, (a * i - c * g) / det, -(a * f - c * d) / det
    out[2, 0], out[2, 1], out[2, 2] = C / det, -(a * h - b * g) / det, (a * e - b * d) / det


@_jit
def ekf_update_acc(s, w_, a0, a1, a2, var, gate, learn):
    """Gravity-direction update (seed eq. 7.7-7.9; ekf.ekf_update_acc); returns the normalised
    innovation (the update is skipped beyond ``gate`` > 0)."""
    q, P, H, PHt, Sm, Si, K = s.q, s.P, w_.H, w_.PHt, w_.S, w_.Si, w_.K
    n = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    d0, d1, d2 = down_in_body(q[0], q[1], q[2], q[3])
    ux, uy, uz = -d0, -d1, -d2
    nu0, nu1, nu2 = a0 / n - ux, a1 / n - uy, a2 / n - uz
    # H = [[u]×, 0]; PHt = P Hᵀ = P[:, :3] [u]×ᵀ
    for r in range(6):
        p0, p1, p2 = P[r, 0], P[r, 1], P[r, 2]
        PHt[r, 0] = uy * p2 - uz * p1
        PHt[r, 1] = uz * p0 - ux * p2
        PHt[r, 2] = ux * p1 - uy * p0
    for c in range(3):  # S = H PHt + var I (symmetric)
        Sm[0, c] = uy * PHt[2, c] - uz * PHt[1, c]
        Sm[1, c] = uz * PHt[0, c] - ux * PHt[2, c]
        Sm[2, c] = ux * PHt[1, c] - uy * PHt[0, c]
    Sm[1, 0], Sm[2, 0], Sm[2, 1] = Sm[0, 1], Sm[0, 2], Sm[1, 2]
    for k in range(3):
        Sm[k, k] += var
    inv3(Sm, Si)
    # d = √(νᵀ S⁻¹ ν)
    v0 = nu0 * Si[0, 0] + nu1 * Si[1, 0] + nu2 * Si[2, 0]
    v1 = nu0 * Si[0, 1] + nu1 * Si[1, 1] + nu2 * Si[2, 1]
    v2 = nu0 * Si[0, 2] + nu1 * Si[1, 2] + nu2 * Si[2, 2]
    dist = math.sqrt(max(0.0, v0 * nu0 + v1 * nu1 + v2 * nu2))
    if gate > 0.0 and dist > gate:
        return dist
    for r in range(6):  # K = PHt S⁻¹
        for c in range(3):
            acc = 0.0
            for k in range(3):
                acc += PHt[r, k] * Si[k, c]
            K[r, c] = acc
    if learn:
        # P ← P − K H P = P − K PHtᵀ (H P = PHtᵀ), symmetric: its upper half, mirrored
        for r in range(6):
            for c in range(r, 6):
                m = P[r, c] - (K[r, 0] * PHt[c, 0] + K[r, 1] * PHt[c, 1] + K[r, 2] * PHt[c, 2])
                P[r, c] = m
                P[c, r] = m
    else:
        for r in range(3, 6):
            for c in range(3):
                K[r, c] = 0.0  # the bias only "considered" (Schmidt)
        H[0, 0], H[0, 1], H[0, 2] = 0.0, -uz, uy  # H_a = [u]×
        H[1, 0], H[1, 1], H[1, 2] = uz, 0.0, -ux
        H[2, 0], H[2, 1], H[2, 2] = -uy, ux, 0.0
        ekf_schmidt(P, w_, var, 3)
    dx = w_.dx
    for r in range(6):
        dx[r] = K[r, 0] * nu0 + K[r, 1] * nu1 + K[r, 2] * nu2
    ekf_correct(s, dx[0], dx[1], dx[2], dx[3], dx[4], dx[5])
    return dist


@_jit
def ekf_update_heading(s, w_, m0, m1, m2, noise_var, gate, learn):
    """Magnetometer heading update (seed eq. 7.7-7.9, scalar; ekf.ekf_update_heading); returns the
    normalised innovation (inf: the field has no horizontal part, not used)."""
    q, P, PHt, K, H = s.q, s.P, w_.PHt, w_.K, w_.H
    w, x, y, z = q[0], q[1], q[2], q[3]
    h0, h1, h2 = to_earth(w, x, y, z, m0, m1, m2)
    hh = h0 * h0 + h1 * h1
    if not hh > 1e-12 * (m0 * m0 + m1 * m1 + m2 * m2):
        return math.inf
    nu = math.atan2(-h1, h0)
    r0, r1, r2 = down_in_body(w, x, y, z)
    for r in range(6):  # PHt = P[:, :3] Hr (one column)
        PHt[r, 0] = P[r, 0] * r0 + P[r, 1] * r1 + P[r, 2] * r2
    sv = r0 * PHt[0, 0] + r1 * PHt[1, 0] + r2 * PHt[2, 0] + noise_var / hh
    dist = abs(nu) / math.sqrt(sv)
    if gate > 0.0 and dist > gate:
        return dist
    for r in range(6):
        K[r, 0] = PHt[r, 0] / sv
    if learn:
        for r in range(6):  # P ← P − K PHtᵀ, its upper half mirrored
            for c in range(r, 6):
                m = P[r, c] - K[r, 0] * PHt[c, 0]
                P[r, c] = m
                P[c, r] = m
    else:
        for r in range(3, 6):
            K[r, 0] = 0.0  # the bias only considered, as in ekf_update_acc
        H[0, 0], H[0, 1], H[0, 2] = r0, r1, r2
        ekf_schmidt(P, w_, noise_var / hh, 1)
    ekf_correct(s, K[0, 0] * nu, K[1, 0] * nu, K[2, 0] * nu, K[3, 0] * nu, K[4, 0] * nu, K[5, 0] * nu)
    return dist


@_jit
def ekf_forget_cross(P):
    """Zero the covariance between attitude and bias."""
    for r in range(3):
        for c in range(3, 6):
            P[r, c] = 0.0
            P[c, r] = 0.0


@_jit
def ekf_gate_clock(rejected_s, d, gate, dt):
    """EkfFilter._gate_clock."""
    if gate <= 0.0 or d <= gate:
        return 0.0
    return rejected_s + dt if math.isfinite(d) else rejected_s


@_jit_entry
def ekf_step(S, P, W, dt, gyr, acc, mag, i, acc_ok, mag_ok, v, info):
    """EkfFilter._step: predict, gated accelerometer and heading updates, timeouts."""
    s, p, w_ = S[0], P[0], W[0]
    q, b = s.q, s.bias
    if dt > 0.0:
        s.dt_est = dt
        ekf_predict(s, p, w_, dt, gyr[i, 0], gyr[i, 1], gyr[i, 2])
    bandwidth = 0.5 / s.dt_est
    g = p.gravity
    w0, w1, w2 = gyr[i, 0] - b[0], gyr[i, 1] - b[1], gyr[i, 2] - b[2]
    lr = p.bias_learn_rate
    slow = lr <= 0.0 or w0 * w0 + w1 * w1 + w2 * w2 <= lr * lr
    learn = slow
    if acc_ok:
        a0, a1, a2 = acc[i, 0], acc[i, 1], acc[i, 2]
        dev = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2) - g
        var = (p.acc_noise * p.acc_noise * bandwidth + p.acc_motion * p.acc_motion + dev * dev) / (g * g)
        gate = p.gate_acc
        if p.gate_acc > 0.0 and s.acc_rejected >= p.acc_timeout:
            # ekf.ekf_forget_tilt: widen the attitude variance to the accelerometer's disagreement
            n = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
            d0, d1, d2 = down_in_body(q[0], q[1], q[2], q[3])
            c = -(a0 * d0 + a1 * d1 + a2 * d2) / n
            angle = math.acos(min(1.0, max(-1.0, c)))
            ekf_forget_cross(s.P)
            for k in range(3):
                s.P[k, k] += angle * angle
            s.acc_rejected = 0.0
            gate = 0.0
            info[I_REASON] = R_ACC_AGAIN
        learn = slow and abs(dev) <= p.bias_learn_g * g
        d = ekf_update_acc(s, w_, a0, a1, a2, var, gate, learn)
        s.acc_rejected = ekf_gate_clock(s.acc_rejected, d, p.gate_acc, dt)
        if gate > 0.0 and d > gate:
            info[I_ACC_BAD] = 1.0
            info[I_REASON] = R_ACC_GATE
    s.mag_disturbed = 0.0
    if mag_ok:
        m0, m1, m2 = mag[i, 0], mag[i, 1], mag[i, 2]
        n = math.sqrt(m0 * m0 + m1 * m1 + m2 * m2)
        if s.mag_norm <= 0.0:
            s.mag_norm = n
        scale = s.mag_norm / p.mag_field
        var = (p.mag_noise * p.mag_noise * bandwidth + p.mag_disturbance * p.mag_disturbance) * scale * scale
        gate = p.gate_mag
        trusted = True
        if p.mag_rejection > 0.0:
            h0, h1, h2 = to_earth(q[0], q[1], q[2], q[3], m0, m1, m2)
            trusted = mag_check(s, h0, h1, h2, dt)
        if not trusted:
            d = math.nan  # the field is disturbed (mag_check): no heading update
            info[I_MAG_BAD] = 1.0
            s.mag_disturbed = 1.0
            if info[I_REASON] == R_NONE:
                info[I_REASON] = R_MAG_DIST
        else:
            d = ekf_update_heading(s, w_, m0, m1, m2, var, gate, learn)
        s.mag_rejected = ekf_gate_clock(s.mag_rejected, d, gate, dt)
        if math.isfinite(d) and (gate <= 0.0 or d <= gate):
            s.mag_norm = s.mag_norm + min(1.0, dt / MAG_NORM_TAU) * (n - s.mag_norm)
        if math.isfinite(d) and gate > 0.0 and d > gate:
            if s.mag_rejected >= p.mag_timeout:
                # ekf.ekf_reset_heading: take the changed field as north
                h0, h1, _ = to_earth(q[0], q[1], q[2], q[3], m0, m1, m2)
                nu = math.atan2(-h1, h0)
                w, x, y, z = qmul(math.cos(0.5 * nu), 0.0, 0.0, math.sin(0.5 * nu), q[0], q[1], q[2], q[3])
                q[0], q[1], q[2], q[3] = qnorm(w, x, y, z)
                ekf_forget_cross(s.P)
                s.mag_rejected = 0.0
                if info[I_REASON] == R_NONE:
                    info[I_REASON] = R_MAG_RESET
            else:
                info[I_MAG_BAD] = 1.0
                s.mag_disturbed = 1.0
                if info[I_REASON] == R_NONE:
                    info[I_REASON] = R_MAG_GATE
        elif not math.isfinite(d):
            info[I_MAG_BAD] = 1.0


@_jit_loop
def run_ekf(S, P, t, gyr, acc, mag, speed, has_mag, use_mag, has_speed, max_dt, start, out, info):
    W = new_work()
    for i in range(start, t.shape[0]):
        code, dt, acc_ok, mag_ok = rules(t, gyr, acc, mag, i, has_mag, use_mag, max_dt, info)
        if code == STEP:
            ekf_step(S, P, W, dt, gyr, acc, mag, i, acc_ok, mag_ok, 0.0, info)
        stop = after(out, i, code, S[0].q, acc_ok, mag_ok, info)
        if stop != DONE:
            return (i if stop == BACKWARDS else i + 1), stop
    return t.shape[0], DONE
