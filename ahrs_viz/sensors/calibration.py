"""Sensor calibration: models, fits and the record the pipeline's calibration stage applies.

Pure functions and small frozen records; no I/O (files: :mod:`ahrs_viz.sensors.calibration_store`).
All values are in the sample model's units and axes (body FRD; µT, rad/s, m/s²): a calibration is
applied after a decoder has scaled counts to SI units and remapped the sensor axes.

- Magnetometer: hard and soft iron, ``m_cal = S · (m_raw − h)``, by the least-squares ellipsoid
  specific fit of Li & Griffiths (2004) (:func:`fit_ellipsoid`) or by the MinIMU-9 sketch's
  min/max method (:func:`fit_minmax`), with a fit residual, the field magnitude and a coverage score
  (:func:`sphere_coverage`); a fit is refused with :class:`CalibrationError` when the samples cover
  too little of the sphere.
- Gyroscope: bias from automatically detected still periods (:func:`detect_rest`,
  :func:`fit_gyro_bias`), and with temperature data a per-axis linear bias over temperature (the
  seed's Table 1 "bias temperature shift").
- Accelerometer: six-position bias and scale (:func:`fit_six_position`, :func:`fit_accel_from_rest`)
  and :class:`SixPositionSession`, the step-by-step helper a GUI drives.
- :class:`Calibration` bundles them: ``apply(sample)`` and the vectorised ``apply_data(data)``;
  ``to_profile()`` / ``from_profile()`` are the device profile's YAML sections (docs/calibration.md).
"""

from __future__ import annotations

import collections
import dataclasses
import math
from dataclasses import dataclass
from typing import Iterable, Mapping, NamedTuple, Sequence

import numpy as np

from .. import rotation as rot
from ..errors import UserError
from ..samples import GRAVITY, ImuData, ImuSample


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


# =========================================================================== magnetometer


# Default coverage below which a magnetometer fit is refused: the fraction of the sphere's
# COVERAGE_CELLS equal-area cells that hold at least one sample (see sphere_coverage). Measured on
# synthetic data with 0.5 % noise, fits from a 40 % cap still recover the hard iron within 1 % of the
# field; below about a third of the sphere the soft iron goes wrong first (docs/calibration.md).
MIN_COVERAGE = 0.5
COVERAGE_CELLS = 100
MIN_MAG_SAMPLES = 50
# The k = 4 constraint of Li & Griffiths guarantees an ellipsoid only while its longest semi-axis is
# under twice the shortest; real soft iron is far milder, so a fit past that is refused as implausible.
MAX_AXIS_RATIO = 2.0
# Calibrated samples of an undisturbed field scatter by the sensor's noise (BROAD's IMU: 1.7 % of the
# field); more than this means the field changed while recording, and no constant h and S explain it.
MAX_RESIDUAL = 0.05


def coverage_cells(n: int = COVERAGE_CELLS) -> np.ndarray:
    """Centres (n, 3) of ``n`` nearly equal-area cells on the unit sphere (a Fibonacci lattice)."""
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    r = np.sqrt(1.0 - z * z)
    phi = math.pi * (1.0 + math.sqrt(5.0)) * i
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


class Coverage(NamedTuple):
    """How much of the sphere a set of directions covers."""

    score: float  # fraction of cells hit, 0..1
    hit: np.ndarray  # (n,) bool: cells holding at least one direction
    cells: np.ndarray  # (n, 3) cell centres (unit vectors)

    @property
    def missing(self) -> np.ndarray:
        """Unit vectors of the cells no sample reached yet (what a GUI shows as still to do)."""
        return self.cells[~self.hit]


_CELLS = coverage_cells()


def sphere_coverage(directions, cells: np.ndarray | None = None) -> Coverage:
    """Fraction of the sphere's equal-area cells that hold at least one of ``directions``.

    ``directions`` (N, 3) need not be unit length (zero and non-finite rows are ignored). Each
    direction falls in the cell whose centre is nearest (largest dot product).
    """
    cells = _CELLS if cells is None else np.asarray(cells, dtype=float)
    d = _finite_rows(directions)
    n = np.linalg.norm(d, axis=1)
    d = d[n > 0] / n[n > 0, None]
    hit = np.zeros(len(cells), dtype=bool)
    for start in range(0, len(d), 20000):  # bounded memory for long files
        hit[np.unique(np.argmax(d[start:start + 20000] @ cells.T, axis=1))] = True
    return Coverage(float(hit.mean()), hit, cells)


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
            raise ValueError(f"magnetometer.soft_iron: expected a 3×3 matrix of finite numbers, found {self.soft_iron!r}")
        if abs(np.linalg.det(S)) < 1e-9:
            raise ValueError(f"magnetometer.soft_iron: the matrix is singular ({self.soft_iron!r})")
        object.__setattr__(self, "soft_iron", tuple(tuple(float(v) for v in row) for row in S))
        for key, ok in (("field", lambda v: v > 0), ("residual", lambda v: v >= 0), ("coverage", lambda v: 0 <= v <= 1)):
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


def _fit_report(h, S, field: float, mag: np.ndarray, method: str, coverage: float | None = None) -> MagCalibration:
    """The record, with the residual of (h, S) and the coverage of the calibrated samples (or ``coverage``)."""
    cal = (mag - h) @ S.T
    residual = float(np.sqrt(np.mean((np.linalg.norm(cal, axis=1) - field) ** 2)))
    if coverage is None:
        coverage = sphere_coverage(cal).score
    return MagCalibration(tuple(h), tuple(map(tuple, S)), float(field), residual, coverage, method, len(mag))


def _check_samples(mag) -> np.ndarray:
    m = _finite_rows(mag) if mag is not None else np.empty((0, 3))
    if len(m) < MIN_MAG_SAMPLES:
        raise CalibrationError(f"only {len(m)} magnetometer samples; at least {MIN_MAG_SAMPLES} are needed, "
                               "taken while turning the device through all orientations")
    return m


def _refuse_low_coverage(coverage: float, min_coverage: float) -> None:
    if coverage < min_coverage:
        raise CalibrationError(
            f"the samples cover {coverage:.0%} of the sphere, below the {min_coverage:.0%} needed to fit: "
            "turn the device through all orientations (nose up and down, both sides down, upside down) "
            "while recording")


def _li_griffiths(x: np.ndarray) -> np.ndarray:
    """Coefficients v = (a, b, c, f, g, h, p, q, r, d) of the ellipsoid nearest ``x`` (N, 3).

    Li & Griffiths (2004), "Least squares ellipsoid specific fitting": the quadric (their eq. 1)
    ``a x² + b y² + c z² + 2f yz + 2g xz + 2h xy + 2p x + 2q y + 2r z + d = 0`` is an ellipsoid when
    ``kJ − I² > 0`` with ``I = a + b + c`` (eq. 2) and ``J = ab + bc + ac − f² − g² − h²`` (eq. 3); with
    k = 4 and the scale fixed by ``4J − I² = 1``, minimising the algebraic distance ``|Dᵀv|²`` with
    ``S = D Dᵀ`` (eq. 11), partitioned into S11 (6×6), S12 (6×4), S22 (4×4), reduces to the
    eigen-system ``C1⁻¹ (S11 − S12 S22⁻¹ S12ᵀ) v1 = λ v1`` (eq. 15) whose eigenvector of the one
    positive eigenvalue is the fit, and ``v2 = −S22⁻¹ S12ᵀ v1``.
    """
    X, Y, Z = x[:, 0], x[:, 1], x[:, 2]
    D = np.column_stack([X * X, Y * Y, Z * Z, 2 * Y * Z, 2 * X * Z, 2 * X * Y, 2 * X, 2 * Y, 2 * Z, np.ones(len(x))])
    S = D.T @ D
    S11, S12, S22 = S[:6, :6], S[:6, 6:], S[6:, 6:]
    k = 4.0
    C1 = np.zeros((6, 6))
    C1[:3, :3] = k / 2.0 - 1.0
    np.fill_diagonal(C1[:3, :3], -1.0)
    C1[3:, 3:] = -k * np.eye(3)
    S22_inv_S21 = np.linalg.lstsq(S22, S12.T, rcond=None)[0]
    M = np.linalg.solve(C1, S11 - S12 @ S22_inv_S21)
    w, V = np.linalg.eig(M)
    w = w.real
    if not np.any(w > 0):
        raise CalibrationError("the samples do not outline an ellipsoid: turn the device through all orientations")
    v1 = V[:, int(np.argmax(w))].real
    v2 = -S22_inv_S21 @ v1
    return np.concatenate([v1, v2])


def _ellipsoid_geometry(m: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Centre h, soft iron S (det 1), field and axis ratio of the ellipsoid fitted to ``m``."""
    # Centre and scale first: the 10×10 scatter matrix of raw µT (or counts) is badly conditioned.
    mu = m.mean(axis=0)
    sigma = float(np.sqrt(np.mean(np.sum((m - mu) ** 2, axis=1))))
    if not sigma > 0:
        raise CalibrationError("the magnetometer samples are all the same: the device did not move")
    x = (m - mu) / sigma
    not_ellipsoid = CalibrationError("the samples do not outline an ellipsoid: turn the device through all "
                                     "orientations, away from magnets, motors and steel")
    try:
        a, b, c, f, g, hh, p, q, r, d = _li_griffiths(x)
        A = np.array([[a, hh, g], [hh, b, f], [g, f, c]])
        centre = -np.linalg.solve(A, [p, q, r])
    except np.linalg.LinAlgError:
        raise not_ellipsoid from None
    gamma = centre @ A @ centre - d
    Q = A / gamma
    evals, evecs = np.linalg.eigh(Q)
    if not np.isfinite(gamma) or not np.all(evals > 0):
        raise not_ellipsoid
    axes = 1.0 / np.sqrt(evals)
    radius = float(np.prod(axes) ** (1.0 / 3.0))
    # m_cal = radius · Q^½ (m − h): |m_cal| = sigma · radius, and det(radius · Q^½) = 1.
    S = radius * (evecs * np.sqrt(evals)) @ evecs.T
    return mu + sigma * centre, S, sigma * radius, float(axes.max() / axes.min())


def _refuse_bad_fit(result: MagCalibration, min_coverage: float, ratio: float, max_residual: float) -> None:
    _refuse_low_coverage(result.coverage, min_coverage)
    if ratio > MAX_AXIS_RATIO:
        raise CalibrationError(f"the fitted ellipsoid's axes differ by a factor {ratio:.1f} (more than "
                               f"{MAX_AXIS_RATIO:g}): the device turned too little, or the field was disturbed "
                               "while recording (a magnet, a motor, steel nearby)")
    if result.residual > max_residual * result.field:
        raise CalibrationError(f"the calibrated samples scatter by {result.residual / result.field:.1%} of the field "
                               f"(more than {max_residual:.1%}): the field was disturbed while recording "
                               "(a magnet, a motor, steel nearby)")


def fit_ellipsoid(mag, min_coverage: float = MIN_COVERAGE, max_residual: float = MAX_RESIDUAL) -> MagCalibration:
    """Hard and soft iron by the least-squares ellipsoid specific fit (Li & Griffiths 2004).

    From the fitted quadric ``(m − h)ᵀ Q (m − h) = 1`` (Q symmetric positive definite, ``h = −A⁻¹
    (p, q, r)`` the centre, ``A`` the quadric's 3×3 part), ``S = field · Q^½`` with the symmetric square
    root and ``field = det(Q)^(−1/6)``, the geometric mean of the semi-axes, so det S = 1. Only ``SᵀS``
    is observable from magnitudes; the symmetric root is the choice that adds no rotation. Refuses
    (CalibrationError) with fewer than 50 samples, samples that do not outline an ellipsoid, a
    coverage below ``min_coverage``, axes differing by more than a factor 2, or a residual over
    ``max_residual`` of the field.
    """
    m = _check_samples(mag)
    h, S, field, ratio = _ellipsoid_geometry(m)
    result = _fit_report(h, S, field, m, "ellipsoid")
    _refuse_bad_fit(result, min_coverage, ratio, max_residual)
    return result


def fit_minmax(mag, min_coverage: float = MIN_COVERAGE, max_residual: float = MAX_RESIDUAL) -> MagCalibration:
    """The MinIMU-9 sketch's min/max calibration (seed sections 6.1 and 6.3), for comparison.

    The sketch keeps each axis's running minimum and maximum and maps ``(m − min)/(max − min) − ½``;
    that is ``h = (max + min)/2`` and a per-axis scale. Here the scale is ``S = diag(r̄ / rᵢ)`` with
    ``rᵢ = (maxᵢ − minᵢ)/2`` and ``r̄`` their geometric mean, so the result keeps the input's units
    (det S = 1, like the ellipsoid fit); the sketch's own scale differs only by the factor 1/(2 r̄),
    which no heading sees. It cannot remove cross-axis soft iron, and one outlier moves it.

    Min/max stretches any blob of samples into a ball, so its own output cannot tell how much of the
    sphere was covered: the samples are judged through the ellipsoid fit of the same samples (its
    coverage is reported, and its refusals apply); the residual reported is min/max's own.
    """
    m = _check_samples(mag)
    h_e, S_e, field_e, ratio = _ellipsoid_geometry(m)
    geometry = _fit_report(h_e, S_e, field_e, m, "ellipsoid")
    _refuse_bad_fit(geometry, min_coverage, ratio, max_residual)
    lo, hi = m.min(axis=0), m.max(axis=0)
    r = (hi - lo) / 2.0
    if not np.all(r > 0):
        raise CalibrationError("an axis of the magnetometer never changed: the device did not turn")
    h = (hi + lo) / 2.0
    rbar = float(np.prod(r) ** (1.0 / 3.0))
    return _fit_report(h, np.diag(rbar / r), rbar, m, "minmax", geometry.coverage)


MAG_METHODS = {"ellipsoid": fit_ellipsoid, "minmax": fit_minmax}


def heading_errors(mag, ref_q, remove_offset: bool = False) -> np.ndarray:
    """Tilt-compensated compass heading minus the reference yaw (radians, wrapped), per sample.

    The heading uses the reference roll and pitch (:func:`ahrs_viz.rotation.tilt_compensated_heading`),
    so only the magnetometer (and its calibration) is judged. ``remove_offset`` subtracts the circular
    mean: for references whose north is not magnetic north (declination, an optical frame).
    """
    euler = rot.quat_to_euler(np.asarray(ref_q, dtype=float))
    err = rot.wrap_angle(rot.tilt_compensated_heading(mag, euler[..., 0], euler[..., 1]) - euler[..., 2])
    if remove_offset:
        ok = np.isfinite(err)
        offset = np.arctan2(np.mean(np.sin(err[ok])), np.mean(np.cos(err[ok])))
        err = rot.wrap_angle(err - offset)
    return err


# =========================================================================== rest detection


# Defaults for still periods: a cheap MEMS gyro (L3GD20) has ~0.1-0.3 °/s RMS noise at 100 Hz and an
# accelerometer (LSM303) ~0.02-0.05 m/s²; a hand holding a device still moves far more than both.
REST_WINDOW_S = 0.5
REST_GYR_STD = 0.01  # rad/s (0.57 °/s)
REST_ACC_STD = 0.1  # m/s²
MIN_REST_S = 1.0


def _moving_std(x: np.ndarray, w: int) -> np.ndarray:
    """Largest per-axis standard deviation over the centred window of ``w`` samples (NaN -> inf)."""
    n = len(x)
    bad = ~np.all(np.isfinite(x), axis=1)
    x = np.where(bad[:, None], 0.0, x)
    x = x - np.median(x[~bad], axis=0) if np.any(~bad) else x  # keep the cumulative sums small
    c1 = np.concatenate([np.zeros((1, x.shape[1])), np.cumsum(x, axis=0)])
    c2 = np.concatenate([np.zeros((1, x.shape[1])), np.cumsum(x * x, axis=0)])
    cb = np.concatenate([[0], np.cumsum(bad)])
    lo = np.clip(np.arange(n) - w // 2, 0, None)
    hi = np.clip(lo + w, None, n)
    lo = np.clip(hi - w, 0, None)
    k = (hi - lo)[:, None].astype(float)
    mean = (c1[hi] - c1[lo]) / k
    var = np.maximum((c2[hi] - c2[lo]) / k - mean * mean, 0.0)
    std = np.sqrt(var).max(axis=1)
    std[(cb[hi] - cb[lo]) > 0] = np.inf
    return std


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) of each run of True in ``mask``."""
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]]).astype(np.int8)
    edges = np.flatnonzero(np.diff(m))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2])]


def detect_rest(t, gyr, acc, window_s: float = REST_WINDOW_S, gyr_std: float = REST_GYR_STD,
                acc_std: float = REST_ACC_STD, min_rest_s: float = MIN_REST_S) -> np.ndarray:
    """Mask of the samples in still periods.

    A sample is still when, over the window of ``window_s`` centred on it, every gyro axis varies by
    less than ``gyr_std`` (rad/s) and every accelerometer axis by less than ``acc_std`` (m/s²)
    (standard deviations: a constant gyro bias does not matter); runs shorter than ``min_rest_s`` are
    dropped. Moving at a constant velocity cannot be told from rest, and need not be: the gyro then
    reads only its bias too.
    """
    t = np.asarray(t, dtype=float)
    n = len(t)
    if n < 3:
        return np.zeros(n, dtype=bool)
    dt = np.diff(t)
    dt = dt[np.isfinite(dt) & (dt > 0)]
    if len(dt) == 0:
        return np.zeros(n, dtype=bool)
    w = max(3, int(round(window_s / float(np.median(dt)))))
    still = (_moving_std(np.asarray(gyr, dtype=float).reshape(n, 3), w) < gyr_std) & \
            (_moving_std(np.asarray(acc, dtype=float).reshape(n, 3), w) < acc_std)
    for a, b in _runs(still):
        if t[b - 1] - t[a] < min_rest_s:
            still[a:b] = False
    return still


def rest_segments(t, rest: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) index pairs of the still periods of a :func:`detect_rest` mask."""
    return _runs(rest)


# =========================================================================== gyroscope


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


MIN_TEMP_SPAN_C = 2.0

# Live learning at rest (RestBiasLearner): a still window of LEARN_WINDOW_S, a still period of at least
# LEARN_MIN_REST_S before its mean is used, and limits that keep slow steady motion out of it.
LEARN_WINDOW_S = 1.0
LEARN_MIN_REST_S = 2.0
LEARN_MAX_BIAS = math.radians(2.0)  # rad/s: a steadier rate than this is motion (the default filter's bias_clip)
LEARN_G_TOLERANCE = 0.05  # |f| within 5 % of 1 g: a steady turn (|f| > g) is not rest
LEARN_MAX_SPEED = 1.0  # m/s: a body with a forward speed is moving


class RestBiasLearner:
    """The gyro bias learnt live from automatically detected still periods, one sample at a time.

    A sample is still when, over the last ``window_s``, every gyro axis's standard deviation stays
    under ``gyr_std`` and every accelerometer axis's under ``acc_std`` (as :func:`detect_rest`), the
    mean rate is under ``max_bias``, the specific force within ``g_tolerance`` of ``g`` and the forward
    speed (when known) under 1 m/s. Once a still period has lasted ``min_rest_s``, its mean gyro
    reading becomes the bias and keeps being refined while it lasts; the newest such period wins
    (the bias wanders with temperature). ``calibrating`` is True while a still period is measured.
    Running sums: constant work per sample.
    """

    def __init__(self, window_s: float = LEARN_WINDOW_S, gyr_std: float = REST_GYR_STD, acc_std: float = REST_ACC_STD,
                 min_rest_s: float = LEARN_MIN_REST_S, max_bias: float = LEARN_MAX_BIAS,
                 g_tolerance: float = LEARN_G_TOLERANCE, g: float = GRAVITY) -> None:
        self.window_s, self.gyr_std, self.acc_std = window_s, gyr_std, acc_std
        self.min_rest_s, self.max_bias, self.g_tolerance, self.g = min_rest_s, max_bias, g_tolerance, g
        self.bias: np.ndarray | None = None  # rad/s, once a still period has given one
        self.bias_rest_s = 0.0  # how long the still period behind ``bias`` lasted
        self.periods = 0  # still periods that gave a bias
        self.calibrating = False
        self._win: collections.deque = collections.deque()
        self._sum = [0.0] * 12  # window: Σω, Σω², Σf, Σf²
        self._period = [0.0] * 4  # current still period: n, Σω
        self._period_t0 = math.nan
        self._counted = False

    def _clear_window(self) -> None:
        self._win.clear()
        self._sum[:] = [0.0] * 12

    def _end_period(self) -> None:
        self._period[:] = [0.0] * 4
        self._period_t0 = math.nan
        self._counted = False
        self.calibrating = False

    def feed(self, t: float, gyr, acc, speed: float | None = None) -> bool:
        """One sample (rad/s, m/s², m/s); returns whether it is calibrating (measuring a still period)."""
        # Scalar Python, not numpy: every recording's sample passes here, and numpy's per-call cost on
        # three-element arrays made this half the decoding time of an hour-long recording.
        t = float(t)
        g0, g1, g2 = float(gyr[0]), float(gyr[1]), float(gyr[2])
        a0, a1, a2 = float(acc[0]), float(acc[1]), float(acc[2])
        win = self._win
        if not math.isfinite(g0 * g0 + g1 * g1 + g2 * g2 + a0 * a0 + a1 * a1 + a2 * a2 + t) or (win and t <= win[-1][0]) or \
                (speed is not None and abs(speed) >= LEARN_MAX_SPEED):
            self._clear_window()
            self._end_period()
            return False
        x = (g0, g1, g2, g0 * g0, g1 * g1, g2 * g2, a0, a1, a2, a0 * a0, a1 * a1, a2 * a2)
        win.append((t, x))
        S = self._sum
        for k in range(12):
            S[k] += x[k]
        while len(win) > 2 and t - win[1][0] >= self.window_s:
            old = win.popleft()[1]
            for k in range(12):
                S[k] -= old[k]
        n = len(win)
        still = False
        if n >= 3 and t - win[0][0] >= self.window_s:
            m = [v / n for v in S]
            vg, va = self.gyr_std ** 2, self.acc_std ** 2
            still = (all(m[3 + k] - m[k] ** 2 < vg for k in range(3))
                     and all(m[9 + k] - m[6 + k] ** 2 < va for k in range(3))
                     and math.sqrt(m[0] ** 2 + m[1] ** 2 + m[2] ** 2) < self.max_bias
                     and abs(math.sqrt(m[6] ** 2 + m[7] ** 2 + m[8] ** 2) - self.g) < self.g_tolerance * self.g)
        if not still:
            self._end_period()
            return False
        P = self._period
        if P[0] == 0.0:  # a new still period starts with the whole still window
            P[0] = float(n)
            for k in range(3):
                P[1 + k] = sum(w[1][k] for w in win)
            self._period_t0 = win[0][0]
        else:
            P[0] += 1.0
            P[1] += g0
            P[2] += g1
            P[3] += g2
        self.calibrating = True
        lasted = t - self._period_t0
        if lasted >= self.min_rest_s:
            self.bias = np.array([P[1] / P[0], P[2] / P[0], P[3] / P[0]])
            self.bias_rest_s = lasted
            if not self._counted:
                self.periods += 1
                self._counted = True
        return True


    def feed_run(self, t, gyr, acc) -> np.ndarray:
        """:meth:`feed` for every row of ``t`` (n,), ``gyr``, ``acc`` (n, 3) in order (no speed), compiled
        (:mod:`.learner_kernel`: bit for bit the same); returns each gyro reading minus the bias known
        after it, as the calibration stage applies it. The learner's state ends as after n feeds."""
        import sys

        from . import learner_kernel as kern

        n = len(t)
        if n == 0:
            return np.empty((0, 3))
        old = list(self._win)
        cap = len(old) + n
        win_t, win_x = np.empty(cap), np.empty((cap, 12))
        for j, (tj, xj) in enumerate(old):
            win_t[j], win_x[j] = tj, xj
        st = np.array([self._period_t0, float(self._counted), float(self.calibrating), self.bias_rest_s,
                       float(self.periods), 0.0 if self.bias is None else 1.0,
                       *((math.nan,) * 3 if self.bias is None else self.bias)])
        P = np.array([self.window_s, self.gyr_std ** 2, self.acc_std ** 2, self.min_rest_s, self.max_bias,
                      self.g_tolerance, self.g, 2.0])
        S, period = np.array(self._sum), np.array(self._period)
        out = np.empty((n, 3))
        head, tail = kern.learn(np.ascontiguousarray(t, dtype=float), np.ascontiguousarray(gyr, dtype=float),
                                np.ascontiguousarray(acc, dtype=float), P, win_t, win_x, 0, len(old), S, period, st,
                                sys.version_info >= (3, 12), out)
        self._win = collections.deque((float(win_t[j]), tuple(float(v) for v in win_x[j])) for j in range(head, tail))
        self._sum[:] = [float(v) for v in S]
        self._period[:] = [float(v) for v in period]
        self._period_t0 = float(st[kern.T0])
        self._counted = bool(st[kern.COUNTED])
        self.calibrating = bool(st[kern.CALIBRATING])
        self.bias_rest_s = float(st[kern.REST_S])
        self.periods = int(st[kern.PERIODS])
        if st[kern.HAS_BIAS]:
            b = st[kern.BIAS:kern.BIAS + 3]
            if self.bias is None or not np.array_equal(b, self.bias):
                self.bias = b.copy()
        return out


def fit_gyro_bias(t, gyr, acc, temp=None, *, rest: np.ndarray | None = None, temp_ref_c: float | None = None,
                  min_temp_span_c: float = MIN_TEMP_SPAN_C, **rest_options) -> GyroCalibration:
    """Gyro bias from the still periods (found by :func:`detect_rest` unless ``rest`` is given).

    With temperatures spanning at least ``min_temp_span_c`` over the still samples, each axis gets
    the least-squares line ``ω_i = b_i + k_i (T − T_ref)`` (``T_ref``: ``temp_ref_c``, or the mean
    still temperature); otherwise the bias is the mean still reading and the slope zero. Earth's
    rotation (≤ 7.3e-5 rad/s) is left in the bias: no MEMS gyro here resolves it.
    """
    t = np.asarray(t, dtype=float)
    gyr = np.asarray(gyr, dtype=float).reshape(len(t), 3)
    if rest is None:
        rest = detect_rest(t, gyr, acc, **rest_options)
    rest = np.asarray(rest, dtype=bool) & np.all(np.isfinite(gyr), axis=1)
    if not np.any(rest):
        raise CalibrationError(
            f"no still period of at least {rest_options.get('min_rest_s', MIN_REST_S):g} s found: leave the "
            "device untouched for a few seconds while recording")
    rest_s = float(sum(t[b - 1] - t[a] for a, b in _runs(rest)))
    w = gyr[rest]
    T = None if temp is None else np.asarray(temp, dtype=float).reshape(len(t))[rest]
    if T is not None:
        ok = np.isfinite(T)
        T, w_T = T[ok], w[ok]
    span = 0.0 if T is None or len(T) == 0 else float(T.max() - T.min())
    if T is None or span < min_temp_span_c:
        ref = 25.0 if temp_ref_c is None else float(temp_ref_c)
        if T is not None and len(T) and temp_ref_c is None:
            ref = float(np.mean(T))
        return GyroCalibration(tuple(w.mean(axis=0)), (0.0, 0.0, 0.0), ref, rest_s, span)
    ref = float(np.mean(T)) if temp_ref_c is None else float(temp_ref_c)
    X = np.column_stack([np.ones(len(T)), T - ref])
    coef = np.linalg.lstsq(X, w_T, rcond=None)[0]  # (2, 3): bias row, slope row
    return GyroCalibration(tuple(coef[0]), tuple(coef[1]), ref, rest_s, span)


# =========================================================================== accelerometer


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


class Pose(NamedTuple):
    """One of the six still poses: the specific force it shows in body axes, as a unit vector."""

    name: str
    instruction: str
    direction: tuple[float, float, float]


# At rest the specific force points up; its body components name the pose (FRD body).
POSES: tuple[Pose, ...] = (
    Pose("level", "lay it flat, top up", (0.0, 0.0, -1.0)),
    Pose("upside down", "lay it flat, top down", (0.0, 0.0, 1.0)),
    Pose("nose up", "stand it on its tail, nose (x) up", (1.0, 0.0, 0.0)),
    Pose("nose down", "stand it on its nose, nose (x) down", (-1.0, 0.0, 0.0)),
    Pose("right side down", "stand it on its right side (y down)", (0.0, -1.0, 0.0)),
    Pose("left side down", "stand it on its left side (y up)", (0.0, 1.0, 0.0)),
)
POSE_TOLERANCE_DEG = 25.0


def classify_pose(acc_mean, tolerance_deg: float = POSE_TOLERANCE_DEG) -> Pose | None:
    """The pose whose direction is within ``tolerance_deg`` of the mean specific force, or None."""
    a = np.asarray(acc_mean, dtype=float)
    n = np.linalg.norm(a)
    if not np.isfinite(n) or n == 0:
        return None
    dirs = np.array([p.direction for p in POSES])
    cos = dirs @ (a / n)
    i = int(np.argmax(cos))
    return POSES[i] if cos[i] >= math.cos(math.radians(tolerance_deg)) else None


def fit_six_position(pose_samples: Sequence | Mapping, g: float = GRAVITY,
                     max_std: float = 2 * REST_ACC_STD) -> AccelCalibration:
    """Per-axis bias and scale from the samples of six still poses (each axis up once and down once).

    ``pose_samples``: the accelerometer samples (n, 3) of each pose, in any order (a mapping's keys
    are only names for messages); more than six poses refine the fit. The classic six-position
    formulas give the start, ``bᵢ = (uᵢ + dᵢ)/2`` and ``sᵢ = 2g/(uᵢ − dᵢ)`` with ``uᵢ``, ``dᵢ`` the axis's
    mean reading pointing up and down; Gauss-Newton then solves ``|s ⊙ (āⱼ − b)| = g`` over the pose
    means āⱼ, so poses a few degrees off their axis cost nothing.
    """
    items = list(pose_samples.items()) if isinstance(pose_samples, Mapping) else \
        [(f"pose {i + 1}", s) for i, s in enumerate(pose_samples)]
    means, found, kept = [], {}, []
    for name, s in items:
        s = _finite_rows(s)
        if len(s) == 0:
            raise CalibrationError(f"{name}: no samples")
        if np.max(s.std(axis=0)) > max_std:
            raise CalibrationError(f"{name}: the device was not still (accelerometer varies by "
                                   f"{np.max(s.std(axis=0)):.2f} m/s², more than {max_std:g})")
        mean = s.mean(axis=0)
        pose = classify_pose(mean)
        if pose is None:
            raise CalibrationError(f"{name}: not one of the six poses (no axis within "
                                   f"{POSE_TOLERANCE_DEG:g}° of vertical)")
        found.setdefault(pose.name, []).append(mean)
        means.append(mean)
        kept.append(s)
    missing = [p.name for p in POSES if p.name not in found]
    if missing:
        raise CalibrationError(f"missing pose(s): {', '.join(missing)} (six still poses are needed: "
                               "each axis pointing up once and down once)")
    b, s = np.zeros(3), np.ones(3)
    for i in range(3):
        up = np.mean([m[i] for p in POSES if p.direction[i] > 0 for m in found[p.name]])
        down = np.mean([m[i] for p in POSES if p.direction[i] < 0 for m in found[p.name]])
        b[i], s[i] = (up + down) / 2.0, 2.0 * g / (up - down)
    if not np.all(s > 0):
        raise CalibrationError("an axis reads the same up and down: check the poses and the axis signs")
    A = np.array(means)
    for _ in range(20):
        u = s * (A - b)
        n = np.linalg.norm(u, axis=1)
        r = n - g
        J = np.hstack([-(u * s) / n[:, None], (u * (A - b)) / n[:, None]])  # d|u|/db, d|u|/ds
        step = np.linalg.lstsq(J, -r, rcond=None)[0]
        b, s = b + step[:3], s + step[3:]
        if np.max(np.abs(step)) < 1e-12:
            break
    # Over every sample, not the pose means (six means fit six unknowns exactly): noise and misfit.
    every = np.vstack(kept)
    residual = float(np.sqrt(np.mean((np.linalg.norm(s * (every - b), axis=1) - g) ** 2)))
    return AccelCalibration(tuple(b), tuple(s), residual, len(means))


def fit_accel_from_rest(t, gyr, acc, g: float = GRAVITY, **rest_options) -> AccelCalibration:
    """Six-position calibration from a recording: the longest still period in each pose."""
    t = np.asarray(t, dtype=float)
    acc = np.asarray(acc, dtype=float).reshape(len(t), 3)
    rest = detect_rest(t, gyr, acc, **rest_options)
    best: dict[str, tuple[int, int]] = {}
    for a, b in _runs(rest):
        pose = classify_pose(acc[a:b].mean(axis=0))
        if pose is not None and (pose.name not in best or b - a > best[pose.name][1] - best[pose.name][0]):
            best[pose.name] = (a, b)
    missing = [p.name for p in POSES if p.name not in best]
    if missing:
        raise CalibrationError(f"no still period in pose(s) {', '.join(missing)}: hold the device still for "
                               f"{rest_options.get('min_rest_s', MIN_REST_S):g} s in each of the six poses")
    return fit_six_position({p.name: acc[slice(*best[p.name])] for p in POSES}, g=g)


class SessionStatus(NamedTuple):
    """What :meth:`SixPositionSession.feed` tells the GUI after each sample."""

    still: bool  # the last ``still_s`` seconds were still
    pose: Pose | None  # the pose the device is in now (None: between poses)
    new: bool  # that pose is not captured yet
    ready: bool  # still, in a pose and new: capture() would take it
    captured: tuple[str, ...]  # names of the poses taken so far
    next: Pose | None  # the pose to ask for next (None: all six taken)
    message: str  # one line for the user


class SixPositionSession:
    """Guided six-position accelerometer calibration, fed one sample at a time (a GUI drives it).

    ``feed(t, gyr, acc)`` keeps the last ``still_s`` seconds and says whether the device is still, in
    which pose, and whether that pose is new; ``capture()`` takes the window for that pose (or set
    ``auto=True`` to take each new pose as soon as it has been still for ``still_s``). When all six
    are taken, ``result()`` fits them (:func:`fit_six_position`).
    """

    def __init__(self, still_s: float = MIN_REST_S, gyr_std: float = REST_GYR_STD, acc_std: float = REST_ACC_STD,
                 tolerance_deg: float = POSE_TOLERANCE_DEG, auto: bool = False, g: float = GRAVITY) -> None:
        self.still_s, self.gyr_std, self.acc_std = still_s, gyr_std, acc_std
        self.tolerance_deg, self.auto, self.g = tolerance_deg, auto, g
        self._window: collections.deque = collections.deque()
        self.captured: dict[str, np.ndarray] = {}
        self._status = self._make_status(False, None)

    def next_pose(self) -> Pose | None:
        return next((p for p in POSES if p.name not in self.captured), None)

    @property
    def done(self) -> bool:
        return len(self.captured) == len(POSES)

    @property
    def status(self) -> SessionStatus:
        return self._status

    def feed(self, t: float, gyr, acc) -> SessionStatus:
        gyr = np.asarray(gyr, dtype=float)
        acc = np.asarray(acc, dtype=float)
        if not (np.all(np.isfinite(gyr)) and np.all(np.isfinite(acc))):
            self._window.clear()
        else:
            self._window.append((float(t), gyr, acc))
            while len(self._window) > 2 and self._window[-1][0] - self._window[1][0] >= self.still_s:
                self._window.popleft()
        still, pose = False, None
        if len(self._window) >= 3 and self._window[-1][0] - self._window[0][0] >= self.still_s:
            G = np.array([w[1] for w in self._window])
            A = np.array([w[2] for w in self._window])
            still = bool(G.std(axis=0).max() < self.gyr_std and A.std(axis=0).max() < self.acc_std)
            pose = classify_pose(A.mean(axis=0), self.tolerance_deg)
        self._status = self._make_status(still, pose)
        if self.auto and self._status.ready:
            self.capture()
        return self._status

    def capture(self) -> Pose:
        """Take the current window for the current pose; CalibrationError says why it cannot."""
        st = self._status
        if not st.still:
            raise CalibrationError(f"hold the device still for {self.still_s:g} s first")
        if st.pose is None:
            raise CalibrationError("the device is between poses: turn one axis straight up or down")
        if not st.new:
            raise CalibrationError(f"'{st.pose.name}' is already captured; next: {self.next_pose().name}")
        self.captured[st.pose.name] = np.array([w[2] for w in self._window])
        self._status = self._make_status(st.still, st.pose)
        return st.pose

    def forget(self, name: str) -> None:
        """Drop a captured pose (to take it again)."""
        self.captured.pop(name, None)
        self._status = self._make_status(self._status.still, self._status.pose)

    def result(self) -> AccelCalibration:
        if not self.done:
            missing = [p.name for p in POSES if p.name not in self.captured]
            raise CalibrationError(f"missing pose(s): {', '.join(missing)}")
        return fit_six_position(self.captured, g=self.g)

    def _make_status(self, still: bool, pose: Pose | None) -> SessionStatus:
        new = pose is not None and pose.name not in self.captured
        nxt = self.next_pose()
        if nxt is None:
            msg = "all six poses captured"
        elif pose is None or not new:
            done = f"'{pose.name}' is done; " if pose is not None else ""
            msg = f"{done}turn to '{nxt.name}': {nxt.instruction} ({len(self.captured)}/6)"
        elif not still:
            msg = f"hold still in '{pose.name}' for {self.still_s:g} s ({len(self.captured)}/6)"
        else:
            msg = f"'{pose.name}' is ready to capture ({len(self.captured)}/6)"
        return SessionStatus(still, pose, new, still and new, tuple(self.captured), nxt, msg)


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
    def from_profile(cls, profile: Mapping, source: str = "<profile>") -> "Calibration":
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
            mag = build("magnetometer", lambda: MagCalibration(
                hard_iron=m.get("hard_iron", (0.0, 0.0, 0.0)),
                soft_iron=m.get("soft_iron", np.eye(3)),
                field=_number(m, "field", source, "magnetometer"),
                residual=_number(m, "residual", source, "magnetometer"),
                coverage=_number(m, "coverage", source, "magnetometer"),
                method=str(m.get("method", "ellipsoid")),
                samples=int(m.get("samples", 0) or 0)))
        if "bias" in gsec or "temp_coeff" in gsec:
            gyro = build("gyroscope", lambda: GyroCalibration(
                bias=gsec.get("bias", (0.0, 0.0, 0.0)),
                temp_coeff=gsec.get("temp_coeff", (0.0, 0.0, 0.0)),
                temp_ref_c=_number(gsec, "temp_ref_c", source, "gyroscope", 25.0),
                rest_s=_number(gsec, "rest_s", source, "gyroscope", 0.0),
                temp_span_c=_number(gsec, "temp_span_c", source, "gyroscope", 0.0)))
        if "bias" in a or "scale" in a:
            accel = build("accelerometer", lambda: AccelCalibration(
                bias=a.get("bias", (0.0, 0.0, 0.0)),
                scale=a.get("scale", (1.0, 1.0, 1.0)),
                residual=_number(a, "residual", source, "accelerometer"),
                poses=int(a.get("poses", 0) or 0)))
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
    return {"hard_iron": [_num(v) for v in c.hard_iron],
            "soft_iron": [[_num(v) for v in row] for row in c.soft_iron],
            "field": _num(c.field, 5), "residual": _num(c.residual, 3), "coverage": _num(c.coverage, 3),
            "method": c.method, "samples": int(c.samples)}


def gyro_to_profile(c: GyroCalibration) -> dict:
    return {"bias": [_num(v) for v in c.bias], "temp_coeff": [_num(v) for v in c.temp_coeff],
            "temp_ref_c": _num(c.temp_ref_c, 4), "rest_s": _num(c.rest_s, 4), "temp_span_c": _num(c.temp_span_c, 3)}


def accel_to_profile(c: AccelCalibration) -> dict:
    return {"bias": [_num(v) for v in c.bias], "scale": [_num(v) for v in c.scale],
            "residual": _num(c.residual, 3), "poses": int(c.poses)}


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
    return dataclasses.replace(then, hard_iron=tuple(h1 + np.linalg.solve(S1, then.h)),
                               soft_iron=tuple(map(tuple, then.S @ S1)))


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
