"""What the timeline marks: rest periods, magnetic disturbances, gaps and bad lines.

All are found from the data in one vectorised pass each, so the markers are the same whoever's
filter is shown, and cost milliseconds on an hour of samples:

- **rest**: :func:`ahrs_viz.rest.detect_rest` (gyro and accelerometer still over a window, at least a
  second, turning slower than a gyro's bias can be), the same test the gyro calibration uses (steady straight flight at
  constant speed passes it too: the sensors cannot tell it from rest);
- **magnetic disturbance**: the field's norm and dip angle (with the reference's inclination where
  there is one, else the estimate's) against
  their medians over the file, with the default filter's thresholds (10 % of the norm, 10° of dip;
  Laidig & Seel, VQF, 2023): a median is robust as long as most of the file is undisturbed;
- **gap**: a step between samples longer than three sample periods and 50 ms, or time going back;
- **bad line**: every line or row the reader skipped (``meta["bad_at"]``), grouped within a second.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import rotation as rot
from ..rest import detect_rest, runs

KINDS = ("rest", "mag", "gap", "bad")
LABELS = {"rest": "rest", "mag": "magnetic disturbance", "gap": "gap", "bad": "bad lines"}
REST_MAX_RATE = 0.1  # rad/s (5.7 °/s): above any MEMS gyro's bias, below a deliberate turn
MAG_NORM_TH = 0.1  # share of the reference norm (the decoupled filter's mag_norm_th)
MAG_DIP_TH = math.radians(10.0)  # rad (VQF's mag_dip_th; the default filter rejects from 7°)
MAG_SMOOTH_S = 0.1  # s: the norm and dip are averaged over this (sensor noise is not a disturbance)
MAG_MIN_S = 0.5  # s: shorter disturbances are dropped
MAG_BRIDGE_S = 1.0  # s: shorter calm stretches between two disturbances are bridged
GAP_PERIODS = 3.0  # a step longer than this many sample periods ...
GAP_MIN_S = 0.05  # ... and than this is a gap
GROUP_S = 1.0  # bad lines this close together are one marker
MAX_PER_KIND = 500  # markers listed of each kind (a file of alternating gaps would give one per sample)


@dataclass(frozen=True)
class Marker:
    kind: str  # one of KINDS
    start: float  # s since the file's first sample
    end: float  # s (start == end for an instant: a bad line)
    i0: int  # first sample index
    i1: int  # one past the last sample index
    detail: str

    @property
    def label(self) -> str:
        span = f"{self.start:.1f} s" if self.end - self.start < 0.05 else f"{self.start:.1f}–{self.end:.1f} s"
        return f"{LABELS[self.kind]} {span}: {self.detail}"


def _segments(kind: str, t: np.ndarray, mask: np.ndarray, detail) -> list[Marker]:
    out = []
    for a, b in runs(mask):
        out.append(Marker(kind, float(t[a]), float(t[b - 1]), a, b, detail(a, b)))
    return out


def _moving_mean(x: np.ndarray, w: int) -> np.ndarray:
    """Centred moving mean over ``w`` samples, NaN-aware (a window of NaN stays NaN)."""
    n = len(x)
    ok = np.isfinite(x)
    c = np.concatenate([[0.0], np.cumsum(np.where(ok, x, 0.0))])
    k = np.concatenate([[0], np.cumsum(ok)])
    lo = np.clip(np.arange(n) - w // 2, 0, n)
    hi = np.clip(lo + w, 0, n)
    with np.errstate(invalid="ignore", divide="ignore"):
        return (c[hi] - c[lo]) / (k[hi] - k[lo])


def _close_gaps(mask: np.ndarray, t: np.ndarray, min_s: float, bridge_s: float) -> np.ndarray:
    """Bridge calm stretches shorter than ``bridge_s`` between two runs, then drop runs shorter than
    ``min_s``."""
    mask = mask.copy()
    found = runs(mask)
    for (_, b0), (a1, _) in zip(found, found[1:], strict=False):  # each run with the next
        if t[a1] - t[b0 - 1] < bridge_s:
            mask[b0:a1] = True
    for a, b in runs(mask):
        if t[b - 1] - t[a] < min_s:
            mask[a:b] = False
    return mask


def rest_mask(t: np.ndarray, gyr: np.ndarray, acc: np.ndarray) -> np.ndarray:
    """Still gyro and accelerometer (:func:`detect_rest`) and turning slower than a gyro's bias can
    be (a steady turn is steady, not at rest)."""
    return detect_rest(t, gyr, acc, max_rate=REST_MAX_RATE)


def field_norm_dip(q: np.ndarray, mag: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The field's norm (its unit) and dip (rad, positive down) with the attitude ``q`` (body -> NED)."""
    m_e = rot.quat_rotate(q, mag)
    norm = np.linalg.norm(mag, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        dip = np.arctan2(m_e[:, 2], np.hypot(m_e[:, 0], m_e[:, 1]))
    return norm, dip


def mag_mask(t: np.ndarray, q: np.ndarray, mag: np.ndarray | None, rate: float) -> tuple[np.ndarray, dict]:
    """Samples whose field is off the file's median norm or dip; and the numbers behind it."""
    n = len(t)
    if mag is None or n == 0:
        return np.zeros(n, dtype=bool), {}
    norm, dip = field_norm_dip(q, mag)
    norm[~(norm > 0)] = np.nan
    w = max(1, int(round(MAG_SMOOTH_S * rate))) if rate > 0 else 1
    norm_s, dip_s = _moving_mean(norm, w), _moving_mean(dip, w)
    ok = np.isfinite(norm_s) & np.isfinite(dip_s)
    if not np.any(ok):
        return np.zeros(n, dtype=bool), {}
    ref_norm, ref_dip = float(np.median(norm_s[ok])), float(np.median(dip_s[ok]))
    with np.errstate(invalid="ignore"):
        norm_dev = np.abs(norm_s / ref_norm - 1.0)
        dip_dev = np.abs(dip_s - ref_dip)
        mask = ok & ((norm_dev > MAG_NORM_TH) | (dip_dev > MAG_DIP_TH))
    return _close_gaps(mask, t, MAG_MIN_S, MAG_BRIDGE_S), {
        "ref_norm": ref_norm,
        "ref_dip": ref_dip,
        "norm_dev": norm_dev,
        "dip_dev": dip_dev,
    }


def gap_mask(t: np.ndarray) -> tuple[np.ndarray, float]:
    """Samples that follow a gap (or a step back in time); and the threshold in seconds."""
    n = len(t)
    mask = np.zeros(n, dtype=bool)
    if n < 2:
        return mask, math.inf
    dt = np.diff(t)
    pos = dt[np.isfinite(dt) & (dt > 0)]
    period = float(np.median(pos)) if len(pos) else 0.0
    th = max(GAP_PERIODS * period, GAP_MIN_S)
    mask[1:] = ~(dt <= th) | (dt < 0)
    return mask, th


def find_markers(t: np.ndarray, data, q: np.ndarray, rate: float) -> tuple[list[Marker], dict[str, np.ndarray]]:
    """Every marker of a file (sorted by start) and the per-sample masks behind them.

    ``t``: seconds since the first sample (the file's own times, which may go back); ``q``: an
    estimate of the attitude (the dip needs the inclination).
    """
    markers: list[Marker] = []
    rest = _close_gaps(rest_mask(data.t, data.gyr, data.acc), t, 1.0, 0.0)
    markers += _segments("rest", t, rest, lambda a, b: f"gyro and accelerometer steady for {t[b - 1] - t[a]:.1f} s")
    mag, why = mag_mask(t, q, data.mag, rate)
    if why:
        unit = "µT"

        def mag_detail(a, b):
            nd = float(np.nanmax(why["norm_dev"][a:b]))
            dd = math.degrees(float(np.nanmax(why["dip_dev"][a:b])))
            return (
                f"field off by up to {nd:.0%} of {why['ref_norm']:.1f} {unit}, dip by up to {dd:.0f}° "
                f"(file median {math.degrees(why['ref_dip']):+.0f}°)"
            )

        markers += _segments("mag", t, mag, mag_detail)
    gap, th = gap_mask(data.t)
    raw_dt = np.diff(data.t, prepend=data.t[0]) if len(data.t) else np.zeros(0)
    for i in np.flatnonzero(gap):
        dt = float(raw_dt[i])
        detail = f"time goes back by {-dt:.3g} s" if dt < 0 else f"no samples for {dt:.3g} s"
        markers.append(Marker("gap", float(t[i - 1]), float(t[i]), int(i - 1), int(i + 1), detail))
    markers += _bad_line_markers(t, data.meta.get("bad_at") or [])
    markers = bounded(markers)
    markers.sort(key=lambda m: (m.start, KINDS.index(m.kind)))
    return markers, {"rest": rest, "mag": mag, "gap": gap}


def bounded(markers: list[Marker]) -> list[Marker]:
    """At most MAX_PER_KIND of each kind, the first ones; the last kept says how many more there are."""
    import dataclasses

    out = []
    for kind in KINDS:
        ms = sorted((m for m in markers if m.kind == kind), key=lambda m: m.start)
        if len(ms) > MAX_PER_KIND:
            last = ms[MAX_PER_KIND - 1]
            ms = ms[: MAX_PER_KIND - 1] + [
                dataclasses.replace(
                    last, detail=f"{last.detail} (and {len(ms) - MAX_PER_KIND} more {LABELS[kind]} markers, not listed)"
                )
            ]
        out += ms
    return out


def _bad_line_markers(t: np.ndarray, bad_at) -> list[Marker]:
    n = len(t)
    if n == 0 or not bad_at:
        return []
    out: list[Marker] = []
    group: list[tuple[int, str]] = []

    def flush():
        i0 = min(group[0][0], n - 1)
        i1 = min(group[-1][0], n - 1)
        why = group[-1][1]
        detail = why if len(group) == 1 else f"{len(group)} lines (last: {why})"
        out.append(Marker("bad", float(t[i0]), float(t[i1]), i0, i1 + 1, detail))

    for i, why in bad_at:
        i = int(i)
        if group and t[min(i, n - 1)] - t[min(group[0][0], n - 1)] > GROUP_S:
            flush()
            group = []
        group.append((i, str(why)))
    flush()
    return out
