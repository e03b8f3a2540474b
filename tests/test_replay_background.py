"""A replay served before its filters' estimates are computed (the first launch compiles them), and a
switch of the main filter computed in the background: what shows meanwhile, what arrives after."""

import threading

import numpy as np
import pytest
from replay_data import events_data

from ahrs_viz import formats
from ahrs_viz.dashboard.app import Dashboard
from ahrs_viz.dashboard.timeline_view import metrics_html, status_line
from ahrs_viz.dashboard.view import Display, view_model
from ahrs_viz.replay import Player, session_from_data
from ahrs_viz.replay.session import run_track
from ahrs_viz.samples import ImuData


@pytest.fixture(scope="module")
def data():
    return events_data()


@pytest.fixture(scope="module")
def eager(data):
    return session_from_data(data, ["default", "mahony"])


def test_served_before_its_estimates_it_shows_the_truth_and_the_sensors_then_the_estimates(data, eager):
    s = session_from_data(data, ["default", "mahony"], compute=False)
    p = Player(s, playing=False)
    p.seek(7.0)
    i = p.index()
    snap = p.latest()
    assert np.array_equal(snap.ref_q, data.ref_q[i]) and np.array_equal(snap.gyr, data.gyr[i])  # truth, sensors
    assert "computing decoupled's estimates" in snap.source["state"] and "computing" in status_line(p)
    assert "being computed" in snap.flags["reason"] and snap.compare == {}
    assert "decoupled" not in view_model(snap, Display()).errors  # no error of an estimate not yet made
    rows = p.history.snapshot(last=50)
    assert np.isnan(rows["euler"]).all() and np.isfinite(rows["gyr"]).all()  # the plots: the sensors only
    assert s.metrics_table() == [] and not s.markers and p.filter_state()["computing"]

    p.compute_estimates()  # what the replay command runs in the background once it serves

    assert s.ready and "computing" not in p.status()["state"]
    snap = p.latest()
    assert np.array_equal(snap.q, eager.tracks["decoupled"].q[i]) and set(snap.compare) == {"mahony"}
    for name, tr in eager.tracks.items():  # every instant as the eager session has it
        assert np.array_equal(s.tracks[name].q, tr.q) and np.array_equal(s.tracks[name].valid, tr.valid)
        assert all(np.array_equal(s.tracks[name].errors[k], tr.errors[k], equal_nan=True) for k in tr.errors)
    assert np.array_equal(s.tracks["decoupled"].q, run_track("default", data).q)  # the batch path's
    assert s.markers == eager.markers and s.masks.keys() == eager.masks.keys()
    assert all(np.array_equal(s.masks[k], eager.masks[k]) for k in s.masks)
    assert s.metrics_table() == eager.metrics_table()
    assert p.history.snapshot(last=50)["q"] == pytest.approx(eager.history_rows(i, last=50)["q"])


def test_switching_the_main_filter_keeps_serving_the_old_estimates_labelled_until_the_new_arrive(eager, data):
    s = session_from_data(data, ["default"])
    p = Player(s, playing=False)
    p.seek(9.0)
    with p._job:  # a computation still running: the switch must not wait for it
        p.set_filter("mahony")
        snap = p.latest()
        assert snap.filter_name == "decoupled" and np.array_equal(snap.q, eager.tracks["decoupled"].q[p.index()])
        state = p.status()["state"]
        assert "computing mahony's estimates" in state and "decoupled's shown until then" in state
    assert p.wait(60)
    assert p.filter_name == "mahony" and p.switching is None and p.error is None
    assert np.array_equal(p.latest().q, eager.tracks["mahony"].q[p.index()])


def test_a_compare_request_while_the_estimates_compute_does_not_lose_them(data):
    s = session_from_data(data, ["default"], compute=False)
    p = Player(s, playing=False)
    p.in_background(p.compute_estimates)
    p.in_background(p.set_compare, ["mahony"])  # (the checkboxes, clicked at once)
    assert p.wait(60) and p.error is None
    assert s.ready and p.filter_name == "decoupled" and p.compare_names == ["mahony"]


def _short(n: int, bad: bool) -> ImuData:
    d = events_data().slice(0, n)
    if bad:
        d.gyr[:] = np.nan
        d.acc[0] = [np.inf, 0.0, 0.0]
        d.t[:] = d.t[::-1]  # the clock going back
    return d


@pytest.mark.parametrize(("n", "bad"), [(1, False), (2, True), (40, True)])
def test_the_background_computation_of_a_short_or_hostile_file_raises_nothing(n, bad, monkeypatch):
    raised = []
    monkeypatch.setattr(threading, "excepthook", lambda a: raised.append(a.exc_value))
    p = Player(session_from_data(_short(n, bad), ["default", "dcm"], compute=False), playing=False)
    p.in_background(p.compute_estimates)
    assert p.wait(60)
    assert raised == [] and p.error is None and p.session.ready
    p.latest()
    p.filter_state()


def test_a_damaged_csv_computes_in_the_background(tmp_path, monkeypatch):
    path = tmp_path / "bad.csv"
    path.write_text(
        "t,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,-9.81\nnot,a,row\n0.01,1e308,0,0,0,0,-9.81\n"
        "0.02,nan,0,0,0,0,-9.81\n0.03,0,0,0,0,0,\n"
    )
    raised = []
    monkeypatch.setattr(threading, "excepthook", lambda a: raised.append(a.exc_value))
    p = Player(session_from_data(formats.load(path), ["default"], compute=False), playing=False)
    p.in_background(p.compute_estimates)
    assert p.wait(60) and raised == [] and p.error is None and p.session.ready


def test_the_dashboard_shows_the_computing_state_then_switches_the_estimates_in(data):
    p = Player(session_from_data(data, ["default", "mahony"], compute=False), playing=False)
    dash = Dashboard(p, host="127.0.0.1", port=0)
    try:
        dash.refresh()
        dash.refresh_plots()
        tl = dash.timeline
        assert "computing decoupled" in tl.status_html.content and tl.progress.visible is False
        assert "once the filters' estimates are computed" in metrics_html(p.session, 0.0, 20.0)
        p.compute_estimates()
        dash.refresh()
        dash.refresh_plots()
        assert "computing" not in tl.status_html.content and "mahony" in tl.metrics.content
        with p._job:  # a switch while something else runs: the controls show what was asked for
            p.set_filter("dcm")
            p._changed()
            dash.refresh()
            assert dash.filter_dd.value == "dcm" and "computing dcm" in tl.status_html.content
        assert p.wait(60)
        dash.refresh()
        assert p.filter_name == "dcm" and tl._params_for[0] == "dcm" and dash.filter_dd.value == "dcm"
        assert "computing" not in tl.status_html.content
    finally:
        dash.stop()


def test_the_sliders_follow_a_background_switch_and_defaults_but_not_their_own_drag(data):
    p = Player(session_from_data(data, ["mahony"]), playing=False)
    dash = Dashboard(p, host="127.0.0.1", port=0)

    def kp_slider():
        return next(h for h in dash._param_handles if getattr(h, "label", "").startswith("kp"))

    try:
        default = kp_slider().value
        kp_slider().value = 5.0  # dragged: the slider sends set_params, computed in the background
        assert p.wait(60) and p.session.tracks["mahony"].params.kp == 5.0
        handles = list(dash._param_handles)
        dash.refresh()
        assert dash._param_handles == handles and kp_slider().value == 5.0  # not taken from under the drag
        p.set_filter("mahony")  # *defaults*
        assert p.wait(60)
        dash.refresh()
        assert p.session.tracks["mahony"].params.kp == default and kp_slider().value == default
    finally:
        dash.stop()
