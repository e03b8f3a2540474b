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

The arithmetic is :func:`ahrs_viz.fusion.kernels.madgwick_step` (``update``, ``run`` and the plain
reference all run it: :class:`~.compiled.KernelFilter`).
"""

from __future__ import annotations

from dataclasses import dataclass

from .base import DEFAULT_MAX_DT, param
from .compiled import KernelFilter


@dataclass(frozen=True)
class MadgwickParams:
    beta: float = param(
        0.1,
        "rad/s",
        "gradient step size β = √(3/4)·gyroscope error: larger trusts the accelerometer and magnetometer more",
        0.0,
        1.0,
    )
    zeta: float = param(0.0, "rad/s²", "gyro-bias drift gain ζ (eq. 47-49); 0 keeps no bias estimate", 0.0, 0.1)
    use_mag: bool = param(True, "", "MARG (9-axis) variant with the magnetometer; off: IMU (6-axis) variant")
    max_dt: float = param(DEFAULT_MAX_DT, "s", "steps longer than this are not integrated", 0.01, 2.0)


class MadgwickFilter(KernelFilter):
    name = "madgwick"
    description = "Madgwick's gradient-descent filter (2010/2011), MARG or IMU variant, step size beta"
    Params = MadgwickParams
    has_bias = True
    state_dtype, params_dtype = "MADGWICK_STATE", "MADGWICK_PARAMS"
