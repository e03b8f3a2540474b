"""The ``decoupled`` filter (the default): inclination and heading corrected separately, after
D. Laidig and T. Seel, "VQF: Highly Accurate IMU Orientation Estimation with Bias Estimation and
Magnetic Disturbance Rejection", Information Fusion 91 (2023) 187-204 ([VQF]), rewritten for NED, real
dt and this project's input rules, with additions of ours. Its idea, equations, parameters and the
compiled and plain paths: docs/default-filter.md. The arithmetic is :mod:`.decoupled_kernel`;
:class:`DecoupledReference` runs it as plain Python, the reference the tests hold the compiled paths to.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base import DEFAULT_MAX_DT, Filter, Flags, param
from .compiled import KernelFilter


@dataclass
class DecoupledFlags(Flags):
    rest: bool = False  # the sensor is at rest (the gyro bias is being measured)
    mag_disturbed: bool = False  # the field differs from the learned reference: heading from the gyro alone
    gyro_saturated: bool = False  # the last gyro sample was clipped (an axis at its limit)


@dataclass(frozen=True)
class DecoupledParams:
    tau_acc: float = param(
        3.0,
        "s",
        "time constant of the specific-force low-pass in the almost-inertial frame: "
        "longer trusts the gyro more and rejects longer accelerations",
        0.2,
        20.0,
    )
    tau_mag: float = param(9.0, "s", "time constant of the heading correction from the magnetometer", 0.5, 60.0)
    rest_th_gyr: float = param(2.0, "°/s", "rest: largest deviation of the gyro from its low-passed value", 0.1, 10.0)
    rest_th_acc: float = param(
        0.5, "m/s²", "rest: largest deviation of the specific force from its low-passed value", 0.05, 3.0
    )
    rest_min_t: float = param(1.5, "s", "rest: how long the thresholds must hold", 0.2, 10.0)
    rest_tau: float = param(0.5, "s", "rest: time constant of the low-passes the deviations are taken from", 0.05, 5.0)
    bias_sigma_init: float = param(0.5, "°/s", "gyro bias: initial uncertainty (and its ceiling)", 0.01, 5.0)
    bias_forgetting_time: float = param(
        10.0,
        "s",
        "gyro bias: time in which its uncertainty grows by 0.1 °/s (how fast the bias may wander)",
        5.0,
        10000.0,
    )
    bias_clip: float = param(
        2.0, "°/s", "gyro bias: largest bias expected; larger steady rates are not rest", 0.1, 20.0
    )
    bias_sigma_motion: float = param(
        0.1, "°/s", "gyro bias: converged uncertainty from motion (0: no motion estimate)", 0.0, 1.0
    )
    bias_sigma_rest: float = param(
        0.03, "°/s", "gyro bias: converged uncertainty at rest (0: no rest detection)", 0.0, 1.0
    )
    mag_rejection: bool = param(True, "", "detect magnetic disturbances (norm, dip) and ignore the field meanwhile")
    mag_norm_th: float = param(0.1, "", "disturbed when the field norm is off its reference by this share", 0.01, 1.0)
    mag_dip_th: float = param(7.0, "°", "disturbed when the dip angle is off its reference by this much", 1.0, 45.0)
    mag_new_time: float = param(
        20.0,
        "s",
        "a different homogeneous field becomes the reference after this long (counted while turning)",
        1.0,
        300.0,
    )
    mag_new_first_time: float = param(5.0, "s", "the same, for the first reference", 0.5, 60.0)
    mag_new_min_gyr: float = param(
        20.0, "°/s", "turning rate from which time counts towards a new reference", 0.0, 200.0
    )
    mag_first_at_rest: bool = param(True, "", "ours: the first reference may be learned at rest")
    mag_min_undisturbed_time: float = param(
        0.5, "s", "time within the thresholds before the field is trusted again", 0.0, 10.0
    )
    mag_max_rejection_time: float = param(
        60.0, "s", "longest full rejection; after it, corrections resume slowed by mag_rejection_factor", 0.0, 600.0
    )
    mag_rejection_factor: float = param(
        2.0,
        "",
        "slow-down of corrections after the longest rejection; also the "
        "rate at which undisturbed time earns rejection time back",
        1.0,
        10.0,
    )
    mag_current_tau: float = param(0.05, "s", "time constant of the low-pass on the field's norm and dip", 0.0, 1.0)
    mag_ref_tau: float = param(
        20.0, "s", "time constant with which the reference follows an undisturbed field", 1.0, 300.0
    )
    mag_gate: float = param(
        0.0, "°", "ours: heading disagreement beyond which the field counts as disturbed (0: off)", 0.0, 90.0
    )
    mag_soft: bool = param(
        False, "", "ours: trust a field less the closer its norm, dip and heading come to the thresholds"
    )
    mag_prior_norm: float = param(
        0.0,
        "µT",
        "ours: the expected field's strength (the World Magnetic Model's "
        "at the configured place), the reference from the start; 0: learn it",
        0.0,
        100.0,
    )
    mag_prior_dip: float = param(
        0.0, "°", "ours: the expected field's dip (inclination), with mag_prior_norm", -90.0, 90.0
    )
    gyro_range: float = param(
        0.0,
        "°/s",
        "ours: the gyroscope's full scale; a sample at it is clipped (0: unknown, "
        "clipping is found as a flat run at the largest rate seen)",
        0.0,
        1e5,
    )
    sat_recovery_time: float = param(
        4.0,
        "s",
        "ours: after a clipped gyro sample, this long the bias is not "
        "estimated and the inclination re-acquires with sat_tau; 0: no clip "
        "handling (no detection, no hidden turn put back)",
        0.0,
        30.0,
    )
    sat_tau: float = param(
        1.0,
        "s",
        "ours: time constant of the specific-force low-pass while re-acquiring the "
        "inclination after a clip (tau_acc otherwise)",
        0.05,
        10.0,
    )
    use_mag: bool = param(True, "", "correct the heading with the magnetometer (9-axis); off: 6-axis")
    max_dt: float = param(DEFAULT_MAX_DT, "s", "steps longer than this are not integrated", 0.01, 2.0)


class DecoupledFilter(KernelFilter):
    name = "decoupled"
    description = (
        "VQF-style filter: inclination from the specific force low-passed in an almost-inertial frame, "
        "separate heading, gyro bias at rest and in motion, magnetic disturbance rejection"
    )
    Params = DecoupledParams
    takes_speed = True
    kernel_module = "decoupled_kernel"
    state_dtype = "DECOUPLED_STATE"
    params_dtype = "DECOUPLED_PARAMS"
    derived_params = ("bias_var_init", "rest_th_gyr_sq", "rest_th_acc_sq", "mag_new_min_gyr_sq")
    flags: DecoupledFlags  # (reset() makes them: the base flags and the clipped gyro)

    def _params(self):
        P = super()._params()
        p = P[0]  # squares the per-sample code compares with, once per parameter change
        p.bias_var_init = p.bias_sigma_init**2
        p.rest_th_gyr_sq = p.rest_th_gyr**2
        p.rest_th_acc_sq = p.rest_th_acc**2
        p.mag_new_min_gyr_sq = p.mag_new_min_gyr**2
        return P

    def _init_state(self, S) -> None:
        self._K.reset_state(S, self._P)

    def _gravity_for_init(self, gyr, acc):
        if self.speed != 0.0:  # a known speed corrects the very first attitude too (gyro bias unknown yet)
            v = self.speed
            return np.array([acc[0], acc[1] - v * gyr[2], acc[2] + v * gyr[1]])
        return acc

    def reset(self, q0=None) -> None:
        super().reset(q0)
        self.flags = DecoupledFlags(**self.flags.as_dict())

    def _set_attitude(self, q: np.ndarray) -> None:
        self._K.set_attitude(self._arrays(self._K)[0], float(q[0]), float(q[1]), float(q[2]), float(q[3]))

    def _state_flags(self, K) -> None:
        s = self._plain_records[0][0]  # quick fields (np.record's own cost a microsecond each)
        self.flags.rest = bool(s.rest > 0.0)
        self.flags.mag_disturbed = bool(s.mag_dist > 0.0) and bool(self.params.use_mag)
        self.flags.gyro_saturated = bool(s.sat > 0.0)

    def state(self) -> dict:
        s = self.S[0]
        out = super().state()
        out.update(
            gyro_bias=s.bias.copy(),
            gyro_bias_sigma=np.sqrt(np.diag(s.bias_P)).copy(),
            rest=bool(s.rest > 0.0),
            mag_disturbed=bool(s.mag_dist > 0.0),
            heading_offset=float(s.delta),
            mag_disagreement=float(s.mag_e),
            mag_ref_norm=float(s.ref_norm),
            mag_ref_dip=float(s.ref_dip),
            mag_reject_time=float(s.reject_t),
            mag_disturbed_samples=int(s.dist_samples),
            gyro_saturated=bool(s.sat > 0.0),
            gyro_saturated_samples=int(s.sat_samples),
            since_saturated=float(s.sat_t),
            gyro_hidden_turns_measured=int(s.sat_fits),
        )
        return out


class DecoupledReference(DecoupledFilter):
    """The same filter executed as plain Python, sample by sample (the reference; not registered)."""

    plain = True

    def run(self, t, gyr, acc, mag=None, speed=None) -> np.ndarray:
        return Filter.run(self, t, gyr, acc, mag, speed)
