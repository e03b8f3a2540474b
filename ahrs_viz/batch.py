"""Offline work over whole files: run a filter in batch, write estimates, evaluate accuracy."""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from . import fusion, metrics
from . import rotation as rot
from .errors import UserError
from .estimator import Estimator
from .formats.plain_csv import write_rows
from .samples import ImuData

ESTIMATES_HEADER = "t,qw,qx,qy,qz,roll_deg,pitch_deg,yaw_deg"
METRIC_KEYS = (
    "total_rmse_deg",
    "heading_rmse_deg",
    "inclination_rmse_deg",
    "samples",
    "filter_samples_per_s",
    "filter_startup_s",
)
WARM_SAMPLES = 200  # the first samples, run once before the timed run: the kernel loaded outside the timing


def run_filter(name: str, data: ImuData, params=None, offline: bool = False) -> tuple[np.ndarray, float]:
    """Estimates (N, 4) of filter ``name`` over ``data``, and the seconds spent inside the filter.

    Samples without raw sensors take the device's own attitude (:mod:`ahrs_viz.estimator`), as live.
    A forward speed in the data (``data.speed``: a CSV's ``speed_mps``, the simulator's GPS) reaches
    the filters that use one (the centripetal correction of dcm and decoupled). ``offline``: the
    forward-backward estimate of :mod:`ahrs_viz.offline` instead (raw sensors only). Where the
    data names its device's gyro range (``meta["gyro_range_dps"]``: a recording's or ``--config``'s
    profile), a filter that takes one gets it (the default filter's clipping detection).
    """
    params = fusion.with_gyro_range(name, params, data.meta.get("gyro_range_dps"))
    if offline:
        from . import offline as smoother

        t0 = time.perf_counter()
        q = smoother.smooth(name, data.t, data.gyr, data.acc, data.mag, params, speed=data.speed)
        return q, time.perf_counter() - t0
    est = Estimator(fusion.create(name, params))
    t0 = time.perf_counter()
    q, _ = run_estimator(est, data)
    return q, time.perf_counter() - t0


def run_estimator(est: Estimator, data: ImuData, speed=None) -> tuple[np.ndarray, np.ndarray]:
    """:func:`run_filter`'s work with an estimator that keeps its state between calls (a replay runs
    a file in chunks and keeps the state between them): estimates (N, 4) and, per sample, whether
    it is the device's own attitude. ``speed`` (N,) overrides ``data.speed``."""
    if speed is not None:
        data = dataclasses.replace(data, speed=speed)
    return est.run(data)


def gps_positions(gps, origin=None):
    """A decoded GPS file's fixes as times (s, its clock), positions (N, 3: north, east, down, m) in
    the local plane at ``origin`` (default its first fix; GGA's altitude, NaN down where a sentence
    has none), the receiver's velocity (N, 3: RMC's speed and course as north and east, NaN where
    it gave none) and the origin (lat, lon, alt)."""
    from .earth import local_ned

    ok = np.isfinite(gps.lat_deg) & np.isfinite(gps.lon_deg) & np.isfinite(gps.t)
    pos, origin = local_ned(gps.lat_deg[ok], gps.lon_deg[ok], gps.alt_m[ok], origin)
    c = np.radians(gps.course_deg[ok])
    s = gps.speed_mps[ok]
    vel = np.column_stack([s * np.cos(c), s * np.sin(c), np.full(len(s), np.nan)])
    return gps.t[ok], pos, vel, origin


def gps_track(data: ImuData, gps, offset_s: float | None = None, model=None, *, smoothed: bool = False):
    """The position Kalman filter's track (:mod:`ahrs_viz.fusion.track`) of GPS file ``gps`` (a
    :class:`~ahrs_viz.sensors.gps.GpsTrack`) at ``data``'s samples, aligned as ``--gps`` aligns it,
    and the filter's run at the fixes (for the dashboard's and the report's figures)."""
    from .fusion import track as trk
    from .sensors.gps import track_times

    times, _ = track_times(data, gps, offset_s)
    t_fix, pos, vel, _ = gps_positions(gps)
    run = trk.run_filter(t_fix, pos, model, vel)
    return trk.track(t_fix, pos, times, smoothed=smoothed, run=run), run


def attach_gps(data: ImuData, gps, offset_s: float | None = None, model=None) -> ImuData:
    """``data`` with GPS file ``gps``'s speed: the receiver's own ground speed (``attach_track``), or
    where the file has positions (two fixes or more) the position filter's causal speed along the
    path and its along-track acceleration ``speed_dot``, which the filters taking a speed subtract
    from the accelerometer's x (:func:`ahrs_viz.estimator.without_speed_dot`). Causal: each sample
    sees only the fixes up to it, as live. ``meta["gps"]["speed_from"]`` says which."""
    from .sensors.gps import attach_track

    out = attach_track(data, gps, offset_s)
    t_fix = gps_positions(gps)[0]
    if len(np.unique(t_fix)) < 2:
        out.meta["gps"]["speed_from"] = "receiver"
        return out
    from .fusion.track import smooth
    from .sensors.gps import track_times

    tr, run = gps_track(data, gps, offset_s, model)
    times, _ = track_times(data, gps, offset_s)
    meta = dict(out.meta)
    meta["gps"] = dict(
        meta["gps"], speed_from="track", receiver_speed=out.speed, with_speed=int(np.isfinite(tr.speed).sum())
    )
    # for the dashboard's track panel: the fixes on the file's clock, the filter's run, the smoothed states
    order = np.argsort(times, kind="stable")
    meta["gps_track"] = {"t": np.interp(run.t, times[order], data.t[order]), "run": run, "smoothed": smooth(run)[0]}
    return dataclasses.replace(out, speed=tr.speed, speed_dot=tr.speed_dot, meta=meta)


def write_estimates(path: str | Path, t, q) -> None:
    """``t,qw,qx,qy,qz,roll_deg,pitch_deg,yaw_deg``: q body -> NED, ZYX Euler angles in degrees;
    as CSV, or Parquet (float64 columns of those names) where ``path`` ends in ``.parquet``."""
    euler = np.rad2deg(rot.quat_to_euler(q))
    if str(path).lower().endswith(".parquet"):
        from .formats.parquet import write_table

        write_table(path, ESTIMATES_HEADER.split(","), [t, *np.asarray(q).T, *euler.T])
        return
    table = np.column_stack([t, q, euler])
    with open(path, "w", newline="\n") as f:
        f.write(ESTIMATES_HEADER + "\n")
        write_rows(f, table, ["%.6f"] + ["%.9f"] * 4 + ["%.4f"] * 3)


def has_reference(data: ImuData) -> bool:
    return data.ref_q is not None and bool(np.any(np.all(np.isfinite(data.ref_q), axis=1)))


def evaluate(data: ImuData, name: str, params=None, offline: bool = False) -> dict:
    """BROAD's metrics of filter ``name`` over ``data`` (``offline``: of its forward-backward
    estimate), its throughput inside the filter, warm (the kernel loaded before the timing), and
    beside it that one-time cost (:func:`warm_up`)."""
    ref = data.ref_q
    if ref is None or not has_reference(data):
        raise UserError(
            f"{data.meta.get('path', 'input')}: has no reference orientation to evaluate against "
            "(plain CSV: columns qw,qx,qy,qz; BROAD: opt_quat)"
        )
    startup = warm_up(name, data, params, offline)
    q, seconds = run_filter(name, data, params, offline)
    m = metrics.rmse_deg(q, ref, data.movement)
    m["filter_samples_per_s"] = float(len(q) / seconds) if seconds > 0 else float("inf")
    m["filter_startup_s"] = startup
    return m


def warm_up(name: str, data: ImuData, params=None, offline: bool = False) -> float:
    """Seconds of filter ``name`` over the first :data:`WARM_SAMPLES` of ``data``: its one-time
    cost (numba's import, the compiled kernel loaded from its cache, or compiled the first time
    after an install), paid once per process; milliseconds when it is loaded already."""
    t0 = time.perf_counter()
    run_filter(name, data.slice(0, min(len(data), WARM_SAMPLES)), params, offline)
    return time.perf_counter() - t0
