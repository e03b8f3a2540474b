"""Screenshot a running dashboard with headless Chromium (how docs/screenshot.png is made).

    ahrs-viz --no-browser --port 8080 &
    python tools/screenshot.py http://127.0.0.1:8080/ docs/screenshot.png --wait 20

Waits for the instruments and the 3D model, then ``--wait`` seconds more (the plots fill), clicks
the tabs named with ``--click`` in turn, removes viser's "software WebGL" toast (headless Chromium
renders with SwiftShader) and saves the page. Prints every URL the page requested that is not the
dashboard itself (none is expected).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from headless import Chromium  # noqa: E402  (tests/headless.py: the DevTools client the tests use)

SCENE_DRAWN = (
    "(() => { const tp = window.__viserTestpoints;"
    " return !!(tp && tp.rendererInfo && tp.rendererInfo.render.triangles > 0); })()"
)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("url")
    ap.add_argument("output")
    ap.add_argument("--wait", type=float, default=5.0, help="seconds to wait after the scene is drawn")
    ap.add_argument("--click", action="append", default=[], metavar="TEXT", help="click a tab or button by its text")
    ap.add_argument("--size", default="1600x1000", help="window size, WxH (default 1600x1000)")
    ap.add_argument("--after", type=float, default=0.0, help="seconds to wait after the clicks (a mode fills)")
    args = ap.parse_args()
    w, h = (int(v) for v in args.size.lower().split("x"))
    with Chromium(width=w, height=h) as browser:
        page = browser.page
        page.open(args.url)
        page.wait_for("document.getElementById('compass-heading') !== null", timeout=60)
        page.wait_for(SCENE_DRAWN, timeout=60)
        time.sleep(args.wait)
        for text in args.click:
            if not page.click_text(text):
                print(f"screenshot: nothing to click named {text!r}", file=sys.stderr)
            time.sleep(1.5)
        time.sleep(args.after)
        page.screenshot(args.output)
        base = args.url.rstrip("/")
        outside = [
            u for u in page.requested_urls() if not u.startswith((base, base.replace("http", "ws"), "data:", "blob:"))
        ]
    print(f"wrote {args.output}; requests outside the dashboard: {outside or 'none'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
