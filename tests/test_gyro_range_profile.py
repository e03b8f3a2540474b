"""The gyro's full scale from the device profile reaches the default filter (issue 20): a recording
that names its profile, a file read with ``--config`` and a live device with ``--config`` give the
filter ``gyro_range``, so a clipped gyro is known at its real limit."""

import dataclasses
import json

import numpy as np
import pytest
from cli_proc import run_cli

from ahrs_viz import fusion
from ahrs_viz.batch import run_filter
from ahrs_viz.formats import load, recording
from ahrs_viz.sensors import profiles
from ahrs_viz.sensors.protocols.raw import RawEncoder
from ahrs_viz.sim.simulator import simulate

RANGE_DPS = 500.0
TUMBLE = """description: a board tumbled faster than its gyro's range
vehicle: board
start: {altitude_m: 0.75, heading_deg: 0}
segments:
  - still: {duration_s: 3}
  - rates: {p_dps: 800, q_dps: 300, duration_s: 0.4}
  - rates: {r_dps: -150, q_dps: 40, duration_s: 3}
  - rates: {q_dps: -700, r_dps: 500, duration_s: 0.4}
  - still: {duration_s: 3}
"""


def board(range_dps=RANGE_DPS, offset=(0.0, 0.0, 0.0)):
    """minimu9-v5 with a gyro full scale of ``range_dps``."""
    p = profiles.shipped_profile("minimu9-v5")
    return dataclasses.replace(
        p, name="fast-board", gyroscope=dataclasses.replace(p.gyroscope, range_dps=range_dps, offset=offset)
    )


@pytest.fixture(scope="module")
def tumble(tmp_path_factory):
    path = tmp_path_factory.mktemp("maneuvers") / "tumble.yaml"
    path.write_text(TUMBLE)
    return simulate(str(path), 10.0, 200.0, seed=3)  # (unclipped: the board's encoder clips it)


def write_recording(path, data, profile):
    """``data`` as the board with ``profile`` sends it (the raw protocol in counts, its gyro clipped at
    the full scale), recorded with the profile in the header as the live source records it."""
    enc = RawEncoder(profile, field_ut=50.0)
    header = {"protocol": "raw", "profile": profile.name, "port": "test", "baud": "", "start": "-"}
    header["profile_data"] = json.dumps(profile.to_dict(), separators=(",", ":"), sort_keys=True)
    with open(path, "w", encoding="ascii") as f:
        f.write(recording.header_text(header))
        for i in range(len(data)):
            for line in enc.frame(float(data.t[i] - data.t[0]), data.sample(i)):
                f.write(recording.entry_text(float(data.t[i] - data.t[0]), "L", line))
    return path


def test_the_profile_says_where_its_decoded_gyro_clips():
    assert board().gyro_limit_dps() == RANGE_DPS
    # a zero offset taken off moves a reading at the limit that much below the full scale
    p = board(offset=(3.0, -10.0, 0.0))
    assert p.gyro_limit_dps() == pytest.approx(RANGE_DPS - 10.0 * p.gyroscope.gain_dps)


def test_with_gyro_range_sets_it_only_where_a_filter_takes_it_and_it_is_unset():
    assert fusion.with_gyro_range("default", None, 500.0).gyro_range == 500.0
    mine = fusion.filter_class("default").Params(gyro_range=300.0, tau_acc=2.0)
    assert fusion.with_gyro_range("default", mine, 500.0) is mine  # the user's own value wins
    kept = fusion.with_gyro_range("default", fusion.filter_class("default").Params(tau_acc=2.0), 500.0)
    assert kept.gyro_range == 500.0 and kept.tau_acc == 2.0
    assert fusion.with_gyro_range("ekf", None, 500.0) is None  # no such parameter: unchanged
    assert fusion.with_gyro_range("default", None, None) is None


def test_a_recording_that_names_its_profile_gives_the_filter_its_gyro_range(tmp_path, tumble):
    path = write_recording(tmp_path / "fast.rec", tumble, board())
    data = load(path)
    assert data.meta["gyro_range_dps"] == RANGE_DPS
    assert np.degrees(np.abs(data.gyr).max()) == pytest.approx(RANGE_DPS, rel=1e-3)  # it did clip
    q, _ = run_filter("default", data)
    known = fusion.create("default", gyro_range=RANGE_DPS).run(data.t, data.gyr, data.acc, data.mag)
    unknown = fusion.create("default").run(data.t, data.gyr, data.acc, data.mag)
    assert np.array_equal(q, known)
    assert not np.allclose(known, unknown, atol=1e-6)  # (the range changes the estimate here)
    # a profile the user gives overrides the header's
    data2 = load(path, config=board(range_dps=2000.0))
    assert data2.meta["gyro_range_dps"] == 2000.0


def test_process_uses_the_recordings_profile(tmp_path, tumble):
    path = write_recording(tmp_path / "fast.rec", tumble, board())
    out = tmp_path / "est.csv"
    r = run_cli("process", path, "--output", out)
    assert r.returncode == 0, r.stderr
    rows = np.loadtxt(out, delimiter=",", skiprows=1)
    data = load(path)
    known = fusion.create("default", gyro_range=RANGE_DPS).run(data.t, data.gyr, data.acc, data.mag)
    unknown = fusion.create("default").run(data.t, data.gyr, data.acc, data.mag)
    written = rows[:, 1:5]
    assert np.abs(written - known).max() < 1e-5 < np.abs(written - unknown).max()


def test_a_live_device_with_a_profile_gives_every_filter_its_range(tumble):
    from ahrs_viz.pipeline import Pipeline
    from ahrs_viz.sources.replay import ReplaySource

    p = Pipeline(ReplaySource(tumble), "default", gyro_range_dps=RANGE_DPS)
    assert p.filter.params.gyro_range == RANGE_DPS
    p.set_filter("dcm")
    p.set_filter("default")  # switched back from the dashboard: still the device's range
    assert p.filter.params.gyro_range == RANGE_DPS
    p.set_compare(["default"])
    assert p.compare["decoupled"].params.gyro_range == RANGE_DPS
    assert Pipeline(ReplaySource(tumble), "default").filter.params.gyro_range == 0.0  # none: unknown


def test_a_replay_runs_its_filters_with_the_recordings_range(tmp_path, tumble):
    from ahrs_viz.replay.session import run_track

    data = load(write_recording(tmp_path / "fast.rec", tumble, board()))
    track = run_track("default", data)
    assert track.params.gyro_range == RANGE_DPS
    assert run_track("default", tumble).params.gyro_range == 0.0  # a file without a profile: unknown
