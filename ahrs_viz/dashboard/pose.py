"""The 3D pose, fed to the browsers as the samples arrive (the dashboard's low-latency part).

The instruments, the status and the plots are refreshed at fixed rates from the latest state
(:mod:`.app`). The pose of the model is what the eye follows, so it does not wait for a refresh
tick: :class:`PoseFeed` listens to the pipeline (:meth:`~ahrs_viz.pipeline.Pipeline.add_listener`)
and, in the pipeline's thread, right after a sample is fused, sets the body's orientation and asks
viser to send it now (``flush``: viser otherwise batches messages into 1/60 s windows).

It is still a fixed rate, not one push per sample: pushes fall on a grid of ``1 / rate_hz``
seconds; a sample that arrives before the next slot is not pushed, the first one after it is.
A 100 Hz source at the default 60 Hz gives 60 poses per second, each queued within a fraction of
a millisecond of its line's arrival; a 1 kHz source still 60; a 20 Hz source 20. When the samples
stop (an unplugged board) or the display's tare changes, the refresh loop pushes the latest pose
instead (:meth:`PoseFeed.refresh`). A feed that is not a live pipeline (a replay timeline, which may
seek backwards) has its pose pushed by the refresh loop alone.
"""

from __future__ import annotations

import threading
import time

from .. import rotation as rot

POSE_HZ = 60.0  # pose updates per second at most: a display's frame rate


class PoseFeed:
    """Sets ``node.wxyz`` (the tared estimate, body -> NED) at most ``rate_hz`` times a second."""

    def __init__(self, server, node, display, rate_hz: float = POSE_HZ, clock=time.monotonic) -> None:
        self.server = server
        self.node = node
        self.display = display  # the dashboard's shared Display (tare)
        self.period = 1.0 / float(rate_hz)
        self.clock = clock
        self.pushes = 0
        self.samples_shown = -1  # Snapshot.samples of the pose on screen
        self.on_push = None  # for measurements: on_push(snapshot or None, time the pose was queued)
        self.attached = False  # listening to a live pipeline (set by the dashboard)
        self._lock = threading.Lock()
        self._next = float("-inf")  # the next slot
        self._last_arrival = float("-inf")
        self._sample = threading.Event()  # set after each sample (wait_after_sample)

    def __call__(self, snapshot) -> None:
        """The pipeline's listener (its thread): push this sample's pose if its slot has come."""
        now = self.clock()
        self._last_arrival = now
        if now >= self._next:
            self._push(snapshot.q, snapshot.samples, now, snapshot, force=False, slot=True)
        self._sample.set()

    def wait_after_sample(self, timeout: float) -> None:
        """Return just after the next sample's pose is handled (at most ``timeout`` s; at once when not
        attached to a pipeline). The refresh loop does its work then, in the time before the next
        sample, instead of holding the GIL when a line arrives."""
        if not self.attached:
            return
        self._sample.clear()
        self._sample.wait(timeout)

    def refresh(self, q, samples: int, force: bool = False) -> None:
        """From the refresh loop. Attached to a live pipeline: push the latest pose when no sample came
        for two slots (the source stopped) and it is not on screen yet; ``force``: the display changed
        (tare), push it again now. Not attached (a replay timeline): push whatever the feed shows."""
        if samples == 0:
            return  # no estimate yet: the model keeps its initial pose
        if not self.attached:
            with self._lock:
                self.node.wxyz = self._tared(q)  # viser sends nothing when it has not changed
                self.samples_shown = samples
            return
        now = self.clock()
        if force or (samples > self.samples_shown and now - self._last_arrival >= 2.0 * self.period):
            self._push(q, samples, now, None, force=force, slot=False)  # off the grid: keeps the next slot

    def _push(self, q, samples: int, now: float, snapshot, force: bool, slot: bool) -> None:
        with self._lock:
            if samples < self.samples_shown or (samples == self.samples_shown and not force):
                return  # never step back to an older pose
            wxyz = self._tared(q)
            with self.server.atomic():  # queued without waking viser's sender yet...
                self.node.wxyz = wxyz
                queued = self.clock()
            self.server.flush()  # ...then woken to send it now, not at the end of its 1/60 s window
            self.samples_shown = samples
            self.pushes += 1
            if slot:  # the next slot: on the grid, unless we are more than a slot behind it (after a pause)
                self._next = self._next + self.period if now - self._next < self.period else now + self.period
        if self.on_push is not None:
            self.on_push(snapshot, queued)

    def _tared(self, q) -> tuple:
        """Display.apply for one quaternion, in scalar arithmetic: ``tare_earth* ⊗ q ⊗ tare_body*``."""
        d = self.display
        e, b = d.tare_earth, d.tare_body
        if e[0] == 1.0 and b[0] == 1.0:  # no tare (unit quaternions: the rest is zero)
            return float(q[0]), float(q[1]), float(q[2]), float(q[3])
        p = rot.q_mul(rot.q_mul((e[0], -e[1], -e[2], -e[3]), q), (b[0], -b[1], -b[2], -b[3]))
        return float(p[0]), float(p[1]), float(p[2]), float(p[3])
