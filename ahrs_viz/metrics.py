"""Orientation error metrics of BROAD (Laidig et al., Data 6(7), 2021).

With the error quaternion in the earth frame ``d = q_est ⊗ q_ref*`` (both body -> the same earth
frame): total error ``2·acos(|d_w|)``, heading error ``2·atan(|d_z / d_w|)`` (the rotation about the
vertical) and inclination error ``2·acos(√(d_w² + d_z²))`` (the rest). Each is reported as the RMS
in degrees over the ``movement`` samples (all samples where there is no mask), ignoring samples
where the reference is NaN (occluded markers).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from . import rotation as rot


def error_angles(q_est: ArrayLike, q_ref: ArrayLike) -> dict[str, np.ndarray]:
    """Per-sample total, heading and inclination errors in radians (NaN where the reference is)."""
    q_est = np.asarray(q_est, dtype=float)
    q_ref = np.asarray(q_ref, dtype=float)
    q_est = q_est / np.linalg.norm(q_est, axis=-1, keepdims=True)
    q_ref = q_ref / np.linalg.norm(q_ref, axis=-1, keepdims=True)
    d = rot.quat_multiply(q_est, rot.quat_conjugate(q_ref))
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    w, z = d[..., 0], d[..., 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        heading = 2.0 * np.arctan(np.abs(z / w))
    return {
        "total": 2.0 * np.arccos(np.clip(np.abs(w), 0.0, 1.0)),
        "heading": heading,
        "inclination": 2.0 * np.arccos(np.clip(np.sqrt(w * w + z * z), 0.0, 1.0)),
    }


def rmse_deg(q_est: ArrayLike, q_ref: ArrayLike, mask: ArrayLike | None = None) -> dict[str, float]:
    """BROAD's three RMSE figures in degrees, and how many samples they cover."""
    valid = np.all(np.isfinite(q_ref), axis=-1)
    if mask is not None:
        valid &= np.asarray(mask, dtype=bool)
    return rmse_from_errors(error_angles(q_est, q_ref), valid)


def rmse_from_errors(err: dict[str, np.ndarray], valid: ArrayLike) -> dict[str, float]:
    """:func:`rmse_deg` from per-sample errors already computed (:func:`error_angles`) and the mask
    of the samples to count (a replay keeps the errors and asks for many ranges)."""
    valid = np.asarray(valid, dtype=bool)
    out = {}
    for key in ("total", "heading", "inclination"):
        e = err[key][valid]
        out[f"{key}_rmse_deg"] = float(np.rad2deg(np.sqrt(np.mean(e * e)))) if len(e) else float("nan")
    out["samples"] = int(np.count_nonzero(valid))
    return out
