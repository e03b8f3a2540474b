"""Magnetometer calibration: hard and soft iron fits and the sphere coverage that gates them."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ... import rotation as rot
from .models import CalibrationError, MagCalibration, _finite_rows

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
        hit[np.unique(np.argmax(d[start : start + 20000] @ cells.T, axis=1))] = True
    return Coverage(float(hit.mean()), hit, cells)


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
        raise CalibrationError(
            f"only {len(m)} magnetometer samples; at least {MIN_MAG_SAMPLES} are needed, "
            "taken while turning the device through all orientations"
        )
    return m


def _refuse_low_coverage(coverage: float, min_coverage: float) -> None:
    if coverage < min_coverage:
        raise CalibrationError(
            f"the samples cover {coverage:.0%} of the sphere, below the {min_coverage:.0%} needed to fit: "
            "turn the device through all orientations (nose up and down, both sides down, upside down) "
            "while recording"
        )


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
    not_ellipsoid = CalibrationError(
        "the samples do not outline an ellipsoid: turn the device through all "
        "orientations, away from magnets, motors and steel"
    )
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
        raise CalibrationError(
            f"the fitted ellipsoid's axes differ by a factor {ratio:.1f} (more than "
            f"{MAX_AXIS_RATIO:g}): the device turned too little, or the field was disturbed "
            "while recording (a magnet, a motor, steel nearby)"
        )
    if result.residual > max_residual * result.field:
        raise CalibrationError(
            f"the calibrated samples scatter by {result.residual / result.field:.1%} of the field "
            f"(more than {max_residual:.1%}): the field was disturbed while recording "
            "(a magnet, a motor, steel nearby)"
        )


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
