"""Strapdown quaternion integration: the gyroscope alone (seed section 3.2.3).

The quaternion kinematics of eq. 3.26, ``q̇ = ½ Ω(ω) q`` (``= ½ q ⊗ [0, ω]``), solved exactly over
each step for the measured (constant over the step) body rate, ``q ← q ⊗ exp(ω dt / 2)``, and
renormalised so the error of eq. 3.27, ``ε = 1 − |q|²``, stays at zero.

No accelerometer or magnetometer correction: after the first usable sample sets the attitude, the
estimate drifts with the gyroscope's bias and noise. It is the reference that shows why the other
filters exist.

``run`` is compiled (:func:`ahrs_viz.fusion.kernels.quaternion_step`); ``update`` is this module's code.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import rotation as rot
from .base import DEFAULT_MAX_DT, QuaternionStateFilter, param
from .compiled import CompiledRun


@dataclass(frozen=True)
class QuaternionParams:
    use_mag: bool = param(True, "", "take the initial heading from the magnetometer (else it starts at 0)")
    max_dt: float = param(DEFAULT_MAX_DT, "s", "steps longer than this are not integrated", 0.01, 2.0)


def quaternion_step(q, gyr, dt):
    """Eq. 3.26 over one step of ``dt`` seconds at body rate ``gyr`` (rad/s), with eq. 3.27's
    normalisation."""
    return rot.q_integrate(q, gyr[0], gyr[1], gyr[2], dt)


class QuaternionFilter(CompiledRun, QuaternionStateFilter):
    name = "quaternion"
    description = "strapdown integration of the gyroscope (seed eq. 3.26, 3.27): no correction, shows the drift"
    Params = QuaternionParams

    def _step(self, dt, gyr, acc, mag) -> None:
        if dt > 0.0:
            self.q = quaternion_step(self.q, gyr, dt)
        # Neither sensor corrects this filter; the flags say so, without a reason line per sample.
        self.flags.accel_ignored = True
        self.flags.mag_ignored = True
