"""The input rules every filter shares (docs/DESIGN.md, "Where bad numbers stop"), written once:
:class:`~.base.Filter.update` applies them to one sample through this module's plain Python, the
compiled batch loops to every sample through its compiled form.

- a gyro or time that is not finite (or a gyro whose squared norm overflows) skips the sample;
- time going backwards stops a batch loop (the caller re-initialises from that sample);
- a dt of 0, negative or over ``max_dt`` is not integrated (a gap);
- an accelerometer or magnetometer vector that is not finite or is zero is ignored for the sample;
- a step that leaves the attitude non-finite or far from unit length is a broken state.

The last sample's flags travel in a small ``info`` array (slots :data:`I_SKIPPED` ...
:data:`I_REASON`), its reason as a code (``R_*``) the filter turns back into text; a batch loop
stops with a code (:data:`DONE`, :data:`BACKWARDS`, :data:`BROKEN`).
"""

from __future__ import annotations

import math

from ..jit import decorator

_PLAIN = globals().get("_PLAIN", False)  # set by load_plain() before this source runs
_jit, _, COMPILED = decorator(_PLAIN)

# what rules() says about one sample
SKIP = 0
STEP = 1
BACK = 2

# a batch loop's stop codes
DONE = 0
BACKWARDS = 1  # time went backwards at the returned index: the caller re-initialises
BROKEN = 2  # the state became broken after the returned index - 1

# info array: the last sample's flags, then the reason code
I_SKIPPED = 0
I_GAP = 1
I_ACC_BAD = 2
I_MAG_BAD = 3
I_DT = 4
I_T_PREV = 5
I_REASON = 6
N_INFO = 7

# reason codes: the shared rules', then each filter's own (the texts are the filters')
R_NONE = 0
R_SKIPPED = 1
R_GAP = 2
R_ACC_UNUSABLE = 3
R_DCM_WEIGHT0 = 4
R_EKF_ACC_AGAIN = 5
R_EKF_ACC_GATE = 6
R_EKF_MAG_RESET = 7
R_EKF_MAG_GATE = 8
R_EKF_MAG_DIST = 9


@_jit
def finite_rate(g0, g1, g2):
    """A gyro reading the arithmetic can take: finite, and so is its squared norm."""
    return math.isfinite(g0 * g0 + g1 * g1 + g2 * g2)


@_jit
def usable(x, y, z):
    """A vector a filter can use: finite, and not zero."""
    n = x * x + y * y + z * z
    return math.isfinite(n) and n > 1e-18


@_jit
def rules(t, gyr, acc, mag, i, has_mag, use_mag, max_dt, info):
    """Filter.update's input rules for sample i: (code, dt, acc_ok, mag_ok), code SKIP (gyro or time
    not finite), BACK (time went backwards: not consumed) or STEP; the sample's flags and the
    previous time (NaN: none yet) are kept in info."""
    ti = t[i]
    t_prev = info[I_T_PREV]
    g0, g1, g2 = gyr[i, 0], gyr[i, 1], gyr[i, 2]
    if not (finite_rate(g0, g1, g2) and math.isfinite(ti)):
        info[I_SKIPPED] = 1.0
        info[I_GAP] = 0.0
        info[I_ACC_BAD] = 0.0
        info[I_MAG_BAD] = 0.0
        info[I_REASON] = R_SKIPPED
        return SKIP, 0.0, False, False
    if not math.isnan(t_prev) and ti < t_prev:
        return BACK, 0.0, False, False
    info[I_SKIPPED] = 0.0
    info[I_GAP] = 0.0
    info[I_ACC_BAD] = 0.0
    info[I_MAG_BAD] = 0.0
    info[I_REASON] = R_NONE
    info[I_T_PREV] = ti
    acc_ok = usable(acc[i, 0], acc[i, 1], acc[i, 2])
    mag_ok = has_mag and use_mag and usable(mag[i, 0], mag[i, 1], mag[i, 2])
    dt = 0.0  # started from reset(q0): nothing to integrate yet
    if not math.isnan(t_prev):
        dt = ti - t_prev
        if dt <= 0.0 or dt > max_dt:
            info[I_GAP] = 1.0
            info[I_DT] = dt
            info[I_REASON] = R_GAP
            dt = 0.0
    return STEP, dt, acc_ok, mag_ok


@_jit
def after(out, i, code, q, acc_ok, mag_ok, info):
    """After the step: the flags Filter.update adds, the attitude q as row i of out; returns the
    loop's stop code (DONE: go on)."""
    if code == BACK:
        return BACKWARDS
    if code == STEP:
        if not acc_ok:
            info[I_ACC_BAD] = 1.0
            if info[I_REASON] == R_NONE:
                info[I_REASON] = R_ACC_UNUSABLE
        if not mag_ok:
            info[I_MAG_BAD] = 1.0
    out[i, 0] = q[0]
    out[i, 1] = q[1]
    out[i, 2] = q[2]
    out[i, 3] = q[3]
    return BROKEN if code == STEP and broken(q[0], q[1], q[2], q[3]) else DONE


@_jit
def broken(w, x, y, z):
    """An attitude that is none: not finite, or far from unit length (a collapsed DCM gives the zero
    quaternion; a filter keeps its norm within 1e-6)."""
    n = w * w + x * x + y * y + z * z
    return not math.isfinite(n) or abs(n - 1.0) >= 0.5
