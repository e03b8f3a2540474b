"""The fusion stage: a filter over the samples, or the device's own attitude where there is no gyro.

A device that sends only its attitude (a Pololu board printing ``!ANG:`` alone) gives samples
without raw sensors; their estimate is the device's ``device_q``. Where a sample has neither a usable
gyro nor a device attitude, the last estimate holds. The live pipeline and the batch paths share
this, so a recording replays to the estimates the live session showed.
"""

from __future__ import annotations

import math

import numpy as np

from . import rotation as rot

FILTER, DEVICE = "filter", "device"


def _finite(v) -> bool:
    return v is not None and bool(np.all(np.isfinite(v)))


def _attitude(q) -> bool:
    """A device attitude that can be normalised: finite and not (near) zero."""
    if not _finite(q):
        return False
    n = sum(float(x) * float(x) for x in q)  # Python floats: overflow is inf, no warning
    return math.isfinite(n) and n > 1e-12


def takes_speed(filt) -> bool:
    """Whether ``filt`` uses a forward speed (the centripetal correction: dcm, decoupled)."""
    return bool(filt.takes_speed)


# After a gap, samples without a magnetometer (a board that reads it every few loops) are passed
# over, at most this many, so the re-acquired attitude has its heading from the start.
REACQUIRE_WAIT = 8


def without_speed_dot(acc, speed_dot):
    """The specific force (N, 3) with the along-track acceleration ``v̇`` taken off its x axis.

    The centripetal correction of dcm and decoupled removes ``ω × v`` (``v = (speed, 0, 0)``) from
    the accelerometer; an aircraft speeding up along its nose also reads ``v̇`` on x (a level body
    accelerating forward reads ``f_x = +v̇``), which tilts gravity's estimate by ``atan(v̇/g)`` unless
    it goes too. NaN (unknown) takes nothing off. A preprocessing here, not in the filters, so every
    filter that takes a speed gets it alike."""
    if speed_dot is None or acc is None:
        return acc
    out = np.array(acc, dtype=float, copy=True)
    out[:, 0] -= np.nan_to_num(np.asarray(speed_dot, dtype=float), nan=0.0, posinf=0.0, neginf=0.0)
    return out


class Estimator:
    def __init__(self, filt) -> None:
        self.filter = filt
        self.last: np.ndarray | None = None
        self.source = FILTER  # where the last estimate came from
        self.has_mag = False  # a sample with a magnetometer was seen
        self._wait = 0  # samples still to pass over after a gap while none has a magnetometer

    def update(self, t, gyr, acc, mag=None, device_q=None, speed=None, speed_dot=None, gap: bool = False) -> np.ndarray:
        """One sample. ``speed`` (m/s along body x; None: unknown) reaches a filter that takes one:
        a sample without a speed has no centripetal correction (a stale speed is worse than none).
        ``speed_dot`` (m/s², a GPS track's along-track acceleration) is taken off the specific force's
        x for such a filter (:func:`without_speed_dot`).
        ``gap``: the device was gone before this sample (sensors/clock.py): the filter re-acquires
        the attitude from it, as at start-up, keeping its gyro bias (:meth:`Filter.reacquire`)."""
        if gap:
            self.filter.reacquire()
            self._wait = REACQUIRE_WAIT if self.has_mag else 0
        has_mag = _finite(mag)
        self.has_mag |= has_mag
        if self._wait:
            self._wait = 0 if has_mag or self.filter.initialised else self._wait - 1
            if self._wait:
                q = self.last if self.last is not None else self.filter.quaternion
                self.last = q
                return q
        if takes_speed(self.filter):
            self.filter.set_speed(0.0 if speed is None else speed)
            if speed_dot is not None and acc is not None and math.isfinite(speed_dot):
                acc = np.asarray(acc, dtype=float) - (speed_dot, 0.0, 0.0)
        if _finite(gyr):
            q, self.source = self.filter.update(t, gyr, acc, mag, 0.0 if speed is None else speed), FILTER
        elif _attitude(device_q):
            q, self.source = rot.quat_normalize(device_q), DEVICE
        elif self.last is not None:
            q = self.last
        else:
            q = self.filter.quaternion
        self.last = q
        return q

    def run(self, data) -> tuple[np.ndarray, np.ndarray]:
        """Estimates (N, 4) over ``data`` and where each came from (N,) bool: True for the device's.

        The same as :meth:`update` in a loop; without device attitudes it is the filter's own
        ``run`` (rows without a usable gyro change nothing in a filter), given ``data.speed`` (and
        the specific force less ``data.speed_dot``) when the filter takes a speed.
        """
        n = len(data)
        gap = data.gap
        starts = sorted({0, *([] if gap is None else np.flatnonzero(gap).tolist())})
        if len(starts) == 1 and not (gap is not None and gap[0]) and not self._wait:
            return self._run(data)
        # re-acquire at each gap, as update(gap=True) does: run the pieces between the gaps, passing
        # over the samples without a magnetometer that update() passes over
        out, from_device = np.zeros((n, 4)), np.zeros(n, dtype=bool)
        for a, b in zip(starts, starts[1:] + [n], strict=True):
            if gap is not None and gap[a]:
                self.filter.reacquire()
                self._wait = REACQUIRE_WAIT if self.has_mag else 0
            while a < b and self._wait:
                has = data.mag is not None and bool(np.all(np.isfinite(data.mag[a])))
                self._wait = 0 if has or self.filter.initialised else self._wait - 1
                if not self._wait:
                    break
                out[a] = self.last = self.last if self.last is not None else self.filter.quaternion
                a += 1
            if b > a:
                piece = data.slice(a, b)
                piece.gap = None
                out[a:b], from_device[a:b] = self._run(piece)
        return out, from_device

    def _run(self, data) -> tuple[np.ndarray, np.ndarray]:
        n = len(data)
        usable = np.all(np.isfinite(data.gyr), axis=1)
        speed = data.speed if takes_speed(self.filter) else None
        acc = without_speed_dot(data.acc, data.speed_dot) if speed is not None else data.acc
        if data.device_q is None or usable.all():
            q = self.filter.run(data.t, data.gyr, acc, data.mag, speed)
            self.has_mag |= data.mag is not None and bool(np.all(np.isfinite(data.mag), axis=1).any())
            if n:
                self.last = q[-1]
            return q, np.zeros(n, dtype=bool)
        out = np.empty((n, 4))
        from_device = np.zeros(n, dtype=bool)
        mag = data.mag
        for i in range(n):
            v = None if speed is None or not np.isfinite(speed[i]) else float(speed[i])
            out[i] = self.update(data.t[i], data.gyr[i], acc[i], None if mag is None else mag[i], data.device_q[i], v)
            from_device[i] = self.source == DEVICE
        return out, from_device
