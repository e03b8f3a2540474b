"""Madgwick's gradient-descent orientation filter, MARG (9-axis) and IMU (6-axis) variants.

S. O. H. Madgwick, "An efficient orientation filter for inertial and inertial/magnetic sensor
arrays", report, University of Bristol, 2010; and S. O. H. Madgwick, A. J. L. Harrison,
R. Vaidyanathan, "Estimation of IMU and MARG orientation using a gradient descent algorithm",
IEEE ICORR 2011. Equation numbers are the report's.

Per step, with the measured gravity direction ``a = −f/|f|`` (down, so the earth reference is
``d = (0, 0, 1)`` in NED) and field direction ``m``:

- objective ``f_g(q) = Rᵀ d − a`` (eq. 25) and, in the MARG variant, ``f_b(q) = Rᵀ b − m`` with
  ``b = (√(h_x² + h_y²), 0, h_z)``, ``h = R m`` (eq. 45-46: magnetic distortion compensation);
- gradient ``∇f = Jᵀ f`` (eq. 34), normalised;
- ``q̇ = ½ q ⊗ [0, ω − b̂] − β ∇f/|∇f|`` (eq. 42-44), ``q ← q + q̇ dt``, normalised.
- optional gyro-bias drift compensation (eq. 47-49): ``ω_ε = 2 q* ⊗ ∇f/|∇f|``, ``b̂ ← b̂ + ζ ω_ε dt``.

``β = √(3/4) ω̃_β`` where ``ω̃_β`` is the gyroscope's mean zero-mean error (rad/s); ``ζ = √(3/4) ω̃̇_β``
for its drift rate. Without a usable accelerometer the step is pure integration; without a field
(or in 6-axis mode) it is the IMU variant.

``run`` is compiled (:func:`ahrs_viz.fusion.kernels.madgwick_step`); ``update`` is this module's code.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import rotation as rot
from .base import DEFAULT_MAX_DT, QuaternionStateFilter, param
from .compiled import CompiledRun


@dataclass(frozen=True)
class MadgwickParams:
    beta: float = param(0.1, "rad/s", "gradient step size β = √(3/4)·gyroscope error: larger trusts the "
                        "accelerometer and magnetometer more", 0.0, 1.0)
    zeta: float = param(0.0, "rad/s²", "gyro-bias drift gain ζ (eq. 47-49); 0 keeps no bias estimate", 0.0, 0.1)
    use_mag: bool = param(True, "", "MARG (9-axis) variant with the magnetometer; off: IMU (6-axis) variant")
    max_dt: float = param(DEFAULT_MAX_DT, "s", "steps longer than this are not integrated", 0.01, 2.0)


def madgwick_gradient(q, acc, mag):
    """Normalised gradient ``Jᵀ f / |Jᵀ f|`` of eq. 34 (zeros where it vanishes); mag may be None."""
    qw, qx, qy, qz = q[0], q[1], q[2], q[3]
    n = math.sqrt(acc[0] * acc[0] + acc[1] * acc[1] + acc[2] * acc[2])
    ax, ay, az = -acc[0] / n, -acc[1] / n, -acc[2] / n
    # f_g (eq. 25) and its Jacobian (eq. 26)
    f1 = 2.0 * (qx * qz - qw * qy) - ax
    f2 = 2.0 * (qw * qx + qy * qz) - ay
    f3 = 2.0 * (0.5 - qx * qx - qy * qy) - az
    gw = -2.0 * qy * f1 + 2.0 * qx * f2
    gx = 2.0 * qz * f1 + 2.0 * qw * f2 - 4.0 * qx * f3
    gy = -2.0 * qw * f1 + 2.0 * qz * f2 - 4.0 * qy * f3
    gz = 2.0 * qx * f1 + 2.0 * qy * f2
    if mag is not None:
        n = math.sqrt(mag[0] * mag[0] + mag[1] * mag[1] + mag[2] * mag[2])
        m = np.array([mag[0] / n, mag[1] / n, mag[2] / n])
        h = rot.q_to_earth(q, m)
        bx = math.sqrt(h[0] * h[0] + h[1] * h[1])
        bz = h[2]
        # f_b (eq. 29 with b_y = 0) and its Jacobian (eq. 30)
        f4 = 2.0 * bx * (0.5 - qy * qy - qz * qz) + 2.0 * bz * (qx * qz - qw * qy) - m[0]
        f5 = 2.0 * bx * (qx * qy - qw * qz) + 2.0 * bz * (qw * qx + qy * qz) - m[1]
        f6 = 2.0 * bx * (qw * qy + qx * qz) + 2.0 * bz * (0.5 - qx * qx - qy * qy) - m[2]
        gw += -2.0 * bz * qy * f4 + (-2.0 * bx * qz + 2.0 * bz * qx) * f5 + 2.0 * bx * qy * f6
        gx += 2.0 * bz * qz * f4 + (2.0 * bx * qy + 2.0 * bz * qw) * f5 + (2.0 * bx * qz - 4.0 * bz * qx) * f6
        gy += ((-4.0 * bx * qy - 2.0 * bz * qw) * f4 + (2.0 * bx * qx + 2.0 * bz * qz) * f5
               + (2.0 * bx * qw - 4.0 * bz * qy) * f6)
        gz += (-4.0 * bx * qz + 2.0 * bz * qx) * f4 + (-2.0 * bx * qw + 2.0 * bz * qy) * f5 + 2.0 * bx * qx * f6
    norm = math.sqrt(gw * gw + gx * gx + gy * gy + gz * gz)
    if norm < 1e-15:
        return np.zeros(4)
    return np.array([gw / norm, gx / norm, gy / norm, gz / norm])


def madgwick_step(q, bias, gyr, acc, mag, dt, beta, zeta):
    """One step of eq. 42-44 (and 47-49 when ζ > 0); returns the new (q, bias)."""
    if dt <= 0.0:
        return q, bias
    if acc is None:
        step = np.zeros(4)
    else:
        step = madgwick_gradient(q, acc, mag)
        if zeta > 0.0:
            # ω_ε = 2 q* ⊗ q̇_ε: the rate error the gradient implies, integrated into the bias (eq. 47-48)
            werr = rot.q_mul(np.array([q[0], -q[1], -q[2], -q[3]]), step)
            bias = np.array([bias[0] + 2.0 * zeta * werr[1] * dt, bias[1] + 2.0 * zeta * werr[2] * dt,
                             bias[2] + 2.0 * zeta * werr[3] * dt])
    w = np.array([0.0, gyr[0] - bias[0], gyr[1] - bias[1], gyr[2] - bias[2]])
    qdot = 0.5 * rot.q_mul(q, w) - beta * step
    return rot.q_normalized(q + qdot * dt), bias


class MadgwickFilter(CompiledRun, QuaternionStateFilter):
    name = "madgwick"
    description = "Madgwick's gradient-descent filter (2010/2011), MARG or IMU variant, step size beta"
    has_bias = True
    Params = MadgwickParams

    def _kernel_params(self, K):
        return np.array([self.params.beta, self.params.zeta], dtype=float)

    def _step(self, dt, gyr, acc, mag) -> None:
        p = self.params
        self.q, self.bias = madgwick_step(self.q, self.bias, gyr, acc, mag, dt, p.beta, p.zeta)
