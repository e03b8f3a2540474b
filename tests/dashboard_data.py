"""A fixed simulated attitude for the dashboard tests: a still body at known roll, pitch and yaw,
with the specific force and field it would measure and the truth as the reference."""

import numpy as np

from ahrs_viz import rotation as rot
from ahrs_viz.samples import ImuData

FIELD_NED = np.array([20.0, 0.0, 40.0])  # µT: north and down, no declination
STILL_DEG = (20.0, 10.0, 60.0)  # roll, pitch, yaw of the browser tests' still dashboard (tests/conftest.py)


def still_data(roll=0.2, pitch=-0.1, yaw=1.0, n=400, rate=100.0, ref=None) -> ImuData:
    """``n`` samples of a body held at (roll, pitch, yaw) radians; ``ref`` overrides the truth."""
    q = rot.euler_to_quat(roll, pitch, yaw)
    R = rot.quat_to_dcm(q)
    ref_q = q if ref is None else np.asarray(ref, dtype=float)
    return ImuData(
        t=np.arange(n) / rate,
        gyr=np.zeros((n, 3)),
        acc=np.tile(R.T @ [0, 0, -9.81], (n, 1)),
        mag=np.tile(R.T @ FIELD_NED, (n, 1)),
        ref_q=np.tile(ref_q, (n, 1)),
        meta={"path": "still.csv"},
    )
