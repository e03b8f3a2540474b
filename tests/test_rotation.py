import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ahrs_viz import rotation as rot

angles = st.floats(-np.pi, np.pi, allow_nan=False)
unit_quats = (
    st.tuples(*[st.floats(-1, 1, allow_nan=False)] * 4)
    .filter(lambda q: np.linalg.norm(q) > 1e-3)
    .map(lambda q: np.asarray(q) / np.linalg.norm(q))
)


def same_rotation(p, q, tol=1e-9):
    return min(np.abs(p - q).max(), np.abs(p + q).max()) < tol


@given(unit_quats)
def test_dcm_quaternion_round_trip(q):
    assert same_rotation(rot.dcm_to_quat(rot.quat_to_dcm(q)), q, 1e-9)


@given(unit_quats)
def test_euler_round_trip_reproduces_the_rotation(q):
    # Also at and near gimbal lock: the angles may differ, the rotation must not.
    e = rot.quat_to_euler(q)
    assert same_rotation(rot.euler_to_quat(*e), q, 1e-6)
    assert np.allclose(rot.euler_to_dcm(*e), rot.quat_to_dcm(q), atol=1e-6)


@given(unit_quats, unit_quats, st.tuples(*[st.floats(-10, 10, allow_nan=False)] * 3))
def test_composition_matches_matrix_product(p, q, v):
    lhs = rot.quat_rotate(rot.quat_multiply(p, q), v)
    rhs = rot.quat_to_dcm(p) @ rot.quat_to_dcm(q) @ np.asarray(v)
    assert np.allclose(lhs, rhs, atol=1e-9)


def test_euler_convention_is_aerospace_zyx():
    # Yaw 90°: the nose (body x) points east; pitch 30° up: the nose rises (NED z negative).
    R = rot.euler_to_dcm(0.0, 0.0, np.pi / 2)
    assert np.allclose(R @ [1, 0, 0], [0, 1, 0])
    R = rot.euler_to_dcm(0.0, np.deg2rad(30), 0.0)
    assert np.allclose(R @ [1, 0, 0], [np.cos(np.pi / 6), 0, -0.5])
    # Roll 90° right: the right wing (body y) points down.
    R = rot.euler_to_dcm(np.pi / 2, 0.0, 0.0)
    assert np.allclose(R @ [0, 1, 0], [0, 0, 1])


@pytest.mark.parametrize("pitch_deg", [89.9994, 90.0 - 1e-9, -89.99999])
def test_near_gimbal_lock_the_angles_still_reproduce_the_attitude(pitch_deg):
    # Found by hypothesis: at 89.9994° an early lock branch lost 1e-5 of the rotation.
    q = rot.euler_to_quat(0.7, np.deg2rad(pitch_deg), -2.0)
    assert same_rotation(rot.euler_to_quat(*rot.quat_to_euler(q)), q, 1e-8)


def test_gimbal_lock_gives_finite_angles_that_reproduce_the_attitude():
    q = rot.euler_to_quat(0.3, np.pi / 2, 1.1)
    e = rot.quat_to_euler(q)
    assert np.all(np.isfinite(e))
    assert e[1] == pytest.approx(np.pi / 2, abs=1e-6)
    assert same_rotation(rot.euler_to_quat(*e), q, 1e-6)


def test_quaternion_integration_is_exact_for_constant_rate():
    w = np.array([0.3, -0.2, 0.5])
    q = rot.IDENTITY
    for _ in range(1000):
        q = rot.quat_integrate(q, w, 0.01)
    expected = rot.quat_from_rotation_vector(w * 10.0)
    assert rot.quat_angle(rot.quat_multiply(q, rot.quat_conjugate(expected))) < 1e-9


def test_enu_to_ned():
    # A body facing east (ENU: x axis -> east = ENU x) faces east in NED too: yaw +90°.
    q_enu = rot.IDENTITY
    q_ned = rot.earth_frame_to_ned(q_enu, "ENU")
    assert np.allclose(rot.quat_rotate(q_ned, [1, 0, 0]), [0, 1, 0])
    assert np.allclose(rot.quat_rotate(q_ned, [0, 0, 1]), [0, 0, -1])


def test_attitude_from_acc_mag_level_north():
    # Level, facing north: specific force up (−z), field north and down.
    q = rot.attitude_from_acc_mag([0, 0, -9.81], [20, 0, 40])
    assert same_rotation(q, rot.IDENTITY, 1e-9)
    # Facing east the field appears to the body's left (−y).
    q = rot.attitude_from_acc_mag([0, 0, -9.81], [0, -20, 40])
    assert np.rad2deg(rot.quat_to_euler(q)[2]) == pytest.approx(90.0)


def test_tilt_compensated_heading_matches_attitude():
    q = rot.euler_to_quat(0.4, -0.3, 2.0)
    field_ned = np.array([19.0, -1.5, 45.0])
    m_body = rot.quat_to_dcm(q).T @ field_ned
    heading = rot.tilt_compensated_heading(m_body, 0.4, -0.3)
    declination = np.arctan2(field_ned[1], field_ned[0])
    # The compass reads the heading from magnetic north: true heading minus declination.
    assert rot.wrap_angle(heading - (2.0 - declination)) == pytest.approx(0.0, abs=1e-9)


def test_axis_remap_refuses_mirrors():
    with pytest.raises(ValueError):
        rot.axis_remap_matrix("+x+y-z")
    assert np.allclose(rot.axis_remap_matrix("+x-y-z"), np.diag([1, -1, -1]))
