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
METRIC_KEYS = ("total_rmse_deg", "heading_rmse_deg", "inclination_rmse_deg", "samples", "filter_samples_per_s",
               "filter_startup_s")
WARM_SAMPLES = 200  # the first samples, run once before the timed run: the kernel loaded outside the timing


def run_filter(name: str, data: ImuData, params=None) -> tuple[np.ndarray, float]:
    """Estimates (N, 4) of filter ``name`` over ``data``, and the seconds spent inside the filter.

    Samples without raw sensors take the device's own attitude (:mod:`ahrs_viz.estimator`), as live.
    A forward speed in the data (``data.speed``: a CSV's ``speed_mps``, the simulator's GPS) reaches
    the filters that use one (the centripetal correction of dcm and decoupled).
    """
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


def evaluate(data: ImuData, name: str, params=None) -> dict:
    """BROAD's metrics of filter ``name`` over ``data``, its throughput inside the filter, warm (the
    kernel loaded before the timing), and beside it that one-time cost (:func:`warm_up`)."""
    if not has_reference(data):
        raise UserError(f"{data.meta.get('path', 'input')}: has no reference orientation to evaluate against "
                        "(plain CSV: columns qw,qx,qy,qz; BROAD: opt_quat)")
    startup = warm_up(name, data, params)
    q, seconds = run_filter(name, data, params)
    m = metrics.rmse_deg(q, data.ref_q, data.movement)
    m["filter_samples_per_s"] = float(len(q) / seconds) if seconds > 0 else float("inf")
    m["filter_startup_s"] = startup
    return m


def warm_up(name: str, data: ImuData, params=None) -> float:
    """Seconds of filter ``name`` over the first :data:`WARM_SAMPLES` of ``data``: its one-time
    cost (numba's import, the compiled kernel loaded from its cache, or compiled the first time
    after an install), paid once per process; milliseconds when it is loaded already."""
    t0 = time.perf_counter()
    run_filter(name, data.slice(0, min(len(data), WARM_SAMPLES)), params)
    return time.perf_counter() - t0
