"""Gyro bias from still periods (with its temperature slope), six-position accelerometer calibration,
the guided session a GUI drives, and the Calibration record the pipeline applies."""

import math

import numpy as np
import pytest

from ahrs_viz import rotation as rot
from ahrs_viz.rest import detect_rest, rest_segments
from ahrs_viz.samples import GRAVITY, ImuData, ImuSample
from ahrs_viz.sensors import calibration as cal

RATE = 100.0
GYR_NOISE = 0.003  # rad/s (0.17 °/s RMS)
ACC_NOISE = 0.03  # m/s²
BIAS = np.array([0.02, -0.015, 0.008])  # rad/s
# A MEMS-class slope (the L3GD20 datasheet's ±0.04 (°/s)/°C); Table 1's tactical 2e-4 is below this noise.
SLOPE = np.radians([0.03, -0.02, 0.025])  # rad/s per °C


def still_and_moving(segments, rng, bias_at=lambda T: BIAS, acc_of=lambda i: (0.0, 0.0, -GRAVITY)):
    """Samples for [(seconds, still, temperature), ...]; moving parts turn at ~1 rad/s."""
    t, gyr, acc, temp, truth = [], [], [], [], []
    t0 = 0.0
    for i, (seconds, still, T) in enumerate(segments):
        n = int(seconds * RATE)
        tt = t0 + np.arange(n) / RATE
        w = np.zeros((n, 3)) if still else np.column_stack([np.sin(3 * tt), np.cos(2 * tt), np.sin(tt)])
        a = np.tile(acc_of(i), (n, 1)) + (0 if still else 2.0 * np.column_stack([np.cos(5 * tt)] * 3))
        gyr.append(w + bias_at(T) + rng.normal(scale=GYR_NOISE, size=(n, 3)))
        acc.append(a + rng.normal(scale=ACC_NOISE, size=(n, 3)))
        temp.append(np.full(n, T))
        truth.append(np.full(n, still))
        t.append(tt)
        t0 += seconds
    return (np.concatenate(t), np.vstack(gyr), np.vstack(acc), np.concatenate(temp), np.concatenate(truth))


def test_rest_detection_finds_the_still_periods():
    rng = np.random.default_rng(0)
    t, gyr, acc, _, truth = still_and_moving(
        [(3, True, 25), (4, False, 25), (2, True, 25), (0.5, False, 25), (0.6, True, 25), (3, False, 25)], rng
    )
    rest = detect_rest(t, gyr, acc)
    assert not np.any(rest & ~truth)  # never calls motion rest
    # every still period of at least 1 s is found, up to half a window at its edges; the 0.6 s one is not
    segs = rest_segments(t, rest)
    assert len(segs) == 2
    assert np.mean(rest[truth]) > 0.75
    assert not np.any(rest[(t > 9.5) & (t < 10.1)])


def test_gyro_bias_without_temperature_is_the_mean_at_rest():
    rng = np.random.default_rng(1)
    t, gyr, acc, _, _ = still_and_moving([(2, True, 25), (5, False, 25), (3, True, 25)], rng)
    c = cal.fit_gyro_bias(t, gyr, acc)
    assert np.allclose(c.bias, BIAS, atol=4 * GYR_NOISE / math.sqrt(c.rest_s * RATE))  # 4 σ of the mean
    assert not c.has_temp_model and 3.0 < c.rest_s < 5.0
    assert np.allclose(c.apply(gyr[:10]), gyr[:10] - np.array(c.bias))


def test_gyro_temperature_model_recovers_a_known_slope():
    rng = np.random.default_rng(2)
    temps = np.linspace(10, 45, 8)
    segments = []
    for T in temps:
        segments += [(2.0, True, T), (1.0, False, T)]
    t, gyr, acc, temp, _ = still_and_moving(segments, rng, bias_at=lambda T: BIAS + SLOPE * (T - 25.0))
    c = cal.fit_gyro_bias(t, gyr, acc, temp, temp_ref_c=25.0)
    assert c.has_temp_model and c.temp_ref_c == 25.0 and c.temp_span_c == pytest.approx(35.0)
    assert np.allclose(c.temp_coeff, SLOPE, rtol=0.05)
    assert np.allclose(c.bias, BIAS, atol=2e-4)
    # applied at any temperature the bias is gone; a constant bias would leave up to 0.7 °/s
    for T in (5.0, 25.0, 50.0):
        assert np.all(np.abs(c.bias_at(T) - (BIAS + SLOPE * (T - 25.0))) < 5e-4)
    assert np.allclose(c.bias_at(np.nan), c.bias)


def test_too_little_temperature_span_gives_a_bias_only():
    rng = np.random.default_rng(3)
    t, gyr, acc, temp, _ = still_and_moving([(2, True, 25.0), (1, False, 25.3), (2, True, 25.6)], rng)
    c = cal.fit_gyro_bias(t, gyr, acc, temp)
    assert not c.has_temp_model and c.temp_ref_c == pytest.approx(25.3, abs=0.05)


def test_no_still_period_is_refused_with_what_to_do():
    rng = np.random.default_rng(4)
    t, gyr, acc, _, _ = still_and_moving([(5, False, 25)], rng)
    with pytest.raises(cal.CalibrationError, match="leave the device untouched"):
        cal.fit_gyro_bias(t, gyr, acc)


# --------------------------------------------------------------------------- accelerometer

ACC_BIAS = np.array([0.25, -0.18, 0.32])  # m/s²
ACC_GAIN = np.array([1.02, 0.985, 1.01])  # the sensor's gains: raw = gain ⊙ true + bias


def pose_samples(rng, tilt_deg=4.0, n=200):
    """Each of the six poses, held a few degrees off its axis, as raw accelerometer samples."""
    out = {}
    for p in cal.POSES:
        tilt = rot.quat_from_axis_angle(rng.normal(size=3), math.radians(tilt_deg))
        true = GRAVITY * rot.quat_rotate(tilt, p.direction)
        out[p.name] = ACC_GAIN * true + ACC_BIAS + rng.normal(scale=ACC_NOISE, size=(n, 3))
    return out


def test_six_position_recovers_bias_and_scale():
    c = cal.fit_six_position(pose_samples(np.random.default_rng(5)))
    assert np.allclose(c.bias, ACC_BIAS, atol=0.01)
    assert np.allclose(c.scale, 1.0 / ACC_GAIN, atol=1e-3)
    assert 0.5 * ACC_NOISE < c.residual < 2 * ACC_NOISE and c.poses == 6  # the noise is all that is left
    level = ACC_GAIN * np.array([0, 0, -GRAVITY]) + ACC_BIAS
    assert np.allclose(c.apply(level), [0, 0, -GRAVITY], atol=0.02)


def test_six_position_takes_the_poses_in_any_order_and_names_what_is_missing():
    poses = pose_samples(np.random.default_rng(6))
    shuffled = [poses[k] for k in reversed(list(poses))]
    assert np.allclose(cal.fit_six_position(shuffled).bias, ACC_BIAS, atol=0.01)
    del poses["nose down"]
    with pytest.raises(cal.CalibrationError, match="missing pose.*nose down"):
        cal.fit_six_position(poses)


def test_six_position_refuses_a_pose_that_was_not_still():
    poses = pose_samples(np.random.default_rng(7))
    poses["level"] = poses["level"] + np.random.default_rng(0).normal(scale=1.0, size=poses["level"].shape)
    with pytest.raises(cal.CalibrationError, match="level: the device was not still"):
        cal.fit_six_position(poses)


def test_accel_calibration_from_a_recording_of_the_six_poses():
    rng = np.random.default_rng(8)
    dirs = [ACC_GAIN * GRAVITY * np.array(p.direction) + ACC_BIAS for p in cal.POSES]
    segments = []
    for _ in cal.POSES:
        segments += [(2.0, True, 25.0), (1.5, False, 25.0)]
    t, gyr, acc, _, _ = still_and_moving(segments, rng, acc_of=lambda i: dirs[i // 2] if i % 2 == 0 else dirs[0])
    c = cal.fit_accel_from_rest(t, gyr, acc)
    assert np.allclose(c.bias, ACC_BIAS, atol=0.01)
    assert np.allclose(c.scale, 1.0 / ACC_GAIN, atol=1e-3)


def test_guided_session_walks_through_the_six_poses():
    rng = np.random.default_rng(9)
    raw = pose_samples(rng, n=150)
    s = cal.SixPositionSession()
    assert s.next_pose().name == "level" and not s.status.ready
    t = 0.0
    # moving: not still, no capture
    for i in range(50):
        st = s.feed(t, rng.normal(scale=0.5, size=3), raw["level"][i] + rng.normal(scale=2.0, size=3))
        t += 0.01
    assert not st.still
    with pytest.raises(cal.CalibrationError, match="hold the device still"):
        s.capture()
    for name in ("level", "nose up"):
        for a in raw[name]:
            st = s.feed(t, BIAS + rng.normal(scale=GYR_NOISE, size=3), a)
            t += 0.01
        assert st.still and st.pose.name == name and st.new and st.ready
        assert s.capture().name == name
    assert s.status.captured == ("level", "nose up") and not s.status.ready
    with pytest.raises(cal.CalibrationError, match="already captured"):
        s.capture()  # the same pose again is not new
    assert s.next_pose().name == "upside down" and "upside down" in s.status.message
    with pytest.raises(cal.CalibrationError, match="missing"):
        s.result()
    # the rest with auto capture
    s.auto = True
    for name in ("upside down", "nose down", "right side down", "left side down"):
        for a in raw[name]:
            s.feed(t, BIAS + rng.normal(scale=GYR_NOISE, size=3), a)
            t += 0.01
    assert s.done and s.next_pose() is None
    c = s.result()
    assert np.allclose(c.bias, ACC_BIAS, atol=0.02) and np.allclose(c.scale, 1.0 / ACC_GAIN, atol=2e-3)


# --------------------------------------------------------------------------- the record


def full_calibration():
    S = np.array([[1.05, 0.02, 0.0], [0.02, 0.97, -0.01], [0.0, -0.01, 0.98]])
    return cal.Calibration(
        mag=cal.MagCalibration((5.0, -3.0, 8.0), S / np.cbrt(np.linalg.det(S)), 47.0, 0.3, 0.9, "ellipsoid", 1000),
        gyro=cal.GyroCalibration(tuple(BIAS), tuple(SLOPE), 25.0, 10.0, 30.0),
        accel=cal.AccelCalibration(tuple(ACC_BIAS), tuple(1 / ACC_GAIN), 0.01, 6),
    )


def test_apply_and_apply_data_agree_and_leave_the_input_alone():
    rng = np.random.default_rng(10)
    n = 50
    data = ImuData(
        t=np.arange(n) / RATE,
        gyr=rng.normal(size=(n, 3)),
        acc=rng.normal(size=(n, 3)),
        mag=rng.normal(size=(n, 3)) * 40,
        temp=np.where(np.arange(n) % 7 == 0, np.nan, 30.0),
    )
    before = data.gyr.copy()
    c = full_calibration()
    out = c.apply_data(data)
    assert np.array_equal(data.gyr, before) and "calibration" not in data.meta
    assert out.meta["calibration"] == ["mag ellipsoid", "gyro bias+temp", "accel 6-position"]
    for i in range(n):
        s = c.apply(data.sample(i))
        assert np.allclose(s.gyr, out.gyr[i]) and np.allclose(s.acc, out.acc[i]) and np.allclose(s.mag, out.mag[i])
    assert np.allclose(out.gyr[0], data.gyr[0] - BIAS)  # no temperature: the reference bias
    # a sample without magnetometer or gyro keeps them None
    s = c.apply(ImuSample(0.0, None, np.zeros(3)))
    assert s.gyr is None and s.mag is None
    assert not cal.Calibration() and cal.Calibration().apply_data(data).meta["calibration"] == []


def test_profile_round_trip_and_errors_that_name_the_key():
    import yaml

    c = full_calibration()
    text = yaml.safe_dump(c.to_profile())
    back = cal.Calibration.from_profile(yaml.safe_load(text), "p.yaml")
    x = np.array([[10.0, -20.0, 30.0]])
    assert np.allclose(back.mag.apply(x), c.mag.apply(x), rtol=1e-6)
    assert np.allclose(back.gyro.bias_at(40.0), c.gyro.bias_at(40.0), rtol=1e-6)
    assert np.allclose(back.accel.apply(x), c.accel.apply(x), rtol=1e-6)
    assert cal.Calibration.from_profile({"magnetometer": {"gain": 1100}}, "p.yaml").mag is None
    with pytest.raises(cal.CalibrationError, match=r"p.yaml: magnetometer.hard_iron: expected three"):
        cal.Calibration.from_profile({"magnetometer": {"hard_iron": [1, 2]}}, "p.yaml")
    with pytest.raises(cal.CalibrationError, match=r"p.yaml: magnetometer.soft_iron: .*singular"):
        cal.Calibration.from_profile({"magnetometer": {"soft_iron": [[1, 0, 0], [0, 1, 0], [0, 0, 0]]}}, "p.yaml")
    with pytest.raises(cal.CalibrationError, match=r"p.yaml: gyroscope.temp_ref_c: expected a number"):
        cal.Calibration.from_profile({"gyroscope": {"bias": [0, 0, 0], "temp_ref_c": "warm"}}, "p.yaml")
    with pytest.raises(cal.CalibrationError, match=r"p.yaml: accelerometer.scale: every factor must be positive"):
        cal.Calibration.from_profile({"accelerometer": {"scale": [1, 0, 1]}}, "p.yaml")


def test_update_profile_keeps_other_keys_and_replaces_atomically(tmp_path):
    import yaml

    from ahrs_viz.sensors.calibration_store import load_calibration, update_profile

    p = tmp_path / "dev.yaml"
    assert update_profile(p, full_calibration().to_profile()) is None  # created
    update_profile(p, {"gyroscope": {"bias": [1e-3, 0.0, 0.0]}})
    data = yaml.safe_load(p.read_text())
    assert data["gyroscope"]["bias"] == [1e-3, 0.0, 0.0] and data["gyroscope"]["temp_ref_c"] == 25.0
    assert load_calibration(p).active() == ["mag ellipsoid", "gyro bias+temp", "accel 6-position"]
    assert [f.name for f in tmp_path.iterdir()] == ["dev.yaml"]  # no temporary or backup files left


def test_cli_gyro_and_accel_write_their_sections(tmp_path):
    import yaml

    from ahrs_viz import cli
    from ahrs_viz.formats.plain_csv import write_csv

    rng = np.random.default_rng(11)
    segments = []
    for T in np.linspace(15, 40, 6):
        segments += [(2.0, True, T), (1.0, False, T)]
    t, gyr, acc, temp, _ = still_and_moving(segments, rng, bias_at=lambda T: BIAS + SLOPE * (T - 25.0))
    f = tmp_path / "warmup.csv"
    write_csv(f, ImuData(t=t, gyr=gyr, acc=acc, temp=temp))
    p = tmp_path / "dev.yaml"
    assert cli.main(["calibrate", "gyro", str(f), "-o", str(p), "--temp-ref", "25"]) == 0
    g = yaml.safe_load(p.read_text())["gyroscope"]
    assert np.allclose(g["temp_coeff"], SLOPE, rtol=0.05) and g["temp_ref_c"] == 25.0
    # the same file has no six poses: refused, the profile keeps its gyro section
    assert cli.main(["calibrate", "accel", str(f), "-o", str(p)]) == 1
    assert "gyroscope" in yaml.safe_load(p.read_text())
    assert cli.main(["calibrate", "gyro", str(f), "--window", "0"]) == 1
