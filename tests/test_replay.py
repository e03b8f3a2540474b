"""The replay: a file pre-computed and indexed; seeking, playing, markers, metrics, damage, export."""

import gzip
import io
import math

import numpy as np
import pytest
from conftest import broad_trial
from replay_data import DISTURBED, GAP, REST1, REST2, events_data

from ahrs_viz import batch, formats, metrics
from ahrs_viz.commands import TerminalProgress
from ahrs_viz.errors import UserError
from ahrs_viz.formats import recording
from ahrs_viz.formats.plain_csv import write_csv
from ahrs_viz.replay import Player, open_replay, session_from_data
from ahrs_viz.replay import export as ex
from ahrs_viz.replay.player import CACHE_TRACKS
from ahrs_viz.replay.session import CHECKPOINT_EVERY
from ahrs_viz.sensors.protocols import raw


class Clock:
    def __init__(self):
        self.now = 1000.0

    def __call__(self):
        return self.now


@pytest.fixture(scope="module")
def data():
    return events_data()


@pytest.fixture(scope="module")
def session(data):
    return session_from_data(data, ["default", "mahony"])


def test_seeking_to_t_shows_the_batch_estimate_at_t(session, data):
    q_batch, _ = batch.run_filter("default", data)
    player = Player(session, playing=False)
    for t in (0.0, 3.21, 7.777, 12.2, 19.99):
        player.seek(t)
        s = player.latest()
        i = int(np.flatnonzero(data.t - data.t[0] <= t + 1e-6)[-1])  # the last sample at t or before
        assert s.t == data.t[i]
        assert s.q == pytest.approx(q_batch[i], abs=1e-12)
        assert s.ref_q == pytest.approx(data.ref_q[i])
        assert s.source["position_s"] == pytest.approx(data.t[i], abs=0.01)
        assert set(s.compare) == {"mahony"}


def test_play_after_a_scrub_continues_from_there_at_the_speed_chosen():
    clock = Clock()
    s = session_from_data(events_data(), ["default"])
    p = Player(s, clock=clock, loop=False)
    clock.now += 2.0
    assert p.position() == pytest.approx(2.0)
    p.seek(10.0)  # dragging while playing: playing goes on from there
    clock.now += 1.5
    assert p.position() == pytest.approx(11.5)
    p.set_speed(2.0)
    clock.now += 1.0
    assert p.position() == pytest.approx(13.5)
    p.pause()
    clock.now += 5.0
    assert p.position() == pytest.approx(13.5)
    p.seek(4.0)  # scrubbing while paused stays paused ...
    clock.now += 1.0
    assert p.position() == pytest.approx(4.0) and not p.playing
    p.play()  # ... and play resumes from the instant scrubbed to
    clock.now += 0.5
    assert p.position() == pytest.approx(5.0)
    clock.now += 100.0  # the end, without loop: stop there
    assert p.position() == pytest.approx(s.duration) and not p.playing
    p.play()  # play at the end starts again
    assert p.position() == 0.0 and p.playing


def test_loop_wraps_and_counts_and_steps_move_by_a_sample_or_a_second():
    clock = Clock()
    s = session_from_data(events_data(), ["default"])
    p = Player(s, clock=clock, loop=True)
    period = s.duration + 1.0 / s.rate
    clock.now += 2 * period + 3.0
    assert p.position() == pytest.approx(3.0) and p.loops == 2 and p.playing
    i = p.index()
    assert p.step(1) == i + 1 and not p.playing
    assert p.step(-3) == i - 2
    assert s.time_of(p.step_seconds(1.0)) == pytest.approx(s.time_of(i - 2) + 1.0, abs=0.011)
    p.seek(GAP[0] - 0.005)
    assert s.time_of(p.step(1)) >= GAP[1]  # a sample step crosses the gap


def test_markers_are_where_the_rest_the_disturbance_and_the_gap_are(session):
    by_kind = {}
    for m in session.markers:
        by_kind.setdefault(m.kind, []).append(m)
    assert set(by_kind) == {"rest", "mag", "gap"}
    rest = by_kind["rest"]
    assert len(rest) == 2
    assert rest[0].start == pytest.approx(REST1[0], abs=0.3) and rest[0].end == pytest.approx(REST1[1], abs=0.3)
    assert rest[1].start == pytest.approx(REST2[0], abs=0.3) and rest[1].end == pytest.approx(REST2[1], abs=0.1)
    (mag,) = by_kind["mag"]
    assert mag.start == pytest.approx(DISTURBED[0], abs=0.1) and mag.end == pytest.approx(DISTURBED[1], abs=0.1)
    assert "50%" in mag.detail
    (gap,) = by_kind["gap"]
    assert gap.start == pytest.approx(GAP[0], abs=0.02) and gap.end == pytest.approx(GAP[1], abs=0.02)
    # The lamps at an instant say the same as the markers
    p = Player(session, playing=False)
    p.seek(9.0)
    assert p.latest().flags["mag_disturbed"] and not p.latest().flags["rest"]
    p.seek(2.0)
    assert p.latest().flags["rest"] and not p.latest().flags["mag_disturbed"]


def test_range_metrics_equal_rmse_deg_over_that_slice(session, data):
    q_batch, _ = batch.run_filter("default", data)
    t = data.t - data.t[0]
    for t0, t1 in ((0.0, 20.0), (6.0, 11.0), (8.5, 8.6), (12.1, 12.4)):
        sl = (t >= t0 - 1e-6) & (t <= t1 + 1e-6)
        expected = metrics.rmse_deg(q_batch[sl], data.ref_q[sl])
        got = session.metrics("decoupled", t0, t1)
        assert got["samples"] == expected["samples"]
        for k in ("total_rmse_deg", "heading_rmse_deg", "inclination_rmse_deg"):
            assert (math.isnan(got[k]) and math.isnan(expected[k])) or got[k] == pytest.approx(expected[k], rel=1e-12)
    whole = session.metrics("mahony")
    assert whole == metrics.rmse_deg(batch.run_filter("mahony", data)[0], data.ref_q)
    table = session.metrics_table(6.0, 11.0)
    assert [r["filter"] for r in table] == ["decoupled", "mahony"]


def test_filter_state_at_an_instant_is_the_filter_run_up_to_it(session, data):
    rng = np.random.default_rng(1)
    for i in sorted(rng.integers(0, len(data), 6)) + [CHECKPOINT_EVERY - 1, CHECKPOINT_EVERY, len(data) - 1]:
        for name in ("decoupled", "mahony"):
            st = session.filter_state(i, name)
            assert st["name"] == name
            c = session._cursor.est.filter
            assert c.quaternion == pytest.approx(session.tracks[name].q[i], abs=1e-9)


def test_compare_switch_params_and_reset_recompute_the_whole_file(data):
    p = Player(session_from_data(data, ["default"]), playing=False)
    assert p.set_compare(["mahony", "dcm"]) == ["mahony", "dcm"]
    p.seek(7.0)
    assert set(p.latest().compare) == {"mahony", "dcm"}
    assert p.history.snapshot(last=10)["cmp_q"][:, :8] == pytest.approx(
        np.hstack([p.session.tracks["mahony"].q, p.session.tracks["dcm"].q])[p.index() - 9 : p.index() + 1]
    )
    p.set_filter("mahony", wait=True)  # a compared filter becomes the main one; the old main one goes
    assert p.filter_name == "mahony" and p.compare_names == ["dcm"]
    before = p.session.tracks["mahony"].q.copy()
    for kp in (0.5, 0.6, 0.7, 0.8, 0.9, 1.0):  # a dragged slider: the runs kept stay bounded
        p.set_params(kp=kp, wait=True)
    assert len(p._cache) <= CACHE_TRACKS
    p.set_params(kp=5.0, wait=True)
    assert p.session.tracks["mahony"].params.kp == 5.0
    assert not np.allclose(p.session.tracks["mahony"].q, before)
    p.seek(10.0)
    i = p.index()
    keep = p.session.tracks["mahony"].q[:i].copy()
    p.reset()  # a fresh filter from the instant shown: the past stays, the rest starts again
    tr = p.session.tracks["mahony"]
    assert tr.q[:i] == pytest.approx(keep) and tr.resets == [i]
    assert p.session.filter_state(i + 5, "mahony") and session_cursor_q(p) == pytest.approx(tr.q[i + 5], abs=1e-9)
    with pytest.raises(UserError):
        p.set_compare(["nonesuch"])


def session_cursor_q(p):
    return p.session._cursor.est.filter.quaternion


def test_a_cut_or_partly_corrupt_csv_opens_up_to_the_damage_with_a_warning(tmp_path, data):
    path = tmp_path / "d.csv"
    write_csv(path, data)
    lines = path.read_text().splitlines(keepends=True)
    lines[301] = "1.0,2.0,not a number\n"  # header is line 1: this is line 302, sample 300
    path.write_text("".join(lines)[:-25])  # and the last line cut mid-way
    s = open_replay(path)
    assert len(s) == len(data) - 2
    assert any(":302:" in w for w in s.warnings) and any(f":{len(lines)}:" in w for w in s.warnings)
    bad = [m for m in s.markers if m.kind == "bad"]
    assert len(bad) == 2 and bad[0].start == pytest.approx(data.t[300], abs=0.011)
    assert "line 302" in bad[0].detail and "cut off" in bad[1].detail
    # a gzip file cut in the middle: the rows before the cut
    gz = tmp_path / "d.csv.gz"
    write_csv(gz, data)
    raw_bytes = gz.read_bytes()
    gz.write_bytes(raw_bytes[: len(raw_bytes) // 2])
    s = open_replay(gz)
    assert 0 < len(s) < len(data)
    assert s.data.t == pytest.approx(data.t[: len(s)], abs=1e-6)
    assert any("cut off" in w and ": read up to line" in w for w in s.warnings)


def _write_recording(path, data, bad_every=0, cut=False):
    clock = Clock()
    with recording.RecordingWriter(path, protocol="raw", clock=clock) as w:
        w.write_event(clock.now, "connected")
        for i in range(len(data)):
            clock.now += 0.01
            w.write_line(clock.now, raw.encode(data.t[i], data.gyr[i], data.acc[i], data.mag[i]))
            if bad_every and i % bad_every == bad_every - 1:
                w.write_line(clock.now, b"\x00garbage", bad=True)
    if cut:
        path.write_bytes(path.read_bytes()[:-7])


def test_a_damaged_recording_opens_with_bad_lines_marked(tmp_path, data):
    path = tmp_path / "r.rec"
    _write_recording(path, data, bad_every=500, cut=True)
    s = open_replay(path)
    assert len(s) == len(data) - 1
    assert any("ends mid-line" in w for w in s.warnings)
    bad = [m for m in s.markers if m.kind == "bad"]
    assert len(bad) == len(data) // 500
    assert bad[0].start == pytest.approx(data.t[500], abs=0.02) and "not a $RAW line" in bad[0].detail


def test_a_recording_cut_decodes_to_exactly_the_samples_of_the_range(tmp_path, data):
    src = tmp_path / "r.rec"
    _write_recording(src, data, bad_every=300)
    out = tmp_path / "cut.rec"
    n = ex.export_recording(src, 6.0, 9.0, out)
    whole, cut = formats.load(src), formats.load(out)
    t = whole.t - whole.t[0]
    sl = (t >= 6.0 - 1e-6) & (t <= 9.0 + 1e-6)
    assert len(cut) == n == int(sl.sum())
    assert cut.t == pytest.approx(whole.t[sl]) and cut.acc == pytest.approx(whole.acc[sl])
    # the gyro, up to the bias the calibration stage learns at rest (stateful: a cut starts afresh)
    raw_whole, raw_cut = formats.load(src, calibrated=False), formats.load(out, calibrated=False)
    assert raw_cut.gyr == pytest.approx(raw_whole.gyr[sl])
    assert cut.meta["bad_lines"] == 1  # the one rejected line inside the range, kept
    assert "cut_from" in recording.read_recording(out).header
    csv = tmp_path / "cut.csv"
    assert ex.export_csv(whole, 6.0, 9.0, csv) == n
    assert formats.load(csv).acc == pytest.approx(whole.acc[sl], rel=1e-6)
    with pytest.raises(UserError, match="only a recording"):
        ex.export_recording(csv, 0.0, 1.0, tmp_path / "x.rec")


def test_the_terminal_progress_draws_a_bar_only_on_a_terminal():
    class Tty(io.StringIO):
        def isatty(self):
            return True

    tty, pipe = Tty(), io.StringIO()
    clock = Clock()
    bars = [TerminalProgress(tty, clock=clock), TerminalProgress(pipe, clock=clock)]
    for f in (0.0, 0.5, 1.0):
        clock.now += 1.0
        for b in bars:
            b(f, "running decoupled")
    for b in bars:
        b.done()
    assert "[##############..............]  50% running decoupled" in tty.getvalue()
    assert "100%" in tty.getvalue() and pipe.getvalue() == ""
    seen = []
    open_replay_data = events_data()
    session_from_data(open_replay_data, ["default"], progress=lambda f, w: seen.append((f, w)))
    fractions = [f for f, _ in seen]
    assert fractions == sorted(fractions) and fractions[-1] == 1.0 and any("decoupled" in w for _, w in seen)


def test_open_replay_reads_every_format_and_refuses_unknown_filters(tmp_path, data):
    path = tmp_path / "d.csv.gz"
    write_csv(path, data)
    with gzip.open(path, "rt") as f:
        assert f.readline()
    s = open_replay(path, ["dcm", "default"])
    assert s.filters == ["dcm", "decoupled"] and s.has_reference
    with pytest.raises(UserError, match="unknown filter"):
        open_replay(path, ["nonesuch"])


def test_broad_trial_opens_with_its_disturbance_marked():
    s = open_replay(broad_trial("34_"), ["default"])
    mags = [m for m in s.markers if m.kind == "mag"]
    assert mags and 40 < mags[0].start < 50 and 90 < mags[-1].end < 105  # the magnet is near from ~45 s to ~100 s
    assert s.metrics()["samples"] > 20000
