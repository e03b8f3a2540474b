"""The seed's position Kalman filter (chapter 7): noisy position fixes in, a smoothed track out.

The thesis' point: a GPS "with 10 m accuracy" makes a still receiver look as if it moved; a Kalman
filter keeps the real motion and drops the jumps. Its equations (seed eqs. 7.5-7.9)::

    predict   x⁻ = A x⁺ (7.5)            P⁻ = A P⁺ Aᵀ + Q (7.6)
    correct   K = P⁻ Hᵀ (H P⁻ Hᵀ + R)⁻¹ (7.7)
              x⁺ = x⁻ + K (z − H x⁻) (7.8)   P⁺ = (I − K H) P⁻ (7.9)

with the state ``[position, velocity, acceleration]`` on each axis and ``H`` measuring the position.

Two models of the motion (``A``, ``Q``):

- ``seed``: the thesis' MATLAB function as printed (:class:`SeedKalman`, :func:`seed_matrices`):
  ``x += vx·dt``, ``vx += ax·dt``, ``ax`` constant, ``Q = I`` per step whatever ``dt``,
  ``R = 1000 I``, starting from ``x = 0``, ``P = 0``. Its ``A`` simplifies the constant-acceleration
  model: position gets ``v·dt`` but not ``½a·dt²`` (so the acceleration reaches the position only one
  step late, through the velocity), and ``Q`` has no units (the same for 0.2 s as for 2 s). The
  printed listing never defines ``dt`` (MathWorks' example it follows has ``dt = 1``); here it is
  the time between fixes.
- ``ca`` (the default): the constant-acceleration ("Wiener-process acceleration") model, Bar-Shalom,
  Li and Kirubarajan, *Estimation with Applications to Tracking and Navigation* (2001) §6.2.3,
  eqs. 6.2.3-4 and 6.2.3-8: ``A = [[1, dt, dt²/2], [0, 1, dt], [0, 0, 1]]`` and white jerk of
  spectral density ``q = jerk²`` giving ``Q = q [[dt⁵/20, dt⁴/8, dt³/6], [dt⁴/8, dt³/3, dt²/2],
  [dt³/6, dt²/2, dt]]``; ``R = accuracy²`` (m²). ``jerk`` (m/s² per √s) says how fast the acceleration
  may change: the acceleration wanders by about ``jerk`` m/s² in one second.

Fixes come at any times: each prediction spans the real ``dt`` since the previous fix, so a dropped
fix only means a longer prediction (and a larger ``P``). A fix missing one axis (no altitude)
corrects the others; the axes are independent (``Q`` and ``R`` are diagonal across axes), so each is
a 3-state filter. After a gap longer than :data:`RESET_S` the filter starts again from the next fix.

:func:`track` runs the filter over fixes and gives the state at any times: causal (each time sees
only the fixes up to it: what a live correction can use) or smoothed (Rauch-Tung-Striebel, Rauch,
Tung and Striebel, AIAA J. 3(8), 1965, over the whole file: for ``ahrs-viz track``). Pure: arrays in,
arrays out.
"""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

SEED, CA = "seed", "ca"
MODELS = (CA, SEED)
DEFAULT_ACCURACY_M = 10.0  # the seed's GPS "with 10 m accuracy" (taken as 1σ on each horizontal axis)
VERTICAL_FACTOR = 1.5  # receivers' vertical error is about 1.5× their horizontal one
DEFAULT_JERK = 10.0  # m/s² per √s: an aircraft's manoeuvres (docs/track.md: the choice)
DEFAULT_VELOCITY_ACCURACY = 0.2  # m/s per axis: a receiver's Doppler velocity (datasheets: 0.05-0.1 m/s)
RESET_S = 30.0  # s: after a gap this long the motion since is unknown; start again
MAX_AGE_S = 2.0  # s: a causal state predicted further than this past its last fix is not given
CHUNK = 100_000  # times evaluated at once by track()
STEEP_START, STEEP_END = math.sin(math.radians(15.0)), math.sin(math.radians(30.0))  # path angle
LEAK = 0.1  # the share of the acceleration across the path that a lagging estimate puts along it
MIN_SPEED = 0.5  # m/s: below this the direction of motion (course, along-track acceleration) is noise
INIT_SPEED_SIGMA = 100.0  # m/s: nothing is known of the velocity before the second fix
INIT_ACCEL_SIGMA = 20.0  # m/s²


# --------------------------------------------------------------------------- the seed's filter


def seed_matrices(dt: float = 1.0):
    """``A, H, Q, R`` of the thesis' MATLAB ``kalmanfilter`` (state ``[x, y, vx, vy, ax, ay]``)."""
    A = np.array(
        [
            [1, 0, dt, 0, 0, 0],
            [0, 1, 0, dt, 0, 0],
            [0, 0, 1, 0, dt, 0],
            [0, 0, 0, 1, 0, dt],
            [0, 0, 0, 0, 1, 0],
            [0, 0, 0, 0, 0, 1],
        ],
        dtype=float,
    )
    H = np.array([[1, 0, 0, 0, 0, 0], [0, 1, 0, 0, 0, 0]], dtype=float)
    return A, H, np.eye(6), 1000.0 * np.eye(2)


class SeedKalman:
    """The thesis' ``y = kalmanfilter(z)`` as printed, its persistent ``x_est``, ``p_est`` kept here."""

    def __init__(self) -> None:
        self.x_est = np.zeros(6)
        self.p_est = np.zeros((6, 6))
        self.gain = np.zeros((6, 2))

    def step(self, z, dt: float = 1.0) -> np.ndarray:
        A, H, Q, R = seed_matrices(dt)
        x_prd = A @ self.x_est
        p_prd = A @ self.p_est @ A.T + Q
        S = H @ p_prd.T @ H.T + R
        B = H @ p_prd.T
        self.gain = np.linalg.solve(S, B).T  # klm_gain = (S \ B)'
        self.x_est = x_prd + self.gain @ (np.asarray(z, dtype=float) - H @ x_prd)
        self.p_est = p_prd - self.gain @ H @ p_prd
        return H @ self.x_est


# --------------------------------------------------------------------------- the per-axis models


@dataclass(frozen=True)
class TrackModel:
    """How the track is filtered. ``accuracy_m``: the receiver's stated accuracy (1σ, m, each
    horizontal axis); ``vertical_m``: its vertical one (None: 1.5×); ``jerk``: the ca model's process
    noise (m/s² per √s); ``velocity_m_s``: the receiver's velocity accuracy (1σ per axis; None: the
    positions only); ``model``: ``ca`` or ``seed`` (which ignores them all: Q = I, R = 1000, H the
    position)."""

    model: str = CA
    accuracy_m: float = DEFAULT_ACCURACY_M
    vertical_m: float | None = None
    jerk: float = DEFAULT_JERK
    velocity_m_s: float | None = DEFAULT_VELOCITY_ACCURACY  # m/s per axis; None: positions only

    def __post_init__(self) -> None:
        if self.model not in MODELS:
            raise ValueError(f"track model {self.model!r}: known are {', '.join(MODELS)}")
        for name in ("accuracy_m", "jerk") + tuple(
            n for n in ("vertical_m", "velocity_m_s") if getattr(self, n) is not None
        ):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and 0 < v <= 1e4):  # also refuses NaN
                raise ValueError(f"track {name} {v!r}: must be a number above 0 and at most 10000")

    def transition(self, dt: ArrayLike) -> np.ndarray:
        """(..., 3, 3) ``A`` over ``dt``."""
        dt = np.asarray(dt, dtype=float)
        A = np.zeros(dt.shape + (3, 3))
        A[..., 0, 0] = A[..., 1, 1] = A[..., 2, 2] = 1.0
        A[..., 0, 1] = A[..., 1, 2] = dt
        if self.model == CA:
            A[..., 0, 2] = 0.5 * dt * dt
        return A

    def noise(self, dt: ArrayLike) -> np.ndarray:
        """(..., 3, 3) ``Q`` over ``dt``."""
        dt = np.asarray(dt, dtype=float)
        if self.model == SEED:
            return np.broadcast_to(np.eye(3), dt.shape + (3, 3)).copy()
        d2, d3, d4, d5 = dt**2, dt**3, dt**4, dt**5
        Q = np.stack(
            [
                np.stack([d5 / 20, d4 / 8, d3 / 6], -1),
                np.stack([d4 / 8, d3 / 3, d2 / 2], -1),
                np.stack([d3 / 6, d2 / 2, dt], -1),
            ],
            -2,
        )
        return self.jerk**2 * Q

    def variances(self) -> np.ndarray:
        """``R`` (m²) of the north, east and down axes."""
        if self.model == SEED:
            return np.full(3, 1000.0)
        v = self.accuracy_m * VERTICAL_FACTOR if self.vertical_m is None else self.vertical_m
        return np.array([self.accuracy_m**2, self.accuracy_m**2, v**2])


# --------------------------------------------------------------------------- the filter


@dataclass
class FilterRun:
    """The filter at each fix (after merging fixes of the same time): times (K,), measurements
    (K, 3) with NaN where an axis had none, predicted and corrected states (K, 3 axes, 3) and
    covariances (K, 3, 3, 3), the gains (K, 3, 3) and whether the filter (re)started at the fix."""

    t: np.ndarray
    z: np.ndarray
    x_prior: np.ndarray
    P_prior: np.ndarray
    x_post: np.ndarray
    P_post: np.ndarray
    gain: np.ndarray
    start: np.ndarray
    model: TrackModel


def merge_fixes(t, pos) -> tuple[np.ndarray, np.ndarray]:
    """Fixes sorted by time, one per time (sentences of the same instant, RMC and GGA, carry the
    same position: the first finite value of each column is kept); rows with nothing dropped."""
    t = np.asarray(t, dtype=float).reshape(-1)
    pos = np.asarray(pos, dtype=float)
    pos = pos.reshape(len(t), pos.shape[-1] if pos.ndim > 1 else 3)
    keep = np.isfinite(t) & np.any(np.isfinite(pos), axis=1)
    t, pos = t[keep], pos[keep]
    order = np.argsort(t, kind="stable")
    t, pos = t[order], pos[order]
    if len(t) == 0:
        return t, pos
    ut = np.unique(t)
    out = np.full((len(ut), pos.shape[1]), np.nan)
    group = np.searchsorted(ut, t)
    for axis in range(pos.shape[1]):  # the first finite value of each column in each group
        ok = np.isfinite(pos[:, axis])
        g, idx = np.unique(group[ok], return_index=True)
        out[g, axis] = pos[ok, axis][idx]
    return ut, out


def run_filter(t, pos, model: TrackModel | None = None, vel=None) -> FilterRun:
    """The filter over fixes at times ``t`` (s) with positions ``pos`` (N, 3: north, east, down, m;
    NaN where unknown), merged by :func:`merge_fixes`. ``vel`` (N, 3, m/s, NaN where unknown): the
    receiver's own velocity (RMC's speed and course, from the carrier's Doppler shift: far better
    than differenced positions), a second measurement ``H = [0, 1, 0]`` on each axis when the model
    has a ``velocity_m_s`` accuracy; the seed's model measures the position only, as printed."""
    model = model or TrackModel()
    width = 3 if vel is None else 6
    both = np.asarray(pos, dtype=float).reshape(-1, 3)
    if vel is not None:
        both = np.column_stack([both, np.asarray(vel, dtype=float).reshape(-1, 3)])
    t, zz = merge_fixes(t, both)
    z = zz[:, :3]
    zv = (
        zz[:, 3:6]
        if width == 6 and model.model != SEED and model.velocity_m_s is not None
        else np.full((len(t), 3), np.nan)
    )
    k = len(t)
    R = model.variances()
    Rv = (model.velocity_m_s or 1.0) ** 2
    x_prior = np.zeros((k, 3, 3))
    P_prior = np.zeros((k, 3, 3, 3))
    x_post = np.zeros((k, 3, 3))
    P_post = np.zeros((k, 3, 3, 3))
    gain = np.zeros((k, 3, 3))
    start = np.zeros(k, dtype=bool)
    dts = np.diff(t, prepend=t[0] if k else 0.0)
    A_all, Q_all = model.transition(dts), model.noise(dts)
    x = np.zeros((3, 3))
    P = np.zeros((3, 3, 3))
    started = np.zeros(3, dtype=bool)
    for i in range(k):
        if i > 0 and dts[i] > RESET_S:
            started[:] = False
        if model.model == SEED:
            if i == 0:  # x_est = zeros(6, 1), p_est = zeros(6, 6), then the first prediction
                x, P = np.zeros((3, 3)), np.zeros((3, 3, 3))
            A, Q = model.transition(1.0 if i == 0 else dts[i]), np.eye(3)
            x = x @ A.T
            P = A @ P @ A.T + Q
        else:
            x = x @ A_all[i].T
            P = A_all[i] @ P @ A_all[i].T + Q_all[i]
        x_prior[i], P_prior[i] = x, P
        x, P = x.copy(), P.copy()
        gain[i], start[i] = _correct_fix(x, P, started, z[i], zv[i], R, Rv, model.model == SEED)
        x_post[i], P_post[i] = x, P
    return FilterRun(t, z, x_prior, P_prior, x_post, P_post, gain, start, model)


_P0 = np.diag([0.0, INIT_SPEED_SIGMA**2, INIT_ACCEL_SIGMA**2])


def _correct_fix(x, P, started, z, zv, R, Rv: float, seed: bool) -> tuple[np.ndarray, bool]:
    """One fix's corrections, in place: on each axis its position ``z`` (R) then its velocity ``zv``
    (Rv), NaN where it has none (independent noises: one scalar correction after the other). The
    first position of an axis starts it (the seed's model starts from zero instead). The position
    gains (3, 3) and whether an axis started."""
    gain = np.zeros((3, 3))
    began = False
    for a in range(3):
        if not math.isfinite(z[a]):
            if math.isfinite(zv[a]) and started[a]:
                _correct(x[a], P[a], 1, zv[a], Rv)
            continue
        if not seed and not started[a]:  # the first fix of an axis: its position, the rest unknown
            x[a] = (z[a], 0.0, 0.0)
            P[a] = _P0 + np.diag([R[a], 0.0, 0.0])
            started[a] = began = True
            gain[a] = (1.0, 0.0, 0.0)
        else:
            gain[a] = _correct(x[a], P[a], 0, z[a], R[a])
        if math.isfinite(zv[a]):
            _correct(x[a], P[a], 1, zv[a], Rv)
    return gain, began


def _correct(x, P, row: int, z: float, r: float) -> np.ndarray:
    """Eqs. 7.7-7.9 for one scalar measurement of state ``row`` (``H`` picks it), in place; the gain."""
    s = P[row, row] + r  # H P⁻ Hᵀ + R
    K = P[:, row] / s  # (7.7)
    x += K * (z - x[row])  # (7.8)
    P -= np.outer(K, P[row, :])  # (7.9): (I − K H) P⁻
    P[:] = 0.5 * (P + P.T)
    return K


def smooth(run: FilterRun) -> tuple[np.ndarray, np.ndarray]:
    """Rauch-Tung-Striebel over the fixes: the states (K, 3, 3) and covariances given every fix.
    Each backward step ``C = P⁺ₖ Aᵀ (P⁻ₖ₊₁)⁻¹``, ``xₖ = x⁺ₖ + C (xₖ₊₁ − x⁻ₖ₊₁)``,
    ``Pₖ = P⁺ₖ + C (Pₖ₊₁ − P⁻ₖ₊₁) Cᵀ``; a restart (gap) cuts the chain."""
    k = len(run.t)
    xs, Ps = run.x_post.copy(), run.P_post.copy()
    if k < 2:
        return xs, Ps
    dts = np.diff(run.t)
    A_all = run.model.transition(dts)
    for i in range(k - 2, -1, -1):
        if dts[i] > RESET_S:
            continue
        A = A_all[i]
        for a in range(3):
            prior = run.P_prior[i + 1, a]
            if not np.all(np.isfinite(prior)) or prior[0, 0] <= 0:
                continue
            C = run.P_post[i, a] @ A.T @ np.linalg.pinv(prior)
            xs[i, a] = run.x_post[i, a] + C @ (xs[i + 1, a] - run.x_prior[i + 1, a])
            Ps[i, a] = run.P_post[i, a] + C @ (Ps[i + 1, a] - prior) @ C.T
    return xs, Ps


@dataclass
class Track:
    """Position (N, 3), velocity (N, 3) and acceleration (N, 3) in north, east, down at times ``t``,
    NaN where the track has nothing (before the first fix, too long after the last)."""

    t: np.ndarray
    pos: np.ndarray
    vel: np.ndarray
    acc: np.ndarray
    cov: np.ndarray | None = None  # (N, 3 axes, 3, 3) of a causal track: the filter's P at each time

    @property
    def ground_speed(self) -> np.ndarray:
        return np.hypot(self.vel[:, 0], self.vel[:, 1])

    def _shrunk(self, x: np.ndarray, var: np.ndarray) -> np.ndarray:
        """``x·x²/(x² + σ²)``: an estimate no larger than its own noise counts for little (the
        Wiener factor of a zero-mean prior), so a vertical velocity or an acceleration the fixes
        cannot tell from noise does not feed the correction its noise."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(x * x + var > 0, x * x * x / (x * x + var), 0.0)

    @property
    def speed(self) -> np.ndarray:
        """The speed along the path (m/s) for the centripetal correction: 3-D where the fixes had an
        altitude (the vertical velocity shrunk by its variance when the track is causal: an altitude
        is noisier than a horizontal position and NMEA carries no vertical velocity), else the ground
        speed."""
        v = np.where(np.isfinite(self.vel), self.vel, 0.0)
        if self.cov is not None:
            v[:, 2] = self._shrunk(v[:, 2], np.nan_to_num(self.cov[:, 2, 1, 1]))
        out = np.linalg.norm(v, axis=1)
        return np.where(np.all(np.isfinite(self.vel[:, :2]), axis=1), out, np.nan)

    @property
    def course_deg(self) -> np.ndarray:
        """Course over ground from true north (degrees, 0-360); NaN below :data:`MIN_SPEED`."""
        c = np.degrees(np.arctan2(self.vel[:, 1], self.vel[:, 0])) % 360.0
        return np.where(self.ground_speed >= MIN_SPEED, c, np.nan)

    @property
    def speed_dot(self) -> np.ndarray:
        """The along-track acceleration ``v̇ = v·a/|v|`` (m/s²); 0 below :data:`MIN_SPEED`. Of a
        causal track (for the live correction) the vertical, from altitudes alone, is mostly noise:
        its velocity and acceleration are shrunk by their variances, ``v̇`` fades out between 15° and
        30° of path angle, and is shrunk by its vertical part's variance ``u_d² P_aa,d``. (Without
        these the altitude's noise and lag cost more than ``v̇`` gives: benchmarks/centripetal.py.)"""
        v = np.where(np.isfinite(self.vel), self.vel, 0.0)
        a = np.where(np.isfinite(self.acc), self.acc, 0.0)
        if self.cov is not None:  # the vertical only: north and east are measured well (RMC)
            c = np.nan_to_num(self.cov)
            v[:, 2], a[:, 2] = self._shrunk(v[:, 2], c[:, 2, 1, 1]), self._shrunk(a[:, 2], c[:, 2, 2, 2])
        s = np.linalg.norm(v, axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            u = np.where(s[:, None] >= MIN_SPEED, v / np.maximum(s, MIN_SPEED)[:, None], 0.0)
        out = np.einsum("ni,ni->n", u, a)
        if self.cov is not None:
            # a steep path's v̇ hangs on the vertical acceleration, which altitudes give late: none
            # beyond STEEP_END of climb or dive, all of it up to STEEP_START
            out = out * np.clip((STEEP_END - np.abs(u[:, 2])) / (STEEP_END - STEEP_START), 0.0, 1.0)
            # and by a bound of the leak of the acceleration across the path into it: a filter's
            # acceleration lags its velocity in a turn, so some of the centripetal part looks along it
            across = a - out[:, None] * u
            leak = (LEAK * np.linalg.norm(across, axis=1)) ** 2
            out = self._shrunk(out, u[:, 2] ** 2 * np.nan_to_num(self.cov[:, 2, 2, 2]) + leak)
        return np.where(np.isfinite(self.speed), out, np.nan)


def track(
    t_fix,
    pos,
    times=None,
    model: TrackModel | None = None,
    *,
    smoothed: bool = False,
    max_age_s: float = MAX_AGE_S,
    run: FilterRun | None = None,
) -> Track:
    """The track at ``times`` (default: the fixes' own) from fixes at ``t_fix`` with positions ``pos``
    (N, 3: north, east, down; NaN where unknown).

    Causal (``smoothed=False``): the last corrected state before each time, predicted over the real
    time since (exactly what a live filter knows then); NaN more than ``max_age_s`` after the last fix.
    Smoothed: the RTS state at the fixes, and between two fixes the RTS interpolation
    ``x = x_f + C (x_s,k+1 − x⁻ₖ₊₁)`` of the state predicted from the earlier one (``C = P_f A(σ)ᵀ
    (P⁻ₖ₊₁)⁻¹``); NaN farther than ``max_age_s`` from both neighbours. ``seed`` is causal only.
    """
    run = run or run_filter(t_fix, pos, model)
    if times is None:
        times = run.t
    times = np.asarray(times, dtype=float).reshape(-1)
    xs = smooth(run)[0] if smoothed and run.model.model != SEED and len(run.t) else None
    if len(times) <= CHUNK:
        return _track_at(run, times, xs, max_age_s)
    # in chunks: a long file's per-time covariances (27 numbers a time) stay bounded in memory
    parts = [_track_at(run, times[i : i + CHUNK], xs, max_age_s) for i in range(0, len(times), CHUNK)]
    cov = None if parts[0].cov is None else np.concatenate([p.cov for p in parts])
    pos, vel, acc = (np.concatenate([getattr(p, k) for p in parts]) for k in ("pos", "vel", "acc"))
    return Track(times, pos, vel, acc, cov)


def _track_at(run: FilterRun, times: np.ndarray, xs, max_age_s: float) -> Track:
    """:func:`track` at ``times``; ``xs``: the smoothed states (None: causal)."""
    m = run.model
    n = len(times)
    out = np.full((n, 3, 3), np.nan)
    if len(run.t) == 0:
        return Track(times, out[:, :, 0], out[:, :, 1], out[:, :, 2])
    i = np.searchsorted(run.t, times, side="right") - 1  # the last fix at or before each time
    has = (i >= 0) & np.isfinite(times)
    ic = np.clip(i, 0, None)
    tau = np.where(has, times - run.t[ic], 0.0)
    # axes never measured stay NaN
    measured = np.maximum.accumulate(np.isfinite(run.z), axis=0)[ic]  # (n, 3)
    A = m.transition(tau)
    xf = np.einsum("nij,naj->nai", A, run.x_post[ic])
    if xs is None:
        ok = has & (tau <= max_age_s)
        out[ok] = xf[ok]
        cov = np.full((n, 3, 3, 3), np.nan)
        cov[ok] = (np.einsum("nij,najk,nlk->nail", A, run.P_post[ic], A) + m.noise(tau)[:, None])[ok]
    else:
        cov = None
        k = len(run.t)
        nxt = np.clip(ic + 1, 0, k - 1)
        sigma = np.where(has & (ic + 1 < k), run.t[nxt] - times, np.inf)
        inside = has & np.isfinite(sigma) & (tau > 0) & (run.t[nxt] - run.t[ic] <= RESET_S)
        res = np.where(has[:, None, None], xf, np.nan)
        exact = has & (tau == 0)
        res[exact] = xs[ic[exact]]
        if np.any(inside):
            j = np.flatnonzero(inside)
            Pf = np.einsum("nij,najk,nlk->nail", A[j], run.P_post[ic[j]], A[j]) + m.noise(tau[j])[:, None]
            As = m.transition(sigma[j])
            Pn = run.P_prior[nxt[j]]
            C = np.einsum("naij,nkj,nakl->nail", Pf, As, np.linalg.pinv(Pn))
            res[j] = xf[j] + np.einsum("naij,naj->nai", C, xs[nxt[j]] - run.x_prior[nxt[j]])
        after = has & ~np.isfinite(sigma)
        near = np.minimum(tau, sigma)
        res[after] = xf[after]
        ok = has & (near <= max_age_s)
        out[ok] = res[ok]
    out[~np.broadcast_to(measured[:, :, None], out.shape)] = np.nan
    return Track(times, out[:, :, 0], out[:, :, 1], out[:, :, 2], cov)


class LiveTrack:
    """The filter fed one sentence at a time (a live receiver), asked for the speed at any later time.

    ``feed(t, lat, lon, alt, speed, course, key)``: one sentence's fix at host time ``t`` (s); RMC
    and GGA of the same instant share ``key`` (their UTC time) and are one fix: the second only adds
    what the first lacked (GGA's altitude, RMC's velocity). Positions go into the local plane at the
    first fix. ``at(t)`` gives the causal speed along the path and ``v̇`` (m/s, m/s²; None, None more
    than ``max_age_s`` after the last fix), as :func:`track` does offline, recomputed at most every
    ``refresh_s`` (speed changes slowly; the live path's per-sample cost stays a comparison).
    Not thread-safe: the caller holds a lock between the thread that feeds and the one that asks."""

    def __init__(
        self, model: TrackModel | None = None, max_age_s: float = MAX_AGE_S, refresh_s: float = 0.05, history: int = 600
    ) -> None:
        self.model = model or TrackModel()
        self.max_age_s, self.refresh_s = max_age_s, refresh_s
        self.origin: tuple[float, float, float] | None = None
        self.x = np.zeros((3, 3))
        self.P = np.zeros((3, 3, 3))
        self.started = np.zeros(3, dtype=bool)
        self.t: float | None = None
        self.fixes = 0
        self._key = None
        self._applied = np.zeros(6, dtype=bool)  # which of n, e, d, vn, ve, vd this fix has given
        self._cache: tuple[list, list, list] | None = None
        # the last fixes' filter states, for a view of predict/correct (bounded: a long flight stays small)
        self.history: collections.deque = collections.deque(maxlen=history)

    def feed(self, t, lat, lon, alt=None, speed=None, course=None, key=None) -> None:
        from ..earth import local_ned

        if t is None or not math.isfinite(t) or lat is None or lon is None:
            return
        if self.origin is None:
            _, self.origin = local_ned([lat], [lon], [math.nan if alt is None else alt])
            if not math.isfinite(self.origin[2]):
                self.origin = (self.origin[0], self.origin[1], 0.0)
        pos, _ = local_ned([lat], [lon], [math.nan if alt is None else alt], self.origin)
        z = np.full(6, np.nan)
        z[:3] = pos[0]
        if speed is not None and course is not None and math.isfinite(speed) and math.isfinite(course):
            c = math.radians(course)
            z[3:5] = (speed * math.cos(c), speed * math.sin(c))
        m = self.model
        same = key is not None and key == self._key and self.t is not None
        prior = (self.x.copy(), self.P.copy()) if same and self.history else None
        if not same:
            if self.t is not None and t > self.t:
                dt = t - self.t
                if dt > RESET_S:
                    self.started[:] = False
                A = m.transition(dt)
                self.x = self.x @ A.T
                self.P = A @ self.P @ A.T + m.noise(dt)
            self.t = max(t, self.t) if self.t is not None else t
            self._key, self._applied = key, np.zeros(6, dtype=bool)
            self.fixes += 1
        z[self._applied] = np.nan  # what this fix already gave
        self._applied |= np.isfinite(z)
        zv = z[3:] if m.velocity_m_s is not None else np.full(3, np.nan)
        if prior is None:
            prior = (self.x.copy(), self.P.copy())
        gain, began = _correct_fix(
            self.x, self.P, self.started, z[:3], zv, m.variances(), (m.velocity_m_s or 1.0) ** 2, m.model == SEED
        )
        if same and self.history:  # the second sentence of a fix completes the first's record
            t0, z0, xp, Pp, _, _, g0, b0 = self.history.pop()
            z = np.where(np.isfinite(z0), z0, z[:3])
            self.history.append((t0, z, xp, Pp, self.x.copy(), self.P.copy(), np.where(g0 != 0, g0, gain), b0 or began))
        else:
            self.history.append((self.t, z[:3].copy(), *prior, self.x.copy(), self.P.copy(), gain, began))
        self._cache = self._ahead()  # here, in the thread that feeds: a sample's at() is a lookup

    def run(self) -> FilterRun:
        """The last fixes (up to ``history``) as a :class:`FilterRun`, for the dashboard."""
        h = list(self.history)
        if not h:
            e = np.zeros((0, 3, 3))
            return FilterRun(
                np.zeros(0),
                np.zeros((0, 3)),
                e,
                np.zeros((0, 3, 3, 3)),
                e,
                np.zeros((0, 3, 3, 3)),
                e,
                np.zeros(0, dtype=bool),
                self.model,
            )
        cols = [np.array([r[k] for r in h]) for k in range(8)]
        z, x_prior, P_prior, x_post, P_post, gain = cols[1:7]
        return FilterRun(
            cols[0].astype(float), z, x_prior, P_prior, x_post, P_post, gain, cols[7].astype(bool), self.model
        )

    def at(self, t: float) -> tuple[float | None, float | None]:
        if self._cache is None:
            self._cache = self._ahead()
        if self._cache is None or self.t is None:
            return None, None
        tau = t - self.t
        if not (0.0 <= tau <= self.max_age_s):
            return None, None
        grid, speed, dot = self._cache
        k = min(int(tau / self.refresh_s), len(grid) - 2)  # linear between the grid's points
        f = (tau - grid[k]) / self.refresh_s
        return speed[k] + f * (speed[k + 1] - speed[k]), dot[k] + f * (dot[k + 1] - dot[k])

    def _ahead(self):
        """The causal speed and v̇ from the last fix to ``max_age_s`` after it, every ``refresh_s``:
        computed once a fix (in the thread that feeds), so a sample's ``at`` is a lookup."""
        if self.t is None or not self.started[:2].all():
            return None
        grid = np.arange(0.0, self.max_age_s + 2 * self.refresh_s, self.refresh_s)
        A = self.model.transition(grid)
        x = np.einsum("nij,aj->nai", A, self.x)
        P = np.einsum("nij,ajk,nlk->nail", A, self.P, A) + self.model.noise(grid)[:, None]
        x[:, ~self.started] = np.nan
        ahead = Track(grid, x[:, :, 0], x[:, :, 1], x[:, :, 2], P)
        speed, dot = np.nan_to_num(ahead.speed), np.nan_to_num(ahead.speed_dot)
        return grid.tolist(), speed.tolist(), dot.tolist()
