"""The backend thread: one source through the fusion core into the history.

Views never touch the source: they read :meth:`Pipeline.latest` (a consistent snapshot) and the
history at their own rate. What must follow each sample at once (the dashboard's 3D pose) registers
with :meth:`Pipeline.add_listener` and is called in the pipeline's thread.

The per-sample path does only what each sample needs: fuse, keep the estimate, append to the ring
buffer, call the listeners. Euler angles for the history come from a scalar function; the flags
dict and everything else a view shows are made in :meth:`Pipeline.latest`, at the view's rate.
"""

from __future__ import annotations

import collections
import dataclasses
import logging
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from . import fusion
from . import rotation as rot
from .errors import UserError
from .estimator import DEVICE, Estimator, takes_speed
from .history import RingBuffer
from .sources import Source

log = logging.getLogger(__name__)

# Compare mode runs up to this many filters beside the main one; their attitudes share one history
# column, four values per slot, in the order of Pipeline.compare_names.
MAX_COMPARE = 4
HISTORY_WIDTHS = {
    "t": 1,
    "q": 4,
    "euler": 3,
    "gyr": 3,
    "acc": 3,
    "mag": 3,
    "ref_q": 4,
    "device_q": 4,
    "cmp_q": 4 * MAX_COMPARE,
}


@dataclass
class Snapshot:
    """The newest estimate and what the views show beside it."""

    samples: int = 0  # samples fused since start
    t: float = float("nan")  # sample time (s)
    q: np.ndarray = field(default_factory=lambda: rot.IDENTITY.copy())  # body -> NED
    euler: np.ndarray | tuple[float, float, float] = field(
        default_factory=lambda: np.zeros(3)
    )  # roll, pitch, yaw (rad)
    gyr: np.ndarray | None = None
    acc: np.ndarray | None = None
    mag: np.ndarray | None = None
    ref_q: np.ndarray | None = None
    ref_name: str = "truth"  # what ref_q is (a flight controller's estimate: "PX4 EKF2"), the ghost's name
    device_q: np.ndarray | None = None
    speed: float | None = None  # m/s along body x the filters were given (None: none)
    flags: dict = field(default_factory=dict)  # (made by latest(): the filter's flags after this sample)
    compare: dict = field(default_factory=dict)  # compare mode: filter name -> attitude (body -> NED)
    arrival: float = float("nan")  # time.monotonic() when the pipeline received the sample
    rate_hz: float = 0.0  # measured arrival rate
    filter_name: str = ""
    estimate_source: str = ""  # "filter", or "device": the device's own attitude (no raw sensors)
    source: dict = field(default_factory=dict)
    error: str = ""  # the last error of the source, if the thread had to stop


class Pipeline:
    """Runs ``source`` through a filter in a daemon thread."""

    def __init__(
        self,
        source: Source,
        filter_name: str = "default",
        params=None,
        history_seconds: float = 60.0,
        history_rate_hz: float = 300.0,
        gyro_range_dps: float | None = None,
    ) -> None:
        self.source = source
        self.filter_name = fusion.resolve(filter_name)
        self.gyro_range_dps = gyro_range_dps  # the device profile's (fusion.with_gyro_range), for every filter made
        self.estimator = Estimator(
            fusion.create(self.filter_name, fusion.with_gyro_range(self.filter_name, params, gyro_range_dps))
        )
        self.compare: dict[str, fusion.Filter] = {}
        self.history = RingBuffer(int(history_seconds * history_rate_hz), HISTORY_WIDTHS)
        self._lock = threading.Lock()
        self._snapshot = Snapshot(filter_name=self.filter_name)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._arrivals: collections.deque[float] = collections.deque(maxlen=512)
        self._listeners: tuple = ()  # replaced, never changed in place: the thread iterates it unlocked
        self._device_estimate = False  # the last estimate was the device's own attitude

    # -- control

    def start(self) -> Pipeline:
        self._thread = threading.Thread(target=self._run, name="ahrs-viz-pipeline", daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout: float = 5.0) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout)
        self.source.close()

    @property
    def filter(self):
        return self.estimator.filter

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def set_filter(self, name: str, params=None) -> None:
        """Switch the filter live; the new one starts from the current attitude."""
        key = fusion.resolve(name)
        new = fusion.create(key, fusion.with_gyro_range(key, params, self.gyro_range_dps))
        with self._lock:
            if self.filter.initialised:
                new.reset(self.filter.quaternion)
            self.estimator.filter = new
            self.filter_name = key

    def set_params(self, **changes) -> None:
        """Change parameters of the running filter (by name, as in ``describe_params``).

        A filter's parameters are a frozen record, so the filter is rebuilt with the new record and
        started from the current attitude; any other state (a bias estimate) starts again.
        """
        with self._lock:
            name = self.filter_name
            params = dataclasses.replace(self.filter.params, **changes)
        self.set_filter(name, params)

    def reset(self) -> None:
        """Forget every filter's state; they start again from the next usable sample."""
        with self._lock:
            self.filter.reset()
            for f in self.compare.values():
                f.reset()

    def set_compare(self, names) -> list[str]:
        """Run these filters beside the main one (compare mode); ``[]`` ends it.

        Filters already running keep their state; new ones start from the main filter's attitude.
        Returns the registered names, in slot order.
        """
        keys = list(dict.fromkeys(fusion.resolve(n) for n in names))
        if len(keys) > MAX_COMPARE:
            raise UserError(f"compare mode runs at most {MAX_COMPARE} filters beside the main one")
        with self._lock:
            old = self.compare
            new = {}
            for k in keys:
                if k in old:
                    new[k] = old[k]
                    continue
                f = fusion.create(k, fusion.with_gyro_range(k, None, self.gyro_range_dps))
                if self.filter.initialised:
                    f.reset(self.filter.quaternion)
                new[k] = f
            changed = list(old) != keys
            self.compare = new
            self._snapshot.compare = {}
        if changed:  # the slots now mean other filters: forget their past
            self.history.clear_column("cmp_q")
        return keys

    @property
    def compare_names(self) -> list[str]:
        return list(self.compare)

    # -- views

    def filter_state(self) -> dict:
        """The main filter's :meth:`~ahrs_viz.fusion.base.Filter.state` (a copy) and its name."""
        with self._lock:
            return {"name": self.filter_name, "params": self.filter.params, **self.filter.state()}

    def latest(self) -> Snapshot:
        status = self.source.status()  # outside the lock: the fusion never waits for a view's status call
        with self._lock:
            s = self._snapshot
            s.source = status
            # A device-only stream never feeds the filter: its flags would say "initialising" forever.
            s.flags = (
                {"device_attitude": True, "reason": "the device's own attitude (no raw sensors)"}
                if self._device_estimate
                else self.filter.flags.as_dict()
            )
            s.rate_hz = self._rate()
            return dataclasses.replace(s, compare=dict(s.compare), euler=np.array(s.euler))

    def add_listener(self, fn) -> None:
        """Call ``fn(snapshot)`` in the pipeline's thread after every sample, with the pipeline's own
        snapshot (q, t, samples and arrival are current; flags and rate_hz are not: use latest()).
        For what must follow each sample at once; it must return quickly and keep nothing of it."""
        self._listeners = self._listeners + (fn,)

    def remove_listener(self, fn) -> None:
        self._listeners = tuple(f for f in self._listeners if f is not fn)

    # -- the thread

    def _run(self) -> None:
        try:
            for sample in self.source.samples(self._stop):
                self.process(sample)
                if self._stop.is_set():
                    break
        except Exception as e:  # keep the views alive and say what happened
            log.exception("source stopped")
            with self._lock:
                self._snapshot.error = f"{type(e).__name__}: {e}"

    def process(self, sample) -> Snapshot:
        """Fuse one sample and publish the result (the thread's body; callable from tests). Returns
        the pipeline's own snapshot: its estimate is this sample's; flags and rate_hz are made by
        :meth:`latest`, which also gives a copy that later samples do not change."""
        now = time.monotonic()
        with self._lock:
            speed = getattr(sample, "speed", None)
            q = self.estimator.update(
                sample.t,
                sample.gyr,
                sample.acc,
                sample.mag,
                sample.device_q,
                speed,
                getattr(sample, "speed_dot", None),
                gap=bool(getattr(sample, "gap", False)),
            )
            euler = rot.q_to_euler(q)
            self._arrivals.append(now)
            s = self._snapshot
            s.samples += 1
            s.t = sample.t
            s.q = q
            s.euler = euler
            s.gyr, s.acc, s.mag = sample.gyr, sample.acc, sample.mag
            s.ref_q, s.device_q = sample.ref_q, sample.device_q
            s.speed = speed
            self._device_estimate = self.estimator.source == DEVICE
            s.filter_name = self.filter_name
            s.estimate_source = self.estimator.source
            s.arrival = now
            cmp_q = None
            if self.compare:
                cmp_q = np.full(4 * MAX_COMPARE, np.nan)
                s.compare = {}
                for i, (k, c) in enumerate(self.compare.items()):
                    if takes_speed(c):
                        c.set_speed(0.0 if speed is None else speed)
                    if getattr(sample, "gap", False):
                        c.reacquire()
                    qc = c.update(sample.t, sample.gyr, sample.acc, sample.mag)
                    if c.initialised:  # an uninitialised filter's identity is no estimate to show
                        s.compare[k] = qc
                        cmp_q[4 * i : 4 * i + 4] = qc
        self.history.append(
            t=sample.t,
            q=q,
            euler=euler,
            gyr=sample.gyr,
            acc=sample.acc,
            mag=sample.mag,
            ref_q=sample.ref_q,
            device_q=sample.device_q,
            cmp_q=cmp_q,
        )
        for fn in self._listeners:
            try:
                fn(s)
            except Exception:  # a view must not stop the fusion: drop the listener, say why once
                log.exception("pipeline listener %r failed; removed", fn)
                self.remove_listener(fn)
        return s

    def _rate(self) -> float:
        a = self._arrivals
        if len(a) < 2 or a[-1] <= a[0]:
            return 0.0
        return (len(a) - 1) / (a[-1] - a[0])
