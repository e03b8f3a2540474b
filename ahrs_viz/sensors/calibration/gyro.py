"""Gyroscope bias: fitted over a recording's still periods, or learnt live at rest."""

from __future__ import annotations

import collections
import math

import numpy as np

from ...rest import MIN_REST_S, REST_ACC_STD, REST_GYR_STD, RestDetector, detect_rest, runs
from ...samples import GRAVITY
from .models import CalibrationError, GyroCalibration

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

    def __init__(
        self,
        window_s: float = LEARN_WINDOW_S,
        gyr_std: float = REST_GYR_STD,
        acc_std: float = REST_ACC_STD,
        min_rest_s: float = LEARN_MIN_REST_S,
        max_bias: float = LEARN_MAX_BIAS,
        g_tolerance: float = LEARN_G_TOLERANCE,
        g: float = GRAVITY,
    ) -> None:
        self.rest = RestDetector(window_s, gyr_std, acc_std, max_rate=max_bias, g_tolerance=g_tolerance, g=g)
        self.min_rest_s = min_rest_s
        self.bias: np.ndarray | None = None  # rad/s, once a still period has given one
        self.bias_rest_s = 0.0  # how long the still period behind ``bias`` lasted
        self.periods = 0  # still periods that gave a bias
        self.calibrating = False
        self._period = [0.0] * 4  # current still period: n, Σω
        self._period_t0 = math.nan
        self._counted = False

    # the detector's window and sums: the state the compiled run copies in and out
    @property
    def _win(self) -> collections.deque:
        return self.rest.window

    @property
    def _sum(self) -> list[float]:
        return self.rest.sums

    def _end_period(self) -> None:
        self._period[:] = [0.0] * 4
        self._period_t0 = math.nan
        self._counted = False
        self.calibrating = False

    def feed(self, t: float, gyr, acc, speed: float | None = None) -> bool:
        """One sample (rad/s, m/s², m/s); returns whether it is calibrating (measuring a still period)."""
        t = float(t)
        g0, g1, g2 = float(gyr[0]), float(gyr[1]), float(gyr[2])
        if speed is not None and abs(speed) >= LEARN_MAX_SPEED:
            self.rest.clear()
            self._end_period()
            return False
        if not self.rest.feed(t, g0, g1, g2, float(acc[0]), float(acc[1]), float(acc[2])):
            self._end_period()
            return False
        win = self.rest.window
        n = len(win)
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
        st = np.array(
            [
                self._period_t0,
                float(self._counted),
                float(self.calibrating),
                self.bias_rest_s,
                float(self.periods),
                0.0 if self.bias is None else 1.0,
                *((math.nan,) * 3 if self.bias is None else self.bias),
            ]
        )
        r = self.rest
        P = np.array([r.window_s, r.gyr_std**2, r.acc_std**2, self.min_rest_s, r.max_rate, r.g_tolerance, r.g, 2.0])
        S, period = np.array(self._sum), np.array(self._period)
        out = np.empty((n, 3))
        head, tail = kern.learn(
            np.ascontiguousarray(t, dtype=float),
            np.ascontiguousarray(gyr, dtype=float),
            np.ascontiguousarray(acc, dtype=float),
            P,
            win_t,
            win_x,
            0,
            len(old),
            S,
            period,
            st,
            sys.version_info >= (3, 12),
            out,
        )
        self.rest.window = collections.deque(
            (float(win_t[j]), tuple(float(v) for v in win_x[j])) for j in range(head, tail)
        )
        self._sum[:] = [float(v) for v in S]
        self._period[:] = [float(v) for v in period]
        self._period_t0 = float(st[kern.T0])
        self._counted = bool(st[kern.COUNTED])
        self.calibrating = bool(st[kern.CALIBRATING])
        self.bias_rest_s = float(st[kern.REST_S])
        self.periods = int(st[kern.PERIODS])
        if st[kern.HAS_BIAS]:
            b = st[kern.BIAS : kern.BIAS + 3]
            if self.bias is None or not np.array_equal(b, self.bias):
                self.bias = b.copy()
        return out


def fit_gyro_bias(
    t,
    gyr,
    acc,
    temp=None,
    *,
    rest: np.ndarray | None = None,
    temp_ref_c: float | None = None,
    min_temp_span_c: float = MIN_TEMP_SPAN_C,
    **rest_options,
) -> GyroCalibration:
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
            "device untouched for a few seconds while recording"
        )
    rest_s = float(sum(t[b - 1] - t[a] for a, b in runs(rest)))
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
