"""6-DOF rigid-body motion over a flat earth (seed chapter 2), in NED with an FRD body.

The state is ``x = [n, e, d, U, V, W, qw, qx, qy, qz, p, q, r]``: position in NED (m), velocity in
body axes (m/s), attitude (body -> NED quaternion) and body rates (rad/s). Its derivative is:

- forces, eq. 2.12: ``m(U̇ − rV + qW) = X``, ``m(V̇ − pW + rU) = Y``, ``m(Ẇ − qU + pV) = Z``, i.e.
  ``V̇ = F/m − ω × V`` with ``F`` the total external force in body axes, gravity included;
- moments, eqs. 2.15-2.18: ``L = I_x ṗ − (I_y − I_z) q r + I_xy (p r − q̇) − I_xz (p q + ṙ)
  + I_yz (r² − q²)`` and its two companions, which are ``M = J ω̇ + ω × J ω`` for the inertia tensor
  ``J`` (products of inertia kept with their signs: ``J_xz = −I_xz``), so ``ω̇ = J⁻¹ (M − ω × J ω)``;
- kinematics: ``q̇ = ½ q ⊗ [0, ω]`` (seed eq. 3.26; no gimbal lock) and ``ṅ = R(q) V``.

The specific force at an IMU mounted at ``r`` from the centre of gravity (seed eq. 2.9, the
acceleration of a point of a rigid body) is ``f = F/m − g_b + ω̇ × r + ω × (ω × r)`` with ``g_b`` gravity
in body axes. Everything is plain Python floats: the state is 13 numbers and numpy's per-call cost
would dominate.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cached_property

from ..samples import GRAVITY

Vec = tuple[float, float, float]
STATE_SIZE = 13


@dataclass(frozen=True)
class RigidBody:
    """Mass (kg), inertia about the centre of gravity in body axes (kg·m²) and where the IMU sits."""

    mass: float
    ix: float
    iy: float
    iz: float
    ixz: float = 0.0
    ixy: float = 0.0
    iyz: float = 0.0
    imu_position: Vec = (0.0, 0.0, 0.0)  # m, body FRD, from the centre of gravity

    @cached_property
    def tensor(self) -> tuple[Vec, Vec, Vec]:
        """The inertia tensor ``J``; the products of inertia enter with a minus sign."""
        return ((self.ix, -self.ixy, -self.ixz), (-self.ixy, self.iy, -self.iyz), (-self.ixz, -self.iyz, self.iz))

    @cached_property
    def tensor_inverse(self) -> tuple[Vec, Vec, Vec]:
        (a, b, c), (d, e, f), (g, h, i) = self.tensor
        det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
        if not det > 0:
            raise ValueError("the inertia tensor is not positive definite")
        return (
            ((e * i - f * h) / det, (c * h - b * i) / det, (b * f - c * e) / det),
            ((f * g - d * i) / det, (a * i - c * g) / det, (c * d - a * f) / det),
            ((d * h - e * g) / det, (b * g - a * h) / det, (a * e - b * d) / det),
        )


def mat_vec(m: Sequence[Sequence[float]], v: Sequence[float]) -> Vec:
    return (
        m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
        m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
        m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2],
    )


def cross(a: Sequence[float], b: Sequence[float]) -> Vec:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def dcm(qw: float, qx: float, qy: float, qz: float) -> tuple[Vec, Vec, Vec]:
    """Rows of the body -> NED rotation matrix of a unit quaternion (as rotation.quat_to_dcm)."""
    return (
        (1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)),
        (2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)),
        (2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)),
    )


def gravity_body(x: Sequence[float]) -> Vec:
    """Gravity (m/s²) in body axes: g times the DCM's third row."""
    qw, qx, qy, qz = x[6], x[7], x[8], x[9]
    return (
        GRAVITY * 2 * (qx * qz - qw * qy),
        GRAVITY * 2 * (qy * qz + qw * qx),
        GRAVITY * (1 - 2 * (qx * qx + qy * qy)),
    )


def euler(x: Sequence[float]) -> Vec:
    """ZYX (roll, pitch, yaw) of the state's attitude, radians (as rotation.quat_to_euler)."""
    qw, qx, qy, qz = x[6], x[7], x[8], x[9]
    s = max(-1.0, min(1.0, 2 * (qw * qy - qx * qz)))
    return (
        math.atan2(2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)),
        math.asin(s),
        math.atan2(2 * (qx * qy + qw * qz), 1 - 2 * (qy * qy + qz * qz)),
    )


def derivative(
    x: Sequence[float], force: Vec, moment: Vec, body: RigidBody, j_inv: Sequence[Sequence[float]]
) -> list[float]:
    """``ẋ`` for total force ``force`` (N, body, gravity included) and moment ``moment`` (N·m, body)."""
    u, v, w = x[3], x[4], x[5]
    qw, qx, qy, qz = x[6], x[7], x[8], x[9]
    p, q, r = x[10], x[11], x[12]
    R = dcm(qw, qx, qy, qz)
    m = body.mass
    # eq. 2.12
    du = force[0] / m + r * v - q * w
    dv = force[1] / m + p * w - r * u
    dw = force[2] / m + q * u - p * v
    # eqs. 2.15-2.18
    jw = mat_vec(body.tensor, (p, q, r))
    gyro = cross((p, q, r), jw)
    dp, dq, dr = mat_vec(j_inv, (moment[0] - gyro[0], moment[1] - gyro[1], moment[2] - gyro[2]))
    # eq. 3.26
    return [
        R[0][0] * u + R[0][1] * v + R[0][2] * w,
        R[1][0] * u + R[1][1] * v + R[1][2] * w,
        R[2][0] * u + R[2][1] * v + R[2][2] * w,
        du,
        dv,
        dw,
        0.5 * (-qx * p - qy * q - qz * r),
        0.5 * (qw * p + qy * r - qz * q),
        0.5 * (qw * q - qx * r + qz * p),
        0.5 * (qw * r + qx * q - qy * p),
        dp,
        dq,
        dr,
    ]


def moments_for(body: RigidBody, omega: Vec, omega_dot: Vec) -> Vec:
    """The moment that gives angular acceleration ``omega_dot`` at rate ``omega`` (eqs. 2.15-2.18)."""
    jd = mat_vec(body.tensor, omega_dot)
    g = cross(omega, mat_vec(body.tensor, omega))
    return (jd[0] + g[0], jd[1] + g[1], jd[2] + g[2])


def rk4_step(
    t: float, x: list[float], h: float, rhs: Callable[[float, list[float]], list[float]], k1: list[float] | None = None
) -> list[float]:
    """One classical Runge-Kutta step of ``ẋ = rhs(t, x)`` (``k1``: ``rhs(t, x)`` if known); the
    quaternion is renormalised after it."""
    if k1 is None:
        k1 = rhs(t, x)
    k2 = rhs(t + 0.5 * h, [a + 0.5 * h * b for a, b in zip(x, k1, strict=True)])
    k3 = rhs(t + 0.5 * h, [a + 0.5 * h * b for a, b in zip(x, k2, strict=True)])
    k4 = rhs(t + h, [a + h * b for a, b in zip(x, k3, strict=True)])
    out = [a + h / 6.0 * (b + 2.0 * c + 2.0 * d + e) for a, b, c, d, e in zip(x, k1, k2, k3, k4, strict=True)]
    n = math.sqrt(out[6] ** 2 + out[7] ** 2 + out[8] ** 2 + out[9] ** 2)
    out[6:10] = [c / n for c in out[6:10]]
    return out


def specific_force(x: Sequence[float], force: Vec, omega_dot: Vec, body: RigidBody) -> Vec:
    """Specific force (m/s², body) at the IMU: ``F/m − g_b + ω̇ × r + ω × (ω × r)`` (seed eq. 2.9)."""
    g = gravity_body(x)
    m = body.mass
    f = (force[0] / m - g[0], force[1] / m - g[1], force[2] / m - g[2])
    r = body.imu_position
    if r == (0.0, 0.0, 0.0):
        return f
    omega = (x[10], x[11], x[12])
    a = cross(omega_dot, r)
    c = cross(omega, cross(omega, r))
    return (f[0] + a[0] + c[0], f[1] + a[1] + c[1], f[2] + a[2] + c[2])


def earth_field_ned(magnitude: float, inclination_deg: float, declination_deg: float) -> Vec:
    """The earth's field in NED from its magnitude, inclination (down from horizontal, positive in
    the northern hemisphere) and declination (east of true north)."""
    inc = math.radians(inclination_deg)
    dec = math.radians(declination_deg)
    h = magnitude * math.cos(inc)
    return (h * math.cos(dec), h * math.sin(dec), magnitude * math.sin(inc))
