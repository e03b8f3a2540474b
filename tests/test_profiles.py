"""Device profiles: the shipped ones load, a user's file overlays one, and mistakes are named."""

import json

import numpy as np
import pytest

from ahrs_viz import rotation as rot
from ahrs_viz.config import ConfigError
from ahrs_viz.samples import ImuSample
from ahrs_viz.sensors import profiles
from ahrs_viz.sensors.device import CalibrationStage


def test_shipped_profiles_load_with_their_sensors_and_the_seed_constants():
    assert set(profiles.shipped_names()) >= {"minimu9-v2", "minimu9-v3", "minimu9-v5", "razor"}
    for name in profiles.shipped_names():
        p = profiles.shipped_profile(name)
        assert p.name == name and p.baud in (57600, 115200)
        assert profiles.profile_from_dict(json.loads(json.dumps(p.to_dict()))) == p  # as a recording stores it
    v2 = profiles.shipped_profile("minimu9-v2")
    assert "L3GD20" in v2.description and "LSM303DLHC" in v2.description
    assert "LSM6DS33" in profiles.shipped_profile("minimu9-v5").description
    assert v2.magnetometer.min == (-421, -639, -238) and v2.magnetometer.max == (424, 295, 472)
    assert v2.sensor_sign == (1, 1, 1, -1, -1, -1, 1, 1, 1) and v2.gyroscope.gain_dps == 0.07
    # LSM303DLHC at the sketch's ±8 g, normal mode: 4 mg per count; its magnetometer's z gain is 980 LSB/gauss
    assert v2.accelerometer.counts_per_g == 250 and v2.magnetometer.gain_z_ut == pytest.approx(100 / 980, rel=1e-4)
    assert profiles.shipped_profile("razor").baud == 57600


def test_a_users_file_overlays_the_profile_it_names(tmp_path):
    f = tmp_path / "mine.yaml"
    f.write_text(
        "base: minimu9-v3\nname: my-board\nsensor_sign: [1, -1, -1, -1, 1, 1, 1, -1, -1]\n"
        "magnetometer:\n  min: [-500, -480, -510]\n  max: [490, 520, 470]\n"
    )
    p = profiles.load_profile(str(f))
    assert p.name == "my-board" and p.base == "minimu9-v3"
    assert p.magnetometer.min == (-500, -480, -510) and p.magnetometer.gain_ut == 0.016  # kept from v3
    assert p.sensor_sign[1] == -1 and p.gyroscope.gain_dps == 0.07
    assert profiles.load_profile("minimu9-v5").name == "minimu9-v5"


@pytest.mark.parametrize(
    "text, key, value",
    [
        ("gyroscope:\n  gain: 0.07\n", "gyroscope.gain", "0.07"),  # unknown key
        ("gyroscope:\n  bias: [1, 2]\n", "gyroscope.bias", "[1, 2]"),  # a calibration key, checked by calibration.py
        ("baud: fast\n", "baud", "fast"),  # wrong type
        ("baud: 12\n", "baud", "12"),  # out of range
        ("protocol: mavlink\n", "protocol", "mavlink"),
        ("sensor_sign: [1, 1, 0, -1, -1, -1, 1, 1, 1]\n", "sensor_sign[2]", "0"),
        ("sensor_sign: [1, 1, 1]\n", "sensor_sign", "9 values"),
        ("mounting: '+x+x+z'\n", "mounting", "+x+x+z"),
        ("magnetometer:\n  min: [1, 2, 3]\n  max: [4, 1, 6]\n", "magnetometer.max[1]", "1"),
        ("magnetometer:\n  min: [1, 2, 3]\n", "magnetometer", "both"),
        ("base: minimu9-v9\n", "base", "minimu9-v9"),
        ("razor:\n  commands: [ot]\n", "razor.commands", "ot"),
    ],
)
def test_a_bad_profile_names_the_file_key_and_value(tmp_path, text, key, value):
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    with pytest.raises(ConfigError) as e:
        profiles.load_profile(str(f))
    msg = str(e.value)
    assert str(f) in msg and key in msg and value in msg


def test_unknown_profile_name_lists_the_shipped_ones():
    with pytest.raises(ConfigError, match="minimu9-v2"):
        profiles.load_profile("minimu9-v7")


def test_calibration_stage_applies_min_max_or_the_fit_then_the_mounting():
    p = profiles.profile_from_dict(
        {
            "magnetometer": {"min": [-100, -200, -300], "max": [300, 200, 100]},
            "gyroscope": {"bias": [0.01, 0.02, 0.03]},
            "mounting": "+x-y-z",
        }
    )
    stage = CalibrationStage(p, mag_gain=0.5)
    assert stage.active() == ["mag minmax (profile)", "gyro bias", "mounting"]
    s = ImuSample(
        0.0,
        np.array([1.01, 2.02, 3.03]),
        np.array([0, 0, 9.81]),
        np.array([300.0, 0.0, -100.0]) * 0.5,
        device_q=rot.IDENTITY,
    )
    out = stage.apply(s)
    # min/max: centre (100, 0, -100), half-ranges (200, 200, 200) counts: x at its max reads +half-range;
    # then the board turned over (y and z flipped)
    assert out.mag == pytest.approx([100.0, 0.0, 0.0])
    assert out.gyr == pytest.approx([1, -2, -3]) and out.acc == pytest.approx([0, 0, -9.81])
    assert rot.quat_angle(out.device_q) == pytest.approx(np.pi)
    assert CalibrationStage(p, mag_on_device=True).apply(s).mag == pytest.approx(s.mag * [1, -1, -1])
    fitted = profiles.profile_from_dict(
        {
            **p.to_dict(),
            "magnetometer": {"min": [-100, -200, -300], "max": [300, 200, 100], "hard_iron": [1.0, 2.0, 3.0]},
        }
    )
    assert CalibrationStage(fitted).apply(s).mag == pytest.approx((s.mag - [1, 2, 3]) * [1, -1, -1])
    assert CalibrationStage(None).apply(s) is s


def test_calibrate_fits_from_a_recording_and_the_profile_then_calibrates_its_replay(tmp_path):
    from ahrs_viz import cli, formats
    from ahrs_viz.formats.recording import RecordingWriter
    from ahrs_viz.samples import ImuData
    from ahrs_viz.sensors.protocols import ENCODERS

    # a raw MinIMU-9 v2 turning through every orientation; its counts carry the min/max centre as hard iron
    rate, n = 50.0, 1500
    t = np.arange(n) / rate
    q = rot.quat_normalize(np.random.default_rng(3).normal(size=(n, 4)))  # orientations all over the sphere
    R = rot.quat_to_dcm(q)
    field = np.array([20.0, 0.0, 40.0])
    data = ImuData(
        t=t, gyr=np.zeros((n, 3)), acc=np.einsum("nji,j->ni", R, [0, 0, -9.81]), mag=np.einsum("nji,j->ni", R, field)
    )
    v2 = profiles.shipped_profile("minimu9-v2")
    enc = ENCODERS["raw"](v2, field_ut=float(np.linalg.norm(field)))
    rec = tmp_path / "turns.rec"
    with RecordingWriter(rec, protocol="raw", profile=v2.name, profile_data=v2.to_dict(), clock=lambda: 0.0) as w:
        for i in range(n):
            for line in enc.frame(t[i], data.sample(i)):
                w.write_line(t[i], line)
    mine = tmp_path / "mine.yaml"
    mine.write_text("base: minimu9-v2\nname: mine\n")
    assert cli.main(["calibrate", "mag", str(rec), "-o", str(mine)]) == 0
    p = profiles.load_profile(str(mine))
    lo, hi = np.array(v2.magnetometer.min), np.array(v2.magnetometer.max)
    h = np.array(p.magnetometer.hard_iron)
    gain = np.array([v2.magnetometer.gain_ut, v2.magnetometer.gain_ut, v2.magnetometer.gain_z_ut])
    assert h == pytest.approx(gain * (hi + lo) / 2, abs=0.2)  # µT, fitted from raw counts
    assert CalibrationStage(p).active() == ["mag ellipsoid"]
    calibrated = formats.load(rec, config=p)
    norm = np.linalg.norm(calibrated.mag, axis=1)
    assert np.std(norm) / np.mean(norm) < 0.01
    assert calibrated.meta["calibration"][0] == "mag ellipsoid"
    assert calibrated.meta["calibration"][1].startswith("gyro bias at rest")  # learnt live, as the live path does
