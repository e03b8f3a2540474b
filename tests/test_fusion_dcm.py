import numpy as np
import pytest

from ahrs_viz import fusion
from ahrs_viz import rotation as rot

FIELD = np.array([20.0, 1.0, 43.0])  # µT, north, east, down


def static_inputs(q, n=2000, rate=100.0):
    R = rot.quat_to_dcm(q)
    t = np.arange(n) / rate
    acc = np.tile(R.T @ [0, 0, -9.80665], (n, 1))
    mag = np.tile(R.T @ FIELD, (n, 1))
    return t, np.zeros((n, 3)), acc, mag


def angle_deg(p, q):
    return np.rad2deg(rot.quat_angle(rot.quat_multiply(p, rot.quat_conjugate(q))))


def test_static_starts_and_stays_at_the_tilt_compass_attitude():
    q_true = rot.euler_to_quat(0.3, -0.2, 2.5)
    t, gyr, acc, mag = static_inputs(q_true)
    f = fusion.create("dcm")
    q = f.run(t, gyr, acc, mag)
    expected = rot.attitude_from_acc_mag(acc[0], mag[0])
    assert angle_deg(q[0], expected) < 1e-6  # initialised from the first sample, no swing from identity
    assert angle_deg(q[-1], expected) < 0.01


def test_corrects_a_wrong_start_towards_gravity_and_north():
    q_true = rot.euler_to_quat(0.2, 0.1, -1.0)
    t, gyr, acc, mag = static_inputs(q_true, n=3000)
    f = fusion.create("dcm")
    f.reset(rot.euler_to_quat(0.6, -0.3, 0.5))
    q = f.run(t, gyr, acc, mag)
    assert angle_deg(q[0], q_true) > 30
    # The tilt compass sees the declination (1 µT east of 20 north): compare with its answer.
    assert angle_deg(q[-1], rot.attitude_from_acc_mag(acc[0], mag[0])) < 0.5


def test_batch_equals_per_sample_loop():
    rng = np.random.default_rng(3)
    t, gyr, acc, mag = static_inputs(rot.euler_to_quat(0.1, 0.2, 0.3), n=500)
    gyr = gyr + rng.normal(0, 0.2, gyr.shape)
    a = fusion.create("dcm").run(t, gyr, acc, mag)
    f = fusion.create("dcm")
    b = np.array([f.update(t[i], gyr[i], acc[i], mag[i]) for i in range(len(t))])
    assert np.abs(a - b).max() < 1e-9  # the compiled run against the per-sample reference


@pytest.mark.parametrize("bad", [np.nan, np.inf, 0.0])
def test_bad_input_never_gives_nan(bad):
    t, gyr, acc, mag = static_inputs(rot.IDENTITY, n=300)
    gyr[100] = bad if bad != 0.0 else gyr[100]
    acc[120] = bad
    mag[140] = bad
    acc[0] = bad  # no usable first sample: the filter waits
    f = fusion.create("dcm")
    q = f.run(t, gyr, acc, mag)
    assert np.all(np.isfinite(q))
    assert angle_deg(q[-1], rot.attitude_from_acc_mag(acc[1], mag[1])) < 0.05


def test_gap_is_not_integrated_and_time_going_back_restarts():
    t, gyr, acc, mag = static_inputs(rot.IDENTITY, n=200)
    gyr[:] = [0, 0, 1.0]  # 1 rad/s about z, but the accelerometer and compass say still
    f = fusion.create("dcm", kp_yaw=0.0, ki_yaw=0.0)
    q0 = f.update(0.0, gyr[0], acc[0], mag[0])
    f.update(5.0, gyr[0], acc[0], mag[0])  # 5 s gap: over max_dt, not integrated
    assert f.flags.gap
    assert angle_deg(f.quaternion, q0) < 1e-9
    f.update(5.01, gyr[0], acc[0], mag[0])
    assert angle_deg(f.quaternion, q0) == pytest.approx(np.rad2deg(0.01), rel=0.05)
    f.update(1.0, gyr[0], acc[0], mag[0])  # time went back: a new run, re-initialised
    assert angle_deg(f.quaternion, q0) < 1e-6


def test_six_axis_mode_ignores_the_magnetometer():
    t, gyr, acc, mag = static_inputs(rot.euler_to_quat(0.2, 0.1, 1.0), n=100)
    f = fusion.create("dcm", use_mag=False)
    q = f.run(t, gyr, acc, mag)
    assert f.flags.mag_ignored
    assert abs(rot.quat_to_euler(q[-1])[2]) < 1e-6  # heading starts at zero and stays there
    assert np.rad2deg(rot.quat_to_euler(q[-1])[0]) == pytest.approx(np.rad2deg(0.2), abs=1e-3)
