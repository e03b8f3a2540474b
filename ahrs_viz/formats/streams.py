"""Streams of a flight log, each at its own rate, put onto the IMU's clock.

A flight controller logs its gyro, magnetometer, GPS and attitude estimate as separate streams, each
timestamped by the FC's own clock. The readers (:mod:`.ulog`, :mod:`.dataflash`, :mod:`.rosbag`)
take the IMU's samples as the rows and bring every other stream to those times here:

- sensors (magnetometer, GPS speed) by the last value at or before each row, NaN when it is older
  than ``max_age`` (a sensor that stopped is not held for ever);
- the attitude estimate by interpolation between its two neighbours (normalised linear, sign
  aligned), NaN outside its span and across gaps longer than ``max_gap``;
- headings in the FC's true-north frame turned into the magnetic frame the filters work in.
"""

from __future__ import annotations

import datetime as _dt
import math
import os
from collections.abc import Iterable

import numpy as np
from numpy.typing import ArrayLike

from .. import rotation as rot
from ..errors import FormatError
from ..samples import ImuData

MIN_RATE_HZ = 20.0  # below it the log's IMU cannot follow an attitude: said
MAX_ROWS = 20_000_000  # IMU rows kept from one log (about a day at 250 Hz): bounds memory whatever it declares


def ordered(t: ArrayLike, *arrays: ArrayLike, path: str = "", what: str = "stream") -> tuple:
    """``t`` and ``arrays`` sorted by time (the FC's clock, not the log's row order), non-finite times
    and exact duplicates dropped. Returns (t, arrays..., dropped count)."""
    t = np.asarray(t, dtype=float)
    keep = np.isfinite(t)
    order = np.argsort(np.where(keep, t, np.inf), kind="stable")[: int(keep.sum())]
    ts = t[order]
    dup = np.zeros(len(ts), dtype=bool)
    dup[1:] = np.diff(ts) == 0
    order = order[~dup]
    dropped = len(t) - len(order)
    return (t[order], *[np.asarray(a)[order] for a in arrays], dropped)


def hold(t_src: np.ndarray, values: ArrayLike, t: np.ndarray, max_age: float = 1.0) -> np.ndarray:
    """``values`` (M, k) sampled at ``t_src`` (sorted) as seen at times ``t``: the last one at or
    before each, NaN before the first and where the last is older than ``max_age`` seconds."""
    values = np.asarray(values, dtype=float)
    out = np.full((len(t),) + values.shape[1:], np.nan)
    if len(t_src) == 0:
        return out
    i = np.searchsorted(t_src, t, side="right") - 1
    ok = i >= 0
    ok[ok] &= (t[ok] - t_src[i[ok]]) <= max_age
    out[ok] = values[i[ok]]
    return out


def interpolate_quat(t_src: np.ndarray, q_src: ArrayLike, t: np.ndarray, max_gap: float = 0.5) -> np.ndarray:
    """Attitudes ``q_src`` (M, 4) at ``t_src`` (sorted) interpolated at ``t``: normalised linear
    between the neighbours (the shorter way round), NaN outside [t_src[0], t_src[-1]] and between
    neighbours more than ``max_gap`` seconds apart."""
    q_src = np.asarray(q_src, dtype=float)
    out = np.full((len(t), 4), np.nan)
    if len(t_src) == 0:
        return out
    j = np.searchsorted(t_src, t, side="right")
    exact = (j > 0) & (t == t_src[np.maximum(j - 1, 0)])
    inside = (j > 0) & (j < len(t_src))
    i0, i1 = np.maximum(j - 1, 0)[inside], np.minimum(j, len(t_src) - 1)[inside]
    gap = t_src[i1] - t_src[i0]
    ok = gap <= max_gap
    a, b = q_src[i0], q_src[i1]
    b = np.where(np.sum(a * b, axis=1, keepdims=True) < 0, -b, b)
    with np.errstate(all="ignore"):
        w = ((t[inside] - t_src[i0]) / np.where(gap > 0, gap, 1.0))[:, None]
        q = rot.quat_normalize((1 - w) * a + w * b)
    q[~ok] = np.nan
    out[inside] = q
    out[exact] = q_src[np.maximum(j - 1, 0)[exact]]
    return out


def true_to_magnetic(q: ArrayLike, declination_deg: float) -> np.ndarray:
    """Attitudes in a true-north NED frame re-expressed in the magnetic-north frame (x towards
    magnetic north, ``declination_deg`` east of true north): a turn of −declination about down."""
    half = -math.radians(declination_deg) / 2.0
    return rot.quat_multiply(np.array([math.cos(half), 0.0, 0.0, math.sin(half)]), q)


def wmm_declination(
    lat: Iterable[float], lon: Iterable[float], alt: Iterable[float], when: _dt.date | str | float | None = None
) -> float | None:
    """The World Magnetic Model's declination (degrees east) at the first good fix, or None."""
    from ..earth import EarthFieldError, magnetic_field

    for la, lo, al in zip(lat, lon, alt, strict=True):
        if np.isfinite(la) and np.isfinite(lo) and (la, lo) != (0.0, 0.0):
            try:
                return magnetic_field(la, lo, al if np.isfinite(al) else 0.0, when).declination_deg
            except EarthFieldError:
                return None
    return None


def assemble(
    path: str | os.PathLike,
    kind: str,
    t: np.ndarray,
    gyr: np.ndarray,
    acc: np.ndarray,
    *,
    mag: np.ndarray | None = None,
    ref: np.ndarray | None = None,
    speed: np.ndarray | None = None,
    ref_name: str | None = None,
    warnings: list[str] | None = None,
    meta: dict | None = None,
) -> ImuData:
    """The ImuData of a log whose streams are already on the IMU's rows, with the 6-axis and
    no-reference cases said in a warning (the user should know why there is no heading or error)."""
    warnings = list(warnings or [])
    if len(t) == 0:
        raise FormatError(f"{path}: no IMU samples in the log")
    if mag is None or not np.any(np.all(np.isfinite(mag), axis=1)):
        mag = None
        warnings.append(f"{path}: no magnetometer in the log: the filters run 6-axis (no heading reference)")
    if ref is None or not np.any(np.all(np.isfinite(ref), axis=1)):
        ref, ref_name = None, None
        warnings.append(
            f"{path}: no attitude estimate of the flight controller in the log: no reference to compare with"
        )
    if speed is not None and not np.any(np.isfinite(speed)):
        speed = None
    dt = np.diff(t)
    rate = 1.0 / float(np.median(dt[dt > 0])) if np.any(dt > 0) else 0.0
    if 0 < rate < MIN_RATE_HZ:
        warnings.append(
            f"{path}: the IMU is logged at {rate:.1f} Hz only: too slow to follow an attitude "
            "(a flight controller logs single sensors slowly unless told otherwise)"
        )
    m = {"format": kind, "path": str(path), "warnings": warnings, "bad_lines": 0}
    m.update(meta or {})
    return ImuData(t=t, gyr=gyr, acc=acc, mag=mag, ref_q=ref, speed=speed, ref_name=ref_name, meta=m)


def capped(n: int, path: str | os.PathLike, warnings: list[str]) -> int:
    """Rows kept of ``n`` (at most :data:`MAX_ROWS`), with a warning when some are left out."""
    if n > MAX_ROWS:
        warnings.append(f"{path}: {n} IMU samples; the first {MAX_ROWS} are read")
        return MAX_ROWS
    return n
