"""The GPS track panel: the raw fixes and the filtered track in a local metric plot (SVG drawn here,
no map tiles: it works offline), and the position Kalman filter's predict/correct at the latest fix
(seed chapter 7, eqs. 7.5-7.9): the gain, and the covariance shrinking as fixes arrive.

Plain functions returning HTML from a file's ``meta["gps_track"]`` (what ``--gps`` attaches:
:func:`ahrs_viz.batch.attach_gps`); :class:`TrackPanel` puts them in the dashboard.
"""

from __future__ import annotations

import html
import math

import numpy as np

FONT = "font-family:system-ui,sans-serif;font-size:12px"
MAX_DOTS = 600  # fixes drawn (the latest ones): a long flight stays a light page


def _nice(x: float) -> float:
    """1, 2 or 5 × 10ⁿ at or above ``x``."""
    if not x > 0:
        return 1.0
    e = 10.0 ** math.floor(math.log10(x))
    return next(m * e for m in (1.0, 2.0, 5.0, 10.0) if m * e >= x)


def track_svg(fixes_ne, track_ne, smoothed_ne=None, width: int = 320, height: int = 260) -> str:
    """An SVG of raw fixes (grey dots), the causal track (blue) and the smoothed one (orange, thin),
    north up, east right, one scale on both axes, a scale bar in metres. Arrays are (N, 2) north, east."""
    sets = [np.asarray(a, dtype=float).reshape(-1, 2) for a in (fixes_ne, track_ne) if a is not None]
    if smoothed_ne is not None:
        sets.append(np.asarray(smoothed_ne, dtype=float).reshape(-1, 2))
    pts = np.vstack(sets) if sets else np.zeros((0, 2))
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if len(pts) == 0:
        return f'<div style="{FONT};color:#666">no GPS fixes yet</div>'
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    span = max(float((hi - lo).max()), 20.0) * 1.1
    mid = (lo + hi) / 2.0
    pad = 14
    scale = min(width, height - pad) / span

    def xy(a):
        a = np.asarray(a, dtype=float).reshape(-1, 2)
        ok = np.all(np.isfinite(a), axis=1)
        x = width / 2 + (a[:, 1] - mid[1]) * scale
        y = (height - pad) / 2 - (a[:, 0] - mid[0]) * scale
        return x, y, ok

    parts = [
        (
            f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
            f'viewBox="0 0 {width} {height}" style="background:#fafbfc;border:1px solid #d0d5da;border-radius:6px">'
        )
    ]
    x, y, ok = xy(np.asarray(fixes_ne, dtype=float)[-MAX_DOTS:])
    parts += [
        f'<circle cx="{a:.1f}" cy="{b:.1f}" r="1.6" fill="#9aa3ab"/>' for a, b, g in zip(x, y, ok, strict=True) if g
    ]

    def line(a, color, w):
        if a is None:
            return ""
        x, y, ok = xy(a)
        p = " ".join(f"{u:.1f},{v:.1f}" for u, v, g in zip(x, y, ok, strict=True) if g)
        return f'<polyline points="{p}" fill="none" stroke="{color}" stroke-width="{w}"/>' if p else ""

    parts.append(line(smoothed_ne, "#f08c1e", 1.0))
    parts.append(line(track_ne, "#2f5fe0", 1.8))
    if track_ne is not None:
        x, y, ok = xy(np.asarray(track_ne, dtype=float)[-1:])
        if ok[0]:
            parts.append(f'<circle cx="{x[0]:.1f}" cy="{y[0]:.1f}" r="4" fill="#2f5fe0"/>')
    bar = _nice(span / 5)
    px = bar * scale
    yb = height - 5
    parts.append(
        f'<line x1="8" y1="{yb}" x2="{8 + px:.1f}" y2="{yb}" stroke="#333" stroke-width="2"/>'
        f'<text x="{12 + px:.1f}" y="{yb + 1}" font-size="10" fill="#333">{bar:g} m</text>'
        f'<text x="{width - 12}" y="14" font-size="11" fill="#333" text-anchor="middle">N↑</text>'
    )
    parts.append("</svg>")
    legend = (
        f'<div style="{FONT};color:#555;margin-top:2px"><span style="color:#9aa3ab">●</span> fixes '
        f'<span style="color:#2f5fe0">━</span> filtered (live) '
        f'<span style="color:#f08c1e">━</span> smoothed (whole file)</div>'
    )
    return "<div>" + "".join(parts) + legend + "</div>"


def _sparkline(values, width: int = 300, height: int = 46) -> str:
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v) & (v > 0)]
    if len(v) < 2:
        return ""
    lv = np.log10(v)
    lo, hi = float(lv.min()), float(lv.max())
    rng = max(hi - lo, 1e-9)
    x = np.linspace(2, width - 2, len(v))
    y = 2 + (hi - lv) / rng * (height - 4)
    p = " ".join(f"{a:.1f},{b:.1f}" for a, b in zip(x, y, strict=True))
    return (
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
        f'style="background:#fafbfc;border:1px solid #d0d5da;border-radius:4px">'
        f'<polyline points="{p}" fill="none" stroke="#2e86de" stroke-width="1.5"/></svg>'
    )


def kalman_step_html(run, k: int, history: int = 100) -> str:
    """The filter's predict and correct at fix ``k`` on the north axis: ``dt``, the prior and
    posterior standard deviations of position and velocity (√ of P's diagonal), the innovation
    ``z − H x⁻`` and the gain ``K`` (eq. 7.7), then σ of the position over the last ``history``
    fixes (log scale): large at the start, shrinking as fixes arrive, settling where prediction
    and correction balance."""
    n = len(run.t)
    if n == 0 or not (0 <= k < n):
        return f'<div style="{FONT};color:#666">no fix yet</div>'
    dt = float(run.t[k] - run.t[k - 1]) if k > 0 else math.nan
    Pp, Pc = run.P_prior[k, 0], run.P_post[k, 0]
    z = run.z[k, 0]
    innov = z - run.x_prior[k, 0, 0] if math.isfinite(z) else math.nan
    K = run.gain[k, 0]
    m = run.model
    head = (
        "the seed's model (Q = I, R = 1000, no ½a·dt²)"
        if m.model == "seed"
        else f"constant acceleration, accuracy {m.accuracy_m:g} m, jerk {m.jerk:g} m/s²/√s"
    )

    def s(x):
        return "—" if not (x >= 0) else f"{math.sqrt(x):.2f}"

    rows = [
        (
            "predict (7.5, 7.6)",
            f"x⁻ = A x⁺, P⁻ = A P A<sup>T</sup> + Q over dt = {dt:.2f} s"
            if math.isfinite(dt)
            else "first fix: the filter starts here",
        ),
        ("prior σ", f"position {s(Pp[0, 0])} m, velocity {s(Pp[1, 1])} m/s"),
        ("innovation", "—" if not math.isfinite(innov) else f"z − H x⁻ = {innov:+.2f} m"),
        (
            "gain (7.7)",
            "K = P⁻H<sup>T</sup>(HP⁻H<sup>T</sup> + R)<sup>−1</sup> = (" + ", ".join(f"{g:.3f}" for g in K) + ")",
        ),
        ("correct (7.8, 7.9)", f"posterior σ: position {s(Pc[0, 0])} m, velocity {s(Pc[1, 1])} m/s"),
    ]
    table = "".join(
        f'<tr><td style="padding:1px 6px 1px 0;color:#555;white-space:nowrap;vertical-align:top">{a}</td>'
        f"<td>{b}</td></tr>"
        for a, b in rows
    )
    lo = max(0, k + 1 - history)
    spark = _sparkline(run.P_post[lo : k + 1, 0, 0, 0] ** 0.5)
    return (
        f'<div style="{FONT}"><div>fix {k + 1} of {n} (north axis), {html.escape(head)}</div>'
        f'<table style="{FONT};border-collapse:collapse;margin-top:3px">{table}</table>'
        + (
            f'<div style="margin-top:4px;color:#555">σ of the position over the last {k + 1 - lo} fixes '
            f"(log scale)</div>{spark}"
            if spark
            else ""
        )
        + "</div>"
    )


def gps_track_of(source) -> dict | None:
    """The ``meta["gps_track"]`` of what a pipeline plays (a replay source or a replay player's
    session), the live filter's recent fixes (a GPS source with a tracker: ``live`` set, no smoothed
    track), or None."""
    tracker = getattr(source, "tracker", None)
    if tracker is not None and hasattr(tracker, "run"):
        lock = getattr(source, "_lock", None)
        if lock is not None:
            with lock:
                run = tracker.run()
        else:
            run = tracker.run()
        return {"t": run.t, "run": run, "smoothed": None, "live": True} if len(run.t) else None
    for obj in (source, getattr(source, "session", None)):
        data = getattr(obj, "data", None)
        meta = getattr(data, "meta", None)
        if isinstance(meta, dict) and meta.get("gps_track") is not None:
            return meta["gps_track"]
    return None


def panel_html(gt: dict | None, t_now: float | None) -> tuple[str, str]:
    """(track plot, Kalman step) HTML at file time ``t_now`` (None: the end) of a ``gps_track``."""
    if gt is None:
        msg = (
            f'<div style="{FONT};color:#666">No GPS track: give a GPS file with positions '
            f"(<code>--gps FILE.nmea</code>) to see its fixes filtered here.</div>"
        )
        return msg, msg
    run, t = gt["run"], np.asarray(gt["t"], dtype=float)
    latest = t_now is None or not math.isfinite(t_now) or gt.get("live")  # live: the fixes' host clock
    k = len(t) - 1 if latest or t_now is None else int(np.searchsorted(t, t_now, side="right")) - 1
    if k < 0:
        return track_svg(np.zeros((0, 2)), None), kalman_step_html(run, -1)
    fixes = run.z[: k + 1, :2]
    causal = run.x_post[: k + 1, :2, 0]
    smoothed = gt.get("smoothed")
    return (track_svg(fixes, causal, None if smoothed is None else smoothed[:, :2, 0]), kalman_step_html(run, k))


class TrackPanel:
    """The panel in the dashboard: ``TrackPanel(gui)`` inside a folder, ``refresh(source, t)``."""

    def __init__(self, gui) -> None:
        gui.add_markdown(
            "The seed's position Kalman filter (chapter 7): GPS fixes with 10 m noise, "
            "filtered. Predict, then correct with each fix; the gain falls as the covariance shrinks."
        )
        self.plot = gui.add_html("")
        self.step = gui.add_html("")

    def refresh(self, source, t_now: float | None) -> None:
        plot, step = panel_html(gps_track_of(source), t_now)
        if plot != self.plot.content:
            self.plot.content = plot
        if step != self.step.content:
            self.step.content = step
