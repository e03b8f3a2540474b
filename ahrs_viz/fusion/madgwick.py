"""Madgwick's gradient-descent orientation filter, MARG (9-axis) and IMU (6-axis) variants.

S. O. H. Madgwick, "An efficient orientation filter for inertial and inertial/magnetic sensor
arrays", report, University of Bristol, 2010 (the equation numbers); S. O. H. Madgwick,
A. J. L. Harrison, R. Vaidyanathan, IEEE ICORR 2011. Equations: docs/filters.md, `madgwick`; the
arithmetic: :func:`.kernels.madgwick_step`.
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
