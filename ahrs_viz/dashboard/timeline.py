"""The replay's timeline: transport, scrubbing, markers, errors against the truth, metrics, files.

The dashboard adds it when its feed is seekable (a :class:`~ahrs_viz.replay.Player`). It is a
panel floating at the bottom of the 3D view with three tabs:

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
they read the player. The drawing is done by the plain functions at the top (SVG and HTML text);
the :class:`Timeline` handlers (``scrub``, ``press``, ``set_range``, ``jump``, ``open_entry``,
``export``) are what the GUI callbacks call, and what the tests call without a browser.
"""

from __future__ import annotations

import html
import logging
import math
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .. import fusion
from ..errors import UserError
from ..replay import markers as mk
from ..replay.folders import Entry, UnsafePath, export_folder, list_recordings, new_file
from ..replay.player import SPEEDS, Player
from . import plots
from .scene import INITIAL_CAMERA
from .view import md_cell

if TYPE_CHECKING:
    import viser  # (the handles' types; the module itself is imported by the server)

log = logging.getLogger(__name__)

W = 720.0  # SVG width (scaled to the panel)
PAD_L, PAD_R = 46.0, 10.0
STRIP_H = 30.0
CHART_H, CHART_GAP = 30.0, 9.0
PANEL_WIDTH = 760  # px
MARKER_COLORS = {"rest": "#2e9e4f", "mag": "#b03cc8", "gap": "#6d737a", "bad": "#e07b00"}
NOW_COLOR = "#e0342b"
CHARTS = (("total", "total"), ("heading", "heading"), ("inclination", "incl."))
FONT = "font-family=\"system-ui, -apple-system, 'Segoe UI', sans-serif\""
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


# ---------------------------------------------------------------------------------------------- text


def fmt_time(s: float, digits: int = 2) -> str:
    """``m:ss.ss`` (``h:mm:ss`` from an hour): the timeline's labels."""
    if not math.isfinite(s):
        return "—"
    sign = "−" if s < 0 else ""
    s = abs(s)
    if s >= 3600:
        h, rem = divmod(int(round(s)), 3600)
        return f"{sign}{h}:{rem // 60:02d}:{rem % 60:02d}"
    m, sec = divmod(s, 60.0)
    if round(sec, digits) >= 60:
        m, sec = m + 1, 0.0
    width = 3 + digits if digits else 2
    return f"{sign}{int(m)}:{sec:0{width}.{digits}f}"


def nice_ticks(t0: float, t1: float, n: int = 7) -> list[float]:
    """About ``n`` round times (1, 2, 5 × 10^k s, or minutes) between t0 and t1."""
    span = t1 - t0
    if not (span > 0 and math.isfinite(span)):
        return [t0]
    raw = span / max(1, n)
    steps = (0.1, 0.2, 0.5, 1, 2, 5, 10, 15, 30, 60, 120, 300, 600, 900, 1800, 3600, 7200)
    step = next((s for s in steps if s >= raw), None)
    if step is None:  # beyond two hours a tick: 1, 2 or 5 x 10^k s, so the count stays about n
        k = 10.0 ** math.floor(math.log10(raw))
        step = next(m * k for m in (1, 2, 5, 10) if m * k >= raw)
    first = math.ceil(t0 / step - 1e-9) * step
    count = min(int((t1 - first) / step + 1e-9) + 1, 4 * max(1, n) + 2)  # (bounded whatever the span)
    return [round(first + k * step, 6) for k in range(count)]


def _x(t: float, t0: float, t1: float) -> float:
    return PAD_L + (W - PAD_L - PAD_R) * ((t - t0) / (t1 - t0) if t1 > t0 else 0.0)


def _n(v: float) -> str:
    return f"{v:.1f}".rstrip("0").rstrip(".")


def strip_svg(markers, duration: float, now: float, rng: tuple[float, float]) -> str:
    """The whole file as a strip: marker lanes, the range (shaded), the instant shown (red) and
    time labels. Markers narrower than a pixel are drawn one pixel wide."""
    t0, t1 = 0.0, max(duration, 1e-9)
    lanes = {k: i for i, k in enumerate(("rest", "mag", "gap", "bad"))}
    lane_h = 4.0
    parts = [
        f'<rect x="{_n(PAD_L)}" y="1" width="{_n(W - PAD_L - PAD_R)}" height="{_n(lane_h * 4 + 2)}" fill="#f1f3f5"/>'
    ]
    a, b = (_x(min(max(v, t0), t1), t0, t1) for v in rng)
    parts.append(
        f'<rect x="{_n(a)}" y="0" width="{_n(max(b - a, 1))}" height="{_n(lane_h * 4 + 4)}" '
        f'fill="#2f5fe0" fill-opacity="0.13"/>'
    )
    last: dict[str, float] = {}
    for m in markers:
        x0, x1 = _x(m.start, t0, t1), _x(m.end, t0, t1)
        if x1 - x0 < 1.0:
            if last.get(m.kind, -9.0) > x0 - 1.0:
                continue  # one pixel is drawn already
            x1 = x0 + 1.0
        last[m.kind] = x1
        y = 2 + lanes[m.kind] * lane_h
        parts.append(
            f'<rect x="{_n(x0)}" y="{_n(y)}" width="{_n(x1 - x0)}" height="{_n(lane_h - 0.6)}" '
            f'fill="{MARKER_COLORS[m.kind]}"><title>{html.escape(m.label)}</title></rect>'
        )
    for t in nice_ticks(t0, t1, 8):
        x = _x(t, t0, t1)
        parts.append(
            f'<line x1="{_n(x)}" y1="{_n(lane_h * 4 + 3)}" x2="{_n(x)}" y2="{_n(lane_h * 4 + 6)}" '
            f'stroke="#888"/><text x="{_n(x)}" y="{_n(STRIP_H - 2)}" font-size="9" fill="#555" '
            f'text-anchor="middle">{fmt_time(t, 0)}</text>'
        )
    xn = _x(min(max(now, t0), t1), t0, t1)
    parts.append(
        f'<line id="timeline-now" data-t="{now:.3f}" x1="{_n(xn)}" y1="0" x2="{_n(xn)}" '
        f'y2="{_n(lane_h * 4 + 6)}" stroke="{NOW_COLOR}" stroke-width="2"/>'
    )
    parts.append('<text x="2" y="11" font-size="9" fill="#555">markers</text>')
    return (
        f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {_n(W)} {_n(STRIP_H)}" width="100%" '
        f'style="display:block" {FONT} id="timeline-strip">{"".join(parts)}</svg>'
        f'<div style="font-size:10px;color:#555;font-family:system-ui,sans-serif;margin:1px 0 0 {PAD_L / W:.1%}">'
        f"{_legend_html()}</div>"
    )


def _legend_html() -> str:
    return " ".join(
        f'<span style="white-space:nowrap;margin-right:8px"><span style="color:{MARKER_COLORS[k]}">'
        f"■</span> {mk.LABELS[k]}</span>"
        for k in MARKER_COLORS
    )


def _binned(t: np.ndarray, y: np.ndarray, t0: float, t1: float, bins: int) -> tuple[np.ndarray, np.ndarray]:
    """Per pixel column the largest value (NaN where a column has no finite sample)."""
    edges = np.searchsorted(t, np.linspace(t0, t1, bins + 1))
    lo, hi = edges[:-1], edges[1:]
    out = np.full(bins, np.nan)
    has = hi > lo
    if np.any(has):
        red = np.fmax.reduceat(y, np.minimum(lo[has], len(y) - 1)) if len(y) else np.zeros(0)
        out[has] = red
    centres = 0.5 * (np.linspace(t0, t1, bins + 1)[:-1] + np.linspace(t0, t1, bins + 1)[1:])
    return centres, out


def _nice_ceiling(v: float) -> float:
    if not v > 0 or not math.isfinite(v):
        return 1.0
    e = 10 ** math.floor(math.log10(v))
    for m in (1, 2, 5, 10):
        if m * e >= v:
            return m * e
    return 10 * e


def error_series(session, t0: float, t1: float, bins: int) -> dict:
    """For each chart (total, heading, inclination): (x centres, {filter: per-column max error °})."""
    i0, i1 = session.range_indices(t0, t1)
    t = session.t[i0:i1]
    out = {}
    for key, _ in CHARTS:
        series = {}
        for name, track in session.tracks.items():
            if track.errors is None:
                continue
            x, y = _binned(t, np.rad2deg(track.errors[key][i0:i1]), t0, t1, bins)
            series[name] = y
        out[key] = (x if series else None, series)
    return out


def error_charts_svg(session, t0: float, t1: float, now: float | None = None) -> str:
    """Three small charts of the error against the reference over [t0, t1]: total, heading and
    inclination, a line per filter in its ghost colour (the main filter black), the instant shown."""
    if not session.has_reference or not session.tracks:
        return ""
    bins = int(W - PAD_L - PAD_R)
    names = session.filters
    compare = names[1:]
    data = error_series(session, t0, t1, bins)
    parts = []
    h_total = len(CHARTS) * (CHART_H + CHART_GAP) + 12
    for k, (key, label) in enumerate(CHARTS):
        x, series = data[key]
        top = k * (CHART_H + CHART_GAP) + 2
        vals = np.concatenate([v[np.isfinite(v)] for v in series.values()]) if series else np.zeros(0)
        ymax = _nice_ceiling(float(np.percentile(vals, 99)) * 1.05) if len(vals) else 1.0
        parts.append(
            f'<rect x="{_n(PAD_L)}" y="{_n(top)}" width="{_n(W - PAD_L - PAD_R)}" height="{_n(CHART_H)}" '
            f'fill="#fafbfc" stroke="#d6dbe0"/>'
        )
        parts.append(
            f'<text x="{_n(PAD_L - 3)}" y="{_n(top + 7)}" font-size="8" fill="#333" text-anchor="end">'
            f'{_n(ymax)}°</text><text x="{_n(PAD_L - 3)}" y="{_n(top + CHART_H)}" font-size="8" '
            f'fill="#333" text-anchor="end">0</text><text x="2" y="{_n(top + CHART_H / 2 + 3)}" '
            f'font-size="9" fill="#333" font-weight="600">{label}</text>'
        )
        for name in reversed(names):  # the main filter drawn last, on top
            y = series.get(name)
            if y is None:
                continue
            color = plots.MAIN if name == names[0] else plots.hex_color(plots.ghost_color(name, compare))
            px = PAD_L + np.arange(bins) + 0.5
            py = top + CHART_H - np.clip(y / ymax, 0, 1) * CHART_H
            path = []
            pen = False
            for xx, yy in zip(px, py, strict=True):
                if not math.isfinite(yy):
                    pen = False
                    continue
                path.append(f"{'L' if pen else 'M'}{xx:.0f} {yy:.1f}")
                pen = True
            parts.append(
                f'<path d="{"".join(path)}" fill="none" stroke="{color}" stroke-width="1.2" '
                f'stroke-linejoin="round"><title>{html.escape(name)} {key} error</title></path>'
            )
    for t in nice_ticks(t0, t1, 8):
        x = _x(t, t0, t1)
        parts.append(
            f'<text x="{_n(x)}" y="{_n(h_total - 1)}" font-size="9" fill="#555" text-anchor="middle">'
            f"{fmt_time(t, 0 if t1 - t0 > 20 else 1)}</text>"
        )
    if now is not None and t0 <= now <= t1:
        xn = _x(now, t0, t1)
        parts.append(
            f'<line id="charts-now" x1="{_n(xn)}" y1="0" x2="{_n(xn)}" y2="{_n(h_total - 11)}" '
            f'stroke="{NOW_COLOR}" stroke-width="1.5" stroke-opacity="0.8"/>'
        )
    legend = " ".join(
        f'<span style="white-space:nowrap;margin-right:8px"><span style="display:inline-block;width:14px;height:2px;'
        f'vertical-align:3px;background:{plots.MAIN if n == names[0] else plots.hex_color(plots.ghost_color(n, compare))}">'
        f"</span> {html.escape(n)}</span>"
        for n in names
    )
    ref = html.escape(session.data.ref_name or "the reference")  # a flight log's: the FC's own estimate
    return (
        f'<div style="font-size:11px;font-family:system-ui,sans-serif;color:#333;margin:2px 0">error against '
        f"{ref}, {fmt_time(t0, 1)} to {fmt_time(t1, 1)} (largest in each pixel): {legend}</div>"
        f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {_n(W)} {_n(h_total)}" width="100%" '
        f'style="display:block" {FONT} id="timeline-errors">{"".join(parts)}</svg>'
    )


def metrics_html(session, t0: float, t1: float) -> str:
    """BROAD's RMSE per filter, for the whole file and for the range (the table under the charts)."""
    rows = session.metrics_table(t0, t1)
    if not rows and session.has_reference and session.computing:
        return (
            '<div style="font-size:12px;color:#666;font-family:system-ui,sans-serif">The metrics show once '
            "the filters' estimates are computed.</div>"
        )
    if not rows:
        return (
            '<div style="font-size:12px;color:#666;font-family:system-ui,sans-serif">No reference in this '
            "file: no errors or metrics (plain CSV needs qw,qx,qy,qz; BROAD has opt_quat; a flight log "
            "its attitude estimate).</div>"
        )
    compare = session.filters[1:]
    th = 'style="padding:1px 6px;text-align:right;font-weight:600;color:#555"'
    head = (
        f'<tr><th></th><th colspan="3" {th}>whole file (RMSE °)</th><th colspan="3" {th}>range '
        f"{fmt_time(t0, 1)}–{fmt_time(t1, 1)}</th></tr>"
        f'<tr><th style="text-align:left;color:#555">filter</th>'
        + "".join(f"<th {th}>{h}</th>" for h in ("total", "heading", "incl.") * 2)
        + "</tr>"
    )
    body = []
    best = {
        c: min((r[c]["total_rmse_deg"] for r in rows if math.isfinite(r[c]["total_rmse_deg"])), default=None)
        for c in ("file", "range")
    }
    for r in rows:
        name = r["filter"]
        color = plots.MAIN if name == session.main else plots.hex_color(plots.ghost_color(name, compare))
        cells = []
        for c in ("file", "range"):
            m = r[c]
            for k in ("total", "heading", "inclination"):
                v = m[f"{k}_rmse_deg"]
                bold = k == "total" and len(rows) > 1 and v == best[c]  # the best total error in bold
                txt = f"{v:.2f}" if math.isfinite(v) else "—"
                cells.append(
                    f'<td style="padding:1px 6px;text-align:right;font-variant-numeric:tabular-nums;'
                    f'{"font-weight:700" if bold else ""}">{txt}</td>'
                )
        body.append(
            f'<tr data-filter="{html.escape(name)}"><td style="padding:1px 6px 1px 0;white-space:nowrap">'
            f'<span style="display:inline-block;width:10px;height:10px;border-radius:2px;background:{color};'
            f'vertical-align:-1px"></span> {html.escape(name)}{" (main)" if name == session.main else ""}</td>'
            f"{''.join(cells)}</tr>"
        )
    counted = rows[0]["range"]["samples"]
    return (
        f'<table id="timeline-metrics" style="border-collapse:collapse;font-size:12px;'
        f'font-family:system-ui,sans-serif">{head}{"".join(body)}</table>'
        f'<div style="font-size:10px;color:#666;font-family:system-ui,sans-serif">BROAD\'s metrics '
        f"(ahrs-viz eval): over the movement samples with a reference; {counted} in the range. The main "
        f"filter: Controls → Filter; more filters: Controls → Compare or --compare.</div>"
    )


def markers_html(markers, limit: int = 300) -> str:
    if not markers:
        return '<div style="font-size:12px;color:#666">No rest, disturbance, gap or bad line found.</div>'
    rows = "".join(
        f'<tr><td style="padding:0 6px 0 0;white-space:nowrap"><span style="color:{MARKER_COLORS[m.kind]}">■</span> '
        f'{mk.LABELS[m.kind]}</td><td style="padding:0 6px;text-align:right;white-space:nowrap">'
        f'{fmt_time(m.start, 1)}</td><td style="padding:0 6px;text-align:right;white-space:nowrap">'
        f'{fmt_time(m.end, 1)}</td><td style="padding:0 0 0 6px">{html.escape(m.detail)}</td></tr>'
        for m in markers[:limit]
    )
    more = f'<div style="color:#666">… and {len(markers) - limit} more</div>' if len(markers) > limit else ""
    return (
        f'<div style="font-size:11px;font-family:system-ui,sans-serif;max-height:260px;overflow:auto">'
        f'<table style="border-collapse:collapse">{rows}</table>{more}</div>'
    )


def status_line(player: Player) -> str:
    s = player.session
    i = player.index()
    state = player.status(i)["state"]
    return (
        f'<div id="timeline-status" style="font-size:13px;font-family:system-ui,sans-serif;'
        f'font-variant-numeric:tabular-nums"><b>{fmt_time(s.time_of(i))}</b> / {fmt_time(s.duration)} '
        f"&nbsp;·&nbsp; sample {i + 1} / {len(s)} &nbsp;·&nbsp; {html.escape(state)} &nbsp;·&nbsp; "
        f'<span style="color:#555">{html.escape(s.name)}</span></div>'
    )


def marker_options(markers, limit: int = 500) -> tuple[str, ...]:
    return ("(jump to a marker)",) + tuple(f"{k + 1}. {m.label}"[:110] for k, m in enumerate(markers[:limit]))


# ---------------------------------------------------------------------------------------------- GUI


def lowered_camera(drop: float = 0.85):
    """The dashboard's first view moved down by ``drop`` (world units): the model shows above the panel."""
    (px, py, pz), (lx, ly, lz) = INITIAL_CAMERA
    return (px, py, pz - drop), (lx, ly, lz - drop)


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
