"""The arithmetic of the ``decoupled`` filter, as scalar code that numba compiles.

One source, two ways to run it:

- imported normally, every function is compiled by ``numba.njit(cache=True)``: :func:`run` is the
  batch kernel (the whole loop over samples in machine code) and :func:`step` the one-sample path;
- loaded by :func:`reference_module`, the very same source runs as plain Python, sample by sample:
  the reference the compiled kernel is tested against (``tests/test_fusion_decoupled.py``).

Without numba installed the normal import falls back to plain Python too (slow, still correct).

The state is one float64 array ``S`` and the parameters one float64 array ``P`` (SI units: rad,
rad/s, s, m/s², µT), laid out by the index constants below; ``decoupled.py`` builds them from the
filter's Params. Quaternion helpers (:mod:`.quat`) are scalar forms of :mod:`ahrs_viz.rotation`'s conventions
(Hamilton ``[w, x, y, z]``, body -> earth, earth NED, body FRD); the tests check them against it.
Equations are those of D. Laidig and T. Seel, "VQF: Highly Accurate IMU Orientation Estimation with
Bias Estimation and Magnetic Disturbance Rejection", Information Fusion 91 (2023) 187-204 (cited as
[VQF]; "Alg. 1" is its basic algorithm), written anew for NED, real dt and our additions (marked
*ours*): the first magnetic reference may be learned at rest, a heading gain that falls
continuously to zero near the disturbance thresholds, and an optional heading innovation gate.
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
    inlined,
    kernel_module,
    load_plain,
)

_PLAIN = globals().get("_PLAIN", False)  # set by load_plain() before this source runs
_jit, _jit_loop, COMPILED = decorator(_PLAIN)
_jit_entry = entry(_PLAIN)  # called from Python too
_jit_step = entry(_PLAIN, inline=True)  # called from Python, and inlined into the batch loop
_jit_stage = inlined(_PLAIN)  # the step's stages, once per sample each: inlined where called
Q = kernel_module("quat", _PLAIN)  # the scalar quaternion helpers
RULES = kernel_module("rules", _PLAIN)  # the input rules every filter shares
rules, after, STEP, N_INFO, I_REASON = RULES.rules, RULES.after, RULES.STEP, RULES.N_INFO, RULES.I_REASON
R_NONE, R_SKIPPED, R_GAP, R_ACC_UNUSABLE = RULES.R_NONE, RULES.R_SKIPPED, RULES.R_GAP, RULES.R_ACC_UNUSABLE
qmul, qrot, rot_matrix, wrap = Q.qmul, Q.qrot, Q.rot_matrix, Q.wrap

# ------------------------------------------------------------------ parameter layout (P)
P_TAU_ACC = 0  # s, accelerometer low-pass in the almost-inertial frame
P_TAU_MAG = 1  # s, heading correction time constant
P_REST_TH_GYR = 2  # rad/s
P_REST_TH_ACC = 3  # m/s²
P_REST_MIN_T = 4  # s
P_REST_TAU = 5  # s
P_BIAS_SIGMA_INIT = 6  # rad/s
P_BIAS_FORGET_T = 7  # s
P_BIAS_CLIP = 8  # rad/s
P_BIAS_SIGMA_MOTION = 9  # rad/s; 0 disables motion bias estimation
P_BIAS_SIGMA_REST = 10  # rad/s; 0 disables rest bias estimation
P_MAG_NORM_TH = 11  # relative
P_MAG_DIP_TH = 12  # rad
P_MAG_NEW_T = 13  # s
P_MAG_NEW_FIRST_T = 14  # s
P_MAG_NEW_MIN_GYR = 15  # rad/s
P_MAG_MIN_UNDIST_T = 16  # s
P_MAG_MAX_REJECT_T = 17  # s
P_MAG_REJECT_FACTOR = 18  # -
P_MAG_CUR_TAU = 19  # s
P_MAG_REF_TAU = 20  # s
P_MAG_REJECTION = 21  # 1: detect and reject magnetic disturbances
P_MAG_FIRST_AT_REST = 22  # 1: the first reference may be learned at rest (ours)
P_MAG_GATE = 23  # rad; heading innovation beyond this counts as disturbed; 0 disables (ours)
P_MAG_SOFT = 24  # 1: the heading gain falls continuously to 0 as deviations near the thresholds (ours)
P_MAG_PRIOR_NORM = 25  # µT; > 0: the first reference is this expected field (WMM), not learnt (calwire)
P_MAG_PRIOR_DIP = 26  # rad, its dip
P_GYRO_RANGE = 27  # rad/s, the gyro's full scale (0: unknown, clipping found as a flat run at the peak) (ours)
P_SAT_TAU = 28  # s, the specific-force low-pass while re-acquiring the inclination after a clip (ours)
P_SAT_RECOVERY = 29  # s after the last clipped sample the gyro stays distrusted; 0: no clip handling (ours)
N_PARAMS = 30

# ------------------------------------------------------------------ state layout (S)
S_QG = 0  # 4: q_gyr, body -> almost-inertial frame I (strapdown only)
S_QA = 4  # 4: q_acc, I -> 6D earth frame E (inclination correction)
S_DELTA = 8  # heading offset δ, E -> NED, about down
S_ACC_LP = 9  # 3: low-passed specific force in I
S_ACC_Z = 12  # 6: its filter states (2 per axis)
S_SEEDED = 18  # 1 once the low-passes hold their first values
S_BIAS = 19  # 3: gyro bias estimate (body, rad/s)
S_BIAS_P = 22  # 9: its covariance (rad²/s²)
S_REST_GYR = 31  # 3: rest detection: low-passed gyro
S_REST_GYR_Z = 34  # 6
S_REST_ACC = 40  # 3: low-passed specific force (body)
S_REST_ACC_Z = 43  # 6
S_REST_T = 49  # s spent within the rest thresholds
S_REST = 50  # 1 at rest
S_MB_Y = 51  # 2: motion bias: the measurement y = LP(R b̂) − 2 c/dt
S_MB_Y_Z = 53  # 4
S_MB_H = 57  # 6: low-passed first two rows of R(q6)
S_MB_H_Z = 63  # 12
S_MB_SEEDED = 75  # 1 once the motion-bias low-passes hold their first values
S_K_INIT = 76  # heading gain of the start-up average (1, 1/2, 1/3, ... then 0)
S_REF_NORM = 77  # µT, learned field norm (0: none yet)
S_REF_DIP = 78  # rad, learned dip
S_UNDIST_T = 79  # s within the thresholds
S_REJECT_T = 80  # s of rejection spent
S_CAND_NORM = 81  # candidate for a new reference
S_CAND_DIP = 82
S_CAND_T = 83
S_CUR_NORM = 84  # fast low-passed norm, dip and heading disagreement of the current field
S_CUR_DIP = 85
S_CUR_E = 86
S_CUR_Z = 87  # 4: filter states of norm and dip
S_CUR_EZ = 91  # 2: filter states of the disagreement
S_CUR_SEEDED = 93
S_MAG_DIST = 94  # 1 while the field is judged disturbed
S_MAG_E = 95  # rad, last heading disagreement
S_PSI_SIG = 96  # rad, heading uncertainty grown while the field was not trusted (for the gate)
S_DIST_SAMPLES = 97  # number of samples judged disturbed
S_LAST_DT = 98  # coefficient cache: the dt they were computed for
S_C_ACC = 99  # 5: Butterworth b0, b1, b2, a1, a2 for tau_acc
S_C_REST = 104  # 5: for rest_tau
S_C_CUR = 109  # 5: for mag_current_tau
S_K_MAG = 114  # first-order gains for tau_mag and mag_ref_tau
S_K_REF = 115
S_Q_BIAS = 116  # bias process noise per step (rad²/s²)
S_R_REST = 117  # rest measurement variance per step
S_R_MOTION = 118  # motion measurement variance per step
S_G_PREV = 119  # 3: the previous gyro sample (saturation: a flat run, the slopes into and out of it)
S_G_PEAK = 122  # rad/s, largest gyro component seen
S_SAT = 123  # 1 while the gyro clips
S_SAT_T = 124  # s since the last clipped sample
S_SAT_SAMPLES = 125  # number of clipped samples
S_C_ACC_FAST = 126  # 5: Butterworth coefficients for sat_tau
S_ACC_FAST = 131  # 1 while the specific-force low-pass runs on them
S_G_PREV2 = 133  # 3: the gyro sample before the previous one
S_RUN = 136  # 3: per axis, readings in the current run at the limit
S_RUN_A = 139  # 3: the slope (rad/s²) with which the axis entered it
S_RUN_CLIP = 142  # 3: 1 once the run counts as clipped
N_STATE = 145

# scratch space (W), so the per-sample code allocates nothing
W_R = 0  # 9: a rotation matrix
W_H = 9  # 6: motion-bias measurement matrix
W_K = 15  # 9: Kalman gain
W_PN = 24  # 9: updated covariance
W_PHT = 33  # 6: P Hᵀ
N_WORK = 39

SQRT2 = math.sqrt(2.0)
REST_MAX_SPEED = 1.0  # m/s (calwire): above this forward speed the body is moving, not at rest
SAT_MIN_RATE = 1.0  # rad/s: a flat run below this is a slow turn, not a clipped gyro
SAT_PEAK_SHARE = 0.999  # a component this close to the full scale (or to the peak seen) is at the limit
SAT_FLAT_RUN = 3  # equal readings in a row at the top that mean clipped
SAT_MIN_HIDDEN = 0.01  # rad: a hidden turn below this (0.6°) needs no recovery
SAT_DIP_TH = 10.0 * math.pi / 180.0  # rad: the least dip threshold (VQF's) while re-acquiring after a clip
SAT_MAX_HIDDEN = 0.5  # rad: the most one clipped run is taken to have hidden (slopes are noisy)
SAT_EXCESS = 1.0  # rad/s: how much faster than the full scale the body may turn while clipped (heading allowance)


# ------------------------------------------------------------------ quaternion helpers


@_jit
def qnormalize(S, i):
    n = math.sqrt(S[i] * S[i] + S[i + 1] * S[i + 1] + S[i + 2] * S[i + 2] + S[i + 3] * S[i + 3])
    S[i] /= n
    S[i + 1] /= n
    S[i + 2] /= n
    S[i + 3] /= n


@_jit
def q6(S):
    """6D attitude q_acc ⊗ q_gyr (body -> E) [VQF Alg. 1 step 15]."""
    return qmul(S[S_QA], S[S_QA + 1], S[S_QA + 2], S[S_QA + 3], S[S_QG], S[S_QG + 1], S[S_QG + 2], S[S_QG + 3])


@_jit_step
def attitude(S):
    """9D attitude (δ about down) ⊗ q6, with w ≥ 0 [VQF Alg. 1 step 21]."""
    w, x, y, z = q6(S)
    h = 0.5 * S[S_DELTA]
    w, x, y, z = qmul(math.cos(h), 0.0, 0.0, math.sin(h), w, x, y, z)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if w < 0.0:
        n = -n
    return w / n, x / n, y / n, z / n


# ------------------------------------------------------------------ filters


@_jit
def butter2(S, c, tau, dt):
    """Second-order Butterworth low-pass with cutoff f_c = √2 / (2π τ) [VQF: tau_acc], discretised by
    the bilinear transform with pre-warping for this dt; a pass-through when τ is below ~dt."""
    fc = SQRT2 / (2.0 * math.pi * tau) if tau > 0.0 else 1e300
    if fc * dt >= 0.45:
        S[c] = 1.0
        S[c + 1] = 0.0
        S[c + 2] = 0.0
        S[c + 3] = 0.0
        S[c + 4] = 0.0
        return
    C = math.tan(math.pi * fc * dt)
    D = C * C + SQRT2 * C + 1.0
    b0 = C * C / D
    S[c] = b0
    S[c + 1] = 2.0 * b0
    S[c + 2] = b0
    S[c + 3] = 2.0 * (C * C - 1.0) / D
    S[c + 4] = (1.0 - SQRT2 * C + C * C) / D


@_jit
def lp(S, c, z, ch, x):
    """One step of the low-pass with coefficients at S[c:c+5] on channel ``ch`` (states S[z+2ch],
    S[z+2ch+1], direct form II transposed); returns the output."""
    i = z + 2 * ch
    y = S[c] * x + S[i]
    S[i] = S[c + 1] * x - S[c + 3] * y + S[i + 1]
    S[i + 1] = S[c + 2] * x - S[c + 4] * y
    return y


@_jit
def lp_seed(S, c, z, ch, x):
    """Set channel ``ch`` to the steady state of a constant input x (output x)."""
    i = z + 2 * ch
    S[i + 1] = (S[c + 2] - S[c + 4]) * x
    S[i] = (S[c + 1] - S[c + 3]) * x + S[i + 1]


@_jit
def lp3(S, c, z, out, seed, x0, x1, x2):
    """A 3-vector through the low-pass (channels 0-2 at z; seeded with x first when ``seed``); the
    output is stored at S[out:out+3] and returned."""
    if seed:
        lp_seed(S, c, z, 0, x0)
        lp_seed(S, c, z, 1, x1)
        lp_seed(S, c, z, 2, x2)
    y0 = lp(S, c, z, 0, x0)
    y1 = lp(S, c, z, 1, x1)
    y2 = lp(S, c, z, 2, x2)
    S[out] = y0
    S[out + 1] = y1
    S[out + 2] = y2
    return y0, y1, y2


@_jit
def gain(tau, dt):
    """First-order low-pass gain k = 1 − exp(−dt/τ) (1 for τ ≤ 0)."""
    return 1.0 - math.exp(-dt / tau) if tau > 0.0 else 1.0


@_jit
def coefficients(S, P, dt):
    """Everything that depends on dt only, recomputed when dt changes."""
    S[S_LAST_DT] = dt
    butter2(S, S_C_ACC, P[P_TAU_ACC], dt)
    butter2(S, S_C_REST, P[P_REST_TAU], dt)
    butter2(S, S_C_CUR, P[P_MAG_CUR_TAU], dt)
    butter2(S, S_C_ACC_FAST, P[P_SAT_TAU], dt)
    S[S_K_MAG] = gain(P[P_TAU_MAG], dt)
    S[S_K_REF] = gain(P[P_MAG_REF_TAU], dt)
    # Bias random walk: σ grows from 0 to 0.1 °/s in bias_forgetting_time [VQF, biasForgettingTime].
    q = (0.1 * math.pi / 180.0) ** 2 / P[P_BIAS_FORGET_T] * dt
    S[S_Q_BIAS] = q
    # Measurement variances chosen so the steady-state σ of a scalar Kalman filter, √(q r), equals
    # the converged σ the user asks for (bias_sigma_rest / bias_sigma_motion).
    S[S_R_REST] = P[P_BIAS_SIGMA_REST] ** 4 / q
    S[S_R_MOTION] = P[P_BIAS_SIGMA_MOTION] ** 4 / q


# ------------------------------------------------------------------ state set-up


@_jit_entry
def reset_state(S, P):
    for i in range(N_STATE):
        S[i] = 0.0
    S[S_QG] = 1.0
    S[S_QA] = 1.0
    s2 = P[P_BIAS_SIGMA_INIT] ** 2
    S[S_BIAS_P] = s2
    S[S_BIAS_P + 4] = s2
    S[S_BIAS_P + 8] = s2
    S[S_K_INIT] = 1.0
    S[S_MAG_DIST] = 1.0 if P[P_MAG_REJECTION] > 0.0 else 0.0  # no reference yet
    if P[P_MAG_PRIOR_NORM] > 0.0:
        # *ours* (calwire): an expected field (the World Magnetic Model's at a configured place) is the
        # reference from the start, so a field disturbed at power-up is not learnt as the reference
        S[S_REF_NORM] = P[P_MAG_PRIOR_NORM]
        S[S_REF_DIP] = P[P_MAG_PRIOR_DIP]
    S[S_LAST_DT] = -1.0
    S[S_SAT_T] = 1e300  # never clipped


@_jit_entry
def set_attitude(S, w, x, y, z):
    """Start from attitude q: I = E = NED at this instant, so q_gyr = q, q_acc = 1, δ = 0."""
    S[S_QG] = w
    S[S_QG + 1] = x
    S[S_QG + 2] = y
    S[S_QG + 3] = z
    S[S_QA] = 1.0
    S[S_QA + 1] = 0.0
    S[S_QA + 2] = 0.0
    S[S_QA + 3] = 0.0
    S[S_DELTA] = 0.0
    S[S_SEEDED] = 0.0


# ------------------------------------------------------------------ one sample


@_jit
def bias_rest_update(S, W, z0, z1, z2, r):
    """Kalman update of the bias with a direct measurement z (H = I, variance r) [VQF rest bias]."""
    p = S_BIAS_P
    # A = P + r I, symmetric 3x3; K = P A⁻¹
    a00 = S[p] + r
    a01 = S[p + 1]
    a02 = S[p + 2]
    a11 = S[p + 4] + r
    a12 = S[p + 5]
    a22 = S[p + 8] + r
    c00 = a11 * a22 - a12 * a12
    c01 = a02 * a12 - a01 * a22
    c02 = a01 * a12 - a02 * a11
    c11 = a00 * a22 - a02 * a02
    c12 = a01 * a02 - a00 * a12
    c22 = a00 * a11 - a01 * a01
    det = a00 * c00 + a01 * c01 + a02 * c02
    inv = (c00 / det, c01 / det, c02 / det, c01 / det, c11 / det, c12 / det, c02 / det, c12 / det, c22 / det)
    K = W[W_K : W_K + 9]
    for i in range(3):
        for j in range(3):
            K[3 * i + j] = S[p + 3 * i] * inv[j] + S[p + 3 * i + 1] * inv[3 + j] + S[p + 3 * i + 2] * inv[6 + j]
    e0 = z0 - S[S_BIAS]
    e1 = z1 - S[S_BIAS + 1]
    e2 = z2 - S[S_BIAS + 2]
    for i in range(3):
        S[S_BIAS + i] += K[3 * i] * e0 + K[3 * i + 1] * e1 + K[3 * i + 2] * e2
    # P ← (I − K) P
    Pn = W[W_PN : W_PN + 9]
    for i in range(3):
        for j in range(3):
            Pn[3 * i + j] = S[p + 3 * i + j] - (
                K[3 * i] * S[p + j] + K[3 * i + 1] * S[p + 3 + j] + K[3 * i + 2] * S[p + 6 + j]
            )
    for i in range(3):
        for j in range(3):
            S[p + 3 * i + j] = 0.5 * (Pn[3 * i + j] + Pn[3 * j + i])


@_jit
def bias_motion_update(S, W, y0, y1, h, r):
    """Kalman update with two measurements y = H b (H: 2x3 in h[0:6], variance r each)."""
    p = S_BIAS_P
    # PHt (3x2)
    PHt = W[W_PHT : W_PHT + 6]
    for i in range(3):
        for k in range(2):
            PHt[2 * i + k] = S[p + 3 * i] * h[3 * k] + S[p + 3 * i + 1] * h[3 * k + 1] + S[p + 3 * i + 2] * h[3 * k + 2]
    # A = H P Hᵀ + r I (2x2)
    a00 = h[0] * PHt[0] + h[1] * PHt[2] + h[2] * PHt[4] + r
    a01 = h[0] * PHt[1] + h[1] * PHt[3] + h[2] * PHt[5]
    a11 = h[3] * PHt[1] + h[4] * PHt[3] + h[5] * PHt[5] + r
    det = a00 * a11 - a01 * a01
    i00 = a11 / det
    i01 = -a01 / det
    i11 = a00 / det
    e0 = y0 - (h[0] * S[S_BIAS] + h[1] * S[S_BIAS + 1] + h[2] * S[S_BIAS + 2])
    e1 = y1 - (h[3] * S[S_BIAS] + h[4] * S[S_BIAS + 1] + h[5] * S[S_BIAS + 2])
    K = W[W_K : W_K + 6]
    for i in range(3):
        K[2 * i] = PHt[2 * i] * i00 + PHt[2 * i + 1] * i01
        K[2 * i + 1] = PHt[2 * i] * i01 + PHt[2 * i + 1] * i11
    for i in range(3):
        S[S_BIAS + i] += K[2 * i] * e0 + K[2 * i + 1] * e1
    # P ← P − K H P  (K H P = K PHtᵀ)
    Pn = W[W_PN : W_PN + 9]
    for i in range(3):
        for j in range(3):
            Pn[3 * i + j] = S[p + 3 * i + j] - (K[2 * i] * PHt[2 * j] + K[2 * i + 1] * PHt[2 * j + 1])
    for i in range(3):
        for j in range(3):
            S[p + 3 * i + j] = 0.5 * (Pn[3 * i + j] + Pn[3 * j + i])


@_jit
def bias_clip(S, P):
    c = P[P_BIAS_CLIP]
    for i in range(3):
        if S[S_BIAS + i] > c:
            S[S_BIAS + i] = c
        elif S[S_BIAS + i] < -c:
            S[S_BIAS + i] = -c


@_jit_stage
def rest_detect(S, P, dt, g0, g1, g2, a0, a1, a2):
    """Rest: gyro and specific force stay close to their low-passed values, and the low-passed gyro
    below bias_clip, for rest_min_t [VQF rest detection]."""
    seed = S[S_SEEDED] == 0.0
    lg0, lg1, lg2 = lp3(S, S_C_REST, S_REST_GYR_Z, S_REST_GYR, seed, g0, g1, g2)
    la0, la1, la2 = lp3(S, S_C_REST, S_REST_ACC_Z, S_REST_ACC, seed, a0, a1, a2)
    dg = (g0 - lg0) ** 2 + (g1 - lg1) ** 2 + (g2 - lg2) ** 2
    da = (a0 - la0) ** 2 + (a1 - la1) ** 2 + (a2 - la2) ** 2
    clip = P[P_BIAS_CLIP]
    if (
        dg >= P[P_REST_TH_GYR] ** 2
        or da >= P[P_REST_TH_ACC] ** 2
        or abs(lg0) > clip
        or abs(lg1) > clip
        or abs(lg2) > clip
    ):
        S[S_REST_T] = 0.0
        S[S_REST] = 0.0
    else:
        S[S_REST_T] += dt
        if S[S_REST_T] >= P[P_REST_MIN_T]:
            S[S_REST] = 1.0


@_jit_stage
def accel_update(S, P, W, dt, a0, a1, a2, recovering):
    """Inclination correction from the specific force low-passed in the almost-inertial frame I
    [VQF Alg. 1 steps 9-14], and the motion bias estimate from that correction. While
    ``recovering`` from a clipped gyro (*ours*) the low-pass is the faster one of sat_tau and the
    bias is not estimated (the large corrections then are the clip's, not the bias's)."""
    fast = recovering
    c = S_C_ACC_FAST if fast else S_C_ACC
    if S[S_SEEDED] != 0.0 and S[S_ACC_FAST] != (1.0 if fast else 0.0):
        # switching coefficients: restart the low-pass at its last output, so the output is continuous
        lp_seed(S, c, S_ACC_Z, 0, S[S_ACC_LP])
        lp_seed(S, c, S_ACC_Z, 1, S[S_ACC_LP + 1])
        lp_seed(S, c, S_ACC_Z, 2, S[S_ACC_LP + 2])
    S[S_ACC_FAST] = 1.0 if fast else 0.0
    # [a]_I = q_gyr ⊗ a ⊗ q_gyr*  (step 9)
    ix, iy, iz = qrot(S[S_QG], S[S_QG + 1], S[S_QG + 2], S[S_QG + 3], a0, a1, a2)
    seed = S[S_SEEDED] == 0.0
    if seed:
        # Seed with the specific force the current attitude expects (up in E, seen in I), so a
        # start from reset(q0) is not overridden by one sample and a start from the sensors agrees.
        n = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
        sx, sy, sz = qrot(S[S_QA], -S[S_QA + 1], -S[S_QA + 2], -S[S_QA + 3], 0.0, 0.0, -n)
        lp_seed(S, c, S_ACC_Z, 0, sx)
        lp_seed(S, c, S_ACC_Z, 1, sy)
        lp_seed(S, c, S_ACC_Z, 2, sz)
    # low-pass in I (step 10)
    lx, ly, lz = lp3(S, c, S_ACC_Z, S_ACC_LP, False, ix, iy, iz)
    # to E and normalise (steps 11-12)
    ex, ey, ez = qrot(S[S_QA], S[S_QA + 1], S[S_QA + 2], S[S_QA + 3], lx, ly, lz)
    n = math.sqrt(ex * ex + ey * ey + ez * ez)
    if not n > 0.0:
        return
    ex /= n
    ey /= n
    ez /= n
    # The rotation taking e onto "up" (0, 0, −1) in NED, about the horizontal axis e × up (steps 13-14,
    # with NED's up): q = [√((1 − e_z)/2), −e_y/(2 q_w), e_x/(2 q_w), 0].
    qw = math.sqrt(max(0.5 * (1.0 - ez), 0.0))
    if qw > 1e-6:
        cx = -ey / (2.0 * qw)
        cy = ex / (2.0 * qw)
    else:
        qw, cx, cy = 0.0, 1.0, 0.0
    # Motion bias estimate: this step's correction undoes the tilt drift the bias error caused, as
    # seen through the low-pass: −2 c/dt ≈ LP(R) (b − b̂) (horizontal rows of R = R(q6)). With
    # LP(R b̂) added, y = LP(R b̂) − 2 c/dt measures LP(R) b: a Kalman update with H = LP(R) [VQF
    # motion bias estimation].
    if recovering:
        S[S_MB_SEEDED] = 0.0  # its low-passes start again from the state after the recovery
    elif P[P_BIAS_SIGMA_MOTION] > 0.0:
        R = W[W_R : W_R + 9]
        w, x, y, z = q6(S)
        rot_matrix(w, x, y, z, R)
        b0 = S[S_BIAS]
        b1 = S[S_BIAS + 1]
        b2 = S[S_BIAS + 2]
        rb0 = R[0] * b0 + R[1] * b1 + R[2] * b2
        rb1 = R[3] * b0 + R[4] * b1 + R[5] * b2
        if S[S_MB_SEEDED] == 0.0:
            lp_seed(S, c, S_MB_Y_Z, 0, rb0)
            lp_seed(S, c, S_MB_Y_Z, 1, rb1)
            for k in range(6):
                lp_seed(S, c, S_MB_H_Z, k, R[k])
            S[S_MB_SEEDED] = 1.0
        yl0 = lp(S, c, S_MB_Y_Z, 0, rb0) - 2.0 * cx / dt
        yl1 = lp(S, c, S_MB_Y_Z, 1, rb1) - 2.0 * cy / dt
        h = W[W_H : W_H + 6]
        for k in range(6):
            h[k] = lp(S, c, S_MB_H_Z, k, R[k])
            S[S_MB_H + k] = h[k]
        S[S_MB_Y] = yl0
        S[S_MB_Y + 1] = yl1
        if S[S_REST] == 0.0:  # at rest the direct rest measurement is better
            bias_motion_update(S, W, yl0, yl1, h, S[S_R_MOTION])
            bias_clip(S, P)
    # q_acc ← q_corr ⊗ q_acc (step 14)
    w, x, y, z = qmul(qw, cx, cy, 0.0, S[S_QA], S[S_QA + 1], S[S_QA + 2], S[S_QA + 3])
    S[S_QA] = w
    S[S_QA + 1] = x
    S[S_QA + 2] = y
    S[S_QA + 3] = z
    qnormalize(S, S_QA)


@_jit_stage
def mag_update(S, P, W, dt, gyr_norm, m0, m1, m2):
    """Heading: the field's direction in E corrects the scalar offset δ [VQF Alg. 1 steps 16-20]; the
    field's norm and dip against a learned reference decide whether to trust it [VQF magnetic
    disturbance rejection], plus our start-up reference, soft rejection and innovation gate."""
    w, x, y, z = q6(S)
    R = W[W_R : W_R + 9]
    rot_matrix(w, x, y, z, R)
    # field in E (step 17)
    mx = R[0] * m0 + R[1] * m1 + R[2] * m2
    my = R[3] * m0 + R[4] * m1 + R[5] * m2
    mz = R[6] * m0 + R[7] * m1 + R[8] * m2
    norm = math.sqrt(mx * mx + my * my + mz * mz)
    if not norm > 0.0:
        return
    dip = math.asin(max(-1.0, min(1.0, mz / norm)))  # NED: positive below the horizon
    # disagreement between the field's heading and δ (steps 18-19): Rz(δ) must turn the field's
    # horizontal part onto north, δ_mag = −atan2(m_y, m_x).
    e = wrap(-math.atan2(my, mx) - S[S_DELTA])
    S[S_MAG_E] = e
    k = S[S_K_MAG]
    if P[P_MAG_REJECTION] > 0.0:
        c = S_C_CUR
        if S[S_CUR_SEEDED] == 0.0:
            lp_seed(S, c, S_CUR_Z, 0, norm)
            lp_seed(S, c, S_CUR_Z, 1, dip)
            lp_seed(S, c, S_CUR_EZ, 0, e)
            S[S_CUR_SEEDED] = 1.0
        cn = lp(S, c, S_CUR_Z, 0, norm)
        cd = lp(S, c, S_CUR_Z, 1, dip)
        ce = lp(S, c, S_CUR_EZ, 0, e)
        S[S_CUR_NORM] = cn
        S[S_CUR_DIP] = cd
        S[S_CUR_E] = ce
        kref = S[S_K_REF]
        th_n = P[P_MAG_NORM_TH]
        th_d = P[P_MAG_DIP_TH]
        if S[S_SAT] > 0.0 or S[S_SAT_T] < P[P_SAT_RECOVERY]:
            th_d = max(th_d, SAT_DIP_TH)  # *ours*: while the inclination re-acquires after a clip
        gate = P[P_MAG_GATE]
        if S[S_REF_NORM] > 0.0:
            # deviations in units of their thresholds: |u| < 1 is within
            un = (cn - S[S_REF_NORM]) / (th_n * S[S_REF_NORM])
            ud = (cd - S[S_REF_DIP]) / th_d
            ue = 0.0
            if gate > 0.0 and S[S_K_INIT] == 0.0:
                # *ours*: the field should also point where the gyro-propagated heading says; the
                # allowance widens with the heading uncertainty built up while it was not trusted
                ue = ce / (gate + 3.0 * S[S_PSI_SIG])
            if abs(un) < 1.0 and abs(ud) < 1.0 and abs(ue) < 1.0:
                S[S_UNDIST_T] += dt
                if S[S_UNDIST_T] >= P[P_MAG_MIN_UNDIST_T]:
                    S[S_MAG_DIST] = 0.0
                    S[S_REF_NORM] += kref * (cn - S[S_REF_NORM])
                    S[S_REF_DIP] += kref * (cd - S[S_REF_DIP])
                if P[P_MAG_SOFT] > 0.0:
                    # *ours*: a field near the thresholds is trusted less, continuously down to 0
                    k *= (1.0 - un * un) * (1.0 - ud * ud) * (1.0 - ue * ue)
            else:
                S[S_UNDIST_T] = 0.0
                S[S_MAG_DIST] = 1.0
        # candidate for a new reference: a field that stays homogeneous while the sensor turns
        if abs(cn - S[S_CAND_NORM]) < th_n * S[S_CAND_NORM] and abs(cd - S[S_CAND_DIP]) < th_d:
            first = S[S_REF_NORM] == 0.0
            if gyr_norm >= P[P_MAG_NEW_MIN_GYR] or (first and P[P_MAG_FIRST_AT_REST] > 0.0):
                S[S_CAND_T] += dt
            S[S_CAND_NORM] += kref * (cn - S[S_CAND_NORM])
            S[S_CAND_DIP] += kref * (cd - S[S_CAND_DIP])
            if S[S_MAG_DIST] > 0.0 and (
                S[S_CAND_T] >= P[P_MAG_NEW_T] or (first and S[S_CAND_T] >= P[P_MAG_NEW_FIRST_T])
            ):
                S[S_REF_NORM] = S[S_CAND_NORM]
                S[S_REF_DIP] = S[S_CAND_DIP]
                S[S_MAG_DIST] = 0.0
                S[S_UNDIST_T] = P[P_MAG_MIN_UNDIST_T]
        else:
            S[S_CAND_T] = 0.0
            S[S_CAND_NORM] = cn
            S[S_CAND_DIP] = cd
        # heading uncertainty for the gate: grows with the vertical gyro-bias uncertainty while the
        # field is not trusted, shrinks with the correction's time constant when it is
        if S[S_MAG_DIST] > 0.0:
            ux = R[6]  # the body's components of "down": the third row of R
            uy = R[7]
            uz = R[8]
            p = S_BIAS_P
            var = (
                ux * (S[p] * ux + S[p + 1] * uy + S[p + 2] * uz)
                + uy * (S[p + 3] * ux + S[p + 4] * uy + S[p + 5] * uz)
                + uz * (S[p + 6] * ux + S[p + 7] * uy + S[p + 8] * uz)
            )
            S[S_PSI_SIG] += math.sqrt(max(var, 0.0)) * dt
        elif S[S_SAT] == 0.0:
            S[S_PSI_SIG] *= 1.0 - S[S_K_MAG]
        if S[S_SAT] > 0.0:
            S[S_PSI_SIG] += SAT_EXCESS * dt  # the turn the clipped gyro did not see
        # rejection: none for up to mag_max_rejection_time, then slower corrections; time spent
        # undisturbed earns rejection time back at mag_rejection_factor
        if S[S_MAG_DIST] > 0.0:
            S[S_DIST_SAMPLES] += 1.0
            if S[S_REJECT_T] <= P[P_MAG_MAX_REJECT_T]:
                S[S_REJECT_T] += dt
                k = 0.0
            else:
                k /= P[P_MAG_REJECT_FACTOR]
        else:
            S[S_REJECT_T] = max(S[S_REJECT_T] - P[P_MAG_REJECT_FACTOR] * dt, 0.0)
    # start-up: average the first samples (gains 1, 1/2, 1/3, ...) until that is slower than k_mag
    ki = S[S_K_INIT]
    if ki != 0.0:
        if k < ki:
            k = ki
        ki = ki / (ki + 1.0)
        if ki * P[P_TAU_MAG] < dt:
            ki = 0.0
        S[S_K_INIT] = ki
    S[S_DELTA] = wrap(S[S_DELTA] + k * e)


@_jit
def clip_axis(S, P, k, g, top, dt):
    """*ours*: one gyro axis's clipping. A clipped axis reads its limit: at the full scale (when
    known) or flat (SAT_FLAT_RUN equal readings at the largest rate seen). Returns (clipped now,
    the turn the limit hid, in rad, once the run ends: 0 otherwise). The hidden turn is the area
    above the limit of a parabola through the run with the slopes the axis entered and left it with:
    ω = lim + c t (T − t), c = (a + b) / 2T, area (a + b) T² / 12."""
    a = abs(g)
    lim = P[P_GYRO_RANGE] * SAT_PEAK_SHARE
    prev = S[S_G_PREV + k]
    prev2 = S[S_G_PREV2 + k]
    at = lim > 0.0 and a >= lim
    flat = g == prev and a >= top
    sign = 1.0 if g >= 0.0 else -1.0
    hidden = 0.0
    run = S[S_RUN + k]
    if at or flat:
        if run == 0.0:
            if flat:  # the previous reading was at the limit too: the slope into it is prev − prev2
                run = 2.0
                S[S_RUN_A + k] = max(sign * (prev - prev2) / dt, 0.0)
            else:
                run = 1.0
                S[S_RUN_A + k] = max(sign * (g - prev) / dt, 0.0)
        else:
            run += 1.0
    elif run > 0.0:
        if S[S_RUN_CLIP + k] > 0.0:
            sign = 1.0 if prev >= 0.0 else -1.0
            out = max(sign * (prev - g) / dt, 0.0)
            T = run * dt
            hidden = sign * min((S[S_RUN_A + k] + out) * T * T / 12.0, SAT_MAX_HIDDEN)
        run = 0.0
    clipped = at or (flat and run >= SAT_FLAT_RUN)
    if run == 0.0:
        S[S_RUN_CLIP + k] = 0.0
    elif clipped:
        S[S_RUN_CLIP + k] = 1.0
    S[S_RUN + k] = run
    S[S_G_PREV2 + k] = prev
    S[S_G_PREV + k] = g
    return clipped, hidden


@_jit_stage
def saturated(S, P, g0, g1, g2, dt):
    """*ours*: is this gyro sample clipped (any axis), and the turn (rotation vector, body, rad) the
    limit hid on the axes whose clipping just ended."""
    peak = max(S[S_G_PEAK], abs(g0), abs(g1), abs(g2))
    S[S_G_PEAK] = peak
    top = max(SAT_MIN_RATE, SAT_PEAK_SHARE * peak)
    c0, h0 = clip_axis(S, P, 0, g0, top, dt)
    c1, h1 = clip_axis(S, P, 1, g1, top, dt)
    c2, h2 = clip_axis(S, P, 2, g2, top, dt)
    return c0 or c1 or c2, h0, h1, h2


@_jit_step
def step(S, P, W, dt, g0, g1, g2, acc_ok, a0, a1, a2, mag_ok, m0, m1, m2, v):
    """Advance by dt (s) with one sample; acc_ok / mag_ok say which inputs are usable; v is the
    forward speed (m/s along body x, 0: unknown) for the centripetal correction."""
    if not dt > 0.0:
        return
    if abs(dt - S[S_LAST_DT]) > 1e-6 * dt:  # timestamps jitter in the last digits: keep the coefficients
        coefficients(S, P, dt)
    recovering = False
    if P[P_SAT_RECOVERY] > 0.0:
        clipped, h0, h1, h2 = saturated(S, P, g0, g1, g2, dt)
        if h0 != 0.0 or h1 != 0.0 or h2 != 0.0:
            # the turn the limit hid, put back once the run is over (q_gyr ⊗ exp(h / 2))
            hn = math.sqrt(h0 * h0 + h1 * h1 + h2 * h2)
            sh = math.sin(0.5 * hn) / hn
            w, x, y, z = qmul(
                S[S_QG], S[S_QG + 1], S[S_QG + 2], S[S_QG + 3], math.cos(0.5 * hn), sh * h0, sh * h1, sh * h2
            )
            S[S_QG] = w
            S[S_QG + 1] = x
            S[S_QG + 2] = y
            S[S_QG + 3] = z
            qnormalize(S, S_QG)
        if clipped:
            S[S_SAT] = 1.0
            S[S_SAT_SAMPLES] += 1.0
        else:
            S[S_SAT] = 0.0
        S[S_SAT_T] += dt
        if abs(h0) + abs(h1) + abs(h2) >= SAT_MIN_HIDDEN:
            S[S_SAT_T] = 0.0  # the clip hid a turn worth re-acquiring the inclination for
        recovering = clipped or S[S_SAT_T] < P[P_SAT_RECOVERY]
    # bias-corrected strapdown integration q_gyr ← q_gyr ⊗ exp(ω dt / 2) [VQF Alg. 1 step 8]
    w0 = g0 - S[S_BIAS]
    w1 = g1 - S[S_BIAS + 1]
    w2 = g2 - S[S_BIAS + 2]
    wn = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    if wn > 1e-12:
        h = 0.5 * wn * dt
        s = math.sin(h) / wn
        w, x, y, z = qmul(S[S_QG], S[S_QG + 1], S[S_QG + 2], S[S_QG + 3], math.cos(h), s * w0, s * w1, s * w2)
        S[S_QG] = w
        S[S_QG + 1] = x
        S[S_QG + 2] = y
        S[S_QG + 3] = z
        qnormalize(S, S_QG)
    # the bias is a random walk: its covariance grows, up to its initial value
    q = S[S_Q_BIAS]
    cap = P[P_BIAS_SIGMA_INIT] ** 2
    for i in range(3):
        j = S_BIAS_P + 4 * i
        S[j] = min(S[j] + q, cap)
    if acc_ok and v != 0.0:
        # *ours* (calwire), the seed sketch's Accel_adjust: a body moving at v = (v, 0, 0) while turning
        # at ω feels ω × v on top of gravity; remove it from the specific force before it corrects
        # the inclination: f_y −= v ω_z, f_z += v ω_y (ω bias-corrected).
        a1 -= v * w2
        a2 += v * w1
    if acc_ok:
        if P[P_BIAS_SIGMA_REST] > 0.0 and abs(v) >= REST_MAX_SPEED:
            # *ours* (calwire): a body with a forward speed is not at rest, however smoothly it turns
            # (a slow pitch in flight passes the rest thresholds and would be learnt as gyro bias)
            S[S_REST_T] = 0.0
            S[S_REST] = 0.0
        elif P[P_BIAS_SIGMA_REST] > 0.0:
            rest_detect(S, P, dt, g0, g1, g2, a0, a1, a2)
            if S[S_REST] > 0.0 and not recovering:
                bias_rest_update(S, W, S[S_REST_GYR], S[S_REST_GYR + 1], S[S_REST_GYR + 2], S[S_R_REST])
                bias_clip(S, P)
        accel_update(S, P, W, dt, a0, a1, a2, recovering)
        S[S_SEEDED] = 1.0
    if mag_ok:
        mag_update(S, P, W, dt, wn, m0, m1, m2)


# ------------------------------------------------------------------ the batch loop


@_jit_loop
def run_decoupled(S, P, t, gyr, acc, mag, speed, has_mag, use_mag, has_speed, max_dt, start, out, info):
    """The shared input rules (:mod:`.rules`) and :func:`step` over samples ``start:``; writes the attitude
    after each into ``out`` and the last sample's flags into ``info``. With ``has_speed``,
    ``speed[i]`` (m/s, NaN: unknown) is the forward speed of sample i (the centripetal correction).

    Returns (index, code): DONE after the last sample; BACKWARDS at the first sample whose time is
    before the previous one (not consumed: the caller re-initialises with it); BROKEN after a step
    that made the state non-finite (index = the next sample).
    """
    W = np.empty(N_WORK)
    for i in range(start, t.shape[0]):
        code, dt, acc_ok, mag_ok = rules(t, gyr, acc, mag, i, has_mag, use_mag, max_dt, info)
        if code == STEP:
            m0 = m1 = m2 = 0.0
            if has_mag and use_mag:
                m0, m1, m2 = mag[i, 0], mag[i, 1], mag[i, 2]
            v = 0.0
            if has_speed and math.isfinite(speed[i]):
                v = speed[i]
            step(
                S,
                P,
                W,
                dt,
                gyr[i, 0],
                gyr[i, 1],
                gyr[i, 2],
                acc_ok,
                acc[i, 0],
                acc[i, 1],
                acc[i, 2],
                mag_ok,
                m0,
                m1,
                m2,
                v,
            )
        stop = after(out, i, code, attitude(S), acc_ok, mag_ok, info)
        if stop != DONE:
            return (i if stop == BACKWARDS else i + 1), stop
    return t.shape[0], DONE


def warm(K) -> None:
    """Call the per-sample functions of module K once with the types DecoupledFilter uses, so they
    are loaded (or compiled) before the live path needs them (jit.Warmer)."""
    S = np.zeros(K.N_STATE)
    P = np.zeros(K.N_PARAMS)
    P[K.P_TAU_ACC] = P[K.P_TAU_MAG] = P[K.P_REST_TAU] = P[K.P_BIAS_FORGET_T] = 1.0
    K.reset_state(S, P)
    K.set_attitude(S, 1.0, 0.0, 0.0, 0.0)
    K.step(S, P, np.zeros(K.N_WORK), 0.01, 0.0, 0.0, 0.0, True, 0.0, 0.0, -9.8, True, 20.0, 0.0, 40.0, 0.0)
    K.attitude(S)


def reference_module():
    """This source loaded again as plain Python (no numba): the per-sample reference implementation."""
    return load_plain(__name__, __file__)
