"""A quaternion extended Kalman filter with gyro-bias states (multiplicative, error-state form).

The seed's Kalman filter (chapter 7) in its general form: predict ``x̂⁻ = A x̂ + B u`` (eq. 7.5) and
``P⁻ = A P Aᵀ + Q`` (7.6); correct ``K = P⁻Hᵀ (H P⁻ Hᵀ + R)⁻¹`` (7.7), ``x̂ = x̂⁻ + K (z − H x̂⁻)`` (7.8)
and ``P = (I − K H) P⁻`` (7.9). Applied to attitude the standard way (F. L. Markley, "Attitude error
representations for Kalman filtering", J. Guidance, Control, and Dynamics 26(2), 2003): the state
is the quaternion ``q`` (body → NED) and the gyro bias ``b`` (rad/s); the filter's covariance is
that of the 6-vector error ``δx = (δθ, δb)``, with ``δθ`` the small body-frame rotation such that
the true attitude is ``q ⊗ exp(δθ/2)``. So the quaternion keeps its unit norm and P stays 6 × 6.

- Predict (7.5, 7.6): ``q ← q ⊗ exp((ω − b) dt / 2)``; ``A = [[Φ, −I dt], [0, I]]`` with
  ``Φ = exp(−[(ω − b) dt]×)``; ``Q = diag(σ_g² dt I, σ_b² dt I)`` from the gyroscope's rate
  noise density ``σ_g`` and bias random walk ``σ_b``.
- Accelerometer update (gravity direction): ``z = f/|f|``, predicted ``u = Rᵀ (0, 0, −1)``,
  ``H = [[u]×, 0]``; ``R_a = (σ_a² / (2 dt) + σ_m² + (|f| − g)²) / g² · I`` — the sensor's noise
  density ``σ_a`` over the sampling bandwidth, plus the expected non-gravitational acceleration
  ``σ_m`` and the sample's own deviation from 1 g. Where ``|f|`` is more than ``bias_learn_g`` off
  1 g (a turn's load factor, a shake) the update corrects the attitude only: the bias is
  "considered" (Schmidt), so a sustained acceleration is not learned as gyro bias; the same holds
  for the heading update, whose innovation is only as good as the tilt it is taken with. The same
  holds while the body turns faster than ``bias_learn_rate``: in a fast turn the gyro's
  scale-factor and misalignment errors and the accelerometer's motion look like bias (the filter
  learnt a z bias of −0.01…−0.02 rad/s on BROAD's fast trials before; a clipped gyro is fast too).
- Magnetometer update (heading only, so a disturbed field cannot tilt the estimate): innovation
  ``atan2(−h_y, h_x)`` of the field ``h = R m`` in the earth frame (0 when it points to magnetic
  north), ``H = [R₃, 0]`` (the rotation about the vertical), variance
  ``(σ_mag² / (2 dt) + σ_d²) (B / B₀)² / (h_x² + h_y²)``: ``σ_mag`` and ``σ_d`` are in µT at a field
  of ``B₀ = mag_field``, scaled by the field strength ``B`` the filter learns (from fields inside
  the gate), so the magnetometer's unit (µT, normalised, nT) does not change the estimate.
- With ``mag_rejection`` (on by default) the field first passes the default filter's disturbance
  check (``mag_check``: norm and dip against a learned reference); a disturbed one gives no
  heading update (``mag_disturbed``).
- Innovation gating: an update whose normalised innovation ``√(νᵀ S⁻¹ ν)`` exceeds its gate is
  skipped and flagged (``accel_ignored``; ``mag_disturbed``). After ``acc_timeout`` seconds of
  rejections in a row the filter admits it is lost: the attitude variance is widened to the
  accelerometer's disagreement (its correlation with the bias forgotten) and the update taken, so
  a filter that has drifted recovers at once; after ``mag_timeout`` seconds the field is taken
  as the new north (the heading is turned to it and its correlation with the bias forgotten, so a
  changed field is not mistaken for gyro bias).
- After each update the error is folded into the state (``q ← q ⊗ exp(δθ/2)``, ``b ← b + δb``),
  and P is symmetrised to keep rounding from breaking it.

The arithmetic is :func:`ahrs_viz.fusion.ekf_kernel.ekf_step` and its named routines (``ekf_predict``,
``ekf_update_acc``, ``ekf_update_heading``; ``update``, ``run`` and the plain reference all run
it: :class:`~.compiled.KernelFilter`).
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
