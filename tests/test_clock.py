"""Sample times from the device's clock (sensors/clock.py): bursts and stalls of the host do not
change the estimates; a real gap is marked and the attitude re-acquired after it."""

from __future__ import annotations

import numpy as np
import pytest

from ahrs_viz import fusion
from ahrs_viz import rotation as rot
from ahrs_viz.estimator import Estimator
from ahrs_viz.samples import ImuData
from ahrs_viz.sensors import profiles
from ahrs_viz.sensors.clock import BRIDGE_S, DeviceTime, LoopClock
from ahrs_viz.sensors.device import Device
from ahrs_viz.sensors.protocols import ENCODERS

PERIOD = 0.0204  # s: the sketches' loop is 20 ms plus the time to notice, not the nominal 20 ms


@pytest.fixture(scope="module")
def flight():
    from ahrs_viz.sim import simulate

    return simulate("desk", seconds=30.0, rate=1.0 / PERIOD, seed=3)


def board_lines(protocol, data):
    """(device time, line) of every line a board would print for ``data``, boot lines first."""
    profile = profiles.default_profile(protocol)
    field = float(np.nanmedian(np.linalg.norm(data.mag, axis=1)))
    kw = {"mode": "sensors"} if protocol == "razor" else {}
    enc = ENCODERS[protocol](profile, field_ut=field, **kw)
    out = [(0.0, line) for line in enc.boot()]
    for i in range(len(data)):
        out += [(i * PERIOD, line) for line in enc.frame(i * PERIOD, data.sample(i))]
    return profile, out


def host_times(t_dev, *, latency=0.002, burst=0.0, stall=0.0, every=2.0, seed=0):
    """When a host reads lines printed at ``t_dev``: a latency with jitter, delivered in chunks every
    ``burst`` s (an FTDI adapter's latency timer), nothing for ``stall`` s every ``every`` s (then all
    at once); rounded to the recording's microseconds."""
    rng = np.random.default_rng(seed)
    t = np.asarray(t_dev) + latency + rng.uniform(0, 0.002, len(t_dev))
    if burst:
        t = np.ceil(t / burst) * burst
    if stall:
        phase = t % every
        stalled = phase >= every - stall
        t = np.where(stalled, t - phase + every, t) + stalled * 1e-5
    return np.round(np.maximum.accumulate(t), 6)


def decode(protocol, profile, lines, t_host):
    dev = Device(protocol, profile, learn_gyro_bias=False)
    samples = [
        r.sample for r in (dev.feed(ln, th) for (_, ln), th in zip(lines, t_host, strict=True)) if r.sample is not None
    ]
    return ImuData.from_samples(samples), dev


def estimates(data):
    return Estimator(fusion.create("default")).run(data)[0]


def angle_deg(qa, qb):
    return np.degrees(rot.quat_angle(rot.quat_multiply(qa, rot.quat_conjugate(qb))))


@pytest.mark.parametrize("protocol", ["pololu", "razor"])
def test_stalls_and_bursts_give_the_estimates_of_perfect_timing(flight, protocol):
    profile, lines = board_lines(protocol, flight)
    t_dev = np.array([t for t, _ in lines])
    perfect, _ = decode(protocol, profile, lines, host_times(t_dev, latency=0.0005))
    th = host_times(t_dev, burst=0.016, stall=0.3)
    assert (np.diff(th) < 1e-4).sum() > 200  # lines that arrive within 0.1 ms of the one before
    busy, dev = decode(protocol, profile, lines, th)
    assert len(busy) == len(perfect) and busy.gap is None  # a 0.3 s stall is bridged, not a gap
    dt = np.diff(busy.t)
    assert dt.min() > 0.5 * PERIOD and dt.max() < 2 * PERIOD  # the bursts keep their device spacing
    assert dev.clock.rate_hz() == pytest.approx(1.0 / PERIOD, rel=0.01)  # the loop's period, not the nominal
    q_perfect, q_busy = estimates(perfect), estimates(busy)
    rms = float(np.sqrt(np.mean(angle_deg(q_busy, q_perfect) ** 2)))
    assert rms < 0.5
    naive = dataclass_with_t(busy, receive_times(lines, th, busy, b"#G" if protocol == "razor" else b"!"))
    naive_rms = float(np.sqrt(np.mean(angle_deg(estimates(naive), q_perfect) ** 2)))
    assert naive_rms > 4 * rms  # the host's receive times, as before the clock, are far off


def receive_times(lines, th, data, prefix):
    """The host receive time of each sample's (last) line: the last ``len(data)`` starting ``prefix``."""
    t = [t for (_, ln), t in zip(lines, th, strict=True) if ln.startswith(prefix)]
    return np.array(t[-len(data) :])


def dataclass_with_t(data, t):
    out = data.slice(0, len(data))
    out.t = np.asarray(t, dtype=float)
    return out


def test_a_lost_second_is_a_gap_and_the_attitude_is_reacquired(flight):
    profile, lines = board_lines("razor", flight)
    t_dev = np.array([t for t, _ in lines])
    keep = ~((t_dev >= 12.0) & (t_dev < 13.0))  # unplugged for 1 s: those lines never arrive
    lines = [x for x, k in zip(lines, keep, strict=True) if k]
    data, _ = decode("razor", profile, lines, host_times(t_dev[keep], burst=0.016))
    assert data.gap is not None and np.flatnonzero(data.gap).tolist() == [int(np.ceil(12.0 / PERIOD))]
    after = int(np.flatnonzero(data.gap)[0])
    assert data.t[after] - data.t[after - 1] == pytest.approx(1.0, abs=0.05)  # the gap's length, from host time
    truth = flight.ref_q[[i for i in range(len(flight)) if not 12.0 <= i * PERIOD < 13.0]]
    err = angle_deg(estimates(data), truth)
    window = slice(after + 5, after + int(2.0 / PERIOD))
    assert np.percentile(err[window], 90) < 5.0
    # and without the mark, the filter integrates the gyro across the missing second
    unmarked = data.slice(0, len(data))
    unmarked.gap = None
    assert np.percentile(angle_deg(estimates(unmarked), truth)[window], 90) > 2 * np.percentile(err[window], 90)


def test_the_loop_clock_follows_drift_never_goes_backwards_and_anchors_at_real_gaps():
    rng = np.random.default_rng(1)
    n = 3000
    period = 0.02 * (1 + 200e-6 * np.arange(n) / n)  # a crystal drifting by 200 ppm
    t_dev = np.concatenate(([0.0], np.cumsum(period[:-1])))
    t_host = t_dev + 0.001 + rng.exponential(0.003, n)  # latency is never negative
    t_host[1500:] += 0.8  # a lost stretch: the count cannot explain the host time
    clock = LoopClock(0.02)
    got = [clock.stamp(t) for t in t_host]
    t, gap = np.array([g[0] for g in got]), np.array([g[1] for g in got])
    assert np.flatnonzero(gap).tolist() == [1500] and np.all(np.diff(t) > 0)
    err = (t - t_dev)[200:1500]
    assert np.ptp(err - err.mean()) < 0.004  # the device's spacing, far tighter than the host's jitter
    assert clock.status.jitter_ms() > 1.0


def test_device_time_marks_resets_and_jumps_alike_live_and_in_bulk():
    t = np.array([0.0, 0.01, 0.02, 5.0, 5.01, 0.0, 0.01])
    live = DeviceTime()
    flags = [live.stamp(0.0, x)[1] for x in t]
    assert flags == [False, False, False, True, False, True, False]
    assert DeviceTime().stamp_rows(t).tolist() == flags and BRIDGE_S < 5.0


def test_reacquiring_after_gaps_is_the_same_sample_by_sample_and_in_chunks(flight):
    profile, lines = board_lines("pololu", flight)  # a magnetometer every 6th sample
    t_dev = np.array([t for t, _ in lines])
    keep = ~(((t_dev >= 8.0) & (t_dev < 9.0)) | ((t_dev >= 15.0) & (t_dev < 15.7)))
    data, _ = decode("pololu", profile, [x for x, k in zip(lines, keep, strict=True) if k], host_times(t_dev[keep]))
    assert data.gap is not None and data.gap.sum() == 2
    est = Estimator(fusion.create("default"))
    one = np.array(
        [
            est.update(s.t, s.gyr, s.acc, s.mag, s.device_q, gap=s.gap)
            for s in (data.sample(i) for i in range(len(data)))
        ]
    )
    est = Estimator(fusion.create("default"))
    gap_at = int(np.flatnonzero(data.gap)[0])
    cuts = [0, gap_at - 3, gap_at + 2, gap_at + 5, len(data)]  # chunks that cut through the wait
    chunks = np.concatenate(
        [est.run(data.slice(a, b))[0] for a, b in zip(cuts, cuts[1:], strict=False)]
    )  # consecutive pairs
    assert np.abs(chunks - one).max() < 1e-9 and np.abs(est.last - one[-1]).max() < 1e-9
