"""The instruments' SVG shows what it should: read back the geometry a viewer sees."""

import math
import re
import xml.etree.ElementTree as ET

import pytest

from ahrs_viz.dashboard import instruments as ins

NS = {"s": "http://www.w3.org/2000/svg"}


def parse(svg: str) -> ET.Element:
    return ET.fromstring(svg)  # well-formed XML, or this raises


def by_id(root: ET.Element, id_: str) -> ET.Element | None:
    for el in root.iter():
        if el.get("id") == id_:
            return el
    return None


def rotation(el: ET.Element) -> float:
    m = re.search(r"rotate\(([-\d.]+)", el.get("transform"))
    return float(m.group(1))


def translation(el: ET.Element) -> tuple[float, float]:
    m = re.search(r"translate\(([-\d.]+)[ ,]+([-\d.]+)\)", el.get("transform"))
    return float(m.group(1)), float(m.group(2))


def texts(root: ET.Element) -> dict[str, tuple[float, float]]:
    return {el.text: (float(el.get("x")), float(el.get("y"))) for el in root.iter(f"{{{NS['s']}}}text")}


@pytest.mark.parametrize("heading", [0.0, 37.5, 90.0, 181.2, 359.9, -45.0, 725.0])
def test_compass_pointer_turns_to_the_heading(heading):
    root = parse(ins.compass_svg(heading))
    assert rotation(by_id(root, "compass-heading")) == pytest.approx(heading % 360, abs=0.01)
    assert f"MAG {heading % 360:05.1f}°" in texts(root)


def test_compass_labels_sit_at_their_bearings():
    t = texts(parse(ins.compass_svg(0.0)))
    cx = cy = 100.0
    for i, name in enumerate(ins.CARDINALS):
        x, y = t[name]
        bearing = math.degrees(math.atan2(x - cx, cy - y)) % 360  # clockwise from up
        assert bearing == pytest.approx(45 * i, abs=0.1), name
    assert t["N"][1] < cy < t["S"][1] and t["W"][0] < cx < t["E"][0]


def test_compass_true_heading_and_course_only_when_known():
    plain = parse(ins.compass_svg(100.0))
    assert by_id(plain, "compass-true") is None and by_id(plain, "compass-course") is None
    root = parse(ins.compass_svg(100.0, true_heading_deg=104.5, declination_deg=4.5, course_deg=250.0))
    assert rotation(by_id(root, "compass-true")) == pytest.approx(104.5)
    assert rotation(by_id(root, "compass-course")) == pytest.approx(250.0)
    t = texts(root)
    assert "TRUE 104.5°  (decl +4.5°)" in t and "GPS course 250.0°" in t


@pytest.mark.parametrize("roll,pitch", [(0, 0), (30, 0), (-45, 12.5), (10, -20), (170, 80)])
def test_horizon_banks_against_the_roll_and_drops_with_the_pitch(roll, pitch):
    root = parse(ins.attitude_indicator_svg(roll, pitch))
    horizon = by_id(root, "adi-horizon")
    # Banking right (roll > 0) tilts the horizon anticlockwise on screen; pitching up moves it down.
    assert rotation(horizon) == pytest.approx(-roll, abs=0.01)
    assert translation(horizon) == pytest.approx((0.0, pitch * ins.ADI_PX_PER_DEG), abs=0.01)
    assert rotation(by_id(root, "adi-bank")) == pytest.approx(-roll, abs=0.01)
    assert ins.adi_horizon_transform(roll, pitch) == pytest.approx((-roll, pitch * ins.ADI_PX_PER_DEG))


def test_pitch_ladder_and_bank_scale_are_there():
    root = parse(ins.attitude_indicator_svg(0, 0))
    t = [el.text for el in by_id(root, "adi-horizon").iter(f"{{{NS['s']}}}text")]
    for p in ("10", "20", "30"):
        assert t.count(p) == 4  # up and down, left and right
    # numbers near the rim are left out: rolled, they would run into the bank ticks
    assert "40" not in t and "90" not in t
    t85 = [el.text for el in by_id(parse(ins.attitude_indicator_svg(45, 85)), "adi-horizon").iter(f"{{{NS['s']}}}text")]
    assert t85.count("90") == 2 and t85.count("80") == 2 and "40" not in t85
    assert "NEAR ±90° PITCH" not in ET.tostring(root, encoding="unicode")
    assert "NEAR ±90° PITCH" in ins.attitude_indicator_svg(0, 85, warn=True)


@pytest.mark.parametrize("kind,ned,enu", [("roll", 25.0, 25.0), ("pitch", 10.0, -10.0), ("yaw", 120.0, -30.0)])
def test_dials_draw_the_same_attitude_in_either_frame(kind, ned, enu):
    a = rotation(by_id(parse(ins.dial_svg(kind, ned, frame="NED")), f"dial-{kind}"))
    b = rotation(by_id(parse(ins.dial_svg(kind, enu, frame="ENU")), f"dial-{kind}"))
    assert a == pytest.approx(b)
    # roll: right wing down turns clockwise (rear view); pitch: nose up anticlockwise (nose right);
    # yaw: the heading, clockwise from north (top view).
    assert a == pytest.approx({"roll": 25.0, "pitch": -10.0, "yaw": 120.0}[kind])


def test_dial_scale_labels_follow_the_frame():
    def is_up(pos):  # straight above the dial's centre (60, 58)
        return pos[0] == pytest.approx(60.0) and pos[1] < 58.0 - 20

    assert is_up(ins.dial_label_position("pitch", 90, "NED"))  # nose up is +90 in FRD
    assert is_up(ins.dial_label_position("pitch", -90, "ENU"))  # and −90 in FLU
    assert not is_up(ins.dial_label_position("pitch", 90, "ENU"))
    assert is_up(ins.dial_label_position("yaw", 0, "NED"))  # yaw 0: north
    assert is_up(ins.dial_label_position("yaw", 90, "ENU"))  # ENU yaw 90°: north
    t = texts(parse(ins.dial_svg("yaw", 0.0, frame="NED")))
    assert is_up(t["N"]) and t["E"][0] > 60
    assert is_up(texts(parse(ins.dial_svg("pitch", 0.0, frame="NED")))["+90"])
    assert "+π/2" in texts(parse(ins.dial_svg("roll", 0.0, units="rad")))
    assert "YAW ↺ from E" in texts(parse(ins.dial_svg("yaw", 0.0, frame="ENU")))


def test_flags_show_every_lamp_and_light_the_active_ones():
    out = ins.flags_html(
        [
            ("accel_ignored", "accelerometer ignored", True, "far from 1 g"),
            ("mag_disturbed", "magnetic disturbance", False, ""),
        ],
        gimbal="pitch +85°",
    )
    assert 'data-flag="accel_ignored" data-active="1"' in out
    assert 'data-flag="mag_disturbed" data-active="0"' in out
    assert 'title="far from 1 g"' in out and 'id="gimbal-warning"' in out
    assert 'id="gimbal-warning"' not in ins.flags_html([], "")
