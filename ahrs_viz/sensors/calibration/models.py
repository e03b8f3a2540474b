"""Calibration models: the frozen records a device profile keeps and the calibration stage applies.

:class:`MagCalibration`, :class:`GyroCalibration`, :class:`AccelCalibration` and :class:`Calibration`
(the bundle, with ``apply``, ``apply_data`` and the profile's YAML sections); fits live beside:
:mod:`.mag`, :mod:`.gyro`, :mod:`.accel`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from ...errors import UserError
from ...samples import ImuData, ImuSample


class CalibrationError(UserError):
    """A calibration that cannot be made from the data given; the message says why and what to do."""


def _vec3(values, where: str) -> tuple[float, float, float]:
    try:
        a = np.asarray(values, dtype=float).reshape(-1)
    except (ValueError, TypeError):  # text, a mapping, ragged lists
        a = np.empty(0)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{where}: expected three finite numbers, found {values!r}")
    return (float(a[0]), float(a[1]), float(a[2]))


def _finite_rows(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, dtype=float).reshape(-1, 3)
    return a[np.all(np.isfinite(a), axis=1)]


# =========================================================================== models


@dataclass(frozen=True)
class MagCalibration:
    """Hard and soft iron: ``m_cal = S · (m_raw − h)``.

    ``soft_iron`` S is scaled to det S = 1 so calibrated samples keep the input's units; their
    magnitude is then ``field`` (the geometric mean of the fitted ellipsoid's semi-axes).
    ``residual`` is the RMS of ``|m_cal| − field`` over the samples used, in the same units;
    ``coverage`` the fraction of the sphere the calibrated samples cover (:func:`sphere_coverage`).
    """

    hard_iron: tuple[float, float, float] = (0.0, 0.0, 0.0)
    soft_iron: tuple[tuple[float, float, float], ...] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    field: float = float("nan")
    residual: float = float("nan")
    coverage: float = float("nan")
    method: str = "ellipsoid"
    samples: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "hard_iron", _vec3(self.hard_iron, "magnetometer.hard_iron"))
        try:
            S = np.asarray(self.soft_iron, dtype=float)
        except (ValueError, TypeError):
            S = np.empty(0)
        if S.shape != (3, 3) or not np.all(np.isfinite(S)):
            raise ValueError(
                f"magnetometer.soft_iron: expected a 3×3 matrix of finite numbers, found {self.soft_iron!r}"
            )
        if abs(np.linalg.det(S)) < 1e-9:
            raise ValueError(f"magnetometer.soft_iron: the matrix is singular ({self.soft_iron!r})")
        object.__setattr__(self, "soft_iron", tuple(tuple(float(v) for v in row) for row in S))
        for key, ok in (
            ("field", lambda v: v > 0),
            ("residual", lambda v: v >= 0),
            ("coverage", lambda v: 0 <= v <= 1),
        ):
            v = getattr(self, key)
            if not (math.isnan(v) or ok(v)):  # NaN: not known
                raise ValueError(f"magnetometer.{key}: {v!r} is out of range")

    @property
    def h(self) -> np.ndarray:
        return np.array(self.hard_iron)

    @property
    def S(self) -> np.ndarray:
        return np.array(self.soft_iron)

    def apply(self, mag):
        """Calibrated field of raw sample(s) ``mag`` (..., 3)."""
        return (np.asarray(mag, dtype=float) - self.h) @ self.S.T


@dataclass(frozen=True)
class GyroCalibration:
    """Gyro bias, optionally linear in temperature: ``b(T) = bias + temp_coeff · (T − temp_ref_c)``.

    ``bias`` in rad/s at ``temp_ref_c``; ``temp_coeff`` in rad/s per °C (the seed's Table 1 bias
    temperature shift, e.g. 2e-4 (°/s)/°C); a sample without a temperature gets ``bias``.
    ``rest_s`` is the still time the estimate came from, ``temp_span_c`` its temperature range.
    """

    bias: tuple[float, float, float] = (0.0, 0.0, 0.0)
    temp_coeff: tuple[float, float, float] = (0.0, 0.0, 0.0)
    temp_ref_c: float = 25.0
    rest_s: float = 0.0
    temp_span_c: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "bias", _vec3(self.bias, "gyroscope.bias"))
        object.__setattr__(self, "temp_coeff", _vec3(self.temp_coeff, "gyroscope.temp_coeff"))
        if not math.isfinite(self.temp_ref_c):
            raise ValueError(f"gyroscope.temp_ref_c: expected a finite number, found {self.temp_ref_c!r}")

    @property
    def has_temp_model(self) -> bool:
        return any(c != 0.0 for c in self.temp_coeff)

    def bias_at(self, temp=None):
        """Bias (rad/s) at temperature(s) ``temp`` (°C; None or NaN: the reference bias)."""
        b = np.array(self.bias)
        if temp is None:
            return b
        temp = np.asarray(temp, dtype=float)
        dT = np.where(np.isfinite(temp), temp - self.temp_ref_c, 0.0)
        return b + dT[..., None] * np.array(self.temp_coeff)

    def apply(self, gyr, temp=None):
        return np.asarray(gyr, dtype=float) - self.bias_at(temp)


@dataclass(frozen=True)
class AccelCalibration:
    """Per-axis bias and scale: ``a_cal = scale ⊙ (a_raw − bias)``.

    ``bias`` in m/s²; ``scale`` the dimensionless correction (1 = the sensor's gain is right).
    ``residual`` is the RMS of ``|a_cal| − g`` over every sample of the poses used (m/s²): the noise
    at rest plus what the model leaves.
    """

    bias: tuple[float, float, float] = (0.0, 0.0, 0.0)
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    residual: float = float("nan")
    poses: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "bias", _vec3(self.bias, "accelerometer.bias"))
        object.__setattr__(self, "scale", _vec3(self.scale, "accelerometer.scale"))
        if any(s <= 0 for s in self.scale):
            raise ValueError(f"accelerometer.scale: every factor must be positive, found {self.scale!r}")

    def apply(self, acc):
        return (np.asarray(acc, dtype=float) - np.array(self.bias)) * np.array(self.scale)


# =========================================================================== the record the pipeline applies


@dataclass(frozen=True)
class Calibration:
    """What applies to a sample: any of magnetometer, gyroscope and accelerometer calibrations."""

    mag: MagCalibration | None = None
    gyro: GyroCalibration | None = None
    accel: AccelCalibration | None = None

    def active(self) -> list[str]:
        """Short names of the active parts, for the status line (e.g. ``["mag ellipsoid", "gyro bias+temp"]``)."""
        out = []
        if self.mag is not None:
            out.append(f"mag {self.mag.method}")
        if self.gyro is not None:
            out.append("gyro bias+temp" if self.gyro.has_temp_model else "gyro bias")
        if self.accel is not None:
            out.append("accel 6-position")
        return out

    def __bool__(self) -> bool:
        return bool(self.active())

    def apply(self, sample: ImuSample) -> ImuSample:
        """The calibrated sample (parts the sample lacks stay None)."""
        changes = {}
        if self.gyro is not None and sample.gyr is not None:
            changes["gyr"] = self.gyro.apply(sample.gyr, sample.temp)
        if self.accel is not None and sample.acc is not None:
            changes["acc"] = self.accel.apply(sample.acc)
        if self.mag is not None and sample.mag is not None:
            changes["mag"] = self.mag.apply(sample.mag)
        return sample._replace(**changes) if changes else sample

    def apply_data(self, data: ImuData) -> ImuData:
        """The calibrated copy of ``data`` (the input is left as it was); ``meta["calibration"]`` lists the parts."""
        changes = {}
        if self.gyro is not None:
            changes["gyr"] = self.gyro.apply(data.gyr, data.temp)
        if self.accel is not None:
            changes["acc"] = self.accel.apply(data.acc)
        if self.mag is not None and data.mag is not None:
            changes["mag"] = self.mag.apply(data.mag)
        meta = dict(data.meta)
        meta["calibration"] = self.active()
        return dataclasses.replace(data, meta=meta, **changes)

    # -- the device profile's YAML sections (docs/calibration.md)

    def to_profile(self) -> dict:
        """The profile sections (plain Python types, ready for yaml.safe_dump)."""
        out = {}
        if self.mag is not None:
            out["magnetometer"] = mag_to_profile(self.mag)
        if self.gyro is not None:
            out["gyroscope"] = gyro_to_profile(self.gyro)
        if self.accel is not None:
            out["accelerometer"] = accel_to_profile(self.accel)
        return out

    @classmethod
    def from_profile(cls, profile: Mapping, source: str = "<profile>") -> Calibration:
        """Read the calibration keys of a device profile mapping; other keys are left to the profile loader.

        A section counts only where it has its calibration keys (``magnetometer.hard_iron`` or
        ``soft_iron``; ``gyroscope.bias``; ``accelerometer.bias`` or ``scale``). Errors
        (:class:`CalibrationError`) name the source, the key and the value.
        """

        def section(name: str) -> Mapping:
            s = profile.get(name) if isinstance(profile, Mapping) else None
            if s is None:
                return {}
            if not isinstance(s, Mapping):
                raise CalibrationError(f"{source}: {name}: expected a mapping, found {s!r}")
            return s

        def build(name, make):
            try:
                return make()
            except (ValueError, TypeError) as e:
                msg = str(e)
                raise CalibrationError(f"{source}: {msg if msg.startswith(name) else f'{name}: {msg}'}") from None

        m, gsec, a = section("magnetometer"), section("gyroscope"), section("accelerometer")
        mag = gyro = accel = None
        if "hard_iron" in m or "soft_iron" in m:
            mag = build(
                "magnetometer",
                lambda: MagCalibration(
                    hard_iron=m.get("hard_iron", (0.0, 0.0, 0.0)),
                    soft_iron=m.get("soft_iron", np.eye(3)),
                    field=_number(m, "field", source, "magnetometer"),
                    residual=_number(m, "residual", source, "magnetometer"),
                    coverage=_number(m, "coverage", source, "magnetometer"),
                    method=str(m.get("method", "ellipsoid")),
                    samples=int(m.get("samples", 0) or 0),
                ),
            )
        if "bias" in gsec or "temp_coeff" in gsec:
            gyro = build(
                "gyroscope",
                lambda: GyroCalibration(
                    bias=gsec.get("bias", (0.0, 0.0, 0.0)),
                    temp_coeff=gsec.get("temp_coeff", (0.0, 0.0, 0.0)),
                    temp_ref_c=_number(gsec, "temp_ref_c", source, "gyroscope", 25.0),
                    rest_s=_number(gsec, "rest_s", source, "gyroscope", 0.0),
                    temp_span_c=_number(gsec, "temp_span_c", source, "gyroscope", 0.0),
                ),
            )
        if "bias" in a or "scale" in a:
            accel = build(
                "accelerometer",
                lambda: AccelCalibration(
                    bias=a.get("bias", (0.0, 0.0, 0.0)),
                    scale=a.get("scale", (1.0, 1.0, 1.0)),
                    residual=_number(a, "residual", source, "accelerometer"),
                    poses=int(a.get("poses", 0) or 0),
                ),
            )
        return cls(mag, gyro, accel)


def _number(section: Mapping, key: str, source: str, name: str, default: float = float("nan")) -> float:
    v = section.get(key, default)
    if v is None:
        return default
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise CalibrationError(f"{source}: {name}.{key}: expected a number, found {v!r}")
    return float(v)


def _num(x: float, digits: int = 7):
    """A float for YAML: plain Python, rounded to ``digits`` significant digits (None for NaN)."""
    x = float(x)
    return None if not math.isfinite(x) else float(f"{x:.{digits}g}")


def mag_to_profile(c: MagCalibration) -> dict:
    return {
        "hard_iron": [_num(v) for v in c.hard_iron],
        "soft_iron": [[_num(v) for v in row] for row in c.soft_iron],
        "field": _num(c.field, 5),
        "residual": _num(c.residual, 3),
        "coverage": _num(c.coverage, 3),
        "method": c.method,
        "samples": int(c.samples),
    }


def gyro_to_profile(c: GyroCalibration) -> dict:
    return {
        "bias": [_num(v) for v in c.bias],
        "temp_coeff": [_num(v) for v in c.temp_coeff],
        "temp_ref_c": _num(c.temp_ref_c, 4),
        "rest_s": _num(c.rest_s, 4),
        "temp_span_c": _num(c.temp_span_c, 3),
    }


def accel_to_profile(c: AccelCalibration) -> dict:
    return {
        "bias": [_num(v) for v in c.bias],
        "scale": [_num(v) for v in c.scale],
        "residual": _num(c.residual, 3),
        "poses": int(c.poses),
    }


def merge_sections(profile: Mapping | None, sections: Mapping[str, Mapping]) -> dict:
    """``profile`` with each section's calibration keys replaced and every other key kept."""
    out = dict(profile or {})
    for name, values in sections.items():
        old = out.get(name)
        out[name] = {**(old if isinstance(old, Mapping) else {}), **values}
    return out


# =========================================================================== fitting on top of a calibration
# The dashboard fits from samples that have already been through the calibration stage (the profile's
# calibration in the board's axes, then the mounting M: body = M board). These turn such a fit back
# into the profile's terms: from body into board axes, then composed with what was applied.


def mag_to_board(c: MagCalibration, M) -> MagCalibration:
    """A fit made in body axes (``body = M board``) as the same calibration in board axes."""
    M = np.asarray(M, dtype=float)
    return dataclasses.replace(c, hard_iron=tuple(M.T @ c.h), soft_iron=tuple(map(tuple, M.T @ c.S @ M)))


def compose_mag(first: MagCalibration | None, then: MagCalibration) -> MagCalibration:
    """``then`` fitted on the output of ``first``, as one calibration of the raw field:
    ``S₂ (S₁ (m − h₁) − h₂) = S₂S₁ (m − (h₁ + S₁⁻¹ h₂))``. The fit's report (field, residual,
    coverage, samples) is ``then``'s."""
    if first is None:
        return then
    S1, h1 = first.S, first.h
    return dataclasses.replace(
        then, hard_iron=tuple(h1 + np.linalg.solve(S1, then.h)), soft_iron=tuple(map(tuple, then.S @ S1))
    )


def accel_to_board(c: AccelCalibration, M) -> AccelCalibration:
    """A per-axis fit in body axes as the same in board axes (``M`` a signed axis permutation)."""
    M = np.asarray(M, dtype=float)
    return dataclasses.replace(c, bias=tuple(M.T @ np.array(c.bias)), scale=tuple(np.abs(M.T) @ np.array(c.scale)))


def compose_accel(first: AccelCalibration | None, then: AccelCalibration) -> AccelCalibration:
    """``then`` fitted on the output of ``first``: ``s₂ ⊙ (s₁ ⊙ (a − b₁) − b₂) = s₂s₁ ⊙ (a − (b₁ + b₂/s₁))``."""
    if first is None:
        return then
    s1, b1 = np.array(first.scale), np.array(first.bias)
    return dataclasses.replace(then, bias=tuple(b1 + np.array(then.bias) / s1), scale=tuple(np.array(then.scale) * s1))


def gyro_with_offset(first: GyroCalibration | None, offset, rest_s: float = 0.0) -> GyroCalibration:
    """The profile's gyro calibration with a residual bias ``offset`` (board axes, rad/s, e.g. learnt at
    rest on its output) added; its temperature slope and reference are kept."""
    offset = np.asarray(offset, dtype=float)
    if first is None:
        return GyroCalibration(tuple(offset), rest_s=rest_s)
    return dataclasses.replace(first, bias=tuple(np.array(first.bias) + offset), rest_s=rest_s)


def calibration_from_parts(parts: Iterable) -> Calibration:
    """A :class:`Calibration` from any mix of Mag/Gyro/AccelCalibration records (later ones win)."""
    kw = {}
    for p in parts:
        key = {MagCalibration: "mag", GyroCalibration: "gyro", AccelCalibration: "accel"}.get(type(p))
        if key is None:
            raise TypeError(f"not a calibration part: {p!r}")
        kw[key] = p
    return Calibration(**kw)
