"""The Pololu MinIMU-9 + Arduino AHRS sketch (the seed's firmware), 115200 baud.

When the port opens the board resets (DTR) and prints::

    Pololu MinIMU-9 + Arduino AHRS
    <AN_OFFSET[0]>        six lines of one integer: gyro x, y, z and accelerometer x, y, z offsets,
    ...                   averaged over 32 samples while the board lay still and level (the
    <AN_OFFSET[5]>        accelerometer z offset already has GRAVITY·SENSOR_SIGN[5] taken off)

then, every loop (``if ((millis() - timer) >= 20)``: 20 ms plus the time to notice), ``printdata``::

    !ANG:roll,pitch,yaw[,AN:g0,g1,g2,a3,a4,a5,mx,my,mz][,DCM:r00,r01,...,r22]     PRINT_EULER 1
    ![,AN:...][,DCM:...]                                                      PRINT_EULER 0

- ANG (PRINT_EULER=1, the default): the board's own attitude, ZYX Euler angles in degrees (two
  decimals), body FRD in NED;
- AN (PRINT_ANALOGS=1): the raw gyro and accelerometer counts *before* offset and sign, then the
  calibrated magnetometer ``c_magnetom`` (Compass_Heading: sign applied, scaled by the sketch's
  M_*_MIN/MAX so the local field is about 0.5 on each axis). The magnetometer is read only every
  6th loop (``if (counter > 5)``) and is all zeros before its first read: a value repeated from the
  line before, or all zeros, is no new measurement and the sample carries no magnetometer;
- DCM (PRINT_DCM=1): the board's DCM row by row (body -> NED), as ``Serial.print`` floats (two
  decimals); older versions printed ``convert_to_dec`` integers (×10⁷), also read;
- ``!`` alone (all three 0): a loop with nothing to print; noted, no sample.

Values can be ``nan`` (or ``inf``/``ovf``, Arduino's other non-numbers). The banner can arrive mid-stream
after a reset: the offsets that follow replace the old ones. Before the first banner the profile's
offsets (zero by default) are used.

The decoder reproduces the sketch's processing (:mod:`.sketch`): gyro ``SENSOR_SIGN·(AN − AN_OFFSET)``
at the profile's °/s per count, accelerometer the same at the profile's counts per g and negated into
specific force. The sketch takes ``GRAVITY`` (256) off the z offset it prints; where the chip's real
scale differs (LSM303DLHC: 250 counts per g, docs/devices.md) the decoder puts the difference back,
so a board at rest reads 1 g. The magnetometer is passed on as ``2·c_magnetom`` (normalised: about 1
for the local field). A line with ANG only gives a sample that carries only ``device_q``.
"""

from __future__ import annotations

import math
import re

import numpy as np

from ... import rotation as rot
from ...samples import ImuSample
from .base import Decoder, LineResult, parse_numbers
from .sketch import SketchUnits

BANNER = b"Pololu MinIMU-9 + Arduino AHRS"
PREFIX = b"!ANG:"
_SECTIONS = re.compile(rb",(AN|DCM):")
_RECOGNISED = (PREFIX, b"!,AN:", b"!,DCM:")
N_OFFSETS = 6
MAG_EVERY = 6  # the sketch reads the magnetometer when ++counter > 5, then counter = 0: every 6th loop
DCM_INTEGER_SCALE = 1e7  # the sketch's convert_to_dec


def _attitude(ang, dcm) -> np.ndarray | None:
    """device_q from the DCM when it has more digits than the angles (the old ×10⁷ integers), else
    from the angles (two decimals of a degree; the sketch's two decimals of a cosine are up to 0.6°),
    else from the DCM."""
    if dcm is not None and all(math.isfinite(v) for v in dcm):
        R = np.asarray(dcm).reshape(3, 3)
        if np.max(np.abs(R)) > 1.5:  # convert_to_dec integers
            R = R / DCM_INTEGER_SCALE
        two_decimals = bool(np.all(np.abs(R * 100.0 - np.rint(R * 100.0)) < 1e-6))
        no_angles = ang is None or not all(math.isfinite(v) for v in ang)
        if abs(np.linalg.det(R) - 1.0) < 0.2 and (no_angles or not two_decimals):
            return rot.dcm_to_quat(rot.dcm_orthonormalize(R))
    if ang is not None and all(math.isfinite(v) for v in ang):
        return rot.euler_to_quat(*np.deg2rad(ang))
    return None


class PololuDecoder(Decoder):
    name = "pololu"
    description = "Pololu MinIMU-9 + Arduino AHRS sketch: !ANG:roll,pitch,yaw[,AN:...][,DCM:...]"
    default_baud = 115200
    nominal_rate_hz = 50.0
    mag_calibrated_on_device = True

    def __init__(self, profile=None) -> None:
        super().__init__(profile)
        self.units = SketchUnits(profile)
        self.offsets = self.units.offsets.copy()
        self.offsets_from_board = False
        self.printed_offsets = [int(v) for v in self.offsets]  # AN_OFFSET as the board printed it
        self.resets = 0  # banners seen
        self._pending: list[int] | None = None  # offsets being read after a banner
        self._last_mag: list[float] | None = None  # c_magnetom of the line before (refreshed every 6th loop)
        self._loop = 0  # lines with AN: the sketch's loops
        self._mag_phase: int | None = None  # loop % MAG_EVERY of the magnetometer reads, once one was seen

    @classmethod
    def recognises(cls, line: bytes) -> bool:
        return line.startswith(_RECOGNISED) or line.strip() == BANNER

    def _decode(self, line: bytes, t_host: float) -> LineResult:
        s = line.strip()
        if s == BANNER:
            self.resets += 1
            self.notes["board reset (banner)"] += 1
            self._pending = []
            return LineResult()
        if self._pending is not None:
            if re.fullmatch(rb"[+-]?\d+", s):
                self._pending.append(int(s))
                if len(self._pending) == N_OFFSETS:
                    self.printed_offsets = list(self._pending)
                    self.offsets = self.units.true_offsets(self._pending)
                    self.offsets_from_board = True
                    self._pending = None
                    self._last_mag = self._mag_phase = None  # the board restarts with zeros
                    self._loop = 0
                return LineResult()
            got = len(self._pending)
            self._pending = None
            self.notes[f"banner followed by {got} of {N_OFFSETS} offsets"] += 1
            if not s.startswith(b"!"):
                return LineResult(bad=f"banner followed by {got} of {N_OFFSETS} offsets, then another line")
        if not s.startswith(b"!"):
            return LineResult(bad="not a Pololu line (!ANG:, !,AN:, !,DCM:, the banner or an offset)")
        if s == b"!":
            self.notes["'!' alone (PRINT_EULER, PRINT_ANALOGS and PRINT_DCM all 0)"] += 1
            return LineResult()
        rest = s[1:]
        ang = None
        if rest.startswith(b"ANG:"):
            parts = _SECTIONS.split(rest[4:])
            ang = parse_numbers(parts[0].split(b","))
            if ang is None or len(ang) != 3:
                return LineResult(bad="!ANG: needs three numbers (roll, pitch, yaw)")
        else:
            parts = _SECTIONS.split(rest)
            if parts[0] != b"":
                return LineResult(bad="not a Pololu line (!ANG:, !,AN:, !,DCM:)")
        sections: dict[bytes, list[float]] = {}
        for key, body in zip(parts[1::2], parts[2::2], strict=False):  # (a last key without a body is left)
            values = parse_numbers(body.split(b","))
            if key in sections:
                return LineResult(bad=f"{key.decode()}: appears twice")
            if values is None or len(values) != 9:
                return LineResult(bad=f"{key.decode()}: needs nine numbers")
            sections[key] = values
        an = sections.get(b"AN")
        values = (ang or []) + (an or []) + sections.get(b"DCM", [])
        if not all(math.isfinite(v) for v in values):
            self.nan_lines += 1
        device_q = _attitude(ang, sections.get(b"DCM"))
        if an is None:
            return LineResult(ImuSample(t_host, None, None, None, device_q=device_q))
        u, off = self.units, self.offsets
        c = an[6:9]
        self._loop += 1
        zeros = all(v == 0.0 for v in c)
        if zeros and self._mag_phase is None and self._loop < MAG_EVERY:
            # the loops before the magnetometer's first read: a filter started from them would start
            # without a heading; wait (at most 5 loops, 0.1 s) for the read
            self.notes["loops before the magnetometer's first read (zeros)"] += 1
            return (
                LineResult(ImuSample(t_host, None, None, None, device_q=device_q))
                if device_q is not None
                else LineResult()
            )
        changed = c != self._last_mag and not zeros
        if changed:
            self._mag_phase = self._loop % MAG_EVERY
        # a read that prints the same two decimals as the last one is still a read: its loop is known
        fresh = changed or (self._mag_phase == self._loop % MAG_EVERY and any(v != 0.0 for v in c))
        self._last_mag = c
        mag = 2.0 * np.asarray(c) if fresh else None
        return LineResult(
            ImuSample(t_host, u.gyro(an[0:3], off[0:3]), u.accel(an[3:6], off[3:6]), mag, device_q=device_q)
        )

    def counters(self) -> dict:
        c = super().counters()
        c.update(
            resets=self.resets,
            offsets=self.printed_offsets,
            offsets_from="board" if self.offsets_from_board else "profile (no banner seen yet)",
        )
        return c


class PololuEncoder:
    """Writes what a board running the sketch prints (for the fake device and tests)."""

    protocol = "pololu"
    prints_attitude = True  # the fake device computes the board's own attitude only when it is sent

    def __init__(
        self,
        profile=None,
        offsets=(17, -9, 4, 6, -11, 3),
        analogs: bool = True,
        dcm: bool = False,
        field_ut: float = 50.0,
        euler: bool = True,
    ) -> None:
        self.units = SketchUnits(profile)
        self.printed = np.asarray(offsets, dtype=float)  # AN_OFFSET, as the board prints it
        self.offsets = self.units.true_offsets(self.printed)  # the chip's zero-rate / zero-g counts
        self.analogs = analogs
        self.dcm = dcm
        self.euler = euler
        self.field_ut = float(field_ut)  # |B| that the sketch's min/max calibration scales to 0.5
        self.counter = 0  # the sketch's loop counter (magnetometer every 6th loop)
        self.c_magnetom = np.zeros(3)  # what the sketch prints until its first magnetometer read

    def boot(self) -> list[bytes]:
        return [BANNER] + [b"%d" % int(v) for v in self.printed]

    def frame(self, t_device: float, sample: ImuSample) -> list[bytes]:
        q = sample.device_q if sample.device_q is not None else rot.IDENTITY
        out = b"!"
        if self.euler:
            roll, pitch, yaw = np.rad2deg(rot.quat_to_euler(q))
            out += b"ANG:%.2f,%.2f,%.2f" % (roll, pitch, yaw)
        self.counter += 1
        if self.counter > MAG_EVERY - 1:
            self.counter = 0
            mag = sample.mag if sample.mag is not None else np.full(3, np.nan)
            self.c_magnetom = np.asarray(mag) / (2.0 * self.field_ut)
        if self.analogs:
            u, off = self.units, self.offsets
            an = np.concatenate([u.gyro_counts(sample.gyr, off[0:3]), u.accel_counts(sample.acc, off[3:6])])
            out += (
                b",AN:"
                + b",".join(_arduino_int(v) for v in an)
                + b","
                + b",".join(_arduino_float(v) for v in self.c_magnetom)
            )
        if self.dcm:
            out += b",DCM:" + b",".join(_arduino_float(v) for v in rot.quat_to_dcm(q).ravel())
        return [out]

    def command(self, data: bytes) -> list[bytes]:
        return []  # the sketch reads nothing from the host


def _arduino_int(v: float) -> bytes:
    return b"%d" % v if math.isfinite(v) else b"nan"


def _arduino_float(v: float, digits: int = 2) -> bytes:
    """Serial.print(float): two decimals, ``nan``/``inf`` for values it cannot print."""
    if math.isnan(v):
        return b"nan"
    if math.isinf(v):
        return b"inf"
    return b"%.*f" % (digits, v)
