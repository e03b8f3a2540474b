"""The replay's timeline: transport, scrubbing, markers, errors against the truth, metrics, files.

The dashboard adds it when its feed is seekable (a :class:`~ahrs_viz.replay.Player`). It is a
panel docked under the right-hand panel with three tabs:

- **Timeline**: the instant shown (time, sample, state), the scrub slider with time labels, the
  transport (previous marker, −1 s, −1 sample, play/pause, +1 sample, +1 s, next marker), the
  speed (0.1× to 10×) and loop; the *range* (two handles) that the charts show, that the metrics'
  second column covers and that *export* writes; the marker strip (rest, magnetic disturbance,
  gap, bad lines, with the instant shown); with a reference, the error charts (total, heading,
  inclination of every filter) and the table of BROAD's metrics per filter, file and range.
- **Markers**: every marker, and a jump-to list.
- **Files**: the recordings browser (only the allowed folders: :mod:`ahrs_viz.replay.folders`),
  a progress bar while a file opens or a filter runs, and export of the range.

Dragging the slider seeks the player; the 3D view, the instruments and the plots follow because
they read the player. The drawing is done by the plain functions of :mod:`.timeline_view` (SVG
and HTML text); the :class:`Timeline` handlers (``scrub``, ``press``, ``set_range``, ``jump``, ``open_entry``,
``export``) are what the GUI callbacks call, and what the tests call without a browser.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING

from .. import fusion
from ..errors import UserError
from ..replay.folders import Entry, UnsafePath, export_folder, list_recordings, new_file
from ..replay.player import SPEEDS, Player
from .timeline_view import (
    error_charts_svg,
    fmt_time,
    marker_options,
    markers_html,
    metrics_html,
    nice_ticks,
    status_line,
    strip_svg,
)
from .view import md_cell

if TYPE_CHECKING:
    import viser  # (the handles' types; the module itself is imported by the server)

log = logging.getLogger(__name__)

CHART_EVERY_S = 1.0  # the charts' instant line moves at most this often while playing (they are big)
STRIP_EVERY_S = 0.25  # the same for the marker strip (a file with thousands of markers makes it big too)
USER_HOLD_S = 0.6  # after a user's drag the server leaves the slider alone for this long

TRANSPORT = ("« marker", "−1 s", "−1", "play", "+1", "+1 s", "marker »")
# The Timeline tab's elements in order (the slider and the range are re-made for each file in place).
ORDER = {
    k: float(i)
    for i, k in enumerate(
        ("status", "progress", "slider", "transport", "speed", "loop", "range", "strip", "charts", "metrics")
    )
}


class Timeline:
    """The timeline panel of a dashboard whose feed is a :class:`Player`."""

    def __init__(self, dash, player: Player, folders=()) -> None:
        self.dash = dash
        self.player = player
        self.folders = list(folders)
        self.entries: dict[str, Entry] = {}
        self.range = (0.0, player.session.duration)
        self.message = ""  # the Files tab's last result or error
        self._version = -1
        self._session = None
        self._user_t = 0.0  # when a user last dragged the slider
        self._resync = 0  # pushes of the slider's value still owed to the browsers after a drag
        self._chart_t = 0.0
        self._strip_t = 0.0
        self._chart_key: tuple | None = None
        self._params_for: tuple | None = None  # the main filter and params the dashboard's sliders show
        self._lock = threading.RLock()
        self._build()
        self.rebuild()

    # ------------------------------------------------------------------ building

    def _build(self) -> None:
        gui = self.dash.server.gui
        self.panel = gui.add_panel()
        o = ORDER
        self.tab = self.panel.add_tab("Timeline")  # re-entered for the slider and range of each file
        with self.tab:
            self.status_html = gui.add_html("", order=o["status"])
            self.progress = gui.add_progress_bar(0.0, visible=False, animated=True, order=o["progress"])
            self.slider: viser.GuiSliderHandle[float] | None = None  # (made per file by rebuild)
            self.transport = gui.add_button_group(
                "", TRANSPORT, order=o["transport"], hint="jump between markers, step a second or a sample, play/pause"
            )
            self.transport.on_click(lambda e: self.press(e.target.value))
            self.speed = gui.add_button_group(
                "speed",
                tuple(f"{s:g}×" for s in SPEEDS),
                order=o["speed"],
                hint="playback speed (the file's own time × this)",
            )
            self.speed.on_click(lambda e: self.set_speed(float(e.target.value.rstrip("×"))))
            self.loop = gui.add_checkbox("loop", self.player.loop, hint="start again at the end", order=o["loop"])
            self.loop.on_update(lambda e: self.player.set_loop(bool(self.loop.value)))
            self.range_slider: viser.GuiMultiSliderHandle[float] | None = None
            self.strip_html = gui.add_html("", order=o["strip"])
            self.charts_html = gui.add_html("", order=o["charts"])
            self.metrics = gui.add_html("", order=o["metrics"])
        with self.panel.add_tab("Markers"):
            self.marker_dd = gui.add_dropdown("jump to", ("(jump to a marker)",))
            self.marker_dd.on_update(self._on_marker)
            self.markers_table = gui.add_html("")
        with self.panel.add_tab("Files"):
            gui.add_markdown(
                "Recordings in the allowed folders (the shipped `recordings/`, `./recordings` and "
                "`replay.folders` in the config; `--folder DIR` adds one)."
            )
            self.files_dd = gui.add_dropdown("file", ("(none found)",))
            self.open_btn = gui.add_button("open", hint="decode it and run the filters shown now")
            self.open_btn.on_click(lambda e: self._in_thread(self.open_entry, self.files_dd.value))
            self.rescan_btn = gui.add_button("rescan the folders")
            self.rescan_btn.on_click(lambda e: self.rescan())
            self.export_bg = gui.add_button_group(
                "export the range as",
                ("CSV", "recording", "3D HTML"),
                hint="written into the first configured folder (else ./recordings)",
            )
            self.export_bg.on_click(lambda e: self._in_thread(self.export, e.target.value))
            self.files_progress = gui.add_progress_bar(0.0, visible=False, animated=True)
            self.files_msg = gui.add_markdown("")
        # Docked under the right-hand panel: it covers neither the 3D view nor the instruments (a
        # floating panel hid the model at 1280×720).
        self.panel.dock_below(gui.main_panel)
        self.rescan()

    def _in_thread(self, fn, *args) -> None:
        threading.Thread(target=fn, args=args, daemon=True, name="ahrs-viz-timeline-job").start()

    def rebuild(self) -> None:
        """(Re)make what depends on the file (the slider, its marks, the range, the marker lists) and
        on its filters (the charts, the metrics)."""
        s = self.player.session
        with self._lock, self.dash.server.atomic():
            if s is not self._session:
                self._new_file(s)
            self.metrics.content = metrics_html(s, *self.range)
            self.charts_html.content = error_charts_svg(s, *self.range, now=self.player.position())
            self._sync_controls()
        self._version = self.player.version
        self._chart_key = None
        # A switch of the main filter (or *defaults*) computed in the background: its sliders once its
        # estimates are in. Not after a slider's own change: rebuilding would take the slider from under a drag.
        main = s.tracks[s.main]
        shown = (main.name, main.params)
        old = self._params_for
        if (
            old is not None
            and shown != old
            and hasattr(self.dash, "_rebuild_params")
            and (main.name != old[0] or main.params == fusion.filter_class(main.name).Params())
        ):
            self.dash._rebuild_params()
        self._params_for = shown

    def _sync_controls(self) -> None:
        """The Controls tab shows the filters the player runs (compared ones may come from --compare)."""
        boxes = getattr(self.dash, "compare_boxes", {})
        compared = set(self.player.compare_names)
        for name, cb in boxes.items():
            if cb.value != (name in compared):
                cb.value = name in compared
        dd = getattr(self.dash, "filter_dd", None)
        wanted = self.player.switching or self.player.filter_name  # (the one asked for, while it is computed)
        if dd is not None and dd.value != wanted:
            dd.value = wanted

    def _new_file(self, s) -> None:
        gui = self.dash.server.gui
        step = 0.01 if s.duration <= 600 else 0.1
        dur = max(s.duration, step)  # a file whose samples share one time still gets a slider (viser: max > min)
        marks = tuple((t, fmt_time(t, 0)) for t in nice_ticks(0.0, dur, 6))
        if self.slider is not None:
            self.slider.remove()
        if self.range_slider is not None:
            self.range_slider.remove()
        with self.tab:
            self.slider = gui.add_slider(
                "time",
                0.0,
                round(dur, 2),
                step,
                0.0,
                marks=marks,
                order=ORDER["slider"],
                hint="drag to move every view to that instant",
            )
            self.slider.on_update(self._on_slider)
            self.range_slider = gui.add_multi_slider(
                "range",
                0.0,
                round(dur, 2),
                step,
                (0.0, round(dur, 2)),
                min_range=step,
                order=ORDER["range"],
                hint="what the error charts show, the metrics' range column and what export writes",
            )
            self.range_slider.on_update(self._on_range)
        self.range = (0.0, s.duration)
        self._session = s
        self.marker_dd.options = marker_options(s.markers)
        self.markers_table.content = markers_html(s.markers)
        ws = getattr(self.dash, "window_slider", None)
        if ws is not None:
            ws.max = max(5, int(math.ceil(s.duration)))

    def rescan(self) -> None:
        entries = list_recordings(self.folders)
        self.entries = {e.key: e for e in entries}
        options = tuple(self.entries) or ("(none found)",)
        self.files_dd.options = options
        current = Path(self.player.session.path).name
        for key, e in self.entries.items():
            if Path(e.name).name == current:
                self.files_dd.value = key
                break

    # ------------------------------------------------------------------ handlers (the tests call these)

    def scrub(self, t: float) -> None:
        """The slider was dragged to ``t``: every view moves there; playing goes on from there."""
        self._user_t = time.monotonic()
        self._resync = 2
        self.player.seek(t)

    def press(self, button: str) -> None:
        p, s = self.player, self.player.session
        if button in ("play", "pause"):
            p.toggle()
        elif button == "−1 s":
            p.step_seconds(-1.0)
        elif button == "+1 s":
            p.step_seconds(1.0)
        elif button == "−1":
            p.step(-1)
        elif button == "+1":
            p.step(1)
        elif button in ("« marker", "marker »"):
            now = p.position()
            starts = [m.start for m in s.markers]
            if button == "marker »":
                nxt = [t for t in starts if t > now + 1e-6]
                if nxt:
                    p.seek(nxt[0])
            else:
                prev = [t for t in starts if t < now - 0.05]
                p.seek(prev[-1] if prev else 0.0)
        else:
            raise ValueError(f"unknown transport button {button!r}")

    def set_speed(self, speed: float) -> None:
        self.player.set_speed(speed)

    def set_range(self, t0: float, t1: float) -> None:
        s = self.player.session
        t0, t1 = sorted((min(max(float(t0), 0.0), s.duration), min(max(float(t1), 0.0), s.duration)))
        self.range = (t0, t1)
        self.metrics.content = metrics_html(s, t0, t1)
        self._chart_key = None

    def jump(self, k: int) -> None:
        """Show marker ``k`` (its start)."""
        m = self.player.session.markers[k]
        self.player.seek(m.start)

    def open_entry(self, key: str) -> bool:
        """Open a file the browser lists. ``key`` comes from the browser: only a listed entry is
        opened, through :func:`~ahrs_viz.replay.folders.resolve_in`; anything else is refused."""
        entry = self.entries.get(key) if isinstance(key, str) else None
        try:
            if entry is None:
                log.warning("recordings browser: refused %r: not a listed file", key)
                raise UnsafePath(f"{key!r}: not a file the browser lists")
            path = entry.path()
            self.message = f"opening {md_cell(entry.name)} …"
            self.files_msg.content = self.message
            session = self.player.open(path)
        except UserError as e:
            self.message = f"**could not open:** {md_cell(e)}"
            self.files_msg.content = self.message
            return False
        if session is not None:
            warn = "".join(f"\n- {md_cell(w)}" for w in session.warnings[:5])
            self.message = f"opened **{md_cell(entry.name)}** ({len(session)} samples)" + (
                f"; warnings:{warn}" if warn else ""
            )
            self.files_msg.content = self.message
        return session is not None

    def export(self, kind: str) -> Path | None:
        """Write the range into the export folder: ``CSV``, ``recording`` or ``3D HTML``."""
        from ..replay import export as ex

        s = self.player.session
        t0, t1 = self.range
        stem = f"{Path(s.name).name.split('.')[0]}_{t0:.0f}-{t1:.0f}s"
        try:
            if kind == "recording" and s.format != "recording":
                raise UserError(
                    f"{s.name} is {s.format or 'not a recording'}: only a recording can be cut to a "
                    "recording; export CSV instead"
                )
            suffix = {"CSV": ".csv", "recording": ".rec", "3D HTML": ".html"}[kind]
            out = new_file(export_folder(self.folders), stem, suffix)
            if kind == "CSV":
                n = ex.export_csv(s.data, t0, t1, out)
            elif kind == "recording":
                n = ex.export_recording(s.path, t0, t1, out)
            else:
                from .scene_export import write_scene_html

                n = write_scene_html(s, t0, t1, out, model=self.dash.model)
        except UserError as e:
            self.message = f"**export failed:** {md_cell(e)}"
            self.files_msg.content = self.message
            return None
        self.message = f"wrote {n} samples to {md_cell(out)}"
        self.files_msg.content = self.message
        self.rescan()
        return out

    # ------------------------------------------------------------------ GUI callbacks

    def _on_slider(self, event) -> None:
        if event.client is None or self.slider is None:  # the server moving it during play
            return
        self.scrub(float(self.slider.value))

    def _on_range(self, event) -> None:
        if self.range_slider is None:
            return
        lo, hi = self.range_slider.value
        self.set_range(lo, hi)

    def _on_marker(self, event) -> None:
        v = self.marker_dd.value
        if event.client is None or not v[:1].isdigit():
            return
        self.jump(int(v.split(".", 1)[0]) - 1)

    # ------------------------------------------------------------------ refreshing

    def refresh(self) -> None:
        """With every frame: the status line, the slider, the strip, the play button, the progress."""
        p = self.player
        if p.version != self._version:
            self.rebuild()
        s = p.session
        now = p.position()
        with self._lock, self.dash.server.atomic():
            line = status_line(p)
            if line != self.status_html.content:
                self.status_html.content = line
            busy = p.busy
            for bar in (self.progress, self.files_progress):
                bar.visible = busy is not None
                if busy is not None:
                    bar.value = round(100 * min(max(busy[0], 0.0), 1.0), 1)
            label = "pause" if p.playing else "play"
            opts = tuple(label if o in ("play", "pause") else o for o in TRANSPORT)
            if self.transport.options != opts:
                self.transport.options = opts
            idle = time.monotonic() - self._user_t
            slider = self.slider
            if idle > USER_HOLD_S and slider is not None:
                v = min(max(round(now, 2), slider.min), slider.max)
                if abs(slider.value - v) > slider.step / 2:
                    slider.value = v  # type: ignore[misc]  # viser 1.1: the setter is apart from the getter, so mypy sees it read-only
                elif self._resync and idle > USER_HOLD_S * (3 - self._resync):
                    # A browser ignores the server's value while its slider is being dragged and
                    # then keeps its own (once 54.2 s shown against 1:14.85 played): after a drag,
                    # push the value again even though the server's copy already has it (viser
                    # sends nothing for an unchanged value, hence the step there and back).
                    self._resync -= 1
                    other = v - slider.step if v - slider.step >= slider.min else v + slider.step
                    slider.value = other  # type: ignore[misc]  # viser 1.1: the setter is apart from the getter, so mypy sees it read-only
                    slider.value = v  # type: ignore[misc]  # viser 1.1: the setter is apart from the getter, so mypy sees it read-only
            mono = time.monotonic()
            if not p.playing or mono - self._strip_t >= STRIP_EVERY_S or mono - self._user_t < USER_HOLD_S:
                strip = strip_svg(s.markers, s.duration, now, self.range)
                if strip != self.strip_html.content:
                    self.strip_html.content = strip
                self._strip_t = mono

    def refresh_slow(self) -> None:
        """With the plots: the error charts (their instant line at most every second while playing)."""
        p = self.player
        now = p.position()
        key = (self.range, p.version, tuple(p.session.filters))
        moving = p.playing or time.monotonic() - self._user_t < USER_HOLD_S
        if key == self._chart_key and moving and time.monotonic() - self._chart_t < CHART_EVERY_S:
            return
        charts = error_charts_svg(p.session, *self.range, now=now)
        if charts != self.charts_html.content:
            self.charts_html.content = charts
        self._chart_key, self._chart_t = key, time.monotonic()
