"""The dashboard's calibration mode without a browser: the magnetometer cloud, its coverage and fit,
the six-position walk-through, and saving into a profile (composed with what the source applied,
only inside the allowed folders)."""

import os

import numpy as np
import pytest

from ahrs_viz import rotation as rot
from ahrs_viz.dashboard import calibration_mode as cm
from ahrs_viz.errors import UserError
from ahrs_viz.pipeline import Pipeline
from ahrs_viz.rest import detect_rest
from ahrs_viz.samples import GRAVITY, ImuData, ImuSample
from ahrs_viz.sensors import calibration as cal
from ahrs_viz.sensors.calibration_store import safe_profile_path
from ahrs_viz.sensors.device import CalibrationStage
from ahrs_viz.sensors.profiles import load_profile, profile_from_dict
from ahrs_viz.sim.simulator import Simulator
from ahrs_viz.sources.replay import ReplaySource


def run_through(model, data, every=25, mode="magnetometer"):
    """The pipeline fed sample by sample, the model reading its history as the dashboard's refresh does."""
    p = Pipeline(ReplaySource(data), "default")
    model.set_mode(mode, p.history)
    for i in range(len(data)):
        p.process(data.sample(i))
        if i % every == 0:
            model.feed_history(p.history)
    model.feed_history(p.history)
    return p


@pytest.fixture(scope="module")
def turns():
    return Simulator("calibration-turns", 50.0, seed=7, profile="iron").run(10**7, until_pass_end=True)


def test_the_cloud_grows_the_missing_directions_shrink_and_the_fit_matches_the_cli(turns, tmp_path):
    model = cm.CalibrationModel(folders=(str(tmp_path),))
    half = turns.slice(0, 900)  # the first level turn and a little: a band, not the sphere
    run_through(model, half)
    c = model.mag
    assert c.n > 100 and c.fit is None
    early = c.coverage()
    assert early.score < 0.5 and len(early.missing) > 50
    assert "grey dots" in cm.mag_status_html(c)
    model.restart()
    run_through(model, turns)
    assert c.fit is not None and c.coverage().score > 0.8
    direct = cal.fit_ellipsoid(turns.mag)
    assert np.linalg.norm(c.fit.h - direct.h) < 0.01 * direct.field
    assert np.abs(c.fit.S - direct.S).max() < 0.01
    s = cm.mag_scene(c)
    assert s.raw.shape == (c.n, 3) and len(s.missing) == int(round(100 * (1 - c.coverage().score)))
    assert np.linalg.norm(s.corrected, axis=1) == pytest.approx(np.full(c.n, cm.SPHERE_SCALE), rel=0.01)
    # the ellipsoid drawn is where the raw samples are: each raw sample lies on it
    r = np.linalg.norm(c.fit.apply(c.points), axis=1) / c.fit.field
    assert np.abs(r - 1).max() < 0.01
    assert s.ellipsoid.shape[1:] == (2, 3)
    assert "Fitted" in cm.mag_status_html(c)


def test_save_writes_the_profile_that_calibrate_would_and_refuses_other_folders(turns, tmp_path):
    model = cm.CalibrationModel(folders=(str(tmp_path),))
    run_through(model, turns)
    msg = model.save("mag", "board.yaml")
    assert msg.startswith(f"magnetometer written to {tmp_path / 'board.yaml'}") and "--config board.yaml" in msg
    saved = load_profile(str(tmp_path / "board.yaml")).calibration().mag
    assert np.linalg.norm(saved.h - model.mag.fit.h) < 1e-4
    for bad in ("../outside.yaml", "/etc/ahrs.yaml", "board.txt", "", "nofolder/x.yaml"):
        with pytest.raises(UserError):
            model.save("mag", bad)
    os.symlink("/tmp", tmp_path / "link")
    with pytest.raises(UserError, match="outside"):
        safe_profile_path("link/x.yaml", [tmp_path])
    (tmp_path / "sub").mkdir()
    assert safe_profile_path("sub/x.yml", [tmp_path]) == (tmp_path / "sub" / "x.yml").resolve()
    with pytest.raises(UserError, match="accelerometer|six poses"):
        model.save("accel", "board.yaml")


def test_a_fit_on_top_of_the_applied_calibration_and_mounting_is_composed_and_applied_live(tmp_path):
    """The samples the dashboard sees went through the profile's calibration and mounting; what it
    saves is the calibration of the raw field in board axes, the same as a fit of the raw samples."""
    rng = np.random.default_rng(3)
    n = 3000
    q = rot.quat_normalize(rng.normal(size=(n, 4)))
    field = np.array([26.7, 0.0, 38.0])
    D = np.array([[1.1, 0.04, 0.0], [0.04, 0.93, 0.02], [0.0, 0.02, 1.0]])
    h = np.array([9.0, -4.0, 6.0])
    board = np.einsum("nji,j->ni", rot.quat_to_dcm(q), field)
    raw = board @ D.T + h + rng.normal(0, 0.05, (n, 3))
    path = tmp_path / "b.yaml"  # the user's profile: the one the live session was started with
    path.write_text(
        "name: b\nunits: si\nmounting: +y-x+z\nmagnetometer:\n  hard_iron: [2.0, 0.0, -1.0]\n"
        "  soft_iron: [[1.02, 0, 0], [0, 0.98, 0], [0, 0, 1.0]]\n"
    )
    stage = CalibrationStage(load_profile(str(path)))
    seen = np.array([stage.apply(ImuSample(0.0, np.zeros(3), np.zeros(3), m)).mag for m in raw])
    model = cm.CalibrationModel(stage=lambda: stage, folders=(str(tmp_path),))
    model.set_mode("magnetometer")
    model.mag.feed(seen)
    model.mag.try_fit()
    total = model.composed("mag")
    direct = cal.fit_ellipsoid(raw)
    assert np.linalg.norm(total.h - h) < 0.01 * np.linalg.norm(field) and np.linalg.norm(direct.h - h) < 0.05
    m_cal = total.apply(raw)
    assert np.std(np.linalg.norm(m_cal, axis=1)) < 0.1  # a sphere: the raw field calibrated
    msg = model.save("mag", str(path))
    assert msg.endswith("applied now") and stage.calibration.mag == total
    after = np.array([stage.apply(ImuSample(0.0, np.zeros(3), np.zeros(3), m)).mag for m in raw[:50]])
    reloaded = CalibrationStage(load_profile(str(path)))
    assert reloaded.mounting is not None  # the rest of the profile is kept
    again = np.array([reloaded.apply(ImuSample(0.0, np.zeros(3), np.zeros(3), m)).mag for m in raw[:50]])
    assert np.allclose(after, again, atol=1e-4)  # live and a later --config agree
    assert model.mag.n == 0  # the cloud starts again on the now calibrated samples


def test_the_six_position_walkthrough_guides_captures_and_saves_in_board_axes(tmp_path):
    d = Simulator("six-positions", 50.0, seed=2).run(10**7, until_pass_end=True)
    p = profile_from_dict(
        {
            "name": "b",
            "units": "si",
            "mounting": "-x-y+z",
            "accelerometer": {"bias": [0.1, 0.0, 0.0], "scale": [1.0, 1.0, 1.02]},
        }
    )
    stage = CalibrationStage(p)
    M = stage.mounting
    # the raw board-axis readings that give the simulated body-axis ones after the stage
    a_board = d.acc @ M  # body = M board
    raw_acc = a_board / np.array([1.0, 1.0, 1.02]) + [0.1, 0.0, 0.0]
    seen = np.array([stage.apply(ImuSample(0.0, g, a)).acc for g, a in zip(d.gyr @ M, raw_acc, strict=True)])
    assert np.allclose(seen, d.acc, atol=1e-9)
    model = cm.CalibrationModel(stage=lambda: stage, folders=(str(tmp_path),))
    w = model.accel
    states, captured = [], []
    for i in range(0, len(d), 10):
        st = w.feed(d.t[i : i + 10], d.gyr[i : i + 10], seen[i : i + 10])
        states.append(dict((n, s) for n, _, s in w.steps()))
        if st.ready:
            captured.append(w.capture())
    assert captured == [f"'{p.name}' captured" for p in cal.POSES]  # in the order it asked for them
    assert any(s["level"] == "here" for s in states) and states[-1] == {p.name: "done" for p in cal.POSES}
    assert "all six poses captured" in cm.accel_status_html(w) and "Fitted" in cm.accel_status_html(w)
    total = model.composed("accel")
    # applied to the raw board readings, it gives 1 g in every pose (within the sensor's own errors)
    fixed = total.apply(raw_acc)
    rest = detect_rest(d.t, d.gyr, d.acc)
    assert np.sqrt(np.mean((np.linalg.norm(fixed[rest], axis=1) - GRAVITY) ** 2)) < 0.04  # the noise: 0.026
    assert total.bias[0] == pytest.approx(0.1, abs=0.02) and total.scale[2] == pytest.approx(1.02, abs=0.003)
    assert model.save("accel", "acc.yaml").endswith("applied now")
    assert load_profile(str(tmp_path / "acc.yaml")).calibration().accel.scale == pytest.approx(total.scale)


def test_the_pose_ghost_shows_the_pose_asked_for_and_the_gyro_bias_learnt_can_be_saved(tmp_path):
    for pose in cal.POSES:
        q = cm.pose_attitude(pose, yaw=0.7)
        f_body = rot.quat_rotate(rot.quat_conjugate(q), [0.0, 0.0, -GRAVITY])  # specific force at rest
        assert cal.classify_pose(f_body) == pose
        if abs(pose.direction[0]) < 0.5:  # the heading is kept where it is defined
            assert rot.quat_to_euler(q)[2] == pytest.approx(0.7, abs=1e-6)
    stage = CalibrationStage(
        profile_from_dict({"name": "g", "units": "si", "gyroscope": {"bias": [0.01, 0, 0]}}), learn_gyro_bias=True
    )
    model = cm.CalibrationModel(stage=lambda: stage, folders=(str(tmp_path),))
    with pytest.raises(UserError, match="still"):
        model.composed("gyro")
    rng = np.random.default_rng(0)
    for i in range(400):
        stage.apply(
            ImuSample(
                i / 100, np.array([0.01, 0.002, -0.003]) + rng.normal(0, 0.001, 3), np.array([0.0, 0.0, -GRAVITY])
            )
        )
    g = model.composed("gyro")
    assert g.bias == pytest.approx((0.01, 0.002, -0.003), abs=3e-4)
    model.save("gyro", "g.yaml")
    assert stage.calibration.gyro == g and stage.learnt_gyro_bias is None


def test_feeding_reads_only_new_history_rows():
    data = ImuData(
        t=np.arange(100) / 50,
        gyr=np.zeros((100, 3)),
        acc=np.tile([0, 0, -GRAVITY], (100, 1)),
        mag=np.tile([20.0, 0, 40.0], (100, 1)),
    )
    p = Pipeline(ReplaySource(data), "default")
    model = cm.CalibrationModel()
    for i in range(40):
        p.process(data.sample(i))
    assert model.feed_history(p.history) == 0  # off: nothing is read (and the past is skipped)
    model.set_mode("magnetometer", p.history)
    assert model.feed_history(p.history) == 0
    for i in range(40, 70):
        p.process(data.sample(i))
    assert model.feed_history(p.history) == 30 and model.mag.seen == 30
    assert model.mag.n == 1  # the same field: nothing new to keep


def test_the_demo_simulator_can_be_calibrated_live_and_a_replay_says_to_use_config(tmp_path):
    from ahrs_viz.sources.simulator import SimulatorSource

    src = SimulatorSource("calibration-turns", 50.0, seed=7, profile="iron")
    model = cm.CalibrationModel(stage=src.calibration_stage, folders=(str(tmp_path),), live=src.calibrates_live)
    d = Simulator("calibration-turns", 50.0, seed=7, profile="iron").run(3750)
    model.set_mode("magnetometer")
    model.mag.feed(d.mag)
    model.mag.try_fit()
    assert model.save("mag", "demo.yaml").endswith("applied now")
    assert src.status()["calibration"] == "mag ellipsoid"
    replay = ReplaySource(d)
    model2 = cm.CalibrationModel(stage=replay.calibration_stage, folders=(str(tmp_path),), live=replay.calibrates_live)
    model2.set_mode("magnetometer")
    model2.mag.feed(d.mag)
    model2.mag.try_fit()
    assert "give it with --config demo2.yaml" in model2.save("mag", "demo2.yaml")


def test_the_calibrate_tab_draws_the_cloud_and_saves_on_a_served_dashboard(tmp_path, monkeypatch, turns):
    from ahrs_viz.dashboard.app import Dashboard

    monkeypatch.chdir(tmp_path)
    p = Pipeline(ReplaySource(turns), "default")
    dash = Dashboard(p, host="127.0.0.1", port=0)
    try:
        panel = dash.calib
        assert panel.model.folders == (str(tmp_path),) and not panel.root.visible
        panel._set_mode("magnetometer")
        assert panel.root.visible and panel.restart_btn.visible and not panel.capture_btn.visible
        for i in range(len(turns)):
            p.process(turns.sample(i))
            if i % 200 == 0:
                dash.refresh_plots()
        panel.refresh(now=1e9)  # (it fits at most once a second of the clock; this loop takes less)
        assert {"raw", "missing", "ellipsoid", "corrected", "unit"} <= set(panel._nodes)
        assert "Fitted" in panel.status_html.content and not panel.save_mag_btn.disabled
        panel.path_txt.value = "../escape.yaml"
        assert "outside" in panel._save("mag")
        panel.path_txt.value = "board.yaml"
        assert panel._save("mag").startswith("magnetometer written to")
        assert load_profile(str(tmp_path / "board.yaml")).calibration().mag is not None
        panel._set_mode("accelerometer")
        assert not panel.root.visible and panel.capture_btn.visible and panel.model.accel.auto
        dash.refresh_plots()
        assert panel.pose_ghost is not None and panel.pose_ghost.visible
        assert "level" in panel.status_html.content
    finally:
        dash.stop()
