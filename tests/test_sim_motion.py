"""The simulator's motion: the seed's equations, and what ideal sensors read of it."""

import math

import numpy as np
import pytest

from ahrs_viz import rotation as rot
from ahrs_viz.errors import UserError
from ahrs_viz.samples import GRAVITY
from ahrs_viz.sim import dynamics, load_maneuver, maneuver_names, simulate
from ahrs_viz.sim.simulator import Simulator

REQUIRED = {"level", "turn", "climb-descent", "loop", "aileron-roll", "figure-eight", "desk", "static"}


def integrate_gyro(data):
    """The attitude from ref_q[0] and the gyro, each sample's rate held over the step ending at it."""
    q = np.empty_like(data.ref_q)
    q[0] = data.ref_q[0]
    for i in range(1, len(data)):
        q[i] = rot.quat_integrate(q[i - 1], data.gyr[i], data.t[i] - data.t[i - 1])
    return q


def angle_deg(a, b):
    return np.rad2deg(rot.quat_angle(rot.quat_multiply(a, rot.quat_conjugate(b))))


def test_the_shipped_maneuvers_cover_the_issue():
    assert REQUIRED <= set(maneuver_names())
    for name in maneuver_names():
        m = load_maneuver(name)
        assert m.description and m.segments


def test_moments_are_the_seeds_equations_2_15_to_2_18():
    rng = np.random.default_rng(0)
    body = dynamics.RigidBody(700.0, 1100.0, 1400.0, 2300.0, ixz=60.0, ixy=12.0, iyz=-7.0)
    Ix, Iy, Iz, Ixz, Ixy, Iyz = 1100.0, 1400.0, 2300.0, 60.0, 12.0, -7.0
    for _ in range(20):
        p, q, r = rng.normal(size=3)
        dp, dq, dr = rng.normal(size=3)
        L, M, N = dynamics.moments_for(body, (p, q, r), (dp, dq, dr))
        # eq. 2.15 as printed in the seed, every product of inertia kept
        assert L == pytest.approx(
            Ix * dp - (Iy - Iz) * q * r + Ixy * (p * r - dq) - Ixz * (p * q + dr) + Iyz * (r * r - q * q)
        )
        # eqs. 2.17 and 2.18, the same terms cycled through the axes
        assert M == pytest.approx(
            Iy * dq - (Iz - Ix) * r * p + Iyz * (p * q - dr) - Ixy * (q * r + dp) + Ixz * (p * p - r * r)
        )
        assert N == pytest.approx(
            Iz * dr - (Ix - Iy) * p * q + Ixz * (q * r - dp) - Iyz * (r * p + dq) + Ixy * (q * q - p * p)
        )
        # and the derivative inverts them
        x = [0, 0, 0, 50, 1, 2, *rot.euler_to_quat(0.1, 0.2, 0.3), p, q, r]
        d = dynamics.derivative(x, (0.0, 0.0, 0.0), (L, M, N), body, body.tensor_inverse)
        assert d[10:13] == pytest.approx([dp, dq, dr])


def test_forces_are_equation_2_12():
    body = dynamics.RigidBody(750.0, 1.0, 1.0, 1.0)
    x = [0, 0, -100, 50.0, 2.0, -3.0, *rot.euler_to_quat(0.3, -0.2, 1.0), 0.1, -0.2, 0.3]
    X, Y, Z = 1000.0, -500.0, 2000.0
    d = dynamics.derivative(x, (X, Y, Z), (0, 0, 0), body, body.tensor_inverse)
    U, V, W, p, q, r = x[3], x[4], x[5], x[10], x[11], x[12]
    dU, dV, dW = d[3:6]
    assert body.mass * (dU - r * V + q * W) == pytest.approx(X)
    assert body.mass * (dV - p * W + r * U) == pytest.approx(Y)
    assert body.mass * (dW - q * U + p * V) == pytest.approx(Z)
    # ṅ = R V: the position moves along the body velocity seen in NED
    assert d[0:3] == pytest.approx(rot.quat_to_dcm(x[6:10]) @ [U, V, W])


@pytest.mark.parametrize("name", sorted(REQUIRED | {"airshow"}))
def test_ideal_gyro_integrates_to_the_truth_and_the_field_is_the_earths(name):
    d = simulate(name, 40, 25, ideal=True, seed=1)
    assert len(d) == 1000 and d.t[1] == pytest.approx(0.04)
    assert np.all(np.isfinite(d.ref_q)) and np.allclose(np.linalg.norm(d.ref_q, axis=1), 1.0)
    assert angle_deg(integrate_gyro(d), d.ref_q).max() < 1e-6
    # the magnetometer is the earth's field rotated into the body
    field = d.meta["earth_field_ut"]
    assert np.allclose(d.mag, np.einsum("nji,j->ni", rot.quat_to_dcm(d.ref_q), field), atol=1e-9)
    assert np.linalg.norm(field) == pytest.approx(46.50)


def test_the_loop_passes_both_vertical_attitudes_and_returns_level():
    d = simulate("loop", 25.08, 100, ideal=True, seed=1)
    euler = np.rad2deg(rot.quat_to_euler(d.ref_q))
    assert euler[:, 1].max() > 89.9 and euler[:, 1].min() < -89.9  # through gimbal lock, both ways
    assert np.abs(euler[-1]).max() < 0.5  # level again, same heading
    alt = -d.meta["truth"]["position"][:, 2]
    assert alt.max() - alt.min() == pytest.approx(2 * 120, rel=0.05)  # a 120 m radius
    assert d.meta["speed"] == pytest.approx(np.full(len(d), 50.0))
    # along −z: V²/R + g at the bottom, V²/R − g over the top, and nothing sideways
    lift = -d.acc[:, 2]
    assert lift.max() == pytest.approx(50**2 / 120 + GRAVITY, rel=0.01)
    assert lift[(d.t > 6) & (d.t < 19)].min() == pytest.approx(50**2 / 120 - GRAVITY, rel=0.01)
    assert np.abs(d.acc[:, 1]).max() < 1e-9


def test_level_flight_reads_minus_g_and_no_rate():
    d = simulate("level", 10, 50, ideal=True, seed=1)
    assert np.abs(d.acc - [0.0, 0.0, -GRAVITY]).max() < 1e-9
    assert np.abs(d.gyr).max() < 1e-12


def test_a_coordinated_turn_keeps_the_specific_force_on_the_body_z_axis():
    d = simulate("turn", 70, 25, ideal=True, seed=1)
    steady = (d.t > 15) & (d.t < 55)
    euler = np.rad2deg(rot.quat_to_euler(d.ref_q[steady]))
    assert euler[:, 0] == pytest.approx(np.full(steady.sum(), 30.0), abs=0.01)  # 30° bank
    f = d.acc[steady]
    off_axis = np.rad2deg(np.arctan2(np.linalg.norm(f[:, :2], axis=1), -f[:, 2]))
    assert off_axis.max() < 0.05
    assert -f[:, 2] == pytest.approx(np.full(len(f), GRAVITY / math.cos(math.radians(30))), rel=1e-3)
    alt = -d.meta["truth"]["position"][:, 2]
    assert np.abs(alt - 300.0).max() < 1.0  # constant altitude
    # the heading turned through 360° at g tan φ / V
    yaw_rate = np.rad2deg(d.gyr[steady, 2] / math.cos(math.radians(30)))
    assert np.median(yaw_rate) == pytest.approx(np.rad2deg(GRAVITY * math.tan(math.radians(30)) / 50), rel=1e-3)


def test_climb_and_descent_return_to_the_start_altitude():
    d = simulate("climb-descent", 50, 25, ideal=True, seed=1)
    alt = -d.meta["truth"]["position"][:, 2]
    assert alt.max() - 300 == pytest.approx(50 * math.sin(math.radians(10)) * 15, rel=0.1)
    assert abs(alt[-1] - 300) < 1.0


def test_aileron_roll_turns_once_about_the_nose():
    d = simulate("aileron-roll", 14, 100, ideal=True, seed=1)
    assert np.sum(d.gyr[:, 0]) / 100 == pytest.approx(2 * math.pi, rel=0.01)
    assert np.abs(np.rad2deg(rot.quat_to_euler(d.ref_q[-1]))).max() < 0.5


def test_the_desk_moves_a_little_and_follows_the_seed():
    a = simulate("desk", 65, 25, ideal=True, seed=7)
    b = simulate("desk", 65, 25, ideal=True, seed=7)
    c = simulate("desk", 65, 25, ideal=True, seed=8)
    assert np.array_equal(a.ref_q, b.ref_q) and not np.allclose(a.ref_q, c.ref_q)
    tr = a.meta["truth"]
    moved = tr["position"] - tr["position"][0]
    assert 0.01 < np.abs(moved).max() < 0.08  # centimetres
    euler = np.rad2deg(rot.quat_to_euler(a.ref_q))
    assert 2 < np.abs(euler[:, :2]).max() < 15  # small tilts
    assert np.abs(rot.wrap_angle(np.deg2rad(euler[:, 2] - 30))).max() < np.deg2rad(30)
    assert np.linalg.norm(a.acc, axis=1) == pytest.approx(np.full(len(a), GRAVITY), rel=0.05)
    assert np.abs(moved[-1]).max() < 0.005  # put back where it was


def test_an_imu_off_the_centre_of_gravity_feels_the_centripetal_acceleration(tmp_path):
    p = tmp_path / "spin.yaml"
    p.write_text(
        "vehicle: {kind: board, imu_position_m: [0.1, 0, 0]}\nsegments:\n  - rates: {r_dps: 180, duration_s: 10}\n"
    )
    d = simulate(str(p), 10, 100, ideal=True, seed=1)
    w = math.pi
    steady = d.t > 5
    assert d.gyr[steady, 2] == pytest.approx(np.full(steady.sum(), w), rel=1e-6)
    assert d.acc[steady, 0] == pytest.approx(np.full(steady.sum(), -w * w * 0.1), rel=1e-4)  # −ω² r
    assert d.acc[steady, 2] == pytest.approx(np.full(steady.sum(), -GRAVITY), rel=1e-6)


def test_the_maneuver_repeats_and_time_goes_on():
    sim = Simulator("loop", 20, ideal=True, seed=1)
    one = sim.run(10**6, until_pass_end=True)
    assert sim.passes == 1 and sim.pass_duration == pytest.approx(one.duration, abs=0.1)
    two = sim.run(len(one))
    assert two.t[0] == pytest.approx(one.t[-1] + 0.05)
    assert angle_deg(two.ref_q, one.ref_q).max() < 1.0  # the same figure again


def test_chunks_do_not_change_the_run():
    whole = simulate("desk", 12, 50, seed=3)
    sim = Simulator("desk", 50, seed=3)
    parts = [sim.run(k) for k in (1, 99, 250, 250)]
    for key in ("gyr", "acc", "mag", "temp", "ref_q"):
        assert np.array_equal(np.concatenate([getattr(p, key) for p in parts]), getattr(whole, key)), key


@pytest.mark.parametrize(
    "text, message",
    [
        ("segments: []\n", "segments: expected a list"),
        ("segments:\n  - hover: {}\n", "unknown segment 'hover'"),
        ("segments:\n  - level: {duration_s: -1}\n", "segments[0].level.duration_s: -1"),
        ("segments:\n  - level: {duraton_s: 3}\n", "segments[0].level.duraton_s: unknown key"),
        ("vehicle: board\nsegments:\n  - loop: {}\n", "a 'loop' segment is for aircraft"),
        ("segments:\n  - include: desk\n", "is for a board"),
        ("segments:\n  - include: self.yaml\n", "includes itself"),
        ("segments:\n  - roll: {rate_dps: 0.1}\n", "at least 1"),
        ("wings: 2\nsegments:\n  - level: {}\n", "wings: unknown key"),
        ("segments:\n  - level: {}\nenvironment: {north: south}\n", "environment.north: 'south' is not one of"),
    ],
)
def test_bad_maneuver_files_name_the_file_key_and_value(tmp_path, text, message):
    p = tmp_path / "self.yaml"
    p.write_text(text)
    with pytest.raises(UserError) as e:
        load_maneuver(str(p))
    assert message in str(e.value) and str(p) in str(e.value)


def test_true_north_turns_the_field_by_the_declination(tmp_path):
    p = tmp_path / "true.yaml"
    p.write_text("environment: {north: geographic}\nsegments:\n  - level: {duration_s: 1}\n")
    d = simulate(str(p), 1, 10, ideal=True, seed=1)
    field = d.meta["earth_field_ut"]
    assert np.rad2deg(np.arctan2(field[1], field[0])) == pytest.approx(5.11)
    assert np.rad2deg(np.arctan2(field[2], np.hypot(field[0], field[1]))) == pytest.approx(54.91)
    magnetic = simulate("level", 1, 10, ideal=True, seed=1).meta["earth_field_ut"]
    assert magnetic[1] == 0 and np.linalg.norm(magnetic) == pytest.approx(np.linalg.norm(field))


def test_the_default_field_is_the_world_magnetic_models_at_athens():
    from ahrs_viz.earth import magnetic_field
    from ahrs_viz.sim.maneuvers import Environment

    wmm = magnetic_field(37.98, 23.73, 0.0, 2026.0)
    env = Environment()
    assert env.field() == pytest.approx((wmm.total_uT, wmm.inclination_deg, wmm.declination_deg), abs=0.01)


def test_a_maneuver_can_take_its_field_from_the_wmm(tmp_path):
    p = tmp_path / "berlin.yaml"
    p.write_text(
        "environment:\n  north: geographic\n  wmm: {lat_deg: 52.51, lon_deg: 13.33, date: 2026-01-01}\n"
        "segments:\n  - level: {duration_s: 1}\n"
    )
    d = simulate(str(p), 1, 10, ideal=True, seed=1)
    from ahrs_viz.earth import magnetic_field

    assert d.meta["earth_field_ut"] == pytest.approx(magnetic_field(52.51, 13.33, 0.0, "2026-01-01").ned)
    assert "52.51 N" in d.meta["location"]
    p.write_text(
        "environment: {wmm: {lat_deg: 52.5, lon_deg: 13.3, date: 1990-01-01}}\nsegments:\n  - level: {duration_s: 1}\n"
    )
    with pytest.raises(UserError, match=r"berlin.yaml: environment.wmm: .*outside"):
        load_maneuver(str(p))
