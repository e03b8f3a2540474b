"""The dashboard serves, follows its source, and stops cleanly; ``demo`` starts."""

import signal
import socket
import threading
import time
import urllib.request

import numpy as np
import pytest
from cli_proc import Cli, main_in_process, one_line_error
from dashboard_data import still_data

from ahrs_viz.dashboard.app import Dashboard, view_model
from ahrs_viz.pipeline import Pipeline
from ahrs_viz.sources.replay import ReplaySource


def test_view_model_follows_the_source():
    p = Pipeline(ReplaySource(still_data()), "dcm")
    data = p.source.data
    for i in range(50):
        p.process(data.sample(i))
    vm = view_model(p.latest())
    assert vm.roll_deg == pytest.approx(np.rad2deg(0.2), abs=0.01)
    assert vm.pitch_deg == pytest.approx(np.rad2deg(-0.1), abs=0.01)
    assert vm.heading_deg == pytest.approx(np.rad2deg(1.0), abs=0.01)
    assert "| samples | 50 |" in vm.status_md
    assert not vm.gimbal_warning
    p2 = Pipeline(ReplaySource(still_data(pitch=np.deg2rad(85))), "dcm")
    p2.process(p2.source.data.sample(0))
    assert view_model(p2.latest()).gimbal_warning


def test_dashboard_serves_updates_and_stops_cleanly():
    p = Pipeline(ReplaySource(still_data()), "dcm").start()
    dash = Dashboard(p, host="127.0.0.1", port=0).start()
    try:
        assert dash.port > 0 and dash.url.startswith("http://127.0.0.1:")
        with urllib.request.urlopen(dash.url, timeout=10) as r:
            assert r.status == 200
            assert b"<html" in r.read(2000).lower()
        deadline = time.monotonic() + 10
        while (dash.updates < 5 or p.latest().samples < 10) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert dash.updates >= 5
        assert dash.body.wxyz == pytest.approx(tuple(p.latest().q), abs=0.05)
    finally:
        dash.stop()
        p.stop()
    assert not p.running
    with pytest.raises(OSError):
        urllib.request.urlopen(dash.url, timeout=2)
    names = {t.name for t in threading.enumerate()}
    assert "ahrs-viz-pipeline" not in names and "ahrs-viz-dashboard" not in names


def _start_cli(*args):
    return Cli(*args)


def _wait_for_url(cli, timeout=60.0):
    return cli.url(timeout), cli.out


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_demo_starts_serves_and_stops_on_ctrl_c():
    port = _free_port()
    with _start_cli("--no-browser", "--port", str(port)) as proc:  # no command: the demo
        url, _ = _wait_for_url(proc)
        assert url == f"http://127.0.0.1:{port}/"
        with urllib.request.urlopen(url, timeout=10) as r:
            assert r.status == 200
        assert proc.stop(signal.SIGINT) == 0
        assert "Traceback" not in proc.stderr


def test_taken_port_is_reported_and_the_next_one_used():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        taken = s.getsockname()[1]
        with _start_cli("demo", "--no-browser", "--port", str(taken)) as proc:
            url, _ = _wait_for_url(proc)
            assert not url.endswith(f":{taken}/")
            proc.stop(signal.SIGINT)
            assert f"port {taken} is taken" in proc.stderr


def _wait(cond, timeout=10.0):
    deadline = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.05)
    return True


def test_dashboard_handles_show_a_fixed_attitude():
    from ahrs_viz import fusion
    from ahrs_viz.fusion import describe_params

    data = still_data(*np.deg2rad([20.0, 10.0, 60.0]))
    p = Pipeline(ReplaySource(data), "dcm")
    dash = Dashboard(p, host="127.0.0.1", port=0, declination_deg=3.0)
    try:
        for i in range(60):
            p.process(data.sample(i))
        dash.refresh()
        dash.refresh_plots()
        html = dash.instruments_html.content
        assert 'id="compass-heading" transform="rotate(60 ' in html
        assert 'id="compass-true" transform="rotate(63 ' in html
        assert 'id="adi-horizon" transform="rotate(-20 100 100) translate(0 20)"' in html
        assert 'id="dial-roll" transform="translate(60 58) rotate(20)"' in html
        assert dash.body.wxyz == pytest.approx(tuple(p.latest().q), abs=1e-6)
        assert "| samples | 60 |" in dash.status_md.content
        assert 'data-flag="initialising" data-active="0"' in dash.flags_html.content
        assert set(dash.plot_handles) == {"attitude", "error", "gyro", "accel", "mag"}
        att = dash.plot_handles["attitude"].data
        assert att[1][-1] == pytest.approx(20.0, abs=0.05) and att[3][-1] == pytest.approx(60.0, abs=0.05)
        assert "accelerometer weight" in dash.drift_html.content and "q0 = " in dash.repr_html.content
        assert "truth" in dash._ghosts  # the reference is drawn as a ghost
        # Controls come from the registry: every filter, every parameter but use_mag (its own switch).
        assert list(dash.filter_dd.options) == list(fusion.FILTERS)
        labels = [h.label for h in dash._param_handles]
        assert len(labels) == len(describe_params(fusion.filter_class("dcm").Params)) - 1 + 1  # + "defaults"
        assert "kp_yaw (rad/s per rad)" in labels
    finally:
        dash.stop()


def test_two_clients_watch_at_once_each_with_its_own_camera():
    from viser_wire import WireClient

    from ahrs_viz.dashboard.app import camera_pose
    from ahrs_viz.earth import magnetic_field
    from ahrs_viz.formats import load
    from ahrs_viz.resources import data_file

    p = Pipeline(
        ReplaySource(load(str(data_file("recordings", "broad_02_undisturbed_slow_rotation.csv.gz")))), "dcm"
    ).start()
    dash = Dashboard(p, host="127.0.0.1", port=0).start()
    try:
        with WireClient(dash.url) as a, WireClient(dash.url) as b:
            assert _wait(lambda: len(dash.server.get_clients()) == 2)
            assert _wait(lambda: a.updates >= 5 and b.updates >= 5), (a.updates, b.updates, a.error, b.error)
            a.set_gui(dash.camera_bg, "top")  # a clicks "top": only a's camera moves
            top = camera_pose("top")[0]
            assert _wait(lambda: top in a.camera_positions)
            time.sleep(0.5)
            assert top not in b.camera_positions  # b has only viser's initial camera
            a.set_gui(dash.tare_bg, "zero heading")  # a shared setting: both see heading 0
            assert _wait(
                lambda: dash.last_vm is not None and min(dash.last_vm.heading_deg, 360 - dash.last_vm.heading_deg) < 1.0
            )
            # b looks the declination up in the World Magnetic Model: the true heading appears for all.
            b.set_gui(dash.lat, 52.5)
            b.set_gui(dash.lon, 13.4)
            time.sleep(0.3)
            b.set_gui(dash.wmm_btn, True)
            expected = magnetic_field(52.5, 13.4).declination_deg
            assert _wait(lambda: dash.display.declination_deg is not None)
            assert dash.display.declination_deg == pytest.approx(expected, abs=0.01)
            assert _wait(lambda: 'id="compass-true"' in dash.instruments_html.content)
    finally:
        dash.stop()
        p.stop()


def test_camera_presets():
    from ahrs_viz.dashboard.app import camera_pose

    pos, look, up = camera_pose("top")
    assert pos[2] > 3 and up == (0.0, 1.0, 0.0)  # from above, north (world +y) up on screen
    pos, _, _ = camera_pose("side")
    assert pos[0] > 3  # from the east, so north is to the right
    pos, _, _ = camera_pose("chase", heading_deg=90.0)  # flying east: the camera is west of the model, above
    assert pos[0] == pytest.approx(-3.0) and abs(pos[1]) < 1e-9 and pos[2] > 0
    with pytest.raises(ValueError):
        camera_pose("sideways")


@pytest.mark.parametrize(
    "args,message",
    [
        (["--compare", "nope"], "unknown filter 'nope'"),
        (["--declination", "200"], "--declination 200.0: must be between"),
    ],
)
def test_bad_dashboard_options_are_one_line_errors(args, message):
    r = main_in_process("demo", "--no-browser", "--port", "0", *args)
    assert message in one_line_error(r, status=1)
