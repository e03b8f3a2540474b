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
    assert np.max(np.abs(f.state()["gyro_bias"] - truth)) < 0.002, (f.state()["gyro_bias"], truth)
    # the same filter learning from every sample is fooled by the tumble: the gate is what holds it
    g = fusion.create("ekf", bias_learn_rate=0.0)
    g.run(fast.t, fast.gyr, fast.acc, fast.mag)
    assert np.max(np.abs(g.state()["gyro_bias"] - truth)) > 0.002


CLIPPED = """description: a board tumbled faster than its gyro's range
vehicle: board
start: {altitude_m: 0.75, heading_deg: 0}
segments:
  - still: {duration_s: 5}
  - rates: {r_dps: 200, duration_s: 3}
  - rates: {p_dps: 800, q_dps: 300, duration_s: 0.4}
  - rates: {r_dps: -150, q_dps: 40, duration_s: 4}
  - rates: {q_dps: -700, r_dps: 500, duration_s: 0.4}
  - still: {duration_s: 10}
"""


@pytest.fixture(scope="module")
def clipped(tmp_path_factory):
    import dataclasses

    from ahrs_viz.sim import sensors

    path = tmp_path_factory.mktemp("maneuvers") / "clipped.yaml"
    path.write_text(CLIPPED)
    base = sensors.load_profile(None)
    prof = dataclasses.replace(base, gyroscope=dataclasses.replace(base.gyroscope, range_dps=500.0))
    return simulate(str(path), 23.0, 200.0, seed=1, profile=prof)


@pytest.mark.parametrize("range_known", [False, True])
def test_default_filter_flags_a_clipped_gyro(clipped, range_known):
    n = clipped.meta["sensor_errors"]["gyroscope"]["saturated_samples"]
    assert n > 0
    kw = {"gyro_range": 500.0} if range_known else {}
    f = fusion.create("default", **kw)
    f.run(clipped.t, clipped.gyr, clipped.acc, clipped.mag)
    s = f.state()
    # range unknown: the first two readings of a run at the limit are not yet known to be flat
    assert (n if range_known else 0.4 * n) <= s["gyro_saturated_samples"] <= n
    assert not f.flags.gyro_saturated  # the tumble is over
    # sample by sample the same, and the flag is up while clipping
    g = fusion.create("default", **kw)
    seen = 0
    for i in range(len(clipped)):
        g.update(clipped.t[i], clipped.gyr[i], clipped.acc[i], clipped.mag[i])
        seen += g.flags.gyro_saturated
    assert seen == s["gyro_saturated_samples"]


def test_no_saturation_on_an_unclipped_run():
    d = simulate("calibration-turns", 40.0, 100.0, seed=4)
    f = fusion.create("default")
    f.run(d.t, d.gyr, d.acc, d.mag)
    assert f.state()["gyro_saturated_samples"] == 0


def test_default_filter_handles_a_clipped_gyro(clipped):
    """After the clipped tumble the attitude is back within a few degrees, much better than with
    the clip handling off (the turn the limit hid is lost and taken for a disturbance)."""
    tail = clipped.t >= clipped.t[-1] - 8.0
    err = {}
    for label, kw in (("on", {}), ("off", {"sat_recovery_time": 0.0})):
        q = fusion.create("default", **kw).run(clipped.t, clipped.gyr, clipped.acc, clipped.mag)
        err[label] = metrics.rmse_deg(q, clipped.ref_q, tail)["total_rmse_deg"]
    assert err["on"] < 3.0 and err["on"] < 0.6 * err["off"], err


def test_the_turn_a_clip_hid_is_measured_by_gravity_and_the_field(clipped):
    """Right after each clipped run the angle of the turn it hid is measured from the directions of
    gravity and of the field (here they agree on it), so on this tumble of rate steps the default
    filter is well below Madgwick's gradient step, which the parabola alone was not (2.16° against
    2.04°; benchmarks/clipped.py)."""
    f = fusion.create("default")
    q = f.run(clipped.t, clipped.gyr, clipped.acc, clipped.mag)
    err = metrics.rmse_deg(q, clipped.ref_q)
    qm = fusion.create("madgwick").run(clipped.t, clipped.gyr, clipped.acc, clipped.mag)
    madgwick = metrics.rmse_deg(qm, clipped.ref_q)
    assert f.state()["gyro_hidden_turns_measured"] >= 1
    assert err["total_rmse_deg"] < 0.75 * madgwick["total_rmse_deg"], (err, madgwick)
    assert err["inclination_rmse_deg"] < madgwick["inclination_rmse_deg"], (err, madgwick)


def test_a_hidden_turn_is_not_measured_when_gravity_and_the_field_disagree(clipped):
    """A hand's acceleration for 0.1 s after each clip: the specific force is not gravity, the two
    sensors disagree on the hidden turn, and the parabola's turn stands."""
    from ahrs_viz.samples import gyro_saturated

    sat = gyro_saturated(clipped.gyr, np.radians(500.0))
    ends = np.flatnonzero(sat[:-1] & ~sat[1:]) + 1
    assert len(ends) == 2
    acc = clipped.acc.copy()
    for e in ends:
        acc[e : e + 20] += [3.0, 3.0, 3.0]
    f = fusion.create("default")
    q = f.run(clipped.t, clipped.gyr, acc, clipped.mag)
    assert f.state()["gyro_hidden_turns_measured"] == 0
    tail = clipped.t >= clipped.t[-1] - 8.0
    assert metrics.rmse_deg(q, clipped.ref_q, tail)["total_rmse_deg"] < 3.0


@pytest.mark.parametrize("kw", [{}, {"gyro_range": 500.0}])
def test_the_clip_handling_is_compiled_the_same(clipped, kw):
    from ahrs_viz.fusion.decoupled import DecoupledFilter, DecoupledReference

    ref = DecoupledReference(**kw)
    expected = ref.run(clipped.t, clipped.gyr, clipped.acc, clipped.mag)
    fast = DecoupledFilter(**kw)
    got = fast.run(clipped.t, clipped.gyr, clipped.acc, clipped.mag)
    assert np.abs(got - expected).max() < 1e-9
    assert max(np.abs(fast.S[name] - ref.S[name]).max() for name in fast.S.dtype.names) < 1e-9
    assert fast.state()["gyro_hidden_turns_measured"] >= 1


@pytest.mark.parametrize("name, kw", [("mahony", {"mag_rejection": True}), ("ekf", {"mag_rejection": True})])
def test_the_disturbance_check_is_compiled_the_same(name, kw):
    from test_fusion_compiled import TOL, assert_same_state, compiled, hard, reference

    t, gyr, acc, mag = hard()
    ref, expected = reference(name, t, gyr, acc, mag, **kw)
    fast, got = compiled(name, t, gyr, acc, mag, **kw)
    assert np.abs(got - expected).max() < TOL
    assert_same_state(ref, fast)


@pytest.mark.parametrize("name", ["mahony", "ekf"])
def test_mahony_and_ekf_reject_a_magnet_like_the_default_filter(name):
    """A magnet passing for a few seconds: with the disturbance check (their default now) the
    heading follows the gyro meanwhile instead of the magnet."""
    from test_fusion_decoupled import synthesize

    from ahrs_viz import rotation as rot

    rate = 100.0
    t = np.arange(4000) / rate
    q = rot.euler_to_quat(0.3 * np.sin(0.3 * t), 0.2 * np.sin(0.5 * t), 1.5 * np.sin(0.2 * t))
    bump = np.exp(-(((t - 25.0) / 2.0) ** 2))[:, None] * np.array([20.0, 30.0, -10.0])
    t, gyr, acc, mag = synthesize(q, rate, mag_dist=bump, bias=np.deg2rad([0.5, -0.3, 0.2]), seed=3)
    near = np.abs(t - 25.0) < 4.0
    err, seen = {}, {}
    for on in (True, False):
        est = fusion.create(name, mag_rejection=on).run(t, gyr, acc, mag)
        err[on] = metrics.rmse_deg(est, q, near)["heading_rmse_deg"]
        g = fusion.create(name, mag_rejection=on)
        seen[on] = 0
        for i in range(len(t)):
            g.update(t[i], gyr[i], acc[i], mag[i])
            seen[on] += bool(g.flags.mag_disturbed and near[i])
    assert seen[True] > 100
    assert err[True] < 0.5 * err[False], err


def test_the_saturation_rule_as_a_plain_function(clipped):
    """samples.gyro_saturated marks the samples the default filter counts as clipped."""
    from ahrs_viz.samples import gyro_saturated

    n = clipped.meta["sensor_errors"]["gyroscope"]["saturated_samples"]
    f = fusion.create("default")
    f.run(clipped.t, clipped.gyr, clipped.acc, clipped.mag)
    flat = gyro_saturated(clipped.gyr)
    assert flat.sum() == f.state()["gyro_saturated_samples"]
    known = gyro_saturated(clipped.gyr, np.radians(500.0))
    assert known.sum() == n and np.all(known[flat])
    still = simulate("desk", 20.0, 100.0, seed=4)
    assert not gyro_saturated(still.gyr).any()
