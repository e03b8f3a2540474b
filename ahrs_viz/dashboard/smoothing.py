"""The seed's scalar Kalman filter (chapter 7) as an optional smoother of displayed angles.

Per update, with process noise ``q`` and measurement noise ``r`` (variances):

    p += q;  k = p / (p + r);  x += k (z − x);  p *= 1 − k

The first two lines predict (nothing is known of the motion, so the estimate stays and only its
variance grows), the rest correct. It settles to a constant gain ``k`` fixed by ``q/r`` — a
first-order low-pass filter — so it smooths the jitter of a number on the screen at the cost of a
lag of about ``1/k − 1`` updates. Use it on what is displayed, never on what is fused.

Angles wrap: the innovation ``z − x`` is taken on the circle (so 179° → −179° is a step of 2°, not
−358°) and the estimate is wrapped back into [−π, π).
"""

from __future__ import annotations

import math

import numpy as np

from .. import rotation as rot

DEFAULT_Q = 1e-5  # rad² per update: how far the true angle may move between updates
DEFAULT_R = 1e-4  # rad²: the variance of the displayed angle's jitter
DEFAULT_P0 = 1.0  # rad²: large, so the first measurements are taken almost as they are


class ScalarKalman:
    """One scalar Kalman filter; ``wrap=True`` for an angle in radians."""

    def __init__(self, q: float = DEFAULT_Q, r: float = DEFAULT_R, p0: float = DEFAULT_P0, wrap: bool = False):
        if not (q >= 0.0 and r > 0.0 and p0 >= 0.0):
            raise ValueError(f"scalar Kalman filter needs q ≥ 0, r > 0, p0 ≥ 0 (got q={q}, r={r}, p0={p0})")
        self.q, self.r, self.p0, self.wrap = float(q), float(r), float(p0), wrap
        self.reset()

    def reset(self, x0: float | None = None) -> None:
        """Start again; the next measurement (or ``x0``) becomes the estimate."""
        self.x = None if x0 is None else float(x0)
        self.p = self.p0
        self.k = 0.0

    def update(self, z: float) -> float:
        """Fuse one measurement; a non-finite one is skipped (the estimate stands)."""
        z = float(z)
        if not math.isfinite(z):
            return math.nan if self.x is None else self.x
        if self.x is None:
            self.x = rot.wrap1(z) if self.wrap else z
            return self.x
        self.p += self.q
        self.k = self.p / (self.p + self.r)
        innovation = rot.wrap1(z - self.x) if self.wrap else z - self.x
        self.x += self.k * innovation
        if self.wrap:
            self.x = rot.wrap1(self.x)
        self.p *= 1.0 - self.k
        return self.x

    @property
    def steady_gain(self) -> float:
        """The gain ``k`` the filter settles to: ``k = p⁻/(p⁻ + r)`` with ``p⁻ = (q + √(q² + 4qr))/2``,
        the fixed point of ``p⁻ = (1 − k) p⁻ + q``. (The seed's q = 4, r = 10 give k ≈ 0.463.)"""
        q, r = self.q, self.r
        prior = 0.5 * (q + math.sqrt(q * q + 4.0 * q * r))  # p⁻ at steady state
        return prior / (prior + r)


class AngleSmoother:
    """Smooths (roll, pitch, yaw) in radians with three wrap-safe scalar Kalman filters."""

    def __init__(self, q: float = DEFAULT_Q, r: float = DEFAULT_R, p0: float = DEFAULT_P0):
        self.filters = [ScalarKalman(q, r, p0, wrap=True) for _ in range(3)]

    def reset(self) -> None:
        for f in self.filters:
            f.reset()

    def update(self, euler) -> np.ndarray:
        return np.array([f.update(a) for f, a in zip(self.filters, euler, strict=True)])


def smooth_angles(euler, q: float = DEFAULT_Q, r: float = DEFAULT_R) -> np.ndarray:
    """(N, 3) Euler angles (radians) through a fresh :class:`AngleSmoother`, in time order."""
    euler = np.asarray(euler, dtype=float)
    s = AngleSmoother(q, r)
    return np.array([s.update(e) for e in euler]).reshape(euler.shape)
