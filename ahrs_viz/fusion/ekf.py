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
  check (:mod:`.magcheck`: norm and dip against a learned reference); a disturbed one gives no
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

``run`` is compiled (:func:`ahrs_viz.fusion.kernels.ekf_step`); ``update`` is this module's code.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import rotation as rot
from ..samples import GRAVITY
from .base import DEFAULT_MAX_DT, QuaternionStateFilter, param
from . import magcheck
from .compiled import CompiledRun

FALLBACK_DT = 0.01  # s, the bandwidth used until a real dt is known
MAG_REF_UT = 45.0  # µT, a mid-latitude geomagnetic field: the strength the magnetometer noise figures refer to
MAG_NORM_TAU = 10.0  # s, time constant of the learned field strength
ACC_AGAIN_REASON = "accelerometer taken again after the gate timeout"
ACC_GATE_REASON = "accelerometer innovation over the gate"
MAG_RESET_REASON = "magnetometer heading reset to a changed field"
MAG_GATE_REASON = "magnetometer heading innovation over the gate"
MAG_DIST_REASON = "magnetic disturbance: the field's norm or dip is off its reference"


@dataclass(frozen=True)
class EkfParams:
    gyro_noise: float = param(4e-4, "rad/s/√Hz", "gyroscope rate noise density, raised above the datasheet's to "
                              "cover scale-factor and misalignment errors", 1e-5, 0.05)
    gyro_bias_walk: float = param(2e-5, "rad/s²/√Hz", "gyro-bias random walk: how fast the bias may change",
                                  0.0, 1e-3)
    gyro_bias_init: float = param(0.02, "rad/s", "initial uncertainty (1σ) of the gyro bias", 0.0, 0.5)
    acc_noise: float = param(0.004, "m/s²/√Hz", "accelerometer noise density", 1e-4, 0.1)
    acc_motion: float = param(0.5, "m/s²", "expected non-gravitational acceleration (1σ)", 0.0, 10.0)
    mag_noise: float = param(0.06, "µT/√Hz", "magnetometer noise density", 1e-4, 1.0)
    mag_disturbance: float = param(5.0, "µT", "expected field disturbance (1σ), soft and hard iron left over",
                                   0.0, 50.0)
    gate_acc: float = param(3.0, "σ", "accelerometer innovation gate (normalised innovation); 0: no gate", 0.0, 20.0)
    gate_mag: float = param(3.0, "σ", "magnetometer heading innovation gate; 0: no gate", 0.0, 20.0)
    acc_timeout: float = param(2.0, "s", "after this long outside the gate, accelerometer updates are taken again",
                               0.0, 60.0)
    mag_timeout: float = param(10.0, "s", "after this long outside the gate, the field is taken as the new north",
                               0.0, 600.0)
    bias_learn_g: float = param(0.05, "g", "the accelerometer corrects the gyro-bias estimate only while |f| is "
                                "within this of 1 g (not in turns or shakes)", 0.0, 1.0)
    bias_learn_rate: float = param(1.0, "rad/s", "... and only while the body turns slower than this (a fast "
                                   "turn's scale-factor error is not bias); 0: no limit", 0.0, 50.0)
    mag_field: float = param(MAG_REF_UT, "µT", "the field strength mag_noise and mag_disturbance refer to: they "
                             "are scaled by the learned field strength over this, so the filter does not depend "
                             "on the magnetometer's unit", 1.0, 1000.0)
    gravity: float = param(GRAVITY, "m/s²", "the specific force magnitude at rest", 9.0, 10.5)
    mag_rejection: bool = param(True, "", "the default filter's magnetic-disturbance check (field norm and dip "
                                "against a learned reference): no heading update while disturbed")
    use_mag: bool = param(True, "", "heading updates from the magnetometer (9-axis); off: 6-axis")
    max_dt: float = param(DEFAULT_MAX_DT, "s", "steps longer than this are not integrated", 0.01, 2.0)


def _skew(x, y, z):
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def _inv3(S):
    """Inverse of a symmetric positive definite 3 × 3 matrix (cofactors; no LAPACK)."""
    a, b, c = S[0, 0], S[0, 1], S[0, 2]
    d, e, f = S[1, 0], S[1, 1], S[1, 2]
    g, h, i = S[2, 0], S[2, 1], S[2, 2]
    A, B, C = e * i - f * h, -(d * i - f * g), d * h - e * g
    det = a * A + b * B + c * C
    return np.array([[A, -(b * i - c * h), b * f - c * e],
                     [B, a * i - c * g, -(a * f - c * d)],
                     [C, -(a * h - b * g), a * e - b * d]]) / det


def ekf_predict(q, bias, P, gyr, dt, gyro_noise, gyro_bias_walk):
    """Time update (seed eq. 7.5, 7.6) over ``dt``; returns (q, P)."""
    wx, wy, wz = gyr[0] - bias[0], gyr[1] - bias[1], gyr[2] - bias[2]
    dq = rot.q_exp(wx * dt, wy * dt, wz * dt)
    q = rot.q_normalized(rot.q_mul(q, dq))
    # Φ = exp(−[ω dt]×) is the transpose of the step's rotation matrix.
    A = np.eye(6)
    A[:3, :3] = rot.q_dcm(dq).T
    A[0, 3] = A[1, 4] = A[2, 5] = -dt
    P = A @ P @ A.T
    qg = gyro_noise * gyro_noise * dt
    qb = gyro_bias_walk * gyro_bias_walk * dt
    for k in range(3):
        P[k, k] += qg
        P[k + 3, k + 3] += qb
    return q, P


def _apply_correction(q, bias, dx):
    q = rot.q_normalized(rot.q_mul(q, rot.q_exp(dx[0], dx[1], dx[2])))
    return q, np.array([bias[0] + dx[3], bias[1] + dx[4], bias[2] + dx[5]])


def ekf_update_acc(q, bias, P, acc, var, gate, learn_bias=True):
    """Gravity-direction update (seed eq. 7.7-7.9), skipped when the normalised innovation exceeds
    ``gate`` (0: never). Returns (q, bias, P, normalised innovation)."""
    n = math.sqrt(acc[0] * acc[0] + acc[1] * acc[1] + acc[2] * acc[2])
    d = rot.q_down_in_body(q)
    ux, uy, uz = -d[0], -d[1], -d[2]  # predicted specific-force direction
    nu = np.array([acc[0] / n - ux, acc[1] / n - uy, acc[2] / n - uz])
    H = np.zeros((3, 6))
    H[:, :3] = _skew(ux, uy, uz)
    PHt = P @ H.T
    S = H @ PHt
    for k in range(3):
        S[k, k] += var
    Si = _inv3(S)
    d = math.sqrt(max(0.0, float(nu @ Si @ nu)))
    if gate > 0.0 and d > gate:
        return q, bias, P, d
    K = PHt @ Si
    if learn_bias:
        P = P - K @ H @ P
    else:
        # The bias is only "considered" (Schmidt): no correction of it, and the Joseph form keeps P
        # right for the suboptimal gain.
        K[3:, :] = 0.0
        IKH = np.eye(6) - K @ H
        P = IKH @ P @ IKH.T + var * (K @ K.T)
    q, bias = _apply_correction(q, bias, K @ nu)
    return q, bias, 0.5 * (P + P.T), d


def ekf_update_heading(q, bias, P, mag, noise_var, gate, learn_bias=True):
    """Magnetometer heading update (seed eq. 7.7-7.9, scalar) with the field's noise variance
    ``noise_var`` in its own units squared, skipped when the normalised innovation exceeds ``gate``
    (0: never). Returns (q, bias, P, normalised innovation); a field with no horizontal part is
    not used (innovation inf)."""
    h = rot.q_to_earth(q, mag)
    hh = h[0] * h[0] + h[1] * h[1]
    if not hh > 1e-12 * (mag[0] * mag[0] + mag[1] * mag[1] + mag[2] * mag[2]):
        return q, bias, P, math.inf
    nu = math.atan2(-h[1], h[0])
    Hr = rot.q_down_in_body(q)  # d(heading)/d(δθ): the DCM's third row
    PHt = P[:, :3] @ Hr
    S = float(Hr @ PHt[:3]) + noise_var / hh
    d = abs(nu) / math.sqrt(S)
    if gate > 0.0 and d > gate:
        return q, bias, P, d
    K = PHt / S
    if learn_bias:
        P = P - np.outer(K, PHt)
    else:
        K[3:] = 0.0  # the bias only considered, as in ekf_update_acc
        H = np.zeros(6)
        H[:3] = Hr
        IKH = np.eye(6) - np.outer(K, H)
        P = IKH @ P @ IKH.T + (noise_var / hh) * np.outer(K, K)
    q, bias = _apply_correction(q, bias, K * nu)
    return q, bias, 0.5 * (P + P.T), d


def ekf_reset_heading(q, P, mag):
    """Turn the estimate about the vertical so the field points to magnetic north, and forget how
    the heading error was correlated with the rest (so a new field is not read as gyro bias)."""
    h = rot.q_to_earth(q, mag)
    nu = math.atan2(-h[1], h[0])
    q = rot.q_normalized(rot.q_mul(np.array([math.cos(0.5 * nu), 0.0, 0.0, math.sin(0.5 * nu)]), q))
    P = P.copy()
    P[:3, 3:] = 0.0
    P[3:, :3] = 0.0
    return q, P


def ekf_forget_tilt(q, P, acc):
    """After too long outside the gate: widen the attitude uncertainty to the accelerometer's
    disagreement and forget its correlation with the bias, so the next update moves the attitude
    (not the bias estimate) to what the accelerometer says."""
    n = math.sqrt(acc[0] * acc[0] + acc[1] * acc[1] + acc[2] * acc[2])
    d = rot.q_down_in_body(q)
    c = -(acc[0] * d[0] + acc[1] * d[1] + acc[2] * d[2]) / n  # cosine of the disagreement
    angle = math.acos(min(1.0, max(-1.0, c)))
    P = P.copy()
    P[:3, 3:] = 0.0
    P[3:, :3] = 0.0
    for k in range(3):
        P[k, k] += angle * angle
    return P


class EkfFilter(CompiledRun, QuaternionStateFilter):
    name = "ekf"
    description = "quaternion extended Kalman filter with gyro-bias states and gated acc/mag updates (seed 7.5-7.9)"
    has_bias = True
    Params = EkfParams
    kernel_reasons = {"R_EKF_ACC_AGAIN": ACC_AGAIN_REASON, "R_EKF_ACC_GATE": ACC_GATE_REASON,
                      "R_EKF_MAG_RESET": MAG_RESET_REASON, "R_EKF_MAG_GATE": MAG_GATE_REASON,
                      "R_EKF_MAG_DIST": MAG_DIST_REASON}

    def _kernel_state(self, K):
        S = np.empty(K.N_STATE_EKF)
        S[0:4] = self.q
        S[K.S_BIAS:K.S_BIAS + 3] = self.bias
        S[K.S_P:K.S_P + 36] = self.P.reshape(36)
        S[K.S_DT_EST] = self.dt_est
        S[K.S_ACC_REJ] = self.acc_rejected_s
        S[K.S_MAG_REJ] = self.mag_rejected_s
        S[K.S_MAG_DIST] = float(self.flags.mag_disturbed)
        S[K.S_MAG_NORM] = self.mag_norm
        S[K.S_EKF_MAG:K.S_EKF_MAG + magcheck.N_STATE] = self.mag_ref
        return S

    def _set_kernel_state(self, K, S) -> None:
        super()._set_kernel_state(K, S)
        self.P = S[K.S_P:K.S_P + 36].reshape(6, 6).copy()
        self.dt_est = float(S[K.S_DT_EST])
        self.acc_rejected_s = float(S[K.S_ACC_REJ])
        self.mag_rejected_s = float(S[K.S_MAG_REJ])
        self.flags.mag_disturbed = bool(S[K.S_MAG_DIST])
        self.mag_norm = float(S[K.S_MAG_NORM])
        self.mag_ref = S[K.S_EKF_MAG:K.S_EKF_MAG + magcheck.N_STATE].copy()

    def _kernel_params(self, K):
        p = self.params
        return np.array([p.gyro_noise, p.gyro_bias_walk, p.acc_noise, p.acc_motion, p.mag_noise, p.mag_disturbance,
                         p.gate_acc, p.gate_mag, p.acc_timeout, p.mag_timeout, p.bias_learn_g, p.gravity,
                         p.bias_learn_rate, p.mag_field, float(p.mag_rejection)], dtype=float)

    def _reset_state(self) -> None:
        super()._reset_state()
        p = self.params
        self.P = np.diag([0.01] * 3 + [p.gyro_bias_init ** 2] * 3)  # 0.1 rad: the tilt compass at rest
        self.dt_est = FALLBACK_DT
        self.acc_rejected_s = 0.0
        self.mag_rejected_s = 0.0
        self.mag_norm = 0.0  # learned field strength, in the magnetometer's units (0: none yet)
        self.mag_ref = np.zeros(magcheck.N_STATE)  # the disturbance check's reference (mag_rejection)

    def state(self) -> dict:
        s = super().state()
        s.update(P=self.P.copy(),
                 attitude_std=np.sqrt(np.diag(self.P)[:3]), bias_std=np.sqrt(np.diag(self.P)[3:]))
        return s

    def _step(self, dt, gyr, acc, mag) -> None:
        p = self.params
        f = self.flags
        if dt > 0.0:
            self.dt_est = dt
            self.q, self.P = ekf_predict(self.q, self.bias, self.P, gyr, dt, p.gyro_noise, p.gyro_bias_walk)
        bandwidth = 0.5 / self.dt_est  # Hz: white noise of density σ has variance σ² · fs/2 per sample
        w = gyr - self.bias
        # the bias is learnt only from slow motion: in a fast turn the gyro's scale-factor error and
        # the accelerometer's motion look like bias (and a clipped gyro is fast by construction)
        slow = p.bias_learn_rate <= 0.0 or float(w @ w) <= p.bias_learn_rate * p.bias_learn_rate
        learn = slow
        if acc is not None:
            g = p.gravity
            dev = math.sqrt(acc[0] * acc[0] + acc[1] * acc[1] + acc[2] * acc[2]) - g
            var = (p.acc_noise * p.acc_noise * bandwidth + p.acc_motion * p.acc_motion + dev * dev) / (g * g)
            gate = p.gate_acc
            if p.gate_acc > 0.0 and self.acc_rejected_s >= p.acc_timeout:
                self.P = ekf_forget_tilt(self.q, self.P, acc)
                self.acc_rejected_s = 0.0
                gate = 0.0
                f.reason = ACC_AGAIN_REASON
            learn = slow and abs(dev) <= p.bias_learn_g * g
            self.q, self.bias, self.P, d = ekf_update_acc(self.q, self.bias, self.P, acc, var, gate, learn)
            self.acc_rejected_s = self._gate_clock(self.acc_rejected_s, d, p.gate_acc, dt)
            if gate > 0.0 and d > gate:
                f.accel_ignored = True
                f.reason = ACC_GATE_REASON
        f.mag_disturbed = False
        if mag is not None:
            # the field's strength, learnt: the noise figures (µT at mag_field) scale with it, so a
            # field in other units (normalised, mG, counts) is weighed the same
            n = math.sqrt(mag[0] * mag[0] + mag[1] * mag[1] + mag[2] * mag[2])
            if self.mag_norm <= 0.0:
                self.mag_norm = n
            scale = self.mag_norm / p.mag_field
            var = (p.mag_noise * p.mag_noise * bandwidth + p.mag_disturbance * p.mag_disturbance) * scale * scale
            if p.mag_rejection and not magcheck.check(self.mag_ref, rot.q_to_earth(self.q, mag), dt):
                d = math.nan  # disturbed: no heading update
                f.mag_ignored = f.mag_disturbed = True
                f.reason = f.reason or MAG_DIST_REASON
            else:
                self.q, self.bias, self.P, d = ekf_update_heading(self.q, self.bias, self.P, mag, var,
                                                                  p.gate_mag, learn)
            self.mag_rejected_s = self._gate_clock(self.mag_rejected_s, d, p.gate_mag, dt)
            if math.isfinite(d) and (p.gate_mag <= 0.0 or d <= p.gate_mag):
                # learnt from fields inside the gate only: a disturbed one is not made more trusted
                self.mag_norm += min(1.0, dt / MAG_NORM_TAU) * (n - self.mag_norm)
            if math.isfinite(d) and p.gate_mag > 0.0 and d > p.gate_mag:
                if self.mag_rejected_s >= p.mag_timeout:
                    # Outside the gate for so long that the field itself has changed: take it as north.
                    self.q, self.P = ekf_reset_heading(self.q, self.P, mag)
                    self.mag_rejected_s = 0.0
                    f.reason = f.reason or MAG_RESET_REASON
                else:
                    f.mag_ignored = True
                    f.mag_disturbed = True
                    f.reason = f.reason or MAG_GATE_REASON
            elif not math.isfinite(d):
                f.mag_ignored = True

    @staticmethod
    def _gate_clock(rejected_s, d, gate, dt):
        """Seconds the sensor has been outside its gate: back to 0 once an innovation is inside it.
        Past the timeout every update is taken (gate 0) until one falls inside the gate again."""
        if gate <= 0.0 or d <= gate:
            return 0.0
        return rejected_s + dt if math.isfinite(d) else rejected_s
