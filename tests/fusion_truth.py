"""Known-truth inputs for the filter tests, made with rotation.py (no simulator needed).

Each maker returns ``(t, gyr, acc, mag, q_true)``: ideal sensors (specific force and field rotated
into the body by the true attitude) unless the test adds noise or bias.
"""

import numpy as np

from ahrs_viz import rotation as rot

G = 9.80665
FIELD_NED = np.array([18.0, 0.0, 45.0])  # µT: north and down (inclination ≈ 68°, no declination)


def sensors_from_truth(q_true, gyr, t, lin_acc_body=None):
    R = rot.quat_to_dcm(q_true)
    Rt = np.swapaxes(R, -1, -2)
    acc = Rt @ np.array([0.0, 0.0, -G])
    if lin_acc_body is not None:
        acc = acc + lin_acc_body
    mag = Rt @ FIELD_NED
    return t, gyr, acc, mag, q_true


def static(q, seconds=20.0, rate=100.0):
    n = int(seconds * rate)
    t = np.arange(n) / rate
    qs = np.tile(q, (n, 1))
    return sensors_from_truth(qs, np.zeros((n, 3)), t)


def constant_rotation(q0, omega, seconds=10.0, rate=100.0):
    """Rotation at a constant body rate ω from q0: truth ``q0 ⊗ exp(ω t / 2)``."""
    n = int(round(seconds * rate)) + 1
    t = np.arange(n) / rate
    omega = np.asarray(omega, dtype=float)
    qs = rot.quat_multiply(q0, rot.quat_from_rotation_vector(t[:, None] * omega))
    return sensors_from_truth(qs, np.tile(omega, (n, 1)), t)


def coning(half_angle, cone_rate, seconds=20.0, rate=100.0, heading=0.3):
    """Classic coning: ``q(t) = [cos β/2, sin β/2 cos Ωt, sin β/2 sin Ωt, 0]`` (after a fixed heading),
    whose body rate is ``(−Ω sin β sin Ωt, Ω sin β cos Ωt, −2Ω sin² β/2)`` (from ω = 2 q* ⊗ q̇).
    The gyroscope samples that rate at each instant, so integrating it meets the coning error."""
    n = int(seconds * rate)
    t = np.arange(n) / rate
    b, w = half_angle, cone_rate
    c, s = np.cos(b / 2), np.sin(b / 2)
    q_cone = np.stack([np.full(n, c), s * np.cos(w * t), s * np.sin(w * t), np.zeros(n)], axis=-1)
    qs = rot.quat_multiply(rot.euler_to_quat(0.0, 0.0, heading), q_cone)
    gyr = np.stack([-w * np.sin(b) * np.sin(w * t), w * np.sin(b) * np.cos(w * t), np.full(n, -2 * w * s * s)], axis=-1)
    return sensors_from_truth(qs, gyr, t)


def error_deg(q, q_true):
    return np.rad2deg(rot.quat_angle(rot.quat_multiply(q, rot.quat_conjugate(q_true))))
