"""A quaternion extended Kalman filter with gyro-bias states (multiplicative, error-state form).

The seed's Kalman filter (chapter 7: predict eq. 7.5, 7.6; correct 7.7-7.9) applied to attitude as
F. L. Markley, "Attitude error representations for Kalman filtering", J. Guidance, Control, and
Dynamics 26(2), 2003: state ``q`` and gyro bias ``b``, P the 6 x 6 covariance of ``(δθ, δb)``;
gated gravity-direction and heading-only updates, the bias only "considered" (Schmidt) off 1 g or
in fast turns. Equations and why: docs/filters.md, `ekf`; the arithmetic: :func:`.ekf_kernel.ekf_step`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..samples import GRAVITY
from .base import DEFAULT_MAX_DT, param
from .compiled import KernelFilter

FALLBACK_DT = 0.01  # s, the bandwidth used until a real dt is known
MAG_REF_UT = 45.0  # µT, a mid-latitude geomagnetic field: the strength the magnetometer noise figures refer to
ACC_AGAIN_REASON = "accelerometer taken again after the gate timeout"
ACC_GATE_REASON = "accelerometer innovation over the gate"
MAG_RESET_REASON = "magnetometer heading reset to a changed field"
MAG_GATE_REASON = "magnetometer heading innovation over the gate"
MAG_DIST_REASON = "magnetic disturbance: the field's norm or dip is off its reference"


@dataclass(frozen=True)
class EkfParams:
    gyro_noise: float = param(
        4e-4,
        "rad/s/√Hz",
        "gyroscope rate noise density, raised above the datasheet's to cover scale-factor and misalignment errors",
        1e-5,
        0.05,
    )
    gyro_bias_walk: float = param(2e-5, "rad/s²/√Hz", "gyro-bias random walk: how fast the bias may change", 0.0, 1e-3)
    gyro_bias_init: float = param(0.02, "rad/s", "initial uncertainty (1σ) of the gyro bias", 0.0, 0.5)
    acc_noise: float = param(0.004, "m/s²/√Hz", "accelerometer noise density", 1e-4, 0.1)
    acc_motion: float = param(0.5, "m/s²", "expected non-gravitational acceleration (1σ)", 0.0, 10.0)
    mag_noise: float = param(0.06, "µT/√Hz", "magnetometer noise density", 1e-4, 1.0)
    mag_disturbance: float = param(
        5.0, "µT", "expected field disturbance (1σ), soft and hard iron left over", 0.0, 50.0
    )
    gate_acc: float = param(3.0, "σ", "accelerometer innovation gate (normalised innovation); 0: no gate", 0.0, 20.0)
    gate_mag: float = param(3.0, "σ", "magnetometer heading innovation gate; 0: no gate", 0.0, 20.0)
    acc_timeout: float = param(
        2.0, "s", "after this long outside the gate, accelerometer updates are taken again", 0.0, 60.0
    )
    mag_timeout: float = param(
        10.0, "s", "after this long outside the gate, the field is taken as the new north", 0.0, 600.0
    )
    bias_learn_g: float = param(
        0.05,
        "g",
        "the accelerometer corrects the gyro-bias estimate only while |f| is "
        "within this of 1 g (not in turns or shakes)",
        0.0,
        1.0,
    )
    bias_learn_rate: float = param(
        1.0,
        "rad/s",
        "... and only while the body turns slower than this (a fast "
        "turn's scale-factor error is not bias); 0: no limit",
        0.0,
        50.0,
    )
    mag_field: float = param(
        MAG_REF_UT,
        "µT",
        "the field strength mag_noise and mag_disturbance refer to: they "
        "are scaled by the learned field strength over this, so the filter does not depend "
        "on the magnetometer's unit",
        1.0,
        1000.0,
    )
    gravity: float = param(GRAVITY, "m/s²", "the specific force magnitude at rest", 9.0, 10.5)
    mag_rejection: bool = param(
        True,
        "",
        "the default filter's magnetic-disturbance check (field norm and dip "
        "against a learned reference): no heading update while disturbed",
    )
    use_mag: bool = param(True, "", "heading updates from the magnetometer (9-axis); off: 6-axis")
    max_dt: float = param(DEFAULT_MAX_DT, "s", "steps longer than this are not integrated", 0.01, 2.0)


class EkfFilter(KernelFilter):
    name = "ekf"
    description = "quaternion extended Kalman filter with gyro-bias states and gated acc/mag updates (seed 7.5-7.9)"
    Params = EkfParams
    kernel_reasons: ClassVar[dict[str, str]] = {
        "R_EKF_ACC_AGAIN": ACC_AGAIN_REASON,
        "R_EKF_ACC_GATE": ACC_GATE_REASON,
        "R_EKF_MAG_RESET": MAG_RESET_REASON,
        "R_EKF_MAG_GATE": MAG_GATE_REASON,
        "R_EKF_MAG_DIST": MAG_DIST_REASON,
    }
    has_bias = True
    kernel_module = "ekf_kernel"
    state_dtype, params_dtype, work_dtype = "EKF_STATE", "EKF_PARAMS", "EKF_WORK"

    def _init_state(self, S) -> None:
        s = S[0]
        s.q[0] = 1.0
        s.P[:] = np.diag([0.01] * 3 + [self.params.gyro_bias_init**2] * 3)  # 0.1 rad: the tilt compass at rest
        s.dt_est = FALLBACK_DT

    def state(self) -> dict:
        s = super().state()
        P = self.S[0].P.copy()
        s.update(P=P, attitude_std=np.sqrt(np.diag(P)[:3]), bias_std=np.sqrt(np.diag(P)[3:]))
        return s
