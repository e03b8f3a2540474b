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
from dashboard_data import STILL_DEG
from headless import SCENE_DRAWN
from viser_wire import WireClient

from ahrs_viz import rotation as rot
from ahrs_viz.dashboard.view import Display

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
PANEL_EDGES = """(() => { const svg = document.getElementById('compass-heading').closest('svg').getBoundingClientRect();
  const st = document.getElementById('timeline-status'); const t = st ? st.getBoundingClientRect() : null;
  return [svg.right, t ? t.left : innerWidth]; })()"""
TEXTS = """[...document.querySelectorAll('svg text, td, th, .u-legend .u-label, b, span')].map(e => e.textContent)"""


def eventually(problems, timeout: float = 10.0) -> list[str]:
    """``problems()`` (a list of what is wrong) polled until it is empty or ``timeout`` s have passed:
    the page follows a change (a resize, a setting) within a few refreshes. Returns the last list."""
    deadline = time.monotonic() + timeout
    while True:
        found = problems()
        if not found or time.monotonic() > deadline:
            return found
        time.sleep(0.2)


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


def layout_problems(page, width) -> list[str]:
    """What is covered or off screen on a projector: the instruments, the timeline, the 3D view between."""
    found = [
        f"{sel} is covered or off screen"
        for sel in ("#adi-horizon", "#compass-heading", "#dial-roll", "#dial-pitch", "#dial-yaw")
        if not page.evaluate(f"{UNCOVERED}({sel!r}, 0.5, 0.5)")
    ]
    if not page.evaluate(f"{UNCOVERED}('#timeline-status', 0.2, 0.5)"):
        found.append("the timeline is covered")
    # the 3D view between the panels: its middle shows the scene, not a panel
    left, right = page.evaluate(PANEL_EDGES)
    if right - left <= 300:
        return [*found, f"the 3D view is {right - left:.0f} px wide between the panels ({left}, {right})"]
    fx = (left + right) / 2 / width
    return found + [
        f"the 3D view is covered at y={fy}" for fy in (0.3, 0.5, 0.7) if not page.evaluate(f"{SCENE_POINT}({fx}, {fy})")
    ]


@pytest.mark.parametrize("width, height", [(1280, 720), (1400, 900)])
def test_projector_shows_the_scene_the_instruments_and_the_timeline_uncovered(
    replay_dashboard, replay_page, width, height, tmp_path
):
    # (the fixtures, tests/conftest.py: the replay served and a tab on it, its scene drawn)
    page = replay_page
    page.front()
    page.resize(width, height)
    replay_dashboard.pipeline.seek(9.0)  # in the turn: the model is banked
    problems = eventually(lambda: layout_problems(page, width))
    assert not problems, problems
    if (width, height) == (1280, 720):
        shot(page, "layout-1280x720.png", tmp_path)


def test_phone_shows_the_model_then_the_instruments(replay_dashboard, chromium, tmp_path):
    replay_dashboard.pipeline.seek(9.0)
    with chromium.tab(390, 844) as page:  # loaded at a phone's size, as a phone does
        page.open(replay_dashboard.url)
        page.wait_for("document.getElementById('compass-heading') !== null", timeout=60)
        page.wait_for(SCENE_DRAWN, timeout=60)

        def problems():
            found = (
                [] if page.evaluate(f"{SCENE_POINT}(0.5, 0.2)") else ["the 3D view is covered at the top of a phone"]
            )
            return found + [
                f"{sel} is not on the phone's first screen"
                for sel in ("#adi-horizon", "#compass-heading")
                if not page.evaluate(f"{UNCOVERED}({sel!r}, 0.5, 0.5)")
            ]

        found = eventually(problems)
        assert not found, found
        shot(page, "layout-390x844.png", tmp_path)


ROLL, PITCH, YAW = STILL_DEG


def _expected(units: str, frame: str) -> list[str]:
    """The dials' texts for the fixed attitude, from the display's own conversion."""
    d = Display(units=units, frame=frame)
    q = rot.euler_to_quat(*np.deg2rad([ROLL, PITCH, YAW]))
    return [d.angle(float(a)) for a in rot.quat_to_euler(d.in_frame(q))]


def number_problems(page, u: str, frame: str, want: list[str]) -> list[str]:
    """Every number in ``u`` (rad or deg) and ``frame``: the dials, the attitude indicator's caption,
    the compass, the legends, the theory panel; what is not."""
    texts = [t.strip() for t in page.evaluate(TEXTS) if t and t.strip()]
    adi = page.evaluate("document.getElementById('adi-horizon').closest('svg').textContent")
    compass = page.evaluate("document.getElementById('compass-heading').closest('svg').textContent")
    legends = " ".join(page.evaluate("[...document.querySelectorAll('.u-legend')].map(e => e.textContent)"))
    found = []
    # the attitude indicator's caption shows the dials' roll and pitch
    if not (f"roll {want[0]}" in adi and f"pitch {want[1]}" in adi):
        found.append(f"attitude indicator {adi!r}, want roll {want[0]}, pitch {want[1]}")
    for k, kind in enumerate(("roll", "pitch", "yaw")):
        dial = page.evaluate(f"document.getElementById('dial-{kind}').closest('svg').textContent")
        if want[k] not in dial:
            found.append(f"{kind} dial {dial!r}, want {want[k]}")
    heading = (YAW + 360) % 360
    if u == "rad":
        if f"MAG {math.radians(heading):.3f} rad" not in compass:
            found.append(f"compass {compass!r}")
        # no degree left among the numbers: instruments, legends, the theory panel
        found += [f"a degree left: {t!r}" for t in texts if re.search(r"\d\s*°", t)]
        if "(°)" in legends.replace("error against the reference (°)", "") or "rad" not in legends:
            found.append(f"legends {legends!r}")
    else:
        if f"MAG {heading:05.1f}°" not in compass:
            found.append(f"compass {compass!r}")
        found += [f"a radian left: {t!r}" for t in texts if re.search(r"\d\s*rad\b", t)]
    if frame == "ENU" and "y left" not in legends:
        found.append(f"no ENU axis in the legends {legends!r}")
    return found


def test_units_and_frames_change_every_number_without_a_console_error(still_dashboard, still_page):
    # (the fixtures, tests/conftest.py: the still attitude served, a tab on it with its plots drawn;
    # the settings are shared by every viewer: the test ends on the defaults it started from)
    dash, page = still_dashboard, still_page
    page.front()
    page.resize(1280, 720)  # (a projector's; fewer pixels for the software renderer than the tab's own)
    with WireClient(dash.url) as control:
        console_errors(page)
        for units, frame in (("radians", "NED"), ("radians", "ENU"), ("degrees", "ENU"), ("degrees", "NED")):
            control.set_gui(dash.units_dd, units)
            control.set_gui(dash.frame_dd, frame)
            u = "rad" if units == "radians" else "deg"
            want = _expected(u, frame)
            page.wait_for(
                f"document.getElementById('dial-yaw').closest('svg').textContent.includes({want[2]!r})", timeout=20
            )
            found = eventually(lambda u=u, frame=frame, want=want: number_problems(page, u, frame, want))
            assert not found, (units, frame, found)  # (the plots follow at the slower refresh)
            errors = console_errors(page)
            assert not errors, errors
        for name in ("mahony", "dcm"):  # a filter change rebuilds the parameter sliders
            control.set_gui(dash.filter_dd, name)
            page.wait_for(
                f"[...document.querySelectorAll('td')].some(e => e.textContent.trim() === {name!r})", timeout=20
            )
            time.sleep(1.0)  # (an error of the rebuild would show within a refresh)
            errors = console_errors(page)
            assert not errors, errors
