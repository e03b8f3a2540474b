"""The seed's DCM filter: the Pololu MinIMU-9 + Arduino AHRS sketch (shared/seed, section 6.4).

Premerlani and Bizard's direction cosine matrix filter with PI drift correction, one routine of the
sketch per kernel function (Matrix_update, Normalize, Drift_correction, Accel_adjust, the startup
gyro offset from a detected still block), in our conventions and at any rate (the real dt; the
integral scaled to the sketch's 20 ms). Equations and the changes: docs/filters.md, `dcm`; the
arithmetic: :func:`.dcm_kernel.dcm_step`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .. import rotation as rot
from ..samples import GRAVITY
from .base import DEFAULT_MAX_DT, param
from .compiled import KernelFilter


@dataclass(frozen=True)
class DcmParams:
    kp_rollpitch: float = param(
        0.02,
        "rad/s per count·rad",
        "proportional gain on the roll/pitch error; the error is in the sketch's "
        "accelerometer counts (1 g = 256), so 0.02 pulls at 5.12 rad/s per rad",
        0.0,
        0.2,
    )
    ki_rollpitch: float = param(
        0.00002,
        "rad/s per count·rad per 20 ms",
        "integral gain on the roll/pitch error (gyro bias), per 20 ms step",
        0.0,
        0.001,
    )
    kp_yaw: float = param(1.2, "rad/s per rad", "proportional gain on the compass heading error", 0.0, 5.0)
    ki_yaw: float = param(
        0.00002, "rad/s per rad per 20 ms", "integral gain on the heading error, per 20 ms step", 0.0, 0.001
    )
    gravity: float = param(GRAVITY, "m/s²", "the specific force magnitude that counts as 1 g", 9.0, 10.5)
    centripetal: bool = param(True, "", "Accel_adjust: remove the centripetal acceleration V·Ω when a speed is given")
    still_window: float = param(
        0.64, "s", "block length for the still-period gyro offset (the sketch: 32 × 20 ms); 0: no offset", 0.0, 5.0
    )
    still_gyro_std: float = param(0.01, "rad/s", "a still block's largest gyroscope standard deviation", 0.0, 0.1)
    still_acc_std: float = param(0.2, "m/s²", "a still block's largest accelerometer standard deviation", 0.0, 2.0)
    still_max_offset: float = param(
        0.1, "rad/s", "a still block's largest mean rate (a larger one is motion)", 0.0, 1.0
    )
    use_mag: bool = param(True, "", "correct the heading with the magnetometer (9-axis); off: 6-axis")
    max_dt: float = param(
        DEFAULT_MAX_DT, "s", "steps longer than this are not integrated (the sketch: 200 ms)", 0.01, 2.0
    )


WEIGHT0_REASON = "accelerometer far from 1 g: weight 0"


class DcmFilter(KernelFilter):
    name = "dcm"
    description = "the seed's DCM filter with PI drift correction (Pololu MinIMU-9 AHRS sketch)"
    Params = DcmParams
    kernel_reasons: ClassVar[dict[str, str]] = {"R_DCM_WEIGHT0": WEIGHT0_REASON}
    takes_speed = True
    kernel_module = "dcm_kernel"
    state_dtype, params_dtype = "DCM_STATE", "DCM_PARAMS"
    derived_params = ("speed",)

    def _params(self):
        P = super()._params()
        P[0].speed = self.speed
        return P

    def _init_state(self, S) -> None:
        S[0].R[:] = np.eye(3).reshape(9)
        S[0].mag_heading = math.nan

    _DERIVED = (*KernelFilter._DERIVED, "_R", "_rest")

    def _bind(self) -> None:
        super()._bind()
        self._R, self._rest = self._field("R"), self._field("rest", scalar=True)

    def _set_attitude(self, q) -> None:
        self._R[:] = rot.quat_to_dcm(q).reshape(9)

    def _attitude(self) -> np.ndarray:
        K = self._compiled_step[0] or self._live()  # (the module _step runs: no warmer look-up per sample)
        return np.array(K.dcm_to_quat(self._R, 0))

    def _warm(self, K) -> None:
        super()._warm(K)
        K.dcm_to_quat(np.eye(3).reshape(9), 0)

    def _state_flags(self, K) -> None:
        self.flags.rest = bool(self._rest[0])

    def set_speed(self, speed: float) -> None:
        """Forward speed (m/s) for the centripetal correction, held until changed (0: none)."""
        super().set_speed(speed)
        if hasattr(self, "_P"):
            self._P[0].speed = self.speed

    def _gravity_for_init(self, gyr, acc):
        # A known speed corrects the very first attitude too (Accel_adjust, with Ω_I as it stands).
        if self.params.centripetal and self.speed != 0.0:
            v, wi = self.speed, self.S[0].omega_I
            return np.array([acc[0], acc[1] - v * (gyr[2] + wi[2]), acc[2] + v * (gyr[1] + wi[1])])
        return acc

    def state(self) -> dict:
        S = self.S[0]
        s = super().state()
        s.update(
            dcm=S.R.reshape(3, 3).copy(),
            omega_P=S.omega_P.copy(),
            omega_I=S.omega_I.copy(),
            gyro_bias=S.offset - S.omega_I,  # the offset plus what Ω_I still cancels
            gyro_offset=S.offset.copy(),
            offset_found=bool(S.found),
            speed=self.speed,
            accel_weight=float(S.weight),
            error_rollpitch=S.err_rp.copy(),
            error_yaw=S.err_yaw.copy(),
            mag_heading=float(S.mag_heading),
        )
        return s
