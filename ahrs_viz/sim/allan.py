"""Allan deviation of a sensor at rest, and the noise terms read off it (IEEE Std 952 conventions).

For white noise of density ``N`` (unit/√Hz) the Allan deviation falls as ``N / √τ``; for a bias
random walk of coefficient ``K`` (unit/√s) it rises as ``K √(τ/3)``. :func:`noise_terms` fits
``σ²(τ) = N²/τ + K² τ/3`` to a measured curve.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike


def allan_deviation(
    x: ArrayLike, rate: float, taus: ArrayLike | None = None, per_decade: int = 10
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Overlapping Allan deviation of samples ``x`` ((n,) or (n, k), one column per axis) taken at
    ``rate`` Hz. Returns ``(taus, adev, clusters)``: the averaging times (s), the deviation at each
    ((m,) or (m, k)) and how many clusters each rests on."""
    x = np.asarray(x, dtype=float)
    one = x.ndim == 1
    if one:
        x = x[:, None]
    n = len(x)
    dt = 1.0 / float(rate)
    if taus is None:
        m = np.unique(np.round(np.logspace(0, np.log10(max(n // 3, 1)), per_decade * 8)).astype(int))
        m = m[(m >= 1) & (m <= (n - 1) // 2)]
    else:
        m = np.unique(np.round(np.asarray(taus, dtype=float) / dt).astype(int))
        m = m[(m >= 1) & (m <= (n - 1) // 2)]
    theta = np.vstack([np.zeros((1, x.shape[1])), np.cumsum(x, axis=0) * dt])  # the integral of x
    adev = np.empty((len(m), x.shape[1]))
    for k, mk in enumerate(m):
        d = theta[2 * mk :] - 2.0 * theta[mk:-mk] + theta[: -2 * mk]
        tau = mk * dt
        adev[k] = np.sqrt(np.mean(d * d, axis=0) / (2.0 * tau * tau))
    taus_out = m * dt
    clusters = n // m
    return taus_out, (adev[:, 0] if one else adev), clusters


def noise_terms(taus: ArrayLike, adev: ArrayLike, clusters: ArrayLike | None = None) -> tuple[float, float]:
    """White-noise density ``N`` and bias random walk ``K`` from an Allan deviation curve.

    A least-squares fit of ``σ² = N²/τ + K² τ/3`` in relative terms, each point weighted by the
    square root of its cluster count (the far end rests on few clusters). Several axes (columns)
    are pooled by averaging their Allan variances.
    """
    taus = np.asarray(taus, dtype=float)
    avar = np.asarray(adev, dtype=float) ** 2
    if avar.ndim == 2:
        avar = avar.mean(axis=1)
    w = np.ones_like(taus) if clusters is None else np.sqrt(np.asarray(clusters, dtype=float))
    A = np.column_stack([1.0 / (taus * avar), taus / (3.0 * avar)]) * w[:, None]
    (n2, k2), *_ = np.linalg.lstsq(A, w, rcond=None)
    return float(np.sqrt(max(n2, 0.0))), float(np.sqrt(max(k2, 0.0)))
