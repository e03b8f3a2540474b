"""Every filter on 30 s slices of real BROAD trials, against bounds measured on them.

Slices keep the suite fast (the per-sample filters run at a few thousand samples/s): trial 07 (fast
rotation) from 21.5 s, 5 s before its motion starts, and trial 31 (a magnet near the sensor) from
25 s. The full-trial figures are printed by benchmarks/filters.py.
"""

import numpy as np
import pytest
from conftest import broad_trial

from ahrs_viz import formats, fusion, metrics

# Measured total / heading / inclination RMSE in degrees over each slice's movement samples, at the
# filters' default parameters; the bounds are about 1.3 times these.
MEASURED = {
    "07": {
        "dcm": (9.35, 7.74, 5.26),
        "quaternion": (7.43, 6.10, 4.24),
        "tilt_compass": (58.41, 53.90, 24.82),
        "mahony": (3.04, 2.48, 1.76),
        "madgwick": (3.76, 3.14, 2.06),
        "ekf": (3.33, 2.78, 1.83),
    },
    "31": {"mahony": (3.54, 2.18, 2.79), "madgwick": (1.98, 1.01, 1.70), "ekf": (4.15, 3.84, 1.57)},
}
STARTS = {"07": 21.5, "31": 25.0}


def broad_slice(prefix: str, seconds: float = 30.0):
    data = formats.load(broad_trial(prefix))
    i = int(STARTS[prefix] * data.sample_rate)
    return data.slice(i, i + int(seconds * data.sample_rate))


@pytest.fixture(scope="module")
def slices():
    return {}


CASES = [(trial, name) for trial, by_name in MEASURED.items() for name in by_name]


@pytest.mark.parametrize("trial,name", CASES)
def test_filter_on_a_broad_slice_stays_within_its_measured_bound(slices, trial, name):
    if trial not in slices:
        slices[trial] = broad_slice(trial)
    data = slices[trial]
    q = fusion.create(name).run(data.t, data.gyr, data.acc, data.mag)
    assert np.all(np.isfinite(q))
    m = metrics.rmse_deg(q, data.ref_q, data.movement)
    assert m["samples"] > 5000
    total, heading, inclination = MEASURED[trial][name]
    assert m["total_rmse_deg"] < 1.3 * total
    assert m["heading_rmse_deg"] < 1.3 * heading
    assert m["inclination_rmse_deg"] < 1.3 * inclination
