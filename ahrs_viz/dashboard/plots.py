"""The plots' data from the pipeline's history: plain arrays, one tuple per uPlot chart.

Time runs from ``−window`` to 0 s (now). Long windows are thinned to at most ``max_points`` rows
(every k-th sample), so a refresh costs the same however high the sample rate and however long
the session: the history itself is a fixed-size ring buffer.
"""

from __future__ import annotations

import math

import numpy as np

from .. import metrics
from .. import rotation as rot
from ..pipeline import MAX_COMPARE
from .view import Display

MAX_POINTS = 500
HISTORY_COLUMNS = ("t", "q", "gyr", "acc", "mag", "ref_q", "device_q", "cmp_q")

# Series colours: x red, y green, z blue (as the axes in the scene); the magnitude grey.
XYZ = ("#e0342b", "#1f9e3a", "#2f5fe0")
NORM = "#7a828a"
MAIN = "#222222"
# Ghost colours (3D scene and error plot alike), in order of appearance.
TRUTH = (230, 170, 0)
DEVICE = (200, 60, 200)
COMPARE = ((0, 170, 220), (240, 110, 20), (130, 80, 220), (90, 180, 40))
assert len(COMPARE) >= MAX_COMPARE


def hex_color(rgb) -> str:
    return "#" + "".join(f"{int(c):02x}" for c in rgb)


def ghost_color(name: str, compare_names) -> tuple[int, int, int]:
    """A compare filter's colour, the device's, or the reference's (the one other ghost: "truth" or
    the flight controller's estimate it is named after)."""
    if name == "device":
        return DEVICE
    names = list(compare_names)
    return COMPARE[names.index(name) % len(COMPARE)] if name in names else TRUTH


def window_rows(history, window_s: float, rate_hz: float, max_points: int = MAX_POINTS) -> dict:
    """The history's last ``window_s`` seconds, thinned to about ``max_points`` rows."""
    n = len(history)
    if n == 0:
        return {}
    want = n if not rate_hz > 0 else min(n, int(math.ceil(window_s * rate_hz * 1.1)) + 1)
    step = max(1, int(math.ceil(want / max_points)))
    h = history.snapshot(last=want, step=step, columns=HISTORY_COLUMNS)
    t = h["t"][:, 0]
    keep = np.isfinite(t) & (t >= t[-1] - window_s)
    return {k: v[keep] for k, v in h.items()}


def _finite_rows(chart: tuple) -> tuple | None:
    """The rows where every series is finite (uPlot draws nothing at all from a NaN); None if none."""
    keep = np.all(np.isfinite(np.stack(chart)), axis=0)
    if not np.any(keep):
        return None
    return tuple(np.ascontiguousarray(a[keep]) for a in chart)


def _angles(q: np.ndarray, display: Display) -> np.ndarray:
    """(N, 3) roll, pitch, yaw in the display's frame and unit, as the dials show them (wrapped to
    ±180°: a turn through ±180° is a vertical line across the chart, as in a ground station)."""
    e = rot.quat_to_euler(display.in_frame(display.apply(q)))
    return e if display.units == "rad" else np.rad2deg(e)


def plot_data(h: dict, display: Display, compare_names=()) -> dict[str, tuple]:
    """Chart name -> (x, y1, y2, ...) for: attitude, gyro, accel, mag and, where the window has a
    reference, error (total, heading and inclination of the estimate; total of each compare filter
    and of the device). Errors are BROAD's (:mod:`ahrs_viz.metrics`), untared, in degrees.

    Only rows where a chart's every series is finite are kept (a reference lost to occlusion, a
    compare filter added a moment ago), and a chart without any is left out (no magnetometer)."""
    if not h or len(h["t"]) == 0:
        return {}
    t = h["t"][:, 0]
    x = t - t[-1]
    att = _angles(h["q"], display)
    out: dict[str, tuple[np.ndarray, ...]] = {"attitude": (x, att[:, 0], att[:, 1], att[:, 2])}
    gyr = display.vector_in_frame(h["gyr"])
    if display.units != "rad":
        gyr = np.rad2deg(gyr)
    out["gyro"] = (x, gyr[:, 0], gyr[:, 1], gyr[:, 2])
    for name in ("acc", "mag"):
        v = display.vector_in_frame(h[name])
        out["accel" if name == "acc" else "mag"] = (x, v[:, 0], v[:, 1], v[:, 2], np.linalg.norm(v, axis=1))
    ref = h["ref_q"]
    if np.any(np.all(np.isfinite(ref), axis=1)):
        err = metrics.error_angles(h["q"], ref)
        ys = [np.rad2deg(err["total"]), np.rad2deg(err["heading"]), np.rad2deg(err["inclination"])]
        for i, _ in enumerate(compare_names):
            qc = h["cmp_q"][:, 4 * i : 4 * i + 4]
            ys.append(np.rad2deg(metrics.error_angles(qc, ref)["total"]))
        dev = h["device_q"]
        if np.any(np.all(np.isfinite(dev), axis=1)):
            ys.append(np.rad2deg(metrics.error_angles(dev, ref)["total"]))
        out["error"] = (x, *ys)
    return {k: v for k, v in ((k, _finite_rows(c)) for k, c in out.items()) if v is not None}


def error_series_labels(filter_name: str, compare_names, has_device: bool) -> list[tuple[str, str]]:
    """(label, colour) of the error chart's series after x, matching :func:`plot_data`."""
    out = [
        (f"{filter_name} total", MAIN),
        (f"{filter_name} heading", "#c0392b"),
        (f"{filter_name} inclination", "#2471a3"),
    ]
    out += [(f"{n} total", hex_color(ghost_color(n, compare_names))) for n in compare_names]
    if has_device:
        out.append(("device total", hex_color(DEVICE)))
    return out


def y_range(chart: str, display: Display) -> tuple[float, float] | None:
    """A fixed y range for the attitude chart (the angles' whole range), else None (auto)."""
    if chart != "attitude":
        return None
    return (-math.pi, math.pi) if display.units == "rad" else (-180.0, 180.0)


def axis_labels(display: Display) -> dict[str, list[tuple[str, str]]]:
    """(label, colour) of the series of the fixed charts, in the display's frame and unit."""
    b = ("x fwd", "y left", "z up") if display.frame.upper() == "ENU" else ("x fwd", "y right", "z down")
    deg = display.units != "rad"
    ang = "°" if deg else "rad"
    return {
        "attitude": [(f"roll ({ang})", XYZ[0]), (f"pitch ({ang})", XYZ[1]), (f"yaw ({ang})", XYZ[2])],
        "gyro": [(f"{b[i]} ({'°/s' if deg else 'rad/s'})", XYZ[i]) for i in range(3)],
        "accel": [(f"{b[i]} (m/s²)", XYZ[i]) for i in range(3)] + [("|a|", NORM)],
        "mag": [(f"{b[i]} (µT)", XYZ[i]) for i in range(3)] + [("|m|", NORM)],
    }


AXIS_FONT = "14px system-ui, sans-serif"  # a projector's back row


def attitude_ticks(display: Display) -> tuple[float, ...]:
    """The attitude chart's y ticks: every quarter turn, in the display's unit (exact zero, no "−0")."""
    q = math.pi / 2 if display.units == "rad" else 90.0
    return (-2 * q, -q, 0.0, q, 2 * q)


def uplot_axes(y_range, display: Display):
    """uPlot axes: projector-sized values; a fixed range gets its quarter-turn ticks and room for
    their minus signs."""
    import viser.uplot as up

    x = up.Axis(font=AXIS_FONT, size=40)
    if y_range is None:
        return (x, up.Axis(font=AXIS_FONT, size=62))
    return (x, up.Axis(font=AXIS_FONT, size=62, splits=attitude_ticks(display)))
