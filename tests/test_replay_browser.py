"""In a real browser: clicking the replay's time slider moves the instruments to that instant, and
the play button plays from there. The browser, the replay and a tab on it are the session's
(tests/conftest.py). Skips where Chromium is missing (``.ci/run`` installs it)."""

import math
import re
import time

import pytest

TIME_SLIDER = """(() => { const st = document.getElementById('timeline-status').getBoundingClientRect();
  const r = [...document.querySelectorAll('[class*="Slider-root"]')].map(e => e.getBoundingClientRect())
    .filter(r => r.top > st.top).sort((a, b) => a.top - b.top)[0];
  return [r.left, r.top, r.width, r.height]; })()"""
HEADING = "document.getElementById('compass-heading').getAttribute('transform')"


def wait_until(pred, timeout: float = 10.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and not pred():
        time.sleep(0.05)


def test_clicking_the_time_slider_moves_the_instruments_and_play_goes_on_from_there(replay_dashboard, replay_page):
    player, page = replay_dashboard.pipeline, replay_page
    page.front()
    player.seek(0.0)  # (the session's replay: another test may have left it elsewhere)
    try:
        # half way: 10 s, in the turn. Clicked again (the same instant) while nothing moved: a tab just
        # loaded on a busy machine may not be taking input yet
        deadline = time.monotonic() + 20
        while player.position() < 1.0 and time.monotonic() < deadline:
            x, y, w, h = page.evaluate(TIME_SLIDER)
            page.click(x + 0.5 * w, y + h / 2)
            wait_until(lambda: player.position() >= 1.0, timeout=3.0)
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
        assert page.click_text_when_shown("play")
        wait_until(lambda: player.position() > t + 0.8)
        assert player.playing and t + 0.8 < player.position() < t + 3.0  # playing on from there
        assert page.click_text_when_shown("pause")  # (the play button's new label)
        wait_until(lambda: not player.playing)
        assert not player.playing
    finally:
        player.pause()
