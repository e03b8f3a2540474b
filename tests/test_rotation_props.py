"""Property-based tests of rotation.py: round trips, composition, unit norm, the three representations
agreeing, Euler rates against body rates, slerp, frames, remaps and the per-sample kernels."""

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from ahrs_viz import rotation as rot

finite = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)
unit_quats = (
    st.tuples(finite, finite, finite, finite)
    .filter(lambda q: np.linalg.norm(q) > 1e-3)
    .map(lambda q: np.asarray(q) / np.linalg.norm(q))
)
vectors = st.tuples(*[st.floats(-10, 10, allow_nan=False)] * 3).map(np.asarray)
rates = st.tuples(*[st.floats(-5, 5, allow_nan=False)] * 3).map(np.asarray)
roll = st.floats(-np.pi + 1e-6, np.pi - 1e-6)
yaw = st.floats(-np.pi + 1e-6, np.pi - 1e-6)
pitch_away_from_lock = st.floats(-1.4, 1.4)


def same_rotation(p, q, tol):
    return min(np.abs(p - q).max(), np.abs(p + q).max()) < tol


def angle_between(p, q):
    return float(rot.quat_angle(rot.quat_multiply(p, rot.quat_conjugate(q))))


@given(unit_quats, unit_quats)
def test_product_of_unit_quaternions_is_unit_and_inverse_undoes_it(p, q):
    pq = rot.quat_multiply(p, q)
    assert np.linalg.norm(pq) == pytest.approx(1.0, abs=1e-12)
    assert same_rotation(rot.quat_multiply(rot.quat_conjugate(p), pq), q, 1e-12)


@given(unit_quats, unit_quats, unit_quats)
def test_product_is_associative(p, q, r):
    a = rot.quat_multiply(rot.quat_multiply(p, q), r)
    b = rot.quat_multiply(p, rot.quat_multiply(q, r))
    assert np.allclose(a, b, atol=1e-12)


@given(unit_quats, unit_quats)
def test_dcm_of_a_product_is_the_matrix_product(p, q):
    assert np.allclose(rot.quat_to_dcm(rot.quat_multiply(p, q)), rot.quat_to_dcm(p) @ rot.quat_to_dcm(q), atol=1e-12)


@given(unit_quats)
def test_dcm_is_a_proper_rotation(q):
    R = rot.quat_to_dcm(q)
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)


@given(roll, pitch_away_from_lock, yaw)
def test_euler_angles_round_trip_away_from_gimbal_lock(r, p, y):
    e = rot.quat_to_euler(rot.euler_to_quat(r, p, y))
    assert np.allclose(e, [r, p, y], atol=1e-9)


@given(roll, st.floats(-np.pi / 2, np.pi / 2), yaw)
def test_the_three_representations_agree(r, p, y):
    q = rot.euler_to_quat(r, p, y)
    R = rot.euler_to_dcm(r, p, y)
    assert np.allclose(rot.quat_to_dcm(q), R, atol=1e-12)
    assert same_rotation(rot.dcm_to_quat(R), q, 1e-9)
    assert np.allclose(rot.dcm_to_euler(R), rot.quat_to_euler(q), atol=1e-9) or abs(abs(p) - np.pi / 2) < 1e-4
    v = np.array([0.3, -1.2, 2.0])
    assert np.allclose(rot.quat_rotate(q, v), R @ v, atol=1e-12)


@given(unit_quats, vectors)
def test_rotation_preserves_length(q, v):
    assert np.linalg.norm(rot.quat_rotate(q, v)) == pytest.approx(np.linalg.norm(v), abs=1e-9)


@given(rates)
def test_exponential_and_logarithm_round_trip(rv):
    assume(np.linalg.norm(rv) < np.pi - 1e-6)
    q = rot.quat_from_rotation_vector(rv)
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-12)
    assert np.allclose(rot.quat_to_rotation_vector(q), rv, atol=1e-9)


@given(unit_quats, unit_quats, st.floats(0.0, 1.0))
def test_slerp_is_unit_hits_the_ends_and_moves_at_constant_speed(q0, q1, t):
    assert same_rotation(rot.quat_slerp(q0, q1, 0.0), q0, 1e-9)
    assert same_rotation(rot.quat_slerp(q0, q1, 1.0), q1, 1e-9)
    qt = rot.quat_slerp(q0, q1, t)
    assert np.linalg.norm(qt) == pytest.approx(1.0, abs=1e-12)
    total = angle_between(q0, q1)  # ≤ π: the shorter arc
    assert angle_between(q0, qt) == pytest.approx(t * total, abs=1e-6)
    assert angle_between(qt, q1) == pytest.approx((1 - t) * total, abs=1e-6)


def test_slerp_is_vectorised():
    q0 = rot.euler_to_quat(0.1, 0.2, 0.3)
    q1 = rot.euler_to_quat(-0.5, 0.4, 2.0)
    t = np.linspace(0, 1, 7)
    out = rot.quat_slerp(q0, q1, t)
    assert out.shape == (7, 4)
    assert np.allclose([rot.quat_slerp(q0, q1, x) for x in t], out, atol=1e-12)


@given(roll, pitch_away_from_lock, yaw, rates)
def test_euler_rates_and_body_rates_are_inverse(r, p, y, w):
    e = np.array([r, p, y])
    back = rot.euler_rates_to_body_rates(e, rot.body_rates_to_euler_rates(e, w))
    assert np.allclose(back, w, atol=1e-9)


@settings(max_examples=30)
@given(roll, pitch_away_from_lock, yaw, rates)
def test_euler_rates_are_the_derivative_of_the_angles_under_body_rates(r, p, y, w):
    # Turn the body by ω for a short time and difference the Euler angles: eq. 2.22 predicts the slope.
    h = 1e-6
    q = rot.euler_to_quat(r, p, y)
    e_plus = rot.quat_to_euler(rot.quat_integrate(q, w, h))
    e_minus = rot.quat_to_euler(rot.quat_integrate(q, w, -h))
    slope = rot.wrap_angle(e_plus - e_minus) / (2 * h)
    assert np.allclose(slope, rot.body_rates_to_euler_rates([r, p, y], w), atol=1e-4)


@given(unit_quats, st.sampled_from(["ENU", "NWU", "NED"]))
def test_frame_conversions_round_trip_and_keep_the_body_vectors(q, frame):
    q_ned = rot.earth_frame_to_ned(q, frame)
    assert same_rotation(rot.ned_to_earth_frame(q_ned, frame), q, 1e-12)
    # Gravity along the frame's own vertical must map onto NED's down.
    up = {"ENU": [0, 0, 1], "NWU": [0, 0, 1], "NED": [0, 0, -1]}[frame]
    body_up = rot.quat_to_dcm(q).T @ up
    assert np.allclose(rot.quat_rotate(q_ned, body_up), [0, 0, -1], atol=1e-12)


def test_nwu_to_ned_flips_west_to_east():
    # A body facing west in NWU (its x along NWU +y) faces west in NED too: yaw −90°.
    q_nwu = rot.quat_from_axis_angle([0, 0, 1], np.pi / 2)
    q_ned = rot.earth_frame_to_ned(q_nwu, "NWU")
    assert np.rad2deg(rot.quat_to_euler(q_ned)[2]) == pytest.approx(-90.0)


signed_axes = st.permutations(["x", "y", "z"]).flatmap(
    lambda axes: st.tuples(*[st.sampled_from("+-")] * 3).map(
        lambda s: "".join(a + b for a, b in zip(s, axes, strict=True))
    )
)


@given(signed_axes, unit_quats, vectors)
def test_axis_remap_gives_the_same_earth_vectors(spec, q_sensor, v_sensor):
    try:
        M = rot.axis_remap_matrix(spec)
    except ValueError:
        assume(False)  # a mirror image: refused (tested in test_rotation.py)
    q_body = rot.remap_attitude(q_sensor, M)
    # The same physical vector, given in sensor or in body axes, lands on the same earth vector.
    assert np.allclose(rot.quat_rotate(q_body, M @ v_sensor), rot.quat_rotate(q_sensor, v_sensor), atol=1e-9)


@given(unit_quats, unit_quats, vectors, rates, st.floats(1e-4, 0.1))
def test_per_sample_kernels_match_the_vectorised_functions(p, q, v, w, dt):
    assert np.allclose(rot.q_mul(p, q), rot.quat_multiply(p, q), atol=1e-15)
    assert np.allclose(rot.q_to_earth(q, v), rot.quat_rotate(q, v), atol=1e-12)
    assert np.allclose(rot.q_to_body(q, v), rot.quat_to_dcm(q).T @ v, atol=1e-12)
    assert np.allclose(rot.q_down_in_body(q), rot.quat_to_dcm(q)[2], atol=1e-12)
    assert np.allclose(rot.q_dcm(q), rot.quat_to_dcm(q), atol=1e-12)
    assert np.allclose(rot.q_integrate(q, *w, dt), rot.quat_integrate(q, w, dt), atol=1e-12)
    assert np.allclose(rot.q_exp(*(w * dt)), rot.quat_from_rotation_vector(w * dt), atol=1e-15)
    assert np.allclose(rot.q_to_euler(q), rot.quat_to_euler(q), atol=1e-12)
    locked = rot.euler_to_quat(0.0, np.pi / 2, float(w[2]))  # pitch 90°: gimbal lock
    assert np.allclose(rot.q_to_euler(locked), rot.quat_to_euler(locked), atol=1e-9)


@given(roll, st.floats(-1.5, 1.5), yaw, st.tuples(*[st.floats(-60, 60)] * 3).map(np.asarray))
def test_per_sample_tilt_and_heading_match_the_vectorised_functions(r, p, y, field):
    assume(np.linalg.norm(field) > 1.0)
    acc = rot.euler_to_dcm(r, p, y).T @ [0, 0, -9.81]
    assert np.allclose(rot.tilt_from_acc(acc), rot.roll_pitch_from_specific_force(acc), atol=1e-9)
    assert rot.heading_from_mag(field, r, p) == pytest.approx(
        float(rot.tilt_compensated_heading(field, r, p)), abs=1e-12
    )
    assert np.allclose(rot.q_from_euler(r, p, y), rot.euler_to_quat(r, p, y), atol=1e-12) or np.allclose(
        rot.q_from_euler(r, p, y), -rot.euler_to_quat(r, p, y), atol=1e-12
    )


@given(st.floats(-100, 100))
def test_wrap_keeps_the_angle_and_the_range(a):
    w = rot.wrap1(a)
    assert -np.pi <= w < np.pi
    assert np.cos(w) == pytest.approx(np.cos(a), abs=1e-9) and np.sin(w) == pytest.approx(np.sin(a), abs=1e-9)
    assert w == pytest.approx(float(rot.wrap_angle(a)), abs=1e-12)
