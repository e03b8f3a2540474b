"""The theory panel: the live DCM, quaternion and Euler angles side by side with the equations that
link them (seed §2.4 and eq. 3.26-3.28), the DCM filter's drift correction terms, and the
gimbal-lock rig. Plain functions returning HTML or numbers.
"""

from __future__ import annotations

import html
import math

import numpy as np

from .. import rotation as rot

CELL = "padding:1px 3px;text-align:right;font-variant-numeric:tabular-nums"
BOX = "flex:1 1 0;min-width:0;border:1px solid #d0d5da;border-radius:6px;padding:5px 6px;background:#fafbfc"
EQ = "font-size:11px;color:#333;margin-top:4px;line-height:1.45"


def _num(x: float, digits: int = 3) -> str:
    if not math.isfinite(float(x)):
        return "—"
    s = f"{float(x):+.{digits}f}"
    return "+" + s[1:] if s.startswith("-") and not s.strip("-0.") else s  # no "-0.000"


def _matrix(M, digits: int = 3) -> str:
    rows = "".join(
        "<tr>" + "".join(f'<td style="{CELL}">{_num(v, digits)}</td>' for v in row) + "</tr>" for row in np.asarray(M)
    )
    return (
        f'<table style="border-left:2px solid #333;border-right:2px solid #333;border-collapse:separate;'
        f'font-size:11px;margin:2px auto">{rows}</table>'
    )


def _vector(v, names, digits: int = 3) -> str:
    return "".join(
        f'<div style="font-size:12px">{n} = <b>{_num(x, digits)}</b></div>' for n, x in zip(names, v, strict=True)
    )


def representations_html(q, omega=None, units: str = "deg", frame: str = "NED") -> str:
    """DCM, quaternion and Euler angles of one attitude side by side, then the equations that link
    them: ``R = Rz(ψ) Ry(θ) Rx(φ)`` (seed §2.4); R from q; Euler from q (eq. 3.28) and from R (the
    sketch's Euler_angles); the quaternion kinematics ``q̇ = ½ Ω(ω) q`` (eq. 3.26) and its
    normalisation error ``ε = 1 − |q|²`` (eq. 3.27). ``q`` is given in the display ``frame`` (the
    caller converts), which only names the axes here."""
    q = np.asarray(q, dtype=float)
    R = rot.quat_to_dcm(q)
    e = rot.quat_to_euler(q)
    eps = 1.0 - float(q @ q)
    if units == "rad":
        angles = [f"{_num(a, 4)} rad" for a in e]
    else:
        angles = [f"{_num(math.degrees(a), 2)}°" for a in e]
    head = "font-weight:700;font-size:12px;margin-bottom:2px"
    axes = "ENU ← FLU" if frame.upper() == "ENU" else "NED ← FRD"
    dcm = (
        f'<div style="{BOX};flex-grow:1.5"><div style="{head}">DCM R <span style="font-weight:400;'
        f'color:#666">{axes}</span></div>{_matrix(R, 2)}</div>'
    )
    quat = f'<div style="{BOX}"><div style="{head}">quaternion q</div>{_vector(q, ("q0", "q1", "q2", "q3"), 4)}</div>'
    euler = (
        f'<div style="{BOX}"><div style="{head}">Euler ZYX</div>'
        + "".join(f'<div style="font-size:12px">{n} = <b>{a}</b></div>' for n, a in zip("φθψ", angles, strict=True))
        + "</div>"
    )
    w = (
        ""
        if omega is None or not np.all(np.isfinite(omega))
        else (f" with ω = ({', '.join(f'{x:+.3f}' for x in omega)}) rad/s")
    )
    eqs = [
        (
            "Euler → DCM (§2.4)",
            "R = R<sub>z</sub>(ψ) R<sub>y</sub>(θ) R<sub>x</sub>(φ); v<sub>earth</sub> = R v<sub>body</sub>",
        ),
        ("q → DCM", "R<sub>11</sub> = q0²+q1²−q2²−q3², R<sub>21</sub> = 2(q1q2+q0q3), R<sub>31</sub> = 2(q1q3−q0q2)"),
        (
            "q → Euler (3.28)",
            "φ = atan2(2(q0q1+q2q3), q0²−q1²−q2²+q3²), θ = asin(2(q0q2−q1q3)), "
            "ψ = atan2(2(q0q3+q1q2), q0²+q1²−q2²−q3²)",
        ),
        (
            "DCM → Euler",
            "φ = atan2(R<sub>32</sub>, R<sub>33</sub>), θ = −asin(R<sub>31</sub>), "
            "ψ = atan2(R<sub>21</sub>, R<sub>11</sub>) (the sketch's Euler_angles)",
        ),
        ("kinematics (3.26)", f"q̇ = ½ Ω(ω) q{w}"),
        ("normalisation (3.27)", f"ε = 1 − (q0²+q1²+q2²+q3²) = {eps:+.1e}"),
    ]
    rows = "".join(
        f'<tr><td style="padding:1px 6px 1px 0;white-space:nowrap;color:#555;vertical-align:top">{a}</td>'
        f'<td style="padding:1px 0">{b}</td></tr>'
        for a, b in eqs
    )
    return (
        f'<div style="font-family:system-ui,sans-serif;max-width:100%;overflow-wrap:anywhere;'
        f'padding-right:8px;box-sizing:border-box">'
        f'<div style="display:flex;gap:4px">{dcm}{quat}{euler}</div>'
        f'<table style="{EQ};border-collapse:collapse;margin-top:6px;width:100%">{rows}</table></div>'
    )


def _bar(frac: float, color: str) -> str:
    frac = min(max(float(frac), 0.0), 1.0) if math.isfinite(float(frac)) else 0.0
    return (
        f'<div style="height:9px;background:#e3e6ea;border-radius:4px;overflow:hidden">'
        f'<div style="height:100%;width:{frac * 100:.1f}%;background:{color}"></div></div>'
    )


def _angle(rad: float, units: str, digits: int = 2) -> str:
    if not math.isfinite(float(rad)):
        return "—"
    if units == "rad":
        return f"{_num(rad, 4)} rad"
    return f"{_num(math.degrees(rad), digits)}°"


def _rate3(v, units: str) -> str:
    if units == "rad":
        return "(" + ", ".join(_num(x, 4) for x in v) + ") rad/s"
    return "(" + ", ".join(_num(math.degrees(x), 3) for x in v) + ") °/s"


def _lamp(on: bool, label: str, color: str) -> str:
    bg = color if on else "#dfe3e8"
    return (
        f'<span style="display:inline-block;padding:1px 8px;margin:2px 6px 2px 0;border-radius:9px;'
        f'background:{bg};color:{"#fff" if on else "#555"};font-weight:600">{label}: {"yes" if on else "no"}'
        f"</span>"
    )


def _rows(items) -> str:
    return (
        '<table style="border-collapse:collapse;font-size:13px;margin-top:4px">'
        + "".join(
            f'<tr><td style="padding:1px 8px 1px 0;color:#444">{a}</td>'
            f'<td style="padding:1px 0;font-variant-numeric:tabular-nums"><b>{b}</b></td></tr>'
            for a, b in items
        )
        + "</table>"
    )


def _decoupled_html(state: dict, units: str) -> str:
    """The default filter's corrections ([VQF]): inclination from the low-passed specific force, the
    heading offset δ from the magnetometer, the gyro bias estimate, the rest and disturbance states."""
    items = []
    if state.get("heading_offset") is not None:
        items.append(("heading offset δ (about down)", _angle(state["heading_offset"], units)))
    if state.get("mag_disagreement") is not None:
        items.append(("heading disagreement (last)", _angle(state["mag_disagreement"], units)))
    if state.get("gyro_bias") is not None:
        items.append(("gyro bias estimate b", _rate3(state["gyro_bias"], units)))
    if state.get("gyro_bias_sigma") is not None:
        items.append(("its uncertainty σ<sub>b</sub>", _rate3(state["gyro_bias_sigma"], units)))
    norm = state.get("mag_ref_norm")
    if norm is not None:
        items.append(
            (
                "learned field: norm, dip",
                "not yet"
                if not norm > 0
                else f"{norm:.1f} µT, {_angle(state.get('mag_ref_dip', float('nan')), units, 1)}",
            )
        )
    if state.get("mag_reject_time") is not None:
        items.append(("time spent rejecting the field", f"{state['mag_reject_time']:.1f} s"))
    lamps = _lamp(bool(state.get("rest")), "at rest (bias measured)", "#1e8449") + _lamp(
        bool(state.get("mag_disturbed")), "field disturbed (heading from the gyro)", "#c0392b"
    )
    return (
        f'<div style="font-size:13px;font-family:system-ui,sans-serif">{lamps}{_rows(items)}'
        f'<div style="{EQ}">q = (δ about down) ⊗ q<sub>acc</sub> ⊗ q<sub>gyr</sub>: q<sub>gyr</sub> integrates '
        f"ω − b; q<sub>acc</sub> turns the specific force, low-passed in the almost-inertial frame, onto "
        f"“up” (inclination); δ follows the magnetometer's heading with time constant τ<sub>mag</sub> "
        f"(heading) [VQF Alg. 1]</div></div>"
    )


def drift_html(state: dict, units: str = "deg") -> str:
    """The main filter's drift correction, live, in the display's unit.

    The DCM filter (seed §6.4 Drift_correction): the accelerometer weight
    ``w = clamp(1 − 2·|1 − |a|/g|, 0, 1)``, the roll/pitch error ``e_rp = a × R₃``, the yaw error
    ``e_y = R₃ (R₁₁ sin ψ_m − R₂₁ cos ψ_m)``, and the PI terms ``Ω_P = Kp e``, ``Ω_I += Ki e``.
    The default (decoupled) filter: its heading offset, bias estimate, rest and disturbance states.
    Any other filter: its gyro bias estimate when it has one.
    """
    name = html.escape(str(state.get("name", "")))
    if "heading_offset" in state:
        return _decoupled_html(state, units)
    if "accel_weight" not in state:
        bias = state.get("gyro_bias")
        items = [] if bias is None else [("gyro bias estimate", _rate3(bias, units))]
        if state.get("mag_heading") is not None and math.isfinite(float(state["mag_heading"])):
            items.append(("tilt-compensated compass ψ<sub>m</sub>", _angle(state["mag_heading"], units, 1)))
        if not items:
            return (
                f'<div style="font-size:13px;font-family:system-ui,sans-serif"><b>{name}</b> keeps no '
                "drift-correction state to show.</div>"
            )
        return f'<div style="font-size:13px;font-family:system-ui,sans-serif">{_rows(items)}</div>'
    w = float(state["accel_weight"])
    rows = []
    for key, label, eq in (
        ("error_rollpitch", "e<sub>rp</sub> roll/pitch error", "a × R₃ (unitless)"),
        ("error_yaw", "e<sub>y</sub> yaw error", "R₃ (R₁₁ sin ψ<sub>m</sub> − R₂₁ cos ψ<sub>m</sub>)"),
        ("omega_P", "Ω<sub>P</sub> proportional", "Kp·e (rad/s)"),
        ("omega_I", "Ω<sub>I</sub> integral", "Σ Ki·e (rad/s) = −bias"),
    ):
        v = state.get(key)
        if v is None:
            continue
        vals = "".join(f'<td style="{CELL}">{_num(x, 4)}</td>' for x in v)
        rows.append(
            f'<tr><td style="padding:1px 4px">{label}</td>{vals}'
            f'<td style="padding:1px 4px;color:#555;font-size:12px">{eq}</td></tr>'
        )
    mag = state.get("mag_heading")
    mag_line = (
        ""
        if mag is None or not math.isfinite(float(mag))
        else (
            f"<div>tilt-compensated compass ψ<sub>m</sub> = {(float(mag) % (2 * math.pi)):.3f} rad</div>"
            if units == "rad"
            else f"<div>tilt-compensated compass ψ<sub>m</sub> = {math.degrees(float(mag)) % 360:.1f}°</div>"
        )
    )
    return (
        f'<div style="font-size:13px;font-family:system-ui,sans-serif">'
        f'<div><b>accelerometer weight</b> w = clamp(1 − 2·|1 − |a|/g|, 0, 1) = <b id="accel-weight">{w:.2f}</b>'
        f" — how much the accelerometer corrects roll and pitch now (1 at 1 g, 0 beyond ±0.5 g)</div>"
        f"{_bar(w, '#2e86de')}{mag_line}"
        f'<table style="margin-top:4px;border-collapse:collapse;font-size:13px">'
        f'<tr><td></td><td style="{CELL}">x</td><td style="{CELL}">y</td><td style="{CELL}">z</td><td></td></tr>'
        f"{''.join(rows)}</table>"
        f'<div style="{EQ}">Matrix_update: R ← R (I + [(ω + Ω<sub>P</sub> + Ω<sub>I</sub>) dt]<sub>×</sub>)</div>'
        f"</div>"
    )


# --------------------------------------------------------------------------- gimbal lock


def gimbal_rig(roll: float, pitch: float, yaw: float) -> dict:
    """The three gimbal axes of a ZYX Euler rig (radians in), in earth NED coordinates.

    The outer gimbal turns about the earth's down axis (yaw), the middle one about its own y axis
    (pitch), the inner one about its own x axis (roll). Their angle ``roll_yaw_angle_deg`` is
    90° − |θ|: at θ = ±90° the roll and yaw axes coincide and one degree of freedom is lost.
    ``equivalent`` is the ZYX triple the same attitude decodes to (at the lock, all the roll goes
    into yaw).
    """
    Rz = rot.euler_to_dcm(0.0, 0.0, yaw)
    Rzy = rot.euler_to_dcm(0.0, pitch, yaw)
    yaw_axis = np.array([0.0, 0.0, 1.0])
    pitch_axis = Rz @ np.array([0.0, 1.0, 0.0])
    roll_axis = Rzy @ np.array([1.0, 0.0, 0.0])
    cos_a = abs(float(roll_axis @ yaw_axis))
    angle = math.degrees(math.acos(min(1.0, cos_a)))
    q = rot.euler_to_quat(roll, pitch, yaw)
    return {
        "yaw_axis": yaw_axis,
        "pitch_axis": pitch_axis,
        "roll_axis": roll_axis,
        "roll_yaw_angle_deg": angle,
        "q": q,
        "equivalent": tuple(float(a) for a in rot.quat_to_euler(q)),
    }


def gimbal_html(roll: float, pitch: float, yaw: float, units: str = "deg") -> str:
    rig = gimbal_rig(roll, pitch, yaw)
    a = rig["roll_yaw_angle_deg"]
    er, ep, ey = (math.degrees(x) for x in rig["equivalent"])
    locked = a < 1.0
    color = "#c0392b" if a < 10 else "#333"
    note = (
        "<b>Locked:</b> the green pitch ring lies in the blue yaw ring's plane and the red roll axle "
        "lies on the blue yaw axle; turning either does the same thing, and no ring is left to turn "
        "about the third direction."
        if locked
        else "Move pitch to ±90° and watch the green ring swing into the blue ring's plane."
    )
    if units == "rad":
        ang, eq = f"{math.radians(a):.3f} rad", "π/2 − |θ|"
        back = ", ".join(f"{n} {math.radians(v):+.3f} rad" for n, v in zip("φθψ", (er, ep, ey), strict=True))
    else:
        ang, eq = f"{a:.1f}°", "90° − |θ|"
        back = ", ".join(f"{n} {v:+.1f}°" for n, v in zip("φθψ", (er, ep, ey), strict=True))
    return (
        f'<div style="font-size:13px;font-family:system-ui,sans-serif">'
        f'Angle between the roll axis and the yaw axis: <b id="rig-angle" style="color:{color}">{ang}</b> '
        f"(= {eq})<br>{note}<br>"
        f"The same attitude decodes back to {back} "
        f"(at the lock the decoder puts all of the turn about the vertical into yaw).</div>"
    )
