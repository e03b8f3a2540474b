"""Accelerometer six-position calibration: the poses, the fits and the guided session a GUI drives."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np

from ...rest import MIN_REST_S, REST_ACC_STD, REST_GYR_STD, RestDetector, detect_rest, runs
from ...samples import GRAVITY
from .models import AccelCalibration, CalibrationError, _finite_rows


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


def fit_six_position(
    pose_samples: Sequence | Mapping, g: float = GRAVITY, max_std: float = 2 * REST_ACC_STD
) -> AccelCalibration:
    """Per-axis bias and scale from the samples of six still poses (each axis up once and down once).

    ``pose_samples``: the accelerometer samples (n, 3) of each pose, in any order (a mapping's keys
    are only names for messages); more than six poses refine the fit. The classic six-position
    formulas give the start, ``bᵢ = (uᵢ + dᵢ)/2`` and ``sᵢ = 2g/(uᵢ − dᵢ)`` with ``uᵢ``, ``dᵢ`` the axis's
    mean reading pointing up and down; Gauss-Newton then solves ``|s ⊙ (āⱼ − b)| = g`` over the pose
    means āⱼ, so poses a few degrees off their axis cost nothing.
    """
    items = (
        list(pose_samples.items())
        if isinstance(pose_samples, Mapping)
        else [(f"pose {i + 1}", s) for i, s in enumerate(pose_samples)]
    )
    means: list[np.ndarray] = []
    found: dict[str, list[np.ndarray]] = {}
    kept: list[np.ndarray] = []
    for name, s in items:
        s = _finite_rows(s)
        if len(s) == 0:
            raise CalibrationError(f"{name}: no samples")
        if np.max(s.std(axis=0)) > max_std:
            raise CalibrationError(
                f"{name}: the device was not still (accelerometer varies by "
                f"{np.max(s.std(axis=0)):.2f} m/s², more than {max_std:g})"
            )
        mean = s.mean(axis=0)
        pose = classify_pose(mean)
        if pose is None:
            raise CalibrationError(
                f"{name}: not one of the six poses (no axis within {POSE_TOLERANCE_DEG:g}° of vertical)"
            )
        found.setdefault(pose.name, []).append(mean)
        means.append(mean)
        kept.append(s)
    missing = [p.name for p in POSES if p.name not in found]
    if missing:
        raise CalibrationError(
            f"missing pose(s): {', '.join(missing)} (six still poses are needed: "
            "each axis pointing up once and down once)"
        )
    b, s = np.zeros(3), np.ones(3)
    for i in range(3):
        up = float(np.mean([m[i] for p in POSES if p.direction[i] > 0 for m in found[p.name]]))
        down = float(np.mean([m[i] for p in POSES if p.direction[i] < 0 for m in found[p.name]]))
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
    return AccelCalibration(
        (float(b[0]), float(b[1]), float(b[2])), (float(s[0]), float(s[1]), float(s[2])), residual, len(means)
    )


def fit_accel_from_rest(t, gyr, acc, g: float = GRAVITY, **rest_options) -> AccelCalibration:
    """Six-position calibration from a recording: the longest still period in each pose."""
    t = np.asarray(t, dtype=float)
    acc = np.asarray(acc, dtype=float).reshape(len(t), 3)
    rest = detect_rest(t, gyr, acc, **rest_options)
    best: dict[str, tuple[int, int]] = {}
    for a, b in runs(rest):
        pose = classify_pose(acc[a:b].mean(axis=0))
        if pose is not None and (pose.name not in best or b - a > best[pose.name][1] - best[pose.name][0]):
            best[pose.name] = (a, b)
    missing = [p.name for p in POSES if p.name not in best]
    if missing:
        raise CalibrationError(
            f"no still period in pose(s) {', '.join(missing)}: hold the device still for "
            f"{rest_options.get('min_rest_s', MIN_REST_S):g} s in each of the six poses"
        )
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

    def __init__(
        self,
        still_s: float = MIN_REST_S,
        gyr_std: float = REST_GYR_STD,
        acc_std: float = REST_ACC_STD,
        tolerance_deg: float = POSE_TOLERANCE_DEG,
        auto: bool = False,
        g: float = GRAVITY,
    ) -> None:
        self.still_s, self.gyr_std, self.acc_std = still_s, gyr_std, acc_std
        self.tolerance_deg, self.auto, self.g = tolerance_deg, auto, g
        self.rest = RestDetector(still_s, gyr_std, acc_std)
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
        still = self.rest.feed(
            float(t), float(gyr[0]), float(gyr[1]), float(gyr[2]), float(acc[0]), float(acc[1]), float(acc[2])
        )
        pose = classify_pose(self.rest.mean_acc(), self.tolerance_deg) if self.rest.full else None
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
            nxt = self.next_pose()
            raise CalibrationError(f"'{st.pose.name}' is already captured; next: {nxt.name if nxt else 'none'}")
        self.captured[st.pose.name] = np.array([x[6:9] for _, x in self.rest.window])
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
