"""In a real browser: clicking the replay's time slider moves the instruments to that instant, and
the play button plays from there. Skips where Chromium is missing (``.ci/run`` installs it)."""

import math
import re
import time

import pytest
from replay_data import events_data
from test_dashboard_browser import browser  # noqa: F401  (the fixture: Chromium, or a skip saying why)

from ahrs_viz.dashboard.app import Dashboard
from ahrs_viz.replay import Player, session_from_data

TIME_SLIDER = """(() => { const st = document.getElementById('timeline-status').getBoundingClientRect();
  const r = [...document.querySelectorAll('[class*="Slider-root"]')].map(e => e.getBoundingClientRect())
    .filter(r => r.top > st.top).sort((a, b) => a.top - b.top)[0];
  return [r.left, r.top, r.width, r.height]; })()"""
HEADING = "document.getElementById('compass-heading').getAttribute('transform')"


def test_clicking_the_time_slider_moves_the_instruments_and_play_goes_on_from_there(browser):  # noqa: F811  (the fixture imported above)
    player = Player(session_from_data(events_data(), ["default"]), playing=False)
    dash = Dashboard(player, host="127.0.0.1", port=0).start()
    try:
        page = browser.page
        page.open(dash.url)
        page.wait_for("document.getElementById('timeline-status') !== null", timeout=60)
        page.wait_for("document.getElementById('compass-heading') !== null", timeout=60)
        time.sleep(1.0)
        x, y, w, h = page.evaluate(TIME_SLIDER)
        page.click(x + 0.5 * w, y + h / 2)  # half way: 10 s, in the turn
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and player.position() < 1.0:
            time.sleep(0.1)
        t = player.position()
        assert t == pytest.approx(player.session.duration / 2, abs=0.5)
        i = player.session.index_at(t)
        yaw = math.degrees(player.session.snapshot(i).euler[2]) % 360
        deadline = time.monotonic() + 10
        shown = None
        while time.monotonic() < deadline:
            shown = float(re.search(r"rotate\(([-\d.]+)", page.evaluate(HEADING)).group(1))
            if abs(shown - yaw) < 0.2:
                break
            time.sleep(0.1)
        assert shown == pytest.approx(yaw, abs=0.2)  # the compass shows the heading at that instant
        assert page.click_text("play")
        time.sleep(1.5)
        assert player.playing and t + 0.8 < player.position() < t + 3.0  # playing on from there
        assert page.click_text("pause")
        time.sleep(0.5)
        assert not player.playing
    finally:
        dash.stop()
