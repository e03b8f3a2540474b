"""Maneuvers: YAML scripts of segments, flown by a simple autopilot through the rigid-body equations.

A maneuver file (``configs/maneuvers/NAME.yaml``) names a vehicle, where it starts, its environment
and a list of segments, each a one-key mapping, flown in order and then again from the top::

    description: level flight, then a loop
    vehicle: aircraft            # or board; or a mapping with kind, mass_kg, ix_kgm2, ...
    start: {speed_mps: 50, altitude_m: 300, heading_deg: 0}
    segments:
      - level: {duration_s: 5}
      - loop: {radius_m: 120}
      - include: turn            # the segments of another maneuver

No aerodynamic tables: the autopilot commands body rates (directly, or from bank, pitch and
altitude targets, with the yaw rate of a coordinated turn) and a speed, and produces the moments
(eqs. 2.15-2.18) and forces (eq. 2.12) that make the body follow them, with the aircraft flying at
zero angle of attack and sideslip (its velocity along the nose). A board is held by a hand: its
position and attitude follow targets. Everything the sensors see comes from the motion this
produces, integrated in :mod:`ahrs_viz.sim.dynamics`.
"""

from __future__ import annotations

import datetime
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import ClassVar, cast

from ..config import ConfigError, from_dict, read_yaml
from ..earth import Location
from ..errors import UserError
from ..resources import data_dir
from ..samples import GRAVITY
from .dynamics import RigidBody, dcm, earth_field_ned, euler, moments_for

MANEUVER_DIR = "maneuvers"

# The autopilot's gains: how quickly the body follows its commands.
TAU_RATE = 0.25  # s: body rates follow their command with this time constant
K_ROLL, MAX_ROLL_RATE = 1.5, math.radians(60.0)  # 1/s on the bank error; rad/s
K_PITCH, MAX_PITCH_RATE = 1.0, math.radians(20.0)  # 1/s on the pitch error; rad/s
K_ALTITUDE, MAX_HOLD_PITCH = 0.25, math.radians(10.0)  # 1/s: climb rate per m of altitude error; rad
MAX_PULL_RATE = 1.0  # rad/s: the most pitch rate the bank/pitch autopilot asks for
K_SPEED, MAX_ACCEL = 0.5, 3.0  # 1/s on the speed error; m/s²
K_SLIP = 2.0  # 1/s: damps any sideslip or vertical velocity in body axes (numerical drift only)
K_ATTITUDE, MAX_ATTITUDE_RATE = 3.0, 2.0  # 1/s on the attitude error (rotation vector); rad/s
K_POSITION, K_VELOCITY = 16.0, 8.0  # the hand holding a board: 1/s², 1/s (critically damped, 4 rad/s)

Vec = tuple[float, float, float]
Quat = tuple[float, float, float, float]


# --------------------------------------------------------------------------- the file's records


# An illustrative light aerobatic aircraft. The inertia only sets the moments reported (the
# autopilot supplies whatever the motion takes); I_xz is not zero because an aircraft's principal
# axes are tilted from its body axes in the plane of symmetry.
AIRCRAFT = {"mass_kg": 750.0, "ix_kgm2": 1100.0, "iy_kgm2": 1400.0, "iz_kgm2": 2300.0, "ixz_kgm2": 60.0}
# A MinIMU-9-sized board (about 40 × 20 × 3 mm, 20 g, uniform).
BOARD = {"mass_kg": 0.02, "ix_kgm2": 0.7e-6, "iy_kgm2": 2.7e-6, "iz_kgm2": 3.3e-6, "ixz_kgm2": 0.0}
START = {"aircraft": {"speed_mps": 50.0, "altitude_m": 300.0}, "board": {"speed_mps": 0.0, "altitude_m": 0.75}}


@dataclass(frozen=True)
class Vehicle:
    kind: str = field(default="aircraft", metadata={"choices": ("aircraft", "board")})
    mass_kg: float | None = field(default=None, metadata={"range": (1e-6, None)})
    ix_kgm2: float | None = field(default=None, metadata={"range": (1e-12, None)})
    iy_kgm2: float | None = field(default=None, metadata={"range": (1e-12, None)})
    iz_kgm2: float | None = field(default=None, metadata={"range": (1e-12, None)})
    ixz_kgm2: float | None = None
    imu_position_m: tuple[float, float, float] = (0.0, 0.0, 0.0)  # IMU from the centre of gravity, body FRD

    def body(self) -> RigidBody:
        d = AIRCRAFT if self.kind == "aircraft" else BOARD
        v = {k: d[k] if getattr(self, k) is None else getattr(self, k) for k in d}
        return RigidBody(
            v["mass_kg"],
            v["ix_kgm2"],
            v["iy_kgm2"],
            v["iz_kgm2"],
            v["ixz_kgm2"],
            imu_position=cast(Vec, tuple(float(c) for c in self.imu_position_m)),
        )


@dataclass(frozen=True)
class Start:
    speed_mps: float | None = field(default=None, metadata={"range": (0.0, 400.0)})  # aircraft: 50
    altitude_m: float | None = field(default=None, metadata={"range": (-500.0, 20000.0)})  # 300; a board 0.75
    heading_deg: float = field(default=0.0, metadata={"range": (-360.0, 360.0)})
    roll_deg: float = field(default=0.0, metadata={"range": (-180.0, 180.0)})
    pitch_deg: float = field(default=0.0, metadata={"range": (-90.0, 90.0)})
    north_m: float = 0.0
    east_m: float = 0.0


@dataclass(frozen=True)
class Environment:
    """Where the flight is. The default is Athens, Greece (37.98° N, 23.73° E, sea level): the
    World Magnetic Model WMM2025 gives 46.50 µT, inclination 54.91°, declination 5.11° E at 2026.0.

    ``wmm`` (``lat_deg``, ``lon_deg``, ``alt_m``, ``date``) takes the field from the World Magnetic
    Model at that place instead (:mod:`ahrs_viz.earth`; give a date for a repeatable run).

    ``north`` says which north the earth frame's x axis (and so ``ref_q`` and every heading) points
    to: ``magnetic`` (the default), as every magnetometer-referenced filter reports its heading, or
    ``geographic``, where the field is turned by the declination and such a filter is off by it.
    """

    field_ut: float = field(default=46.50, metadata={"range": (0.0, 1000.0)})
    inclination_deg: float = field(default=54.91, metadata={"range": (-90.0, 90.0)})
    declination_deg: float = field(default=5.11, metadata={"range": (-180.0, 180.0)})
    air_c: float = field(default=20.0, metadata={"range": (-90.0, 60.0)})  # air temperature at altitude 0
    lapse_c_per_km: float = field(default=6.5, metadata={"range": (-20.0, 20.0)})  # the ISA lapse rate
    location: str | None = None  # what to call the place (default: Athens, or the wmm coordinates)
    north: str = field(default="magnetic", metadata={"choices": ("magnetic", "geographic")})
    wmm: Location | None = None

    @property
    def place(self) -> str:
        if self.location is not None:
            return self.location
        if self.wmm is None:
            return "Athens, Greece (37.98 N, 23.73 E), WMM2025 at 2026.0"
        w = self.wmm
        return f"{w.lat_deg:g} N, {w.lon_deg:g} E, {w.alt_m:g} m, World Magnetic Model on {w.date or 'the day it ran'}"

    def field(self) -> tuple[float, float, float]:
        """Magnitude (µT), inclination and declination (degrees) of the earth's field."""
        if self.wmm is None:
            return self.field_ut, self.inclination_deg, self.declination_deg
        m = self.wmm.magnetic_field()
        return m.total_uT, m.inclination_deg, m.declination_deg

    @property
    def field_ned(self) -> Vec:
        """The earth's field (µT) in the earth frame."""
        magnitude, inclination, declination = self.field()
        return earth_field_ned(magnitude, inclination, declination if self.north == "geographic" else 0.0)


# --------------------------------------------------------------------------- segments


def _dur(default):
    return field(default=default, metadata={"range": (0.01, 1e6)})


@dataclass(frozen=True)
class Level:
    """Wings level, holding the altitude it started at (or ``altitude_m``)."""

    kind: ClassVar[str] = "level"
    vehicles: ClassVar[tuple] = ("aircraft",)
    duration_s: float = _dur(10.0)
    speed_mps: float | None = field(default=None, metadata={"range": (1.0, 400.0)})
    altitude_m: float | None = None

    def leg(self, pilot: Pilot, t: float, x: Sequence[float]) -> _Leg:
        return _Flight(pilot, t, x, self.duration_s, bank=0.0, altitude=self.altitude_m)


@dataclass(frozen=True)
class Turn:
    """A coordinated turn at constant altitude: bank (positive: right) until the heading has
    changed by ``heading_change_deg`` (or for ``duration_s``)."""

    kind: ClassVar[str] = "turn"
    vehicles: ClassVar[tuple] = ("aircraft",)
    bank_deg: float = field(default=30.0, metadata={"range": (-75.0, 75.0)})
    heading_change_deg: float = field(default=360.0, metadata={"range": (1.0, 36000.0)})
    duration_s: float | None = field(default=None, metadata={"range": (0.01, 1e6)})
    speed_mps: float | None = field(default=None, metadata={"range": (1.0, 400.0)})

    def leg(self, pilot: Pilot, t: float, x: Sequence[float]) -> _Leg:
        heading = None if self.duration_s is not None else math.radians(self.heading_change_deg)
        return _Flight(pilot, t, x, self.duration_s, bank=math.radians(self.bank_deg), heading_change=heading)


@dataclass(frozen=True)
class Climb:
    """Wings level at a flight-path angle (the pitch: no angle of attack) for ``duration_s``."""

    kind: ClassVar[str] = "climb"
    vehicles: ClassVar[tuple] = ("aircraft",)
    angle_deg: float = field(default=10.0, metadata={"range": (-60.0, 60.0)})
    duration_s: float = _dur(20.0)
    speed_mps: float | None = field(default=None, metadata={"range": (1.0, 400.0)})

    sign: ClassVar[float] = 1.0

    def leg(self, pilot: Pilot, t: float, x: Sequence[float]) -> _Leg:
        return _Flight(pilot, t, x, self.duration_s, bank=0.0, pitch=self.sign * math.radians(self.angle_deg))


@dataclass(frozen=True)
class Descend(Climb):
    """A climb downwards: ``angle_deg`` below the horizon."""

    kind: ClassVar[str] = "descend"
    angle_deg: float = field(default=5.0, metadata={"range": (0.0, 60.0)})
    sign: ClassVar[float] = -1.0


@dataclass(frozen=True)
class Loop:
    """An inside loop: a constant pitch rate ``speed / radius`` for ``turns`` full turns; the pitch
    passes +90° and −90° (gimbal lock for Euler angles, nothing for the quaternion)."""

    kind: ClassVar[str] = "loop"
    vehicles: ClassVar[tuple] = ("aircraft",)
    radius_m: float = field(default=120.0, metadata={"range": (1.0, 1e5)})
    turns: float = field(default=1.0, metadata={"range": (0.01, 100.0)})

    def leg(self, pilot: Pilot, t: float, x: Sequence[float]) -> _Leg:
        rate = max(pilot.speed_target, 1.0) / self.radius_m
        return _Rates(pilot, t, x, self.turns * 2.0 * math.pi / rate, (0.0, rate, 0.0))


@dataclass(frozen=True)
class Roll:
    """An aileron roll: a constant roll rate (positive: right wing down) for ``turns`` full turns."""

    kind: ClassVar[str] = "roll"
    vehicles: ClassVar[tuple] = ("aircraft",)
    rate_dps: float = field(default=90.0, metadata={"range": (-1000.0, 1000.0)})
    turns: float = field(default=1.0, metadata={"range": (0.01, 100.0)})

    def __post_init__(self):
        if abs(self.rate_dps) < 1.0:
            raise ValueError(f"rate_dps {self.rate_dps!r}: at least 1 °/s either way")

    def leg(self, pilot: Pilot, t: float, x: Sequence[float]) -> _Leg:
        return _Rates(pilot, t, x, self.turns * 360.0 / abs(self.rate_dps), (math.radians(self.rate_dps), 0.0, 0.0))


@dataclass(frozen=True)
class Rates:
    """Scripted body rates (p, q, r) for ``duration_s``."""

    kind: ClassVar[str] = "rates"
    vehicles: ClassVar[tuple] = ("aircraft", "board")
    p_dps: float = 0.0
    q_dps: float = 0.0
    r_dps: float = 0.0
    duration_s: float = _dur(5.0)

    def leg(self, pilot: Pilot, t: float, x: Sequence[float]) -> _Leg:
        w = (math.radians(self.p_dps), math.radians(self.q_dps), math.radians(self.r_dps))
        return _Rates(pilot, t, x, self.duration_s, w)


@dataclass(frozen=True)
class Attitude:
    """Turn to an attitude (ZYX Euler angles) and hold it for ``duration_s``."""

    kind: ClassVar[str] = "attitude"
    vehicles: ClassVar[tuple] = ("aircraft", "board")
    roll_deg: float = 0.0
    pitch_deg: float = field(default=0.0, metadata={"range": (-90.0, 90.0)})
    yaw_deg: float = 0.0
    duration_s: float = _dur(5.0)

    def leg(self, pilot: Pilot, t: float, x: Sequence[float]) -> _Leg:
        q = euler_to_quat(math.radians(self.roll_deg), math.radians(self.pitch_deg), math.radians(self.yaw_deg))
        return _Attitude(pilot, t, x, self.duration_s, q)


@dataclass(frozen=True)
class Still:
    """A board at rest where it is."""

    kind: ClassVar[str] = "still"
    vehicles: ClassVar[tuple] = ("board",)
    duration_s: float = _dur(10.0)

    def leg(self, pilot: Pilot, t: float, x: Sequence[float]) -> _Leg:
        leg = _Attitude(pilot, t, x, self.duration_s, (x[6], x[7], x[8], x[9]))
        leg.time_invariant = True
        return leg


@dataclass(frozen=True)
class Desk:
    """A board in the hand above a desk: smooth random tilts (±``tilt_deg``), turns (±``yaw_deg``)
    and moves (±``move_m``, lifted up to ``move_m``), starting and ending where it was."""

    kind: ClassVar[str] = "desk"
    vehicles: ClassVar[tuple] = ("board",)
    duration_s: float = _dur(60.0)
    tilt_deg: float = field(default=10.0, metadata={"range": (0.0, 60.0)})
    yaw_deg: float = field(default=20.0, metadata={"range": (0.0, 180.0)})
    move_m: float = field(default=0.05, metadata={"range": (0.0, 1.0)})
    slowest_hz: float = field(default=0.05, metadata={"range": (0.001, 10.0)})
    fastest_hz: float = field(default=0.4, metadata={"range": (0.001, 10.0)})

    def __post_init__(self):
        if self.fastest_hz < self.slowest_hz:
            raise ValueError(f"fastest_hz {self.fastest_hz} is below slowest_hz {self.slowest_hz}")

    def leg(self, pilot: Pilot, t: float, x: Sequence[float]) -> _Leg:
        return _Desk(pilot, t, x, self)


Segment = Level | Turn | Climb | Descend | Loop | Roll | Rates | Attitude | Still | Desk
SEGMENTS: dict[str, type[Segment]] = {
    c.kind: c for c in (Level, Turn, Climb, Descend, Loop, Roll, Rates, Attitude, Still, Desk)
}


@dataclass(frozen=True)
class Maneuver:
    name: str
    description: str
    vehicle: Vehicle
    start: Start
    environment: Environment
    segments: tuple
    path: str = ""


# --------------------------------------------------------------------------- loading


def maneuver_names() -> list[str]:
    """The shipped maneuvers (the YAML files under configs/maneuvers/)."""
    return sorted(p.stem for p in (data_dir("configs") / MANEUVER_DIR).glob("*.yaml"))


def maneuver_path(name: str, base: Path | None = None) -> Path:
    """The file of maneuver ``name``: a path to a YAML file, or a shipped name."""
    p = Path(name)
    if p.suffix in (".yaml", ".yml"):
        if not p.is_absolute() and base is not None and (base / p).exists():
            return base / p
        if not p.exists():
            raise UserError(f"{name}: no such maneuver file")
        return p
    shipped = data_dir("configs") / MANEUVER_DIR / f"{name}.yaml"
    if not shipped.exists():
        raise UserError(f"unknown maneuver {name!r} (known: {', '.join(maneuver_names())}; or a YAML file)")
    return shipped


def load_maneuver(name: Maneuver | str | Path) -> Maneuver:
    """A maneuver by name or path, its includes resolved (a Maneuver passes through)."""
    if isinstance(name, Maneuver):
        return name
    return _load(maneuver_path(str(name)), ())


TOP_KEYS = ("description", "vehicle", "start", "environment", "segments")


def _load(path: Path, stack: tuple) -> Maneuver:
    src = str(path)
    if path.resolve() in stack:
        raise ConfigError(f"{src}: includes itself (through {' -> '.join(p.name for p in stack)})")
    data = read_yaml(path)
    for k in data:
        if k not in TOP_KEYS:
            raise ConfigError(f"{src}: {k}: unknown key (value {data[k]!r}); known keys: {', '.join(TOP_KEYS)}")
    v = data.get("vehicle", "aircraft")
    vehicle = from_dict(Vehicle, {"kind": v} if isinstance(v, str) else v, src, "vehicle.")
    start = from_dict(Start, data.get("start") or {}, src, "start.")
    env_data = data.get("environment") or {}
    wmm = env_data.get("wmm") if isinstance(env_data, dict) else None
    if isinstance(wmm, dict) and isinstance(wmm.get("date"), datetime.date):
        env_data = {**env_data, "wmm": {**wmm, "date": wmm["date"].isoformat()}}  # YAML reads 2026-01-01 as a date
    env = from_dict(Environment, env_data, src, "environment.")
    if env.wmm is not None:
        try:
            env.field()  # an unknown place or date is the file's error, now
        except UserError as e:
            raise ConfigError(f"{src}: environment.wmm: {e}") from None
    items = data.get("segments")
    if not isinstance(items, list) or not items:
        raise ConfigError(
            f"{src}: segments: expected a list of segments such as '- level: {{duration_s: 5}}', found {items!r}"
        )
    segments: list[Segment] = []
    for i, item in enumerate(items):
        where = f"segments[{i}]"
        if isinstance(item, str):
            item = {item: None}
        if not isinstance(item, dict) or len(item) != 1:
            raise ConfigError(
                f"{src}: {where}: expected one segment such as 'level: {{duration_s: 5}}', found {item!r}"
            )
        ((kind, params),) = item.items()
        if kind == "include":
            if not isinstance(params, str):
                raise ConfigError(f"{src}: {where}.include: expected a maneuver name or file, found {params!r}")
            try:
                inner = _load(maneuver_path(params, path.parent), stack + (path.resolve(),))
            except ConfigError:
                raise
            except UserError as e:
                raise ConfigError(f"{src}: {where}.include: {e}") from None
            if inner.vehicle.kind != vehicle.kind:
                raise ConfigError(
                    f"{src}: {where}.include: {params!r} is for a {inner.vehicle.kind}, "
                    f"this maneuver for a {vehicle.kind}"
                )
            segments.extend(inner.segments)
            continue
        cls = SEGMENTS.get(kind)
        if cls is None:
            raise ConfigError(f"{src}: {where}: unknown segment {kind!r} (known: {', '.join(SEGMENTS)}, include)")
        seg = from_dict(cls, params or {}, src, f"{where}.{kind}.")
        if vehicle.kind not in cls.vehicles:
            raise ConfigError(
                f"{src}: {where}: a {kind!r} segment is for {' or '.join(cls.vehicles)}, not a {vehicle.kind}"
            )
        segments.append(seg)
    desc = data.get("description", "")
    if not isinstance(desc, str):
        raise ConfigError(f"{src}: description: expected text, found {desc!r}")
    return Maneuver(path.stem, desc, vehicle, start, env, tuple(segments), src)


def describe_segment(seg: Segment) -> str:
    vals = ", ".join(f"{f.name}={getattr(seg, f.name)}" for f in fields(seg) if getattr(seg, f.name) is not None)
    return f"{seg.kind}({vals})"


# --------------------------------------------------------------------------- small quaternion helpers


def quat_mul(a: Sequence[float], b: Sequence[float]) -> Quat:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def euler_to_quat(roll: float, pitch: float, yaw: float) -> Quat:
    """As rotation.euler_to_quat, for one attitude in plain floats."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def rotation_vector_to(x: Sequence[float], target: Sequence[float]) -> Vec:
    """Rotation vector (body axes) that takes the state's attitude onto ``target``."""
    w, a, b, c = quat_mul((x[6], -x[7], -x[8], -x[9]), target)
    if w < 0:
        w, a, b, c = -w, -a, -b, -c
    s = math.sqrt(a * a + b * b + c * c)
    if s < 1e-12:
        return (2.0 * a, 2.0 * b, 2.0 * c)
    k = 2.0 * math.atan2(s, w) / s
    return (k * a, k * b, k * c)


def _clamp(v, lim):
    return max(-lim, min(lim, v))


def _wrap(a):
    return (a + math.pi) % (2.0 * math.pi) - math.pi


# --------------------------------------------------------------------------- legs: segments being flown


class _Leg:
    time_invariant = False  # True: the commands do not depend on time (a resting board stays put)

    def __init__(self, pilot, t0, x, duration) -> None:
        self.pilot = pilot
        self.t0 = t0
        self.duration = duration
        self.p0 = (x[0], x[1], x[2])

    def rates(self, t: float, x: Sequence[float]) -> Vec:
        raise NotImplementedError

    def position(self, t: float) -> Vec:
        """Where the hand holds a board (NED)."""
        return self.p0

    def update(self, t: float, x: Sequence[float]) -> None:
        """Bookkeeping after each sample."""

    def done(self, t: float) -> bool:
        return self.duration is not None and t - self.t0 >= self.duration - 1e-9


class _Flight(_Leg):
    """Bank and pitch targets (pitch None: hold the altitude), coordinated: the yaw rate is the one
    that leaves no side force, ``r = g sin φ cos θ / U``."""

    def __init__(self, pilot, t0, x, duration, bank, pitch=None, altitude=None, heading_change=None):
        super().__init__(pilot, t0, x, duration)
        self.bank = bank
        self.pitch = pitch
        self.altitude = -x[2] if altitude is None else altitude
        self.heading_change = heading_change
        self.turned = 0.0
        self.heading = euler(x)[2]
        self.heading_rate = 0.0

    def rates(self, t: float, x: Sequence[float]) -> Vec:
        phi, theta, _ = euler(x)
        u = max(x[3], 1.0)
        if self.pitch is None:
            target = math.atan(K_ALTITUDE * (self.altitude + x[2]) / u)
            target = _clamp(target, MAX_HOLD_PITCH)
        else:
            target = self.pitch
        dphi = _clamp(K_ROLL * _wrap(self.bank - phi), MAX_ROLL_RATE)
        dtheta = _clamp(K_PITCH * (target - theta), MAX_PITCH_RATE)
        sphi, cphi = math.sin(phi), math.cos(phi)
        r = GRAVITY * sphi * math.cos(theta) / u
        c = cphi if abs(cphi) > 0.2 else math.copysign(0.2, cphi)
        q = _clamp((dtheta + r * sphi) / c, MAX_PULL_RATE)  # θ̇ = q cos φ − r sin φ (eq. 2.22)
        p = dphi - (q * sphi + r * cphi) * math.tan(theta)  # φ̇ = p + (q sin φ + r cos φ) tan θ
        return (p, q, r)

    def update(self, t: float, x: Sequence[float]) -> None:
        if self.heading_change is None:
            return
        psi = euler(x)[2]
        self.turned += _wrap(psi - self.heading)
        self.heading = psi
        phi, theta, _ = euler(x)
        self.heading_rate = (x[11] * math.sin(phi) + x[12] * math.cos(phi)) / max(math.cos(theta), 0.1)

    def done(self, t: float) -> bool:
        if self.heading_change is None:
            return super().done(t)
        # Roll out early by the heading the roll-out itself still turns (about ψ̇ / K_ROLL).
        return abs(self.turned) + abs(self.heading_rate) / K_ROLL >= self.heading_change


class _Rates(_Leg):
    def __init__(self, pilot, t0, x, duration, omega) -> None:
        super().__init__(pilot, t0, x, duration)
        self.omega = tuple(omega)

    def rates(self, t: float, x: Sequence[float]) -> Vec:
        return self.omega


class _Attitude(_Leg):
    def __init__(self, pilot, t0, x, duration, target) -> None:
        super().__init__(pilot, t0, x, duration)
        self.q_target = target

    def target(self, t: float) -> Quat:
        return self.q_target

    def rates(self, t: float, x: Sequence[float]) -> Vec:
        e = rotation_vector_to(x, self.target(t))
        w = (K_ATTITUDE * e[0], K_ATTITUDE * e[1], K_ATTITUDE * e[2])
        n = math.sqrt(w[0] ** 2 + w[1] ** 2 + w[2] ** 2)
        if n <= MAX_ATTITUDE_RATE:
            return w
        return (w[0] * MAX_ATTITUDE_RATE / n, w[1] * MAX_ATTITUDE_RATE / n, w[2] * MAX_ATTITUDE_RATE / n)


class _Desk(_Attitude):
    CHANNELS = 6  # roll, pitch, yaw, north, east, up
    TERMS = 3  # sinusoids per channel
    RAMP_S = 2.0  # the motion fades in and out over this long

    def __init__(self, pilot, t0, x, seg: Desk) -> None:
        super().__init__(pilot, t0, x, seg.duration_s, (x[6], x[7], x[8], x[9]))
        rng = pilot.rng
        shape = (self.CHANNELS, self.TERMS)
        freq = rng.uniform(seg.slowest_hz, seg.fastest_hz, shape)
        phase = rng.uniform(0.0, 2.0 * math.pi, shape)
        amp = rng.uniform(0.5, 1.0, shape)
        amp = amp / amp.sum(axis=1, keepdims=True)
        self.terms = [
            list(zip((2 * math.pi * freq[k]).tolist(), phase[k].tolist(), amp[k].tolist(), strict=True))
            for k in range(self.CHANNELS)
        ]
        self.base = euler(x)
        self.tilt = math.radians(seg.tilt_deg)
        self.yaw = math.radians(seg.yaw_deg)
        self.move = seg.move_m
        self._memo: tuple[float | None, list[float] | None] = (None, None)

    def _signals(self, t):
        if t == self._memo[0]:
            return self._memo[1]  # target() and position() ask for the same instant
        tau = t - self.t0
        ramp = min(1.0, max(0.0, min(tau, self.duration - tau) / self.RAMP_S))
        env = ramp * ramp * (3.0 - 2.0 * ramp)  # smoothstep: no jump in the targets
        out = [env * sum(a * math.sin(w * tau + ph) for w, ph, a in terms) for terms in self.terms]
        self._memo = (t, out)
        return out

    def target(self, t: float) -> Quat:
        s = self._signals(t)
        r0, p0, y0 = self.base
        return euler_to_quat(r0 + self.tilt * s[0], p0 + self.tilt * s[1], y0 + self.yaw * s[2])

    def position(self, t: float) -> Vec:
        s = self._signals(t)
        lift = 0.5 * (abs(s[5]) + s[5])  # only up from the desk
        return (self.p0[0] + self.move * s[3], self.p0[1] + self.move * s[4], self.p0[2] - self.move * lift)


# --------------------------------------------------------------------------- the pilot


class Pilot:
    """Flies a maneuver's segments in order, again and again; gives the forces and moments."""

    def __init__(self, maneuver: Maneuver, rng) -> None:
        self.maneuver = maneuver
        self.body = maneuver.vehicle.body()
        self.j_inv = self.body.tensor_inverse
        self.aircraft = maneuver.vehicle.kind == "aircraft"
        self.rng = rng
        self.index = -1
        self.passes = 0
        self.leg: _Leg | None = None
        st = maneuver.start
        defaults = START[maneuver.vehicle.kind]
        self.speed_target = defaults["speed_mps"] if st.speed_mps is None else st.speed_mps
        if self.aircraft and self.speed_target < 1.0:
            raise UserError(f"{maneuver.path}: start.speed_mps: an aircraft needs at least 1 m/s")

    def initial_state(self) -> list[float]:
        st = self.maneuver.start
        defaults = START[self.maneuver.vehicle.kind]
        alt = defaults["altitude_m"] if st.altitude_m is None else st.altitude_m
        q = euler_to_quat(math.radians(st.roll_deg), math.radians(st.pitch_deg), math.radians(st.heading_deg))
        u = self.speed_target if self.aircraft else 0.0
        return [st.north_m, st.east_m, -alt, u, 0.0, 0.0, *q, 0.0, 0.0, 0.0]

    def begin(self, t: float, x: Sequence[float]) -> None:
        self._enter(0, t, x)

    def _enter(self, index: int, t: float, x) -> None:
        self.index = index
        seg = self.maneuver.segments[index]
        speed = getattr(seg, "speed_mps", None)
        if speed is not None:
            self.speed_target = speed
        self.leg = seg.leg(self, t, x)

    def advance(self, t: float, x: Sequence[float]) -> bool:
        """After a sample at ``t``: move to the next segment when this one is done. True when a
        pass through the whole list has just ended."""
        assert self.leg is not None, "begin() first"
        self.leg.update(t, x)
        if not self.leg.done(t):
            return False
        nxt = self.index + 1
        ended = nxt == len(self.maneuver.segments)
        if ended:
            self.passes += 1
            nxt = 0
        self._enter(nxt, t, x)
        return ended

    @property
    def segment(self) -> Segment:
        return self.maneuver.segments[self.index]

    def command(self, t: float, x: Sequence[float]) -> tuple[Vec, Vec, Vec]:
        """Total force (N, body, gravity included), moment (N·m) and the angular acceleration."""
        assert self.leg is not None, "begin() first"
        wc = self.leg.rates(t, x)
        p, q, r = x[10], x[11], x[12]
        wdot = ((wc[0] - p) / TAU_RATE, (wc[1] - q) / TAU_RATE, (wc[2] - r) / TAU_RATE)
        moment = moments_for(self.body, (p, q, r), wdot)
        m = self.body.mass
        u, v, w = x[3], x[4], x[5]
        if self.aircraft:
            # V̇ = F/m − ω × V (eq. 2.12): this force keeps the velocity along the nose at the speed asked.
            ax = _clamp(K_SPEED * (self.speed_target - u), MAX_ACCEL)
            force = (m * (ax + q * w - r * v), m * (r * u - p * w - K_SLIP * v), m * (p * v - q * u - K_SLIP * w))
        else:
            R = dcm(x[6], x[7], x[8], x[9])
            vn = [R[i][0] * u + R[i][1] * v + R[i][2] * w for i in range(3)]
            tgt = self.leg.position(t)
            a = [K_POSITION * (tgt[i] - x[i]) - K_VELOCITY * vn[i] for i in range(3)]
            fx, fy, fz = (m * (R[0][i] * a[0] + R[1][i] * a[1] + R[2][i] * a[2]) for i in range(3))
            force = (fx, fy, fz)
        return force, moment, wdot
