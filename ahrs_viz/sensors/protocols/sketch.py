"""The MinIMU-9 sketch's reading of its sensors (seed section 6.2), both ways.

``Read_Gyro``: ``gyro = SENSOR_SIGN·(AN − AN_OFFSET)``, scaled by ``Gyro_Gain`` (°/s per count);
``Read_Accel``: ``accel = SENSOR_SIGN·(AN − AN_OFFSET)`` in counts of 1 g = ``GRAVITY``, and that
vector (the sketch's ``Accel_Vector``) is the *negative* of the specific force: a level board at rest
reads +GRAVITY on z; ``Read_Compass``: ``magnetom = SENSOR_SIGN·m`` in raw counts. The pololu and raw
decoders read with it, and their encoders (the fake device) write with its inverse.
"""

from __future__ import annotations

import numpy as np

from ...samples import GRAVITY
from ..profiles import DeviceProfile

DEG = np.pi / 180.0
SKETCH_GRAVITY = 256  # the sketch's GRAVITY, which setup() takes off the accelerometer's z offset


class SketchUnits:
    def __init__(self, profile: DeviceProfile | None = None) -> None:
        p = profile or DeviceProfile()
        s = np.asarray(p.sensor_sign, dtype=float)
        self.gyro_sign, self.accel_sign, self.mag_sign = s[0:3], s[3:6], s[6:9]
        self.gyro_gain = p.gyroscope.gain_dps * DEG  # rad/s per count
        self.counts_per_g = float(p.accelerometer.counts_per_g)
        m = p.magnetometer
        gz = m.gain_ut if m.gain_z_ut is None else m.gain_z_ut
        self.mag_gain = np.array([m.gain_ut, m.gain_ut, gz], dtype=float)  # µT per count, per axis
        self.offsets = np.array([*p.gyroscope.offset, *p.accelerometer.offset], dtype=float)  # AN_OFFSET[0..5]
        self.gyro_limit = p.gyroscope.range_dps / p.gyroscope.gain_dps  # counts at full scale
        self.accel_limit = p.accelerometer.range_g * self.counts_per_g

    def true_offsets(self, printed) -> np.ndarray:
        """The chip's zero offsets from the AN_OFFSET the sketch prints: setup() took
        ``GRAVITY·SENSOR_SIGN[5]`` off z with its GRAVITY of 256; the chip's 1 g is ``counts_per_g``."""
        off = np.array(printed, dtype=float)
        off[5] += (SKETCH_GRAVITY - self.counts_per_g) * self.accel_sign[2]
        return off

    # counts -> SI, body FRD
    def gyro(self, an, offset) -> np.ndarray:
        return self.gyro_sign * (np.asarray(an, dtype=float) - offset) * self.gyro_gain

    def accel_vector(self, an, offset) -> np.ndarray:
        """The sketch's Accel_Vector (gravity, counts)."""
        return self.accel_sign * (np.asarray(an, dtype=float) - offset)

    def accel(self, an, offset) -> np.ndarray:
        return -self.accel_vector(an, offset) * (GRAVITY / self.counts_per_g)

    def mag(self, m) -> np.ndarray:
        return self.mag_sign * np.asarray(m, dtype=float) * self.mag_gain

    # SI -> counts (what a board with these settings would send)
    def gyro_counts(self, gyr, offset) -> np.ndarray:
        c = np.clip(np.asarray(gyr) / self.gyro_gain, -self.gyro_limit, self.gyro_limit)
        return np.rint(self.gyro_sign * c + offset)

    def accel_counts(self, acc, offset) -> np.ndarray:
        v = np.clip(-np.asarray(acc) * (self.counts_per_g / GRAVITY), -self.accel_limit, self.accel_limit)
        return np.rint(self.accel_sign * v + offset)
