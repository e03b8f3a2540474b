"""Rest detection: whether a body is still, from its gyroscope and accelerometer. One test, two forms.

A body is still over a window when every gyroscope axis varies by less than ``gyr_std`` (rad/s) and
every accelerometer axis by less than ``acc_std`` (m/s²) (standard deviations: a constant bias does
not matter); optionally also its mean rate under ``max_rate`` and its specific force within
``g_tolerance`` of g (a steady turn is steady, not at rest).

- :class:`RestDetector` streams: one sample at a time over the last ``window_s`` seconds, running
  sums, constant work per sample (the live bias learner, the six-position session).
- :func:`detect_rest` marks a whole recording at once with the window centred on each sample (the
  offline fits and the replay's rest markers).

Pure: arrays and numbers in, a verdict out. The filters in :mod:`ahrs_viz.fusion` still carry their
own compiled rest tests (their kernels cannot call Python).
"""

from __future__ import annotations

import collections
import math

import numpy as np

from .samples import GRAVITY

# Defaults for still periods: a cheap MEMS gyro (L3GD20) has ~0.1-0.3 °/s RMS noise at 100 Hz and an
# accelerometer (LSM303) ~0.02-0.05 m/s²; a hand holding a device still moves far more than both.
REST_WINDOW_S = 0.5
REST_GYR_STD = 0.01  # rad/s (0.57 °/s)
REST_ACC_STD = 0.1  # m/s²
MIN_REST_S = 1.0
ABSURD = 1e6  # rad/s or m/s²: past any gyro's or accelerometer's range, a damaged reading


def _moving_std(x: np.ndarray, w: int) -> np.ndarray:
    """Largest per-axis standard deviation over the centred window of ``w`` samples (NaN -> inf)."""
    n = len(x)
    # a reading no IMU gives (a damaged file's 1e308) is bad like NaN: in the running sums it would
    # overflow and leave every later window NaN, i.e. never rest again
    with np.errstate(invalid="ignore"):
        bad = ~np.all(np.abs(x) < ABSURD, axis=1)
    x = np.where(bad[:, None], 0.0, x)
    x = x - np.median(x[~bad], axis=0) if np.any(~bad) else x  # keep the cumulative sums small
    cb = np.concatenate([[0], np.cumsum(bad)])
    lo = np.clip(np.arange(n) - w // 2, 0, None)
    hi = np.clip(lo + w, None, n)
    lo = np.clip(hi - w, 0, None)
    k = (hi - lo)[:, None].astype(float)
    c1 = np.concatenate([np.zeros((1, x.shape[1])), np.cumsum(x, axis=0)])
    c2 = np.concatenate([np.zeros((1, x.shape[1])), np.cumsum(x * x, axis=0)])
    mean = (c1[hi] - c1[lo]) / k
    var = np.maximum((c2[hi] - c2[lo]) / k - mean * mean, 0.0)
    std = np.sqrt(var).max(axis=1)
    std[(cb[hi] - cb[lo]) > 0] = np.inf
    return std


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) of each run of True in ``mask``."""
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]]).astype(np.int8)
    edges = np.flatnonzero(np.diff(m))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def detect_rest(
    t,
    gyr,
    acc,
    window_s: float = REST_WINDOW_S,
    gyr_std: float = REST_GYR_STD,
    acc_std: float = REST_ACC_STD,
    min_rest_s: float = MIN_REST_S,
    max_rate: float = math.inf,
) -> np.ndarray:
    """Mask of the samples in still periods.

    A sample is still when, over the window of ``window_s`` centred on it, every gyro axis varies by
    less than ``gyr_std`` (rad/s) and every accelerometer axis by less than ``acc_std`` (m/s²)
    (standard deviations: a constant gyro bias does not matter); runs shorter than ``min_rest_s`` are
    dropped. Moving at a constant velocity cannot be told from rest, and need not be: the gyro then
    reads only its bias too; a steady turn can, and ``max_rate`` (rad/s) keeps the samples that turn
    faster than a gyro's bias could out.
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
    still = (_moving_std(np.asarray(gyr, dtype=float).reshape(n, 3), w) < gyr_std) & (
        _moving_std(np.asarray(acc, dtype=float).reshape(n, 3), w) < acc_std
    )
    if max_rate < math.inf:
        g = np.asarray(gyr, dtype=float).reshape(n, 3)
        with np.errstate(over="ignore"):  # a norm past float's range is past max_rate too
            still &= np.linalg.norm(np.where(np.isfinite(g), g, np.inf), axis=1) < max_rate
    for a, b in runs(still):
        if t[b - 1] - t[a] < min_rest_s:
            still[a:b] = False
    return still


def rest_segments(t, rest: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) index pairs of the still periods of a :func:`detect_rest` mask."""
    return runs(rest)


class RestDetector:
    """Whether the last ``window_s`` seconds were still, fed one sample at a time.

    The window holds each sample's time and its twelve terms (ω, ω², f, f² per axis); ``sums`` are
    their running sums, so the verdict costs the same at any rate. A non-finite sample or a time that
    does not advance empties the window (the body is not known to be still across it). Scalar Python,
    not numpy: every sample of a recording passes here, and numpy's per-call cost on three-element
    arrays made this half the decoding time of an hour-long recording.
    """

    def __init__(
        self,
        window_s: float = REST_WINDOW_S,
        gyr_std: float = REST_GYR_STD,
        acc_std: float = REST_ACC_STD,
        max_rate: float = math.inf,
        g_tolerance: float = math.inf,
        g: float = GRAVITY,
    ) -> None:
        self.window_s, self.gyr_std, self.acc_std = window_s, gyr_std, acc_std
        self.max_rate, self.g_tolerance, self.g = max_rate, g_tolerance, g
        self.window: collections.deque = collections.deque()  # (t, (ω, ω², f, f²)) oldest first
        self.sums = [0.0] * 12  # Σω, Σω², Σf, Σf²

    def clear(self) -> None:
        self.window.clear()
        self.sums[:] = [0.0] * 12

    def feed(self, t: float, g0: float, g1: float, g2: float, a0: float, a1: float, a2: float) -> bool:
        """One sample (s, rad/s, m/s²); returns whether the window ending with it is still."""
        win = self.window
        if not math.isfinite(g0 * g0 + g1 * g1 + g2 * g2 + a0 * a0 + a1 * a1 + a2 * a2 + t) or (
            win and t <= win[-1][0]
        ):
            self.clear()
            return False
        x = (g0, g1, g2, g0 * g0, g1 * g1, g2 * g2, a0, a1, a2, a0 * a0, a1 * a1, a2 * a2)
        win.append((t, x))
        S = self.sums
        for k in range(12):
            S[k] += x[k]
        while len(win) > 2 and t - win[1][0] >= self.window_s:
            old = win.popleft()[1]
            for k in range(12):
                S[k] -= old[k]
        n = len(win)
        if n < 3 or t - win[0][0] < self.window_s:
            return False
        m = [v / n for v in S]
        vg, va = self.gyr_std**2, self.acc_std**2
        # (squares with ``**``: the compiled learner, sensors/calibration/learner_kernel.py, matches
        # them to the bit)
        return (
            all(m[3 + k] - m[k] ** 2 < vg for k in range(3))
            and all(m[9 + k] - m[6 + k] ** 2 < va for k in range(3))
            and math.sqrt(m[0] ** 2 + m[1] ** 2 + m[2] ** 2) < self.max_rate
            and abs(math.sqrt(m[6] ** 2 + m[7] ** 2 + m[8] ** 2) - self.g) < self.g_tolerance * self.g
        )

    @property
    def full(self) -> bool:
        """The window spans ``window_s`` (a verdict of still or not is then made)."""
        win = self.window
        return len(win) >= 3 and win[-1][0] - win[0][0] >= self.window_s

    def mean_acc(self) -> tuple[float, float, float]:
        """The window's mean specific force (m/s²; NaN when empty)."""
        n = len(self.window)
        if n == 0:
            return (math.nan, math.nan, math.nan)
        return (self.sums[6] / n, self.sums[7] / n, self.sums[8] / n)
