"""Drive a headless Chromium over the DevTools protocol (used by the browser test and
tools/screenshot.py). Only the standard library and ``websockets`` (a dependency of viser).

    with Chromium() as browser:
        page = browser.page
        page.open("http://127.0.0.1:8080/")
        page.wait_for("document.querySelector('#compass-heading') !== null")
        page.screenshot("shot.png")
        other = browser.new_page()  # a second tab: a second viser client
        with browser.tab(390, 844) as phone:  # a tab closed on leaving (a session shares one browser)
            ...
"""

from __future__ import annotations

import base64
import contextlib
import json
import os
import shutil
import subprocess
import tempfile
import time
import urllib.request

CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-gpu",
    "--no-first-run",
    "--no-default-browser-check",
    "--hide-scrollbars",
    "--mute-audio",
)
# viser's client shows a toast about software WebGL (swiftshader); screenshots remove it.
REMOVE_TOASTS = (
    "document.querySelectorAll('.mantine-Notification-root, .mantine-Notifications-root').forEach(e => e.remove())"
)

# viser's scene holds the aircraft model and has drawn it (its test points, set by the client)
SCENE_DRAWN = (
    "(() => { const tp = window.__viserTestpoints; const tree = window.__viserSceneTree;"
    " return !!(tp && tp.rendererInfo && tp.rendererInfo.render.triangles > 2000 && tree"
    " && tree.getState()['/ned/body/aircraft']); })()"
)


def find_chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


class ChromiumError(RuntimeError):
    pass


class Page:
    """One tab, spoken to over its own DevTools websocket."""

    def __init__(self, ws_url: str, width: int, height: int, timeout: float, target_id: str = "") -> None:
        from websockets.sync.client import connect

        self.timeout = timeout
        self.target_id = target_id
        self.events: list[dict] = []
        self._id = 0
        self.ws = connect(ws_url, max_size=None, open_timeout=10)
        self.send("Page.enable")
        self.send("Network.enable")
        self.send("Runtime.enable")
        self.resize(width, height)

    def resize(self, width: int, height: int) -> None:
        """The page's viewport, as a window of that size would give it."""
        self.send(
            "Emulation.setDeviceMetricsOverride",
            {"width": width, "height": height, "deviceScaleFactor": 1, "mobile": False},
        )

    def front(self) -> None:
        """Make this the shown tab: a hidden one draws no frame (a shared browser's other tests left another in front)."""
        self.send("Page.bringToFront")

    def close(self) -> None:
        try:
            self.ws.close()
        except Exception:
            pass

    def send(self, method: str, params: dict | None = None) -> dict:
        self._id += 1
        my_id = self._id
        self.ws.send(json.dumps({"id": my_id, "method": method, "params": params or {}}))
        deadline = time.monotonic() + self.timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise ChromiumError(f"no answer to {method}")
            msg = json.loads(self.ws.recv(timeout=left))
            if msg.get("id") == my_id:
                if "error" in msg:
                    raise ChromiumError(f"{method}: {msg['error']}")
                return msg.get("result", {})
            if "method" in msg:
                self.events.append(msg)

    def open(self, url: str) -> None:
        self.send("Page.navigate", {"url": url})

    def evaluate(self, expression: str):
        r = self.send("Runtime.evaluate", {"expression": expression, "returnByValue": True, "awaitPromise": True})
        if "exceptionDetails" in r:
            raise ChromiumError(f"{expression!r}: {r['exceptionDetails'].get('text')}")
        return r.get("result", {}).get("value")

    def wait_for(self, expression: str, timeout: float = 30.0, interval: float = 0.25):
        """Poll until ``expression`` is truthy; returns its value."""
        deadline = time.monotonic() + timeout
        while True:
            v = self.evaluate(expression)
            if v:
                return v
            if time.monotonic() > deadline:
                raise ChromiumError(f"timed out waiting for {expression!r}")
            time.sleep(interval)

    def click(self, x: float, y: float) -> None:
        for kind in ("mouseMoved", "mousePressed", "mouseReleased"):
            self.send("Input.dispatchMouseEvent", {"type": kind, "x": x, "y": y, "button": "left", "clickCount": 1})

    def click_text(self, text: str, selector: str = "button, [role=tab]") -> bool:
        """Click the first visible element matching ``selector`` whose text is ``text``, scrolled into view
        first (a long panel puts controls below the fold, where a click at their coordinates misses)."""
        box = self.evaluate(
            "(() => { for (const e of document.querySelectorAll(%s)) {"  # noqa: UP031  (JavaScript: braces in format() would need doubling)
            " if (e.textContent.trim() !== %s) continue; e.scrollIntoView({block: 'center'});"
            " const r = e.getBoundingClientRect();"
            " if (r.width > 0 && r.height > 0) return [r.x + r.width / 2, r.y + r.height / 2]; }"
            " return null; })()" % (json.dumps(selector), json.dumps(text))
        )
        if not box:
            return False
        self.click(*box)
        return True

    def click_text_when_shown(self, text: str, selector: str = "button, [role=tab]", timeout: float = 20.0) -> bool:
        """``click_text`` as soon as the element is there (a panel or a relabelled button follows a
        click a refresh later); False if it is not within ``timeout`` s."""
        deadline = time.monotonic() + timeout
        while not self.click_text(text, selector):
            if time.monotonic() > deadline:
                return False
            time.sleep(0.1)
        return True

    def screenshot(self, path: str, remove_toasts: bool = True) -> bytes:
        if remove_toasts:
            self.evaluate(REMOVE_TOASTS)
        png = base64.b64decode(self.send("Page.captureScreenshot", {"format": "png"})["data"])
        with open(path, "wb") as f:
            f.write(png)
        return png

    def requested_urls(self) -> list[str]:
        """Every URL the page asked for (documents, scripts, images, fonts, websockets)."""
        self.evaluate("1")  # collect the events that arrived meanwhile
        urls = [e["params"]["request"]["url"] for e in self.events if e["method"] == "Network.requestWillBeSent"]
        urls += [e["params"]["url"] for e in self.events if e["method"] == "Network.webSocketCreated"]
        return urls


class Chromium:
    """A headless Chromium process with one open page (``.page``); ``new_page()`` opens more."""

    def __init__(
        self, width: int = 1600, height: int = 1000, executable: str | None = None, timeout: float = 30.0
    ) -> None:
        self.executable = executable or find_chromium()
        if self.executable is None:
            raise ChromiumError("no chromium on PATH")
        self.width, self.height, self.timeout = width, height, timeout
        self.pages: list[Page] = []

    def __enter__(self) -> Chromium:
        self._dir = tempfile.mkdtemp(prefix="ahrs-viz-chromium-")
        # chromium's stderr into a file: it writes a lot there, and a pipe nobody reads fills and blocks it
        self._stderr = open(os.path.join(self._dir, "stderr.txt"), "wb")
        self.proc = subprocess.Popen(
            [
                self.executable,
                *CHROMIUM_FLAGS,
                f"--user-data-dir={self._dir}",
                f"--window-size={self.width},{self.height}",
                "--remote-debugging-port=0",
                "about:blank",
            ],
            stdout=subprocess.DEVNULL,
            stderr=self._stderr,
        )
        try:
            port_file = os.path.join(self._dir, "DevToolsActivePort")
            deadline = time.monotonic() + self.timeout
            while not os.path.exists(port_file) or os.path.getsize(port_file) == 0:
                if self.proc.poll() is not None:
                    with open(os.path.join(self._dir, "stderr.txt"), "rb") as f:
                        err = f.read().decode(errors="replace")[-2000:]
                    raise ChromiumError(f"chromium exited with {self.proc.returncode}: {err.strip()}")
                if time.monotonic() > deadline:
                    raise ChromiumError("chromium did not open its DevTools port")
                time.sleep(0.05)
            with open(port_file) as f:
                self.port = int(f.read().split()[0])
            targets = self._json("list")
            page = next(t for t in targets if t.get("type") == "page")
            self.page = Page(page["webSocketDebuggerUrl"], self.width, self.height, self.timeout, page["id"])
            self.pages.append(self.page)
        except BaseException:
            self._cleanup()
            raise
        return self

    def _json(self, what: str, method: str = "GET"):
        req = urllib.request.Request(f"http://127.0.0.1:{self.port}/json/{what}", method=method)
        with urllib.request.urlopen(req, timeout=10) as r:
            return json.load(r)

    def new_page(self, url: str = "about:blank", width: int | None = None, height: int | None = None) -> Page:
        target = self._json(f"new?{url}", method="PUT")
        page = Page(
            target["webSocketDebuggerUrl"], width or self.width, height or self.height, self.timeout, target["id"]
        )
        self.pages.append(page)
        return page

    def close_page(self, page: Page) -> None:
        page.close()
        self.pages.remove(page)
        with contextlib.suppress(OSError):
            urllib.request.urlopen(f"http://127.0.0.1:{self.port}/json/close/{page.target_id}", timeout=10).close()

    @contextlib.contextmanager
    def tab(self, width: int | None = None, height: int | None = None, url: str = "about:blank"):
        """A new tab, closed on leaving: tests sharing one browser leave no page drawing behind them."""
        page = self.new_page(url, width, height)
        try:
            yield page
        finally:
            self.close_page(page)

    def __exit__(self, *exc) -> None:
        for p in self.pages:
            p.close()
        self._cleanup()

    def _cleanup(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        self._stderr.close()
        shutil.rmtree(self._dir, ignore_errors=True)
