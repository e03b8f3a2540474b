"""Strapdown quaternion integration: the gyroscope alone (seed section 3.2.3, eq. 3.26, 3.27), no
correction, so it shows the drift. Equations: docs/filters.md, `quaternion`; the arithmetic:
:func:`.kernels.quaternion_step`.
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
