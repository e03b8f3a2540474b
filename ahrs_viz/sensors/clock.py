"""Sample times from the device's clock, not from when the host happened to read a line.

A busy host (a stalled process, an FTDI adapter's 16 ms latency timer, a CH340) reads lines in
bursts: a dozen lines can arrive within a millisecond after a pause. Stamped with the receive time
they have a step of ~0 s each after one step longer than the filter's ``max_dt``, and the rotation
during the pause is lost. So each protocol says how its samples are timed:

- :class:`DeviceTime`: the line carries the device's own clock (the raw protocol's ``t_ms``); a
  jump backwards (a reset) or forwards by more than :data:`BRIDGE_S` is a gap;
- :class:`LoopClock`: firmware with a fixed loop (the MinIMU-9 sketch and the Razor firmware both
  run ``if (millis() - timer >= 20)``): sample ``n`` after the anchor is at ``offset + n·period``.
  Host receive times are the device times plus a latency that is never negative, so the line
  ``offset + n·period`` is fitted to the *lower envelope* of the host times: the period from the
  lowest points of the two halves of a long window (it follows drift and a period that is not the
  nominal one: the sketch's loop takes 20 ms plus the time to notice), the offset as the lowest
  point of a short window. Stalls only add latency, so they do not move the envelope. When the count
  cannot explain a host time (it is later than the count allows by more than :data:`BRIDGE_S`: an
  unplug, a reset, a lost stretch of lines) the clock re-anchors at the host time and the sample is
  marked as a gap; its length is the host's. Times never go backwards, and a step between samples
  stays within half and one and a half periods (a refit is caught up over a few samples).

Both are pure functions of the lines' host times, so a recording (which keeps every host receive
time) decodes to exactly the times the live session used.
"""

from __future__ import annotations

import collections
import math

import numpy as np

BRIDGE_S = 0.5  # s: the longest lateness the count bridges (a host stall); beyond: a gap
PERIOD_WINDOW_S = 30.0  # s of samples the period is fitted over
OFFSET_WINDOW_S = 1.0  # s of samples the offset (the envelope's lowest point) is taken over
REFIT_EVERY = 16  # samples between refits of the period and the offset
MIN_FIT_S = 1.0  # s of samples before the period is fitted (until then: the nominal one)
PERIOD_RANGE = (0.5, 2.0)  # the fitted period stays within these factors of the nominal one
STATUS_WINDOW = 256  # samples the status's latency jitter is measured over


class _Status:
    """The device rate and how much the host times jitter around the device times."""

    def __init__(self) -> None:
        self.late: collections.deque[float] = collections.deque(maxlen=STATUS_WINDOW)
        self.gaps = 0

    def jitter_ms(self) -> float:
        if len(self.late) < 3:
            return 0.0
        return round(float(np.std(np.array(self.late)) * 1000.0), 2)


class DeviceTime:
    """Samples that carry the device clock: kept as they are; gaps where the clock jumps."""

    kind = "device"

    def __init__(self, bridge: float = BRIDGE_S) -> None:
        self.bridge = bridge
        self.last: float | None = None
        self.status = _Status()
        self._dts: collections.deque[float] = collections.deque(maxlen=STATUS_WINDOW)

    def stamp(self, t_host: float, t_sample: float, gap: bool = False) -> tuple[float, bool]:
        last, self.last = self.last, t_sample
        if last is not None and not gap:
            dt = t_sample - last
            gap = not 0.0 <= dt <= self.bridge
            if not gap:
                self._dts.append(dt)
        self.status.late.append(t_host - t_sample)
        self.status.gaps += bool(gap and last is not None)
        return t_sample, bool(gap and last is not None)

    def stamp_rows(self, t: np.ndarray) -> np.ndarray:
        """:meth:`stamp` for a run of device times (no host times: the status is not kept)."""
        if not len(t):
            return np.zeros(0, dtype=bool)
        prev = np.concatenate(([np.nan if self.last is None else self.last], t[:-1]))
        dt = t - prev
        gap = np.isfinite(prev) & ~((dt >= 0.0) & (dt <= self.bridge))
        self.last = float(t[-1])
        self.status.gaps += int(gap.sum())
        return gap

    def rate_hz(self) -> float:
        dts = [d for d in self._dts if d > 0]
        return round(1.0 / float(np.median(dts)), 2) if dts else 0.0


class LoopClock:
    """Device times of a fixed-loop firmware from the sample count (see the module's notes)."""

    kind = "loop"

    def __init__(self, period: float, bridge: float = BRIDGE_S) -> None:
        if not (math.isfinite(period) and period > 0):
            raise ValueError(f"period {period!r}: not a positive number of seconds")
        self.nominal = float(period)
        self.bridge = float(bridge)
        self.status = _Status()
        self.period = self.nominal
        self._anchor(None)

    def _anchor(self, t_host: float | None) -> None:
        self.n = 0
        self.offset = t_host  # the device time of sample 0 of this anchor
        self.hist_n: collections.deque[int] = collections.deque()
        self.hist_t: collections.deque[float] = collections.deque()
        if t_host is not None:
            self.hist_n.append(0)
            self.hist_t.append(t_host)
        self.last = t_host

    def stamp(self, t_host: float, t_sample: float | None = None, gap: bool = False) -> tuple[float, bool]:
        """The device time of the next sample, received at ``t_host``, and whether a gap is before it.
        ``gap``: the caller knows of one (the board printed its reset banner)."""
        if self.offset is None or gap or not math.isfinite(t_host):
            first = self.offset is None
            t0 = t_host if math.isfinite(t_host) else (self.last or 0.0)
            self._anchor(t0)
            self.status.gaps += not first
            return t0, not first
        n = self.n + 1
        late = t_host - (self.offset + n * self.period)
        if late > self.bridge:  # the count cannot explain it: a real gap, timed by the host
            self._anchor(t_host)
            self.status.gaps += 1
            return t_host, True
        self.n = n
        self.hist_n.append(n)
        self.hist_t.append(t_host)
        horizon = t_host - PERIOD_WINDOW_S
        while self.hist_t and self.hist_t[0] < horizon:
            self.hist_n.popleft()
            self.hist_t.popleft()
        if late < 0.0:  # earlier than the envelope said: the envelope is lower (never later than t_host)
            self.offset += late
        if n % REFIT_EVERY == 0:
            self._refit(t_host)
        t = self.offset + n * self.period
        # never backwards, never a step of ~0; a refit that moves the line is caught up over a few
        # samples (half a period each at most), not in one long step
        last = self.last
        assert last is not None  # (_anchor sets it with the offset)
        t = min(max(t, last + 0.5 * self.period), last + 1.5 * self.period)
        self.last = t
        self.status.late.append(t_host - t)
        return t, False

    def _refit(self, t_host: float) -> None:
        n = np.fromiter(self.hist_n, dtype=float, count=len(self.hist_n))
        t = np.fromiter(self.hist_t, dtype=float, count=len(self.hist_t))
        if t[-1] - t[0] >= MIN_FIT_S:
            half = len(t) // 2
            r = t - n * self.period
            a, b = int(np.argmin(r[:half])), half + int(np.argmin(r[half:]))
            if n[b] > n[a]:
                p = (t[b] - t[a]) / (n[b] - n[a])
                lo, hi = PERIOD_RANGE
                self.period = float(min(max(p, lo * self.nominal), hi * self.nominal))
        recent = t >= t_host - OFFSET_WINDOW_S
        self.offset = float(np.min(t[recent] - n[recent] * self.period))

    def rate_hz(self) -> float:
        return round(1.0 / self.period, 2)


def clock_for(decoder, profile=None):
    """The clock of ``decoder``'s samples: its device time, or its firmware's fixed loop."""
    if decoder.device_time:
        return DeviceTime()
    rate = profile.rate_hz if profile is not None else decoder.nominal_rate_hz
    return LoopClock(1.0 / rate)
