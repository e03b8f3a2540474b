"""*Ours*: the default filter's handling of a clipping gyroscope, a stage of :func:`.decoupled_kernel.step`.

A gyro axis at its limit reads the limit, not the rate: the turn beyond it is lost to the strapdown
integration. This stage finds the clipped samples (at the known full scale, or a flat run at the
largest rate seen), estimates the turn each clipped run hid and puts it back once the run is over,
and tells the step how long to distrust the gyro (the inclination then re-acquires with ``sat_tau``
and the bias is not estimated). State and parameters are the default filter's records
(:data:`.decoupled_kernel.DECOUPLED_STATE`: ``g_prev``, ``g_prev2``, ``g_peak``, ``run*``, ``sat*``).

Compiled or plain like the kernel module that asks for it (:func:`.jit.kernel_module`).
"""

from __future__ import annotations

import math

from ..jit import decorator, inlined, kernel_module

_PLAIN = globals().get("_PLAIN", False)  # set by load_plain() before this source runs
_jit, _, COMPILED = decorator(_PLAIN)
_jit_stage = inlined(_PLAIN)
Q = kernel_module(".quat", _PLAIN, __package__)
qmul = Q.qmul

SAT_MIN_RATE = 1.0  # rad/s: a flat run below this is a slow turn, not a clipped gyro
SAT_PEAK_SHARE = 0.999  # a component this close to the full scale (or to the peak seen) is at the limit
SAT_FLAT_RUN = 3  # equal readings in a row at the top that mean clipped
SAT_MIN_HIDDEN = 0.01  # rad: a hidden turn below this (0.6°) needs no recovery
SAT_DIP_TH = 10.0 * math.pi / 180.0  # rad: the least dip threshold (VQF's) while re-acquiring after a clip
SAT_MAX_HIDDEN = 0.5  # rad: the most one clipped run is taken to have hidden (slopes are noisy)
SAT_EXCESS = 1.0  # rad/s: how much faster than the full scale the body may turn while clipped (heading allowance)


@_jit
def clip_axis(s, p, k, g, top, dt):
    """One gyro axis's clipping. A clipped axis reads its limit: at the full scale (when known) or
    flat (SAT_FLAT_RUN equal readings at the largest rate seen). Returns (clipped now, the turn the
    limit hid, in rad, once the run ends: 0 otherwise). The hidden turn is the area above the limit
    of a parabola through the run with the slopes the axis entered and left it with:
    ω = lim + c t (T − t), c = (a + b) / 2T, area (a + b) T² / 12."""
    a = abs(g)
    lim = p.gyro_range * SAT_PEAK_SHARE
    prev = s.g_prev[k]
    prev2 = s.g_prev2[k]
    at = lim > 0.0 and a >= lim
    flat = g == prev and a >= top
    sign = 1.0 if g >= 0.0 else -1.0
    hidden = 0.0
    run = s.run[k]
    if at or flat:
        if run == 0.0:
            if flat:  # the previous reading was at the limit too: the slope into it is prev − prev2
                run = 2.0
                s.run_a[k] = max(sign * (prev - prev2) / dt, 0.0)
            else:
                run = 1.0
                s.run_a[k] = max(sign * (g - prev) / dt, 0.0)
        else:
            run += 1.0
    elif run > 0.0:
        if s.run_clip[k] > 0.0:
            sign = 1.0 if prev >= 0.0 else -1.0
            out = max(sign * (prev - g) / dt, 0.0)
            T = run * dt
            hidden = sign * min((s.run_a[k] + out) * T * T / 12.0, SAT_MAX_HIDDEN)
        run = 0.0
    clipped = at or (flat and run >= SAT_FLAT_RUN)
    if run == 0.0:
        s.run_clip[k] = 0.0
    elif clipped:
        s.run_clip[k] = 1.0
    s.run[k] = run
    s.g_prev2[k] = prev
    s.g_prev[k] = g
    return clipped, hidden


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
    c0, h0 = clip_axis(s, p, 0, g0, top, dt)
    c1, h1 = clip_axis(s, p, 1, g1, top, dt)
    c2, h2 = clip_axis(s, p, 2, g2, top, dt)
    clipped = c0 or c1 or c2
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
