"""*Ours*: the default filter's handling of a clipping gyroscope, a stage of :func:`.decoupled_kernel.step`
on its records (``g_prev*``, ``g_peak``, ``run*``, ``hid*``, ``sat*``): find the clipped samples, put
back the turn each clipped run hid, correct it from gravity and the field, and say how long to
distrust the gyro. The method: docs/default-filter.md, "Equations" item 9; its figures and what was
tried: "A gyro that clips".
"""

from __future__ import annotations

import math

from ..jit import decorator, inlined, kernel_module

_PLAIN = globals().get("_PLAIN", False)  # set by load_plain() before this source runs
_jit = decorator(_PLAIN)[0]
_jit_stage = inlined(_PLAIN)
Q = kernel_module(".quat", _PLAIN, __package__)
qmul, down_in_body, to_earth, wrap = Q.qmul, Q.down_in_body, Q.to_earth, Q.wrap

SAT_MIN_RATE = 1.0  # rad/s: a flat run below this is a slow turn, not a clipped gyro
SAT_PEAK_SHARE = 0.999  # a component this close to the full scale (or to the peak seen) is at the limit
SAT_FLAT_RUN = 3  # equal readings in a row at the top that mean clipped
SAT_MIN_HIDDEN = 0.01  # rad: a hidden turn below this (0.6°) needs no recovery
SAT_DIP_TH = 10.0 * math.pi / 180.0  # rad: the least dip threshold (VQF's) while re-acquiring after a clip
SAT_MAX_HIDDEN = 0.5  # rad: the most one clipped run is taken to have hidden (slopes are noisy)
SAT_EXCESS = 1.0  # rad/s: how much faster than the full scale the body may turn while clipped (heading allowance)
SAT_AGREE = 2.0 * math.pi / 180.0  # rad: gravity's and the field's measure of the hidden turn must agree this well
SAT_GRAVITY_SHARE = 0.05  # ... and the specific force be gravity's size within this share


@_jit
def clip_axis(s, p, k, g, top, dt):
    """One gyro axis's clipping. A clipped axis reads its limit: at the full scale (when known) or
    flat (SAT_FLAT_RUN equal readings at the largest rate seen). Returns (clipped now, T, c): when
    a clipped run ends, its length T (s) and the curvature c of the parabola through it with the
    slopes a, b the axis entered and left it with, ω = lim + c t (T − t), c = (a + b) / 2T (T = 0:
    none ended). While a run lasts, the moments Σ t e dt and Σ t² e dt of its samples (t from its
    start, e the axis's signed unit vector) are kept in the body frame (:func:`turn_moments`)."""
    a = abs(g)
    lim = p.gyro_range * SAT_PEAK_SHARE
    prev = s.g_prev[k]
    prev2 = s.g_prev2[k]
    at = lim > 0.0 and a >= lim
    flat = g == prev and a >= top
    sign = 1.0 if g >= 0.0 else -1.0
    T = 0.0
    c = 0.0
    run = s.run[k]
    m1, m2 = s.hid1[k], s.hid2[k]
    if at or flat:
        if run == 0.0:
            m1[0] = m1[1] = m1[2] = m2[0] = m2[1] = m2[2] = 0.0
            if flat:  # the previous reading was at the limit too: the slope into it is prev − prev2
                run = 2.0
                s.run_a[k] = max(sign * (prev - prev2) / dt, 0.0)
                w1, w2 = 2.0 * dt * dt, 2.5 * dt * dt * dt  # its two samples, at t = dt/2 and 3 dt/2
            else:
                run = 1.0
                s.run_a[k] = max(sign * (g - prev) / dt, 0.0)
                w1, w2 = 0.5 * dt * dt, 0.25 * dt * dt * dt
        else:
            run += 1.0
            t = (run - 0.5) * dt
            w1, w2 = t * dt, t * t * dt
        m1[k] += sign * w1
        m2[k] += sign * w2
    elif run > 0.0:
        if s.run_clip[k] > 0.0:
            sign = 1.0 if prev >= 0.0 else -1.0
            T = run * dt
            c = (s.run_a[k] + max(sign * (prev - g) / dt, 0.0)) / (2.0 * T)
        run = 0.0
    clipped = at or (flat and run >= SAT_FLAT_RUN)
    if run == 0.0:
        s.run_clip[k] = 0.0
    elif clipped:
        s.run_clip[k] = 1.0
    s.run[k] = run
    s.g_prev2[k] = prev
    s.g_prev[k] = g
    return clipped, T, c


@_jit
def turn_body(v, w0, w1, w2, dt):
    """A vector fixed in I, as the body sees it after turning by ω dt: v ← v − ω × v dt."""
    x, y, z = v[0], v[1], v[2]
    v[0] = x - (w1 * z - w2 * y) * dt
    v[1] = y - (w2 * x - w0 * z) * dt
    v[2] = z - (w0 * y - w1 * x) * dt


@_jit
def run_hidden(s, k, T, c):
    """The turn (rotation vector, body, rad) axis k's ended run hid: the parabola's excess over the
    limit, each instant's about the axis as it was then (the body turns meanwhile),
    h = ∫ c t (T − t) e dt = c (T Σ t e dt − Σ t² e dt) (about a fixed axis: the area
    (a + b) T² / 12), at most SAT_MAX_HIDDEN. Its unit axis and angle are kept for
    :func:`hidden_from_vectors`."""
    m1, m2 = s.hid1[k], s.hid2[k]
    vx, vy, vz = T * m1[0] - m2[0], T * m1[1] - m2[1], T * m1[2] - m2[2]
    vn = math.sqrt(vx * vx + vy * vy + vz * vz)
    if not vn > 0.0:
        return 0.0, 0.0, 0.0
    ang = min(c * vn, SAT_MAX_HIDDEN)
    d = s.sat_axis[k]
    d[0], d[1], d[2] = vx / vn, vy / vn, vz / vn
    s.sat_h[k] = ang
    s.sat_end[k] = 1.0
    s.sat_check = 1.0
    return ang * d[0], ang * d[1], ang * d[2]


@_jit_stage
def saturation_update(s, p, dt, g0, g1, g2):
    """Is this gyro sample clipped (any axis); the turn (rotation vector, body, rad) the limit hid
    on the axes whose clipping just ended, put back into q_gyr (q_gyr ⊗ exp(h / 2)). Returns
    whether the gyro is still distrusted (clipped, or within sat_recovery_time of a clip that hid
    a turn)."""
    a = max(abs(g0), abs(g1), abs(g2))
    peak = max(s.g_peak, a)
    s.g_peak = peak
    top = max(SAT_MIN_RATE, SAT_PEAK_SHARE * peak)
    lim = p.gyro_range * SAT_PEAK_SHARE
    run = s.run
    if a < top and (lim <= 0.0 or a < lim) and run[0] == 0.0 and run[1] == 0.0 and run[2] == 0.0:
        # no axis at its limit nor ending a run (the usual case): what clip_axis does then
        gp, gp2 = s.g_prev, s.g_prev2
        gp2[0], gp2[1], gp2[2] = gp[0], gp[1], gp[2]
        gp[0], gp[1], gp[2] = g0, g1, g2
        s.sat = 0.0
        s.sat_t += dt
        return s.sat_t < p.sat_recovery_time
    b = s.bias
    w0, w1, w2 = g0 - b[0], g1 - b[1], g2 - b[2]
    clipped = False
    h0 = h1 = h2 = 0.0
    for k, g in ((0, g0), (1, g1), (2, g2)):
        ck, T, c = clip_axis(s, p, k, g, top, dt)
        clipped = clipped or ck
        if T > 0.0:
            x, y, z = run_hidden(s, k, T, c)
            h0 += x
            h1 += y
            h2 += z
        elif run[k] > 0.0:  # the run's moments turn with the body (this sample's rate as measured)
            turn_body(s.hid1[k], w0, w1, w2, dt)
            turn_body(s.hid2[k], w0, w1, w2, dt)
    if h0 != 0.0 or h1 != 0.0 or h2 != 0.0:
        hn = math.sqrt(h0 * h0 + h1 * h1 + h2 * h2)
        sh = math.sin(0.5 * hn) / hn
        qg = s.q_gyr
        w, x, y, z = qmul(qg[0], qg[1], qg[2], qg[3], math.cos(0.5 * hn), sh * h0, sh * h1, sh * h2)
        n = math.sqrt(w * w + x * x + y * y + z * z)
        qg[0] = w / n
        qg[1] = x / n
        qg[2] = y / n
        qg[3] = z / n
    if clipped:
        s.sat = 1.0
        s.sat_samples += 1.0
    else:
        s.sat = 0.0
    s.sat_t += dt
    if abs(h0) + abs(h1) + abs(h2) >= SAT_MIN_HIDDEN:
        s.sat_t = 0.0  # the clip hid a turn worth re-acquiring the inclination for
    return clipped or s.sat_t < p.sat_recovery_time


@_jit
def axis_fit(dx, dy, dz, ux, uy, uz, vx, vy, vz):
    """(d·(u × v), u⊥·v⊥), ⊥ perpendicular to the unit axis d: sine and cosine (times |u⊥||v⊥|) of
    the turn about d that takes u as near to v as any turn about d can."""
    du = dx * ux + dy * uy + dz * uz
    dv = dx * vx + dy * vy + dz * vz
    return (
        dx * (uy * vz - uz * vy) + dy * (uz * vx - ux * vz) + dz * (ux * vy - uy * vx),
        ux * vx + uy * vy + uz * vz - du * dv,
    )


@_jit_stage
def hidden_from_vectors(s, p, dt, w0, w1, w2, acc_ok, a0, a1, a2, mag_ok, m0, m1, m2):
    """The first unclipped sample after a clipped run (this sample's strapdown done, ω = (w0, w1,
    w2) bias-corrected): the turn θ about the hidden turn's axis d that takes the directions of
    gravity and of the field the attitude predicts (body) onto the measured ones, each θ =
    −atan2(d·(u × v), u⊥·v⊥) (Wahba's problem about one axis), added to the parabola's angle (kept
    ≥ 0) when the two agree within SAT_AGREE and both sensors are undisturbed; otherwise the
    parabola's turn stands (why: docs/default-filter.md, "Equations" item 9)."""
    qa, qg = s.q_acc, s.q_gyr
    wait = s.sat > 0.0  # another axis still clips: measure when it is over
    s.sat_check = 1.0 if wait else 0.0
    for k in range(3):
        if s.sat_end[k] == 0.0:
            continue
        d = s.sat_axis[k]
        turn_body(d, w0, w1, w2, dt)  # the axis after this sample's turn
        n = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        dx, dy, dz = d[0] / n, d[1] / n, d[2] / n
        d[0], d[1], d[2] = dx, dy, dz
        if wait:
            continue
        s.sat_end[k] = 0.0
        if not acc_ok or not mag_ok or s.ref_norm == 0.0:
            continue
        na = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
        nm = math.sqrt(m0 * m0 + m1 * m1 + m2 * m2)
        lp = s.acc_lp  # gravity's size, as the specific force low-passed in I has it
        g = math.sqrt(lp[0] * lp[0] + lp[1] * lp[1] + lp[2] * lp[2])
        if not abs(na - g) < SAT_GRAVITY_SHARE * g or not abs(nm - s.ref_norm) < p.mag_norm_th * s.ref_norm:
            continue
        w, x, y, z = qmul(qa[0], qa[1], qa[2], qa[3], qg[0], qg[1], qg[2], qg[3])  # q6, body -> E
        ux, uy, uz = down_in_body(w, x, y, z)  # the specific force at rest points up: −down
        sa, ca = axis_fit(dx, dy, dz, -ux, -uy, -uz, a0 / na, a1 / na, a2 / na)
        # the reference field in E: dip below the horizon, its horizontal part at −δ from north
        cd, sd = math.cos(s.ref_dip), math.sin(s.ref_dip)
        ux, uy, uz = to_earth(w, -x, -y, -z, cd * math.cos(s.delta), -cd * math.sin(s.delta), sd)
        sm, cm = axis_fit(dx, dy, dz, ux, uy, uz, m0 / nm, m1 / nm, m2 / nm)
        if not abs(wrap(math.atan2(sa, ca) - math.atan2(sm, cm))) < SAT_AGREE:
            continue
        h = s.sat_h[k]
        th = max(h - math.atan2(sa + sm, ca + cm), 0.0)
        c, sn = math.cos(0.5 * (th - h)), math.sin(0.5 * (th - h))
        w, x, y, z = qmul(qg[0], qg[1], qg[2], qg[3], c, sn * dx, sn * dy, sn * dz)
        n = math.sqrt(w * w + x * x + y * y + z * z)
        qg[0], qg[1], qg[2], qg[3] = w / n, x / n, y / n, z / n
        s.sat_fits += 1.0
