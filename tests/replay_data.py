"""A synthetic file with known events, for the replay tests: at rest, then turning about down at
a constant rate with a magnetic disturbance and a gap in the middle, then at rest again."""

import numpy as np

from ahrs_viz import rotation as rot
from ahrs_viz.samples import ImuData

FIELD_NED = np.array([20.0, 0.0, 40.0])  # µT
RATE = 100.0
REST1 = (0.0, 5.0)
TURN = (5.0, 15.0)
DISTURBED = (8.0, 10.0)  # the field 1.5 times as strong
GAP = (12.0, 12.5)  # no samples
REST2 = (15.0, 20.0)
YAW_RATE = np.deg2rad(30.0)


def events_data(seed: int = 0, noise: bool = True) -> ImuData:
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 20.0, 1.0 / RATE)
    t = t[(t < GAP[0]) | (t >= GAP[1])]
    n = len(t)
    turning = (t >= TURN[0]) & (t < TURN[1])
    yaw = YAW_RATE * np.clip(t - TURN[0], 0.0, TURN[1] - TURN[0])
    q = rot.euler_to_quat(np.zeros(n), np.zeros(n), yaw)
    R = rot.quat_to_dcm(q)
    gyr = np.zeros((n, 3))
    gyr[turning, 2] = YAW_RATE
    acc = np.einsum("nji,j->ni", R, [0.0, 0.0, -9.81])
    mag = np.einsum("nji,j->ni", R, FIELD_NED)
    dist = (t >= DISTURBED[0]) & (t < DISTURBED[1])
    mag[dist] *= 1.5
    if noise:
        gyr += rng.normal(0, 0.002, (n, 3))
        acc += rng.normal(0, 0.02, (n, 3))
        mag += rng.normal(0, 0.2, (n, 3))
    return ImuData(t=t, gyr=gyr, acc=acc, mag=mag, ref_q=q, meta={"path": "events.csv", "format": "csv"})
