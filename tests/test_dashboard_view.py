"""What the dashboard shows for a known attitude: view model, display settings, status, plots."""

import math
import re

import numpy as np
import pytest
from dashboard_data import still_data

from ahrs_viz import rotation as rot
from ahrs_viz.dashboard import plots
from ahrs_viz.dashboard.view import Display, legend_html, render_instruments, status_rows, view_model
from ahrs_viz.history import RingBuffer
from ahrs_viz.pipeline import MAX_COMPARE, Pipeline, Snapshot
from ahrs_viz.sources.replay import ReplaySource

ROLL, PITCH, YAW = 20.0, 10.0, 60.0  # degrees: the fixed simulated attitude


def fused(data, filter_name="dcm", samples=80, compare=()) -> Pipeline:
    p = Pipeline(ReplaySource(data), filter_name)
    p.set_compare(compare)
    for i in range(samples):
        p.process(data.sample(i))
    return p


@pytest.fixture
def pipe():
    return fused(still_data(*np.deg2rad([ROLL, PITCH, YAW])))


def rotate_of(svg: str, id_: str) -> float:
    return float(re.search(rf'id="{id_}" transform="[^"]*?rotate\(([-\d.]+)', svg).group(1))


def test_a_fixed_attitude_gives_the_expected_heading_and_dial_angles(pipe):
    vm = view_model(pipe.latest())
    assert (vm.roll_deg, vm.pitch_deg, vm.heading_deg) == pytest.approx((ROLL, PITCH, YAW), abs=0.05)
    html = render_instruments(vm)
    assert rotate_of(html["compass"], "compass-heading") == pytest.approx(YAW, abs=0.05)
    assert rotate_of(html["adi"], "adi-horizon") == pytest.approx(-ROLL, abs=0.05)
    assert rotate_of(html["roll"], "dial-roll") == pytest.approx(ROLL, abs=0.05)
    assert rotate_of(html["pitch"], "dial-pitch") == pytest.approx(-PITCH, abs=0.05)
    assert rotate_of(html["yaw"], "dial-yaw") == pytest.approx(YAW, abs=0.05)
    assert vm.display_text == ("+20.0°", "+10.0°", "+60.0°")
    assert vm.ghosts.keys() == {"truth"}  # the source carries the truth
    assert vm.true_heading_deg is None and "compass-true" not in html["compass"]


def test_enu_display_changes_the_numbers_not_the_attitude(pipe):
    vm = view_model(pipe.latest(), Display(frame="ENU", units="rad"))
    roll, pitch, yaw = vm.display_euler
    assert math.degrees(roll) == pytest.approx(ROLL, abs=0.05)
    assert math.degrees(pitch) == pytest.approx(-PITCH, abs=0.05)  # FLU: nose up is negative
    assert math.degrees(yaw) == pytest.approx(90.0 - YAW, abs=0.05)  # anticlockwise from east
    assert vm.heading_deg == pytest.approx(YAW, abs=0.05)  # the compass is physical
    assert vm.display_text[0] == f"+{math.radians(ROLL):.3f} rad"
    html = render_instruments(vm)
    for kind, screen in (("roll", ROLL), ("pitch", -PITCH), ("yaw", YAW)):  # drawn the same as in NED
        assert rotate_of(html[kind], f"dial-{kind}") == pytest.approx(screen, abs=0.05)


def test_level_and_zero_heading_tare_the_display_only(pipe):
    s = pipe.latest()
    d = Display()
    d.level(s.q)
    vm = view_model(s, d)
    assert (vm.roll_deg, vm.pitch_deg) == pytest.approx((0.0, 0.0), abs=1e-6)
    assert vm.heading_deg == pytest.approx(YAW, abs=0.05)  # level keeps the heading
    d.zero_heading(s.q)
    vm = view_model(s, d)
    assert vm.heading_deg % 360 == pytest.approx(0.0, abs=1e-6) or vm.heading_deg == pytest.approx(360.0)
    assert vm.ghosts["truth"] == pytest.approx(np.asarray(vm.wxyz), abs=1e-3)  # the truth gets the same tare
    assert d.tared and np.allclose(pipe.filter.quaternion, s.q)  # the filter is untouched
    # The error plot is against the untared estimate: still zero.
    data = plots.plot_data(plots.window_rows(pipe.history, 10, 100), d)
    assert np.nanmax(data["error"][1]) < 0.05
    d.clear_tare()
    assert not d.tared and view_model(s, d).heading_deg == pytest.approx(YAW, abs=0.05)


def test_declination_adds_the_true_heading(pipe):
    vm = view_model(pipe.latest(), Display(declination_deg=-70.0))
    assert vm.true_heading_deg == pytest.approx((YAW - 70.0) % 360, abs=0.05)
    svg = render_instruments(vm)["compass"]
    assert rotate_of(svg, "compass-true") == pytest.approx(350.0, abs=0.05)
    assert "(decl -70.0°)" in svg


def test_gps_course_from_the_source_status():
    vm = view_model(Snapshot(source={"kind": "serial", "course_deg": 123.4}))
    assert vm.course_deg == pytest.approx(123.4)
    assert rotate_of(render_instruments(vm)["compass"], "compass-course") == pytest.approx(123.4)


def test_gimbal_lock_warning_near_90_degrees_pitch():
    p = fused(still_data(pitch=np.deg2rad(85)), samples=5)
    vm = view_model(p.latest())
    assert vm.gimbal_warning and "gimbal lock" in vm.gimbal_text
    html = render_instruments(vm)
    assert 'id="gimbal-warning"' in html["flags"] and "NEAR ±90° PITCH" in html["adi"]
    assert not view_model(fused(still_data(pitch=np.deg2rad(75)), samples=5).latest()).gimbal_warning


def test_status_shows_what_the_source_reports():
    s = Snapshot(
        samples=10,
        rate_hz=99.0,
        filter_name="dcm",
        source={
            "kind": "serial",
            "name": "minimu9",
            "port": "/dev/ttyACM0",
            "protocol": "raw",
            "baud": 115200,
            "state": "connected",
            "rate_hz": 50.2,
            "jitter_ms": 1.25,
            "samples": 1234,
            "bad_lines": 3,
            "last_bad_reason": "7 fields, expected 11",
            "reconnects": 2,
            "recording": "rec.txt",
            "recording_bytes": 2_500_000,
        },
    )
    rows = dict(status_rows(s))
    assert rows["source"] == "serial: minimu9"
    assert rows["device"] == "/dev/ttyACM0 · raw · 115200 baud"
    assert rows["state"] == "connected"
    assert rows["rate"] == "50.2 Hz, jitter 1.2 ms" or rows["rate"] == "50.2 Hz, jitter 1.3 ms"
    assert rows["samples"] == "1234"
    assert rows["bad lines"] == "3 (last: 7 fields, expected 11)"
    assert rows["reconnects"] == "2" and rows["recording"] == "rec.txt (2.5 MB)"
    replay = dict(
        status_rows(
            Snapshot(source={"kind": "replay", "name": "f.csv", "position_s": 3.0, "duration_s": 9.5, "loops": 1})
        )
    )
    assert replay["position"] == "3.0 / 9.5 s" and "device" not in replay and "reconnects" not in replay


def test_flags_light_what_the_filter_and_the_source_report():
    s = Snapshot(
        flags={
            "initialising": False,
            "accel_ignored": True,
            "mag_ignored": False,
            "gap": False,
            "mag_disturbed": True,
            "reason": "far from 1 g",
        },
        source={"kind": "serial", "state": "calibrating gyro: hold still"},
    )
    lit = {k for k, _, on, _ in view_model(s).flags if on}
    assert lit == {"accel_ignored", "mag_disturbed", "calibrating"}
    keys = [k for k, *_ in view_model(s).flags]
    assert "gyro_saturated" in keys and "mag_disturbed" in keys  # always shown, lit or not


def test_compare_mode_runs_filters_side_by_side_and_plots_their_error():
    data = still_data(*np.deg2rad([ROLL, PITCH, YAW]), ref=rot.euler_to_quat(*np.deg2rad([ROLL, PITCH, YAW + 5])))
    p = fused(data, compare=["dcm"])  # the same filter twice: compare needs no second filter to exist
    assert p.compare_names == ["dcm"]
    s = p.latest()
    assert s.compare["dcm"] == pytest.approx(s.q, abs=1e-9)
    vm = view_model(s)
    assert "dcm" not in vm.ghosts  # the main filter is the model, not a ghost
    assert vm.errors["dcm"] == pytest.approx((5.0, 5.0, 0.0), abs=0.1)  # the error now, against the truth
    legend = legend_html(vm, {"truth": "#e6aa00"})
    assert "truth" in legend and "5.0°" in legend
    h = plots.window_rows(p.history, 10, 100)
    err = plots.plot_data(h, Display(), p.compare_names)["error"]
    assert len(err) == 1 + 3 + 1  # x, total/heading/inclination of the main filter, total of the compare one
    assert err[1][-1] == pytest.approx(5.0, abs=0.1) and err[2][-1] == pytest.approx(5.0, abs=0.1)
    assert err[3][-1] == pytest.approx(0.0, abs=0.1) and err[4][-1] == pytest.approx(5.0, abs=0.1)
    labels = plots.error_series_labels("dcm", p.compare_names, has_device=False)
    assert [lab for lab, _ in labels] == ["dcm total", "dcm heading", "dcm inclination", "dcm total"]


def test_compare_mode_refuses_too_many_or_unknown_filters(monkeypatch):
    from ahrs_viz import fusion
    from ahrs_viz.errors import UserError

    names = [f"dcm{i}" for i in range(MAX_COMPARE + 1)]
    for n in names:  # stand-ins, so the test does not depend on how many filters exist
        monkeypatch.setitem(fusion.FILTERS, n, fusion.FILTERS["dcm"])
    p = fused(still_data(), samples=2)
    assert p.set_compare(names[:MAX_COMPARE]) == names[:MAX_COMPARE]
    with pytest.raises(UserError, match="at most"):
        p.set_compare(names)
    with pytest.raises(UserError, match="unknown filter"):
        p.set_compare(["nope"])
    p.set_compare([])
    assert p.compare_names == [] and p.latest().compare == {}


def test_set_params_keeps_the_attitude_and_changes_the_filter():
    p = fused(still_data(), samples=50)
    q = p.filter.quaternion
    p.set_params(kp_yaw=0.5, use_mag=False)
    assert p.filter.params.kp_yaw == 0.5 and p.filter.params.use_mag is False
    assert p.filter.quaternion == pytest.approx(q)
    p.reset()
    assert not p.filter.initialised


def test_plots_are_bounded_whatever_the_history():
    h = RingBuffer(
        60 * 300,
        {"t": 1, "q": 4, "euler": 3, "gyr": 3, "acc": 3, "mag": 3, "ref_q": 4, "device_q": 4, "cmp_q": 4 * MAX_COMPARE},
    )
    n = 20000  # more than the buffer holds
    t = np.arange(n) / 300.0
    for i in range(n):
        h.append(t=t[i], q=[1, 0, 0, 0], gyr=[0.1, 0, 0], acc=[0, 0, -9.81], mag=None)
    assert len(h) == h.capacity
    rows = plots.window_rows(h, 30.0, 300.0)
    assert len(rows["t"]) <= plots.MAX_POINTS + 1
    span = rows["t"][-1, 0] - rows["t"][0, 0]
    assert 29.0 < span <= 30.0
    data = plots.plot_data(rows, Display())
    assert set(data) == {"attitude", "gyro", "accel"}  # no magnetometer, no reference: no such charts
    x = data["gyro"][0]
    assert x[-1] == 0.0 and x[0] >= -30.0
    assert data["gyro"][1] == pytest.approx(np.rad2deg(0.1))  # degrees by default


def test_ring_buffer_thins_and_forgets_a_column():
    h = RingBuffer(10, {"t": 1, "v": 2})
    for i in range(15):
        h.append(t=i, v=[i, -i])
    assert h.snapshot(step=3)["t"][:, 0].tolist() == [5, 8, 11, 14]  # counted back from the newest
    assert set(h.snapshot(columns=("t",))) == {"t"}
    h.clear_column("v")
    assert np.all(np.isnan(h.snapshot()["v"])) and h.snapshot()["t"][-1, 0] == 14


def test_attitude_plot_reads_as_the_dials_through_180_degrees():
    h = RingBuffer(
        1000, {"t": 1, "q": 4, "gyr": 3, "acc": 3, "mag": 3, "ref_q": 4, "device_q": 4, "cmp_q": 4 * MAX_COMPARE}
    )
    yaw = np.deg2rad(np.linspace(150, 210, 61))  # through south: +180 wraps to −180
    for i, y in enumerate(yaw):
        h.append(t=i * 0.1, q=rot.euler_to_quat(0.0, 0.0, y), gyr=[0, 0, 0.1], acc=[0, 0, -9.81])
    att = plots.plot_data(plots.window_rows(h, 10, 10), Display())["attitude"]
    assert att[3][0] == pytest.approx(150.0, abs=1e-6) and att[3][-1] == pytest.approx(-150.0, abs=1e-6)
    assert np.all(np.abs(att[3]) <= 180.0)
    assert plots.y_range("attitude", Display()) == (-180.0, 180.0)
    assert plots.y_range("attitude", Display(units="rad")) == pytest.approx((-np.pi, np.pi))
    assert plots.y_range("gyro", Display()) is None
