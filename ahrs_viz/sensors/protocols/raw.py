"""The ahrs-viz raw protocol: one timestamped raw sample per line.

    $RAW,t_ms,gx,gy,gz,ax,ay,az,mx,my,mz[,temp_c]
    #ahrs-viz-raw v1 board=minimu9-v5         (identification: at start and every few seconds)
    # any other text                          (a comment: accepted, no sample)

``t_ms`` is the device clock in milliseconds (samples carry it as their time). What the nine values
are depends on the device profile's ``units``:

- ``si`` (also when there is no profile): rad/s, m/s² of specific force (a level board at rest reads
  ``0,0,-9.81``) and µT, on the board's axes (FRD unless the profile's ``mounting`` says otherwise);
- ``counts`` (the MinIMU-9 profiles, and firmware/ahrs_viz_raw): exactly what the MinIMU-9 sketch
  reads: the gyro and accelerometer ``AN`` counts and the raw magnetometer counts, processed as the
  sketch does (:mod:`.sketch`: SENSOR_SIGN, AN_OFFSET from the profile, 0.07 °/s per count, 256
  counts per g, negated into specific force); the magnetometer in µT via ``magnetometer.gain_ut``
  (its min/max calibration is the calibration stage's).

The identification line names the board (``board=NAME``, a shipped profile) or says ``units=si``; a
session without a profile given by the user adopts the board's profile from that line on. ``nan`` is
accepted for a value the device could not read; such a sample is passed on and the filters skip it.
"""

from __future__ import annotations

import math
import re

import numpy as np

from ...samples import ImuSample
from .base import _NUMBER, MAX_ABS, Decoder, LineResult, parse_numbers
from .sketch import SketchUnits

PREFIX = b"$RAW,"
ID_PREFIX = b"#ahrs-viz-raw"
ID_INTERVAL = 2.0  # s between identification lines (firmware and fake device)


# A line the bulk path reads (RawDecoder.bulk_values): $RAW, then 10 or 11 fields, each a number
# parse_numbers reads with float(); nothing else (no nan, no spaces): every other line goes to _decode.
_CANONICAL = re.compile(rb"\$RAW,%s(?:,%s){9,10}" % (_NUMBER.pattern, _NUMBER.pattern))


def parse_id(line: bytes) -> dict[str, str]:
    """``#ahrs-viz-raw v1 board=minimu9-v5`` -> {"version": "v1", "board": "minimu9-v5"}."""
    words = line[len(ID_PREFIX) :].decode("ascii", "replace").split()
    out = {"version": words[0]} if words and "=" not in words[0] else {}
    out.update((k, v) for k, _, v in (w.partition("=") for w in words if "=" in w))
    return out


class RawDecoder(Decoder):
    name = "raw"
    description = "ahrs-viz raw: $RAW,t_ms,gx,gy,gz,ax,ay,az,mx,my,mz[,temp_c]"
    default_baud = 115200
    nominal_rate_hz = 100.0
    device_time = True

    def __init__(self, profile=None) -> None:
        super().__init__(profile)
        self.announced: dict[str, str] = {}  # the last identification line
        self.set_profile(profile)

    def set_profile(self, profile) -> None:
        """Read from now on with ``profile`` (counters are kept)."""
        self.profile = profile
        self.counts = profile is not None and profile.units == "counts"
        self.units = SketchUnits(profile) if self.counts else None

    @classmethod
    def recognises(cls, line: bytes) -> bool:
        return line.startswith((PREFIX, ID_PREFIX))

    def _decode(self, line: bytes, t_host: float) -> LineResult:
        if line.startswith(ID_PREFIX):
            self.announced = parse_id(line)
            self.notes["identification"] += 1
            return LineResult()
        if line.startswith(b"#"):
            self.notes["comment"] += 1
            return LineResult()
        if not line.startswith(PREFIX):
            return LineResult(bad="not a $RAW line")
        fields = line[len(PREFIX) :].split(b",")
        if len(fields) not in (10, 11):
            return LineResult(bad=f"$RAW with {len(fields)} values, expected 10 or 11")
        values = parse_numbers(fields)
        if values is None:
            return LineResult(bad="$RAW value is not a number")
        t_ms = values[0]
        if not math.isfinite(t_ms):
            return LineResult(bad="$RAW time is not finite")
        v = np.array(values[1:10])
        if not np.all(np.isfinite(v)):
            self.nan_lines += 1
        temp = values[10] if len(values) == 11 and math.isfinite(values[10]) else None
        u = self.units  # (set exactly when the profile's units are counts)
        if u is not None:
            gyr, acc, mag = u.gyro(v[0:3], u.offsets[0:3]), u.accel(v[3:6], u.offsets[3:6]), u.mag(v[6:9])
        else:
            gyr, acc, mag = v[0:3], v[3:6], v[6:9]
        return LineResult(ImuSample(t=t_ms / 1000.0, gyr=gyr, acc=acc, mag=mag, temp=temp))

    # -- the bulk path (a recording's lines in one go; Device.feed_rows): the same values as _decode

    def canonical(self, lines: list[bytes]) -> np.ndarray:
        """Which of ``lines`` the bulk path reads as :meth:`_decode` would: ``$RAW`` lines of 10 or 11
        numbers within ``max_line_length``, every value within :data:`MAX_ABS` (checked by
        :meth:`bulk_values`). Whatever else a line is, it goes through :meth:`feed`."""
        from . import raw_kernel

        if not raw_kernel.COMPILED:  # pragma: no cover - numba is a dependency
            return np.fromiter(
                (len(x) <= self.max_line_length and _CANONICAL.fullmatch(x) is not None for x in lines),
                bool,
                len(lines),
            )
        lengths = np.fromiter(map(len, lines), np.int64, len(lines))
        starts = np.zeros(len(lines), np.int64)
        np.cumsum(lengths[:-1], out=starts[1:])
        out = np.empty(len(lines), bool)
        raw_kernel.canonical(
            np.frombuffer(b"".join(lines), np.uint8), starts, lengths, self.max_line_length, raw_kernel.PREFIX, out
        )
        return out

    def bulk_values(self, lines: list[bytes]) -> tuple[np.ndarray, np.ndarray]:
        """``(ok, values)``: which lines the bulk path reads, and their numbers (one row of t_ms, nine
        values and the temperature each; NaN where a line has none) parsed as :func:`parse_numbers`
        does (numpy's text parser rounds as ``float()``: both are David Gay's correctly rounded
        conversion). A line with a value beyond :data:`MAX_ABS` is left to :meth:`feed`."""
        ok = self.canonical(lines)
        rows = [
            x[len(PREFIX) :] if x.count(b",") == 11 else x[len(PREFIX) :] + b",nan"
            for x, good in zip(lines, ok, strict=True)
            if good
        ]
        values = np.fromstring(b",".join(rows), sep=",") if rows else np.empty(0)
        if values.size != 11 * len(rows):  # canonical() rules it out; should it happen, every line goes to feed()
            return np.zeros(len(lines), bool), np.empty((0, 11))
        values = values.reshape(len(rows), 11)
        inside = np.all(np.abs(values[:, :10]) <= MAX_ABS, axis=1)
        if not inside.all():
            ok[np.flatnonzero(ok)[~inside]] = False
            values = values[inside]
        temp = values[:, 10]
        values[:, 10] = np.where(np.abs(temp) <= MAX_ABS, temp, np.nan)
        return ok, values

    def decode_rows(self, values: np.ndarray):
        """:meth:`_decode` for rows of :meth:`bulk_values`: ``(t, gyr, acc, mag, temp)`` arrays, and
        the counters go on as if each line had been fed."""
        n = len(values)
        self.lines += n
        self.samples += n
        t = values[:, 0] / 1000.0
        v = values[:, 1:10]
        u = self.units
        if u is not None:
            gyr, acc, mag = u.gyro(v[:, 0:3], u.offsets[0:3]), u.accel(v[:, 3:6], u.offsets[3:6]), u.mag(v[:, 6:9])
        else:
            gyr, acc, mag = v[:, 0:3].copy(), v[:, 3:6].copy(), v[:, 6:9].copy()
        return t, gyr, acc, mag, values[:, 10].copy()


def encode(t: float, gyr, acc, mag, temp: float | None = None) -> bytes:
    """One $RAW line (without newline) for SI values, as a device with the identity profile sends."""
    vals = [*gyr, *acc, *mag]
    s = f"$RAW,{round(t * 1000.0)}," + ",".join(f"{x:.6g}" for x in vals)
    if temp is not None:
        s += f",{temp:.2f}"
    return s.encode("ascii")


class RawEncoder:
    """A board sending the raw protocol: SI values without a profile, the profile's counts with one."""

    protocol = "raw"
    prints_attitude = False  # the fake device computes the board's own attitude only when it is sent

    def __init__(self, profile=None, field_ut: float = 50.0) -> None:
        self.profile = profile
        self.counts = profile is not None and profile.units == "counts"
        self.units = SketchUnits(profile) if self.counts else None
        self.field_ut = float(field_ut)
        self._last_id: float | None = None

    def id_line(self) -> bytes:
        who = f"board={self.profile.name}" if self.counts else "units=si"
        return f"{ID_PREFIX.decode()} v1 {who}".encode("ascii")

    def boot(self) -> list[bytes]:
        self._last_id = None
        return []

    def frame(self, t_device: float, sample: ImuSample) -> list[bytes]:
        out = []
        if self._last_id is None or t_device - self._last_id >= ID_INTERVAL:
            self._last_id = t_device
            out.append(self.id_line())
        mag = sample.mag if sample.mag is not None else np.full(3, np.nan)
        u = self.units  # (set exactly when the profile's units are counts)
        if u is None:
            out.append(encode(t_device, sample.gyr, sample.acc, mag, sample.temp))
            return out
        m = self.profile.magnetometer
        if m.min is not None:
            center = (np.asarray(m.max) + np.asarray(m.min)) / 2.0
            half = (np.asarray(m.max) - np.asarray(m.min)) / 2.0
            mag_counts = np.rint(center + u.mag_sign * half * np.asarray(mag) / self.field_ut)
        else:
            mag_counts = np.rint(u.mag_sign * np.asarray(mag) / u.mag_gain)
        counts = [*u.gyro_counts(sample.gyr, u.offsets[0:3]), *u.accel_counts(sample.acc, u.offsets[3:6]), *mag_counts]
        s = b"$RAW,%d," % round(t_device * 1000.0) + b",".join(
            b"%d" % c if math.isfinite(c) else b"nan" for c in counts
        )
        if sample.temp is not None and math.isfinite(sample.temp):
            s += b",%.2f" % sample.temp
        out.append(s)
        return out

    def command(self, data: bytes) -> list[bytes]:
        return []
