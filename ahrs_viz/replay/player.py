"""Playing a :class:`~ahrs_viz.replay.session.ReplaySession`: the timeline's state, and the
dashboard's feed in a replay.

The position is computed from the clock when asked (no thread): while playing it is the position
at the last seek or play plus the time since, times the speed; at the end it wraps (loop on) or
stops. Everything the dashboard reads — :meth:`Player.latest`, :attr:`Player.history`,
:meth:`Player.filter_state` — is the session at the current position, so the 3D view, the
instruments and the plots follow a seek with no rendering path of their own.

The controls the dashboard has for a live pipeline (``set_filter``, ``set_params``,
``set_compare``, ``reset``) recompute the affected filters over the whole file. One computation
runs at a time; a newer request supersedes one still waiting or running (dragging a parameter
slider asks many times), and :attr:`Player.busy` says what is being computed, for the progress bar.
Every computation first completes what the session still owes (a session opened with
``compute=False``: its filters' estimates, its markers), which only a new main filter or file cancels;
:meth:`Player.in_background` runs a request in a thread (the replay command's first estimates and
compared filters, a switch of the main filter: ``set_filter`` returns at once and the old main
filter's estimates stay shown, labelled, until the new ones are in).
"""

from __future__ import annotations

import collections
import dataclasses
import logging
import math
import threading
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any, cast

from .. import fusion
from ..errors import UserError
from ..pipeline import MAX_COMPARE, Snapshot
from .session import Cancelled, ReplaySession, Track, open_replay

log = logging.getLogger(__name__)

SPEED_RANGE = (0.1, 10.0)
SPEEDS = (0.1, 0.25, 0.5, 1.0, 2.0, 5.0, 10.0)  # what the timeline offers
HISTORY_RATE = 300.0  # the dashboard reads a history's reach as capacity / 300 (rows per second)
CACHE_TRACKS = 4  # filter runs kept beyond those shown (switching back is instant; each is ~80 B a sample)


def check_speed(speed: float, what: str = "speed") -> float:
    speed = float(speed)
    lo, hi = SPEED_RANGE
    if not lo <= speed <= hi:
        raise UserError(f"{what} {speed:g}: must be between {lo:g} and {hi:g}")
    return speed


class PlayerHistory:
    """The pipeline history's interface (``len``, ``snapshot``, ``capacity``) over the session, ending
    at the instant shown: the plots' window is the seconds before it."""

    def __init__(self, player: Player) -> None:
        self._player = player

    @property
    def capacity(self) -> int:
        return int(math.ceil(HISTORY_RATE * max(2.0, self._player.session.duration)))

    def __len__(self) -> int:
        return self._player.index() + 1

    @property
    def total(self) -> int:
        return len(self)

    def snapshot(self, last: int | None = None, step: int = 1, columns: Iterable[str] | None = None) -> dict:
        p = self._player
        return p.session.history_rows(p.index(), last, step, columns)

    def clear_column(self, name: str) -> None:
        """Nothing to forget: the compare columns always hold the filters compared now."""


class Player:
    """Play, pause, seek, step and loop through a session; the dashboard's feed."""

    seekable = True  # the dashboard adds the timeline for a feed that says so

    def __init__(
        self,
        session: ReplaySession,
        *,
        speed: float = 1.0,
        loop: bool = True,
        playing: bool = True,
        clock: Callable[[], float] = time.monotonic,
        opener: Callable = open_replay,
    ) -> None:
        """``opener(path, filters, progress) -> ReplaySession`` opens the files the browser picks
        (a command passes one with its reading options)."""
        self._lock = threading.RLock()
        self.clock = clock
        self.opener = opener
        self.session = session
        self.speed = check_speed(speed)
        self.loop = bool(loop)
        self.playing = bool(playing)
        self.loops = 0
        self._pos = 0.0  # s since the first sample, at the moment _wall
        self._wall = clock()
        self._shown: int | None = None  # the sample a step landed on (several may share a time)
        self.history = PlayerHistory(self)
        self.busy: tuple[float, str] | None = None  # (fraction, what) while computing
        self.version = 0  # counts changes of the session or its filters (views rebuild on a change)
        self._gen = 0
        self._latest: dict[str, int] = {}  # kind of request -> the newest one's number
        self._job = threading.Lock()
        self.switching: str | None = None  # the filter being computed to become the main one
        self.error: str | None = None  # why the last background computation failed
        self._threads: list[threading.Thread] = []
        self._cache: collections.OrderedDict[tuple, Track] = collections.OrderedDict()  # (name, params) -> track

    # ------------------------------------------------------------------ position

    def position(self) -> float:
        """Seconds since the first sample, at the instant shown now."""
        with self._lock:
            if not self.playing:
                return self._pos
            now = self.clock()
            pos = self._pos + (now - self._wall) * self.speed
            s = self.session
            end = s.duration
            if pos > end:
                # One sample period past the end before wrapping: the last sample shows as long as any.
                period = end + (1.0 / s.rate if s.rate > 0 else 0.0)
                if self.loop and period > 0:
                    k = int(pos // period)
                    self.loops += k
                    pos -= k * period
                else:
                    pos = end
                    self.playing = False
                self._pos, self._wall = pos, now
            return min(pos, end)

    def index(self) -> int:
        with self._lock:
            pos = self.position()
            if self._shown is not None and not self.playing:
                return self._shown
            return self.session.index_at(pos)

    def _rebase(self, pos: float) -> None:
        self._pos = min(max(float(pos), 0.0), self.session.duration)
        self._wall = self.clock()
        self._shown = None

    def seek(self, t: float) -> None:
        """Show the instant ``t`` (s since the first sample); playing goes on from there."""
        with self._lock:
            self._rebase(t)

    def seek_index(self, i: int) -> None:
        with self._lock:
            i = min(max(int(i), 0), len(self.session) - 1)
            self._rebase(self.session.time_of(i))
            self._shown = None if self.playing else i

    def play(self) -> None:
        with self._lock:
            pos = self.position()
            if not self.loop and pos >= self.session.duration:
                pos = 0.0  # at the end: play again from the start
            self._rebase(pos)
            self.playing = True

    def pause(self) -> None:
        with self._lock:
            i = self.index()
            self._rebase(self.position())
            self.playing = False
            self._shown = i

    def toggle(self) -> None:
        with self._lock:
            self.pause() if self.playing else self.play()

    def step(self, samples: int) -> int:
        """Pause and move by a number of samples; returns the index shown."""
        with self._lock:
            i = self.index() + int(samples)
            self.playing = False
            self.seek_index(i)
            return self.index()

    def step_seconds(self, seconds: float) -> int:
        """Pause and move by some seconds; returns the index shown."""
        with self._lock:
            pos = self.position() + float(seconds)
            self.playing = False
            self._rebase(pos)
            return self.index()

    def set_speed(self, speed: float) -> None:
        with self._lock:
            pos = self.position()
            self.speed = check_speed(speed)
            if self.playing:
                self._rebase(pos)

    def set_loop(self, loop: bool) -> None:
        with self._lock:
            self.position()
            self.loop = bool(loop)

    # ------------------------------------------------------------------ the dashboard's feed

    @property
    def filter_name(self) -> str:
        return self.session.main

    @property
    def compare_names(self) -> list[str]:
        return self.session.filters[1:]

    def status(self, i: int | None = None) -> dict:
        s = self.session
        i = self.index() if i is None else i
        busy = self.busy
        done = "" if busy is None else f" {busy[0]:.0%}"
        if s.computing and s.main in s.computing:
            state = f"computing {s.main}'s estimates{done}; meanwhile the truth and the sensors show"
        elif self.switching is not None and self.switching != s.main:
            state = f"computing {self.switching}'s estimates{done}; {s.main}'s shown until then"
        elif busy is not None:
            state = f"{busy[1]}{done}"
        elif self.error is not None:
            state = self.error
        elif self.playing:
            state = f"playing {self.speed:g}×" + (" (loop)" if self.loop else "")
        else:
            state = "paused"
        out = {
            "kind": "replay",
            "name": s.name,
            "format": s.format,
            "state": state,
            "file_rate_hz": round(s.rate, 1),
            "position_s": round(s.time_of(i), 2),
            "duration_s": round(s.duration, 1),
            "loops": self.loops,
            "samples": f"{i + 1} / {len(s)}",
            "bad_lines": s.bad_lines,
        }
        meta = s.data.meta
        if "calibration" in meta:  # (calwire) the calibrations the file was read with, a GPS beside it
            out["calibration"] = ", ".join(meta["calibration"]) or "none"
        course = meta.get("gps_course_deg")
        if course is not None and 0 <= i < len(course) and math.isfinite(course[i]):
            out["course_deg"] = float(course[i])
        if meta.get("gps"):
            out["gps_state"] = f"{Path(meta['gps']['path']).name} ({meta['gps']['aligned']})"
        if s.data.ref_name and s.has_reference:  # a flight log's: the FC's estimate (and the declination it took)
            ref = s.data.ref_name
            if meta.get("reference_declination_deg") is not None:
                ref += (
                    f", turned by its declination {meta['reference_declination_deg']:+.2f}° "
                    f"({meta.get('reference_declination_from', '')})"
                )
            out["reference"] = ref
        return out

    def latest(self) -> Snapshot:
        with self._lock:
            i = self.index()
            return self.session.snapshot(i, self.status(i))

    def filter_state(self) -> dict:
        return self.session.filter_state(self.index())

    # ------------------------------------------------------------------ recomputing

    def _exclusive(self, work: Callable, what: str, extra: Callable | None = None, *, kind: str):
        """Run ``work(progress)`` alone, after completing what the session still owes; None if a newer
        request superseded it. ``extra`` also receives the progress (a terminal bar). A newer request
        of the same ``kind`` (a slider dragged: many ``filter`` requests) or a newer file cancels
        ``work``; what the session owes is cancelled only by a new main filter or file."""
        with self._lock:
            self._gen += 1
            gen = self._gen
            self._latest[kind] = gen
        latest = self._latest

        def report(fraction: float, doing: str) -> None:
            self.busy = (fraction, doing)
            if extra is not None:
                extra(fraction, doing)

        def progress(fraction: float, doing: str) -> None:
            if max(latest.get(kind, 0), latest.get("open", 0)) > gen:
                raise Cancelled
            report(fraction, doing)

        def owed(fraction: float, doing: str) -> None:
            if max(latest.get("filter", 0), latest.get("open", 0)) > gen:
                raise Cancelled
            report(fraction, doing)

        with self._job:
            if max(latest.get(kind, 0), latest.get("open", 0)) > gen:
                return None
            self.busy = (0.0, what)
            self.error = None
            try:
                if kind not in ("filter", "open"):  # (a new main filter need not wait for the old one's)
                    self._settle(owed)
                out = work(progress)
                self._settle(owed)  # a session's markers wait for its main filter
                return out
            except Cancelled:
                return None
            finally:
                self.busy = None

    def _settle(self, progress: Callable) -> None:
        s = self.session
        if not s.ready:
            s.complete(progress)
            self._changed()

    def _track(self, name: str, params, progress) -> Track:
        s = self.session
        key = fusion.resolve(name)
        if params is None:
            params = fusion.filter_class(key).Params()
        for t in s.tracks.values():
            if t.name == key and t.params == params and not t.resets and t.ready:
                return t
        cached = self._cache.get((key, params))
        if cached is not None:
            self._cache.move_to_end((key, params))
            return cached
        track = s.compute(key, params, progress)
        self._cache[(key, params)] = track
        while len(self._cache) > CACHE_TRACKS:  # dragging a parameter slider must not keep every run
            self._cache.popitem(last=False)
        return track

    def _changed(self) -> None:
        with self._lock:
            self.version += 1

    def set_filter(
        self, name: str, params: object = None, progress: Callable | None = None, *, wait: bool = False
    ) -> None:
        """Make ``name`` (with ``params``) the main filter, computed over the whole file: in the
        background (the dashboard's switch returns at once; the current estimates stay shown until
        the new ones are in), or before returning with ``wait``."""
        key = fusion.resolve(name)
        self.switching = key

        def work(progress):
            track = self._track(key, params, progress)
            s = self.session
            others = [n for n in s.filters[1:] if n != key]  # the old main filter is dropped, as live
            s.set_track(track, main=True)
            s.order([key] + others)
            self._changed()

        def job():
            try:
                self._exclusive(work, f"running {key}", progress, kind="filter")
            finally:
                if self.switching == key:
                    self.switching = None

        if wait:
            job()
        else:
            self.in_background(job)

    def set_params(self, *, wait: bool = False, **changes: object) -> None:
        main = self.session.tracks[self.session.main]
        # a filter's params are a frozen dataclass (Track.params is typed object)
        self.set_filter(main.name, dataclasses.replace(cast(Any, main.params), **changes), wait=wait)

    def compute_estimates(self, progress: Callable | None = None) -> None:
        """Compute what the session still owes (a session made with ``compute=False``)."""
        s = self.session
        self._exclusive(lambda p: None, f"computing {s.main}'s estimates", progress, kind="owed")

    def in_background(self, fn: Callable, *args: Any) -> threading.Thread:
        """Run a request (``fn(*args)``: a method of this player) in a thread. Its failure is one line
        in the status and the log, never a traceback on the terminal."""

        def run() -> None:
            try:
                fn(*args)
            except UserError as e:
                self.error = str(e)
                log.warning("replay: %s", e)
            except Exception as e:  # a bug: logged with its traceback, the dashboard goes on
                self.error = f"the computation failed: {type(e).__name__}: {e}"
                log.exception("replay: a background computation failed")

        t = threading.Thread(target=run, name="ahrs-viz-replay-job", daemon=True)
        with self._lock:
            self._threads = [x for x in self._threads if x.is_alive()] + [t]
        t.start()
        return t

    def wait(self, timeout: float | None = None) -> bool:
        """Wait for the background requests started so far; False if one is still running."""
        end = None if timeout is None else time.monotonic() + timeout
        with self._lock:
            threads = list(self._threads)
        for t in threads:
            t.join(None if end is None else max(0.0, end - time.monotonic()))
        return not any(t.is_alive() for t in threads)

    def set_compare(self, names: Iterable[str], progress: Callable | None = None) -> list[str]:
        """Compare these filters with the main one (each computed over the whole file once)."""
        keys = [k for k in dict.fromkeys(fusion.resolve(n) for n in names) if k != self.session.main]
        if len(keys) > MAX_COMPARE:
            raise UserError(f"compare mode runs at most {MAX_COMPARE} filters beside the main one")

        def work(progress):
            s = self.session
            tracks = {}
            for k in keys:
                tracks[k] = s.tracks[k] if k in s.tracks else self._track(k, None, progress)
            for t in tracks.values():
                s.set_track(t)
            s.order([s.main] + keys)
            self._changed()

        self._exclusive(work, "running " + ", ".join(keys) if keys else "compare", progress, kind="compare")
        return keys

    def reset(self) -> None:
        """A fresh copy of every filter from the instant shown on (as *reset filter* does live)."""
        i = self.index()

        def work(progress):
            s = self.session
            names = s.filters
            for n in names:
                s.set_track(s.restart(n, i, progress))
            s.order(names)
            self._changed()

        self._exclusive(work, "restarting the filters", kind="reset")

    # ------------------------------------------------------------------ files

    def load(self, session: ReplaySession) -> None:
        """Show another session from its start."""
        with self._lock:
            self.session = session
            self._cache.clear()
            self.loops = 0
            self._rebase(0.0)
        self._changed()

    def open(self, path: str | Path, progress: Callable | None = None) -> ReplaySession | None:
        """Open another file with the filters shown now; None if a newer request superseded it."""
        filters = self.session.filters

        def work(p):
            session = self.opener(path, filters, p)
            self.load(session)
            return session

        return self._exclusive(work, "opening", progress, kind="open")
