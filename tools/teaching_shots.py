"""The screenshots of docs/teaching.md, taken from the running dashboard (headless Chromium, 1280×720).

    python tools/teaching_shots.py docs/

Each lesson's dashboard is served in this process on the simulator (or the shipped recording), the
controls are set the way the lesson says (as a browser would: over viser's websocket) and the
page is saved as ``teach-*.png``.
"""

from __future__ import annotations

import contextlib
import io
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from headless import Chromium
from viser_wire import WireClient

from ahrs_viz.commands import load
from ahrs_viz.dashboard.app import Dashboard
from ahrs_viz.pipeline import Pipeline
from ahrs_viz.sources.replay import ReplaySource
from ahrs_viz.sources.simulator import SimulatorSource

SIZE = (1280, 720)


RECORDING = Path(__file__).resolve().parent.parent / "recordings" / "broad_02_undisturbed_slow_rotation.csv.gz"


def lesson(
    out: Path,
    name: str,
    maneuver: str,
    steps,
    *,
    wait: float = 3.0,
    profile=None,
    clicks=(),
    filter_name: str = "default",
    compare=(),
    at_sample: int = 0,
    later=(),
) -> None:
    """``maneuver``: a simulated one, or "recording" (the shipped BROAD trial); ``later``: control
    changes made once the feed reaches ``at_sample``, then ``wait`` seconds before the shot."""
    with contextlib.redirect_stdout(io.StringIO()):
        if maneuver == "recording":
            source = ReplaySource(load(str(RECORDING)), name=f"demo: {RECORDING.name}")
        else:
            source = SimulatorSource(maneuver, 100.0, seed=1, profile=profile)
        p = Pipeline(source, filter_name)
        p.set_compare(list(compare))
        dash = Dashboard(p, host="127.0.0.1", port=0).start()
    try:
        with Chromium(width=SIZE[0], height=SIZE[1]) as b, WireClient(dash.url) as control:
            page = b.page
            page.open(dash.url)
            page.wait_for("document.getElementById('compass-heading') !== null", timeout=60)
            p.start()  # the run's clock starts with the page on screen (a browser takes a while to start)
            for handle, value in steps(dash):
                control.set_gui(handle, value)
                time.sleep(0.3)
            for text in clicks:
                page.click_text(text)
                time.sleep(0.8)
            while p.latest().samples < at_sample:
                time.sleep(0.05)
            for handle, value in later(dash) if callable(later) else later:
                control.set_gui(handle, value)
            time.sleep(wait)
            page.screenshot(str(out / f"teach-{name}.png"))
            print(f"wrote teach-{name}.png")
    finally:
        with contextlib.redirect_stdout(io.StringIO()):
            dash.stop()
            p.stop()


def main() -> int:
    out = Path(sys.argv[1] if len(sys.argv) > 1 else "docs")
    only = set(sys.argv[2:])
    lessons = {
        "frames": lambda: lesson(out, "frames", "turn", lambda d: [(d.frame_dd, "ENU")]),
        "gimbal": lambda: lesson(
            out,
            "gimbal",
            "level",
            lambda d: [(d.rig_show, True), (d.rig_roll_s, 30), (d.rig_yaw_s, 40), (d.rig_pitch_s, 90)],
            clicks=("Theory",),
        ),
        "theory": lambda: lesson(out, "theory", "aileron-roll", lambda d: [], clicks=("Theory",), wait=6.0),
        # 9-axis off after 10 s of the recording; the shot at 100 s: the heading has drifted
        "drift": lambda: lesson(
            out,
            "drift",
            "recording",
            lambda d: [],
            filter_name="dcm",
            at_sample=1000,
            later=lambda d: [(d.use_mag, False)],
            wait=90.0,
        ),
        # the magnet passes at 20 s: the shot at 20.3 s, the tilt-compass ghost swinging
        "magnet": lambda: lesson(
            out,
            "magnet",
            "desk",
            lambda d: [(d.model_dd, "board")],
            profile="disturbed",
            compare=("tilt_compass",),
            clicks=("Theory",),
            at_sample=2000,
            wait=0.3,
        ),
    }
    for key, run in lessons.items():
        if not only or key in only:
            run()
    return 0


if __name__ == "__main__":
    sys.exit(main())
