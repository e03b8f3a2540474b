"""Strapdown quaternion integration: the gyroscope alone (seed section 3.2.3).

The quaternion kinematics of eq. 3.26, ``q̇ = ½ Ω(ω) q`` (``= ½ q ⊗ [0, ω]``), solved exactly over
each step for the measured (constant over the step) body rate, ``q ← q ⊗ exp(ω dt / 2)``, and
renormalised so the error of eq. 3.27, ``ε = 1 − |q|²``, stays at zero.

No accelerometer or magnetometer correction: after the first usable sample sets the attitude, the
estimate drifts with the gyroscope's bias and noise. It is the reference that shows why the other
filters exist.

The arithmetic is :func:`ahrs_viz.fusion.kernels.quaternion_step` (``update``, ``run`` and the plain
reference all run it: :class:`~.compiled.KernelFilter`).
"""

from __future__ import annotations

from dataclasses import dataclass

from .base import DEFAULT_MAX_DT, param
from .compiled import KernelFilter


@dataclass(frozen=True)
class QuaternionParams:
    use_mag: bool = param(True, "", "take the initial heading from the magnetometer (else it starts at 0)")
    max_dt: float = param(DEFAULT_MAX_DT, "s", "steps longer than this are not integrated", 0.01, 2.0)


class QuaternionFilter(KernelFilter):
    name = "quaternion"
    description = "strapdown integration of the gyroscope (seed eq. 3.26, 3.27): no correction, shows the drift"
    Params = QuaternionParams
    state_dtype, params_dtype = "QUATERNION_STATE", "QUATERNION_PARAMS"
