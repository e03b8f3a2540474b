"""The tilt-compensated compass: attitude from the accelerometer and magnetometer alone (seed 6.3).

Per sample, with no memory of the motion:

- roll and pitch from gravity's direction in the body, ``d = −f/|f|`` (the DCM's third row
  ``[−sin θ, sin φ cos θ, cos φ cos θ]``): ``φ = atan2(d_y, d_z)``, ``θ = asin(−d_x)``;
- heading from the field rotated back into the horizontal plane with that roll and pitch (the
  sketch's Compass_Heading): ``X_h = m_x cos θ + m_y sin φ sin θ + m_z cos φ sin θ``,
  ``Y_h = m_y cos φ − m_z sin φ``, ``ψ = atan2(−Y_h, X_h)``.

This is the full tilt compensation (both angles, any attitude short of pitch ±90°), and it gives
the same attitude as :func:`ahrs_viz.rotation.attitude_from_acc_mag`, which initialises every
filter. It is exact at rest and wrong by the ratio of linear to gravitational acceleration in
motion; it is what the other filters' corrections pull towards. In 6-axis mode the heading is 0;
a sample without a usable field keeps the last heading.

The arithmetic is :func:`ahrs_viz.fusion.kernels.tilt_compass_step` (``update``, ``run`` and the plain
reference all run it: :class:`~.compiled.KernelFilter`).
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
