"""Mahony's explicit complementary filter with an integral gyro-bias estimate.

R. Mahony, T. Hamel, J.-M. Pflimlin, "Nonlinear complementary filters on the special orthogonal
group", IEEE Trans. Automatic Control 53(5), 2008 (the "explicit complementary filter", eq. 32 on
SO(3), here in its quaternion form). Per step, with unit measured directions and their
predictions from the current attitude (both in body axes):

- gravity: measured ``a = −f/|f|``, predicted ``v = Rᵀ (0, 0, 1)`` (down, NED);
- field, heading only: the heading error ``δψ = atan2(−h_y, h_x)`` of the field ``h = R m`` in the
  earth frame (0 when its horizontal part points to magnetic north), applied about the earth's
  vertical ``v`` — as the seed's DCM does with its compass, and unlike the paper's full vector
  term, which at a magnetic inclination of 60-70° (central Europe) puts most of a field
  disturbance into roll and pitch;
- error ``e = a × v + k_m δψ v`` — the paper's ``ω_mes``;
- integral (bias) term ``b̂ ← b̂ − k_I e dt`` (clamped; frozen while ``|f|`` is more than
  ``bias_learn_g`` off 1 g, so a turn or a shake does not wind it up), corrected rate
  ``ω + k_P e − b̂``;
- ``q ← q ⊗ exp(½ (ω + k_P e − b̂) dt)``, normalised.

With ``mag_rejection`` (on by default) the field first passes the default filter's disturbance
check (:mod:`.magcheck`: norm and dip against a learned reference); a disturbed one gives no
heading term (``flags.mag_disturbed``).

It is the quaternion cousin of the seed's DCM filter (same PI structure), with gains in plain
rad/s instead of accelerometer counts. The gyro-bias estimate is ``b̂``.

``run`` is compiled (:func:`ahrs_viz.fusion.kernels.mahony_step`); ``update`` is this module's code.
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


@dataclass(frozen=True)
class MahonyParams:
    kp: float = param(0.5, "rad/s per unit error", "proportional gain: how fast the attitude is pulled towards "
                      "gravity and north (time constant ≈ 1/kp)", 0.0, 10.0)
    ki: float = param(0.005, "rad/s² per unit error", "integral gain: how fast the gyro-bias estimate adapts "
                      "(0: no bias estimate)", 0.0, 1.0)
    k_mag: float = param(1.0, "", "weight of the magnetometer's heading error relative to the accelerometer's "
                         "tilt error", 0.0, 5.0)
    bias_learn_g: float = param(0.05, "g", "the bias integrates only while |f| is within this of 1 g (anti-windup "
                                "in turns and shakes)", 0.0, 1.0)
    gravity: float = param(GRAVITY, "m/s²", "the specific force magnitude at rest", 9.0, 10.5)
    bias_max: float = param(0.1, "rad/s", "clamp of the gyro-bias estimate (anti-windup)", 0.0, 1.0)
    mag_rejection: bool = param(True, "", "the default filter's magnetic-disturbance check (field norm and dip "
                                "against a learned reference): no heading correction while disturbed")
    use_mag: bool = param(True, "", "correct the heading with the magnetometer (9-axis); off: 6-axis")
    max_dt: float = param(DEFAULT_MAX_DT, "s", "steps longer than this are not integrated", 0.01, 2.0)


def mahony_error(q, acc, mag, k_mag):
    """The correction direction for one sample: ``a × v (+ k_mag · δψ · v)``; acc/mag may be None."""
    ex = ey = ez = 0.0
    v = rot.q_down_in_body(q)
    if acc is not None:
        n = math.sqrt(acc[0] * acc[0] + acc[1] * acc[1] + acc[2] * acc[2])
        ax, ay, az = -acc[0] / n, -acc[1] / n, -acc[2] / n
        ex += ay * v[2] - az * v[1]
        ey += az * v[0] - ax * v[2]
        ez += ax * v[1] - ay * v[0]
    if mag is not None:
        h = rot.q_to_earth(q, mag)
        if h[0] * h[0] + h[1] * h[1] > 0.0:
            # heading error: the field's horizontal part should point north; turn about the vertical
            dpsi = k_mag * math.atan2(-h[1], h[0])
            ex += dpsi * v[0]
            ey += dpsi * v[1]
            ez += dpsi * v[2]
    return ex, ey, ez


def mahony_step(q, bias, gyr, acc, mag, dt, kp, ki, k_mag, bias_max):
    """One step of the explicit complementary filter; returns the new (q, bias)."""
    ex, ey, ez = mahony_error(q, acc, mag, k_mag)
    if ki > 0.0 and dt > 0.0:
        lim = bias_max
        bias = np.array([min(lim, max(-lim, bias[0] - ki * ex * dt)),
                         min(lim, max(-lim, bias[1] - ki * ey * dt)),
                         min(lim, max(-lim, bias[2] - ki * ez * dt))])
    if dt > 0.0:
        q = rot.q_integrate(q, gyr[0] - bias[0] + kp * ex, gyr[1] - bias[1] + kp * ey,
                            gyr[2] - bias[2] + kp * ez, dt)
    return q, bias


class MahonyFilter(CompiledRun, QuaternionStateFilter):
    name = "mahony"
    description = "Mahony's explicit complementary filter (2008): PI correction with a gyro-bias estimate"
    has_bias = True
    Params = MahonyParams

    def _kernel_params(self, K):
        p = self.params
        return np.array([p.kp, p.ki, p.k_mag, p.bias_learn_g, p.gravity, p.bias_max, float(p.mag_rejection)], dtype=float)

    def _kernel_state(self, K):
        S = np.zeros(K.N_STATE_MAHONY)
        S[0:4] = self.q
        S[K.S_BIAS:K.S_BIAS + 3] = self.bias
        S[K.S_MAHONY_MAG:K.S_MAHONY_MAG + magcheck.N_STATE] = self.mag_ref
        S[K.S_MAHONY_DIST] = float(self.flags.mag_disturbed)
        return S

    def _set_kernel_state(self, K, S) -> None:
        super()._set_kernel_state(K, S)
        self.mag_ref = S[K.S_MAHONY_MAG:K.S_MAHONY_MAG + magcheck.N_STATE].copy()
        self.flags.mag_disturbed = bool(S[K.S_MAHONY_DIST])

    def _reset_state(self) -> None:
        super()._reset_state()
        self.mag_ref = np.zeros(magcheck.N_STATE)  # the disturbance check's reference (mag_rejection)

    def _step(self, dt, gyr, acc, mag) -> None:
        p = self.params
        ki = p.ki
        if acc is not None:
            n = math.sqrt(acc[0] * acc[0] + acc[1] * acc[1] + acc[2] * acc[2])
            if abs(n - p.gravity) > p.bias_learn_g * p.gravity:
                ki = 0.0  # a sustained acceleration is not gyro bias
        self.flags.mag_disturbed = False
        if mag is not None and p.mag_rejection and not magcheck.check(self.mag_ref, rot.q_to_earth(self.q, mag), dt):
            mag = None  # disturbed: the heading follows the gyro
            self.flags.mag_ignored = self.flags.mag_disturbed = True
        self.q, self.bias = mahony_step(self.q, self.bias, gyr, acc, mag, dt, p.kp, ki, p.k_mag, p.bias_max)
