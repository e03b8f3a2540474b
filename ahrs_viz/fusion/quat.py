"""Scalar quaternion and rotation helpers of the compiled kernels: the per-sample forms of
:mod:`ahrs_viz.rotation` (tests/test_fusion_compiled.py holds them to it), written once for every
filter kernel. A quaternion is four scalars ``w, x, y, z`` (Hamilton, body -> NED), a matrix nine
row-major entries of an array.

Compiled or plain like the kernel module that asks for it (:func:`ahrs_viz.jit.kernel_module`).
"""

from __future__ import annotations

import math

from ..jit import decorator, entry

_PLAIN = globals().get("_PLAIN", False)  # set by load_plain() before this source runs
_jit, _, COMPILED = decorator(_PLAIN)
_jit_entry = entry(_PLAIN)  # called from Python too


@_jit
def qmul(aw, ax, ay, az, bw, bx, by, bz):
    """Hamilton product a ⊗ b (rotation.q_mul)."""
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


@_jit
def qnorm(w, x, y, z):
    """q / |q| (rotation.q_normalized)."""
    n = math.sqrt(w * w + x * x + y * y + z * z)
    return w / n, x / n, y / n, z / n


@_jit
def qexp(rx, ry, rz):
    """exp of a rotation vector (rotation.q_exp)."""
    angle = math.sqrt(rx * rx + ry * ry + rz * rz)
    if angle < 1e-8:
        k = 0.5 - angle * angle / 48.0
        w = 1.0 - angle * angle / 8.0
    else:
        k = math.sin(0.5 * angle) / angle
        w = math.cos(0.5 * angle)
    return w, k * rx, k * ry, k * rz


@_jit
def qintegrate(w, x, y, z, wx, wy, wz, dt):
    """q ⊗ exp(ω dt / 2), normalised (rotation.q_integrate)."""
    ew, ex, ey, ez = qexp(wx * dt, wy * dt, wz * dt)
    a, b, c, d = qmul(w, x, y, z, ew, ex, ey, ez)
    return qnorm(a, b, c, d)


@_jit
def to_earth(w, x, y, z, vx, vy, vz):
    """R v (rotation.q_to_earth)."""
    return (
        (1 - 2 * (y * y + z * z)) * vx + 2 * (x * y - w * z) * vy + 2 * (x * z + w * y) * vz,
        2 * (x * y + w * z) * vx + (1 - 2 * (x * x + z * z)) * vy + 2 * (y * z - w * x) * vz,
        2 * (x * z - w * y) * vx + 2 * (y * z + w * x) * vy + (1 - 2 * (x * x + y * y)) * vz,
    )


@_jit
def down_in_body(w, x, y, z):
    """Rᵀ (0, 0, 1): the DCM's third row (rotation.q_down_in_body)."""
    return 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)


@_jit
def from_euler(roll, pitch, yaw):
    """rotation.q_from_euler."""
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


@_jit
def tilt_compensated_heading(mx, my, mz, roll, pitch):
    """rotation.heading_from_mag (seed 6.3, the sketch's Compass_Heading)."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    xh = mx * cp + my * sr * sp + mz * cr * sp
    yh = my * cr - mz * sr
    return math.atan2(-yh, xh)


@_jit_entry
def dcm_to_quat(S, i):
    """Shepperd's method on the row-major DCM at S[i:i+9], w ≥ 0 (rotation.dcm_to_quat)."""
    r00, r01, r02 = S[i], S[i + 1], S[i + 2]
    r10, r11, r12 = S[i + 3], S[i + 4], S[i + 5]
    r20, r21, r22 = S[i + 6], S[i + 7], S[i + 8]
    tr = r00 + r11 + r22
    k = 0  # argmax of (tr, r00, r11, r22), the first on ties
    best = tr
    if r00 > best:
        k, best = 1, r00
    if r11 > best:
        k, best = 2, r11
    if r22 > best:
        k = 3
    if k == 0:
        s = 2.0 * math.sqrt(1.0 + tr)
        w, x, y, z = 0.25 * s, (r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s
    elif k == 1:
        s = 2.0 * math.sqrt(1.0 + r00 - r11 - r22)
        w, x, y, z = (r21 - r12) / s, 0.25 * s, (r01 + r10) / s, (r02 + r20) / s
    elif k == 2:
        s = 2.0 * math.sqrt(1.0 - r00 + r11 - r22)
        w, x, y, z = (r02 - r20) / s, (r01 + r10) / s, 0.25 * s, (r12 + r21) / s
    else:
        s = 2.0 * math.sqrt(1.0 - r00 - r11 + r22)
        w, x, y, z = (r10 - r01) / s, (r02 + r20) / s, (r12 + r21) / s, 0.25 * s
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if w < 0.0:
        n = -n
    return w / n, x / n, y / n, z / n


@_jit
def qrot(w, x, y, z, vx, vy, vz):
    """q ⊗ v ⊗ q* for a unit q (rotation.quat_rotate)."""
    # v + 2w (u × v) + 2 u × (u × v), u = (x, y, z)
    cx = y * vz - z * vy
    cy = z * vx - x * vz
    cz = x * vy - y * vx
    return (
        vx + 2.0 * (w * cx + y * cz - z * cy),
        vy + 2.0 * (w * cy + z * cx - x * cz),
        vz + 2.0 * (w * cz + x * cy - y * cx),
    )


@_jit
def wrap(a):
    """Wrap radians into [−π, π) (rotation.wrap_angle)."""
    b = a + math.pi
    if 0.0 <= b < 2.0 * math.pi:  # the usual case: Python's % gives b itself, so skip its fmod
        return b - math.pi
    return b % (2.0 * math.pi) - math.pi
