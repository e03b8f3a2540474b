"""Mahony's explicit complementary filter with an integral gyro-bias estimate.

R. Mahony, T. Hamel, J.-M. Pflimlin, "Nonlinear complementary filters on the special orthogonal
group", IEEE Trans. Automatic Control 53(5), 2008 (eq. 32 in quaternion form), with the field's
heading only, about the vertical (as the seed's DCM does), and the default filter's disturbance
check (``mag_check``). Equations and why: docs/filters.md, `mahony`; the arithmetic:
:func:`.kernels.mahony_step`.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..samples import GRAVITY
from .base import DEFAULT_MAX_DT, param
from .compiled import KernelFilter


@dataclass(frozen=True)
class MahonyParams:
    kp: float = param(
        0.5,
        "rad/s per unit error",
        "proportional gain: how fast the attitude is pulled towards gravity and north (time constant ≈ 1/kp)",
        0.0,
        10.0,
    )
    ki: float = param(
        0.005,
        "rad/s² per unit error",
        "integral gain: how fast the gyro-bias estimate adapts (0: no bias estimate)",
        0.0,
        1.0,
    )
    k_mag: float = param(
        1.0, "", "weight of the magnetometer's heading error relative to the accelerometer's tilt error", 0.0, 5.0
    )
    bias_learn_g: float = param(
        0.05,
        "g",
        "the bias integrates only while |f| is within this of 1 g (anti-windup in turns and shakes)",
        0.0,
        1.0,
    )
    gravity: float = param(GRAVITY, "m/s²", "the specific force magnitude at rest", 9.0, 10.5)
    bias_max: float = param(0.1, "rad/s", "clamp of the gyro-bias estimate (anti-windup)", 0.0, 1.0)
    mag_rejection: bool = param(
        True,
        "",
        "the default filter's magnetic-disturbance check (field norm and dip "
        "against a learned reference): no heading correction while disturbed",
    )
    use_mag: bool = param(True, "", "correct the heading with the magnetometer (9-axis); off: 6-axis")
    max_dt: float = param(DEFAULT_MAX_DT, "s", "steps longer than this are not integrated", 0.01, 2.0)


class MahonyFilter(KernelFilter):
    name = "mahony"
    description = "Mahony's explicit complementary filter (2008): PI correction with a gyro-bias estimate"
    Params = MahonyParams
    has_bias = True
    state_dtype, params_dtype = "MAHONY_STATE", "MAHONY_PARAMS"
