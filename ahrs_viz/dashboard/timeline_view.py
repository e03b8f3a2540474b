"""The replay timeline's drawing, as plain functions: SVG and HTML text from a session and the
instant shown (the marker strip, the error charts against the reference, BROAD's metrics table,
the marker list, the status line) and the time labels. No viser here; :class:`.timeline.Timeline`
moves their output to the browsers, and the tests call them without a browser.
"""

from __future__ import annotations

import html
import math
from typing import TYPE_CHECKING

import numpy as np

from ..replay import markers as mk
from . import plots

if TYPE_CHECKING:
    from ..replay.player import Player

W = 720.0  # SVG width (scaled to the panel)
PAD_L, PAD_R = 46.0, 10.0
STRIP_H = 30.0
CHART_H, CHART_GAP = 30.0, 9.0
MARKER_COLORS = {"rest": "#2e9e4f", "mag": "#b03cc8", "gap": "#6d737a", "bad": "#e07b00"}
NOW_COLOR = "#e0342b"
CHARTS = (("total", "total"), ("heading", "heading"), ("inclination", "incl."))
FONT = "font-family=\"system-ui, -apple-system, 'Segoe UI', sans-serif\""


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
