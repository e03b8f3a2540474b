"""Magnetometer calibration: a known hard/soft iron distortion is recovered, headings come right,
and fits from too little of the sphere are refused."""

import math

import numpy as np
import pytest
from cli_proc import main_in_process

from ahrs_viz import rotation as rot
from ahrs_viz.samples import GRAVITY, ImuData
from ahrs_viz.sensors import calibration as cal

FIELD = 48.0  # µT
DIP = math.radians(60.0)
EARTH_FIELD = FIELD * np.array([math.cos(DIP), 0.0, math.sin(DIP)])  # NED, no declination
HARD_IRON = np.array([12.0, -7.5, 20.0])
# A symmetric soft-iron distortion (m_raw = D m + h) along axes turned away from the body axes.
_R = rot.quat_to_dcm(rot.quat_from_axis_angle([1.0, 2.0, 3.0], 0.7))
DISTORTION = _R @ np.diag([1.15, 0.95, 0.88]) @ _R.T
NOISE = 0.2  # µT per axis (LSM303-class)


def random_attitudes(n, rng):
    return rot.quat_normalize(rng.normal(size=(n, 4)))


def distorted_run(n=3000, seed=0, distortion=DISTORTION, hard_iron=HARD_IRON, noise=NOISE, q=None):
    """(raw field, true attitudes): the earth field seen over many attitudes, distorted, with noise."""
    rng = np.random.default_rng(seed)
    q = random_attitudes(n, rng) if q is None else q
    body = np.einsum("nji,j->ni", rot.quat_to_dcm(q), EARTH_FIELD)  # Rᵀ m_earth
    return body @ distortion.T + hard_iron + rng.normal(scale=noise, size=body.shape), q


def unit_det(S):
    return S / np.cbrt(np.linalg.det(S))


def heading_rms_deg(mag, q):
    return math.degrees(float(np.sqrt(np.mean(cal.heading_errors(mag, q) ** 2))))


@pytest.fixture(scope="module")
def run():
    raw, q = distorted_run()
    return raw, q, cal.fit_ellipsoid(raw)


def test_ellipsoid_fit_recovers_hard_iron_within_1_percent_of_the_field(run):
    raw, q, c = run
    assert np.linalg.norm(c.h - HARD_IRON) < 0.01 * FIELD
    assert c.method == "ellipsoid" and c.samples == len(raw)


def test_ellipsoid_fit_recovers_soft_iron_within_2_percent_up_to_scale(run):
    _, _, c = run
    truth = unit_det(np.linalg.inv(DISTORTION))
    assert np.linalg.norm(unit_det(c.S) - truth) / np.linalg.norm(truth) < 0.02
    assert np.linalg.det(c.S) == pytest.approx(1.0, abs=1e-9)  # the input's units are kept


def test_fit_reports_field_residual_and_full_coverage(run):
    raw, _, c = run
    # det S = 1: the field is the distorted sphere's volume-equivalent radius.
    assert c.field == pytest.approx(FIELD * np.cbrt(np.linalg.det(DISTORTION)), rel=0.01)
    assert NOISE * 0.5 < c.residual < NOISE * 2  # only the noise is left
    assert c.coverage > 0.95
    assert np.std(np.linalg.norm(c.apply(raw), axis=1)) < 2 * NOISE


def test_calibrated_heading_error_is_below_one_degree(run):
    raw, q, c = run
    assert heading_rms_deg(raw, q) > 10.0  # the distortion matters ...
    assert heading_rms_deg(c.apply(raw), q) < 1.0  # ... and the calibration removes it


def test_minmax_is_the_sketchs_method_and_loses_to_the_ellipsoid_on_cross_axis_soft_iron(run):
    raw, q, ellipsoid = run
    mm = cal.fit_minmax(raw)
    lo, hi = raw.min(axis=0), raw.max(axis=0)
    assert np.allclose(mm.h, (hi + lo) / 2)  # the sketch's offset
    # the sketch's (m − min)/(max − min) − ½ is the same direction as S (m − h)
    sketch = (raw - lo) / (hi - lo) - 0.5
    cos = (
        np.sum(sketch * mm.apply(raw), axis=1) / np.linalg.norm(sketch, axis=1) / np.linalg.norm(mm.apply(raw), axis=1)
    )
    assert np.all(cos > 1 - 1e-12)
    assert heading_rms_deg(mm.apply(raw), q) > 2.0 * heading_rms_deg(ellipsoid.apply(raw), q)
    assert heading_rms_deg(mm.apply(raw), q) > 1.0
    assert mm.residual > 3 * ellipsoid.residual


def test_minmax_is_fine_for_hard_iron_and_axis_gains_alone():
    raw, q = distorted_run(distortion=np.diag([1.1, 0.95, 0.9]), seed=3)
    mm = cal.fit_minmax(raw)
    assert np.linalg.norm(mm.h - HARD_IRON) < 0.02 * FIELD
    assert heading_rms_deg(mm.apply(raw), q) < 1.5


def test_fit_refuses_a_level_turn_with_a_clear_reason():
    rng = np.random.default_rng(4)
    yaw = rng.uniform(-math.pi, math.pi, 2000)
    tilt = rng.uniform(-0.15, 0.15, (2, 2000))  # a few degrees of wobble, as by hand
    raw, _ = distorted_run(q=rot.euler_to_quat(tilt[0], tilt[1], yaw))
    for fit in (cal.fit_ellipsoid, cal.fit_minmax):
        with pytest.raises(cal.CalibrationError, match="cover .* of the sphere, below the 50%"):
            fit(raw)


def test_coverage_follows_the_part_of_the_sphere_reached():
    rng = np.random.default_rng(5)
    d = rng.normal(size=(20000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    assert cal.sphere_coverage(d).score == 1.0
    half = cal.sphere_coverage(d[d[:, 2] > 0])
    assert 0.5 <= half.score <= 0.65  # cells on the rim count as reached
    assert np.all(half.missing[:, 2] < 0.2)  # what is missing is the other half
    assert cal.sphere_coverage(d[d[:, 2] > 0.9]).score <= 0.12  # 5 % of the sphere, and its rim


def test_a_cap_of_samples_is_refused_and_lowering_the_bar_lets_it_through():
    rng = np.random.default_rng(6)
    q = random_attitudes(20000, rng)
    body_dir = np.einsum("nji,j->ni", rot.quat_to_dcm(q), EARTH_FIELD / FIELD)
    q = q[body_dir[:, 0] > math.cos(math.radians(70))][:3000]  # the field within 70° of the nose
    raw, _ = distorted_run(q=q)
    with pytest.raises(cal.CalibrationError) as e:
        cal.fit_ellipsoid(raw)
    assert "turn the device through all orientations" in str(e.value)
    c = cal.fit_ellipsoid(raw, min_coverage=0.3)
    assert 0.3 < c.coverage < 0.5


def test_a_field_that_changes_while_recording_is_refused():
    raw, _ = distorted_run()
    raw[1500:] += [15.0, 0.0, 0.0]  # a magnet arrives half-way
    with pytest.raises(cal.CalibrationError, match="disturbed"):
        cal.fit_ellipsoid(raw)


def test_too_few_or_constant_samples_are_refused():
    with pytest.raises(cal.CalibrationError, match="at least 50"):
        cal.fit_ellipsoid(np.ones((10, 3)))
    with pytest.raises(cal.CalibrationError, match="did not move"):
        cal.fit_ellipsoid(np.ones((100, 3)))
    raw, _ = distorted_run(n=200)
    raw[:150] = np.nan  # NaN rows are dropped, not fitted
    with pytest.raises(cal.CalibrationError, match="only 49"):
        cal.fit_ellipsoid(raw[:199])


# --------------------------------------------------------------------------- the CLI


def write_mag_csv(path, raw, q):
    from ahrs_viz.formats.plain_csv import write_csv

    n = len(raw)
    acc = np.einsum("nji,j->ni", rot.quat_to_dcm(q), [0.0, 0.0, -GRAVITY])
    write_csv(path, ImuData(t=np.arange(n) / 50.0, gyr=np.zeros((n, 3)), acc=acc, mag=raw, ref_q=q))


def test_cli_writes_the_magnetometer_section_and_keeps_the_rest(tmp_path, capsys):
    import yaml

    from ahrs_viz import cli
    from ahrs_viz.sensors.calibration_store import load_calibration

    raw, q = distorted_run(seed=7)
    f = tmp_path / "turns.csv"
    write_mag_csv(f, raw, q)
    profile = tmp_path / "board.yaml"
    profile.write_text(
        "# my board\nname: minimu9\nmagnetometer:\n  gain: 1100\n  hard_iron: [0, 0, 0]\n"
        "gyroscope:\n  bias: [0.01, 0.0, 0.0]\n"
    )
    assert cli.main(["calibrate", "mag", str(f), "--output", str(profile)]) == 0
    data = yaml.safe_load(profile.read_text())
    assert data["name"] == "minimu9" and data["gyroscope"] == {"bias": [0.01, 0.0, 0.0]}
    m = data["magnetometer"]
    assert m["gain"] == 1100  # other keys of the section stay
    assert np.linalg.norm(np.array(m["hard_iron"]) - HARD_IRON) < 0.01 * FIELD
    assert np.array(m["soft_iron"]).shape == (3, 3)
    assert m["coverage"] > 0.95 and m["residual"] < 2 * NOISE and m["field"] > 40
    assert (tmp_path / "board.yaml.bak").read_text().startswith("# my board")  # the comment is not lost
    # the written profile makes the heading right
    calibration = load_calibration(profile)
    assert heading_rms_deg(calibration.mag.apply(raw), q) < 1.0
    assert "calibrated" in capsys.readouterr().err  # the summary compares against the file's reference


def test_cli_refuses_too_little_coverage_in_one_line_and_leaves_the_profile(tmp_path):

    yaw = np.linspace(-math.pi, math.pi, 1500)
    raw, q = distorted_run(q=rot.euler_to_quat(0 * yaw, 0 * yaw, yaw))
    f = tmp_path / "flat.csv"
    write_mag_csv(f, raw, q)
    profile = tmp_path / "p.yaml"
    profile.write_text("name: x\n")
    r = main_in_process("calibrate", "mag", f, "-o", profile)
    assert r.returncode == 1
    assert r.stderr.count("\n") == 1 and "of the sphere" in r.stderr and "Traceback" not in r.stderr
    assert profile.read_text() == "name: x\n"


def test_cli_prints_the_section_without_output_and_refuses_a_file_without_magnetometer(tmp_path, capsys):
    import yaml

    from ahrs_viz import cli
    from ahrs_viz.formats.plain_csv import write_csv

    raw, q = distorted_run(seed=8)
    f = tmp_path / "turns.csv"
    write_mag_csv(f, raw, q)
    assert cli.main(["calibrate", "mag", str(f), "--method", "minmax"]) == 0
    out = yaml.safe_load(capsys.readouterr().out)
    assert out["magnetometer"]["method"] == "minmax"
    g = tmp_path / "six_axis.csv"
    write_csv(g, ImuData(t=np.arange(3.0), gyr=np.zeros((3, 3)), acc=np.zeros((3, 3))))
    assert cli.main(["calibrate", "mag", str(g)]) == 1
    assert "no magnetometer" in capsys.readouterr().err
