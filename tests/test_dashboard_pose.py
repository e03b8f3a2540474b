"""The 3D pose fed as samples arrive (dashboard/pose.py) and the pipeline's listeners."""

import logging

import numpy as np
import pytest

from ahrs_viz import rotation as rot
from ahrs_viz.dashboard.pose import PoseFeed
from ahrs_viz.dashboard.view import Display
from ahrs_viz.pipeline import Pipeline
from ahrs_viz.samples import ImuSample
from ahrs_viz.sources import Source


class Clock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


class Node:
    def __init__(self):
        self.wxyz = (1.0, 0.0, 0.0, 0.0)


class Server:
    def __init__(self):
        self.flushes = 0

    def flush(self):
        self.flushes += 1

    def atomic(self):
        import contextlib

        return contextlib.nullcontext()


class Snap:
    def __init__(self, q, samples):
        self.q, self.samples = q, samples


def feed(rate_hz=60.0, display=None, attached=True):
    clock, node, server = Clock(), Node(), Server()
    f = PoseFeed(server, node, display or Display(), rate_hz, clock=clock)
    f.attached = attached
    pushed = []
    f.on_push = lambda s, queued: pushed.append((None if s is None else s.samples, queued))
    return f, clock, node, server, pushed


def quat(i):
    return rot.euler_to_quat(0.01 * i, -0.02 * i, 0.03 * i)


def arrive(f, clock, times, start=0):
    for k, t in enumerate(times):
        clock.now = 100.0 + t
        f(Snap(quat(start + k), start + k + 1))


def test_a_100_hz_source_gives_60_poses_a_second_each_sent_as_its_sample_arrives():
    f, clock, node, server, pushed = feed()
    rng = np.random.default_rng(0)
    times = np.arange(1000) / 100.0 + rng.uniform(-0.001, 0.001, 1000)  # 10 s with 1 ms jitter
    arrive(f, clock, times)
    assert 595 <= f.pushes <= 601
    assert server.flushes == f.pushes  # each one sent at once, not at the end of viser's window
    shown = [s for s, _ in pushed]
    assert shown == sorted(shown) and len(set(shown)) == len(shown)
    gaps = np.diff(times[np.array(shown) - 1])
    assert gaps.min() > 0.0075 and gaps.max() < 0.0225  # one or two sample periods apart (± jitter)
    assert node.wxyz == pytest.approx(tuple(quat(shown[-1] - 1)), abs=1e-12)


@pytest.mark.parametrize("rate", [20.0, 50.0])
def test_a_slower_source_has_every_sample_shown(rate):
    f, clock, node, server, pushed = feed()
    arrive(f, clock, np.arange(200) / rate)
    assert f.pushes == 200


def test_a_fast_source_is_thinned_to_the_pose_rate():
    f, clock, node, server, pushed = feed(rate_hz=60.0)
    arrive(f, clock, np.arange(5000) / 1000.0)  # 5 s at 1 kHz
    assert 299 <= f.pushes <= 301


def test_after_a_pause_the_grid_restarts_instead_of_bursting():
    f, clock, node, server, pushed = feed()
    arrive(f, clock, np.arange(100) / 100.0)
    before = f.pushes
    arrive(f, clock, 5.0 + np.arange(100) / 100.0, start=100)  # 4 s without samples, then 1 s more
    assert 59 <= f.pushes - before <= 61


def test_the_refresh_loop_shows_the_last_sample_when_the_source_stops():
    f, clock, node, server, pushed = feed()
    arrive(f, clock, [0.0, 0.010])  # the second falls between slots
    assert f.samples_shown == 1
    clock.now += 0.005
    f.refresh(quat(1), 2)
    assert f.samples_shown == 1  # the source is not idle yet: its next sample will be shown
    clock.now += 0.05
    f.refresh(quat(1), 2)
    assert f.samples_shown == 2 and node.wxyz == pytest.approx(tuple(quat(1)), abs=1e-12)
    f.refresh(quat(0), 1, force=True)
    assert f.samples_shown == 2  # never back to an older pose


def test_a_replay_timeline_gets_whatever_it_shows_even_backwards():
    f, clock, node, server, pushed = feed(attached=False)  # no live pipeline: the refresh loop feeds it
    for i in (10, 11, 3, 3):  # play, then seek back
        f.refresh(quat(i), i)
        assert node.wxyz == pytest.approx(tuple(quat(i)), abs=1e-12)


def test_the_pose_is_tared_like_the_instruments():
    d = Display()
    f, clock, node, server, pushed = feed(display=d)
    q = rot.euler_to_quat(0.3, -0.2, 1.0)
    d.level(q)
    d.zero_heading(q)
    f(Snap(q, 1))
    assert node.wxyz == pytest.approx(tuple(d.apply(q)), abs=1e-12)
    d.clear_tare()
    f.refresh(q, 1, force=True)  # a tare change is shown at once
    assert node.wxyz == pytest.approx(tuple(q), abs=1e-12)


class Nothing(Source):
    kind = "replay"

    def samples(self, stop):
        return iter(())

    def status(self):
        return {"kind": self.kind}

    def close(self):
        pass


def sample(i):
    R = rot.euler_to_dcm(0.1, 0.2, 0.3)
    return ImuSample(0.01 * i, np.zeros(3), R.T @ [0, 0, -9.81], R.T @ [20.0, 0.0, 40.0])


def test_listeners_are_called_after_each_sample_and_a_failing_one_is_dropped(caplog):
    p = Pipeline(Nothing(), "default")
    seen = []
    p.add_listener(lambda s: seen.append((s.samples, tuple(s.q))))

    def broken(s):
        raise RuntimeError("boom")

    p.add_listener(broken)
    with caplog.at_level(logging.ERROR):
        for i in range(3):
            p.process(sample(i))
    assert [n for n, _ in seen] == [1, 2, 3]
    assert seen[-1][1] == pytest.approx(tuple(p.latest().q))
    assert len([r for r in caplog.records if "listener" in r.getMessage()]) == 1  # said once, then removed
    assert p.latest().samples == 3 and p.latest().flags["initialising"] is False


def test_the_dashboard_body_follows_a_sample_before_any_refresh():
    from ahrs_viz.dashboard.app import Dashboard

    p = Pipeline(Nothing(), "default")
    dash = Dashboard(p, port=0, refresh_hz=1.0)
    try:
        dash.start()
        p.process(sample(0))
        assert dash.body.wxyz == pytest.approx(tuple(p.latest().q), abs=1e-9)
    finally:
        dash.stop()
        p.stop()
