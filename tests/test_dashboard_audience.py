"""The presenter and the audience: two real websocket clients, one on each page.

The audience's page must have no working control (none shown; a forged control update changes
nothing), and what the presenter changes (units, frame, the model, the gimbal rig, the filter) must
appear on it.
"""

import time

import numpy as np
import pytest
from dashboard_data import still_data
from viser_wire import WireClient

from ahrs_viz.dashboard.app import Dashboard
from ahrs_viz.dashboard.audience import parse_host_port
from ahrs_viz.errors import UserError
from ahrs_viz.pipeline import Pipeline
from ahrs_viz.sources.replay import ReplaySource

# What a browser can change through: every viser input control.
CONTROL_TYPES = {
    "GuiButtonMessage",
    "GuiButtonGroupMessage",
    "GuiButtonHoldMessage",
    "GuiCheckboxMessage",
    "GuiDropdownMessage",
    "GuiMultiSliderMessage",
    "GuiNumberMessage",
    "GuiRgbMessage",
    "GuiRgbaMessage",
    "GuiSliderMessage",
    "GuiTextMessage",
    "GuiUploadButtonMessage",
    "GuiVector2Message",
    "GuiVector3Message",
    "GuiFormMessage",
}


def wait_for(cond, timeout=15.0, what="the condition"):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


@pytest.fixture
def dash():
    data = still_data(*np.deg2rad([20.0, 10.0, 60.0]), n=100_000)
    p = Pipeline(ReplaySource(data), "dcm").start()
    d = Dashboard(p, host="127.0.0.1", port=0, audience=("127.0.0.1", 0)).start()
    yield d
    d.stop()
    p.stop()


def _content(client, handle) -> str:
    el = client.gui.get(handle._impl.uuid)
    if el is None:
        return ""
    return str(el["props"].get("content", el["props"].get("_markdown", "")))  # html; markdown


def test_audience_page_has_no_control_and_follows_the_presenter(dash):
    aud = dash.audience
    assert aud.port != dash.port
    with WireClient(dash.url) as presenter, WireClient(aud.url) as student:
        wait_for(lambda: "°" in _content(student, aud.instruments.instruments_html), what="the audience's instruments")
        wait_for(
            lambda: any(el["type"] == "GuiUplotMessage" for el in list(student.gui.values())),
            what="the plots on the audience",
        )
        # nothing a student could change: no control at all on the page
        types = {el["type"] for el in list(student.gui.values())}
        assert types & CONTROL_TYPES == set(), types & CONTROL_TYPES
        # ...and the presenter's page has them (the same client code sees them there, once its page
        # has arrived: the two connections are served side by side)
        wait_for(
            lambda: {el["type"] for el in list(presenter.gui.values())} & CONTROL_TYPES,
            what="the presenter's controls",
        )

        # A forged update from the audience page (the presenter's control ids, which a student
        # might learn) reaches nothing: the audience server has no such control.
        student.set_gui(dash.units_dd, "radians")
        student.set_gui(dash.filter_dd, "mahony")
        student.set_gui(dash.rig_show, True)
        time.sleep(0.5)
        assert dash.display.units == "deg" and dash.pipeline.filter_name == "dcm" and not dash.rig_show.value

        # The presenter changes things: the audience sees each of them.
        presenter.set_gui(dash.units_dd, "radians")
        wait_for(lambda: " rad" in _content(student, aud.instruments.instruments_html), what="radians on the audience")
        presenter.set_gui(dash.frame_dd, "ENU")
        wait_for(lambda: student.visible.get("/enu") is True, what="the ENU axes on the audience")
        presenter.set_gui(dash.model_dd, "board")
        wait_for(lambda: student.visible.get("/ned/body/board") is True, what="the board model on the audience")
        presenter.set_gui(dash.rig_show, True)
        wait_for(lambda: student.visible.get("/gimbal") is True, what="the rig on the audience")
        wait_for(lambda: "Angle between the roll axis" in _content(student, aud.rig_html), what="the rig's text")
        presenter.set_gui(dash.filter_dd, "mahony")
        wait_for(lambda: "mahony" in _content(student, aud.instruments.status_md), what="the filter on the audience")


@pytest.mark.parametrize(
    "text, expected",
    [
        ("0.0.0.0:8081", ("0.0.0.0", 8081)),
        (":9000", ("0.0.0.0", 9000)),
        ("[::1]:8082", ("::1", 8082)),
        ("lab-pc:0", ("lab-pc", 0)),
    ],
)
def test_audience_address_parses(text, expected):
    assert parse_host_port(text) == expected


@pytest.mark.parametrize("text", ["8081", "host:port", "host:70000", ""])
def test_audience_address_refused_with_one_line(text):
    with pytest.raises(UserError, match="--audience"):
        parse_host_port(text)


def test_demo_serves_the_audience_page_beside_the_presenters():
    import signal
    import urllib.request

    from cli_proc import Cli

    with Cli("demo", "--no-browser", "--port", "0", "--audience", "127.0.0.1:0") as proc:
        url = proc.url()
        line = proc.wait_for_text("audience page (watch only", timeout=30)
        audience = line.split(" at ")[1].split()[0].rstrip(";")
        assert audience != url
        for u in (url, audience):
            with urllib.request.urlopen(u, timeout=10) as r:
                assert r.status == 200
        assert proc.stop(signal.SIGINT) == 0
        assert "Traceback" not in proc.stderr


def test_a_bad_audience_address_is_one_line():
    from cli_proc import main_in_process

    r = main_in_process("demo", "--no-browser", "--port", "0", "--audience", "nowhere")
    assert r.returncode != 0 and "Traceback" not in r.stderr
    assert "--audience 'nowhere': give HOST:PORT" in r.stderr


def test_the_audience_server_has_the_presenters_host_and_origin_guard(dash):
    from test_security import raw_request, status, upgrade

    port = dash.audience.port
    assert status(raw_request(port, b"GET / HTTP/1.1\r\nHost: evil.example\r\nConnection: close\r\n\r\n")) == 403
    assert status(upgrade(port, b"127.0.0.1:%d" % port, b"http://evil.example")) == 403
    host = b"127.0.0.1:%d" % port
    assert status(raw_request(port, b"GET / HTTP/1.1\r\nHost: " + host + b"\r\nConnection: close\r\n\r\n")) == 200


def test_a_replays_audience_sees_where_the_timeline_is():
    from replay_data import events_data

    from ahrs_viz.dashboard.timeline_view import fmt_time
    from ahrs_viz.replay import Player, session_from_data

    player = Player(session_from_data(events_data(), ["default"]), playing=False)
    d = Dashboard(player, host="127.0.0.1", port=0, audience=("127.0.0.1", 0))
    try:
        for t in (3.0, 12.5):
            player.seek(t)
            d.refresh()
            shown = d.audience.timeline_html.content
            assert f"<b>{fmt_time(t)}</b>" in shown and "audience-timeline" in shown
            assert d.timeline.strip_html.content in shown  # the markers' strip, the instant on it
    finally:
        d.stop()


def test_after_a_drag_the_slider_is_told_the_time_again():
    """A browser ignores the server's value while its slider is being dragged and then keeps its
    own: after a drag the server sends the value again, although its own copy already has it."""
    from replay_data import events_data

    from ahrs_viz.replay import Player, session_from_data

    player = Player(session_from_data(events_data(), ["default"]), playing=False)
    d = Dashboard(player, host="127.0.0.1", port=0).start()
    try:
        with WireClient(d.url) as browser:
            slider = d.timeline.slider
            wait_for(lambda: slider._impl.uuid in browser.gui, what="the slider")
            for t in (4.0, 6.5, 8.25):  # a drag: a few values in quick succession
                browser.set_gui(slider, t)
                time.sleep(0.05)
            wait_for(lambda: player.position() == pytest.approx(8.25, abs=0.01), what="the seek")
            sent = time.monotonic()
            wait_for(
                lambda: any(
                    ts > sent and u == slider._impl.uuid and u_.get("value") == pytest.approx(8.25)
                    for ts, u, u_ in list(browser.gui_updates)
                ),
                timeout=10,
                what="the slider's value sent again after the drag",
            )
            assert browser.gui[slider._impl.uuid]["props"]["value"] == pytest.approx(8.25)
    finally:
        d.stop()
