"""Device profiles: how to read a board (gains, axes, rates, calibration constants).

A profile is a YAML file. The shipped ones are ``configs/devices/<name>.yaml`` (``minimu9-v2``,
``minimu9-v3``, ``minimu9-v5``, ``razor``); a user's file (``--config FILE``) names the shipped
profile it starts from with ``base:`` and overlays its own keys. Every key is validated: an unknown
key, a wrong type or a value out of range names the file, the key and the value.

Units follow the boards' firmware, so the numbers can be copied from a sketch: gyro gains in °/s per
count, accelerometer counts per g, the magnetometer's min/max in raw counts on the chip's axes. The
decoders turn them into SI units in the body FRD frame (:mod:`ahrs_viz.sensors.protocols`); the
calibration stage (:class:`ahrs_viz.sensors.device.CalibrationStage`) applies the calibrations (the
``gyroscope``, ``accelerometer`` and ``magnetometer`` sections' calibration keys of
docs/calibration.md, else the magnetometer's min/max) and the mounting.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..config import ConfigError, from_dict, merge, read_yaml
from ..resources import data_dir
from ..rotation import axis_remap_matrix

PROFILE_DIR = "devices"  # under configs/
PROTOCOLS = ("pololu", "razor", "raw")
# The profile a protocol is read with when the user names none. The Pololu sketch uses the same
# gains (0.07 °/s, GRAVITY 256) on every MinIMU-9 version and calibrates the magnetometer on the
# board, so the seed's own board (v2) reads them all; the v2's accelerometer is really 250 counts per
# g, the v3's and v5's 256: --config minimu9-v3/v5 for those 2.4 %. A raw stream without a profile is SI.
DEFAULT_PROFILES = {"pololu": "minimu9-v2", "razor": "razor", "raw": None}
# The MinIMU-9 sketch's SENSOR_SIGN: x forward, y right, z down (its default).
SKETCH_SENSOR_SIGN = (1, 1, 1, -1, -1, -1, 1, 1, 1)

Vec3 = tuple[float, float, float]


def _num(default, lo=None, hi=None):
    return field(default=default, metadata={"range": (lo, hi)})


# The calibration keys (docs/calibration.md) share the sensors' sections; they are typed loosely here
# and checked by ahrs_viz.sensors.calibration.Calibration.from_profile, which also builds them.


@dataclass(frozen=True)
class GyroSpec:
    gain_dps: float = _num(0.07, 1e-9, 1e4)  # °/s per count (the sketch's Gyro_Gain)
    range_dps: float = _num(2000.0, 1.0, 1e5)  # full scale, °/s
    offset: Vec3 = (0.0, 0.0, 0.0)  # counts on the chip's axes (AN_OFFSET[0..2]) until the board says
    # calibration (body FRD, rad/s): ahrs-viz calibrate gyro
    bias: Any = None
    temp_coeff: Any = None
    temp_ref_c: Any = None
    rest_s: Any = None
    temp_span_c: Any = None


@dataclass(frozen=True)
class AccelSpec:
    counts_per_g: float = _num(256.0, 1e-6, 1e7)  # the sketch's GRAVITY
    range_g: float = _num(8.0, 0.1, 1000.0)  # full scale, g
    offset: Vec3 = (0.0, 0.0, 0.0)  # counts on the chip's axes (AN_OFFSET[3..5]) until the board says
    # calibration (body FRD, m/s²): ahrs-viz calibrate accel
    bias: Any = None
    scale: Any = None
    residual: Any = None
    poses: Any = None


@dataclass(frozen=True)
class MagSpec:
    gain_ut: float = _num(0.1, 1e-9, 1e6)  # µT per count (raw counts only; x and y, and z unless gain_z_ut)
    gain_z_ut: float | None = _num(None, 1e-9, 1e6)  # µT per count on z where the chip's z gain differs
    min: Vec3 | None = None  # M_X_MIN, M_Y_MIN, M_Z_MIN: raw counts on the chip's axes
    max: Vec3 | None = None  # M_X_MAX, M_Y_MAX, M_Z_MAX
    # calibration (body FRD, the decoder's units): m <- soft_iron @ (m - hard_iron); ahrs-viz calibrate mag.
    # Where given it replaces min/max.
    hard_iron: Any = None
    soft_iron: Any = None
    field: Any = None
    residual: Any = None
    coverage: Any = None
    method: Any = None
    samples: Any = None


@dataclass(frozen=True)
class RazorSpec:
    commands: tuple[str, ...] = ()  # sent after connecting, e.g. ["#ox", "#o1"]
    command_delay_s: float = _num(1.0, 0.0, 30.0)  # wait after opening (the board resets) before sending


@dataclass(frozen=True)
class DeviceProfile:
    name: str = "custom"
    description: str = ""
    base: str | None = None  # the shipped profile a user's file overlays
    protocol: str = field(default="pololu", metadata={"choices": PROTOCOLS})  # what the board usually speaks
    baud: int = _num(115200, 300, 4_000_000)
    rate_hz: float = _num(50.0, 0.1, 10000.0)  # nominal output rate
    units: str = field(default="counts", metadata={"choices": ("counts", "si")})  # of $RAW values
    sensor_sign: tuple[int, ...] = SKETCH_SENSOR_SIGN  # gyro x,y,z, accel x,y,z, mag x,y,z: 1 or -1
    mounting: str = "+x+y+z"  # the board in the vehicle: body FRD axis <- signed board axis
    gyroscope: GyroSpec = field(default_factory=GyroSpec)
    accelerometer: AccelSpec = field(default_factory=AccelSpec)
    magnetometer: MagSpec = field(default_factory=MagSpec)
    razor: RazorSpec = field(default_factory=RazorSpec)

    def to_dict(self) -> dict:
        """Plain data (lists, numbers, text; keys without a value left out), as a recording stores it."""
        return _drop_none(dataclasses.asdict(self))

    def gyro_limit_dps(self) -> float:
        """Where this device's decoded gyro reading clips, °/s: the full scale ``range_dps`` less the
        largest zero offset the decoder and the calibration take off (a reading at the limit comes
        out that much short of the full scale on one side). The default filter's ``gyro_range``."""
        g = self.gyroscope
        off = max(abs(float(c)) for c in g.offset) * g.gain_dps
        bias = 0.0
        if isinstance(g.bias, (list, tuple)) and all(isinstance(b, (int, float)) for b in g.bias):
            bias = math.degrees(max((abs(float(b)) for b in g.bias), default=0.0))  # (rad/s)
        return max(g.range_dps - off - bias, 0.0)

    def calibration(self):
        """Its calibration keys as a :class:`ahrs_viz.sensors.calibration.Calibration`."""
        from .calibration import Calibration

        return Calibration.from_profile(self.to_dict(), self.name)


def _drop_none(d: dict) -> dict:
    return {k: _drop_none(v) if isinstance(v, dict) else v for k, v in d.items() if v is not None}


def _check(p: DeviceProfile, source: str) -> DeviceProfile:
    """The rules a field's type cannot say; errors name the file, key and value."""
    if len(p.sensor_sign) != 9:
        raise ConfigError(
            f"{source}: sensor_sign: expected 9 values (gyro, accel, mag x/y/z), "
            f"found {len(p.sensor_sign)} ({list(p.sensor_sign)!r})"
        )
    for i, s in enumerate(p.sensor_sign):
        if s not in (1, -1):
            raise ConfigError(f"{source}: sensor_sign[{i}]: {s!r} is not 1 or -1")
    try:
        axis_remap_matrix(p.mounting)
    except ValueError as e:
        raise ConfigError(f"{source}: mounting: {e}") from None
    m = p.magnetometer
    if (m.min is None) != (m.max is None):
        raise ConfigError(f"{source}: magnetometer: give both min and max, or neither (min {m.min!r}, max {m.max!r})")
    if m.min is not None and m.max is not None:  # (both or neither, checked above)
        for i, (lo, hi) in enumerate(zip(m.min, m.max, strict=True)):
            if not lo < hi:
                raise ConfigError(f"{source}: magnetometer.max[{i}]: {hi!r} is not above min[{i}] {lo!r}")
    for cmd in p.razor.commands:
        if not cmd.isascii() or not cmd.startswith("#"):
            raise ConfigError(f"{source}: razor.commands: {cmd!r} is not a Razor command (ASCII, starting with #)")
    return p


def profile_from_dict(data: dict, source: str = "<profile>") -> DeviceProfile:
    """A validated profile from plain data (a parsed YAML file or a recording's ``profile_data``)."""
    from .calibration import Calibration, CalibrationError

    profile = _check(from_dict(DeviceProfile, data, source), source)
    try:
        Calibration.from_profile(data, source)  # the calibration keys, refused here naming file, key, value
    except CalibrationError as e:
        raise ConfigError(str(e)) from None
    return profile


def profile_dir() -> Path:
    return data_dir("configs") / PROFILE_DIR


def shipped_names() -> list[str]:
    """Names of the shipped profiles."""
    return sorted(p.stem for p in profile_dir().glob("*.yaml"))


def shipped_profile(name: str) -> DeviceProfile:
    path = profile_dir() / f"{name}.yaml"
    if not path.is_file():
        raise ConfigError(f"no device profile {name!r} (shipped: {', '.join(shipped_names())}; or give a YAML file)")
    return profile_from_dict(read_yaml(path), str(path))


def load_profile(spec: str | Path) -> DeviceProfile:
    """A shipped profile by name, or a YAML file (overlaying the shipped profile its ``base:`` names)."""
    path = Path(spec)
    if not path.is_file() and not str(spec).endswith((".yaml", ".yml")) and "/" not in str(spec):
        return shipped_profile(str(spec))
    data = read_yaml(path)
    base = data.get("base")
    if base is not None:
        if not isinstance(base, str) or base not in shipped_names():
            raise ConfigError(f"{path}: base: {base!r} is not a shipped profile (known: {', '.join(shipped_names())})")
        data = merge(shipped_profile(base).to_dict(), data)
    return profile_from_dict(data, str(path))


def default_profile(protocol: str) -> DeviceProfile | None:
    """The profile ``protocol`` is read with when the user gives none (None: the raw protocol's SI)."""
    name = DEFAULT_PROFILES.get(protocol)
    return None if name is None else shipped_profile(name)
