"""The one sample model every source, decoder and reader produces.

Frames and units are those of :mod:`ahrs_viz.rotation`: body FRD, earth NED, seconds, rad/s,
specific force in m/s² (a level body at rest reads ``(0, 0, −9.81)``), magnetic field in µT (or
normalised where only its direction is known).

- :class:`ImuSample` is one instant, as the live path hands it on.
- :class:`ImuData` is a whole file or batch as arrays, as the offline paths use it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

GRAVITY = 9.80665  # m/s², standard gravity


class ImuSample(NamedTuple):
    """One instant. Optional parts are None when the source does not carry them.

    A device that sends only its own attitude (a Pololu board printing ``!ANG:`` alone) gives
    samples with ``gyr`` and ``acc`` None and ``device_q`` set; the estimate is then the device's.
    """

    t: float  # s
    gyr: np.ndarray | None  # (3,) rad/s, body
    acc: np.ndarray | None  # (3,) m/s², specific force, body
    mag: np.ndarray | None = None  # (3,) µT, body
    temp: float | None = None  # °C
    device_q: np.ndarray | None = None  # (4,) attitude computed on the device, body -> NED
    ref_q: np.ndarray | None = None  # (4,) reference (truth) attitude, body -> NED
    speed: float | None = None  # m/s along body x (GPS ground speed, airspeed): the centripetal correction
    gap: bool = False  # the device was gone before this sample (unplug, reset): attitude re-acquired
    speed_dot: float | None = None  # m/s²: its rate of change (a GPS track's v̇), off the accelerometer's x


@dataclass
class ImuData:
    """A batch of samples as arrays (N rows). Optional arrays are None when absent.

    ``device_q`` and ``ref_q`` may hold NaN rows where the attitude is unknown (BROAD's optical
    reference is NaN where markers were occluded). ``movement`` is BROAD's mask of the samples over
    which errors are computed. ``speed`` is the forward speed (m/s along body x: a GPS ground speed
    or an airspeed) for the centripetal correction, NaN where unknown; ``speed_dot`` its rate of change
    (the along-track acceleration a GPS track gives), taken off the accelerometer's x. ``ref_name``
    names the reference where it is not the truth (a flight controller's own estimate: "PX4 EKF2").
    ``meta`` carries what the reader knows of the source (format, path, sample rate, warnings, bad-line counts).
    """

    t: np.ndarray
    gyr: np.ndarray
    acc: np.ndarray
    mag: np.ndarray | None = None
    temp: np.ndarray | None = None
    device_q: np.ndarray | None = None
    ref_q: np.ndarray | None = None
    movement: np.ndarray | None = None
    speed: np.ndarray | None = None  # (N,) m/s along body x; NaN where unknown
    gap: np.ndarray | None = None  # (N,) bool: a gap in the device's data before the sample
    speed_dot: np.ndarray | None = None  # (N,) m/s²: its rate of change (a GPS track's v̇), NaN where unknown
    ref_name: str | None = None  # what the reference is, as the dashboard names its ghost (None: "truth")
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = len(self.t)
        self.t = np.asarray(self.t, dtype=float).reshape(n)
        for name, width in (("gyr", 3), ("acc", 3), ("mag", 3), ("device_q", 4), ("ref_q", 4)):
            value = getattr(self, name)
            if value is not None:
                value = np.asarray(value, dtype=float).reshape(n, width)
                setattr(self, name, value)
        for name in ("temp", "speed", "speed_dot"):
            value = getattr(self, name)
            if value is not None:
                setattr(self, name, np.asarray(value, dtype=float).reshape(n))
        if self.movement is not None:
            self.movement = np.asarray(self.movement, dtype=bool).reshape(n)
        if self.gap is not None:
            self.gap = np.asarray(self.gap, dtype=bool).reshape(n)

    def __len__(self) -> int:
        return len(self.t)

    @property
    def sample_rate(self) -> float:
        """Median sample rate in Hz (0 for fewer than two samples)."""
        if len(self.t) < 2:
            return 0.0
        dt = np.diff(self.t)
        dt = dt[dt > 0]
        return float(1.0 / np.median(dt)) if len(dt) else 0.0

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0]) if len(self.t) else 0.0

    def sample(self, i: int) -> ImuSample:
        """Row ``i`` as an :class:`ImuSample`."""

        def row(a: np.ndarray | None) -> np.ndarray | None:
            return None if a is None else a[i]

        return ImuSample(
            float(self.t[i]),
            self.gyr[i],
            self.acc[i],
            row(self.mag),
            None if self.temp is None else float(self.temp[i]),
            row(self.device_q),
            row(self.ref_q),
            None if self.speed is None or not np.isfinite(self.speed[i]) else float(self.speed[i]),
            self.gap is not None and bool(self.gap[i]),
            None if self.speed_dot is None or not np.isfinite(self.speed_dot[i]) else float(self.speed_dot[i]),
        )

    def slice(self, start: int, stop: int) -> ImuData:
        """Rows ``start:stop`` as a new ImuData sharing ``meta``."""
        kw = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            kw[f.name] = v if f.name in ("meta", "ref_name") or v is None else v[start:stop]
        return ImuData(**kw)

    @classmethod
    def from_samples(cls, samples: list[ImuSample], meta: dict | None = None) -> ImuData:
        """Stack samples; an optional part is kept when any sample has it (NaN where others lack it).

        ``gyr`` and ``acc`` are always kept: NaN rows where a sample carried none.
        """
        n = len(samples)

        def stack(name: str, width: int) -> np.ndarray:
            out = np.full((n, width), np.nan)
            for i, s in enumerate(samples):
                v = getattr(s, name)
                if v is not None:
                    out[i] = v
            return out

        def stack_optional(name: str, width: int) -> np.ndarray | None:
            return None if all(getattr(s, name) is None for s in samples) else stack(name, width)

        temps = [s.temp for s in samples]
        speeds = [s.speed for s in samples]
        gaps = [getattr(s, "gap", False) for s in samples]
        speed_dots = [getattr(s, "speed_dot", None) for s in samples]
        return cls(
            t=np.array([s.t for s in samples], dtype=float),
            gyr=stack("gyr", 3),
            acc=stack("acc", 3),
            mag=stack_optional("mag", 3),
            temp=None if all(v is None for v in temps) else np.array([np.nan if v is None else v for v in temps]),
            device_q=stack_optional("device_q", 4),
            ref_q=stack_optional("ref_q", 4),
            speed=None if all(v is None for v in speeds) else np.array([np.nan if v is None else v for v in speeds]),
            gap=np.array(gaps, dtype=bool) if any(gaps) else None,
            speed_dot=None
            if all(v is None for v in speed_dots)
            else np.array([np.nan if v is None else v for v in speed_dots]),
            meta=dict(meta or {}),
        )


SAT_MIN_RATE = 1.0  # rad/s: a flat run below this is a slow turn, not a clipped gyro
SAT_PEAK_SHARE = 0.999  # a reading this close to the full scale (or to the peak seen) is at the limit


def gyro_saturated(gyr: ArrayLike, full_scale: float | None = None) -> np.ndarray:
    """(N,) bool: the gyro samples that read clipped, by the default filter's rule
    (``fusion/decoupled_clip.py``, ``clip_axis``): an axis at ``full_scale`` (rad/s, when known),
    or three equal readings in a row at the largest rate seen so far (at least SAT_MIN_RATE) — a
    clipped axis reads flat at its limit, while a quantised gyro at the smooth peak of a turn repeats
    a value twice now and then. The first two readings of a flat run are not yet known to be flat.
    NaN rows are not clipped."""
    g = np.asarray(gyr, dtype=float).reshape(-1, 3)
    a = np.abs(g)
    with np.errstate(invalid="ignore"):
        peak = np.fmax.accumulate(np.nan_to_num(a.max(axis=1), nan=0.0)) if len(g) else np.zeros(0)
        top = np.maximum(SAT_MIN_RATE, SAT_PEAK_SHARE * peak)[:, None]
        flat = np.zeros_like(a, dtype=bool)
        flat[1:] = (g[1:] == g[:-1]) & (a[1:] >= top[1:])
        run = np.zeros_like(flat)
        run[1:] = flat[1:] & flat[:-1]  # the second flat reading in a row: three equal ones
        out = np.asarray(run.any(axis=1))  # (asarray: numpy's stubs type .any() as maybe a scalar)
        if full_scale:
            out |= (a >= SAT_PEAK_SHARE * full_scale).any(axis=1)
    return out
