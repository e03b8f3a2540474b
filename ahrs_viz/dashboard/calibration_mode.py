"""The dashboard's calibration mode: magnetometer and accelerometer calibration, step by step.

- Magnetometer: the samples as a point cloud growing on the sphere (left), the directions still
  missing as grey dots (:func:`~ahrs_viz.sensors.calibration.sphere_coverage`), then the fitted
  ellipsoid around the cloud and the corrected samples on the unit sphere (right). The fit
  (:func:`~ahrs_viz.sensors.calibration.fit_ellipsoid`) runs again every second once enough of the
  sphere is covered.
- Accelerometer: the six still poses one after the other (:class:`~ahrs_viz.sensors.calibration.
  SixPositionSession` says which pose is next, whether the device is still and in a new pose, and
  captures it); a ghost of the model shows the pose to turn to.
- Save: the calibration into a device profile file the user names, only inside the current folder
  or the configured ones (:func:`~ahrs_viz.sensors.calibration_store.safe_profile_path`). The
  samples the dashboard sees have been through the source's calibration stage (the profile's
  calibration in board axes, then the mounting), so the fit is turned back into board axes and
  composed with what was applied; where the source has a stage, the new calibration applies live.

Everything here is plain Python the tests call without a browser (no viser);
:class:`~.calibration_panel.CalibrationPanel` puts it in the dashboard.
"""

from __future__ import annotations

import dataclasses
import html
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import rotation as rot
from ..errors import UserError
from ..samples import GRAVITY
from ..sensors import calibration as cal
from ..sensors.calibration_store import safe_profile_path, update_profile

MODES = ("off", "magnetometer", "accelerometer")
MAX_POINTS = 4000  # samples kept for the fit and the cloud
MIN_STEP = 0.02  # a sample is kept when it moved this share of the field from the last one kept
FIT_EVERY_S = 1.0
SPHERE_SCALE = 1.0  # world units per field radius


# --------------------------------------------------------------------------- magnetometer


def sphere_wire(n_lat: int = 5, n_lon: int = 8, n: int = 48) -> np.ndarray:
    """Line segments (K, 2, 3) of a unit sphere's parallels and meridians."""
    a = np.linspace(0.0, 2.0 * math.pi, n + 1)
    segs = []
    for lat in np.linspace(-math.pi / 2, math.pi / 2, n_lat + 2)[1:-1]:
        pts = np.column_stack([math.cos(lat) * np.cos(a), math.cos(lat) * np.sin(a), np.full(n + 1, math.sin(lat))])
        segs.append(np.stack([pts[:-1], pts[1:]], axis=1))
    b = np.linspace(-math.pi / 2, math.pi / 2, n // 2 + 1)
    for lon in np.linspace(0.0, math.pi, n_lon, endpoint=False):
        for sign in (1.0, -1.0):
            pts = np.column_stack([sign * np.cos(b) * math.cos(lon), sign * np.cos(b) * math.sin(lon), np.sin(b)])
            segs.append(np.stack([pts[:-1], pts[1:]], axis=1))
    return np.concatenate(segs)


_WIRE = sphere_wire()


class MagCollector:
    """Magnetometer samples for a calibration: kept while they move, fitted when they cover enough."""

    def __init__(
        self, max_points: int = MAX_POINTS, min_step: float = MIN_STEP, min_coverage: float = cal.MIN_COVERAGE
    ) -> None:
        self.max_points, self.min_step, self.min_coverage = max_points, min_step, min_coverage
        self.reset()

    def reset(self) -> None:
        self._pts = np.empty((self.max_points, 3))
        self.n = 0
        self.seen = 0  # samples offered
        self.fit: cal.MagCalibration | None = None
        self.error = ""  # why the last fit was refused
        self._last_fit_t = -math.inf

    @property
    def points(self) -> np.ndarray:
        return self._pts[: self.n]

    @property
    def full(self) -> bool:
        return self.n >= self.max_points

    def feed(self, mag) -> int:
        """Offer samples (N, 3); returns how many were kept."""
        m = np.asarray(mag, dtype=float).reshape(-1, 3)
        m = m[np.all(np.isfinite(m), axis=1)]
        self.seen += len(m)
        kept = 0
        step = self.min_step * self.radius() if self.n else 0.0
        for v in m:
            if self.full:
                break
            if self.n and np.linalg.norm(v - self._pts[self.n - 1]) < step:
                continue
            self._pts[self.n] = v
            self.n += 1
            kept += 1
            if self.n == 1:
                step = self.min_step * float(np.linalg.norm(v))
        return kept

    def centre(self) -> np.ndarray:
        """The hard-iron estimate the coverage is judged from: the fit's, else the middle of min/max."""
        if self.fit is not None:
            return self.fit.h
        p = self.points
        if len(p) < 20:
            return np.zeros(3) if len(p) == 0 else p.mean(axis=0)
        return (p.min(axis=0) + p.max(axis=0)) / 2.0

    def radius(self) -> float:
        """The field's size in the input's units (the fit's field, else the median distance from the centre)."""
        if self.fit is not None:
            return float(self.fit.field)
        p = self.points
        if len(p) == 0:
            return 1.0
        r = float(np.median(np.linalg.norm(p - self.centre(), axis=1)))
        return r if r > 0 else max(float(np.median(np.linalg.norm(p, axis=1))), 1e-9)

    def coverage(self) -> cal.Coverage:
        if self.fit is not None:
            return cal.sphere_coverage(self.fit.apply(self.points))
        return cal.sphere_coverage(self.points - self.centre())

    def try_fit(self, now: float | None = None, every_s: float = FIT_EVERY_S) -> cal.MagCalibration | None:
        """Fit when enough of the sphere is covered (at most every ``every_s`` when ``now`` is given)."""
        if now is not None:
            if now - self._last_fit_t < every_s:
                return self.fit
            self._last_fit_t = now
        if self.n < cal.MIN_MAG_SAMPLES or cal.sphere_coverage(self.points - self.centre()).score < self.min_coverage:
            return self.fit
        try:
            self.fit = cal.fit_ellipsoid(self.points, min_coverage=self.min_coverage)
            self.error = ""
        except cal.CalibrationError as e:
            self.fit, self.error = None, str(e)
        return self.fit


@dataclass
class MagScene:
    """What the 3D view draws, in world units around the two anchors (the field's radius = SPHERE_SCALE)."""

    raw: np.ndarray  # (N, 3) the samples, from the sensor's zero (origin = anchor)
    missing: np.ndarray  # (K, 3) directions not reached yet, on the sphere about the centre
    sphere: np.ndarray  # (S, 2, 3) the sphere about the centre the samples should fill
    ellipsoid: np.ndarray | None  # (S, 2, 3) the fitted ellipsoid
    corrected: np.ndarray | None  # (N, 3) the calibrated samples, about the second anchor
    unit: np.ndarray  # (S, 2, 3) the unit sphere they should lie on


def mag_scene(c: MagCollector) -> MagScene:
    """The collector's samples, missing directions, fit and corrected samples as drawable arrays."""
    r = c.radius()
    k = SPHERE_SCALE / r
    centre = c.centre()
    cov = c.coverage()
    raw = c.points * k
    missing = (centre + r * cov.missing) * k if c.n else np.empty((0, 3))
    sphere = (centre + r * _WIRE) * k
    ellipsoid = corrected = None
    if c.fit is not None:
        Sinv = np.linalg.inv(c.fit.S)
        ellipsoid = (c.fit.h + c.fit.field * _WIRE @ Sinv.T) * k
        corrected = c.fit.apply(c.points) * (SPHERE_SCALE / c.fit.field)
    return MagScene(raw, missing, sphere, ellipsoid, corrected, _WIRE * SPHERE_SCALE)


def _bar(fraction: float, color: str = "#2b6cd8") -> str:
    pct = max(0.0, min(1.0, fraction)) * 100
    return (
        f'<div style="height:9px;background:#e3e7ec;border-radius:5px;overflow:hidden;margin:3px 0 6px">'
        f'<div data-coverage="{pct:.0f}" style="width:{pct:.0f}%;height:100%;background:{color}"></div></div>'
    )


def mag_status_html(c: MagCollector) -> str:
    """What the panel says: how many samples, how much of the sphere, what to do, the fit."""
    cov = c.coverage().score if c.n else 0.0
    rows = [
        f"<b>{c.n}</b> samples kept ({c.seen} seen); the sphere is <b>{cov:.0%}</b> covered "
        f"(fit from {c.min_coverage:.0%})",
        _bar(cov, "#2f9e44" if cov >= c.min_coverage else "#2b6cd8"),
    ]
    if c.n == 0:
        rows.append(
            "Turn the device slowly through every orientation: nose up and down, each side down, "
            "upside down, away from steel, magnets and motors."
        )
    elif c.fit is None:
        rows.append(
            "Keep turning: the <span style='color:#777'>grey dots</span> on the left sphere are the "
            "directions no sample has reached yet."
        )
    if c.full:
        rows.append(f"{c.max_points} samples: enough (start again to collect anew).")
    if c.error:
        rows.append(f'<span style="color:#c92a2a">{html.escape(c.error)}</span>')
    if c.fit is not None:
        f = c.fit
        rows.append(
            f"<b>Fitted</b> (ellipsoid, orange): hard iron [{', '.join(f'{v:.2f}' for v in f.hard_iron)}], "
            f"field {f.field:.2f}, residual {f.residual:.3g} ({f.residual / f.field:.1%}). "
            "Corrected samples (green) should lie on the sphere on the right."
        )
    return (
        '<div style="font-size:12.5px;line-height:1.45;font-family:system-ui,sans-serif">'
        + "".join(f"<div>{r}</div>" for r in rows)
        + "</div>"
    )


# --------------------------------------------------------------------------- accelerometer


def pose_attitude(pose: cal.Pose, yaw: float = 0.0) -> np.ndarray:
    """An attitude (body -> NED) in which the body is in ``pose``, turned to heading ``yaw`` (rad)."""
    q0 = rot.attitude_from_acc_mag(np.array(pose.direction) * GRAVITY, None)
    if q0 is None:  # (a pose's direction is a unit vector: never)
        raise ValueError(f"pose {pose.name}: no attitude for direction {pose.direction}")
    return rot.quat_normalize(rot.quat_multiply(rot.euler_to_quat(0.0, 0.0, yaw), q0))


class AccelWalkthrough:
    """The six-position walk-through: a :class:`~ahrs_viz.sensors.calibration.SixPositionSession`
    fed the samples, and what to show for each step."""

    def __init__(self, auto: bool = False) -> None:
        self.session = cal.SixPositionSession(auto=auto)
        self.result: cal.AccelCalibration | None = None
        self.error = ""

    @property
    def auto(self) -> bool:
        return self.session.auto

    @auto.setter
    def auto(self, on: bool) -> None:
        self.session.auto = bool(on)

    def reset(self) -> None:
        self.session = cal.SixPositionSession(auto=self.auto)
        self.result = None
        self.error = ""

    def feed(self, t, gyr, acc) -> cal.SessionStatus:
        st = self.session.status
        for i in range(len(t)):
            st = self.session.feed(t[i], gyr[i], acc[i])
        self._finish()
        return st

    def capture(self) -> str:
        """Take the current pose; the message says what was taken (CalibrationError says why not)."""
        pose = self.session.capture()
        self._finish()
        return f"'{pose.name}' captured"

    def forget(self, name: str) -> None:
        self.session.forget(name)
        self.result = None

    def _finish(self) -> None:
        if self.session.done and self.result is None:
            try:
                self.result = self.session.result()
                self.error = ""
            except cal.CalibrationError as e:
                self.error = str(e)

    def steps(self) -> list[tuple[str, str, str]]:
        """(name, instruction, state) per pose; state: done, next, here (in it, not taken yet), todo."""
        st = self.session.status
        out = []
        for p in cal.POSES:
            if p.name in self.session.captured:
                state = "done"
            elif st.pose is not None and st.pose.name == p.name:
                state = "here"
            elif st.next is not None and st.next.name == p.name:
                state = "next"
            else:
                state = "todo"
            out.append((p.name, p.instruction, state))
        return out


def accel_status_html(w: AccelWalkthrough) -> str:
    st = w.session.status
    marks = {"done": ("✓", "#2f9e44"), "here": ("●", "#e8590c"), "next": ("→", "#1c7ed6"), "todo": ("○", "#adb5bd")}
    rows = "".join(
        f'<tr data-pose="{html.escape(n)}" data-state="{s}"><td style="color:{marks[s][1]};padding-right:6px">'
        f'{marks[s][0]}</td><td style="padding-right:8px"><b>{html.escape(n)}</b></td>'
        f'<td style="color:#555">{html.escape(instr)}</td></tr>'
        for n, instr, s in w.steps()
    )
    still = '<span style="color:#2f9e44">still</span>' if st.still else '<span style="color:#c92a2a">moving</span>'
    head = (
        f'<div id="accel-message" style="font-size:14px;font-weight:600;margin:2px 0 5px">'
        f'{html.escape(st.message)}</div><div style="margin-bottom:4px">{still}'
        + (f" · in <b>{html.escape(st.pose.name)}</b>" if st.pose is not None else " · between poses")
        + (" · <b>ready to capture</b>" if st.ready else "")
        + "</div>"
    )
    out = head + f'<table style="border-collapse:collapse">{rows}</table>'
    if w.result is not None:
        r = w.result
        out += (
            f'<div style="margin-top:6px"><b>Fitted</b>: bias [{", ".join(f"{v:.3f}" for v in r.bias)}] m/s², '
            f"scale [{', '.join(f'{v:.4f}' for v in r.scale)}], residual {r.residual:.3g} m/s²</div>"
        )
    if w.error:
        out += f'<div style="color:#c92a2a;margin-top:6px">{html.escape(w.error)}</div>'
    return f'<div style="font-size:12.5px;line-height:1.45;font-family:system-ui,sans-serif">{out}</div>'


# --------------------------------------------------------------------------- the tab's state, browser-free


class CalibrationModel:
    """The calibration tab without a browser: mode, the collectors fed from the pipeline's history,
    and saving into a profile.

    ``stage()`` returns the source's calibration stage (or None); ``folders`` are where profiles may
    be saved (the first is where a relative name goes).
    """

    def __init__(
        self, stage=lambda: None, folders=(".",), default_path: str = "my-board.yaml", live: bool = True
    ) -> None:
        self.stage = stage
        self.live = live  # a calibration set on the stage applies to the samples from then on
        self.folders = tuple(str(f) for f in folders)
        self.default_path = default_path
        self.mode = "off"
        self.mag = MagCollector()
        self.accel = AccelWalkthrough()
        self._seen = None  # history rows already read

    def set_mode(self, mode: str, history=None) -> None:
        if mode not in MODES:
            raise ValueError(f"unknown calibration mode {mode!r}")
        self.mode = mode
        self._seen = None if history is None else history.total  # from now on, not the past

    def restart(self) -> None:
        if self.mode == "magnetometer":
            self.mag.reset()
        elif self.mode == "accelerometer":
            self.accel.reset()

    def feed_history(self, history, now: float | None = None) -> int:
        """Read the rows the pipeline added since the last call; returns how many."""
        if self.mode == "off":
            self._seen = history.total
            return 0
        total = history.total
        seen = total if self._seen is None else self._seen
        n = min(total - seen, len(history))
        self._seen = total
        if n <= 0:
            return 0
        h = history.snapshot(last=n, columns=("t", "gyr", "acc", "mag"))
        if self.mode == "magnetometer":
            self.mag.feed(h["mag"])
            self.mag.try_fit(now)
        else:
            ok = np.isfinite(h["t"][:, 0])
            self.accel.feed(h["t"][ok, 0], h["gyr"][ok], h["acc"][ok])
        return n

    # -- saving

    def _applied(self):
        st = self.stage()
        if st is None:
            return None, np.eye(3), cal.Calibration()
        M = np.eye(3) if st.mounting is None else st.mounting
        return st, M, st.calibration

    def composed(self, kind: str):
        """The calibration to write for ``kind`` (mag, accel, gyro), in the profile's terms."""
        st, M, applied = self._applied()
        if kind == "mag":
            if self.mag.fit is None:
                raise UserError("no magnetometer fit yet: turn the device until the sphere is covered")
            return cal.compose_mag(applied.mag, cal.mag_to_board(self.mag.fit, M))
        if kind == "accel":
            if self.accel.result is None:
                raise UserError("the six poses are not all captured yet")
            return cal.compose_accel(applied.accel, cal.accel_to_board(self.accel.result, M))
        if kind == "gyro":
            bias = None if st is None else st.learnt_gyro_bias
            if bias is None:
                raise UserError("no gyro bias learnt yet: leave the device still for a few seconds")
            return cal.gyro_with_offset(applied.gyro, bias, st.learner.bias_rest_s)
        raise ValueError(kind)

    def save(self, kind: str, path_text: str) -> str:
        """Write ``kind``'s calibration into the profile file named; apply it live where the source has a
        stage. Returns what to tell the user; UserError says why not."""
        path = safe_profile_path(path_text, self.folders)
        part = self.composed(kind)
        to_profile: dict[str, tuple[str, Callable[[Any], dict]]]
        to_profile = {
            "mag": ("magnetometer", cal.mag_to_profile),
            "accel": ("accelerometer", cal.accel_to_profile),
            "gyro": ("gyroscope", cal.gyro_to_profile),
        }
        section, values = to_profile[kind]
        backup = update_profile(path, {section: values(part)})
        st = self.stage()
        msg = f"{section} written to {path}"
        if backup is not None:
            msg += f" (its comments could not be kept: the old file is {backup})"
        if st is not None and self.live:
            field = {"mag": "mag", "accel": "accel", "gyro": "gyro"}[kind]
            st.calibration = dataclasses.replace(st.calibration, **{field: part})
            if kind == "gyro":
                st.learner = cal.RestBiasLearner()  # its bias is in the profile's now
            msg += "; applied now"
            if kind == "mag":
                self.mag.reset()  # the samples from now on are calibrated: start the cloud again
        elif st is None:
            msg += f"; this source applies no calibration: give it with --config {path.name}"
        else:
            msg += f"; these samples were calibrated when the file was read: give it with --config {path.name}"
        return msg


def feed_stage(feed):
    """(the calibration stage the feed's samples went through or None, whether one set on it applies
    from then on): a pipeline's source says; a replay's session was calibrated when it was read."""
    source = getattr(feed, "source", None)
    if source is not None:
        get = getattr(source, "calibration_stage", None)
        return (get() if callable(get) else None), bool(getattr(source, "calibrates_live", False))
    session = getattr(feed, "session", None)
    data = getattr(session, "data", None)
    return (None if data is None else data.meta.get("calibration_stage")), False


def profile_folders(extra=()) -> tuple[str, ...]:
    """The current folder first, then the configured ones (that exist)."""
    out = [str(Path.cwd())]
    for f in extra:
        p = Path(f).expanduser()
        if p.is_dir() and str(p.resolve()) not in out:
            out.append(str(p.resolve()))
    return tuple(out)
