"""The dashboard's instruments as SVG text: plain functions of angles, so tests can read them.

Screen conventions (SVG: y points down, ``rotate(a)`` turns clockwise): every instrument draws the
physical attitude, so a nose-up aircraft looks nose-up whatever frame the numbers are given in.
Each moving part is one ``<g>`` with an ``id`` and a single ``rotate(...)``/``translate(...)``
transform, which is what the tests and the browser test check:

- compass rose (north up, fixed card): ``#compass-heading`` is ``rotate(heading)``; optional bugs
  ``#compass-true`` (true heading) and ``#compass-course`` (GPS course over ground);
- attitude indicator: ``#adi-horizon`` is ``rotate(−roll) translate(0, pitch·k)`` (banking right
  tilts the horizon anticlockwise; pitching up moves it down), the bank pointer turns with it;
- roll, pitch and yaw dials (the seed's viewer): a rear, side and top view of the aircraft,
  ``#dial-<kind>`` turned by :func:`dial_screen_angle`.
"""

from __future__ import annotations

import functools
import html
import math

CARDINALS = ("N", "NE", "E", "SE", "S", "SW", "W", "NW")

# Colours: dark faces with light markings, as panel instruments; the nav-light convention for wings.
BG = "#232830"  # the instrument's card
FACE = "#0f1215"
RIM = "#59616b"
MARK = "#e8ecf0"
DIM = "#9aa4ae"
ACCENT = "#ffb000"  # the aircraft symbol / pointer
NORTH = "#ff5a4e"
SKY = "#3b88d6"
GROUND = "#8a5a2c"
PORT = "#ff4d4d"  # left wingtip: red
STARBOARD = "#3ddc4a"  # right wingtip: green
TRUE_BUG = "#47d7ff"
COURSE_BUG = "#e86bff"
WARN = "#ff3b30"

ADI_PX_PER_DEG = 2.0  # pitch ladder scale: ±40° fills the window
FONT = "font-family=\"system-ui, -apple-system, 'Segoe UI', sans-serif\""


def _f(x: float) -> str:
    """A number for SVG: short, and never '-0'."""
    s = f"{x:.2f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def polar(cx: float, cy: float, r: float, angle_deg: float) -> tuple[float, float]:
    """The point at ``r`` from the centre, ``angle_deg`` clockwise from straight up (screen)."""
    a = math.radians(angle_deg)
    return cx + r * math.sin(a), cy - r * math.cos(a)


def _svg(body: str, w: float, h: float, label: str) -> str:
    return (
        f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {_f(w)} {_f(h)}" width="100%" '
        f'role="img" aria-label="{html.escape(label)}" style="display:block" {FONT}>'
        f'<rect width="{_f(w)}" height="{_f(h)}" rx="8" fill="{BG}"/>{body}</svg>'
    )


def _text(x, y, s, size, fill=MARK, weight="normal", anchor="middle", extra="") -> str:
    return (
        f'<text x="{_f(x)}" y="{_f(y)}" font-size="{_f(size)}" fill="{fill}" font-weight="{weight}" '
        f'text-anchor="{anchor}" dominant-baseline="central"{extra}>{html.escape(s)}</text>'
    )


def _ticks(cx, cy, r, step, long_every, short=4.0, long=9.0, width=1.0, color=MARK) -> str:
    out = []
    for i in range(int(round(360 / step))):
        a = i * step
        ln = long if round(a) % long_every == 0 else short
        x1, y1 = polar(cx, cy, r, a)
        x2, y2 = polar(cx, cy, r - ln, a)
        out.append(
            f'<line x1="{_f(x1)}" y1="{_f(y1)}" x2="{_f(x2)}" y2="{_f(y2)}" stroke="{color}" '
            f'stroke-width="{_f(width if ln == long else width * 0.7)}"/>'
        )
    return "".join(out)


@functools.cache
def _top_view(scale: float = 1.0, fill=ACCENT) -> str:
    """An aircraft seen from above, nose up (north), centred on the origin."""
    s = scale
    pts = [
        (0, -30),
        (4, -22),
        (4, -6),
        (30, 4),
        (30, 9),
        (4, 5),
        (3, 20),
        (11, 26),
        (11, 29),
        (0, 27),
        (-11, 29),
        (-11, 26),
        (-3, 20),
        (-4, 5),
        (-30, 9),
        (-30, 4),
        (-4, -6),
        (-4, -22),
    ]
    d = " ".join(f"{_f(x * s)},{_f(y * s)}" for x, y in pts)
    return (
        f'<polygon points="{d}" fill="{fill}" stroke="#000" stroke-width="0.8"/>'
        f'<circle cx="{_f(-29 * s)}" cy="{_f(6.5 * s)}" r="{_f(2.2 * s)}" fill="{PORT}"/>'
        f'<circle cx="{_f(29 * s)}" cy="{_f(6.5 * s)}" r="{_f(2.2 * s)}" fill="{STARBOARD}"/>'
    )


@functools.cache
def _rear_view(scale: float = 1.0) -> str:
    """An aircraft seen from behind (looking forward): its right wing on the right of the screen."""
    s = scale
    return (
        f'<line x1="{_f(-36 * s)}" y1="0" x2="{_f(36 * s)}" y2="0" stroke="{ACCENT}" '
        f'stroke-width="{_f(4 * s)}" stroke-linecap="round"/>'
        f'<line x1="{_f(-12 * s)}" y1="{_f(-9 * s)}" x2="{_f(12 * s)}" y2="{_f(-9 * s)}" stroke="{ACCENT}" '
        f'stroke-width="{_f(2.5 * s)}" stroke-linecap="round"/>'
        f'<line x1="0" y1="0" x2="0" y2="{_f(-19 * s)}" stroke="{ACCENT}" stroke-width="{_f(3 * s)}" '
        f'stroke-linecap="round"/>'
        f'<circle cx="0" cy="0" r="{_f(6 * s)}" fill="{ACCENT}" stroke="#000" stroke-width="0.8"/>'
        f'<circle cx="{_f(-36 * s)}" cy="0" r="{_f(2.6 * s)}" fill="{PORT}"/>'
        f'<circle cx="{_f(36 * s)}" cy="0" r="{_f(2.6 * s)}" fill="{STARBOARD}"/>'
    )


@functools.cache
def _side_view(scale: float = 1.0) -> str:
    """An aircraft seen from its right side: nose to the right of the screen, fin up."""
    s = scale
    body = [(38, 0), (30, -4), (-28, -3), (-36, -16), (-40, -16), (-38, 2), (30, 4)]
    d = " ".join(f"{_f(x * s)},{_f(y * s)}" for x, y in body)
    return (
        f'<polygon points="{d}" fill="{ACCENT}" stroke="#000" stroke-width="0.8"/>'
        f'<rect x="{_f(-6 * s)}" y="{_f(-1.5 * s)}" width="{_f(16 * s)}" height="{_f(3 * s)}" fill="#000" '
        f'opacity="0.45"/>'
        f'<circle cx="{_f(24 * s)}" cy="{_f(-1.5 * s)}" r="{_f(2 * s)}" fill="#cfe8ff"/>'
    )


# --------------------------------------------------------------------------- compass


def bearing_text(deg: float, units: str = "deg") -> str:
    """A bearing (clockwise from north) in the display's unit: ``106.8°`` or ``1.865 rad``."""
    if units == "rad":
        return f"{math.radians(deg % 360):.3f} rad"
    return f"{deg % 360:05.1f}°"


def compass_svg(
    heading_deg: float,
    *,
    true_heading_deg: float | None = None,
    course_deg: float | None = None,
    declination_deg: float | None = None,
    title: str = "heading",
    units: str = "deg",
) -> str:
    """A north-up compass rose with the aircraft turned to ``heading_deg`` (clockwise from north).

    ``true_heading_deg`` adds a bug at the true heading (magnetic + declination) and a second
    readout; ``course_deg`` adds the GPS course over ground. Labels N, NE, E ... sit at their
    bearings on the card (see :func:`compass_label_positions`).
    """
    cx = cy = 100.0
    r = 94.0
    parts = [_compass_card(cx, cy, r)]
    if true_heading_deg is not None:
        tx, ty = polar(cx, cy, r - 2, 0)
        parts.append(
            f'<g id="compass-true" transform="rotate({_f(true_heading_deg % 360)} {_f(cx)} {_f(cy)})">'
            f'<polygon points="{_f(tx - 7)},{_f(ty - 4)} {_f(tx + 7)},{_f(ty - 4)} {_f(tx)},{_f(ty + 9)}" '
            f'fill="{TRUE_BUG}" stroke="#000" stroke-width="0.6"/></g>'
        )
    if course_deg is not None:
        tx, ty = polar(cx, cy, r - 2, 0)
        parts.append(
            f'<g id="compass-course" transform="rotate({_f(course_deg % 360)} {_f(cx)} {_f(cy)})">'
            f'<polygon points="{_f(tx)},{_f(ty - 5)} {_f(tx + 5)},{_f(ty + 3)} {_f(tx)},{_f(ty + 11)} '
            f'{_f(tx - 5)},{_f(ty + 3)}" fill="{COURSE_BUG}" stroke="#000" stroke-width="0.6"/></g>'
        )
    # The pointer: a lubber line from the centre to the rim, and the aircraft seen from above.
    parts.append(
        f'<g id="compass-heading" transform="rotate({_f(heading_deg % 360)} {_f(cx)} {_f(cy)})">'
        f'<line x1="{_f(cx)}" y1="{_f(cy - 30)}" x2="{_f(cx)}" y2="{_f(cy - r + 6)}" stroke="{ACCENT}" '
        f'stroke-width="3" stroke-linecap="round"/>'
        f'<g transform="translate({_f(cx)} {_f(cy)})">{_top_view(0.95)}</g></g>'
    )
    parts.append(f'<polygon points="{_f(cx - 6)},2 {_f(cx + 6)},2 {_f(cx)},12" fill="{MARK}"/>')  # fixed index
    lines = [(f"MAG {bearing_text(heading_deg, units)}", ACCENT)]
    if true_heading_deg is not None:
        d = (
            ""
            if declination_deg is None
            else (
                f"  (decl {math.radians(declination_deg):+.3f} rad)"
                if units == "rad"
                else f"  (decl {declination_deg:+.1f}°)"
            )
        )
        lines.append((f"TRUE {bearing_text(true_heading_deg, units)}{d}", TRUE_BUG))
    if course_deg is not None:
        lines.append((f"GPS course {bearing_text(course_deg, units)}", COURSE_BUG))
    y = 208.0
    for s, color in lines:
        parts.append(_text(cx, y, s, 13, color, "bold"))
        y += 15
    return _svg("".join(parts), 200, y - 4, f"{title} {heading_deg % 360:.1f} degrees")


@functools.cache
def _compass_card(cx: float, cy: float, r: float) -> str:
    """The fixed card: face, ticks every 5°, N NE E ... and the tens of degrees every 30°."""
    parts = [
        f'<circle cx="{_f(cx)}" cy="{_f(cy)}" r="{_f(r)}" fill="{FACE}" stroke="{RIM}" stroke-width="3"/>',
        _ticks(cx, cy, r - 3, 5, 30, short=4, long=10, width=1.4),
    ]
    for name, (x, y) in compass_label_positions(cx, cy).items():
        big = len(name) == 1
        parts.append(_text(x, y, name, 17 if big else 11, NORTH if name == "N" else MARK, "bold" if big else "normal"))
    for a in range(30, 360, 30):
        if a % 90:
            x, y = polar(cx, cy, r - 22, a)
            parts.append(_text(x, y, f"{a // 10}", 9, DIM))
    return "".join(parts)


def compass_label_positions(cx: float = 100.0, cy: float = 100.0, r: float = 66.0) -> dict[str, tuple[float, float]]:
    """Where the compass rose writes N, NE, E ... (N at the top, E on the right)."""
    return {name: polar(cx, cy, r, 45 * i) for i, name in enumerate(CARDINALS)}


# --------------------------------------------------------------------------- attitude indicator


def attitude_indicator_svg(roll_deg: float, pitch_deg: float, *, warn: bool = False, caption: str | None = None) -> str:
    """Artificial horizon: sky/ground with a pitch ladder (every 5°, labelled every 10°) and a bank
    scale (0, 10, 20, 30, 45, 60°) with a sky pointer; the aircraft symbol is fixed in the middle."""
    cx = cy = 100.0
    r = 92.0
    k = ADI_PX_PER_DEG
    horizon, bank = _adi_static(cx, cy, r)
    px, py = polar(cx, cy, r - 14, 0)
    rot = f"rotate({_f(-roll_deg)} {_f(cx)} {_f(cy)})"
    body = (
        f'<defs><clipPath id="adi-clip"><circle cx="{_f(cx)}" cy="{_f(cy)}" r="{_f(r)}"/></clipPath></defs>'
        f'<g clip-path="url(#adi-clip)">'
        f'<g id="adi-horizon" transform="{rot} translate(0 {_f(pitch_deg * k)})">{horizon}'
        f"{_ladder_numbers(cx, cy, r, pitch_deg)}</g>"
        f"{bank}"
        f'<g id="adi-bank" transform="{rot}"><polygon points="{_f(px)},{_f(py)} {_f(px - 7)},{_f(py + 11)} '
        f'{_f(px + 7)},{_f(py + 11)}" fill="{ACCENT}" stroke="#000" stroke-width="0.8"/></g>'
        f"</g>"
        f'<circle cx="{_f(cx)}" cy="{_f(cy)}" r="{_f(r)}" fill="none" stroke="{RIM}" stroke-width="4"/>'
        # the fixed aircraft symbol: two wing bars and a centre dot
        f'<path d="M{_f(cx - 52)},{_f(cy)} h28 l8,9 M{_f(cx + 52)},{_f(cy)} h-28 l-8,9" fill="none" '
        f'stroke="{ACCENT}" stroke-width="5" stroke-linecap="round" stroke-linejoin="round"/>'
        f'<circle cx="{_f(cx)}" cy="{_f(cy)}" r="3.5" fill="{ACCENT}"/>'
        f'<polygon points="{_f(cx)},{_f(cy - r + 1)} {_f(cx - 6)},{_f(cy - r - 8)} {_f(cx + 6)},{_f(cy - r - 8)}" '
        f'fill="#fff"/>'
    )
    if warn:
        body += f'<rect x="{_f(cx - 58)}" y="{_f(cy + 50)}" width="116" height="18" rx="4" fill="{WARN}"/>' + _text(
            cx, cy + 59, "NEAR ±90° PITCH", 11, "#fff", "bold"
        )
    if caption is None:
        caption = f"bank {roll_deg:+.1f}°   pitch {pitch_deg:+.1f}°"
    body += _text(cx, 210, caption, 13, MARK, "bold")
    return _svg(body, 200, 218, f"attitude: roll {roll_deg:.1f}, pitch {pitch_deg:.1f} degrees")


LADDER_LABEL_DX = 36.0  # px from the centre line to a ladder number


def _ladder_numbers(cx: float, cy: float, r: float, pitch_deg: float) -> str:
    """The ladder's numbers (every 10°) that sit well inside the bank scale now: one near the rim
    would run into the bank ticks when the horizon is rolled (the roll keeps its distance from the
    centre; the pitch moves it)."""
    k = ADI_PX_PER_DEG
    out = []
    for p in range(-90, 91, 10):
        if p == 0 or math.hypot(LADDER_LABEL_DX + 6, (p - pitch_deg) * k) > r - 16:
            continue
        y = cy - p * k
        out.append(_text(cx - LADDER_LABEL_DX, y, str(abs(p)), 11, "#fff", "bold"))
        out.append(_text(cx + LADDER_LABEL_DX, y, str(abs(p)), 11, "#fff", "bold"))
    return "".join(out)


@functools.cache
def _adi_static(cx: float, cy: float, r: float) -> tuple[str, str]:
    """The horizon (sky, ground, pitch ladder) before it is moved, and the fixed bank scale."""
    k = ADI_PX_PER_DEG
    ladder = []
    for p in range(-90, 91, 5):
        if p == 0:
            continue
        y = cy - p * k
        half = 26 if p % 10 == 0 else 12
        ladder.append(
            f'<line x1="{_f(cx - half)}" y1="{_f(y)}" x2="{_f(cx + half)}" y2="{_f(y)}" stroke="#fff" '
            f'stroke-width="{1.6 if p % 10 == 0 else 1}"/>'
        )
    horizon = (
        f'<rect x="-400" y="-1000" width="1000" height="{_f(1000 + cy)}" fill="{SKY}"/>'
        f'<rect x="-400" y="{_f(cy)}" width="1000" height="1000" fill="{GROUND}"/>'
        f'<line x1="-400" y1="{_f(cy)}" x2="600" y2="{_f(cy)}" stroke="#fff" stroke-width="2"/>' + "".join(ladder)
    )
    bank = []
    for a in (-60, -45, -30, -20, -10, 0, 10, 20, 30, 45, 60):
        ln = 10 if a % 30 == 0 else 6
        x1, y1 = polar(cx, cy, r - 1, a)
        x2, y2 = polar(cx, cy, r - 1 - ln, a)
        bank.append(f'<line x1="{_f(x1)}" y1="{_f(y1)}" x2="{_f(x2)}" y2="{_f(y2)}" stroke="#fff" stroke-width="2"/>')
    return horizon, "".join(bank)


def adi_horizon_transform(roll_deg: float, pitch_deg: float) -> tuple[float, float]:
    """(screen rotation in degrees, downward shift in px) of the horizon for a roll and a pitch."""
    return -roll_deg, pitch_deg * ADI_PX_PER_DEG


# --------------------------------------------------------------------------- the three dials

DIAL_KINDS = ("roll", "pitch", "yaw")


def dial_screen_angle(kind: str, angle_deg: float, frame: str = "NED") -> float:
    """How far (degrees, clockwise on screen) the dial turns its aircraft for an angle given in
    ``frame``'s convention.

    NED/FRD: roll > 0 is right wing down (clockwise in a rear view), pitch > 0 nose up
    (anticlockwise in a right-side view), yaw is the heading (clockwise from north, top view).
    ENU/FLU (x forward, y left, z up): roll is the same, pitch > 0 is nose down, yaw is measured
    anticlockwise from east (yaw = 90° − heading).
    """
    enu = frame.upper() == "ENU"
    if kind == "roll":
        return angle_deg
    if kind == "pitch":
        return angle_deg if enu else -angle_deg
    if kind == "yaw":
        return 90.0 - angle_deg if enu else angle_deg
    raise ValueError(f"unknown dial {kind!r}")


def _dial_zero(kind: str) -> float:
    """Screen bearing (clockwise from up) of the aircraft's reference tip at screen angle 0."""
    return 0.0 if kind == "yaw" else 90.0  # yaw: the nose, up; roll: the right wingtip; pitch: the nose, right


def dial_label_position(
    kind: str, value_deg: float, frame: str = "NED", cx: float = 60.0, cy: float = 58.0, r: float | None = None
) -> tuple[float, float]:
    """Where the dial writes the scale value ``value_deg`` (the tip points there at that angle)."""
    if r is None:
        r = 37.0 if kind == "yaw" else 32.0  # numbers sit further in than the long ticks
    return polar(cx, cy, r, _dial_zero(kind) + dial_screen_angle(kind, value_deg, frame))


RAD_LABELS = {0: "0", 90: "+π/2", 180: "π", -90: "−π/2"}


@functools.cache
def _dial_face(kind: str, frame: str, units: str, cx: float, cy: float, r: float) -> str:
    """A dial's fixed face: ticks every 15°, the reference horizon and the scale labels."""
    parts = [
        f'<circle cx="{_f(cx)}" cy="{_f(cy)}" r="{_f(r)}" fill="{FACE}" stroke="{RIM}" stroke-width="2.5"/>',
        _ticks(cx, cy, r - 2, 15, 45, short=3, long=7, width=1.2, color=DIM),
    ]
    if kind in ("roll", "pitch"):  # the horizon the angle is measured from
        parts.append(
            f'<line x1="{_f(cx - r + 10)}" y1="{_f(cy)}" x2="{_f(cx + r - 10)}" y2="{_f(cy)}" stroke="{DIM}" '
            f'stroke-width="0.8" stroke-dasharray="3 3"/>'
        )
    names = {"NED": {0: "N", 90: "E", 180: "S", -90: "W"}, "ENU": {0: "E", 90: "N", 180: "W", -90: "S"}}
    for v in (0, 90, 180, -90):
        x, y = dial_label_position(kind, v, frame, cx, cy)
        if kind == "yaw":  # the compass points; the subtitle says where yaw counts from
            name = names[frame.upper()][v]
            parts.append(_text(x, y, name, 12, NORTH if name == "N" else DIM, "bold"))
        else:
            label = RAD_LABELS[v] if units == "rad" else ("180" if v == 180 else (f"{v:+d}" if v else "0"))
            if v in (0, 180):  # off the dashed horizon: above it, or below for pitch (the side view's fin is up)
                y += 10 if kind == "pitch" else -9
            parts.append(_text(x, y, label, 11, DIM, "bold"))
    return "".join(parts)


def dial_svg(
    kind: str,
    angle_deg: float,
    *,
    frame: str = "NED",
    value_text: str | None = None,
    warn: bool = False,
    units: str = "deg",
) -> str:
    """One of the seed viewer's three dials: the aircraft seen from behind (roll), from its right
    side (pitch) or from above (yaw), turned by the angle, with a scale and the value below."""
    cx, cy, r = 60.0, 58.0, 52.0
    parts = [_dial_face(kind, frame.upper(), units, cx, cy, r)]
    shape = {"roll": _rear_view(1.05), "pitch": _side_view(1.0), "yaw": _top_view(1.05)}[kind]
    parts.append(
        f'<g id="dial-{kind}" transform="translate({_f(cx)} {_f(cy)}) '
        f'rotate({_f(dial_screen_angle(kind, angle_deg, frame))})">{shape}</g>'
    )
    title = kind.upper()
    if kind == "yaw":
        title += " ↺ from E" if frame.upper() == "ENU" else " ↻ from N"
    parts.append(_text(cx, 124, title, 11, WARN if warn else DIM, "bold"))
    parts.append(_text(cx, 140, value_text if value_text is not None else f"{angle_deg:+.1f}°", 15, MARK, "bold"))
    return _svg("".join(parts), 120, 147, f"{kind} {angle_deg:.1f}")


# --------------------------------------------------------------------------- flags


def flags_html(flags: list[tuple[str, str, bool, str]], gimbal: str = "") -> str:
    """Status lamps: every known flag is shown, lit when active (key, label, active, detail).

    ``gimbal`` (text) adds the red gimbal-lock banner.
    """
    lamps = []
    for key, label, active, detail in flags:
        style = (
            "background:#ffb000;color:#1b1b1b;border-color:#ffb000"
            if active
            else "background:transparent;color:#8a949e;border-color:#c8ced4"
        )
        tip = html.escape(detail or label, quote=True)
        lamps.append(
            f'<span data-flag="{key}" data-active="{int(active)}" title="{tip}" '
            f'style="display:inline-block;margin:2px 3px 2px 0;padding:1px 7px;border:1px solid;'
            f'border-radius:9px;font-size:13px;font-weight:600;{style}">{html.escape(label)}</span>'
        )
    out = (
        f'<div style="line-height:1.5;font-family:system-ui,sans-serif"><span style="font-size:13px;'
        f'color:#666;margin-right:4px">status</span>{"".join(lamps)}</div>'
    )
    if gimbal:
        out += (
            f'<div id="gimbal-warning" style="margin-top:5px;padding:5px 8px;border-radius:6px;'
            f'background:{WARN};color:#fff;font-size:12px;font-weight:600">{html.escape(gimbal)}</div>'
        )
    return out
