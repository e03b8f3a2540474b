"""The tilt-compensated compass (seed 6.3): attitude from the accelerometer and magnetometer alone,
sample by sample, the attitude every filter starts from (:func:`ahrs_viz.rotation.attitude_from_acc_mag`).
Equations: docs/filters.md, `tilt_compass`; the arithmetic: :func:`.kernels.tilt_compass_step`.
"""

from __future__ import annotations

from dataclasses import dataclass

from .. import rotation as rot
from .base import DEFAULT_MAX_DT, param
from .compiled import KernelFilter


@dataclass(frozen=True)
class TiltCompassParams:
    use_mag: bool = param(True, "", "heading from the magnetometer (9-axis); off: heading 0 (inclination only)")
    max_dt: float = param(
        DEFAULT_MAX_DT, "s", "kept for the common interface (this filter does not integrate)", 0.01, 2.0
    )


class TiltCompassFilter(KernelFilter):
    name = "tilt_compass"
    description = "tilt-compensated compass (seed 6.3): accelerometer and magnetometer only, no gyroscope"
    Params = TiltCompassParams
    state_dtype, params_dtype = "TILT_COMPASS_STATE", "TILT_COMPASS_PARAMS"

    def _set_attitude(self, q) -> None:
        super()._set_attitude(q)
        self.S[0].heading = float(rot.quat_to_euler(q)[2]) if self.params.use_mag else 0.0

    def state(self) -> dict:
        s = super().state()
        s["mag_heading"] = float(self.S[0].heading)
        return s
