"""A file made ready to scrub: decoded, every selected filter run over it in batch, errors against
the reference computed per sample, markers found, and any instant available as the same
:class:`~ahrs_viz.pipeline.Snapshot` the live dashboard renders.

The filters run in chunks of :data:`CHECKPOINT_EVERY` samples through
:func:`ahrs_viz.batch.run_estimator` (the batch path ``process`` and ``eval`` use), keeping a copy of
each filter's state at every chunk boundary. The estimates are the batch ones; the checkpoints
only let :meth:`ReplaySession.filter_state` give the filter's own state at an instant (the theory
panel's DCM terms, its flags) by re-running at most one chunk per sample.

A session can be made before its filters have run (``session_from_data(..., compute=False)``): each
filter is then a placeholder track (no estimate, ``ready`` false) and :meth:`ReplaySession.complete`
runs them and finds the markers, exactly as the eager path does, when called (the replay command
calls it in the background, so the dashboard serves at once: on a first launch compiling the
filters takes most of a minute).
"""

from __future__ import annotations

import copy
import math
import time
import types
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import fusion, metrics
from .. import rotation as rot
from ..batch import has_reference, run_estimator
from ..errors import UserError
from ..estimator import Estimator
from ..pipeline import HISTORY_WIDTHS, MAX_COMPARE, Snapshot
from ..samples import ImuData
from .markers import Marker, find_markers

CHECKPOINT_EVERY = 128  # samples between saved filter states: a seek re-runs at most this many per sample
TIME_EPS = 1e-6  # s: a time asked for matches a sample this close (19.99 finds the sample at 19.990000000000002)
Progress = Callable[[float, str], None]

# What each stage of open_replay is worth in the progress fraction (the filters take the rest).
_LOAD_SHARE = 0.3
_INDEX_SHARE = 0.1


class Cancelled(Exception):
    """Raised from a progress callback to stop a computation that is no longer wanted."""


def _speed(data: ImuData):
    """The ground or air speed column, where the data has one (m/s, (N,))."""
    v = getattr(data, "speed", None)
    return data.meta.get("speed") if v is None else v


def _clone(est: Estimator) -> Estimator:
    """A copy of an estimator and its filter's state (modules, such as a compiled kernel, shared)."""
    f = est.filter
    memo = {id(v): v for v in vars(f).values() if isinstance(v, types.ModuleType)}
    memo[id(f.params)] = f.params  # frozen
    return copy.deepcopy(est, memo)


@dataclass
class Track:
    """One filter's estimates over the whole file."""

    name: str  # registered filter name
    params: object
    q: np.ndarray  # (N, 4) body -> NED after each sample
    from_device: np.ndarray  # (N,) bool: the device's own attitude (no raw sensors in that sample)
    valid: np.ndarray  # (N,) bool: the filter had an estimate (initialised)
    checkpoints: list  # estimator copies before samples 0, CHECKPOINT_EVERY, 2·CHECKPOINT_EVERY, ...
    seconds: float  # spent inside the filter
    errors: dict | None = None  # total / heading / inclination (N,) rad against the reference
    resets: list = field(default_factory=list)  # samples from which a fresh filter took over
    error_seconds: float = 0.0  # spent computing the errors
    ready: bool = True  # False: a placeholder (no estimate yet) until ReplaySession.complete runs it

    @property
    def samples_per_s(self) -> float:
        return len(self.q) / self.seconds if self.seconds > 0 else math.inf


def run_track(
    name: str,
    data: ImuData,
    params=None,
    progress: Progress | None = None,
    *,
    start: int = 0,
    base: Track | None = None,
) -> Track:
    """Filter ``name`` over ``data`` in chunks, keeping checkpoints (``progress(fraction, what)``).

    With ``base`` and ``start``: ``base``'s estimates up to ``start``, then a fresh filter from
    sample ``start`` on (the dashboard's *reset filter* at an instant of a replay).
    """
    key = fusion.resolve(name)
    est = Estimator(fusion.create(key, fusion.with_gyro_range(key, params, data.meta.get("gyro_range_dps"))))
    n = len(data)
    speed = _speed(data)
    q = np.empty((n, 4))
    dev = np.zeros(n, dtype=bool)
    checkpoints: list = []
    resets: list[int] = []
    if base is not None and start > 0:
        start = min(int(start), n)
        q[:start], dev[:start] = base.q[:start], base.from_device[:start]
        checkpoints = base.checkpoints[: start // CHECKPOINT_EVERY + 1]
        resets = [r for r in base.resets if r < start] + [start]
    else:
        start = 0
    seconds = 0.0
    a = start
    while a < n:
        b = min(n, (a // CHECKPOINT_EVERY + 1) * CHECKPOINT_EVERY)
        if a % CHECKPOINT_EVERY == 0 and len(checkpoints) <= a // CHECKPOINT_EVERY:
            checkpoints.append(_clone(est))
        t0 = time.perf_counter()
        q[a:b], dev[a:b] = run_estimator(est, data.slice(a, b), None if speed is None else np.asarray(speed)[a:b])
        seconds += time.perf_counter() - t0
        if progress is not None and (b == n or (a // CHECKPOINT_EVERY) % 16 == 0):
            progress((b - start) / max(1, n - start), f"running {key}")
        a = b
    valid = ~np.all(q == rot.IDENTITY, axis=1) | dev  # an uninitialised filter gives the exact identity
    return Track(key, est.filter.params, q, dev, valid, checkpoints, seconds, resets=resets)


def pending_track(name: str, n: int, params=None) -> Track:
    """A filter not run yet: no estimate at any sample (``valid`` false, the identity as an
    uninitialised filter gives), no checkpoints."""
    key = fusion.resolve(name)
    if params is None:
        params = fusion.filter_class(key).Params()
    return Track(
        key,
        params,
        np.tile(rot.IDENTITY, (n, 1)),
        np.zeros(n, dtype=bool),
        np.zeros(n, dtype=bool),
        [],
        0.0,
        ready=False,
    )


class _Cursor:
    """A filter stepped sample by sample from a checkpoint: its state at one instant."""

    def __init__(self, track: Track, index: int, est: Estimator) -> None:
        self.track, self.index, self.est = track, index, est


@dataclass
class ReplaySession:
    """A whole file, pre-computed and indexed. Build it with :func:`open_replay`."""

    data: ImuData
    name: str
    tracks: dict[str, Track] = field(default_factory=dict)  # in order: the main filter first
    markers: list[Marker] = field(default_factory=list)
    masks: dict[str, np.ndarray] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)  # seconds per stage of opening
    markers_ready: bool = True  # False until complete() has found the markers (they need the main estimate)
    finish: Callable | None = None  # finish(session), once complete() has run the main filter (--offline)

    def __post_init__(self) -> None:
        d = self.data
        if len(d) == 0:
            raise UserError(f"{self.name}: no samples to replay")
        t = d.t - d.t[0]
        # Seeking needs times that never go back; a file whose clock steps back shows a plateau.
        self.t = np.maximum.accumulate(np.where(np.isfinite(t), t, 0.0))
        self.rate = d.sample_rate
        self.has_reference = has_reference(d)
        self.valid_ref = np.all(np.isfinite(d.ref_q), axis=1) if d.ref_q is not None else np.zeros(len(d), dtype=bool)
        self.counted = self.valid_ref & (d.movement if d.movement is not None else True)
        self._cursor: _Cursor | None = None

    # ------------------------------------------------------------------ the file

    def __len__(self) -> int:
        return len(self.data)

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    @property
    def path(self) -> str:
        return str(self.data.meta.get("path", ""))

    @property
    def format(self) -> str:
        return str(self.data.meta.get("format", ""))

    @property
    def filters(self) -> list[str]:
        return list(self.tracks)

    @property
    def main(self) -> str:
        return next(iter(self.tracks))

    @property
    def bad_lines(self) -> int:
        return int(self.data.meta.get("bad_lines", 0) or 0)

    def index_at(self, t: float) -> int:
        """The sample shown at ``t`` seconds since the first sample: the last one at or before it."""
        i = int(np.searchsorted(self.t, float(t) + TIME_EPS, side="right")) - 1
        return min(max(i, 0), len(self.t) - 1)

    def time_of(self, i: int) -> float:
        return float(self.t[min(max(int(i), 0), len(self.t) - 1)])

    def range_indices(self, t0: float | None = None, t1: float | None = None) -> tuple[int, int]:
        """Indices ``[i0, i1)`` of the samples with ``t0 <= t <= t1`` (seconds since the first)."""
        i0 = 0 if t0 is None else int(np.searchsorted(self.t, float(t0) - TIME_EPS, side="left"))
        i1 = len(self.t) if t1 is None else int(np.searchsorted(self.t, float(t1) + TIME_EPS, side="right"))
        return i0, max(i0, i1)

    @property
    def ready(self) -> bool:
        """Every filter's estimates and the markers computed (else :meth:`complete` still owes them)."""
        return self.markers_ready and all(t.ready for t in self.tracks.values())

    @property
    def computing(self) -> list[str]:
        """The filters whose estimates are not computed yet, the main one first."""
        return [n for n, t in self.tracks.items() if not t.ready]

    # ------------------------------------------------------------------ filters

    def complete(self, progress: Progress | None = None, lo: float = 0.0) -> None:
        """Run the filters not run yet (placeholders) and find the markers: what opening a file eagerly
        does, in the same order. ``progress`` goes from ``lo`` to 1."""
        todo = self.computing
        share = (1.0 - lo - _INDEX_SHARE) / max(1, len(todo))
        for k, n in enumerate(todo):
            t0 = time.perf_counter()
            a = lo + k * share
            track = self.compute(n, self.tracks[n].params, progress=_progress_of(progress, a, a + share))
            # One assignment, the order kept: a view reading the session meanwhile sees the old or the new.
            self.tracks = {k: track if k == n else v for k, v in self.tracks.items()}
            self._cursor = None
            if n == self.main and self.finish is not None:
                self.finish(self)
            self.timings[f"filter {n}"] = time.perf_counter() - t0
        if not self.markers_ready:
            t0 = time.perf_counter()
            if progress is not None:
                progress(1.0 - _INDEX_SHARE, "finding rest, disturbances and gaps")
            # The dip needs the inclination: the reference's where there is one (so an estimate that is off
            # in an aerobatic turn does not pass for a disturbed field), else the main filter's.
            q = self.tracks[self.main].q
            if self.data.ref_q is not None:
                q = np.where(self.valid_ref[:, None], self.data.ref_q, q)
            self.markers, self.masks = find_markers(self.t, self.data, q, self.rate)
            self.markers_ready = True
            self.timings["markers"] = time.perf_counter() - t0
        if progress is not None:
            progress(1.0, "ready")

    def compute(self, name: str, params=None, progress: Progress | None = None) -> Track:
        """Run one filter over the file (not yet added: see :meth:`set_track`)."""
        track = run_track(name, self.data, params, progress)
        self._add_errors(track)
        return track

    def _add_errors(self, track: Track) -> None:
        ref = self.data.ref_q
        if self.has_reference and ref is not None:  # (has_reference: there is one, with finite rows)
            t0 = time.perf_counter()
            with np.errstate(invalid="ignore"):  # NaN where the reference is (occluded markers)
                track.errors = metrics.error_angles(track.q, ref)
            track.error_seconds = time.perf_counter() - t0

    def restart(self, name: str, i: int, progress: Progress | None = None) -> Track:
        """A fresh copy of a filter from sample ``i`` on, its estimates before ``i`` kept."""
        base = self.tracks[name]
        track = run_track(name, self.data, base.params, progress, start=i, base=base)
        self._add_errors(track)
        return track

    def set_track(self, track: Track, main: bool = False) -> None:
        """Add or replace a filter's track; ``main`` puts it first."""
        tracks = {k: v for k, v in self.tracks.items() if k != track.name}
        self.tracks = {track.name: track, **tracks} if main else {**tracks, track.name: track}
        self._cursor = None

    def order(self, names) -> None:
        """Keep only these filters (already computed), in this order: the main one first."""
        self.tracks = {n: self.tracks[n] for n in names}
        self._cursor = None

    # ------------------------------------------------------------------ one instant

    def flags_at(self, i: int) -> dict:
        """The status lamps at sample ``i``: the replay's own detection (what the timeline marks)."""
        d = self.data
        main = self.tracks[self.main]
        acc_ok = bool(np.all(np.isfinite(d.acc[i])) and np.any(d.acc[i] != 0))
        mag_ok = d.mag is not None and bool(np.all(np.isfinite(d.mag[i])) and np.any(d.mag[i] != 0))
        use_mag = bool(getattr(main.params, "use_mag", True))
        f: dict[str, bool | str] = {
            "initialising": not bool(main.valid[i]),
            "accel_ignored": not acc_ok,
            "mag_ignored": not (mag_ok and use_mag),
            "mag_disturbed": bool(self.masks.get("mag", np.zeros(0, bool))[i : i + 1].any()),
            "gap": bool(self.masks.get("gap", np.zeros(0, bool))[i : i + 1].any()),
            "rest": bool(self.masks.get("rest", np.zeros(0, bool))[i : i + 1].any()),
        }
        reasons = {
            "mag_disturbed": "the field's norm or dip is off the file's median (timeline marker)",
            "gap": "a gap in the samples before this one (timeline marker)",
            "rest": "gyro and accelerometer still (timeline marker)",
        }
        f["reason"] = "; ".join(r for k, r in reasons.items() if f[k])
        if not main.ready:
            f["computing"] = True  # (no lamp: the views leave out its error, the status says so)
            f["reason"] = "the filter's estimates are being computed" + (f"; {f['reason']}" if f["reason"] else "")
        if main.from_device[i]:
            f = {"device_attitude": True, "reason": "the device's own attitude (no raw sensors)"}
        return f

    def snapshot(self, i: int, source: dict | None = None) -> Snapshot:
        """What the dashboard shows at sample ``i`` (the same Snapshot a live pipeline publishes)."""
        d = self.data
        i = min(max(int(i), 0), len(d) - 1)
        main = self.tracks[self.main]
        q = main.q[i]

        def row(a):
            return None if a is None else a[i]

        compare = {n: tr.q[i] for n, tr in list(self.tracks.items())[1:] if tr.valid[i]}
        return Snapshot(
            samples=i + 1,
            t=float(d.t[i]),
            q=q.copy(),
            euler=rot.quat_to_euler(q),
            gyr=d.gyr[i],
            acc=d.acc[i],
            mag=row(d.mag),
            ref_q=row(d.ref_q),
            device_q=row(d.device_q),
            flags=self.flags_at(i),
            compare=compare,
            rate_hz=self.rate,
            filter_name=self.main,
            ref_name=d.ref_name or "truth",
            estimate_source="device" if main.from_device[i] else "filter",
            source=dict(source or {}),
            speed=None if d.speed is None or not np.isfinite(d.speed[i]) else float(d.speed[i]),
        )

    def filter_state(self, i: int, name: str | None = None) -> dict:
        """The filter's own :meth:`~ahrs_viz.fusion.base.Filter.state` after sample ``i`` (and its name
        and params), re-run from the nearest checkpoint."""
        track = self.tracks[name or self.main]
        if not track.ready:
            return {"name": track.name, "params": track.params, "computing": True}
        i = min(max(int(i), 0), len(self.data) - 1)
        c = self._cursor
        k = i // CHECKPOINT_EVERY
        if c is None or c.track is not track or not (k * CHECKPOINT_EVERY - 1 <= c.index <= i):
            c = _Cursor(track, k * CHECKPOINT_EVERY - 1, _clone(track.checkpoints[k]))
        d, est = self.data, c.est
        speed = _speed(d)
        setter = getattr(est.filter, "set_speed", None)
        for j in range(c.index + 1, i + 1):
            if j in track.resets:
                est.filter.reset()
                est.last = None
            if speed is not None and setter is not None:
                setter(float(speed[j]))
            est.update(
                d.t[j],
                d.gyr[j],
                d.acc[j],
                None if d.mag is None else d.mag[j],
                None if d.device_q is None else d.device_q[j],
            )
        c.index = i
        self._cursor = c
        return {"name": track.name, "params": track.params, **est.filter.state()}

    def history_rows(self, i: int, last: int | None = None, step: int = 1, columns=None) -> dict[str, np.ndarray]:
        """The rows up to sample ``i`` as the pipeline's history would hold them (its columns)."""
        n = i + 1 if last is None else min(i + 1, int(last))
        idx = np.arange(i - n + 1, i + 1)[::-1][:: max(1, int(step))][::-1]
        d = self.data
        names = HISTORY_WIDTHS if columns is None else columns
        main = self.tracks[self.main]
        out = {}
        for k in names:
            w = HISTORY_WIDTHS[k]
            if k == "t":
                v = d.t[idx, None]
            elif k in ("q", "euler") and not main.ready:
                v = np.full((len(idx), w), np.nan)  # no estimate yet: the plots show the sensors only
            elif k == "q":
                v = main.q[idx]
            elif k == "euler":
                v = rot.quat_to_euler(main.q[idx])
            elif k == "cmp_q":
                v = np.full((len(idx), w), np.nan)
                for s, tr in enumerate(list(self.tracks.values())[1 : MAX_COMPARE + 1]):
                    v[:, 4 * s : 4 * s + 4] = np.where(tr.valid[idx, None], tr.q[idx], np.nan)
            else:
                a = getattr(d, k)
                v = np.full((len(idx), w), np.nan) if a is None else a[idx]
            out[k] = np.array(v, dtype=float)
        return out

    # ------------------------------------------------------------------ metrics

    def metrics(self, name: str | None = None, t0: float | None = None, t1: float | None = None) -> dict:
        """BROAD's metrics (:func:`ahrs_viz.metrics.rmse_deg`) of a filter over the file or the samples
        with ``t0 <= t <= t1`` (seconds since the first sample)."""
        track = self.tracks[name or self.main]
        if track.errors is None:
            raise UserError(f"{self.name}: has no reference orientation to evaluate against")
        i0, i1 = self.range_indices(t0, t1)
        err = {k: v[i0:i1] for k, v in track.errors.items()}
        return metrics.rmse_from_errors(err, self.counted[i0:i1])

    def metrics_table(self, t0: float | None = None, t1: float | None = None) -> list[dict]:
        """One row per filter: its name, the whole file's metrics and those of the range."""
        if not self.has_reference:
            return []
        return [
            {"filter": n, "file": self.metrics(n), "range": self.metrics(n, t0, t1)}
            for n, t in self.tracks.items()
            if t.ready
        ]


def _progress_of(progress: Progress | None, lo: float, hi: float) -> Progress:
    def p(fraction: float, what: str) -> None:
        if progress is not None:
            progress(lo + (hi - lo) * min(max(fraction, 0.0), 1.0), what)

    return p


def session_from_data(
    data: ImuData,
    filters=("default",),
    progress: Progress | None = None,
    name: str | None = None,
    timings: dict | None = None,
    params: dict | None = None,
    *,
    compute: bool = True,
    finish: Callable | None = None,
) -> ReplaySession:
    """A session over data already decoded (by a command with its own reading options, the
    simulator, a test). ``params``: filter name -> Params record, for filters not at their defaults.
    ``compute=False``: the filters are placeholders and the markers not found yet, until
    :meth:`ReplaySession.complete` (the replay command serves first and computes in the background).
    ``finish(session)`` runs once the main filter has (``replay --offline`` smooths its estimates)."""
    names = list(dict.fromkeys(fusion.resolve(f) for f in (filters or ("default",))))
    params = {fusion.resolve(k): v for k, v in (params or {}).items()}
    if len(names) > 1 + MAX_COMPARE:
        raise UserError(f"a replay compares at most {MAX_COMPARE} filters beside the main one")
    session = ReplaySession(
        data,
        name or Path(str(data.meta.get("path", "data"))).name,
        warnings=list(data.meta.get("warnings", [])),
        timings=dict(timings or {}),
    )
    session.tracks = {n: pending_track(n, len(data), params.get(n)) for n in names}
    session.markers_ready = False
    session.finish = finish
    if compute:
        session.complete(progress, lo=_LOAD_SHARE)
    return session


def open_replay(
    path,
    filters=("default",),
    progress: Progress | None = None,
    *,
    config=None,
    params: dict | None = None,
    imu: int | None = None,
) -> ReplaySession:
    """Decode ``path`` (any format of :mod:`ahrs_viz.formats`), run ``filters`` over it in batch (the first
    is the main one, the others are compared) and index it for seeking.

    ``progress(fraction, what)`` is called while it works; ``config`` is a device profile for a
    recording of a raw device. The reader's warnings (damaged lines, a cut-off end) are in
    ``session.warnings``. ``imu``: which IMU of a flight log.
    """
    from .. import formats

    for f in filters or ("default",):
        fusion.resolve(f)  # an unknown name fails before the file is read
    if progress is not None:
        progress(0.0, f"reading {Path(path).name}")
    t0 = time.perf_counter()
    data = formats.load(path, config=config, imu=imu)
    timings = {"read": time.perf_counter() - t0}
    if progress is not None:
        progress(_LOAD_SHARE, f"read {len(data)} samples")
    return session_from_data(data, filters, progress, timings=timings, params=params)
