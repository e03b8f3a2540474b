"""Rotation math: quaternions, direction cosine matrices (DCM), Euler angles, frames.

The only module that knows the conventions; everything else calls it.

- Earth frame NED (x north, y east, z down); body frame FRD (x forward, y right, z down).
- Quaternions are Hamilton, scalar first ``[w, x, y, z]``, unit length, and rotate body vectors
  into the earth frame: ``v_earth = q ⊗ v_body ⊗ q*``.
- The DCM ``R`` is the same rotation as a matrix: ``v_earth = R @ v_body``. Its rows are the earth
  axes (north, east, down) expressed in body coordinates.
- Euler angles are aerospace ZYX: yaw ψ about z, then pitch θ about the new y, then roll φ about the
  new x, so ``R = Rz(ψ) Ry(θ) Rx(φ)`` (seed eq. 2.4). Radians inside, degrees at the user's edges.

Every function takes arrays with the quaternion/vector/matrix in the last axes and broadcasts over
the leading ones.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

# Results are float64 arrays; the per-sample kernels take one (3,)/(4,) array or a short sequence.
FloatArray = NDArray[np.float64]
Vec = NDArray[np.float64] | Sequence[float]

# Below this cos θ the roll and yaw of ZYX Euler angles can no longer be told apart (gimbal lock).
GIMBAL_LOCK_COS = 1e-10
# Pitch (degrees) beyond which the dashboard warns that Euler angles are losing a degree of freedom.
GIMBAL_WARNING_DEG = 80.0

IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


# --------------------------------------------------------------------------- quaternions


def quat_multiply(p: ArrayLike, q: ArrayLike) -> FloatArray:
    """Hamilton product ``p ⊗ q`` (apply q first, then p)."""
    p = np.asarray(p, dtype=float)
    q = np.asarray(q, dtype=float)
    pw, px, py, pz = np.moveaxis(p, -1, 0)
    qw, qx, qy, qz = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ],
        axis=-1,
    )


def quat_conjugate(q: ArrayLike) -> FloatArray:
    """Conjugate ``q*``: the inverse rotation of a unit quaternion."""
    q = np.array(q, dtype=float)
    q[..., 1:] *= -1.0
    return q


def quat_normalize(q: ArrayLike) -> FloatArray:
    """Unit quaternion with a non-negative scalar part (q and -q are the same rotation)."""
    q = np.asarray(q, dtype=float)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    q = q / n
    return np.where(q[..., :1] < 0.0, -q, q)


def quat_rotate(q: ArrayLike, v: ArrayLike) -> FloatArray:
    """Rotate vector(s) ``v`` by ``q``: body -> earth for our attitude quaternions."""
    return np.einsum("...ij,...j->...i", quat_to_dcm(q), np.asarray(v, dtype=float))


def quat_from_axis_angle(axis: ArrayLike, angle: ArrayLike) -> FloatArray:
    """Rotation of ``angle`` radians about ``axis`` (need not be unit length)."""
    axis = np.asarray(axis, dtype=float)
    angle = np.asarray(angle, dtype=float)
    axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    half = 0.5 * angle[..., None]
    return np.concatenate([np.cos(half), np.sin(half) * axis], axis=-1)


def quat_from_rotation_vector(rv: ArrayLike) -> FloatArray:
    """Exponential map: the rotation by |rv| radians about rv (safe at zero)."""
    rv = np.asarray(rv, dtype=float)
    angle = np.linalg.norm(rv, axis=-1, keepdims=True)
    half = 0.5 * angle
    # sin(x/2)/x -> 1/2 as x -> 0; the Taylor form keeps full precision for tiny angles.
    small = angle < 1e-8
    safe = np.where(small, 1.0, angle)
    k = np.where(small, 0.5 - angle**2 / 48.0, np.sin(half) / safe)
    return np.concatenate([np.cos(half), k * rv], axis=-1)


def quat_to_rotation_vector(q: ArrayLike) -> FloatArray:
    """Logarithm map: rotation vector (axis · angle, angle in [0, π]) of ``q``."""
    q = quat_normalize(q)
    w = np.clip(q[..., :1], -1.0, 1.0)
    s = np.linalg.norm(q[..., 1:], axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(s, w)
    small = s < 1e-12
    k = np.where(small, 2.0, angle / np.where(small, 1.0, s))
    return k * q[..., 1:]


def quat_integrate(q: ArrayLike, omega: ArrayLike, dt: ArrayLike) -> FloatArray:
    """One strapdown step: ``q ⊗ exp(ω dt / 2)`` for body rate ω (rad/s), exact for constant ω.

    This is the closed-form solution of the quaternion kinematics ``q̇ = ½ q ⊗ [0, ω]`` (seed eq. 3.26)
    over a step with constant rate, followed by the normalisation that keeps ε = 1 − |q|² at zero
    (seed eq. 3.27).
    """
    dq = quat_from_rotation_vector(np.asarray(omega, dtype=float) * np.asarray(dt, dtype=float)[..., None])
    out = quat_multiply(q, dq)
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


def quat_angle(q: ArrayLike) -> FloatArray:
    """Rotation angle of ``q`` in radians, in [0, π]."""
    q = np.asarray(q, dtype=float)
    w = np.abs(q[..., 0]) / np.linalg.norm(q, axis=-1)
    return 2.0 * np.arccos(np.clip(w, 0.0, 1.0))


def quat_slerp(q0: ArrayLike, q1: ArrayLike, t: ArrayLike) -> FloatArray:
    """Spherical linear interpolation from q0 (t=0) to q1 (t=1) along the shorter arc."""
    q0 = quat_normalize(q0)
    q1 = quat_normalize(q1)
    t = np.asarray(t, dtype=float)[..., None]
    dot = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(dot < 0.0, -q1, q1)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    sin_theta = np.sin(theta)
    near = sin_theta < 1e-9
    s = np.where(near, 1.0, sin_theta)
    a = np.where(near, 1.0 - t, np.sin((1.0 - t) * theta) / s)
    b = np.where(near, t, np.sin(t * theta) / s)
    out = a * q0 + b * q1
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


# --------------------------------------------------------------------------- DCM


def quat_to_dcm(q: ArrayLike) -> FloatArray:
    """Direction cosine matrix (body -> earth) of unit quaternion(s)."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1),
        ],
        axis=-2,
    )


def dcm_to_quat(R: ArrayLike) -> FloatArray:
    """Unit quaternion (w ≥ 0) of rotation matrix/matrices R.

    Shepperd's method: of the four candidate formulas, use the one whose divisor (4·w, 4·x, 4·y or
    4·z) is largest, so no branch divides by a number near zero.
    """
    R = np.asarray(R, dtype=float)
    shape = R.shape[:-2]
    R = R.reshape(-1, 3, 3)
    tr = R[:, 0, 0] + R[:, 1, 1] + R[:, 2, 2]
    diag = np.stack([tr, R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]], axis=-1)
    choice = np.argmax(diag, axis=-1)
    q = np.empty((R.shape[0], 4))
    for k in range(4):
        m = choice == k
        if not np.any(m):
            continue
        r = R[m]
        if k == 0:
            s = 2.0 * np.sqrt(1.0 + diag[m, 0])
            q[m] = np.stack(
                [0.25 * s, (r[:, 2, 1] - r[:, 1, 2]) / s, (r[:, 0, 2] - r[:, 2, 0]) / s, (r[:, 1, 0] - r[:, 0, 1]) / s],
                axis=-1,
            )
        elif k == 1:
            s = 2.0 * np.sqrt(1.0 + r[:, 0, 0] - r[:, 1, 1] - r[:, 2, 2])
            q[m] = np.stack(
                [(r[:, 2, 1] - r[:, 1, 2]) / s, 0.25 * s, (r[:, 0, 1] + r[:, 1, 0]) / s, (r[:, 0, 2] + r[:, 2, 0]) / s],
                axis=-1,
            )
        elif k == 2:
            s = 2.0 * np.sqrt(1.0 - r[:, 0, 0] + r[:, 1, 1] - r[:, 2, 2])
            q[m] = np.stack(
                [(r[:, 0, 2] - r[:, 2, 0]) / s, (r[:, 0, 1] + r[:, 1, 0]) / s, 0.25 * s, (r[:, 1, 2] + r[:, 2, 1]) / s],
                axis=-1,
            )
        else:
            s = 2.0 * np.sqrt(1.0 - r[:, 0, 0] - r[:, 1, 1] + r[:, 2, 2])
            q[m] = np.stack(
                [(r[:, 1, 0] - r[:, 0, 1]) / s, (r[:, 0, 2] + r[:, 2, 0]) / s, (r[:, 1, 2] + r[:, 2, 1]) / s, 0.25 * s],
                axis=-1,
            )
    return quat_normalize(q).reshape(shape + (4,))


def dcm_orthonormalize(R: ArrayLike) -> FloatArray:
    """Nearest rotation matrix to R (polar decomposition via SVD)."""
    u, _, vt = np.linalg.svd(np.asarray(R, dtype=float))
    d = np.sign(np.linalg.det(u @ vt))
    u = u.copy()
    u[..., :, -1] *= d[..., None]
    return u @ vt


# --------------------------------------------------------------------------- Euler angles


def euler_to_dcm(roll: ArrayLike, pitch: ArrayLike, yaw: ArrayLike) -> FloatArray:
    """DCM ``Rz(ψ) Ry(θ) Rx(φ)`` of ZYX Euler angles in radians (seed eq. 2.4)."""
    roll, pitch, yaw = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (roll, pitch, yaw)))
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    return np.stack(
        [
            np.stack([cp * cy, sr * sp * cy - cr * sy, cr * sp * cy + sr * sy], axis=-1),
            np.stack([cp * sy, sr * sp * sy + cr * cy, cr * sp * sy - sr * cy], axis=-1),
            np.stack([-sp, sr * cp, cr * cp], axis=-1),
        ],
        axis=-2,
    )


def euler_to_quat(roll: ArrayLike, pitch: ArrayLike, yaw: ArrayLike) -> FloatArray:
    """Quaternion of ZYX Euler angles in radians."""
    roll, pitch, yaw = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (roll, pitch, yaw)))
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    q = np.stack(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ],
        axis=-1,
    )
    return quat_normalize(q)


def dcm_to_euler(R: ArrayLike) -> FloatArray:
    """ZYX Euler angles (roll, pitch, yaw) in radians of DCM(s); returns an (..., 3) array.

    roll = atan2(R32, R33), pitch = −asin(R31), yaw = atan2(R21, R11), as the MinIMU-9 sketch's
    Euler_angles(). At pitch = ±90° (gimbal lock) roll and yaw are not separable: roll is set to 0
    and the whole rotation about the vertical goes into yaw, so the result still reproduces R.
    """
    R = np.asarray(R, dtype=float)
    # cos θ from the two entries roll is read from: atan2 keeps pitch accurate right up to ±90°, and
    # roll stays well defined until cos θ is at the level of rounding error.
    cos_pitch = np.hypot(R[..., 2, 1], R[..., 2, 2])
    pitch = np.arctan2(-R[..., 2, 0], cos_pitch)
    locked = cos_pitch < GIMBAL_LOCK_COS
    roll = np.where(locked, 0.0, np.arctan2(R[..., 2, 1], R[..., 2, 2]))
    # With roll = 0 and θ = ±90°: R12 = −sin ψ and R22 = cos ψ.
    yaw = np.where(locked, np.arctan2(-R[..., 0, 1], R[..., 1, 1]), np.arctan2(R[..., 1, 0], R[..., 0, 0]))
    return np.stack([roll, pitch, yaw], axis=-1)


def quat_to_euler(q: ArrayLike) -> FloatArray:
    """ZYX Euler angles (roll, pitch, yaw) in radians of quaternion(s) (seed eq. 3.28)."""
    return dcm_to_euler(quat_to_dcm(q))


def gimbal_lock_near(pitch: ArrayLike, limit_deg: float = GIMBAL_WARNING_DEG) -> NDArray[np.bool_]:
    """True where |pitch| (radians) is within ``90° − limit`` of the singularity."""
    return np.abs(np.asarray(pitch)) > np.deg2rad(limit_deg)


def body_rates_to_euler_rates(euler: ArrayLike, omega: ArrayLike) -> FloatArray:
    """Euler angle rates (φ̇, θ̇, ψ̇) from body rates (p, q, r) (seed eq. 2.22).

    Singular at θ = ±90°: there the result is inf/NaN, which is the point of the gimbal-lock demo.
    """
    roll, pitch = np.asarray(euler, dtype=float)[..., 0], np.asarray(euler, dtype=float)[..., 1]
    p, q, r = np.moveaxis(np.asarray(omega, dtype=float), -1, 0)
    sr, cr = np.sin(roll), np.cos(roll)
    tp, cp = np.tan(pitch), np.cos(pitch)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.stack([p + (q * sr + r * cr) * tp, q * cr - r * sr, (q * sr + r * cr) / cp], axis=-1)


def euler_rates_to_body_rates(euler: ArrayLike, euler_rates: ArrayLike) -> FloatArray:
    """Body rates (p, q, r) from Euler angle rates (seed eq. 2.19-2.21)."""
    roll, pitch = np.asarray(euler, dtype=float)[..., 0], np.asarray(euler, dtype=float)[..., 1]
    droll, dpitch, dyaw = np.moveaxis(np.asarray(euler_rates, dtype=float), -1, 0)
    sr, cr = np.sin(roll), np.cos(roll)
    sp, cp = np.sin(pitch), np.cos(pitch)
    return np.stack([droll - dyaw * sp, dpitch * cr + dyaw * sr * cp, -dpitch * sr + dyaw * cr * cp], axis=-1)


# --------------------------------------------------------------------------- frames

_S = np.sqrt(0.5)
# Earth frames: the quaternion rotating vectors given in the named frame into NED.
# ENU -> NED swaps x/y and flips z: a 180° turn about (1, 1, 0)/√2.
ENU_TO_NED = np.array([0.0, _S, _S, 0.0])
# NWU -> NED flips y and z: a 180° turn about x.
NWU_TO_NED = np.array([0.0, 1.0, 0.0, 0.0])
EARTH_FRAMES = {"NED": IDENTITY, "ENU": ENU_TO_NED, "NWU": NWU_TO_NED}


def earth_frame_to_ned(q: ArrayLike, frame: str) -> FloatArray:
    """Re-express an attitude whose earth frame is ``frame`` (NED, ENU or NWU) in NED."""
    return quat_multiply(EARTH_FRAMES[frame.upper()], q)


def ned_to_earth_frame(q: ArrayLike, frame: str) -> FloatArray:
    """Re-express an NED attitude in the earth frame ``frame`` (NED, ENU or NWU)."""
    return quat_multiply(quat_conjugate(EARTH_FRAMES[frame.upper()]), q)


_AXES = {"x": 0, "y": 1, "z": 2}


def axis_remap_matrix(spec: str) -> FloatArray:
    """Matrix ``M`` with ``v_FRD = M @ v_sensor`` for a board mounted in another orientation.

    ``spec`` names, for the body's forward, right and down axes in turn, the sensor axis that points
    that way, with a sign: ``"+x+y+z"`` is the identity, ``"+x-y-z"`` a sensor with y left and z up
    (FLU), ``"+y+x-z"`` an ENU-like sensor. The result must be a proper rotation.
    """
    s = spec.replace(" ", "").lower()
    if len(s) != 6:
        raise ValueError(f"axis remap {spec!r}: expected three signed axes such as '+x-y-z'")
    M = np.zeros((3, 3))
    used = set()
    for row in range(3):
        sign, axis = s[2 * row], s[2 * row + 1]
        if sign not in "+-" or axis not in _AXES or axis in used:
            raise ValueError(f"axis remap {spec!r}: expected three signed axes such as '+x-y-z'")
        used.add(axis)
        M[row, _AXES[axis]] = 1.0 if sign == "+" else -1.0
    if np.linalg.det(M) < 0:
        raise ValueError(f"axis remap {spec!r} is a mirror image, not a rotation")
    return M


def remap_attitude(q: ArrayLike, M: ArrayLike) -> FloatArray:
    """Attitude of the FRD body given the attitude ``q`` of a sensor with ``v_FRD = M @ v_sensor``."""
    return quat_multiply(q, quat_conjugate(dcm_to_quat(M)))


# --------------------------------------------------------------------------- tilt and heading


def roll_pitch_from_specific_force(f: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Roll and pitch (radians) of a body at rest from its specific force (m/s², any scale).

    At rest the specific force is minus gravity, so the body's down axis is ``d = −f/|f|``, the third
    row of the DCM: ``[−sin θ, sin φ cos θ, cos φ cos θ]``.
    """
    f = np.asarray(f, dtype=float)
    d = -f / np.linalg.norm(f, axis=-1, keepdims=True)
    pitch = np.arcsin(np.clip(-d[..., 0], -1.0, 1.0))
    roll = np.arctan2(d[..., 1], d[..., 2])
    return roll, pitch


def tilt_compensated_heading(mag: ArrayLike, roll: ArrayLike, pitch: ArrayLike) -> FloatArray:
    """Magnetic heading (radians, 0 = north, positive towards east) of the body.

    The MinIMU-9 sketch's Compass_Heading() (seed section 6.3): the field is rotated back into the
    horizontal plane with the current roll and pitch, ``X_h = m_x cos θ + m_y sin φ sin θ + m_z cos φ
    sin θ``, ``Y_h = m_y cos φ − m_z sin φ``, heading ``= atan2(−Y_h, X_h)``.
    """
    mag = np.asarray(mag, dtype=float)
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    mx, my, mz = mag[..., 0], mag[..., 1], mag[..., 2]
    xh = mx * cp + my * sr * sp + mz * cr * sp
    yh = my * cr - mz * sr
    return np.arctan2(-yh, xh)


def attitude_from_acc_mag(acc: ArrayLike, mag: ArrayLike | None = None) -> FloatArray | None:
    """Attitude (body -> NED) from one specific-force sample and, optionally, one magnetic sample.

    With a magnetometer, the earth axes are built in body coordinates: down ``d = −f/|f|``, east
    ``e = d × m`` (the field points north and down), north ``n = e × d``; they are the DCM's rows.
    Without one, the heading is set to zero. Returns None where the inputs cannot define an
    attitude (zero or non-finite specific force; a field parallel to gravity).
    """
    acc = np.asarray(acc, dtype=float)
    fn = np.linalg.norm(acc)
    if not np.isfinite(fn) or fn < 1e-9:
        return None
    d = -acc / fn
    if mag is not None:
        mag = np.asarray(mag, dtype=float)
        e = np.cross(d, mag)
        en = np.linalg.norm(e)
        if np.isfinite(en) and en > 1e-9 * max(float(np.linalg.norm(mag)), 1e-300):
            e = e / en
            n = np.cross(e, d)
            return dcm_to_quat(np.stack([n, e, d]))
    roll, pitch = roll_pitch_from_specific_force(acc)
    return euler_to_quat(roll, pitch, 0.0)


def wrap_angle(a: ArrayLike) -> FloatArray:
    """Wrap radians into [−π, π)."""
    return (np.asarray(a, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi


# --------------------------------------------------------------------------- per-sample kernels
#
# The filters' inner loops call these on one sample at a time: plain float arithmetic on (3,)/(4,)
# float arrays and the math module, so they are fast in CPython and numba can compile them as they
# are. Same conventions as above; tests check they agree with the vectorised functions.


def q_mul(p: Vec, q: Vec) -> FloatArray:
    """Hamilton product ``p ⊗ q`` of two (4,) quaternions."""
    pw, px, py, pz = p[0], p[1], p[2], p[3]
    qw, qx, qy, qz = q[0], q[1], q[2], q[3]
    return np.array(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ]
    )


def q_normalized(q: Vec) -> FloatArray:
    """``q / |q|`` (no sign change: the filters' states stay continuous)."""
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    return np.array([q[0] / n, q[1] / n, q[2] / n, q[3] / n])


def q_exp(rx: float, ry: float, rz: float) -> FloatArray:
    """Unit quaternion of the rotation vector (rx, ry, rz) (exponential map, safe at zero)."""
    angle = math.sqrt(rx * rx + ry * ry + rz * rz)
    if angle < 1e-8:
        k = 0.5 - angle * angle / 48.0
        w = 1.0 - angle * angle / 8.0
    else:
        k = math.sin(0.5 * angle) / angle
        w = math.cos(0.5 * angle)
    return np.array([w, k * rx, k * ry, k * rz])


def q_integrate(q: Vec, wx: float, wy: float, wz: float, dt: float) -> FloatArray:
    """One strapdown step ``q ⊗ exp(ω dt / 2)``, normalised: exact for a constant body rate (seed
    eq. 3.26 solved over the step; the normalisation keeps eq. 3.27's ε at zero)."""
    return q_normalized(q_mul(q, q_exp(wx * dt, wy * dt, wz * dt)))


def q_to_earth(q: Vec, v: Vec) -> FloatArray:
    """``R v``: a body vector in the earth frame (R the DCM of q)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    vx, vy, vz = v[0], v[1], v[2]
    return np.array(
        [
            (1 - 2 * (y * y + z * z)) * vx + 2 * (x * y - w * z) * vy + 2 * (x * z + w * y) * vz,
            2 * (x * y + w * z) * vx + (1 - 2 * (x * x + z * z)) * vy + 2 * (y * z - w * x) * vz,
            2 * (x * z - w * y) * vx + 2 * (y * z + w * x) * vy + (1 - 2 * (x * x + y * y)) * vz,
        ]
    )


def q_to_body(q: Vec, v: Vec) -> FloatArray:
    """``Rᵀ v``: an earth vector in body coordinates."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    vx, vy, vz = v[0], v[1], v[2]
    return np.array(
        [
            (1 - 2 * (y * y + z * z)) * vx + 2 * (x * y + w * z) * vy + 2 * (x * z - w * y) * vz,
            2 * (x * y - w * z) * vx + (1 - 2 * (x * x + z * z)) * vy + 2 * (y * z + w * x) * vz,
            2 * (x * z + w * y) * vx + 2 * (y * z - w * x) * vy + (1 - 2 * (x * x + y * y)) * vz,
        ]
    )


def q_dcm(q: Vec) -> FloatArray:
    """The DCM (3 × 3, body -> earth) of one unit quaternion, as :func:`quat_to_dcm`."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def q_down_in_body(q: Vec) -> FloatArray:
    """The earth's down axis in body coordinates: the DCM's third row ``Rᵀ (0, 0, 1)``."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    return np.array([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)])


def q_from_euler(roll: float, pitch: float, yaw: float) -> FloatArray:
    """Quaternion of ZYX Euler angles (radians), as :func:`euler_to_quat` for one sample."""
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


def q_to_euler(q: Vec) -> tuple[float, float, float]:
    """(roll, pitch, yaw) in radians of one quaternion, as :func:`quat_to_euler` (gimbal lock too)."""
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    w, x, y, z = q[0] / n, q[1] / n, q[2] / n, q[3] / n
    r21, r22 = 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)
    cos_pitch = math.hypot(r21, r22)
    pitch = math.atan2(-2 * (x * z - w * y), cos_pitch)
    if cos_pitch < GIMBAL_LOCK_COS:
        return 0.0, pitch, math.atan2(-2 * (x * y - w * z), 1 - 2 * (x * x + z * z))
    return math.atan2(r21, r22), pitch, math.atan2(2 * (x * y + w * z), 1 - 2 * (y * y + z * z))


def wrap1(a: float) -> float:
    """Wrap one angle (radians) into [−π, π)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def tilt_from_acc(acc: Vec) -> tuple[float, float]:
    """Roll and pitch (radians) of one specific-force sample, as :func:`roll_pitch_from_specific_force`."""
    n = math.sqrt(acc[0] * acc[0] + acc[1] * acc[1] + acc[2] * acc[2])
    dx, dy, dz = -acc[0] / n, -acc[1] / n, -acc[2] / n
    return math.atan2(dy, dz), math.asin(min(1.0, max(-1.0, -dx)))


def heading_from_mag(mag: Vec, roll: float, pitch: float) -> float:
    """Magnetic heading of one sample, as :func:`tilt_compensated_heading` (seed 6.3)."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    xh = mag[0] * cp + mag[1] * sr * sp + mag[2] * cr * sp
    yh = mag[1] * cr - mag[2] * sr
    return math.atan2(-yh, xh)
