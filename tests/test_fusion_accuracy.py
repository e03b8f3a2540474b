"""Accuracy safeguards of issue 20: what the filters must not depend on, and what they must not learn.

- The ekf weighs the magnetometer by the field's learned strength, so the field's unit (µT,
  normalised, nT) does not change its estimate.
- The ekf learns the gyro bias from slow motion only: a fast tumble (the gyro's scale-factor and
  misalignment errors, the accelerometer's motion) is not learned as bias.
"""

import numpy as np
import pytest

from ahrs_viz import fusion, metrics
from ahrs_viz.sim.simulator import simulate

FAST = """description: a board at rest, then tumbled fast about every axis
vehicle: board
start: {altitude_m: 0.75, heading_deg: 0}
segments:
  - still: {duration_s: 10}
  - rates: {r_dps: 400, duration_s: 3}
  - rates: {p_dps: 300, q_dps: 200, duration_s: 3}
  - rates: {q_dps: -350, r_dps: 150, duration_s: 3}
  - rates: {p_dps: -300, r_dps: -300, duration_s: 3}
  - still: {duration_s: 2}
"""


@pytest.fixture(scope="module")
def fast(tmp_path_factory):
    path = tmp_path_factory.mktemp("maneuvers") / "fast.yaml"
    path.write_text(FAST)
    return simulate(str(path), 24.0, 100.0, seed=1, profile="disturbed")


def test_ekf_does_not_depend_on_the_magnetometer_unit():
    d = simulate("desk", 40.0, 50.0, seed=2)
    ref = fusion.create("ekf").run(d.t, d.gyr, d.acc, d.mag)
    for scale in (1.0 / np.linalg.norm(d.mag, axis=1).mean(), 1000.0):  # normalised; nT
        q = fusion.create("ekf").run(d.t, d.gyr, d.acc, d.mag * scale)
        err = metrics.rmse_deg(q, ref)["total_rmse_deg"]
        assert err < 0.01, f"field scaled by {scale:g}: {err:.3f}° from the µT estimate"
    # and it is still right
    assert metrics.rmse_deg(ref, d.ref_q)["total_rmse_deg"] < 3.0


def test_ekf_bias_is_not_learned_from_a_fast_tumble(fast):
    truth = fast.meta["sensor_errors"]["gyroscope"]["bias"] + fast.meta["sensor_errors"]["gyroscope"]["bias_walk"]
    f = fusion.create("ekf")
    f.run(fast.t, fast.gyr, fast.acc, fast.mag)
    assert np.max(np.abs(f.bias - truth)) < 0.002, (f.bias, truth)
    # the same filter learning from every sample is fooled by the tumble: the gate is what holds it
    g = fusion.create("ekf", bias_learn_rate=0.0)
    g.run(fast.t, fast.gyr, fast.acc, fast.mag)
    assert np.max(np.abs(g.bias - truth)) > 0.002
