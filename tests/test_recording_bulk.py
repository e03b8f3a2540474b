"""The bulk path of load_recording (raw lines decoded and calibrated as arrays, the gyro-bias learner
compiled) gives the per-line path's result to the bit: every array, the bad-line bookkeeping, the
calibration and the learner's final state, on clean, damaged and profile-switching recordings."""

import json
import math
import random

import numpy as np
import pytest
from fuzz_lines import Mutator, streams
from test_live import motion

from ahrs_viz.formats import recording
from ahrs_viz.samples import ImuData
from ahrs_viz.sensors import profiles
from ahrs_viz.sensors.calibration import (
    AccelCalibration,
    Calibration,
    GyroCalibration,
    MagCalibration,
    RestBiasLearner,
    merge_sections,
)
from ahrs_viz.sensors.protocols import raw
from ahrs_viz.sensors.protocols.raw import RawEncoder

ARRAYS = ("t", "gyr", "acc", "mag", "temp", "device_q", "ref_q", "speed", "movement")
META = ("bad_lines", "bad_at", "bad_reasons", "calibration", "warnings", "header", "protocol")
LEARNER = ("bias_rest_s", "periods", "calibrating", "_sum", "_period", "_counted")


def same_bits(x, y) -> bool:
    """Equal arrays to the bit (NaN where NaN, and the sign of a zero)."""
    return x.shape == y.shape and x.dtype == y.dtype and np.array_equal(x.view(np.uint64), y.view(np.uint64))


def assert_same_learner(a: RestBiasLearner | None, b: RestBiasLearner | None) -> None:
    assert (a is None) == (b is None)
    if a is None:
        return
    for k in LEARNER:
        assert getattr(a, k) == getattr(b, k), k
    assert (a.bias is None) == (b.bias is None) and (a.bias is None or same_bits(a.bias, b.bias))
    assert list(a._win) == list(b._win)
    assert same_bits(np.array([a._period_t0]), np.array([b._period_t0]))


def assert_same(a: ImuData, b: ImuData) -> None:
    for k in ARRAYS:
        x, y = getattr(a, k), getattr(b, k)
        assert (x is None) == (y is None), k
        if x is not None:
            assert same_bits(x, y), k
    for k in META:
        assert a.meta[k] == b.meta[k], k
    assert same_bits(a.meta["t_host"], b.meta["t_host"])
    sa, sb = a.meta["calibration_stage"], b.meta["calibration_stage"]
    assert_same_learner(sa.learner, sb.learner)


def load_both(path, **kw):
    bulk, lines = recording.load_recording(path, **kw), recording.load_recording(path, bulk=False, **kw)
    assert_same(bulk, lines)
    return bulk


def write(path, lines, profile=None, kinds=None, rate=100.0):
    """A recording of ``lines`` (``profile``'s data in the header, or none: the lines' identification decides)."""
    header = {"protocol": "raw", "profile": profile.name if profile else "", "port": "test", "baud": "", "start": "-"}
    if profile is not None:
        header["profile_data"] = json.dumps(profile.to_dict(), separators=(",", ":"), sort_keys=True)
    with open(path, "w", encoding="ascii") as f:
        f.write(recording.header_text(header))
        for i, line in enumerate(lines):
            f.write(recording.entry_text(i / rate, kinds[i] if kinds else "L", line))
    return path


def frames(enc, data, t0=0.0):
    out = []
    for i in range(len(data)):
        out.extend(enc.frame(t0 + float(data.t[i] - data.t[0]), data.sample(i)))
    return out


def biased(data, bias=(0.004, -0.003, 0.006), temp=None):
    """``data`` as a gyro with a bias reads it (and a temperature, for the temperature model)."""
    data.gyr = data.gyr + np.asarray(bias)
    if temp is not None:
        data.temp = np.asarray(temp, dtype=float) + np.zeros(len(data))
    return data


def calibrated_v5(mounting="-y+x+z"):
    """minimu9-v5 with every calibration the stage applies (gyro with a temperature model,
    accelerometer, magnetometer hard and soft iron) and a mounting that turns the board."""
    base = profiles.shipped_profile("minimu9-v5").to_dict()
    cal = Calibration(
        mag=MagCalibration(
            (3.0, -2.5, 1.25), ((1.02, 0.01, -0.02), (0.01, 0.98, 0.015), (-0.02, 0.015, 1.0)), field=50.0
        ),
        gyro=GyroCalibration((0.001, -0.002, 0.0015), temp_coeff=(1e-4, -2e-4, 5e-5), temp_ref_c=25.0),
        accel=AccelCalibration((0.05, -0.03, 0.02), (1.01, 0.99, 1.005)),
    )
    data = merge_sections(base, cal.to_profile())
    data.update(name="v5-calibrated", mounting=mounting)
    return profiles.profile_from_dict(data, "test")


def still_then_turning(seconds=30.0, seed=0):
    """Still periods (the learner learns a bias) between turns, with noise so the windows vary."""
    rng = np.random.default_rng(seed)
    parts = [motion(seconds / 3, still=seconds / 6, omega=(0.2, -0.1, 0.3)) for _ in range(3)]
    t = np.concatenate([p.t + i * seconds / 3 for i, p in enumerate(parts)])
    gyr = np.concatenate([p.gyr for p in parts]) + rng.normal(0, 0.002, (len(t), 3))
    acc = np.concatenate([p.acc for p in parts]) + rng.normal(0, 0.02, (len(t), 3))
    mag = np.concatenate([p.mag for p in parts]) + rng.normal(0, 0.2, (len(t), 3))
    return ImuData(t=t, gyr=gyr, acc=acc, mag=mag)


@pytest.mark.parametrize("profile", [None, "minimu9-v5", "minimu9-v2", "calibrated"])
def test_clean_recordings_with_still_periods_decode_the_same(tmp_path, profile):
    prof = (
        calibrated_v5() if profile == "calibrated" else None if profile is None else profiles.shipped_profile(profile)
    )
    data = biased(still_then_turning(), temp=np.linspace(20.0, 31.0, 3000))
    path = write(tmp_path / "a.rec", frames(RawEncoder(prof, field_ut=50.0), data), prof)
    out = load_both(path)
    stage = out.meta["calibration_stage"]
    assert stage.learner.periods >= 2 and stage.learner.bias is not None  # the learner did learn
    assert len(out) == 3000 and out.temp is not None
    assert ("mounting" in out.meta["calibration"]) == (profile == "calibrated")
    # and without the calibration stage, and with the profile given instead of the header's
    load_both(path, calibrated=False)
    if prof is not None:
        load_both(path, config=prof)


def test_moving_only_and_without_temperature(tmp_path):
    data = motion(omega=(0.3, -0.2, 0.5))
    enc = RawEncoder(None)
    lines = [raw.encode(float(data.t[i]), data.gyr[i], data.acc[i], data.mag[i]) for i in range(len(data))]
    out = load_both(write(tmp_path / "m.rec", [enc.id_line()] + lines))
    assert out.temp is None and out.meta["calibration_stage"].learner.bias is None


@pytest.mark.parametrize("name", ["raw-si", "raw-v5", "raw-v2"])
def test_damaged_streams_with_garbage_nan_and_escapes_decode_the_same(tmp_path, name):
    lines = streams(12.0, seed=3)[name]
    rng = random.Random(name)
    mut = Mutator(random.Random(7))
    damaged = []
    for line in lines:
        r = rng.random()
        if r < 0.06:
            damaged.append(mut.mutate(line, lines[rng.randrange(len(lines))]))
        elif r < 0.07:
            damaged.append(line.replace(b",", b",nan,", 1)[:-4] if rng.random() < 0.5 else line + b"\\x")
        else:
            damaged.append(line)
        if rng.random() < 0.01:
            damaged.append(b"# a comment" if rng.random() < 0.5 else b"\xff\x00 noise \n" + line)
    kinds = ["B" if rng.random() < 0.02 else "L" for _ in damaged]
    prof = None if name == "raw-si" else profiles.shipped_profile(name[4:].replace("v", "minimu9-v"))
    out = load_both(write(tmp_path / "d.rec", damaged, prof, kinds))
    assert out.meta["bad_lines"] > 20 and len(out.meta["bad_reasons"]) > 2
    assert len(out) > 1000


def test_identification_lines_switch_the_profile_mid_file(tmp_path):
    """No profile in the header: the board's identification line decides, and it changes twice."""
    data = biased(still_then_turning(18.0, seed=1), temp=24.0)
    v5, v2 = profiles.shipped_profile("minimu9-v5"), profiles.shipped_profile("minimu9-v2")
    thirds = [data.slice(i * 600, (i + 1) * 600) for i in range(3)]
    lines = (
        frames(RawEncoder(None), thirds[0])
        + frames(RawEncoder(v5, field_ut=50.0), thirds[1], 6.0)
        + [b"$RAW,1e13,0,0,0,0,0,0,0,0,0", b"$RAW,12000,1e13,0,0,0,0,-256,0,0,0,30", b"$RAW,12001,0,0,0"]
        + frames(RawEncoder(v2, field_ut=50.0), thirds[2], 12.0)
    )
    out = load_both(write(tmp_path / "s.rec", lines))
    assert out.meta["calibration_stage"].learner.periods >= 1
    assert out.meta["bad_lines"] == 2  # the infinite time and the short line; the huge value is a nan line
    # the same lines read with a profile the user gave: no switching, a note only
    load_both(tmp_path / "s.rec", config=v5)


def test_a_recording_of_nothing_but_bad_lines_is_refused_the_same(tmp_path):
    path = write(tmp_path / "b.rec", [b"junk", b"$RAW,1,2"])
    for bulk in (True, False):
        with pytest.raises(Exception, match="no samples could be decoded"):
            recording.load_recording(path, bulk=bulk)


def test_canonical_lines_are_exactly_what_the_decoder_reads_without_fuss():
    """Every line the bulk path takes decodes per line to a sample with the same numbers."""
    mut = Mutator(random.Random(11))
    base = streams(4.0, seed=5)["raw-v5"]
    lines = [mut.mutate(x, base[i - 1]) for i, x in enumerate(base)] + base[:200]
    lines += [
        b"$RAW,1,2,3,4,5,6,7,8,9,1e12",
        b"$RAW,1,2,3,4,5,6,7,8,9,1.000001e12",
        b"$RAW,+1,-.5,5.,1E+3,0,0,0,0,0,0,1e999",
        b"$RAW,1,2,3,4,5,6,7,8,9,0" + b"0" * 600,
        b"$RAW,1,2,3,4,5,6,7,8,9",
        b"$RAW,1,2,3,4,5,6,7,8,9,10,11,12",
    ]
    d = raw.RawDecoder(profiles.shipped_profile("minimu9-v5"))
    ok, values = d.bulk_values(lines)
    assert 200 < ok.sum() < len(lines)
    t, gyr, acc, mag, temp = d.decode_rows(values)
    for j, i in enumerate(np.flatnonzero(ok)):
        r = raw.RawDecoder(d.profile).feed(lines[i], 0.0)
        s = r.sample
        assert s is not None and r.bad is None
        assert same_bits(np.array([s.t]), t[j : j + 1]) and same_bits(s.gyr, gyr[j]) and same_bits(s.acc, acc[j])
        assert same_bits(s.mag, mag[j]) and (s.temp is None) == math.isnan(temp[j])
        assert s.temp is None or s.temp == temp[j]


def test_the_compiled_line_check_is_the_regular_expression():
    """raw_kernel's state machine says canonical exactly where ``$RAW,N(,N){9,10}`` matches (and the
    line is short enough): on mutated device lines and on random strings of number characters."""
    rng = random.Random(2)
    mut = Mutator(random.Random(3))
    base = streams(6.0, seed=2, broad=False)["raw-si"]  # the same lines on a clone without BROAD
    lines = [mut.mutate(x, base[i - 1]) for i, x in enumerate(base)] + base
    alphabet = b"0123456789+-.eE,x "
    for _ in range(20000):
        fields = [
            bytes(rng.choice(alphabet[:15]) for _ in range(rng.choice([0, 1, 1, 2, 3, 5])))
            for _ in range(rng.choice([9, 10, 10, 11, 11, 12]))
        ]
        lines.append(
            b"$RAW," + b",".join(fields) if rng.random() < 0.95 else bytes(rng.choice(alphabet) for _ in range(12))
        )
    lines += [b"", b"$RAW,", b"$RAW,1,2,3,4,5,6,7,8,9,1" + b"0" * 500, b"$RAW,1,2,3,4,5,6,7,8,9,1" + b"0" * 486]
    want = np.array([len(x) <= 512 and raw._CANONICAL.fullmatch(x) is not None for x in lines])
    got = raw.RawDecoder().canonical(lines)
    assert 1000 < want.sum() < len(lines) - 1000
    assert np.array_equal(got, want), [lines[i] for i in np.flatnonzero(got != want)[:5]]


def test_learner_run_is_feed_to_the_bit_across_chunks_resets_and_backwards_time():
    rng = np.random.default_rng(4)
    n = 4000
    t = np.cumsum(rng.uniform(0.005, 0.015, n))
    still = (np.arange(n) // 700) % 2 == 0
    gyr = np.where(still[:, None], 0.01, rng.normal(0, 0.5, (n, 3))) + rng.normal(0, 0.003, (n, 3))
    acc = np.array([0.0, 0.0, -9.81]) + rng.normal(0, 0.03, (n, 3))
    gyr[1500] = np.nan  # a sample that clears the window
    acc[2600, 1] = 1e200  # squares overflow
    t[3100] = t[3099]  # time that does not advance
    t[3300:] -= 0.5  # and time going back
    ref, run = RestBiasLearner(), RestBiasLearner()
    want = np.empty((n, 3))
    for i in range(n):
        ref.feed(t[i], gyr[i], acc[i])
        want[i] = gyr[i] - ref.bias if ref.bias is not None else gyr[i]
    got = np.concatenate(
        [
            run.feed_run(t[a:b], gyr[a:b], acc[a:b])
            for a, b in [(0, 1), (1, 333), (333, 1400), (1400, 1400), (1400, 2950), (2950, n)]
        ]
    )
    assert same_bits(got, want)
    assert_same_learner(run, ref)
    assert ref.periods >= 2


def test_a_new_still_periods_sums_are_pythons_sum_on_this_interpreter():
    """The kernel's port of ``sum()`` (plain from 3.11, compensated from 3.12 on) against the built-in,
    on sums that cancel, overflow or hold signed zeros (checked by hand on 3.11, 3.12 and 3.13)."""
    import sys

    from ahrs_viz.sensors.calibration import learner_kernel

    rng = random.Random(5)
    for i in range(600):
        n = rng.randrange(1, 120)
        pick = [
            lambda: rng.gauss(0, 1) * 10 ** rng.randrange(-5, 5),
            lambda: rng.choice([1e16, -1e16, 1.0, -1.0, 3.3, 1e-300]) * rng.random(),
            lambda: 0.01 + rng.gauss(0, 0.003),
            lambda: rng.choice([1e308, -1e308, 1e300, 0.5, -0.0, 0.0]),
        ][i % 4]
        xs = [pick() for _ in range(n)]
        win = np.zeros((n + 2, 12))
        win[1 : n + 1, 4] = xs
        got = learner_kernel._py_sum(win, 1, n + 1, 4, sys.version_info >= (3, 12))
        assert same_bits(np.array([got]), np.array([sum(xs)])), xs
