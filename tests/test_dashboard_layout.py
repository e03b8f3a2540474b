"""The layout as a class sees it, in a real browser: at 1280×720 (a projector) the 3D view, the
instruments and the replay's timeline are all on screen and uncovered; on a phone (390×844) the
model and the instruments come first. And every number follows the chosen unit and frame, with no
console error on the change.

Skips (saying why) where Chromium is missing or cannot start. ``AHRS_VIZ_SCREENSHOTS=DIR`` keeps
the screenshots there (docs/ ships them: ``layout-1280x720.png``, ``layout-390x844.png``).
"""

import math
import os
import re
import time

import numpy as np
import pytest
from dashboard_data import still_data
from headless import Chromium, ChromiumError, find_chromium
from replay_data import events_data
from viser_wire import WireClient

from ahrs_viz import rotation as rot
from ahrs_viz.dashboard.app import Dashboard
from ahrs_viz.dashboard.view import Display
from ahrs_viz.pipeline import Pipeline
from ahrs_viz.replay import Player, session_from_data
from ahrs_viz.sources.replay import ReplaySource

# The element on top at the centre of a target: the target itself (or inside it) when uncovered.
UNCOVERED = """((sel, px, py) => {
  const els = [...document.querySelectorAll(sel)].filter(e => { const r = e.getBoundingClientRect();
    return r.width > 0 && r.height > 0 && r.bottom > 0 && r.right > 0 && r.top < innerHeight && r.left < innerWidth; });
  for (const e of els) {
    const r = e.getBoundingClientRect();
    const x = r.left + r.width * px, y = r.top + r.height * py;
    if (x < 0 || y < 0 || x >= innerWidth || y >= innerHeight) continue;
    const top = document.elementFromPoint(x, y);
    if (top && (top === e || e.contains(top) || top.closest('svg') === e.closest('svg'))) return true;
  }
  return false; })"""
# the 3D view: viser's canvas, the one that is not a plot's
SCENE_POINT = """((fx, fy) => { const x = innerWidth * fx, y = innerHeight * fy;
  const top = document.elementFromPoint(x, y);
  return !!top && top.tagName === 'CANVAS' && !top.closest('.uplot'); })"""
SCENE_DRAWN = (
    "(() => { const tp = window.__viserTestpoints; const tree = window.__viserSceneTree;"
    " return !!(tp && tp.rendererInfo && tp.rendererInfo.render.triangles > 2000 && tree"
    " && tree.getState()['/ned/body/aircraft']); })()"
)
PANEL_EDGES = """(() => { const svg = document.getElementById('compass-heading').closest('svg').getBoundingClientRect();
  const st = document.getElementById('timeline-status'); const t = st ? st.getBoundingClientRect() : null;
  return [svg.right, t ? t.left : innerWidth]; })()"""
TEXTS = """[...document.querySelectorAll('svg text, td, th, .u-legend .u-label, b, span')].map(e => e.textContent)"""


def chromium(width, height):
    if find_chromium() is None:
        pytest.skip("chromium is not installed (Debian: apt-get install chromium; .ci/run does)")
    try:
        return Chromium(width=width, height=height)
    except ChromiumError as e:
        pytest.skip(f"chromium cannot run here: {e}")


def shot(page, name, tmp_path):
    folder = os.environ.get("AHRS_VIZ_SCREENSHOTS") or str(tmp_path)
    page.screenshot(os.path.join(folder, name))


def console_errors(page) -> list[str]:
    page.evaluate("1")  # collects the events that arrived
    out = [
        " ".join(str(a.get("value", a.get("description", ""))) for a in e["params"]["args"])
        for e in page.events
        if e.get("method") == "Runtime.consoleAPICalled" and e["params"]["type"] == "error"
    ]
    out += [str(e["params"]) for e in page.events if e.get("method") == "Runtime.exceptionThrown"]
    page.events.clear()
    return out


@pytest.fixture
def replay_dash():
    player = Player(session_from_data(events_data(), ["default"]), playing=False)
    dash = Dashboard(player, host="127.0.0.1", port=0).start()
    player.seek(9.0)  # in the turn: the model is banked
    yield dash
    dash.stop()


@pytest.mark.parametrize("width, height", [(1280, 720), (1400, 900)])
def test_projector_shows_the_scene_the_instruments_and_the_timeline_uncovered(replay_dash, width, height, tmp_path):
    with chromium(width, height) as b:
        page = b.page
        page.open(replay_dash.url)
        page.wait_for("document.getElementById('timeline-status') !== null", timeout=60)
        page.wait_for(SCENE_DRAWN, timeout=60)
        time.sleep(1.5)
        for sel in ("#adi-horizon", "#compass-heading", "#dial-roll", "#dial-pitch", "#dial-yaw"):
            assert page.evaluate(f"{UNCOVERED}({sel!r}, 0.5, 0.5)"), f"{sel} is covered or off screen"
        assert page.evaluate(f"{UNCOVERED}('#timeline-status', 0.2, 0.5)"), "the timeline is covered"
        # the 3D view between the panels: its middle shows the scene, not a panel
        left, right = page.evaluate(PANEL_EDGES)
        assert right - left > 300, (left, right)
        fx = (left + right) / 2 / width
        for fy in (0.3, 0.5, 0.7):
            assert page.evaluate(f"{SCENE_POINT}({fx}, {fy})"), f"the 3D view is covered at y={fy}"
        if (width, height) == (1280, 720):
            shot(page, "layout-1280x720.png", tmp_path)


def test_phone_shows_the_model_then_the_instruments(replay_dash, tmp_path):
    with chromium(390, 844) as b:
        page = b.page
        page.open(replay_dash.url)
        page.wait_for("document.getElementById('compass-heading') !== null", timeout=60)
        page.wait_for(SCENE_DRAWN, timeout=60)
        time.sleep(1.5)
        assert page.evaluate(f"{SCENE_POINT}(0.5, 0.2)"), "the 3D view is covered at the top of a phone"
        for sel in ("#adi-horizon", "#compass-heading"):
            assert page.evaluate(f"{UNCOVERED}({sel!r}, 0.5, 0.5)"), f"{sel} is not on the phone's first screen"
        shot(page, "layout-390x844.png", tmp_path)


ROLL, PITCH, YAW = 20.0, 10.0, 60.0


def _expected(units: str, frame: str) -> list[str]:
    """The dials' texts for the fixed attitude, from the display's own conversion."""
    d = Display(units=units, frame=frame)
    q = rot.euler_to_quat(*np.deg2rad([ROLL, PITCH, YAW]))
    return [d.angle(float(a)) for a in rot.quat_to_euler(d.in_frame(q))]


def test_units_and_frames_change_every_number_without_a_console_error():
    data = still_data(*np.deg2rad([ROLL, PITCH, YAW]), n=100_000)
    p = Pipeline(ReplaySource(data), "dcm").start()
    dash = Dashboard(p, host="127.0.0.1", port=0).start()
    try:
        with chromium(1280, 720) as b, WireClient(dash.url) as control:
            page = b.page
            page.open(dash.url)
            page.wait_for("document.getElementById('compass-heading') !== null", timeout=60)
            page.wait_for("document.querySelectorAll('.uplot').length >= 3", timeout=60)
            time.sleep(1.0)
            console_errors(page)
            for units, frame in (("radians", "NED"), ("radians", "ENU"), ("degrees", "ENU"), ("degrees", "NED")):
                control.set_gui(dash.units_dd, units)
                control.set_gui(dash.frame_dd, frame)
                u = "rad" if units == "radians" else "deg"
                want = _expected(u, frame)
                page.wait_for(
                    f"document.getElementById('dial-yaw').closest('svg').textContent.includes({want[2]!r})", timeout=20
                )
                time.sleep(1.0)  # the plots follow at the slower refresh
                texts = [t.strip() for t in page.evaluate(TEXTS) if t and t.strip()]
                adi = page.evaluate("document.getElementById('adi-horizon').closest('svg').textContent")
                compass = page.evaluate("document.getElementById('compass-heading').closest('svg').textContent")
                # the attitude indicator's caption shows the dials' roll and pitch
                assert f"roll {want[0]}" in adi and f"pitch {want[1]}" in adi, (adi, want)
                for k, kind in enumerate(("roll", "pitch", "yaw")):
                    dial = page.evaluate(f"document.getElementById('dial-{kind}').closest('svg').textContent")
                    assert want[k] in dial, (kind, dial, want[k])
                heading = (YAW + 360) % 360
                if u == "rad":
                    assert f"MAG {math.radians(heading):.3f} rad" in compass, compass
                    # no degree left among the numbers: instruments, legends, the theory panel
                    stray = [t for t in texts if re.search(r"\d\s*°", t)]
                    assert not stray, stray
                    legends = " ".join(
                        page.evaluate("[...document.querySelectorAll('.u-legend')].map(e => e.textContent)")
                    )
                    assert "(°)" not in legends.replace("error against the reference (°)", "") and "rad" in legends
                else:
                    assert f"MAG {heading:05.1f}°" in compass, compass
                    assert not [t for t in texts if re.search(r"\d\s*rad\b", t)]
                if frame == "ENU":
                    assert "y left" in " ".join(
                        page.evaluate("[...document.querySelectorAll('.u-legend')].map(e => e.textContent)")
                    )
                errors = console_errors(page)
                assert not errors, errors
            for name in ("mahony", "dcm"):  # a filter change rebuilds the parameter sliders
                control.set_gui(dash.filter_dd, name)
                page.wait_for(
                    f"[...document.querySelectorAll('td')].some(e => e.textContent.trim() === {name!r})", timeout=20
                )
                time.sleep(1.0)
                errors = console_errors(page)
                assert not errors, errors
    finally:
        dash.stop()
        p.stop()
