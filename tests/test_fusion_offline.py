"""The offline (forward-backward) estimate: the recording read backwards is the same motion, the
combination beats the causal filter on real data, any filter can be smoothed, and the CLI's
``process --offline`` / ``eval --offline`` give it."""

import numpy as np
import pytest
from cli_proc import run_cli
from conftest import broad_trial
from test_fusion_decoupled import synthesize

from ahrs_viz import formats, fusion, metrics, offline
from ahrs_viz import rotation as rot

RATE = 100.0


def test_the_reversed_recording_integrates_to_the_same_attitudes():
    t = np.arange(2000) / RATE
    q = rot.euler_to_quat(1.2 * np.sin(0.7 * t), 0.5 * np.sin(1.1 * t), 3.0 * np.sin(0.4 * t))  # fast
    t, gyr, acc, mag = synthesize(q, RATE, noise=(0.0, 0.0, 0.0))
    f = fusion.create("quaternion")
    f.reset(q[-1])
    tb, gb, ab, mb = offline.reverse(t, gyr, acc, mag)
    assert np.all(np.diff(tb) > 0)
    back = f.run(tb, gb, ab, mb)[::-1]
    # a gyro read a sample late would be off by ~ω dt (0.03 rad here); the shift makes it exact
    assert metrics.rmse_deg(back, q)["total_rmse_deg"] < 1e-6


@pytest.mark.parametrize("prefix", ["02", "07"])
def test_offline_beats_the_causal_filter_on_broad(prefix):
    """Slow and fast rotation: the forward pass has its start-up, the backward pass its own; each
    fills the other's (BROAD 02 1.39° causal, 1.10° offline; 07 1.59°, 1.39°)."""
    d = formats.load(broad_trial(prefix))
    causal = fusion.create("default").run(d.t, d.gyr, d.acc, d.mag)
    smooth = offline.smooth("default", d.t, d.gyr, d.acc, d.mag)
    c = metrics.rmse_deg(causal, d.ref_q, d.movement)["total_rmse_deg"]
    s = metrics.rmse_deg(smooth, d.ref_q, d.movement)["total_rmse_deg"]
    assert s < 0.9 * c, (s, c)


def test_the_drift_through_a_magnet_is_taken_out(monkeypatch):
    """A magnet in the room (31): the backward pass meets it first and drifts through it (4.8°
    alone); with the drift taken out the combination stays near the causal estimate (1.62° causal,
    1.76° offline), without it it does not (2.54°)."""
    d = formats.load(broad_trial("31"))
    causal = fusion.create("default").run(d.t, d.gyr, d.acc, d.mag)
    c = metrics.rmse_deg(causal, d.ref_q, d.movement)["total_rmse_deg"]
    s = metrics.rmse_deg(offline.smooth("default", d.t, d.gyr, d.acc, d.mag), d.ref_q, d.movement)
    monkeypatch.setattr(offline, "UNDRIFT", False)
    raw = metrics.rmse_deg(offline.smooth("default", d.t, d.gyr, d.acc, d.mag), d.ref_q, d.movement)
    assert s["total_rmse_deg"] < 1.2 * c < raw["total_rmse_deg"], (s, c, raw)


@pytest.mark.parametrize("name", ["ekf", "mahony", "madgwick"])
def test_any_filter_can_be_smoothed(name):
    t = np.arange(1500) / RATE
    q = rot.euler_to_quat(0.3 * np.sin(0.3 * t), 0.2 * np.sin(0.5 * t), 1.0 * np.sin(0.2 * t))
    t, gyr, acc, mag = synthesize(q, RATE, seed=2)
    out = offline.smooth(name, t, gyr, acc, mag)
    assert out.shape == (len(t), 4) and np.all(np.isfinite(out))
    assert metrics.rmse_deg(out, q)["total_rmse_deg"] < 5.0
    assert offline.smooth(name, t[:0], gyr[:0], acc[:0], mag[:0]).shape == (0, 4)


def test_process_and_eval_offline_on_a_recording(tmp_path):
    rec = tmp_path / "sim.csv"
    r = run_cli("simulate", "--maneuver", "desk", "--seconds", "30", "--rate", "50", "--seed", "1", "--output", rec)
    assert r.returncode == 0, r.stderr
    out = tmp_path / "est.csv"
    r = run_cli("process", rec, "--offline", "--output", out)
    assert r.returncode == 0, r.stderr
    assert "offline estimates" in r.stderr
    rows = np.loadtxt(out, delimiter=",", skiprows=1)
    assert rows.shape[1] == 8 and np.all(np.isfinite(rows))
    r = run_cli("eval", rec, "--offline", "--json")
    assert r.returncode == 0, r.stderr
    import json

    assert json.loads(r.stdout)["total_rmse_deg"] < 3.0


def test_replay_offline_replaces_the_main_track():
    from ahrs_viz.commands.replay import offline_track
    from ahrs_viz.replay import session_from_data
    from ahrs_viz.sim.simulator import simulate

    d = simulate("desk", 30.0, 50.0, seed=1)
    s = session_from_data(d, ["default"])
    offline_track(s)
    track = s.tracks[s.main]
    expected = offline.smooth("default", d.t, d.gyr, d.acc, d.mag)
    assert np.allclose(track.q, expected)
    assert np.allclose(track.errors["total"], metrics.error_angles(expected, d.ref_q)["total"], equal_nan=True)
