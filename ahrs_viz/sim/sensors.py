"""Sensor error models: gyroscope, accelerometer, magnetometer and thermometer (seed section 4.3).

A profile (YAML under ``configs/sensors/``, the default ``seed-table1.yaml`` being the seed's
Table 1) gives, per sensor and in the Table's own units, the error sources the seed lists:

- constant and long-term bias stability, temperature shift, scale factor, g-sensitivity and
  misalignment are the 1σ of constants drawn per axis at the start of each run (the turn-on to
  turn-on spread); the values drawn are reported in ``meta["sensor_errors"]``;
- short-term bias stability ``σ_b`` over ``T`` (Table 1: 300 s) is a random walk of the bias with
  coefficient ``K = σ_b / √T``, so the bias moves by ``σ_b`` (1σ) over ``T`` and the Allan deviation
  rises as ``K √(τ/3)``;
- the noise density ``N`` (the Table gives its square, a PSD) is white noise of standard deviation
  ``N √f_s`` per sample at rate ``f_s``, so the Allan deviation falls as ``N / √τ`` (for the gyro,
  ``N`` is the angle random walk: (0.1/60) °/s/√Hz = 0.1 °/√h);
- then range saturation and quantisation (not in Table 1; chosen so they do not hide the noise).

A measurement is ``y = Q(sat((I + S)(I + E) x + b₀ + b_rw(t) + k_T (T − T_ref) + G₁ f + G₂ f² + n))``
with ``S`` the scale factors, ``E`` the misalignment (off-diagonal) and, for the gyro only, ``G₁``,
``G₂`` the sensitivities to the specific force ``f`` and its square. The magnetometer first sees
``A (m + d) + h``: the field ``m`` plus disturbances ``d`` (magnets passing by), through the soft
iron ``A`` and hard iron ``h`` of the platform. Taps add short half-sine shocks to the specific force.

The random streams are separate per sensor and per process, so a run depends only on its seed,
not on how it was cut into chunks.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..config import ConfigError, from_dict, read_yaml
from ..errors import UserError
from ..resources import data_dir
from ..samples import GRAVITY

DEFAULT_PROFILE = "seed-table1"
PROFILE_DIR = "sensors"
DPH = math.pi / 180.0 / 3600.0  # rad/s per °/h
MU0_4PI_UT = 0.1  # µ0/4π in µT·m³/(A·m²)

_NONNEG = {"range": (0.0, None)}
_POS = {"range": (1e-9, None)}


def _f(default=0.0, **md):
    return field(default=default, metadata=md or _NONNEG)


@dataclass(frozen=True)
class Gyroscope:
    range_dps: float | None = _f(None, range=(1e-6, None))  # ± full scale; none: no saturation
    resolution_dps: float = _f()  # quantisation step; 0: none
    bias_dph: float = _f()  # constant and long-term bias stability (1σ per axis, drawn per run)
    bias_instability_dph: float = _f()  # short-term bias stability over bias_instability_time_s
    bias_instability_time_s: float = _f(300.0, range=(1e-3, None))
    temperature_shift_dps_per_c: float = _f()  # bias temperature shift (1σ per axis)
    temperature_reference_c: float = _f(25.0, range=(-100.0, 200.0))
    scale_factor_ppm: float = _f()  # 1σ per axis
    g_sensitivity_dph_per_g: float = _f()  # 1σ of each element of the 3×3 matrix G₁
    g2_sensitivity_dph_per_g2: float = _f()  # 1σ of each element of G₂ (on the squared components)
    noise_density_dps_rthz: float = _f()  # √PSD; also the angle random walk in °/√s
    misalignment_urad: float = _f()  # 1σ of each off-diagonal element

    def spec(self) -> _Spec:
        d = math.radians
        return _Spec(
            None if self.range_dps is None else d(self.range_dps),
            d(self.resolution_dps),
            self.bias_dph * DPH,
            self.bias_instability_dph * DPH,
            self.bias_instability_time_s,
            d(self.temperature_shift_dps_per_c),
            self.temperature_reference_c,
            self.scale_factor_ppm * 1e-6,
            d(self.noise_density_dps_rthz),
            self.misalignment_urad * 1e-6,
            self.g_sensitivity_dph_per_g * DPH / GRAVITY,
            self.g2_sensitivity_dph_per_g2 * DPH / GRAVITY**2,
        )


@dataclass(frozen=True)
class Accelerometer:
    range_g: float | None = _f(None, range=(1e-6, None))
    resolution_mps2: float = _f()
    bias_mps2: float = _f()
    bias_instability_mps2: float = _f()
    bias_instability_time_s: float = _f(300.0, range=(1e-3, None))
    temperature_shift_mps2_per_c: float = _f()
    temperature_reference_c: float = _f(25.0, range=(-100.0, 200.0))
    scale_factor_ppm: float = _f()
    noise_density_mps2_rthz: float = _f()  # √PSD; also the velocity random walk in m/s/√s
    misalignment_urad: float = _f()

    def spec(self) -> _Spec:
        return _Spec(
            None if self.range_g is None else self.range_g * GRAVITY,
            self.resolution_mps2,
            self.bias_mps2,
            self.bias_instability_mps2,
            self.bias_instability_time_s,
            self.temperature_shift_mps2_per_c,
            self.temperature_reference_c,
            self.scale_factor_ppm * 1e-6,
            self.noise_density_mps2_rthz,
            self.misalignment_urad * 1e-6,
        )


IDENTITY3 = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


@dataclass(frozen=True)
class Magnetometer:
    range_nt: float | None = _f(None, range=(1e-6, None))
    resolution_nt: float = _f()
    bias_nt: float = _f()
    bias_instability_nt: float = _f()
    bias_instability_time_s: float = _f(300.0, range=(1e-3, None))
    temperature_shift_nt_per_c: float = _f()
    temperature_reference_c: float = _f(25.0, range=(-100.0, 200.0))
    scale_factor_ppm: float = _f()
    noise_density_nt_rthz: float = _f()
    misalignment_urad: float = _f()
    hard_iron_ut: tuple[float, float, float] = (0.0, 0.0, 0.0)  # platform offset, µT, body
    soft_iron: tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]] = IDENTITY3

    def spec(self) -> _Spec:
        u = 1e-3  # µT per nT
        return _Spec(
            None if self.range_nt is None else self.range_nt * u,
            self.resolution_nt * u,
            self.bias_nt * u,
            self.bias_instability_nt * u,
            self.bias_instability_time_s,
            self.temperature_shift_nt_per_c * u,
            self.temperature_reference_c,
            self.scale_factor_ppm * 1e-6,
            self.noise_density_nt_rthz * u,
            self.misalignment_urad * 1e-6,
        )


@dataclass(frozen=True)
class Thermometer:
    """The board's temperature: the environment's air plus a warm-up, read with noise."""

    warmup_c: float = _f(0.0, range=(-50.0, 100.0))  # the board ends this much above the air...
    warmup_time_s: float = _f(300.0, range=(1e-3, None))  # ...with this time constant
    bias_c: float = _f(0.0, range=(-50.0, 50.0))
    noise_c: float = _f()  # 1σ per sample
    resolution_c: float = _f()


@dataclass(frozen=True)
class Magnet:
    """A magnet passing the sensor along a straight line (a dipole field, in NED)."""

    t_s: float = _f(10.0, range=(None, None))  # time of closest approach
    position_m: tuple[float, float, float] = (0.0, 0.0, -0.1)  # where it is then, from the sensor, NED
    velocity_mps: tuple[float, float, float] = (0.2, 0.0, 0.0)  # NED
    moment_am2: tuple[float, float, float] = (0.0, 1.0, 0.0)  # dipole moment, NED (a small neodymium magnet: ~1)


@dataclass(frozen=True)
class Tap:
    """Taps on the board: half-sine shocks of the specific force (the board hardly moves)."""

    t_s: float = _f(10.0, range=(None, None))
    peak_mps2: float = _f(30.0)
    duration_s: float = _f(0.01, range=(1e-4, 1.0))
    direction: tuple[float, float, float] = (0.0, 0.0, 1.0)  # body axes
    count: int = _f(1, range=(1, 10000))
    interval_s: float = _f(0.5, range=(1e-3, None))


@dataclass(frozen=True)
class Speed:
    """The forward speed an aircraft's AHRS is given for its centripetal correction (not in Table 1):
    a GPS receiver's speed, updated ``rate_hz`` times a second and held in between, with white noise
    of ``noise_mps`` (1σ) on each update. 0 Hz: a new value every sample. Boards get none."""

    rate_hz: float = _f(0.0, range=(0.0, 1000.0))
    noise_mps: float = _f()


@dataclass(frozen=True)
class Disturbances:
    magnets: tuple[Magnet, ...] = ()
    taps: tuple[Tap, ...] = ()


@dataclass(frozen=True)
class SensorProfile:
    description: str = ""
    gyroscope: Gyroscope = field(default_factory=Gyroscope)
    accelerometer: Accelerometer = field(default_factory=Accelerometer)
    magnetometer: Magnetometer = field(default_factory=Magnetometer)
    thermometer: Thermometer = field(default_factory=Thermometer)
    speed: Speed = field(default_factory=Speed)
    disturbances: Disturbances = field(default_factory=Disturbances)
    name: str = "custom"

    def ideal(self) -> SensorProfile:
        """Every error off (no noise, bias, scale, misalignment, iron, saturation, quantisation or
        disturbance); the board's true temperature (its warm-up) is kept."""
        t = self.thermometer
        return SensorProfile(
            description="ideal sensors",
            name="ideal",
            thermometer=Thermometer(warmup_c=t.warmup_c, warmup_time_s=t.warmup_time_s),
        )


def profile_names() -> list[str]:
    return sorted(p.stem for p in (data_dir("configs") / PROFILE_DIR).glob("*.yaml"))


def load_profile(profile: SensorProfile | str | Path | None = None) -> SensorProfile:
    """A profile from a SensorProfile, a shipped name, a YAML path or None (the seed's Table 1)."""
    if isinstance(profile, SensorProfile):
        return profile
    name = DEFAULT_PROFILE if profile is None else str(profile)
    path = Path(name)
    if not (path.suffix in (".yaml", ".yml") or path.exists()):
        path = data_dir("configs") / PROFILE_DIR / f"{name}.yaml"
        if not path.exists():
            raise UserError(f"unknown sensor profile {name!r} (known: {', '.join(profile_names())}; or a YAML file)")
    data = read_yaml(path)
    if "name" in data:
        raise ConfigError(f"{path}: name: unknown key (the file's name is the profile's name)")
    prof = from_dict(SensorProfile, data, str(path))
    for k, m in enumerate(prof.disturbances.taps):
        if not np.linalg.norm(m.direction) > 0:
            raise ConfigError(f"{path}: disturbances.taps[{k}].direction: {list(m.direction)!r} has no direction")
    soft = np.array(prof.magnetometer.soft_iron)
    if not np.linalg.det(soft) > 0:
        raise ConfigError(f"{path}: magnetometer.soft_iron: {soft.tolist()!r} is singular or a mirror image")
    return dataclasses.replace(prof, name=path.stem)


# --------------------------------------------------------------------------- the models


@dataclass(frozen=True)
class _Spec:
    """One inertial sensor's parameters in SI (rad/s, m/s² or µT)."""

    range: float | None
    resolution: float
    bias: float
    bias_instability: float
    bias_instability_time: float
    temperature_shift: float
    temperature_reference: float
    scale_factor: float
    noise_density: float
    misalignment: float
    g_sensitivity: float = 0.0
    g2_sensitivity: float = 0.0

    @property
    def random_walk(self) -> float:
        """Bias random-walk coefficient ``K = σ_b / √T`` (unit/√s)."""
        return self.bias_instability / math.sqrt(self.bias_instability_time)


class InertialSensor:
    """One three-axis sensor: constants drawn at construction, processes advanced per call."""

    def __init__(self, spec: _Spec, rate: float, rng_const, rng_noise, rng_walk) -> None:
        self.spec = spec
        self.rate = float(rate)
        self.rng_noise = rng_noise
        self.rng_walk = rng_walk
        z = rng_const.standard_normal(3 + 3 + 6 + 3 + 9 + 9)  # always the same draws, whatever is zero
        self.bias = spec.bias * z[0:3]
        self.scale = spec.scale_factor * z[3:6]
        e = np.zeros((3, 3))
        e[~np.eye(3, dtype=bool)] = spec.misalignment * z[6:12]
        self.misalignment = e
        self.temperature_coefficient = spec.temperature_shift * z[12:15]
        self.g1 = spec.g_sensitivity * z[15:24].reshape(3, 3)
        self.g2 = spec.g2_sensitivity * z[24:33].reshape(3, 3)
        self.C = (np.eye(3) + np.diag(self.scale)) @ (np.eye(3) + e)
        self.walk = np.zeros(3)
        self.saturated = 0  # samples with an axis at full scale

    def measure(self, x: np.ndarray, temp: np.ndarray, f: np.ndarray | None = None) -> np.ndarray:
        s = self.spec
        n = len(x)
        y = x @ self.C.T + self.bias
        if s.bias_instability > 0:
            steps = s.random_walk / math.sqrt(self.rate) * self.rng_walk.standard_normal((n, 3))
            path = self.walk + np.cumsum(steps, axis=0)
            if n:
                self.walk = path[-1].copy()
            y += path
        if s.temperature_shift > 0:
            y += (temp - s.temperature_reference)[:, None] * self.temperature_coefficient
        if f is not None and (s.g_sensitivity > 0 or s.g2_sensitivity > 0):
            y += f @ self.g1.T + (f * f) @ self.g2.T
        if s.noise_density > 0:
            y += s.noise_density * math.sqrt(self.rate) * self.rng_noise.standard_normal((n, 3))
        if s.range is not None:
            over = np.abs(y) >= s.range
            self.saturated += int(np.count_nonzero(over.any(axis=1)))
            y = np.clip(y, -s.range, s.range)
        if s.resolution > 0:
            y = np.round(y / s.resolution) * s.resolution
        return y

    def drawn(self) -> dict:
        """The constants of this run (SI units) and where the bias random walk stands."""
        return {
            "bias": self.bias.copy(),
            "scale_factor": self.scale.copy(),
            "misalignment": self.misalignment.copy(),
            "temperature_coefficient": self.temperature_coefficient.copy(),
            "g_sensitivity": self.g1.copy(),
            "g2_sensitivity": self.g2.copy(),
            "bias_walk": self.walk.copy(),
            "saturated_samples": self.saturated,
        }


def dipole_field(r: np.ndarray, moment: np.ndarray) -> np.ndarray:
    """Field (µT) at offsets ``r`` (m, (n, 3)) from a dipole of moment ``moment`` (A·m²)."""
    d = np.linalg.norm(r, axis=1, keepdims=True)
    d = np.maximum(d, 1e-3)  # the magnet never passes closer than 1 mm
    u = r / d
    return MU0_4PI_UT * (3.0 * (u @ moment)[:, None] * u - moment) / d**3


def tap_average(tap: Tap, t0: np.ndarray, t1: np.ndarray) -> np.ndarray:
    """Mean of the tap's half-sine pulses over each sample interval (t0, t1] (m/s², along its direction).

    The average rather than the value at the sample instant keeps each tap's impulse whatever the
    sample rate: a 10 ms tap is not lost between two 50 Hz samples.
    """
    w = tap.duration_s
    out = np.zeros(len(t0))
    for k in range(tap.count):
        start = tap.t_s + k * tap.interval_s
        a = np.clip(t0, start, start + w)
        b = np.clip(t1, start, start + w)
        out += tap.peak_mps2 * w / math.pi * (np.cos(math.pi * (a - start) / w) - np.cos(math.pi * (b - start) / w))
    return out / np.maximum(t1 - t0, 1e-12)


class SpeedSensor:
    """:class:`Speed` over time: the value at each update (the true speed then, plus noise), held."""

    def __init__(self, spec: Speed, rng) -> None:
        self.spec = spec
        self.rng = rng
        self.update = -1  # index of the last update drawn
        self.value = math.nan

    def measure(self, t: np.ndarray, speed_true: np.ndarray) -> np.ndarray:
        s = self.spec
        if s.rate_hz <= 0.0:
            k = np.arange(self.update + 1, self.update + 1 + len(t))
        else:
            k = np.floor(np.asarray(t) * s.rate_hz + 1e-9).astype(np.int64)
        out = np.empty(len(t))
        for i in range(len(t)):
            if k[i] > self.update:  # a new update: the speed now (a GPS's velocity is nearly instantaneous)
                self.update = int(k[i])
                noise = s.noise_mps * self.rng.standard_normal() if s.noise_mps > 0 else 0.0
                self.value = max(float(speed_true[i]) + noise, 0.0)
            out[i] = self.value
        return out


class SensorModel:
    """The four sensors of one run; ``measure`` turns a chunk of truth into readings."""

    def __init__(self, profile: SensorProfile, rate: float, streams) -> None:
        self.profile = profile
        self.rate = float(rate)
        it = iter(streams)
        self.gyroscope = InertialSensor(profile.gyroscope.spec(), rate, next(it), next(it), next(it))
        self.accelerometer = InertialSensor(profile.accelerometer.spec(), rate, next(it), next(it), next(it))
        self.magnetometer = InertialSensor(profile.magnetometer.spec(), rate, next(it), next(it), next(it))
        self.rng_thermo = next(it)
        m = profile.magnetometer
        self.soft_iron = np.array(m.soft_iron, dtype=float)
        self.hard_iron = np.array(m.hard_iron_ut, dtype=float)
        taps = profile.disturbances.taps
        self.tap_directions = [np.asarray(tp.direction, float) / np.linalg.norm(tp.direction) for tp in taps]

    def disturbance_field(self, t: np.ndarray, R: np.ndarray) -> np.ndarray | None:
        """The magnets' field in body axes (µT), or None without magnets."""
        mags = self.profile.disturbances.magnets
        if not mags:
            return None
        d_n = np.zeros((len(t), 3))
        for mg in mags:
            r = np.asarray(mg.position_m, float) + (t - mg.t_s)[:, None] * np.asarray(mg.velocity_mps, float)
            d_n += dipole_field(r, np.asarray(mg.moment_am2, float))
        return np.einsum("nji,nj->ni", R, d_n)

    def shocks(self, t: np.ndarray) -> np.ndarray | None:
        taps = self.profile.disturbances.taps
        if not taps:
            return None
        t0 = t - 1.0 / self.rate
        return sum(tap_average(tp, t0, t)[:, None] * u for tp, u in zip(taps, self.tap_directions, strict=True))

    def measure(
        self,
        t: np.ndarray,
        gyro_true: np.ndarray,
        f_true: np.ndarray,
        mag_true: np.ndarray,
        temp_true: np.ndarray,
        R: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Readings (gyr, acc, mag, temp) for truth arrays over samples at times ``t``."""
        shock = self.shocks(t)
        f = f_true if shock is None else f_true + shock
        gyr = self.gyroscope.measure(gyro_true, temp_true, f)
        acc = self.accelerometer.measure(f, temp_true)
        dist = self.disturbance_field(t, R)
        field_in = mag_true if dist is None else mag_true + dist
        field_in = field_in @ self.soft_iron.T + self.hard_iron
        mag = self.magnetometer.measure(field_in, temp_true)
        th = self.profile.thermometer
        temp = temp_true + th.bias_c
        if th.noise_c > 0:
            temp = temp + th.noise_c * self.rng_thermo.standard_normal(len(t))
        if th.resolution_c > 0:
            temp = np.round(temp / th.resolution_c) * th.resolution_c
        return gyr, acc, mag, temp

    def true_temperature(self, t: np.ndarray, air_c: np.ndarray) -> np.ndarray:
        th = self.profile.thermometer
        return air_c + th.warmup_c * (1.0 - np.exp(-np.asarray(t) / th.warmup_time_s))

    def drawn(self) -> dict:
        return {
            "gyroscope": self.gyroscope.drawn(),
            "accelerometer": self.accelerometer.drawn(),
            "magnetometer": self.magnetometer.drawn(),
        }


STREAMS = 10  # how many independent random streams SensorModel takes
