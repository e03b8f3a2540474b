"""The theory panel's teaching aids: the gimbal rig is a real gimbal (each ring pivots about an axle
in its own plane, the lock is two rings coplanar) and the drift-correction section shows each
filter's own corrections, in the display's unit."""

import math

import numpy as np
import pytest
from dashboard_data import still_data

from ahrs_viz import fusion
from ahrs_viz import rotation as rot
from ahrs_viz.dashboard import theory
from ahrs_viz.dashboard.scene import RIG_RINGS, rig_quats

AXES = {"x": np.array([1.0, 0, 0]), "y": np.array([0, 1.0, 0]), "z": np.array([0, 0, 1.0])}


def ring_frames(roll, pitch, yaw):
    """Each ring's orientation in the rig's (NED) frame: the nested frames multiplied out."""
    qy, qp, qr = rig_quats(roll, pitch, yaw)
    q1 = np.asarray(qy)
    q2 = rot.quat_multiply(q1, qp)
    q3 = rot.quat_multiply(q2, qr)
    return [rot.quat_to_dcm(q) for q in (q1, q2, q3)]


def test_each_ring_contains_its_own_axle():
    for _node, _r, axle, normal, _c in RIG_RINGS:
        assert abs(AXES[axle] @ AXES[normal]) == 0.0  # the axle lies in the ring's plane


def test_moving_yaw_turns_the_yaw_ring():
    before = ring_frames(0.3, 0.4, 0.0)[0] @ AXES[RIG_RINGS[0][3]]
    after = ring_frames(0.3, 0.4, math.radians(40))[0] @ AXES[RIG_RINGS[0][3]]
    assert math.degrees(math.acos(np.clip(before @ after, -1, 1))) == pytest.approx(40.0, abs=1e-6)


@pytest.mark.parametrize("pitch_deg, coplanar", [(90.0, True), (-90.0, True), (60.0, False), (0.0, False)])
def test_the_lock_is_the_pitch_ring_in_the_yaw_rings_plane(pitch_deg, coplanar):
    frames = ring_frames(math.radians(25), math.radians(pitch_deg), math.radians(-50))
    n_yaw = frames[0] @ AXES[RIG_RINGS[0][3]]
    n_pitch = frames[1] @ AXES[RIG_RINGS[1][3]]
    assert (abs(n_yaw @ n_pitch) > 1 - 1e-9) == coplanar
    text = theory.gimbal_html(math.radians(25), math.radians(pitch_deg), math.radians(-50))
    assert ("Locked" in text) == coplanar  # "locked" only at the lock


def test_the_default_filters_drift_correction_is_shown_with_units():
    data = still_data(0.1, -0.05, 1.0, n=600)
    f = fusion.create("default")
    for i in range(len(data.t)):  # a board at rest with a gyro bias: the filter learns it
        f.update(float(data.t[i]), data.gyr[i] + [0.01, 0.0, 0.0], data.acc[i], data.mag[i])
    state = {"name": "default", **f.state()}
    deg = theory.drift_html(state, "deg")
    rad = theory.drift_html(state, "rad")
    for text in (deg, rad):
        assert "heading offset δ" in text and "gyro bias estimate" in text
        assert "at rest" in text and "field disturbed" in text and "µT" in text
    b = state["gyro_bias"]
    assert abs(b[0]) > 1e-4  # something was learned, so the formatted numbers below mean something
    assert f"{math.degrees(b[0]):+.3f}" in deg and "°/s" in deg
    assert f"{b[0]:+.4f}" in rad and "rad/s" in rad and "°/s" not in rad
