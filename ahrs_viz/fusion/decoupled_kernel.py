"""The arithmetic of the ``decoupled`` filter (:mod:`.decoupled`): one scalar source, compiled by
numba (:func:`run_decoupled` the batch loop, :func:`decoupled_step` the one-sample path, both around
:func:`step`) or loaded by :func:`reference_module` as plain Python, the reference
(docs/default-filter.md, "Compiled kernel").

State and parameters are the records :data:`DECOUPLED_STATE` and :data:`DECOUPLED_PARAMS` (SI
units). Equations are [VQF]'s (D. Laidig and T. Seel, Information Fusion 91 (2023) 187-204; "Alg. 1"
its basic algorithm) for NED and real dt, our additions marked *ours*; each routine cites its step,
docs/default-filter.md derives them. The gyro-clipping stage (ours) is :mod:`.decoupled_clip`, the
gyro-bias Kalman updates :mod:`.decoupled_bias`.
"""

from __future__ import annotations

import math

import numpy as np

from ..jit import decorator, entry, inlined, kernel_module, load_plain

_PLAIN = globals().get("_PLAIN", False)  # set by load_plain() before this source runs
_jit, _jit_loop, COMPILED = decorator(_PLAIN)
_jit_entry = entry(_PLAIN)  # the one-sample step KernelFilter calls
_jit_step = entry(_PLAIN, inline=True)  # called from Python, and inlined into the batch loop
_jit_stage = inlined(_PLAIN)  # the step's stages, once per sample each: inlined where called
Q = kernel_module(".quat", _PLAIN, __package__)  # the scalar quaternion helpers
RULES = kernel_module(".rules", _PLAIN, __package__)  # the input rules every filter shares
CLIP = kernel_module(".decoupled_clip", _PLAIN, __package__)  # the gyro-clipping stage (ours)
BACKWARDS, DONE = RULES.BACKWARDS, RULES.DONE
rules, after, STEP = RULES.rules, RULES.after, RULES.STEP
qmul, qrot, to_earth, down_in_body, wrap = Q.qmul, Q.qrot, Q.to_earth, Q.down_in_body, Q.wrap
BIAS = kernel_module(".decoupled_bias", _PLAIN, __package__)  # the gyro-bias Kalman updates
saturation_update, SAT_EXCESS, SAT_DIP_TH = CLIP.saturation_update, CLIP.SAT_EXCESS, CLIP.SAT_DIP_TH
hidden_from_vectors = CLIP.hidden_from_vectors
bias_rest_update, bias_motion_update = BIAS.bias_rest_update, BIAS.bias_motion_update
bias_clip = BIAS.bias_clip

# The parameters, SI units. The names of decoupled.DecoupledParams' fields are filled from them
# (degrees to radians) by KernelFilter._params; the rest are derived there (DecoupledFilter).
DECOUPLED_PARAMS = np.dtype(
    [
        ("tau_acc", "f8"),  # s, accelerometer low-pass in the almost-inertial frame
        ("tau_mag", "f8"),  # s, heading correction time constant
        ("rest_th_gyr", "f8"),  # rad/s
        ("rest_th_acc", "f8"),  # m/s²
        ("rest_min_t", "f8"),  # s
        ("rest_tau", "f8"),  # s
        ("bias_sigma_init", "f8"),  # rad/s
        ("bias_forgetting_time", "f8"),  # s
        ("bias_clip", "f8"),  # rad/s
        ("bias_sigma_motion", "f8"),  # rad/s; 0 disables motion bias estimation
        ("bias_sigma_rest", "f8"),  # rad/s; 0 disables rest bias estimation
        ("mag_rejection", "f8"),  # 1: detect and reject magnetic disturbances
        ("mag_norm_th", "f8"),  # relative
        ("mag_dip_th", "f8"),  # rad
        ("mag_new_time", "f8"),  # s
        ("mag_new_first_time", "f8"),  # s
        ("mag_new_min_gyr", "f8"),  # rad/s
        ("mag_first_at_rest", "f8"),  # 1: the first reference may be learned at rest (ours)
        ("mag_min_undisturbed_time", "f8"),  # s
        ("mag_max_rejection_time", "f8"),  # s
        ("mag_rejection_factor", "f8"),  # -
        ("mag_current_tau", "f8"),  # s
        ("mag_ref_tau", "f8"),  # s
        ("mag_gate", "f8"),  # rad; heading innovation beyond this counts as disturbed; 0 disables (ours)
        ("mag_soft", "f8"),  # 1: the heading gain falls continuously to 0 near the thresholds (ours)
        ("mag_prior_norm", "f8"),  # µT; > 0: the first reference is this expected field (WMM), not learnt
        ("mag_prior_dip", "f8"),  # rad, its dip
        ("gyro_range", "f8"),  # rad/s, the gyro's full scale (0: unknown, clipping found as a flat run) (ours)
        ("sat_tau", "f8"),  # s, the specific-force low-pass while re-acquiring the inclination after a clip
        ("sat_recovery_time", "f8"),  # s after the last clipped sample the gyro stays distrusted; 0: off
        # derived (DecoupledFilter._params), so the per-sample code does not square them
        ("bias_var_init", "f8"),  # rad²/s², bias_sigma_init²: the bias covariance's ceiling
        ("rest_th_gyr_sq", "f8"),  # rad²/s²
        ("rest_th_acc_sq", "f8"),  # m²/s⁴
        ("mag_new_min_gyr_sq", "f8"),  # rad²/s²
    ],
    align=True,
)

# The state. Low-pass filter states are (channels, 2); Butterworth coefficients (b0, b1, b2, a1, a2).
DECOUPLED_STATE = np.dtype(
    [
        ("q", "f8", (4,)),  # the attitude (9D, body -> NED) after the last step: attitude()
        ("q_gyr", "f8", (4,)),  # body -> almost-inertial frame I (strapdown only)
        ("q_acc", "f8", (4,)),  # I -> 6D earth frame E (inclination correction)
        ("delta", "f8"),  # rad, heading offset δ, E -> NED, about down
        ("q6", "f8", (4,)),  # q6 = q_acc ⊗ q_gyr after the last step (body -> E)
        ("delta_q", "f8", (2,)),  # cos δ/2, sin δ/2: δ as a quaternion about down (kept with δ)
        ("bias", "f8", (3,)),  # rad/s, gyro bias estimate (body)
        ("bias_P", "f8", (3, 3)),  # rad²/s², its covariance
        ("acc_lp", "f8", (3,)),  # m/s², low-passed specific force in I
        ("acc_z", "f8", (3, 2)),  # its filter states
        ("seeded", "f8"),  # 1 once the low-passes hold their first values
        ("acc_fast", "f8"),  # 1 while the specific-force low-pass runs on sat_tau's coefficients
        ("rest_gyr", "f8", (3,)),  # rad/s, rest detection: low-passed gyro
        ("rest_gyr_z", "f8", (3, 2)),
        ("rest_acc", "f8", (3,)),  # m/s², low-passed specific force (body)
        ("rest_acc_z", "f8", (3, 2)),
        ("rest_t", "f8"),  # s spent within the rest thresholds
        ("rest", "f8"),  # 1 at rest
        ("mb_y", "f8", (2,)),  # rad/s, motion bias: the measurement y = LP(R b̂) − 2 c/dt
        ("mb_y_z", "f8", (2, 2)),
        ("mb_h", "f8", (6,)),  # low-passed first two rows of R(q6)
        ("mb_h_z", "f8", (6, 2)),
        ("mb_seeded", "f8"),  # 1 once the motion-bias low-passes hold their first values
        ("k_init", "f8"),  # heading gain of the start-up average (1, 1/2, 1/3, ... then 0)
        ("ref_norm", "f8"),  # µT, learned field norm (0: none yet)
        ("ref_dip", "f8"),  # rad, learned dip
        ("undist_t", "f8"),  # s within the thresholds
        ("reject_t", "f8"),  # s of rejection spent
        ("cand_norm", "f8"),  # µT, candidate for a new reference
        ("cand_dip", "f8"),  # rad
        ("cand_t", "f8"),  # s
        ("cur_norm", "f8"),  # µT, fast low-passed norm, dip and heading disagreement of the current field
        ("cur_dip", "f8"),  # rad
        ("cur_e", "f8"),  # rad
        ("cur_z", "f8", (3, 2)),  # their filter states (norm, dip, disagreement)
        ("cur_seeded", "f8"),
        ("mag_dist", "f8"),  # 1 while the field is judged disturbed
        ("mag_e", "f8"),  # rad, last heading disagreement
        ("dip", "f8"),  # rad, the field's last dip
        ("dip_sc", "f8", (2,)),  # its sine and cosine (0, 0: none yet)
        ("psi_sig", "f8"),  # rad, heading uncertainty grown while the field was not trusted (for the gate)
        ("dist_samples", "f8"),  # number of samples judged disturbed
        ("g_prev", "f8", (3,)),  # rad/s, the previous gyro sample (clipping: flat runs, slopes into and out of them)
        ("g_prev2", "f8", (3,)),  # rad/s, the one before it
        ("g_peak", "f8"),  # rad/s, largest gyro component seen
        ("run", "f8", (3,)),  # per axis, readings in the current run at the limit
        ("run_a", "f8", (3,)),  # rad/s², the slope with which the axis entered it
        ("run_clip", "f8", (3,)),  # 1 once the run counts as clipped
        ("hid1", "f8", (3, 3)),  # per axis, Σ t e dt over the run's samples so far, body (s²)
        ("hid2", "f8", (3, 3)),  # per axis, Σ t² e dt (s³)
        ("sat_end", "f8", (3,)),  # per axis, 1: its clipped run ended, the hidden turn not yet measured
        ("sat_h", "f8", (3,)),  # rad, the angle of the hidden turn put back for it
        ("sat_axis", "f8", (3, 3)),  # the turn's unit axis, body
        ("sat_check", "f8"),  # 1: some sat_end is set
        ("sat_fits", "f8"),  # number of hidden turns measured by gravity and the field
        ("sat", "f8"),  # 1 while the gyro clips
        ("sat_t", "f8"),  # s since the last clip that hid a turn
        ("sat_samples", "f8"),  # number of clipped samples
        ("last_dt", "f8"),  # s, coefficient cache: the dt the coefficients below were computed for
        ("c_acc", "f8", (5,)),  # Butterworth coefficients for tau_acc
        ("c_acc_fast", "f8", (5,)),  # for sat_tau
        ("c_rest", "f8", (5,)),  # for rest_tau
        ("c_cur", "f8", (5,)),  # for mag_current_tau
        ("k_mag", "f8"),  # first-order gains for tau_mag and mag_ref_tau
        ("k_ref", "f8"),
        ("q_bias", "f8"),  # rad²/s², bias process noise per step
        ("r_rest", "f8"),  # rest measurement variance per step
        ("r_motion", "f8"),  # motion measurement variance per step
    ],
    align=True,
)


SQRT2 = math.sqrt(2.0)
SMALL_SQ = 0.0025  # (rad)²: below this squared angle, sin and cos by their series (exact to rounding)
REST_MAX_SPEED = 1.0  # m/s (calwire): above this forward speed the body is moving, not at rest


# ------------------------------------------------------------------ quaternion helpers


@_jit
def q6(s):
    """6D attitude q_acc ⊗ q_gyr (body -> E) [VQF Alg. 1 step 15]."""
    a, g = s.q_acc, s.q_gyr
    return qmul(a[0], a[1], a[2], a[3], g[0], g[1], g[2], g[3])


@_jit_step
def attitude(S):
    """9D attitude (δ about down) ⊗ q6, with w ≥ 0 [VQF Alg. 1 step 21], kept in s.q."""
    s = S[0]
    w, x, y, z = s.q6[0], s.q6[1], s.q6[2], s.q6[3]
    c, sn = s.delta_q[0], s.delta_q[1]
    # (c, 0, 0, sn) ⊗ q6, written out; a product of unit quaternions, unit to rounding
    if c * w - sn * z < 0.0:
        c, sn = -c, -sn
    w, x, y, z = c * w - sn * z, c * x - sn * y, c * y + sn * x, c * z + sn * w
    q = s.q
    q[0], q[1], q[2], q[3] = w, x, y, z
    return w, x, y, z


@_jit
def half_angle(h2):
    """(sin h / h, cos h) for a small angle h given as h² < SMALL_SQ, by their series to h⁸ (the
    next term below 1e-19), in powers of h² and h⁴ side by side (a short chain of dependent steps)."""
    h4 = h2 * h2
    return (
        (1.0 - h2 * (1.0 / 6.0)) + h4 * ((1.0 / 120.0 - h2 * (1.0 / 5040.0)) + h4 * (1.0 / 362880.0)),
        (1.0 - h2 * 0.5) + h4 * ((1.0 / 24.0 - h2 * (1.0 / 720.0)) + h4 * (1.0 / 40320.0)),
    )


@_jit
def atan_small(u):
    """atan u for |u| < 0.2 by its series to u²⁵ (the next term below 1e-19 of it), in powers of
    u², u⁴, u⁸ side by side."""
    v = u * u
    v2 = v * v
    v4 = v2 * v2
    q0 = (1.0 - v * (1.0 / 3.0)) + v2 * (1.0 / 5.0 - v * (1.0 / 7.0))
    q1 = (1.0 / 9.0 - v * (1.0 / 11.0)) + v2 * (1.0 / 13.0 - v * (1.0 / 15.0))
    q2 = (1.0 / 17.0 - v * (1.0 / 19.0)) + v2 * (1.0 / 21.0 - v * (1.0 / 23.0))
    return u * ((q0 + v4 * q1) + v4 * v4 * (q2 + v4 * (1.0 / 25.0)))


@_jit
def set_q(q, w, x, y, z):
    """q ← (w, x, y, z) / |·|. A product of unit quaternions is unit to rounding: there one Newton
    step of 1/√ (exact to rounding) instead of a square root and a division."""
    n2 = w * w + x * x + y * y + z * z
    f = 1.5 - 0.5 * n2 if abs(n2 - 1.0) < 1e-8 else 1.0 / math.sqrt(n2)
    q[0], q[1], q[2], q[3] = w * f, x * f, y * f, z * f


# ------------------------------------------------------------------ filters


@_jit
def butter2(c, tau, dt):
    """Second-order Butterworth low-pass with cutoff f_c = √2 / (2π τ) [VQF: tau_acc], discretised by
    the bilinear transform with pre-warping for this dt, into c; a pass-through when τ is below ~dt."""
    fc = SQRT2 / (2.0 * math.pi * tau) if tau > 0.0 else 1e300
    if fc * dt >= 0.45:
        c[:] = 0.0
        c[0] = 1.0
        return
    C = math.tan(math.pi * fc * dt)
    D = C * C + SQRT2 * C + 1.0
    b0 = C * C / D
    c[0], c[1], c[2] = b0, 2.0 * b0, b0
    c[3] = 2.0 * (C * C - 1.0) / D
    c[4] = (1.0 - SQRT2 * C + C * C) / D


@_jit
def lp(c, z, x):
    """One step of the low-pass with coefficients c on one channel with states z (direct form II transposed)."""
    y = c[0] * x + z[0]
    z[0] = c[1] * x - c[3] * y + z[1]
    z[1] = c[2] * x - c[4] * y
    return y


@_jit
def lp_seed(c, z, x):
    """Set one channel to the steady state of a constant input x (output x)."""
    z[1] = (c[2] - c[4]) * x
    z[0] = (c[1] - c[3]) * x + z[1]


@_jit
def lp3(c, z, out, seed, x0, x1, x2):
    """A 3-vector through the low-pass (channels z[0:3]; seeded with x first when ``seed``), into out."""
    if seed:
        lp_seed(c, z[0], x0)
        lp_seed(c, z[1], x1)
        lp_seed(c, z[2], x2)
    y0 = lp(c, z[0], x0)
    y1 = lp(c, z[1], x1)
    y2 = lp(c, z[2], x2)
    out[0], out[1], out[2] = y0, y1, y2
    return y0, y1, y2


@_jit
def gain(tau, dt):
    """First-order low-pass gain k = 1 − exp(−dt/τ) (1 for τ ≤ 0)."""
    return 1.0 - math.exp(-dt / tau) if tau > 0.0 else 1.0


@_jit
def coefficients(s, p, dt):
    """Everything that depends on dt only, recomputed when dt changes."""
    s.last_dt = dt
    butter2(s.c_acc, p.tau_acc, dt)
    butter2(s.c_rest, p.rest_tau, dt)
    butter2(s.c_cur, p.mag_current_tau, dt)
    butter2(s.c_acc_fast, p.sat_tau, dt)
    s.k_mag = gain(p.tau_mag, dt)
    s.k_ref = gain(p.mag_ref_tau, dt)
    # Bias random walk: σ grows from 0 to 0.1 °/s in bias_forgetting_time [VQF, biasForgettingTime].
    q = (0.1 * math.pi / 180.0) ** 2 / p.bias_forgetting_time * dt
    s.q_bias = q
    # Measurement variances chosen so the steady-state σ of a scalar Kalman filter, √(q r), equals
    # the converged σ the user asks for (bias_sigma_rest / bias_sigma_motion).
    s.r_rest = p.bias_sigma_rest**4 / q
    s.r_motion = p.bias_sigma_motion**4 / q


# ------------------------------------------------------------------ state set-up (from Python only)


def reset_state(S, P):
    s, p = S[0], P[0]
    S[0] = 0.0  # every field
    s.q[0] = 1.0
    s.q_gyr[0] = 1.0
    s.q6[0] = 1.0
    s.q_acc[0] = 1.0
    s.delta_q[0] = 1.0
    s.bias_P[:] = np.eye(3) * p.bias_sigma_init**2
    s.k_init = 1.0
    s.mag_dist = 1.0 if p.mag_rejection > 0.0 else 0.0  # no reference yet
    if p.mag_prior_norm > 0.0:
        # *ours* (calwire): an expected field (the World Magnetic Model's at a configured place) is the
        # reference from the start, so a field disturbed at power-up is not learnt as the reference
        s.ref_norm = p.mag_prior_norm
        s.ref_dip = p.mag_prior_dip
    s.last_dt = -1.0
    s.sat_t = 1e300  # never clipped


def set_attitude(S, w, x, y, z):
    """Start from attitude q: I = E = NED at this instant, so q_gyr = q, q_acc = 1, δ = 0."""
    s = S[0]
    s.q_gyr[:] = s.q6[:] = (w, x, y, z)
    s.q_acc[:] = (1.0, 0.0, 0.0, 0.0)
    s.delta = 0.0
    s.delta_q[:] = (1.0, 0.0)
    s.seeded = 0.0
    attitude(S)


# ------------------------------------------------------------------ one sample


@_jit_stage
def rest_detect(s, p, dt, g0, g1, g2, a0, a1, a2):
    """Rest: gyro and specific force stay close to their low-passed values, and the low-passed gyro
    below bias_clip, for rest_min_t [VQF rest detection]."""
    seed = s.seeded == 0.0
    lg0, lg1, lg2 = lp3(s.c_rest, s.rest_gyr_z, s.rest_gyr, seed, g0, g1, g2)
    la0, la1, la2 = lp3(s.c_rest, s.rest_acc_z, s.rest_acc, seed, a0, a1, a2)
    dg = (g0 - lg0) ** 2 + (g1 - lg1) ** 2 + (g2 - lg2) ** 2
    da = (a0 - la0) ** 2 + (a1 - la1) ** 2 + (a2 - la2) ** 2
    clip = p.bias_clip
    if dg >= p.rest_th_gyr_sq or da >= p.rest_th_acc_sq or abs(lg0) > clip or abs(lg1) > clip or abs(lg2) > clip:
        s.rest_t = 0.0
        s.rest = 0.0
    else:
        s.rest_t += dt
        if s.rest_t >= p.rest_min_t:
            s.rest = 1.0


@_jit_stage
def accel_update(s, p, dt, a0, a1, a2, recovering):
    """Inclination correction from the specific force low-passed in the almost-inertial frame I
    [VQF Alg. 1 steps 9-14], and the motion bias estimate from that correction. While
    ``recovering`` from a clipped gyro (*ours*) the low-pass is the faster one of sat_tau and the
    bias is not estimated (the large corrections then are the clip's, not the bias's)."""
    fast = recovering
    c = s.c_acc_fast if fast else s.c_acc
    z = s.acc_z
    if s.seeded != 0.0 and s.acc_fast != (1.0 if fast else 0.0):
        # switching coefficients: restart the low-pass at its last output, so the output is continuous
        lp_seed(c, z[0], s.acc_lp[0])
        lp_seed(c, z[1], s.acc_lp[1])
        lp_seed(c, z[2], s.acc_lp[2])
    s.acc_fast = 1.0 if fast else 0.0
    qg, qa = s.q_gyr, s.q_acc
    # [a]_I = q_gyr ⊗ a ⊗ q_gyr*  (step 9)
    ix, iy, iz = qrot(qg[0], qg[1], qg[2], qg[3], a0, a1, a2)
    if s.seeded == 0.0:
        # Seed with the specific force the current attitude expects (up in E, seen in I), so a
        # start from reset(q0) is not overridden by one sample and a start from the sensors agrees.
        n = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
        sx, sy, sz = qrot(qa[0], -qa[1], -qa[2], -qa[3], 0.0, 0.0, -n)
        lp_seed(c, z[0], sx)
        lp_seed(c, z[1], sy)
        lp_seed(c, z[2], sz)
    # low-pass in I (step 10)
    lx, ly, lz = lp3(c, z, s.acc_lp, False, ix, iy, iz)
    # to E and normalise (steps 11-12)
    ex, ey, ez = qrot(qa[0], qa[1], qa[2], qa[3], lx, ly, lz)
    n = math.sqrt(ex * ex + ey * ey + ez * ez)
    if not n > 0.0:
        return
    # The rotation taking e / n onto "up" (0, 0, −1) in NED, about the horizontal axis e × up (steps
    # 13-14, with NED's up): q = [√((1 − e_z/n)/2), −e_y/(2 n q_w), e_x/(2 n q_w), 0]; with
    # d = 2 n q_w = √(2 n (n − e_z)): q = [d / 2n, −e_y / d, e_x / d, 0].
    d = math.sqrt(max(2.0 * n * (n - ez), 0.0))
    if d > 2e-6 * n:
        qw = d / (2.0 * n)
        cx = -ey / d
        cy = ex / d
    else:
        qw, cx, cy = 0.0, 1.0, 0.0
    # Motion bias estimate: this step's correction undoes the tilt drift the bias error caused, as
    # seen through the low-pass: −2 c/dt ≈ LP(R) (b − b̂) (horizontal rows of R = R(q6)). With
    # LP(R b̂) added, y = LP(R b̂) − 2 c/dt measures LP(R) b: a Kalman update with H = LP(R) [VQF
    # motion bias estimation].
    if recovering:
        s.mb_seeded = 0.0  # its low-passes start again from the state after the recovery
    elif p.bias_sigma_motion > 0.0:
        c = s.c_acc
        w, x, y, zq = q6(s)
        # the first two rows of R(q6) (rotation.quat_to_dcm)
        r0, r1, r2 = 1.0 - 2.0 * (y * y + zq * zq), 2.0 * (x * y - w * zq), 2.0 * (x * zq + w * y)
        r3, r4, r5 = 2.0 * (x * y + w * zq), 1.0 - 2.0 * (x * x + zq * zq), 2.0 * (y * zq - w * x)
        b = s.bias
        rb0 = r0 * b[0] + r1 * b[1] + r2 * b[2]
        rb1 = r3 * b[0] + r4 * b[1] + r5 * b[2]
        yz, hz = s.mb_y_z, s.mb_h_z
        if s.mb_seeded == 0.0:
            lp_seed(c, yz[0], rb0)
            lp_seed(c, yz[1], rb1)
            lp_seed(c, hz[0], r0)
            lp_seed(c, hz[1], r1)
            lp_seed(c, hz[2], r2)
            lp_seed(c, hz[3], r3)
            lp_seed(c, hz[4], r4)
            lp_seed(c, hz[5], r5)
            s.mb_seeded = 1.0
        yl0 = lp(c, yz[0], rb0) - 2.0 * cx / dt
        yl1 = lp(c, yz[1], rb1) - 2.0 * cy / dt
        h = s.mb_h
        h0, h1, h2 = lp(c, hz[0], r0), lp(c, hz[1], r1), lp(c, hz[2], r2)
        h3, h4, h5 = lp(c, hz[3], r3), lp(c, hz[4], r4), lp(c, hz[5], r5)
        h[0], h[1], h[2], h[3], h[4], h[5] = h0, h1, h2, h3, h4, h5
        s.mb_y[0] = yl0
        s.mb_y[1] = yl1
        if s.rest == 0.0:  # at rest the direct rest measurement is better
            bias_motion_update(s, yl0, yl1, h0, h1, h2, h3, h4, h5, s.r_motion)
            bias_clip(s, p)
    # q_acc ← q_corr ⊗ q_acc (step 14)
    w, x, y, zq = qmul(qw, cx, cy, 0.0, qa[0], qa[1], qa[2], qa[3])
    set_q(qa, w, x, y, zq)


@_jit_stage
def mag_update(s, p, dt, gyr_sq, m0, m1, m2):
    """Heading: the field's direction in E corrects the scalar offset δ [VQF Alg. 1 steps 16-20]; the
    field's norm and dip against a learned reference decide whether to trust it [VQF magnetic
    disturbance rejection], plus our start-up reference, soft rejection and innovation gate.
    gyr_sq: the squared bias-corrected rate (rad²/s²)."""
    w, x, y, z = s.q6[0], s.q6[1], s.q6[2], s.q6[3]
    mx, my, mz = to_earth(w, x, y, z, m0, m1, m2)  # field in E (step 17)
    if not mx * mx + my * my + mz * mz > 0.0:
        return
    # disagreement between the field's heading and δ (steps 18-19): Rz(δ) must turn the field's
    # horizontal part onto north, e = −atan2 of it turned by δ (= −atan2(m_y, m_x) − δ, wrapped)
    c, sn = s.delta_q[0], s.delta_q[1]
    cd, sd = c * c - sn * sn, 2.0 * c * sn  # cos δ, sin δ
    hx, hy = cd * mx - sd * my, sd * mx + cd * my
    e = -atan_small(hy / hx) if hx > 0.0 and abs(hy) < 0.2 * hx else -math.atan2(hy, hx)  # near north: the series
    s.mag_e = e
    k = s.k_mag
    if p.mag_rejection > 0.0:
        h2 = mx * mx + my * my
        norm = math.sqrt(h2 + mz * mz)
        r = 1.0 / norm
        sd, cd = mz * r, math.sqrt(h2) * r  # sine and cosine of the dip (NED: positive below the horizon)
        u = sd * s.dip_sc[1] - cd * s.dip_sc[0]  # sine of its change since the last sample
        if s.dip_sc[1] > 0.0 and abs(u) < 0.01:  # a small change: asin of it by its series to u⁹
            v = u * u
            dip = s.dip + u * (
                (1.0 + v * (1.0 / 6.0)) + v * v * ((3.0 / 40.0 + v * (5.0 / 112.0)) + v * v * (35.0 / 1152.0))
            )
        else:
            dip = math.asin(max(-1.0, min(1.0, sd)))
        s.dip, s.dip_sc[0], s.dip_sc[1] = dip, sd, cd
        k = mag_disturbance(s, p, dt, gyr_sq, norm, dip, e, w, x, y, z, k)
    # start-up: average the first samples (gains 1, 1/2, 1/3, ...) until that is slower than k_mag
    ki = s.k_init
    if ki != 0.0:
        if k < ki:
            k = ki
        ki = ki / (ki + 1.0)
        if ki * p.tau_mag < dt:
            ki = 0.0
        s.k_init = ki
    s.delta = wrap(s.delta + k * e)
    # δ's quaternion turned by k e too (by the series for a small turn, else afresh from δ)
    h = 0.5 * k * e
    if h * h < SMALL_SQ:
        sh, ch = half_angle(h * h)
        sh *= h
        s.delta_q[0], s.delta_q[1] = ch * c - sh * sn, ch * sn + sh * c
    else:
        s.delta_q[0], s.delta_q[1] = math.cos(0.5 * s.delta), math.sin(0.5 * s.delta)


@_jit_stage
def mag_disturbance(s, p, dt, gyr_sq, norm, dip, e, w, x, y, z, k):
    """[VQF magnetic disturbance rejection]: the field's norm and dip, low-passed, against a learned
    reference (and a candidate for a new one); returns the heading gain k as the verdict leaves it.
    (w, x, y, z): q6, for the gate's heading uncertainty."""
    c, cz = s.c_cur, s.cur_z
    if s.cur_seeded == 0.0:
        lp_seed(c, cz[0], norm)
        lp_seed(c, cz[1], dip)
        lp_seed(c, cz[2], e)
        s.cur_seeded = 1.0
    cn = lp(c, cz[0], norm)
    cd = lp(c, cz[1], dip)
    ce = lp(c, cz[2], e)
    s.cur_norm = cn
    s.cur_dip = cd
    s.cur_e = ce
    kref = s.k_ref
    th_n = p.mag_norm_th
    th_d = p.mag_dip_th
    if s.sat > 0.0 or s.sat_t < p.sat_recovery_time:
        th_d = max(th_d, SAT_DIP_TH)  # *ours*: while the inclination re-acquires after a clip
    gate = p.mag_gate
    if s.ref_norm > 0.0:
        # deviations in units of their thresholds: |u| < 1 is within
        un = (cn - s.ref_norm) / (th_n * s.ref_norm)
        ud = (cd - s.ref_dip) / th_d
        ue = 0.0
        if gate > 0.0 and s.k_init == 0.0:
            # *ours*: the field should also point where the gyro-propagated heading says; the
            # allowance widens with the heading uncertainty built up while it was not trusted
            ue = ce / (gate + 3.0 * s.psi_sig)
        if abs(un) < 1.0 and abs(ud) < 1.0 and abs(ue) < 1.0:
            s.undist_t += dt
            if s.undist_t >= p.mag_min_undisturbed_time:
                s.mag_dist = 0.0
                s.ref_norm += kref * (cn - s.ref_norm)
                s.ref_dip += kref * (cd - s.ref_dip)
            if p.mag_soft > 0.0:
                # *ours*: a field near the thresholds is trusted less, continuously down to 0
                k *= (1.0 - un * un) * (1.0 - ud * ud) * (1.0 - ue * ue)
        else:
            s.undist_t = 0.0
            s.mag_dist = 1.0
    # candidate for a new reference: a field that stays homogeneous while the sensor turns
    if abs(cn - s.cand_norm) < th_n * s.cand_norm and abs(cd - s.cand_dip) < th_d:
        first = s.ref_norm == 0.0
        if gyr_sq >= p.mag_new_min_gyr_sq or (first and p.mag_first_at_rest > 0.0):
            s.cand_t += dt
        s.cand_norm += kref * (cn - s.cand_norm)
        s.cand_dip += kref * (cd - s.cand_dip)
        if s.mag_dist > 0.0 and (s.cand_t >= p.mag_new_time or (first and s.cand_t >= p.mag_new_first_time)):
            s.ref_norm = s.cand_norm
            s.ref_dip = s.cand_dip
            s.mag_dist = 0.0
            s.undist_t = p.mag_min_undisturbed_time
    else:
        s.cand_t = 0.0
        s.cand_norm = cn
        s.cand_dip = cd
    # heading uncertainty for the gate: grows with the vertical gyro-bias uncertainty while the
    # field is not trusted, shrinks with the correction's time constant when it is
    if s.mag_dist > 0.0:
        P = s.bias_P
        ux, uy, uz = down_in_body(w, x, y, z)  # the body's components of "down"
        var = (
            ux * (P[0, 0] * ux + P[0, 1] * uy + P[0, 2] * uz)
            + uy * (P[1, 0] * ux + P[1, 1] * uy + P[1, 2] * uz)
            + uz * (P[2, 0] * ux + P[2, 1] * uy + P[2, 2] * uz)
        )
        s.psi_sig += math.sqrt(max(var, 0.0)) * dt
    elif s.sat == 0.0:
        s.psi_sig *= 1.0 - s.k_mag
    if s.sat > 0.0:
        s.psi_sig += SAT_EXCESS * dt  # the turn the clipped gyro did not see
    # rejection: none for up to mag_max_rejection_time, then slower corrections; time spent
    # undisturbed earns rejection time back at mag_rejection_factor
    if s.mag_dist > 0.0:
        s.dist_samples += 1.0
        if s.reject_t <= p.mag_max_rejection_time:
            s.reject_t += dt
            k = 0.0
        else:
            k /= p.mag_rejection_factor
    else:
        s.reject_t = max(s.reject_t - p.mag_rejection_factor * dt, 0.0)
    return k


@_jit_stage
def step(S, P, dt, g0, g1, g2, acc_ok, a0, a1, a2, mag_ok, m0, m1, m2, v):
    """Advance by dt (s) with one sample; acc_ok / mag_ok say which inputs are usable; v is the
    forward speed (m/s along body x, 0: unknown) for the centripetal correction."""
    if not dt > 0.0:
        return
    s, p = S[0], P[0]
    if abs(dt - s.last_dt) > 1e-6 * dt:  # timestamps jitter in the last digits: keep the coefficients
        coefficients(s, p, dt)
    recovering = False
    if p.sat_recovery_time > 0.0:
        recovering = saturation_update(s, p, dt, g0, g1, g2)
    # bias-corrected strapdown integration q_gyr ← q_gyr ⊗ exp(ω dt / 2) [VQF Alg. 1 step 8]
    b = s.bias
    w0 = g0 - b[0]
    w1 = g1 - b[1]
    w2 = g2 - b[2]
    wn2 = w0 * w0 + w1 * w1 + w2 * w2
    if wn2 > 1e-24:
        h2 = 0.25 * wn2 * dt * dt  # (|ω| dt / 2)²
        if h2 < SMALL_SQ:
            sh, ch = half_angle(h2)
            sh *= 0.5 * dt  # sin(h) / |ω|
        else:
            wn = math.sqrt(wn2)
            sh, ch = math.sin(0.5 * wn * dt) / wn, math.cos(0.5 * wn * dt)
        qg = s.q_gyr
        w, x, y, z = qmul(qg[0], qg[1], qg[2], qg[3], ch, sh * w0, sh * w1, sh * w2)
        set_q(qg, w, x, y, z)
    if s.sat_check > 0.0:  # *ours*: a clipped run just ended
        hidden_from_vectors(s, p, dt, w0, w1, w2, acc_ok, a0, a1, a2, mag_ok, m0, m1, m2)
    # the bias is a random walk: its covariance grows, up to its initial value
    q = s.q_bias
    cap = p.bias_var_init
    bP = s.bias_P
    for i in range(3):
        bP[i, i] = min(bP[i, i] + q, cap)
    if acc_ok and v != 0.0:
        # *ours* (calwire), the seed sketch's Accel_adjust: a body moving at v = (v, 0, 0) while turning
        # at ω feels ω × v on top of gravity; remove it from the specific force before it corrects
        # the inclination: f_y −= v ω_z, f_z += v ω_y (ω bias-corrected).
        a1 -= v * w2
        a2 += v * w1
    if acc_ok:
        if p.bias_sigma_rest > 0.0 and abs(v) >= REST_MAX_SPEED:
            # *ours* (calwire): a body with a forward speed is not at rest, however smoothly it turns
            # (a slow pitch in flight passes the rest thresholds and would be learnt as gyro bias)
            s.rest_t = 0.0
            s.rest = 0.0
        elif p.bias_sigma_rest > 0.0:
            rest_detect(s, p, dt, g0, g1, g2, a0, a1, a2)
            if s.rest > 0.0 and not recovering:
                bias_rest_update(s, s.rest_gyr[0], s.rest_gyr[1], s.rest_gyr[2], s.r_rest)
                bias_clip(s, p)
        accel_update(s, p, dt, a0, a1, a2, recovering)
        s.seeded = 1.0
    w, x, y, z = q6(s)
    s.q6[0], s.q6[1], s.q6[2], s.q6[3] = w, x, y, z
    if mag_ok:
        mag_update(s, p, dt, wn2, m0, m1, m2)


@_jit_entry
def decoupled_step(S, P, W, dt, gyr, acc, mag, i, acc_ok, mag_ok, v, info):
    """KernelFilter's one-sample call: :func:`step` on sample i, then the attitude into s.q (W: unused,
    the step needs no scratch space)."""
    a0 = a1 = a2 = m0 = m1 = m2 = 0.0
    if acc_ok:
        a0, a1, a2 = acc[i, 0], acc[i, 1], acc[i, 2]
    if mag_ok:
        m0, m1, m2 = mag[i, 0], mag[i, 1], mag[i, 2]
    step(S, P, dt, gyr[i, 0], gyr[i, 1], gyr[i, 2], acc_ok, a0, a1, a2, mag_ok, m0, m1, m2, v)
    attitude(S)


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
    for i in range(start, t.shape[0]):
        code, dt, acc_ok, mag_ok = rules(t, gyr, acc, mag, i, has_mag, use_mag, max_dt, info)
        if code == STEP:
            m0 = m1 = m2 = 0.0
            if has_mag and use_mag:
                m0, m1, m2 = mag[i, 0], mag[i, 1], mag[i, 2]
            v = 0.0
            if has_speed and math.isfinite(speed[i]):
                v = speed[i]
            g0, g1, g2, a0, a1, a2 = gyr[i, 0], gyr[i, 1], gyr[i, 2], acc[i, 0], acc[i, 1], acc[i, 2]
            step(S, P, dt, g0, g1, g2, acc_ok, a0, a1, a2, mag_ok, m0, m1, m2, v)
        stop = after(out, i, code, attitude(S), acc_ok, mag_ok, info)
        if stop != DONE:
            return (i if stop == BACKWARDS else i + 1), stop
    return t.shape[0], DONE


def reference_module():
    """This source loaded again as plain Python (no numba): the per-sample reference implementation."""
    return load_plain(__name__, __file__)
