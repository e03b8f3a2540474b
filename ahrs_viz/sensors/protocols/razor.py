"""The Razor AHRS firmware (SparkFun 9DOF Razor IMU and friends), 57600 baud, its text output modes.

The firmware's axes are already x forward, y right, z down; every line ends in CR LF; numbers have
two decimals (Arduino's ``Serial.print``).

- ``#YPR=yaw,pitch,roll`` (mode ``#ot``): the board's attitude in degrees: a sample with only ``device_q``.
- ``#YPRAG=yaw,pitch,roll,ax,ay,az,gx,gy,gz`` (mode ``#ox``): also the accelerometer, in 1/256 g and
  negated like the MinIMU-9 sketch's (the firmware's ``Accel_Vector`` is gravity: a level board at
  rest reads +256 on z), and the gyro in rad/s. The firmware sends no magnetometer in this mode.
- Sensor frames (``#osct`` calibrated, ``#osrt`` raw, ``#osbt`` both): three lines ``#A-C=x,y,z``,
  ``#M-C=x,y,z``, ``#G-C=x,y,z`` (``-R`` for raw) make one sample at the ``#G`` line: accelerometer as
  above, gyro in counts × the profile's ``gyro.gain_dps``, magnetometer calibrated to 100 for the
  local field (passed on normalised: /100) or raw counts × ``magnetometer.gain_ut``. When both kinds
  arrive, only the calibrated frames make samples.
- ``#SYNCH<xy>``: the reply to a ``#s<xy>`` request; ``#AMG-ERR:a,m,g``: the reply to ``#oec``; calibration-mode lines (``accel x,y,z (min/max) =
  ...``) and ``!ERR: ...`` messages: accepted and noted, no sample.

Binary modes (``#ob``, ``#oscb``...) are not lines of text: their bytes are counted as bad lines.
Commands the firmware accepts (``#ot``, ``#ox``, ``#osct``, ``#o0``, ``#o1``, ``#s<xy>``, ``#f``...) are
sent by the serial source when the profile's ``razor.commands`` lists them.
"""

from __future__ import annotations

import math

import numpy as np

from ... import rotation as rot
from ...samples import GRAVITY, ImuSample
from ..profiles import DeviceProfile
from .base import Decoder, LineResult, parse_numbers
from .sketch import DEG

YPR = b"#YPR="
YPRAG = b"#YPRAG="
SYNCH = b"#SYNCH"
AMG_ERR = b"#AMG-ERR:"  # the reply to #oec: the accelerometer, magnetometer and gyro read-error counts
SENSOR_PREFIXES = tuple(b"#%s-%s=" % (s, k) for s in (b"A", b"M", b"G") for k in (b"C", b"R"))
INFO_PREFIXES = (b"accel x,y,z", b"magn x,y,z", b"gyro x,y,z", b"!ERR")
MAG_CALIBRATED_FIELD = 100.0  # the firmware's MAGN_*_SCALE makes the local field 100


def _device_q(ypr) -> np.ndarray | None:
    yaw, pitch, roll = ypr
    if not all(math.isfinite(v) for v in ypr):
        return None
    return rot.euler_to_quat(*np.deg2rad([roll, pitch, yaw]))


class RazorDecoder(Decoder):
    name = "razor"
    description = "Razor AHRS firmware: #YPR=, #YPRAG=, #A-/#M-/#G- sensor frames"
    default_baud = 57600
    nominal_rate_hz = 50.0
    mag_calibrated_on_device = True

    def __init__(self, profile=None) -> None:
        super().__init__(profile)
        p = profile or DeviceProfile()
        self.counts_per_g = float(p.accelerometer.counts_per_g)
        self.gyro_gain = p.gyroscope.gain_dps * DEG
        self.mag_gain = float(p.magnetometer.gain_ut)
        self._frame: dict[bytes, dict[bytes, list[float]]] = {b"C": {}, b"R": {}}
        self._calibrated_seen = False

    @classmethod
    def recognises(cls, line: bytes) -> bool:
        return line.startswith((YPR, YPRAG, SYNCH, AMG_ERR) + SENSOR_PREFIXES)

    def _acc(self, v) -> np.ndarray:
        return -np.asarray(v) * (GRAVITY / self.counts_per_g)

    def _decode(self, line: bytes, t_host: float) -> LineResult:
        s = line.strip()
        if s.startswith(SYNCH):
            self.notes["#SYNCH reply"] += 1
            return LineResult()
        if s.startswith(AMG_ERR):
            self.notes[
                "#AMG-ERR reply (sensor read errors: " + s[len(AMG_ERR) : 40].decode("ascii", "replace") + ")"
            ] += 1
            return LineResult()
        if s.startswith(INFO_PREFIXES):
            self.notes[s.split(b"=")[0].split(b":")[0].decode("ascii", "replace")] += 1
            return LineResult()
        for prefix, n in ((YPRAG, 9), (YPR, 3)):
            if s.startswith(prefix):
                v = parse_numbers(s[len(prefix) :].split(b","))
                if v is None or len(v) != n:
                    return LineResult(bad=f"{prefix.decode()} needs {n} numbers")
                if not all(math.isfinite(x) for x in v):
                    self.nan_lines += 1
                q = _device_q(v[0:3])
                if n == 3:
                    return LineResult(ImuSample(t_host, None, None, None, device_q=q))
                return LineResult(ImuSample(t_host, np.asarray(v[6:9]), self._acc(v[3:6]), None, device_q=q))
        if s.startswith(SENSOR_PREFIXES):
            return self._sensor_line(s, t_host)
        return LineResult(bad="not a Razor line (#YPR=, #YPRAG=, #A-/#M-/#G-, #SYNCH)")

    def _sensor_line(self, s: bytes, t_host: float) -> LineResult:
        sensor, kind = s[1:2], s[3:4]
        v = parse_numbers(s[5:].split(b","))
        if v is None or len(v) != 3:
            return LineResult(bad=f"#{sensor.decode()}-{kind.decode()}= needs 3 numbers")
        if not all(math.isfinite(x) for x in v):
            self.nan_lines += 1
        frame = self._frame[kind]
        if sensor != b"G":
            frame[sensor] = v
            return LineResult()
        acc, mag = frame.pop(b"A", None), frame.pop(b"M", None)
        self._calibrated_seen |= kind == b"C"
        if acc is None or mag is None:
            return LineResult(bad=f"sensor frame without its #A-{kind.decode()} or #M-{kind.decode()} line")
        if kind == b"R" and self._calibrated_seen:
            self.notes["raw frame (calibrated ones are used)"] += 1
            return LineResult()
        m = np.asarray(mag) / MAG_CALIBRATED_FIELD if kind == b"C" else np.asarray(mag) * self.mag_gain
        return LineResult(ImuSample(t_host, np.asarray(v) * self.gyro_gain, self._acc(acc), m))


class RazorEncoder:
    """A board running the Razor AHRS firmware: its text output modes and the commands that switch them."""

    protocol = "razor"
    prints_attitude = True  # the fake device computes the board's own attitude only when it is sent
    MODES = ("ypr", "yprag", "sensors")

    def __init__(self, profile=None, mode: str = "ypr", stream: bool = True, field_ut: float = 50.0) -> None:
        p = profile or DeviceProfile()
        self.counts_per_g = float(p.accelerometer.counts_per_g)
        self.gyro_gain = p.gyroscope.gain_dps * DEG
        self.mode = mode
        self.stream = stream
        self.field_ut = float(field_ut)
        self.single = False
        self._input = bytearray()

    def boot(self) -> list[bytes]:
        return []  # the firmware prints nothing before its first frame

    def frame(self, t_device: float, sample: ImuSample) -> list[bytes]:
        if not (self.stream or self.single):
            return []
        self.single = False
        q = sample.device_q if sample.device_q is not None else rot.IDENTITY
        roll, pitch, yaw = np.rad2deg(rot.quat_to_euler(q))
        av = -np.asarray(sample.acc) * (self.counts_per_g / GRAVITY)
        gyr = sample.gyr if sample.gyr is not None else np.full(3, np.nan)  # (an attitude-only sample has none)

        def nums(values) -> bytes:
            return b",".join(b"%.2f" % v for v in values)

        if self.mode == "ypr":
            return [YPR + nums([yaw, pitch, roll])]
        if self.mode == "yprag":
            return [YPRAG + nums([yaw, pitch, roll, *av, *gyr])]
        mag = sample.mag if sample.mag is not None else np.full(3, np.nan)
        return [
            b"#A-C=" + nums(av),
            b"#M-C=" + nums(np.asarray(mag) / self.field_ut * MAG_CALIBRATED_FIELD),
            b"#G-C=" + nums(np.asarray(gyr) / self.gyro_gain),
        ]

    def command(self, data: bytes) -> list[bytes]:
        """Act on bytes the host sent (the firmware's command interface); returns the replies."""
        self._input += data
        replies = []
        buf = self._input
        while True:
            start = buf.find(b"#")
            if start < 0:
                buf.clear()
                break
            del buf[:start]
            if len(buf) < 2:
                break
            c = bytes(buf[1:2])
            if c == b"s":
                if len(buf) < 4:
                    break
                replies.append(SYNCH + bytes(buf[2:4]))
                del buf[:4]
            elif c == b"o":
                if len(buf) < 3:
                    break
                param = bytes(buf[2:3])
                if param == b"s":
                    if len(buf) < 5:
                        break
                    self.mode = "sensors"
                    del buf[:5]
                    continue
                if param == b"e":
                    if len(buf) < 4:
                        break
                    if buf[3:4] == b"c":
                        replies.append(AMG_ERR + b"0,0,0")
                    del buf[:4]
                    continue
                self.mode = {b"t": "ypr", b"x": "yprag"}.get(param, self.mode)
                if param in (b"0", b"1"):
                    self.stream = param == b"1"
                del buf[:3]
            elif c == b"f":
                self.single = True
                del buf[:2]
            else:
                del buf[:2]
        return replies
