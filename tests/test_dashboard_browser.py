"""End to end in a real browser: headless Chromium loads the dashboard of a fixed simulated
attitude, waits for the 3D scene, screenshots it, and reads the instruments back from the DOM.

The browser, the dashboard and its loaded tab are the session's (tests/conftest.py). Skips (saying
why) only where Chromium is missing or cannot start. ``.ci/run`` installs Debian's
``chromium``. Set ``AHRS_VIZ_SCREENSHOT=path.png`` to keep the screenshot.
"""

import math
import os
import re
import shutil
import time

import numpy as np
import pytest
from dashboard_data import STILL_DEG

from ahrs_viz.dashboard.app import camera_pose
from ahrs_viz.dashboard.instruments import ADI_PX_PER_DEG

ROLL, PITCH, YAW = STILL_DEG

READ_INSTRUMENTS = """(() => {
  const t = id => { const e = document.getElementById(id); return e ? e.getAttribute('transform') : null; };
  return {compass: t('compass-heading'), adi: t('adi-horizon'), roll: t('dial-roll'), pitch: t('dial-pitch'),
          yaw: t('dial-yaw'), uplots: document.querySelectorAll('.uplot').length,
          lamps: document.querySelectorAll('[data-flag]').length,
          text: document.body.innerText};
})()"""


def _rotate(transform: str) -> float:
    return float(re.search(r"rotate\(([-\d.]+)", transform).group(1))


def test_the_browser_shows_the_attitude_and_two_can_watch(still_dashboard, still_page, chromium, tmp_path):
    # (the fixtures, tests/conftest.py: the dashboard served, a tab with its model drawn and 5 plots)
    dashboard, page = still_dashboard, still_page
    page.front()
    page.resize(1600, 1000)  # (the shared tab's size: another test may have set its own)
    time.sleep(1.0)  # a few more refreshes: the plots have data, the toasts have appeared
    shot = tmp_path / "dashboard.png"
    png = page.screenshot(str(shot))
    if os.environ.get("AHRS_VIZ_SCREENSHOT"):
        shutil.copy(shot, os.environ["AHRS_VIZ_SCREENSHOT"])

    seen = page.evaluate(READ_INSTRUMENTS)
    assert _rotate(seen["compass"]) == pytest.approx(YAW, abs=0.1)  # heading
    assert _rotate(seen["adi"]) == pytest.approx(-ROLL, abs=0.1)  # bank
    shift = float(re.search(r"translate\(0 ([-\d.]+)\)", seen["adi"]).group(1))
    assert shift == pytest.approx(PITCH * ADI_PX_PER_DEG, abs=0.2)  # pitch up: the horizon drops
    assert _rotate(seen["roll"]) == pytest.approx(ROLL, abs=0.1)
    assert _rotate(seen["pitch"]) == pytest.approx(-PITCH, abs=0.1)
    assert _rotate(seen["yaw"]) == pytest.approx(YAW, abs=0.1)
    assert "MAG 060.0°" in seen["text"] and "+20.0°" in seen["text"]
    assert seen["uplots"] >= 5 and seen["lamps"] >= 6

    # The screenshot shows the instruments and the model: it is a full-size, colourful picture.
    import imageio.v3 as iio

    img = iio.imread(png)
    assert img.shape[:2] == (1000, 1600)
    scene = img[150:850, 450:1150, :3].reshape(-1, 3)
    assert len(np.unique(scene // 16, axis=0)) > 20  # the model, axes and grid, not a blank canvas
    sky = np.array([0x3B, 0x88, 0xD6])
    assert np.any(np.all(np.abs(img[:420, :420, :3].astype(int) - sky) < 12, axis=-1))  # the horizon's sky

    # Nothing was fetched from anywhere but the dashboard itself (no CDN, fonts or maps).
    base = dashboard.url.rstrip("/")
    outside = [
        u
        for u in page.requested_urls()
        if not (u.startswith(base) or u.startswith(("data:", "blob:", base.replace("http", "ws"))))
    ]
    assert outside == []

    # A second browser: same shared state, its own camera.
    with chromium.tab(1300, 1000) as other:
        other.open(dashboard.url)
        other.wait_for("document.getElementById('compass-heading') !== null", timeout=60)
        assert _rotate(other.evaluate(READ_INSTRUMENTS)["compass"]) == pytest.approx(YAW, abs=0.1)
        clients = dashboard.server.get_clients()
        assert len(clients) == 2
        before = {cid: tuple(np.round(c.camera.position, 3)) for cid, c in clients.items()}
        assert other.click_text("Controls", "[role=tab]")
        assert other.click_text_when_shown("top")  # (the tab's panel is drawn a moment after the click)
        top = camera_pose("top")[0]
        deadline = time.monotonic() + 10
        moved = []
        while time.monotonic() < deadline:
            moved = [cid for cid, c in clients.items() if math.dist(c.camera.position, top) < 0.05]
            if moved:
                break
            time.sleep(0.1)
        assert len(moved) == 1  # only the browser that clicked
        (still,) = [cid for cid in clients if cid not in moved]
        assert tuple(np.round(clients[still].camera.position, 3)) == before[still]
