"""The device protocols: each line format decodes to the sketch's own numbers, in our frames and units."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ahrs_viz import fusion
from ahrs_viz import rotation as rot
from ahrs_viz.estimator import Estimator
from ahrs_viz.samples import GRAVITY, ImuData
from ahrs_viz.sensors import profiles
from ahrs_viz.sensors.device import Device
from ahrs_viz.sensors.protocols import DECODERS, ENCODERS, decoder_for, recognise
from ahrs_viz.sensors.protocols.base import parse_numbers
from ahrs_viz.sensors.protocols.pololu import BANNER

# A MinIMU-9 lying still and level with the sketch's default SENSOR_SIGN (chip axes = FRD): the gyro
# reads its bias, the accelerometer -256 counts on z (specific force up is -z) plus its own bias.
GYRO_BIAS = (12, -7, 3)
LEVEL_ACCEL = (5, -3, -256 + 9)
# What the sketch prints as AN_OFFSET: the averages, with GRAVITY·SENSOR_SIGN[5] taken off z.
OFFSETS = (12, -7, 3, 5, -3, -256 + 9 + 256)


def banner_lines(offsets=OFFSETS):
    return [BANNER] + [b"%d" % o for o in offsets]


def ang_an(ang=(0.0, 0.0, 0.0), gyro=GYRO_BIAS, accel=LEVEL_ACCEL, mag=(0.45, 0.0, 0.2)):
    return (
        b"!ANG:%.2f,%.2f,%.2f,AN:" % ang
        + b",".join(b"%d" % v for v in (*gyro, *accel))
        + b","
        + b",".join(b"%.2f" % v for v in mag)
    )


def feed_all(decoder, lines, t0=0.0, dt=0.02):
    return [decoder.feed(line, t0 + i * dt) for i, line in enumerate(lines)]


def test_pololu_banner_offsets_and_a_level_board():
    d = decoder_for("pololu", profiles.shipped_profile("minimu9-v2"))
    results = feed_all(d, banner_lines() + [ang_an()])
    assert all(r.bad is None for r in results)
    assert [r.sample for r in results[:7]] == [None] * 7  # banner and offsets are not samples
    assert d.counters()["offsets"] == list(OFFSETS) and d.counters()["offsets_from"] == "board"
    s = results[-1].sample
    assert np.allclose(s.gyr, 0.0)  # the bias is the offset
    assert np.allclose(s.acc, [0.0, 0.0, -GRAVITY])  # specific force of a level board at rest
    roll, pitch = rot.roll_pitch_from_specific_force(s.acc)
    assert abs(roll) < 1e-9 and abs(pitch) < 1e-9
    assert np.allclose(s.device_q, rot.IDENTITY)
    assert np.allclose(s.mag, [0.9, 0.0, 0.4])  # 2·c_magnetom: normalised field


def test_pololu_signs_and_units_follow_the_sketch():
    d = decoder_for("pololu")
    feed_all(d, banner_lines())
    # +100 counts on gyro x after the offset: 7 °/s about +x (SENSOR_SIGN[0] = 1).
    s = d.feed(ang_an(gyro=(12 + 100, -7, 3)), 1.0).sample
    assert s.gyr == pytest.approx([math.radians(7.0), 0.0, 0.0])
    # Rolled +30° (right side down): gravity in the body is g·(0, sin 30°, cos 30°); the sketch's
    # Accel_Vector is that (+128, +221.7 counts); with SENSOR_SIGN -1 the chip reads its negative.
    av = np.array([0.0, 128.0, 221.7])
    accel = np.rint(np.array(OFFSETS[3:6]) - av).astype(int)
    s = d.feed(ang_an(accel=tuple(accel)), 1.02).sample
    roll, pitch = rot.roll_pitch_from_specific_force(s.acc)
    assert math.degrees(roll) == pytest.approx(30.0, abs=0.2) and abs(pitch) < 1e-3
    # The "components on top" SENSOR_SIGN flips y and z of gyro and accelerometer.
    top = profiles.profile_from_dict({"sensor_sign": [1, -1, -1, -1, 1, 1, 1, -1, -1]})
    d2 = decoder_for("pololu", top)
    s2 = d2.feed(ang_an(gyro=(0, 100, 100), accel=(0, 0, 256)), 0.0).sample
    assert s2.gyr == pytest.approx(np.radians([0.0, -7.0, -7.0]))
    assert s2.acc == pytest.approx([0.0, 0.0, -GRAVITY])  # chip z up reads +1 g: level, components on top


def test_pololu_ang_only_gives_the_device_attitude_and_positive_roll_is_right_side_down():
    d = decoder_for("pololu")
    s = d.feed(b"!ANG:25.00,-10.00,135.00", 0.0).sample
    assert s.gyr is None and s.acc is None and s.mag is None
    roll, pitch, yaw = np.degrees(rot.quat_to_euler(s.device_q))
    assert (roll, pitch, yaw) == pytest.approx((25.0, -10.0, 135.0), abs=1e-6)
    # the body's y axis (right wing) points down for positive roll
    assert rot.quat_rotate(d.feed(b"!ANG:30.00,0.00,0.00", 0.0).sample.device_q, [0, 1, 0])[2] > 0


def test_pololu_dcm_section_floats_and_integers():
    q = rot.euler_to_quat(0.3, -0.4, 2.0)
    R = rot.quat_to_dcm(q)
    d = decoder_for("pololu")
    floats = b"!ANG:0.00,0.00,0.00,DCM:" + b",".join(b"%.7f" % v for v in R.ravel())
    assert rot.quat_angle(rot.quat_multiply(d.feed(floats, 0).sample.device_q, rot.quat_conjugate(q))) < 1e-5
    ints = b"!ANG:0.00,0.00,0.00,AN:0,0,0,0,0,256,0.5,0,0,DCM:" + b",".join(b"%d" % round(v * 1e7) for v in R.ravel())
    s = d.feed(ints, 0).sample
    assert rot.quat_angle(rot.quat_multiply(s.device_q, rot.quat_conjugate(q))) < 1e-5
    assert s.gyr is not None


def test_pololu_nan_reset_mid_stream_and_bad_lines():
    d = decoder_for("pololu")
    feed_all(d, banner_lines())
    r = d.feed(b"!ANG:nan,nan,nan,AN:12,-7,3,5,-3,-247,nan,nan,nan", 0.0)
    assert r.bad is None and d.nan_lines == 1
    assert r.sample.device_q is None and np.all(np.isnan(r.sample.mag)) and np.allclose(r.sample.gyr, 0)
    # a reset mid-stream: new offsets replace the old
    feed_all(d, banner_lines((0, 0, 0, 0, 0, 0)))
    assert d.resets == 2 and d.counters()["offsets"] == [0] * 6
    s = d.feed(ang_an(gyro=(100, 0, 0)), 1.0).sample
    assert s.gyr[0] == pytest.approx(math.radians(7.0))
    bad = [
        b"!ANG:1.0,2.0",
        b"!ANG:1,2,3,AN:1,2,3",
        b"\xff\xfe\x00garbage",
        b"!ANG:1,2,3,AN:a,b,c,d,e,f,g,h,i",
        b"!AN",
        b"!ANG:1,2,3,AN:1,2,3,4,5,6,7,8,9,AN:1,2,3,4,5,6,7,8,9",
        b"!ANG:1 ,2,3",
    ]
    before = d.bad
    for line in bad:
        assert d.feed(line, 2.0).bad
    assert d.bad - before == len(bad) and d.last_reason
    # a banner cut short by a data line: the offsets are not half-replaced
    feed_all(d, [BANNER, b"1", b"2"])
    r = d.feed(ang_an(), 3.0)
    assert r.sample is not None and d.counters()["offsets"] == [0] * 6


def test_razor_lines_and_sensor_frames():
    d = decoder_for("razor", profiles.shipped_profile("razor"))
    s = d.feed(b"#YPR=-142.28,-5.38,33.52", 0.0).sample
    assert s.gyr is None
    assert np.degrees(rot.quat_to_euler(s.device_q)) == pytest.approx((33.52, -5.38, -142.28), abs=1e-6)
    s = d.feed(b"#YPRAG=10.00,0.00,0.00,0.00,0.00,256.00,0.10,-0.20,0.30", 0.02).sample
    assert s.acc == pytest.approx([0, 0, -GRAVITY]) and s.gyr == pytest.approx([0.1, -0.2, 0.3]) and s.mag is None
    frame = [b"#A-C=0.00,0.00,256.00", b"#M-C=50.00,0.00,86.60", b"#G-C=14.37,0.00,0.00"]
    results = feed_all(d, frame)
    assert results[0].sample is None and results[1].sample is None
    s = results[2].sample
    assert s.gyr == pytest.approx([math.radians(14.37 * 0.06957), 0, 0])
    assert s.mag == pytest.approx([0.5, 0.0, 0.866]) and s.acc == pytest.approx([0, 0, -GRAVITY])
    assert d.feed(b"#SYNCH00", 0.1).bad is None and d.feed(b"#G-C=1,2,3", 0.2).bad  # a frame without A and M
    assert d.feed(b"#YPR=1,2", 0.3).bad and d.feed(b"\x9a\x12binary", 0.4).bad


def test_razor_encoder_obeys_commands():
    enc = ENCODERS["razor"]()
    assert enc.command(b"#s") == [] and enc.command(b"ab") == [b"#SYNCHab"]  # split across reads
    enc.command(b"#ox#o1")
    assert enc.mode == "yprag" and enc.stream
    enc.command(b"#osct")
    assert enc.mode == "sensors"
    enc.command(b"#o0")
    sample = ImuData(t=[0], gyr=[[0, 0, 0]], acc=[[0, 0, -9.8]], mag=[[20, 0, 40]]).sample(0)
    assert enc.frame(0.0, sample) == []


def test_raw_counts_profile_reads_like_the_sketch_and_min_max_calibrates_the_field():
    p = profiles.shipped_profile("minimu9-v2")
    dev = Device("raw", p)
    # chip counts of a level board: gyro 100 on x, accel -250 on z (the LSM303DLHC's 1 g at the sketch's
    # setting), mag at the min/max centre + 1/2 range on x
    lo, hi = np.array(p.magnetometer.min), np.array(p.magnetometer.max)
    gain = np.array([p.magnetometer.gain_ut, p.magnetometer.gain_ut, p.magnetometer.gain_z_ut])
    m = (hi + lo) / 2 + np.array([(hi - lo)[0] / 2, 0, 0])
    line = b"$RAW,1500,100,0,0,0,0,-250," + b",".join(b"%d" % v for v in np.rint(m)) + b",24.5"
    s = dev.feed(line, 0.0).sample
    assert s.t == 1.5 and s.temp == 24.5
    assert s.gyr == pytest.approx([math.radians(7.0), 0, 0])
    assert s.acc == pytest.approx([0, 0, -GRAVITY])
    # min/max as hard iron and a diagonal soft iron that keeps µT (det S = 1): x at its max reads the
    # geometric mean of the half-ranges
    rbar = np.prod((hi - lo) / 2 * gain) ** (1 / 3)
    assert s.mag == pytest.approx([rbar, 0.0, 0.0], rel=0.01, abs=0.01)
    assert Device("raw", p, calibrated=False).feed(line, 0.0).sample.mag == pytest.approx(np.rint(m) * gain)


def test_raw_identification_line_selects_the_board_profile_unless_one_was_given():
    dev = Device("raw", None, explicit=False)
    assert dev.feed(b"$RAW,0,0.1,0,0,0,0,-9.8,20,0,40", 0).sample.gyr[0] == pytest.approx(0.1)  # SI
    assert dev.feed(b"#ahrs-viz-raw v1 board=minimu9-v5", 0.01).sample is None
    assert dev.profile.name == "minimu9-v5" and "minimu9-v5" in dev.status()["note"]
    s = dev.feed(b"$RAW,20,100,0,0,0,0,-256,0,0,0", 0.02).sample
    assert s.gyr[0] == pytest.approx(math.radians(7.0)) and s.acc == pytest.approx([0, 0, -GRAVITY])
    given_one = Device("raw", profiles.shipped_profile("minimu9-v2"))
    given_one.feed(b"#ahrs-viz-raw v1 board=minimu9-v5", 0)
    assert given_one.profile.name == "minimu9-v2" and "board=minimu9-v5" in given_one.status()["note"]


@pytest.mark.parametrize("protocol", list(ENCODERS))
def test_encoders_round_trip_through_their_decoders(protocol):
    n = 50
    q = rot.euler_to_quat(np.linspace(-0.5, 0.5, n), np.linspace(0.3, -0.3, n), np.linspace(-3, 3, n))
    R = rot.quat_to_dcm(q)
    acc = np.einsum("nji,j->ni", R, [0, 0, -GRAVITY])
    mag = np.einsum("nji,j->ni", R, [20.0, 0, 40.0])
    gyr = np.tile([0.2, -0.1, 0.05], (n, 1))
    data = ImuData(t=np.arange(n) * 0.02, gyr=gyr, acc=acc, mag=mag, device_q=q)
    profile = profiles.shipped_profile("minimu9-v5") if protocol == "raw" else profiles.default_profile(protocol)
    field = float(np.linalg.norm([20.0, 0, 40.0]))
    kw = {"mode": "yprag"} if protocol == "razor" else {}
    enc = ENCODERS[protocol](profile, field_ut=field, **kw)
    dev = Device(protocol, profile)
    lines = enc.boot() + [line for i in range(n) for line in enc.frame(data.t[i], data.sample(i))]
    assert all(recognise(line) in (protocol, None) for line in lines)
    samples = [r.sample for r in (dev.feed(line, 0.0) for line in lines) if r.sample is not None]
    assert len(samples) == n and dev.decoder.bad == 0
    if protocol == "pololu":  # the loops before the magnetometer's first read give the board's attitude only
        assert all(x.gyr is None for x in samples[:5]) and all(x.gyr is not None for x in samples[5:])
        samples, gyr, acc, mag, q = samples[5:], gyr[5:], acc[5:], mag[5:], q[5:]
    got = ImuData.from_samples(samples)
    assert np.allclose(got.gyr, gyr, atol=0.01)  # a count or a printed digit
    assert np.allclose(got.acc, acc, atol=0.06)
    if protocol != "razor":  # #YPRAG carries no magnetometer
        read = np.all(np.isfinite(got.mag), axis=1)
        if protocol == "pololu":  # the sketch reads its magnetometer every 6th loop (zeros before)
            assert np.flatnonzero(read).tolist() == list(range(0, n - 5, 6))
        assert np.allclose(
            got.mag[read] / np.linalg.norm(got.mag[read], axis=1, keepdims=True), mag[read] / field, atol=0.02
        )
    if got.device_q is not None:
        err = rot.quat_angle(rot.quat_multiply(got.device_q, rot.quat_conjugate(q)))
        assert np.degrees(err).max() < 0.02


def test_auto_recognises_each_protocol_from_a_typical_line():
    assert recognise(BANNER) == "pololu" and recognise(b"!ANG:1.00,2.00,3.00") == "pololu"
    assert recognise(b"#YPR=1.00,2.00,3.00") == "razor" and recognise(b"#A-C=1,2,3") == "razor"
    assert recognise(b"$RAW,1,0,0,0,0,0,-9.8,1,0,0") == "raw" and recognise(b"#ahrs-viz-raw v1") == "raw"
    assert recognise(b"\x00\xff#Y") is None and recognise(b"hello") is None


def test_numbers_are_parsed_strictly():
    assert parse_numbers([b"1", b"-2.5", b".5", b"1e3", b"nan", b"inf", b"ovf"])[:4] == [1.0, -2.5, 0.5, 1000.0]
    for junk in (b"1_0", b" 1", b"0x10", b"1.2.3", b"", b"infinity", b"--1"):
        assert parse_numbers([junk]) is None


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=600), st.sampled_from(list(DECODERS)))
def test_decoders_never_raise_and_count_what_they_reject(line, protocol):
    d = decoder_for(protocol, profiles.default_profile(protocol))
    r = d.feed(line, 0.0)
    assert d.lines == 1 and d.bad == (r.bad is not None)
    assert not (r.bad and r.sample is not None)


def test_device_only_samples_estimate_the_device_attitude_live_and_in_batch():
    q1, q2 = rot.euler_to_quat(0.2, 0.1, 1.0), rot.euler_to_quat(-0.3, 0.0, 2.0)
    nan3, nan4 = np.full(3, np.nan), np.full(4, np.nan)
    rows = [(np.zeros(3), [0, 0, -9.81], q1), (nan3, nan3, q2), (nan3, nan3, nan4), (np.zeros(3), [0, 0, -9.81], q1)]
    data = ImuData(
        t=np.arange(4) * 0.02, gyr=[r[0] for r in rows], acc=[r[1] for r in rows], device_q=[r[2] for r in rows]
    )
    batch, from_device = Estimator(fusion.create("dcm")).run(data)
    live = Estimator(fusion.create("dcm"))
    out = [live.update(data.t[i], data.gyr[i], data.acc[i], None, data.device_q[i]) for i in range(4)]
    assert np.array_equal(batch, np.array(out))
    assert list(from_device) == [False, True, True, False]
    assert np.allclose(batch[1], q2) and np.allclose(batch[2], q2)  # a line without any attitude holds
    assert np.allclose(batch[0], rot.IDENTITY)  # the filter's own (level, heading 0 without a field)
