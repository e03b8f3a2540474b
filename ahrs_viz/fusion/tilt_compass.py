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

``run`` is compiled (:func:`ahrs_viz.fusion.kernels.tilt_step`); ``update`` is this module's code.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import rotation as rot
from .base import DEFAULT_MAX_DT, QuaternionStateFilter, param
from .compiled import CompiledRun


@dataclass(frozen=True)
class TiltCompassParams:
    use_mag: bool = param(True, "", "heading from the magnetometer (9-axis); off: heading 0 (inclination only)")
    max_dt: float = param(DEFAULT_MAX_DT, "s", "kept for the common interface (this filter does not integrate)",
                          0.01, 2.0)


class TiltCompassFilter(CompiledRun, QuaternionStateFilter):
    name = "tilt_compass"
    description = "tilt-compensated compass (seed 6.3): accelerometer and magnetometer only, no gyroscope"
    Params = TiltCompassParams

    def _reset_state(self) -> None:
        super()._reset_state()
        self.heading = 0.0

    def _set_attitude(self, q) -> None:
        super()._set_attitude(q)
        self.heading = float(rot.quat_to_euler(self.q)[2]) if self.params.use_mag else 0.0

    def state(self) -> dict:
        s = super().state()
        s["mag_heading"] = self.heading
        return s

    def _kernel_state(self, K):
        return np.concatenate([self.q, [self.heading]])

    def _set_kernel_state(self, K, S) -> None:
        self.q = S[0:4].copy()
        self.heading = float(S[K.S_HEADING])

    def _kernel_params(self, K):
        return np.array([1.0 if self.params.use_mag else 0.0])

    def _step(self, dt, gyr, acc, mag) -> None:
        if acc is None:
            return  # the last attitude stands; the base class flags the accelerometer
        roll, pitch = rot.tilt_from_acc(acc)
        if mag is not None:
            self.heading = rot.heading_from_mag(mag, roll, pitch)
        elif not self.params.use_mag:
            self.heading = 0.0
        self.q = rot.q_from_euler(roll, pitch, self.heading)
