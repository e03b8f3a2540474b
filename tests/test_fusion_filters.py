"""Every registered filter against known truth, and the interface rules they share."""

import dataclasses

import numpy as np
import pytest
from fusion_truth import FIELD_NED, coning, constant_rotation, error_deg, static

from ahrs_viz import fusion
from ahrs_viz import rotation as rot
from ahrs_viz.fusion.base import describe_params

ISSUE_FILTERS = {"quaternion", "tilt_compass", "dcm", "mahony", "madgwick", "ekf"}
ALL = sorted(fusion.FILTERS)
# This issue's filters that integrate the gyroscope (others may restart after a gap by design)
GYRO_FILTERS = sorted(ISSUE_FILTERS - {"tilt_compass"})
CORRECTING = [n for n in ALL if n not in ("quaternion", "tilt_compass")]
BIAS_ESTIMATORS = ["dcm", "mahony", "ekf"]  # at their default parameters


def noisy(data, seed=1, gyr_std=0.005, acc_std=0.05, mag_std=0.3, gyr_bias=(0.0, 0.0, 0.0)):
    t, gyr, acc, mag, q = data
    rng = np.random.default_rng(seed)
    return (
        t,
        gyr + np.asarray(gyr_bias) + rng.normal(0, gyr_std, gyr.shape),
        acc + rng.normal(0, acc_std, acc.shape),
        mag + rng.normal(0, mag_std, mag.shape),
        q,
    )


def test_registry_has_the_issue_filters_and_the_cli_lists_them(capsys):
    from ahrs_viz import cli

    assert ISSUE_FILTERS <= set(fusion.FILTERS)
    assert cli.main(["filters"]) == 0
    listed = {line.split()[0] for line in capsys.readouterr().out.splitlines() if line.strip()}
    assert ISSUE_FILTERS | {"default"} <= listed


@pytest.mark.parametrize("name", ALL)
def test_parameters_are_documented_with_units_and_ranges(name):
    cls = fusion.filter_class(name)
    fields = {f["name"]: f for f in describe_params(cls.Params)}
    assert {"use_mag", "max_dt"} <= set(fields)
    for f in fields.values():
        assert f["doc"], f"{name}.{f['name']} has no doc"
        if isinstance(f["default"], float):
            lo, hi = f["range"]
            assert f["unit"] is not None and lo is not None and hi is not None and lo <= f["default"] <= hi, f
    with pytest.raises(dataclasses.FrozenInstanceError):
        cls.Params().max_dt = 1.0


@pytest.mark.parametrize("name", ALL)
def test_static_starts_at_and_stays_at_the_tilt_compass_attitude(name):
    q_true = rot.euler_to_quat(0.4, -0.3, 2.2)
    t, gyr, acc, mag, _ = static(q_true, seconds=20)
    q = fusion.create(name).run(t, gyr, acc, mag)
    compass = rot.attitude_from_acc_mag(acc[0], mag[0])  # includes the field's declination
    assert error_deg(q[0], compass) < 1e-6  # no slow swing from identity
    assert error_deg(q[-1], compass) < 0.01


@pytest.mark.parametrize("name", CORRECTING)
def test_a_wrong_start_converges_to_the_tilt_compass_attitude(name):
    q_true = rot.euler_to_quat(0.2, 0.1, -1.0)
    # Mahony's integral winds up while the large start error is corrected and unwinds at ki/kp.
    t, gyr, acc, mag, _ = static(q_true, seconds=300 if name == "mahony" else 60)
    f = fusion.create(name)
    f.reset(rot.euler_to_quat(0.5, -0.2, -0.5))  # 30° or so off
    q = f.run(t, gyr, acc, mag)
    assert error_deg(q[0], q_true) > 25
    assert error_deg(q[-1], rot.attitude_from_acc_mag(acc[0], mag[0])) < 0.5


@pytest.mark.parametrize("name", ALL)
def test_batch_equals_the_per_sample_loop(name):
    data = noisy(coning(0.3, 1.0, seconds=5), gyr_bias=(0.01, 0, -0.01))
    t, gyr, acc, mag, _ = data
    a = fusion.create(name).run(t, gyr, acc, mag)
    f = fusion.create(name)
    b = np.array([f.update(t[i], gyr[i], acc[i], mag[i]) for i in range(len(t))])
    assert np.abs(a - b).max() < 1e-9  # run is compiled; update is the per-sample reference


@pytest.mark.parametrize("name", ALL)
@pytest.mark.parametrize("bad", [np.nan, np.inf, 0.0])
def test_bad_input_never_gives_nan_and_is_flagged(name, bad):
    t, gyr, acc, mag, _ = static(rot.euler_to_quat(0.1, 0.2, 0.3), seconds=5)
    acc[0] = bad  # no usable first sample: the filter waits
    if bad != 0.0:
        gyr[100] = bad
    acc[120] = bad
    mag[140] = bad
    t = t.copy()
    if bad != 0.0:
        t[160] = bad
    f = fusion.create(name)
    q = np.empty((len(t), 4))
    flags = {}
    for i in range(len(t)):
        q[i] = f.update(t[i], gyr[i], acc[i], mag[i])
        flags[i] = dict(f.flags.as_dict())
    assert np.all(np.isfinite(q))
    assert flags[0]["initialising"] and not flags[1]["initialising"]
    assert flags[120]["accel_ignored"] and flags[140]["mag_ignored"]
    if name != "quaternion":  # (which never uses them)
        assert not flags[141]["accel_ignored"] and not flags[141]["mag_ignored"]  # flags are per sample
    if bad != 0.0:
        assert flags[100]["skipped"] and flags[160]["skipped"]
    assert error_deg(q[-1], rot.attitude_from_acc_mag(acc[1], mag[1])) < 0.05


@pytest.mark.parametrize("name", GYRO_FILTERS)
def test_a_gap_is_not_integrated_and_time_going_back_restarts(name):
    t, gyr, acc, mag, _ = static(rot.IDENTITY, seconds=1)
    w = np.array([0.0, 0.0, 1.0])  # 1 rad/s about z that the other sensors do not confirm
    f = fusion.create(name)
    q0 = f.update(0.0, w, acc[0], mag[0])
    f.update(5.0, w, acc[0], mag[0])  # 5 s: over max_dt
    assert f.flags.gap
    assert error_deg(f.quaternion, q0) < 0.05  # at most one correction step, not 5 rad of rotation
    f.update(5.01, w, acc[0], mag[0])
    assert 0.2 < error_deg(f.quaternion, q0) < 0.8  # 10 ms at 1 rad/s ≈ 0.57°, less the correction
    f.update(1.0, w, acc[0], mag[0])  # time went back: a new run from the tilt compass
    assert error_deg(f.quaternion, q0) < 1e-6


@pytest.mark.parametrize("name", ALL)
def test_six_axis_mode_ignores_the_magnetometer(name):
    q_true = rot.euler_to_quat(0.2, 0.1, 1.0)
    t, gyr, acc, mag, _ = static(q_true, seconds=5)
    f = fusion.create(name, use_mag=False)
    q = f.run(t, gyr, acc, mag * 0 + [50, 50, 0])  # a field that would turn the heading if it were used
    assert f.flags.mag_ignored
    e = rot.quat_to_euler(q[-1])
    assert abs(e[2]) < 1e-3  # heading starts at zero and stays there
    assert np.rad2deg(e[:2]) == pytest.approx(np.rad2deg([0.2, 0.1]), abs=1e-3)


@pytest.mark.parametrize("name", ALL)
def test_state_is_inspectable(name):
    t, gyr, acc, mag, _ = static(rot.IDENTITY, seconds=1)
    f = fusion.create(name)
    f.run(t, gyr, acc, mag)
    s = f.state()
    assert set(s["flags"]) >= {"initialising", "skipped", "gap", "accel_ignored", "mag_ignored"}
    if name in BIAS_ESTIMATORS or name == "madgwick":
        assert np.shape(s["gyro_bias"]) == (3,) and np.all(np.isfinite(s["gyro_bias"]))


def test_quaternion_integration_is_exact_for_a_constant_rotation():
    # 10 s at 100 Hz: within 1e-6 rad of the closed form, also with jittered timestamps.
    q0 = rot.euler_to_quat(0.3, -0.4, 1.0)
    omega = np.array([0.8, -0.5, 1.3])
    t, gyr, acc, mag, q_true = constant_rotation(q0, omega, seconds=10, rate=100)
    f = fusion.create("quaternion")
    f.reset(q0)
    q = f.run(t, gyr, acc, mag)
    assert np.max(np.deg2rad(error_deg(q, q_true))) < 1e-6
    rng = np.random.default_rng(0)
    tj = np.concatenate([[0.0], np.cumsum(rng.uniform(0.005, 0.015, len(t) - 1))])
    qj_true = rot.quat_multiply(q0, rot.quat_from_rotation_vector(tj[:, None] * omega))
    f.reset(q0)
    qj = f.run(tj, gyr, acc, mag)
    assert np.max(np.deg2rad(error_deg(qj, qj_true))) < 1e-6


def test_quaternion_filter_drifts_with_a_gyro_bias_and_the_others_do_not():
    bias = np.array([0.01, -0.02, 0.015])
    t, gyr, acc, mag, q_true = static(rot.euler_to_quat(0.1, 0.2, 0.3), seconds=30)
    q = fusion.create("quaternion").run(t, gyr + bias, acc, mag)
    drift = np.rad2deg(np.linalg.norm(bias) * 30)
    assert error_deg(q[-1], q_true[-1]) == pytest.approx(drift, rel=0.02)


def test_coning_error_of_the_strapdown_integration_is_second_order_in_dt():
    # Sampling the rate of a 17° cone at 1 rev/s: the commutation (coning) error of a one-sample
    # integrator. Measured after 20 s: 0.109° at 100 Hz, 0.027° at 200 Hz, 0.0068° at 400 Hz.
    errs = []
    for rate in (100, 200, 400):
        t, gyr, acc, mag, q_true = coning(0.3, 2 * np.pi, seconds=20, rate=rate)
        f = fusion.create("quaternion")
        f.reset(q_true[0])
        errs.append(error_deg(f.run(t, gyr, acc, mag), q_true)[-1])
    assert 0.0 < errs[0] < 0.15
    assert errs[0] / errs[1] == pytest.approx(4.0, rel=0.05) and errs[1] / errs[2] == pytest.approx(4.0, rel=0.05)


@pytest.mark.parametrize("name", CORRECTING)
def test_coning_motion_is_tracked(name):
    # Largest error after the first 2 s on this motion (17° cone at 0.5 rev/s, noisy sensors),
    # measured: dcm 0.45°, mahony 0.76°, madgwick 0.91°, ekf 0.69°; the bounds leave some headroom.
    bounds = {"dcm": 0.7, "mahony": 1.1, "madgwick": 1.3, "ekf": 1.0}
    t, gyr, acc, mag, q_true = noisy(coning(0.3, np.pi, seconds=20))
    err = error_deg(fusion.create(name).run(t, gyr, acc, mag), q_true)
    assert np.max(err[200:]) < bounds.get(name, 2.0)


@pytest.mark.parametrize("name", BIAS_ESTIMATORS + ["madgwick+zeta"])
def test_a_simulated_gyro_bias_is_removed(name):
    bias = np.array([0.01, -0.02, 0.015])  # rad/s: 0.6-1.1 °/s
    seconds = {"mahony": 600, "madgwick+zeta": 300, "ekf": 60}.get(name, 30)
    t, gyr, acc, mag, q_true = noisy(static(rot.euler_to_quat(0.2, -0.1, 0.7), seconds=seconds), gyr_bias=bias)
    f = fusion.create("madgwick", zeta=0.02) if name == "madgwick+zeta" else fusion.create(name)
    q = f.run(t, gyr, acc, mag)
    est = f.state()["gyro_bias"]
    tol = {"madgwick+zeta": 0.004}.get(name, 0.002)
    assert np.abs(est - bias).max() < tol, est
    assert error_deg(q[-1], q_true[-1]) < 1.0


def test_tilt_compass_is_the_initialisation_attitude_and_has_no_memory():
    rng = np.random.default_rng(5)
    f = fusion.create("tilt_compass")
    for _ in range(50):
        q_true = rot.quat_normalize(rng.normal(size=4))
        R = rot.quat_to_dcm(q_true)
        acc = R.T @ [0, 0, -9.81] + rng.normal(0, 0.5, 3)  # motion: no longer pure gravity
        mag = R.T @ FIELD_NED
        q = f.update(float(_), rng.normal(size=3), acc, mag)
        assert error_deg(q, rot.attitude_from_acc_mag(acc, mag)) < 1e-6


def test_tilt_compass_holds_the_heading_while_the_field_is_missing():
    t, gyr, acc, mag, _ = static(rot.euler_to_quat(0.0, 0.0, 1.0), seconds=1)
    f = fusion.create("tilt_compass")
    q0 = f.update(0.0, gyr[0], acc[0], mag[0])
    q1 = f.update(0.01, gyr[0], acc[0], None)
    assert error_deg(q1, q0) < 1e-9 and f.flags.mag_ignored


def turning_car(speed=20.0, yaw_rate=0.2, seconds=30.0, rate=100.0):
    """A vehicle turning on level ground: the body feels the centripetal V·r to its right."""
    n = int(seconds * rate)
    t = np.arange(n) / rate
    q_true = rot.euler_to_quat(np.zeros(n), np.zeros(n), yaw_rate * t)
    gyr = np.tile([0.0, 0.0, yaw_rate], (n, 1))
    lin = np.tile([0.0, speed * yaw_rate, 0.0], (n, 1))
    R = rot.quat_to_dcm(q_true)
    acc = np.einsum("nji,j->ni", R, [0, 0, -9.80665]) + lin
    mag = np.einsum("nji,j->ni", R, FIELD_NED)
    return t, gyr, acc, mag, q_true, np.full(n, speed)


def test_dcm_centripetal_correction_uses_the_speed():
    t, gyr, acc, mag, q_true, speed = turning_car()
    without = fusion.create("dcm").run(t, gyr, acc, mag)
    with_speed = fusion.create("dcm").run(t, gyr, acc, mag, speed=speed)
    off = fusion.create("dcm", centripetal=False).run(t, gyr, acc, mag, speed=speed)
    roll = lambda q: np.rad2deg(rot.quat_to_euler(q[-1])[0])  # noqa: E731
    assert abs(roll(without)) > 10  # the centripetal 4 m/s² reads as a 22° bank
    assert abs(roll(with_speed)) < 0.5
    assert np.array_equal(without, off)
    f = fusion.create("dcm")
    f.set_speed(20.0)  # a held speed (a live GPS) does the same as the per-sample array
    assert np.allclose(f.run(t, gyr, acc, mag), with_speed)
    assert f.state()["speed"] == 20.0


def test_batch_passes_a_known_speed_to_the_filters_that_take_one():
    from ahrs_viz.batch import run_filter
    from ahrs_viz.samples import ImuData

    t, gyr, acc, mag, q_true, speed = turning_car(seconds=10)
    data = ImuData(t=t, gyr=gyr, acc=acc, mag=mag, ref_q=q_true, speed=speed)
    for name in ("dcm", "default"):
        q, _ = run_filter(name, data)
        assert np.allclose(q, fusion.create(name).run(t, gyr, acc, mag, speed=speed))
        assert not np.allclose(q, fusion.create(name).run(t, gyr, acc, mag))
    q_mahony, _ = run_filter("mahony", data)  # a filter without a speed input just runs
    assert np.all(np.isfinite(q_mahony))


def test_default_filter_centripetal_correction_uses_the_speed():
    t, gyr, acc, mag, q_true, speed = turning_car()
    without = fusion.create("default").run(t, gyr, acc, mag)
    with_speed = fusion.create("default").run(t, gyr, acc, mag, speed=speed)
    roll = lambda q: np.rad2deg(rot.quat_to_euler(q[-1])[0])  # noqa: E731
    assert abs(roll(without)) > 10  # fooled by the centripetal 4 m/s², as the dcm is
    assert abs(roll(with_speed)) < 0.5
    assert error_deg(with_speed[-1], q_true[-1]) < 0.5
    f = fusion.create("default")
    f.set_speed(20.0)  # a held speed (a live GPS) does the same as the per-sample array
    assert np.allclose(f.run(t, gyr, acc, mag), with_speed, atol=1e-12)
    g = fusion.create("default")  # NaN speeds are unknown: no correction
    assert np.array_equal(g.run(t, gyr, acc, mag, speed=np.full(len(t), np.nan)), without)


def test_dcm_takes_its_gyro_offset_from_a_detected_still_period():
    bias = np.array([0.02, -0.01, 0.03])
    # 3 s of motion first (a power-up offset would be wrong), then still.
    moving = noisy(coning(0.3, 2.0, seconds=3), gyr_bias=bias)
    still = noisy(static(moving[4][-1], seconds=10), gyr_bias=bias, seed=2)
    t = np.concatenate([moving[0], still[0] + 3.0])
    gyr, acc, mag = (np.concatenate([a, b]) for a, b in zip(moving[1:4], still[1:4], strict=True))
    f = fusion.create("dcm")
    f.run(t[:300], gyr[:300], acc[:300], mag[:300])
    assert not f.state()["offset_found"]  # no still block during the motion
    f.run(t[300:], gyr[300:], acc[300:], mag[300:])
    s = f.state()
    assert s["offset_found"] and f.flags.rest
    assert np.abs(s["gyro_offset"] - bias).max() < 0.002  # the mean of 64 noisy samples
    g = fusion.create("dcm", still_window=0.0)
    g.run(t, gyr, acc, mag)
    assert not g.state()["offset_found"] and np.all(g.state()["gyro_offset"] == 0)


TURN_60 = np.deg2rad(60)


def disturbed_field(seconds=20.0, rate=100.0, start=8.0, stop=10.0, turn=TURN_60):
    t, gyr, acc, mag, q_true = noisy(static(rot.euler_to_quat(0.1, 0.1, 0.5), seconds=seconds, rate=rate))
    on = (t >= start) & (t < stop)
    # A magnet near the sensor: the field turns by 60° about the vertical for 2 s.
    Rz = rot.quat_to_dcm(rot.quat_from_axis_angle(rot.quat_to_dcm(q_true[0]).T @ [0, 0, 1], turn))
    mag[on] = mag[on] @ Rz.T
    return t, gyr, acc, mag, q_true, on


def run_with_flag(f, t, gyr, acc, mag, flag):
    """The estimates and, per sample, the value of one flag."""
    q = np.empty((len(t), 4))
    raised = np.zeros(len(t), dtype=bool)
    for i in range(len(t)):
        q[i] = f.update(t[i], gyr[i], acc[i], mag[i])
        raised[i] = getattr(f.flags, flag)
    return q, raised


def test_ekf_gates_a_magnetic_disturbance():
    t, gyr, acc, mag, q_true, on = disturbed_field()
    q, flagged = run_with_flag(fusion.create("ekf"), t, gyr, acc, mag, "mag_disturbed")
    assert flagged[on].mean() > 0.9 and not flagged[~on][100:].any()
    assert error_deg(q, q_true)[100:].max() < 0.7  # measured 0.43° (after the noisy first second)
    ungated = fusion.create("ekf", gate_mag=0.0).run(t, gyr, acc, mag)
    assert error_deg(ungated, q_true).max() > 5.0  # measured 40°


def test_ekf_accepts_a_lasting_field_change_after_the_timeout():
    t, gyr, acc, mag, q_true, on = disturbed_field(seconds=40, stop=40)  # the field turns for good at 8 s
    q = fusion.create("ekf", mag_timeout=10.0).run(t, gyr, acc, mag)
    yaw = np.rad2deg(rot.quat_to_euler(q)[:, 2])
    compass = np.mean([rot.quat_to_euler(rot.attitude_from_acc_mag(acc[i], mag[i]))[2] for i in range(3000, 4000)])
    assert abs(yaw[int(17.9 * 100)] - np.rad2deg(compass)) > 50  # until the timeout: the old north
    assert np.abs(yaw[int(18.1 * 100) :] - np.rad2deg(compass)).max() < 3.0  # then the new one at once
    assert np.abs(yaw[3000:] - np.rad2deg(compass)).max() < 0.5


def test_ekf_gates_accelerometer_transients():
    t, gyr, acc, mag, q_true = noisy(static(rot.euler_to_quat(0.1, -0.2, 0.5), seconds=10))
    hit = (t >= 5.0) & (t < 5.3)
    # 0.3 s of a pull that turns the specific force by 30° without changing its size (a swing):
    # nothing in its magnitude gives it away, so only the gate can keep it out.
    acc[hit] = acc[hit] @ rot.quat_to_dcm(rot.quat_from_axis_angle([1, 0, 0], np.deg2rad(30))).T
    q, ignored = run_with_flag(fusion.create("ekf"), t, gyr, acc, mag, "accel_ignored")
    assert np.mean(ignored[hit]) > 0.9
    assert error_deg(q, q_true)[hit].max() < 0.5


def test_eval_gives_finite_metrics_for_every_filter(tmp_path, capsys):
    import json

    from ahrs_viz import cli

    t, gyr, acc, mag, q_true = noisy(coning(0.3, np.pi, seconds=5))
    path = tmp_path / "coning.csv"
    table = np.column_stack([t, gyr, acc, mag, q_true])
    np.savetxt(path, table, delimiter=",", header="t,gx,gy,gz,ax,ay,az,mx,my,mz,qw,qx,qy,qz", comments="")
    args = ["eval", str(path), "--json"]
    for name in ALL + ["default"]:
        args += ["--filter", name]
    assert cli.main(args) == 0
    doc = json.loads(capsys.readouterr().out)
    assert {r["filter"] for r in doc["results"]} == set(ALL) | {"default"}
    for r in doc["results"]:
        assert all(np.isfinite(r[k]) for k in ("total_rmse_deg", "heading_rmse_deg", "inclination_rmse_deg"))
        if r["filter"] in CORRECTING:
            assert r["total_rmse_deg"] < 2.0
