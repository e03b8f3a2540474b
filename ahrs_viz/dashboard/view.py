"""What the dashboard shows, as plain values: :func:`view_model` of a snapshot and the display
settings. No viser here; the tests call these without a browser.

Display settings are shared by every browser (a class watches one session):

- units: degrees or radians for the numbers (instruments always draw the physical attitude);
- display frame: NED with body FRD (the project's convention), or ENU with body FLU (x forward,
  y left, z up; ROS and many simulators). Same attitude, other numbers: roll is the same, pitch
  changes sign, yaw is counted anticlockwise from east (90° − heading); the compass heading is
  physical and does not change;
- tare (level / zero heading): applied to what is shown only, never to the filters, the history or
  the errors against the reference. "Level" takes the current tilt as the mounting error of the
  board (a body-side rotation, so the heading is kept); "zero heading" turns the earth frame so
  the current heading reads 0 (an earth-side rotation about down). Every attitude on screen (the
  estimate, the compare filters, the truth, the device) gets the same tare, so they stay comparable.
"""

from __future__ import annotations

import html
import math
import re
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from .. import metrics
from .. import rotation as rot
from ..pipeline import Snapshot
from . import instruments

if TYPE_CHECKING:
    from ..earth import MagneticField

# FLU body axes seen from FRD: a half turn about x (y and z flip).
FRD_TO_FLU = np.array([0.0, 1.0, 0.0, 0.0])

# The status lamps, in display order: flag key, label. All are shown; lit when active.
FLAG_LABELS = (
    ("initialising", "initialising"),
    ("calibrating", "calibrating"),
    ("accel_ignored", "accelerometer ignored"),
    ("mag_ignored", "magnetometer ignored"),
    ("mag_disturbed", "magnetic disturbance"),
    ("gyro_saturated", "gyro saturated"),
    ("gap", "gap"),
    ("rest", "at rest"),
    ("device_attitude", "device's own attitude"),  # no raw sensors: the estimate is the device's
)


@dataclass
class Display:
    """The shared display settings (see the module's notes)."""

    units: str = "deg"  # "deg" or "rad"
    frame: str = "NED"  # "NED" (body FRD) or "ENU" (body FLU)
    declination_deg: float | None = None  # magnetic declination (east positive), when known
    expected_field: MagneticField | None = None  # the field at the configured location, when known
    tare_body: np.ndarray = field(default_factory=lambda: rot.IDENTITY.copy())
    tare_earth: np.ndarray = field(default_factory=lambda: rot.IDENTITY.copy())

    def apply(self, q):
        """The tared attitude (body -> NED) of a raw one: ``tare_earth* ⊗ q ⊗ tare_body*``."""
        q = np.asarray(q, dtype=float)
        return rot.quat_multiply(
            rot.quat_multiply(rot.quat_conjugate(self.tare_earth), q), rot.quat_conjugate(self.tare_body)
        )

    def level(self, q) -> None:
        """Take the current tilt of ``q`` (raw) as level; the heading is kept."""
        p = rot.quat_multiply(q, rot.quat_conjugate(self.tare_body))
        roll, pitch, _ = rot.quat_to_euler(p)
        self.tare_body = rot.quat_normalize(rot.quat_multiply(rot.euler_to_quat(roll, pitch, 0.0), self.tare_body))

    def zero_heading(self, q) -> None:
        """Make the current heading of ``q`` (raw) read 0."""
        yaw = rot.quat_to_euler(self.apply(q))[2]
        self.tare_earth = rot.quat_normalize(rot.quat_multiply(self.tare_earth, rot.euler_to_quat(0.0, 0.0, yaw)))

    def clear_tare(self) -> None:
        self.tare_body = rot.IDENTITY.copy()
        self.tare_earth = rot.IDENTITY.copy()

    @property
    def tared(self) -> bool:
        return not (np.allclose(self.tare_body, rot.IDENTITY) and np.allclose(self.tare_earth, rot.IDENTITY))

    def in_frame(self, q_ned):
        """A (tared) NED/FRD attitude re-expressed in the display frame (ENU/FLU or unchanged)."""
        if self.frame.upper() == "ENU":
            return rot.quat_multiply(rot.ned_to_earth_frame(q_ned, "ENU"), FRD_TO_FLU)
        return np.asarray(q_ned, dtype=float)

    def vector_in_frame(self, v):
        """A body vector (FRD) in the display's body axes (FLU flips y and z)."""
        v = np.asarray(v, dtype=float)
        return v * np.array([1.0, -1.0, -1.0]) if self.frame.upper() == "ENU" else v

    def angle(self, rad: float, digits: int = 1) -> str:
        """An angle in the chosen unit, signed, with its unit."""
        if not math.isfinite(rad):
            return "—"
        if self.units == "rad":
            return f"{rad:+.{digits + 2}f} rad"
        return f"{math.degrees(rad):+.{digits}f}°"

    def rate(self, rad_s: float) -> str:
        if self.units == "rad":
            return f"{rad_s:+.3f} rad/s"
        return f"{math.degrees(rad_s):+.1f} °/s"


@dataclass
class ViewModel:
    """What the dashboard shows for one snapshot, as plain values."""

    wxyz: tuple[float, float, float, float]  # the estimate to draw (tared, body -> NED)
    roll_deg: float  # physical (NED/FRD, tared): what the instruments draw
    pitch_deg: float
    yaw_deg: float
    heading_deg: float  # magnetic heading, 0 to 360
    true_heading_deg: float | None  # heading + declination, when the declination is known
    course_deg: float | None  # GPS course over ground, when the source has one
    display_euler: tuple[float, float, float]  # (roll, pitch, yaw) in the display frame, radians
    display_text: tuple[str, str, str]  # the same in the chosen unit
    ghosts: dict  # name -> tared attitude: compare filters, the reference ("truth", "PX4 EKF2"), "device"
    gimbal_warning: bool
    gimbal_text: str
    flags: list  # (key, label, active, detail) for every lamp
    status_rows: list  # (label, value) of the source and the pipeline
    status_md: str
    errors: dict = field(default_factory=dict)  # name -> (total, heading, inclination) ° against the truth
    frame: str = "NED"
    units: str = "deg"


def _wrap360(deg: float) -> float:
    return float(deg % 360.0)


def _human_bytes(n) -> str:
    n = float(n)
    for unit in ("B", "kB", "MB", "GB"):
        if n < 1000 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000.0
    return f"{n:.1f} GB"


MAX_CELL = 300  # characters of one status value shown


def md_cell(text) -> str:
    """``text`` as one markdown table cell that shows as plain text. viser renders markdown's raw HTML
    unsanitised, and status values come from outside (a port name, a file name, what a device says,
    an error message), so HTML is escaped, and so are the table's pipes and the markdown that would
    turn text into links or images."""
    t = " ".join(str(text).split())[:MAX_CELL]
    t = html.escape(t, quote=False)
    return re.sub(r"([\\`*_\[\]|!#~])", r"\\\1", t)


def status_rows(s: Snapshot) -> list[tuple[str, str]]:
    """The status panel: what the source reports (the keys of docs/INTERFACES) and the pipeline."""
    src = s.source or {}
    rows = []
    kind, name = src.get("kind", "?"), src.get("name", "")
    rows.append(("source", f"{kind}: {name}" if name else str(kind)))
    link = " · ".join(str(src[k]) for k in ("port", "protocol") if src.get(k))
    if src.get("baud"):
        link += f" · {src['baud']} baud"
    if link:
        rows.append(("device", link))
    if src.get("state"):
        rows.append(("state", str(src["state"])))
    rate = src.get("rate_hz", s.rate_hz)
    r = f"{float(rate):.1f} Hz"
    if src.get("jitter_ms") is not None:
        r += f", jitter {float(src['jitter_ms']):.1f} ms"
    if src.get("file_rate_hz"):
        r += f" (file {float(src['file_rate_hz']):.0f} Hz)"
    rows.append(("rate", r))
    rows.append(("samples", str(src.get("samples", s.samples))))
    bad = int(src.get("bad_lines", 0) or 0)
    bad_text = str(bad)
    if bad and src.get("last_bad_reason"):
        bad_text += f" (last: {src['last_bad_reason']})"
    rows.append(("bad lines", bad_text))
    if "reconnects" in src:
        rows.append(("reconnects", str(src["reconnects"])))
    if src.get("recording"):
        size = f" ({_human_bytes(src['recording_bytes'])})" if src.get("recording_bytes") is not None else ""
        rows.append(("recording", f"{src['recording']}{size}"))
    if "position_s" in src:
        pos = f"{float(src['position_s']):.1f}"
        if src.get("duration_s"):
            pos += f" / {float(src['duration_s']):.1f}"
        rows.append(("position", pos + " s"))
    if "loops" in src:
        rows.append(("loops", str(src["loops"])))
    cal = src.get("calibration")
    if cal:
        rows.append(("calibration", cal if isinstance(cal, str) else ", ".join(cal) or "none"))
    if src.get("gps_state"):
        gps = str(src["gps_state"])
        if src.get("gps_fixes") is not None:
            gps += f", {src['gps_fixes']} fixes, {src.get('gps_bad_lines', 0)} bad"
        rows.append(("GPS", gps))
    if src.get("reference"):
        rows.append(("reference", str(src["reference"])))
    speed = getattr(s, "speed", None)
    if speed is not None and math.isfinite(speed):
        rows.append(("speed", f"{speed:.1f} m/s (centripetal correction)"))
    rows.append(("filter", s.filter_name + (f" + compare: {', '.join(s.compare)}" if s.compare else "")))
    if s.error:
        rows.append(("error", s.error))
    return rows


def _flags(s: Snapshot) -> list[tuple[str, str, bool, str]]:
    f = dict(s.flags or {})
    src = s.source or {}
    # A source (or a calibration step) that is calibrating says so in its status.
    f.setdefault("calibrating", bool(src.get("calibrating")) or "calibrat" in str(src.get("state", "")).lower())
    reason = str(f.get("reason", ""))
    out = []
    for key, label in FLAG_LABELS:
        if key not in f and key not in ("mag_disturbed", "gyro_saturated"):
            continue
        out.append((key, label, bool(f.get(key)), reason if f.get(key) else ""))
    return out


def view_model(s: Snapshot, display: Display | None = None) -> ViewModel:
    d = display or Display()
    q = d.apply(s.q)
    roll, pitch, yaw = (float(x) for x in rot.quat_to_euler(q))
    heading = _wrap360(math.degrees(yaw))
    dr, dp, dy = (float(x) for x in rot.quat_to_euler(d.in_frame(q)))
    disp = (dr, dp, dy)
    gimbal = bool(rot.gimbal_lock_near(pitch))
    gimbal_text = (
        f"Pitch {math.degrees(pitch):+.0f}°: near ±90° the Euler angles lose a degree of freedom "
        "(gimbal lock): roll and yaw turn about the same axis and cannot be told apart. "
        "The quaternion and the DCM are unaffected."
        if gimbal
        else ""
    )
    ghosts = {}
    for name, qc in (s.compare or {}).items():
        if name != s.filter_name:
            ghosts[name] = d.apply(qc)
    device_shown = getattr(s, "estimate_source", "") == "device"  # then the model itself is the device's
    ref_name = getattr(s, "ref_name", "") or "truth"
    for name, qg in ((ref_name, s.ref_q), ("device", None if device_shown else s.device_q)):
        if qg is not None and np.all(np.isfinite(qg)):
            ghosts[name] = d.apply(qg)
    errors = {}
    if s.ref_q is not None and np.all(np.isfinite(s.ref_q)):
        computing = bool((s.flags or {}).get("computing"))  # a replay's placeholder: no estimate to judge
        for name, qe in (
            (s.filter_name, None if computing else s.q),
            *(s.compare or {}).items(),
            ("device", s.device_q),
        ):
            if qe is not None and np.all(np.isfinite(qe)) and name not in errors:
                e = metrics.error_angles(qe, s.ref_q)  # untared, as the error plot
                errors[name] = tuple(math.degrees(float(e[k])) for k in ("total", "heading", "inclination"))
    src = s.source or {}
    course = src.get("course_deg")
    course = float(course) if course is not None and math.isfinite(float(course)) else None
    if course is not None and not np.allclose(d.tare_earth, rot.IDENTITY):  # the course turns with the heading tare
        course = _wrap360(course - math.degrees(float(rot.quat_to_euler(d.tare_earth)[2])))
    true_heading = None if d.declination_deg is None else _wrap360(heading + d.declination_deg)
    rows = status_rows(s)
    ef = d.expected_field
    if ef is not None:
        rows.insert(
            -1,
            (
                "earth field",
                f"{ef.total_uT:.1f} µT, dip {d.angle(math.radians(ef.inclination_deg)).lstrip('+')}, "
                f"declination {d.angle(math.radians(ef.declination_deg))} ({ef.model})",
            ),
        )
    flags = _flags(s)
    md = "\n".join(["| | |", "|---|---|"] + [f"| {md_cell(k)} | {md_cell(v)} |" for k, v in rows])  # flags: lamps
    return ViewModel(
        wxyz=(float(q[0]), float(q[1]), float(q[2]), float(q[3])),
        roll_deg=math.degrees(roll),
        pitch_deg=math.degrees(pitch),
        yaw_deg=math.degrees(yaw),
        heading_deg=heading,
        true_heading_deg=true_heading,
        course_deg=course,
        display_euler=disp,
        display_text=(d.angle(dr), d.angle(dp), d.angle(dy)),
        ghosts=ghosts,
        gimbal_warning=gimbal,
        gimbal_text=gimbal_text,
        flags=flags,
        status_rows=rows,
        status_md=md,
        errors=errors,
        frame=d.frame.upper(),
        units=d.units,
    )


def render_instruments(vm: ViewModel) -> dict[str, str]:
    """The SVG/HTML of every instrument for a view model (what the browser receives)."""
    disp_deg = [math.degrees(a) for a in vm.display_euler]
    out = {
        "compass": instruments.compass_svg(
            vm.heading_deg,
            true_heading_deg=vm.true_heading_deg,
            course_deg=vm.course_deg,
            declination_deg=None if vm.true_heading_deg is None else _wrap180(vm.true_heading_deg - vm.heading_deg),
            units=vm.units,
        ),
        # the caption: the roll and pitch of the dials (the display's frame and unit)
        "adi": instruments.attitude_indicator_svg(
            vm.roll_deg,
            vm.pitch_deg,
            warn=vm.gimbal_warning,
            caption=f"roll {vm.display_text[0]}   pitch {vm.display_text[1]}",
        ),
        "flags": instruments.flags_html(vm.flags, vm.gimbal_text),
    }
    for i, kind in enumerate(instruments.DIAL_KINDS):
        out[kind] = instruments.dial_svg(
            kind,
            disp_deg[i],
            frame=vm.frame,
            value_text=vm.display_text[i],
            warn=vm.gimbal_warning and kind != "pitch",
            units=vm.units,
        )
    return out


def _wrap180(deg: float) -> float:
    return float((deg + 180.0) % 360.0 - 180.0)


def legend_html(vm: ViewModel, colors: dict[str, str]) -> str:
    """The ghosts' colours and, against the truth, each estimate's error now (BROAD's angles)."""
    chips = "".join(
        f'<span style="display:inline-block;margin-right:10px"><span style="display:inline-block;width:11px;'
        f'height:11px;border-radius:2px;vertical-align:-1px;background:{colors.get(n, "#888")};opacity:0.8">'
        f"</span> {html.escape(n)}</span>"
        for n in vm.ghosts
    )
    out = f"<div>ghosts: {chips}</div>" if chips else ""
    if vm.errors:
        rows = "".join(
            f'<tr><td style="padding:0 8px 0 0">{html.escape(n)}</td>'
            + "".join(
                f'<td style="padding:0 6px;text-align:right">'
                f"{(f'{math.radians(v):.3f} rad' if vm.units == 'rad' else f'{v:.1f}°')}</td>"
                for v in e
            )
            + "</tr>"
            for n, e in vm.errors.items()
        )
        out += (
            '<table style="margin-top:3px;border-collapse:collapse"><tr style="color:#666">'
            '<td>error now</td><td style="padding:0 6px">total</td><td style="padding:0 6px">heading</td>'
            f'<td style="padding:0 6px">inclination</td></tr>{rows}</table>'
        )
    return f'<div style="font-size:14px;font-family:system-ui,sans-serif">{out}</div>' if out else ""
