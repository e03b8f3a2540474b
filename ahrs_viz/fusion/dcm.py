"""The seed's DCM filter: the Pololu MinIMU-9 + Arduino AHRS sketch (shared/seed, section 6.4).

Premerlani and Bizard's direction cosine matrix filter with PI drift correction, one function per
routine of the sketch, in our conventions (specific force in, body FRD, earth NED):

- ``Matrix_update``: ``R ← R (I + [Ω dt]×)`` with ``Ω = ω_gyro + Ω_I + Ω_P``;
- ``Normalize``: the orthogonality error of the first two rows is split between them, the third is
  their cross product, and each row is rescaled by the Taylor step ``½ (3 − r·r)``;
- ``Drift_correction``: roll/pitch error ``e_rp = a × R₃`` (``a`` the gravity direction, i.e. minus
  the specific force, in the sketch's accelerometer counts, ``R₃`` the DCM's third row), weighted by
  ``clamp(1 − 2·|1 − |a|/g|, 0, 1)``; yaw error ``e_y = R₃ · (R₁₁ sin ψ_m − R₂₁ cos ψ_m)`` from the
  tilt-compensated compass heading ``ψ_m``; ``Ω_P = Kp e``, ``Ω_I += Ki e``;
- ``Euler_angles``: roll = atan2(R₃₂, R₃₃), pitch = −asin(R₃₁), yaw = atan2(R₂₁, R₁₁).

Two changes from the sketch, both so it runs on any sample rate: the real dt of each sample (the
sketch assumes 20 ms in its gains), and the integral term accumulates ``Ki e · dt / 20 ms`` so the
sketch's Ki means the same at 50 Hz as at 286 Hz. At 50 Hz both reduce to the sketch exactly.

Two more routines of the sketch:

- ``Accel_adjust`` (centripetal correction): a body moving forward at speed ``V`` while turning at
  ``Ω = ω_gyro + Ω_I`` feels ``Ω × (V, 0, 0)`` on top of gravity, so before the drift correction
  ``a_y += V Ω_z`` and ``a_z −= V Ω_y`` (``a`` = −specific force). It needs a speed: give one with
  :meth:`DcmFilter.set_speed` (held until changed; a live GPS, say) or per sample with
  ``run(..., speed=array)`` (the simulator's ``meta["speed"]``, which ``batch.run_filter`` passes
  on). Without a speed (or with ``centripetal`` off) nothing changes.
- the startup gyro offset (the sketch's ``AN_OFFSET``: the mean of 32 readings, 0.64 s, taken at
  power-up on the assumption that the board lies still). Here the still period is detected: the
  samples are taken in blocks of ``still_window`` seconds; the first block whose gyroscope and
  accelerometer spread stay under ``still_gyro_std`` and ``still_acc_std``, whose specific force is
  within 10 % of 1 g and whose mean rate is under ``still_max_offset`` gives the offset, subtracted
  from every later reading (and the integral term restarts from zero, since the offset now carries
  the bias). The sketch's accelerometer offsets are not copied: they assume the board lies level.
  A limit to know: a smooth turn about the vertical slower than ``still_max_offset``, with no
  vibration, looks still to the gyroscope and accelerometer alike (as it does to the sketch).

``run`` is compiled (:func:`ahrs_viz.fusion.kernels.dcm_step`); ``update`` is this module's code.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import rotation as rot
from ..samples import GRAVITY
from .base import DEFAULT_MAX_DT, Filter, param
from .compiled import CompiledRun

SKETCH_DT = 0.02  # s, the sketch's 50 Hz loop
SKETCH_COUNTS_PER_G = 256.0  # the sketch's GRAVITY: accelerometer counts per g


@dataclass(frozen=True)
class DcmParams:
    kp_rollpitch: float = param(0.02, "rad/s per count·rad",
                                "proportional gain on the roll/pitch error; the error is in the sketch's "
                                "accelerometer counts (1 g = 256), so 0.02 pulls at 5.12 rad/s per rad", 0.0, 0.2)
    ki_rollpitch: float = param(0.00002, "rad/s per count·rad per 20 ms",
                                "integral gain on the roll/pitch error (gyro bias), per 20 ms step", 0.0, 0.001)
    kp_yaw: float = param(1.2, "rad/s per rad", "proportional gain on the compass heading error", 0.0, 5.0)
    ki_yaw: float = param(0.00002, "rad/s per rad per 20 ms", "integral gain on the heading error, per 20 ms step",
                          0.0, 0.001)
    gravity: float = param(GRAVITY, "m/s²", "the specific force magnitude that counts as 1 g", 9.0, 10.5)
    centripetal: bool = param(True, "", "Accel_adjust: remove the centripetal acceleration V·Ω when a speed is "
                              "given")
    still_window: float = param(0.64, "s", "block length for the still-period gyro offset (the sketch: 32 × 20 ms); "
                                "0: no offset", 0.0, 5.0)
    still_gyro_std: float = param(0.01, "rad/s", "a still block's largest gyroscope standard deviation", 0.0, 0.1)
    still_acc_std: float = param(0.2, "m/s²", "a still block's largest accelerometer standard deviation", 0.0, 2.0)
    still_max_offset: float = param(0.1, "rad/s", "a still block's largest mean rate (a larger one is motion)",
                                    0.0, 1.0)
    use_mag: bool = param(True, "", "correct the heading with the magnetometer (9-axis); off: 6-axis")
    max_dt: float = param(DEFAULT_MAX_DT, "s", "steps longer than this are not integrated (the sketch: 200 ms)",
                          0.01, 2.0)


STILL_G_TOLERANCE = 0.1  # a still block's mean |f| is within 10 % of 1 g
WEIGHT0_REASON = "accelerometer far from 1 g: weight 0"


def still_block_offset(sums, gravity, gyro_std, acc_std, max_offset):
    """The gyro offset of a finished block, or None when the block was not still.

    ``sums`` is ``[n, Σω (3), Σω² (3), Σf (3), Σf² (3), Σ|f|]`` over the block's samples.
    """
    n = sums[0]
    if n < 2:
        return None
    for k in range(3):
        mg, mf = sums[1 + k] / n, sums[7 + k] / n
        if sums[4 + k] / n - mg * mg > gyro_std * gyro_std or sums[10 + k] / n - mf * mf > acc_std * acc_std:
            return None
    if abs(sums[13] / n - gravity) > STILL_G_TOLERANCE * gravity:
        return None
    off = sums[1:4] / n
    if math.sqrt(off[0] * off[0] + off[1] * off[1] + off[2] * off[2]) > max_offset:
        return None
    return off


class DcmFilter(CompiledRun, Filter):
    name = "dcm"
    description = "the seed's DCM filter with PI drift correction (Pololu MinIMU-9 AHRS sketch)"
    Params = DcmParams
    kernel_reasons = {"R_DCM_WEIGHT0": WEIGHT0_REASON}

    def _reset_state(self) -> None:
        self.R = np.eye(3)
        self.gyro_offset = np.zeros(3)
        self.offset_found = False
        self.still_sums = np.zeros(14)
        self.still_time = 0.0
        self.omega_P = np.zeros(3)
        self.omega_I = np.zeros(3)
        self.accel_weight = 0.0
        self.error_rollpitch = np.zeros(3)
        self.error_yaw = np.zeros(3)
        self.mag_heading = math.nan

    def _set_attitude(self, q: np.ndarray) -> None:
        self.R = rot.quat_to_dcm(q)

    def _attitude(self) -> np.ndarray:
        return rot.dcm_to_quat(self.R)

    def state(self) -> dict:
        s = super().state()
        s.update(
            dcm=self.R.copy(),
            omega_P=self.omega_P.copy(),
            omega_I=self.omega_I.copy(),
            gyro_bias=self.gyro_offset - self.omega_I,  # the offset plus what Ω_I still cancels
            gyro_offset=self.gyro_offset.copy(),
            offset_found=self.offset_found,
            speed=self.speed,
            accel_weight=self.accel_weight,
            error_rollpitch=self.error_rollpitch.copy(),
            error_yaw=self.error_yaw.copy(),
            mag_heading=self.mag_heading,
        )
        return s

    def __init__(self, params=None, **overrides) -> None:
        self.speed = 0.0  # m/s, from outside the filter: kept across resets
        super().__init__(params, **overrides)

    def set_speed(self, speed: float) -> None:
        """Forward speed (m/s) for the centripetal correction, held until changed (0: none)."""
        speed = float(speed)
        self.speed = speed if math.isfinite(speed) else 0.0

    def _kernel_state(self, K):
        S = np.empty(K.N_STATE_DCM)
        S[K.D_R:K.D_R + 9] = self.R.reshape(9)
        S[K.D_OFFSET:K.D_OFFSET + 3] = self.gyro_offset
        S[K.D_FOUND] = float(self.offset_found)
        S[K.D_SUMS:K.D_SUMS + 14] = self.still_sums
        S[K.D_STILL_T] = self.still_time
        S[K.D_OMEGA_P:K.D_OMEGA_P + 3] = self.omega_P
        S[K.D_OMEGA_I:K.D_OMEGA_I + 3] = self.omega_I
        S[K.D_WEIGHT] = self.accel_weight
        S[K.D_ERR_RP:K.D_ERR_RP + 3] = self.error_rollpitch
        S[K.D_ERR_YAW:K.D_ERR_YAW + 3] = self.error_yaw
        S[K.D_MAG_HEADING] = self.mag_heading
        S[K.D_REST] = float(self.flags.rest)
        return S

    def _set_kernel_state(self, K, S) -> None:
        self.R = S[K.D_R:K.D_R + 9].reshape(3, 3).copy()
        self.gyro_offset = S[K.D_OFFSET:K.D_OFFSET + 3].copy()
        self.offset_found = bool(S[K.D_FOUND])
        self.still_sums = S[K.D_SUMS:K.D_SUMS + 14].copy()
        self.still_time = float(S[K.D_STILL_T])
        self.omega_P = S[K.D_OMEGA_P:K.D_OMEGA_P + 3].copy()
        self.omega_I = S[K.D_OMEGA_I:K.D_OMEGA_I + 3].copy()
        self.accel_weight = float(S[K.D_WEIGHT])
        self.error_rollpitch = S[K.D_ERR_RP:K.D_ERR_RP + 3].copy()
        self.error_yaw = S[K.D_ERR_YAW:K.D_ERR_YAW + 3].copy()
        self.mag_heading = float(S[K.D_MAG_HEADING])
        self.flags.rest = bool(S[K.D_REST])

    def _kernel_params(self, K):
        p = self.params
        return np.array([p.kp_rollpitch, p.ki_rollpitch, p.kp_yaw, p.ki_yaw, p.gravity, float(p.centripetal),
                         p.still_window, p.still_gyro_std, p.still_acc_std, p.still_max_offset, self.speed])

    def run(self, t, gyr, acc, mag=None, speed=None) -> np.ndarray:
        """As :meth:`Filter.run`; ``speed`` (N,) m/s, when given, is set before each sample."""
        return super().run(t, gyr, acc, mag, speed)

    def _step(self, dt, gyr, acc, mag) -> None:
        if self.params.still_window > 0.0:
            self._detect_still(dt, gyr, acc)
        gyr = gyr - self.gyro_offset
        if acc is not None and self.params.centripetal and self.speed != 0.0:
            acc = self._accel_adjust(gyr, acc)
        self._matrix_update(gyr, dt)
        self._normalize()
        self._drift_correction(acc, mag, dt)

    def _gravity_for_init(self, gyr, acc):
        # A known speed corrects the very first attitude too.
        if self.params.centripetal and self.speed != 0.0:
            return self._accel_adjust(gyr, acc)
        return acc

    def _detect_still(self, dt, gyr, acc) -> None:
        # Blocks of still_window seconds; a gap or an unusable accelerometer starts a new block. The
        # first still block gives the offset; later ones only set the rest flag (one block late).
        p = self.params
        s = self.still_sums
        if acc is None or dt <= 0.0:
            s[:] = 0.0
            self.still_time = 0.0
            self.flags.rest = False
            return
        s[0] += 1.0
        s[1:4] += gyr
        s[4:7] += gyr * gyr
        s[7:10] += acc
        s[10:13] += acc * acc
        s[13] += math.sqrt(acc[0] * acc[0] + acc[1] * acc[1] + acc[2] * acc[2])
        self.still_time += dt
        if self.still_time < p.still_window:
            return
        off = still_block_offset(s, p.gravity, p.still_gyro_std, p.still_acc_std, p.still_max_offset)
        self.flags.rest = off is not None
        if off is not None and not self.offset_found:
            self.gyro_offset = off
            self.offset_found = True
            self.omega_I = np.zeros(3)  # the offset now carries the bias the integral was learning
        s[:] = 0.0
        self.still_time = 0.0

    def _accel_adjust(self, gyr, acc):
        # sketch Accel_adjust, in specific force (f = −a): f_y −= V Ω_z, f_z += V Ω_y, Ω = ω + Ω_I
        v = self.speed
        return np.array([acc[0], acc[1] - v * (gyr[2] + self.omega_I[2]), acc[2] + v * (gyr[1] + self.omega_I[1])])

    def _matrix_update(self, gyr: np.ndarray, dt: float) -> None:
        # R ← R + R [Ω dt]×  (sketch Matrix_update, OUTPUTMODE 1: corrected rates)
        w = (gyr + self.omega_I + self.omega_P) * dt
        U = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
        self.R = self.R + self.R @ U

    def _normalize(self) -> None:
        # sketch Normalize: split the orthogonality error of rows 1 and 2, rebuild row 3, renormalise
        R = self.R
        error = -0.5 * float(R[0] @ R[1])
        t0 = R[0] + error * R[1]
        t1 = R[1] + error * R[0]
        t2 = np.cross(t0, t1)
        self.R = np.stack([0.5 * (3.0 - t0 @ t0) * t0, 0.5 * (3.0 - t1 @ t1) * t1, 0.5 * (3.0 - t2 @ t2) * t2])

    def _drift_correction(self, acc, mag, dt: float) -> None:
        p = self.params
        R = self.R
        ki_scale = dt / SKETCH_DT
        self.omega_P = np.zeros(3)
        if acc is not None:
            # The sketch's Accel_Vector is minus the specific force, in counts of 1 g = 256.
            a = -acc * (SKETCH_COUNTS_PER_G / p.gravity)
            magnitude = float(np.linalg.norm(acc)) / p.gravity
            self.accel_weight = min(max(1.0 - 2.0 * abs(1.0 - magnitude), 0.0), 1.0)
            self.error_rollpitch = np.cross(a, R[2])
            self.omega_P = self.error_rollpitch * (p.kp_rollpitch * self.accel_weight)
            self.omega_I = self.omega_I + self.error_rollpitch * (p.ki_rollpitch * self.accel_weight * ki_scale)
            if self.accel_weight == 0.0:
                self.flags.accel_ignored = True
                self.flags.reason = WEIGHT0_REASON
        else:
            self.accel_weight = 0.0
            self.error_rollpitch = np.zeros(3)
        if mag is not None:
            roll = math.atan2(R[2, 1], R[2, 2])
            pitch = -math.asin(max(-1.0, min(1.0, R[2, 0])))
            self.mag_heading = float(rot.tilt_compensated_heading(mag, roll, pitch))
            error_course = R[0, 0] * math.sin(self.mag_heading) - R[1, 0] * math.cos(self.mag_heading)
            self.error_yaw = R[2] * error_course
            self.omega_P = self.omega_P + self.error_yaw * p.kp_yaw
            self.omega_I = self.omega_I + self.error_yaw * (p.ki_yaw * ki_scale)
        else:
            self.error_yaw = np.zeros(3)
