"""The default filter (``decoupled``): behaviour on synthesized motion, and the compiled kernel
against its plain-Python reference."""

import dataclasses

import numpy as np
import pytest

from ahrs_viz import fusion, metrics
from ahrs_viz import rotation as rot
from ahrs_viz.fusion import decoupled_kernel as kernel
from ahrs_viz.fusion.decoupled import DecoupledFilter, DecoupledReference

G = 9.80665
FIELD = np.array([20.0, 1.0, 43.0])  # µT, north, east, down (a little declination)
NOISE = (np.deg2rad(0.1), 0.02, 0.3)  # gyro rad/s, accelerometer m/s², magnetometer µT per sample


def synthesize(q, rate, lin_acc=None, mag_dist=None, bias=(0.0, 0.0, 0.0), noise=NOISE, seed=0):
    """Sensor readings of a body moving along the attitudes q (body -> NED), one per sample.

    gyr[i] is the rate that turns q[i-1] into q[i] over one step; the specific force is
    Rᵀ (a − g); the magnetometer reads Rᵀ (field + disturbance), both disturbance and linear
    acceleration given in NED.
    """
    n = len(q)
    dt = 1.0 / rate
    t = np.arange(n) * dt
    gyr = np.zeros((n, 3))
    gyr[1:] = rot.quat_to_rotation_vector(rot.quat_multiply(rot.quat_conjugate(q[:-1]), q[1:])) / dt
    R = rot.quat_to_dcm(q)
    a_ned = np.zeros((n, 3)) if lin_acc is None else lin_acc
    acc = np.einsum("nji,nj->ni", R, a_ned - [0.0, 0.0, G])
    h = np.tile(FIELD, (n, 1)) + (0.0 if mag_dist is None else mag_dist)
    mag = np.einsum("nji,nj->ni", R, h)
    rng = np.random.default_rng(seed)
    gyr = gyr + np.asarray(bias) + rng.normal(0.0, noise[0], (n, 3))
    acc = acc + rng.normal(0.0, noise[1], (n, 3))
    mag = mag + rng.normal(0.0, noise[2], (n, 3))
    return t, gyr, acc, mag


def heading_error_deg(q, q_true):
    d = rot.quat_multiply(q, rot.quat_conjugate(q_true))
    return np.rad2deg(2.0 * np.arctan(d[:, 3] / d[:, 0]))


def inclination_error_deg(q, q_true):
    return np.rad2deg(metrics.error_angles(q, q_true)["inclination"])


def turning(n, rate, yaw_rate_dps=6.0, roll=0.1, pitch=-0.05):
    t = np.arange(n) / rate
    return rot.euler_to_quat(np.full(n, roll), np.full(n, pitch), np.deg2rad(yaw_rate_dps) * t)


def test_is_the_default_filter():
    assert fusion.DEFAULT_FILTER == "decoupled"
    assert isinstance(fusion.create("default"), DecoupledFilter)


def test_every_parameter_has_unit_meaning_and_range():
    for p in fusion.describe_params(DecoupledFilter.Params):
        assert p["doc"], p["name"]
        if not isinstance(p["default"], bool):
            lo, hi = p["range"]
            assert lo is not None and hi is not None and lo <= p["default"] <= hi, p["name"]


def test_gyro_bias_is_estimated_within_a_tenth_of_a_degree_per_second_in_20_s_of_rest():
    rate = 100.0
    n = int(20 * rate)
    bias = np.deg2rad([0.8, -0.5, 0.3])
    q = np.tile(rot.euler_to_quat(0.2, -0.1, 1.0), (n, 1))
    t, gyr, acc, mag = synthesize(q, rate, bias=bias, noise=(np.deg2rad(0.3), 0.05, 0.5))
    f = fusion.create("default")
    f.run(t, gyr, acc, mag)
    s = f.state()
    assert s["rest"] and f.flags.rest
    assert np.all(np.abs(np.rad2deg(s["gyro_bias"] - bias)) < 0.1)
    # and the attitude does not drift away with the bias removed
    assert np.rad2deg(rot.quat_angle(rot.quat_multiply(f.quaternion, rot.quat_conjugate(q[-1])))) < 3.0


def test_gyro_bias_is_learned_in_motion_too():
    # no rest at all: a sensor tumbling about changing axes; the inclination correction reveals the bias
    rate = 100.0
    n = int(240 * rate)
    t = np.arange(n) / rate
    q = rot.euler_to_quat(0.6 * np.sin(0.21 * t), 0.5 * np.sin(0.13 * t + 1.0), 0.4 * t)
    bias = np.deg2rad([0.6, -0.4, 0.5])
    t, gyr, acc, mag = synthesize(q, rate, bias=bias)
    f = fusion.create("default", use_mag=False, bias_sigma_rest=0.0)
    f.run(t, gyr, acc)
    off = fusion.create("default", use_mag=False, bias_sigma_rest=0.0, bias_sigma_motion=0.0)
    off.run(t, gyr, acc)
    err = np.linalg.norm(f.state()["gyro_bias"] - bias)
    assert np.rad2deg(err) < 0.15
    assert np.linalg.norm(off.state()["gyro_bias"]) == 0.0  # nothing learned with both estimates off


def test_a_magnet_passing_by_barely_moves_the_heading_while_a_naive_filter_follows_it():
    rate = 100.0
    n = int(40 * rate)
    t = np.arange(n) / rate
    q = turning(n, rate)
    # a magnet carried past the slowly turning sensor: 30 µT east, 10 µT down at its closest, ~1.5 s
    bump = np.exp(-(((t - 23.0) / 0.7) ** 2))[:, None] * np.array([0.0, 30.0, 10.0])
    t, gyr, acc, mag = synthesize(q, rate, mag_dist=bump)
    window = (t > 19.0) & (t < 35.0)

    def moved(name):
        f = fusion.create(name)
        est = np.empty((n, 4))
        flagged = np.zeros(n, bool)
        for i in range(n):
            est[i] = f.update(t[i], gyr[i], acc[i], mag[i])
            flagged[i] = getattr(f.flags, "mag_disturbed", False)
        e = heading_error_deg(est, q)  # the declination is a constant offset: movement is what counts
        return np.abs(e[window] - e[(t > 15.0) & (t < 19.0)].mean()).max(), flagged

    ours, flagged = moved("default")
    naive, _ = moved("dcm")
    assert ours < 2.0
    assert naive > 10.0
    assert flagged[(t > 22.5) & (t < 23.5)].all()  # the field was seen as disturbed at the magnet
    assert not flagged[(t > 15.0) & (t < 19.0)].any() and not flagged[t > 30.0].any()


def test_a_disturbance_is_rejected_for_a_bounded_time_only():
    # a field that changes for good (the sensor moved next to steel): after mag_max_rejection_time
    # the heading follows the new field again, slowly
    rate = 50.0
    n = int(150 * rate)
    t = np.arange(n) / rate
    q = turning(n, rate, yaw_rate_dps=3.0)
    step = (t > 20.0)[:, None] * np.array([0.0, 20.0, 10.0])  # norm +27%, about 45° of apparent heading
    t, gyr, acc, mag = synthesize(q, rate, mag_dist=step)
    f = fusion.create("default", mag_max_rejection_time=30.0, mag_new_time=1000.0)
    est = f.run(t, gyr, acc, mag)
    e = heading_error_deg(est, q)
    assert abs(e[(t > 20.0) & (t < 45.0)] - e[(t > 15.0) & (t < 19.0)].mean()).max() < 1.0  # rejected
    assert abs(e[-1] - e[(t > 15.0) & (t < 19.0)].mean()) > 10.0  # then followed


def test_with_the_gate_a_heading_that_drifted_during_a_rejection_is_still_corrected_afterwards():
    # mag_gate: while the field is rejected the heading follows a gyro whose vertical bias is unknown;
    # the gate's allowance must widen meanwhile (3 sigma_psi), or a drift beyond the gate keeps the
    # true field refused once the disturbance is gone
    rate = 50.0
    n = int(100 * rate)
    t = np.arange(n) / rate
    q = turning(n, rate, yaw_rate_dps=3.0)
    magnet = ((t > 20.0) & (t < 60.0))[:, None] * np.array([15.0, 0.0, 0.0])  # norm +30 % for 40 s
    t, gyr, acc, mag = synthesize(q, rate, mag_dist=magnet, bias=np.deg2rad([0.0, 0.0, 0.5]))
    gated = heading_error_deg(fusion.create("default", mag_gate=10.0).run(t, gyr, acc, mag), q)
    plain = heading_error_deg(fusion.create("default").run(t, gyr, acc, mag), q)
    before = gated[(t > 15.0) & (t < 19.0)].mean()
    assert abs(gated[(t > 58.0) & (t < 60.0)] - before).min() > 12.0  # drifted past the gate while rejected
    # once the field is back the gated heading converges too (a little slower than without the gate:
    # the soft factor lowers the gain near the gate; a refused field would stay 20° off)
    assert abs(gated[t > 90.0] - plain[t > 90.0]).max() < 5.0


def test_translations_do_not_tilt_the_estimate():
    # 0.5 m back and forth at 0.5 Hz (peak 4.9 m/s²: an accelerometer alone would tilt by up to 27°)
    rate = 100.0
    n = int(60 * rate)
    t = np.arange(n) / rate
    q = np.tile(rot.euler_to_quat(0.3, -0.2, 1.0), (n, 1))
    w = 2 * np.pi * 0.5
    lin = np.zeros((n, 3))
    lin[:, 0] = -0.5 * w * w * np.sin(w * t)
    lin[:, 1] = -0.25 * w * w * np.cos(w * t)
    lin[:, 2] = -0.15 * w * w * np.sin(1.3 * w * t)
    lin[t < 5.0] = 0.0
    t, gyr, acc, mag = synthesize(q, rate, lin_acc=lin)
    moving = t > 5.0
    ours = inclination_error_deg(fusion.create("default").run(t, gyr, acc, mag), q)[moving].max()
    naive = inclination_error_deg(fusion.create("dcm").run(t, gyr, acc, mag), q)[moving].max()
    assert ours < 3.0  # measured 2.5° (0.64° RMS)
    assert naive > 10.0


def test_starts_at_the_tilt_compass_attitude_and_converges_cleanly():
    rate = 100.0
    n = int(10 * rate)
    q_true = rot.euler_to_quat(0.4, -0.3, 2.0)
    q = np.tile(q_true, (n, 1))
    t, gyr, acc, mag = synthesize(q, rate)
    est = fusion.create("default").run(t, gyr, acc, mag)
    first = rot.attitude_from_acc_mag(acc[0], mag[0])
    assert np.rad2deg(rot.quat_angle(rot.quat_multiply(est[0], rot.quat_conjugate(first)))) < 1e-9
    declination = np.rad2deg(np.arctan2(FIELD[1], FIELD[0]))
    hd = heading_error_deg(est, q) + declination  # against magnetic north
    assert abs(hd[t > 2.0]).max() < 0.5  # the start-up average settles within 2 s
    assert inclination_error_deg(est, q).max() < 0.5


def test_start_from_reset_q0_is_not_overridden_by_one_sample():
    rate = 100.0
    n = 1000
    q_true = rot.euler_to_quat(0.1, 0.2, 0.3)
    t, gyr, acc, mag = synthesize(np.tile(q_true, (n, 1)), rate)
    q0 = rot.euler_to_quat(0.3, 0.2, 0.3)  # 11° of roll off
    f = fusion.create("default", use_mag=False)
    f.reset(q0)
    est = f.run(t, gyr, acc)
    roll = np.rad2deg(rot.quat_to_euler(est)[:, 0])
    assert abs(roll[1] - np.rad2deg(0.3)) < 0.1  # starts where it was told, not at the first sample's tilt
    assert abs(roll[10] - roll[1]) < 1.0  # and moves towards the accelerometer with tau_acc, not at once
    assert abs(roll[-1] - np.rad2deg(0.1)) < 0.1 * abs(roll[1] - np.rad2deg(0.1))  # within a few tau_acc


def test_six_axis_ignores_the_magnetometer():
    rate = 100.0
    n = 1000
    q = turning(n, rate)
    t, gyr, acc, mag = synthesize(q, rate)
    a = fusion.create("default", use_mag=False).run(t, gyr, acc, mag)
    b = fusion.create("default", use_mag=False).run(t, gyr, acc, mag * -3.0 + 7.0)
    assert np.array_equal(a, b)
    f = fusion.create("default", use_mag=False)
    f.run(t, gyr, acc, mag)
    assert f.flags.mag_ignored and not f.flags.mag_disturbed


def test_nan_gaps_and_time_going_back_never_give_nan():
    rate = 100.0
    n = 1500
    t, gyr, acc, mag = synthesize(turning(n, rate), rate)
    gyr[100] = np.nan
    acc[200:210] = np.nan
    acc[300] = 0.0
    mag[400:450] = np.inf
    t[600:] += 3.0  # a 3 s gap: over max_dt, not integrated
    t[900:] -= 20.0  # time goes back: a new run
    acc[0] = np.nan  # no usable first sample: the filter waits
    f = fusion.create("default")
    q = f.run(t, gyr, acc, mag)
    assert np.all(np.isfinite(q))
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0)
    assert np.array_equal(q[0], rot.IDENTITY)  # waiting for a usable accelerometer
    g = fusion.create("default")
    g.run(t[:601], gyr[:601], acc[:601], mag[:601])
    assert g.flags.gap and "not integrated" in g.flags.reason
    g.run(t[601:901], gyr[601:901], acc[601:901], mag[601:901])
    # after time went back the attitude restarts from that sample's tilt compass
    assert (
        np.rad2deg(
            rot.quat_angle(
                rot.quat_multiply(g.quaternion, rot.quat_conjugate(rot.attitude_from_acc_mag(acc[900], mag[900])))
            )
        )
        < 1e-6
    )


def scenario(seed=0):
    """A few thousand samples that visit every branch: rest, motion, a magnet, NaN, a gap, time
    going back, jittered timestamps."""
    rate = 100.0
    n = 4000
    t = np.arange(n) / rate
    yaw = np.where(t < 8.0, 0.0, 1.5 * np.sin(0.4 * (t - 8.0)))
    q = rot.euler_to_quat(0.3 * np.sin(0.3 * t) * (t > 8.0), 0.2 * np.sin(0.5 * t) * (t > 8.0), yaw)
    bump = np.exp(-(((t - 25.0) / 1.0) ** 2))[:, None] * np.array([10.0, 25.0, -5.0])
    lin = (t > 12.0)[:, None] * np.column_stack([np.sin(3 * t), np.cos(2 * t), 0.5 * np.sin(5 * t)])
    t, gyr, acc, mag = synthesize(q, rate, lin_acc=lin, mag_dist=bump, bias=np.deg2rad([0.5, -0.3, 0.2]), seed=seed)
    rng = np.random.default_rng(seed + 1)
    t = t + rng.uniform(-2e-4, 2e-4, n)
    gyr[500] = np.nan
    acc[700:705] = np.nan
    mag[1200:1300] = np.nan
    t[2000:] += 1.0
    t[3000:] -= 5.0
    return t, gyr, acc, mag


def test_compiled_batch_equals_the_plain_python_reference():
    t, gyr, acc, mag = scenario()
    ref = DecoupledReference()
    assert ref._K is not kernel and not ref._K.COMPILED  # really the interpreted source
    expected = ref.run(t, gyr, acc, mag)
    fast = DecoupledFilter()
    got = fast.run(t, gyr, acc, mag)
    assert np.abs(got - expected).max() < 1e-9
    assert max(np.abs(fast.S[name] - ref.S[name]).max() for name in fast.S.dtype.names) < 1e-9  # every field
    assert fast.flags.as_dict() == ref.flags.as_dict()
    # one sample at a time through the compiled step, and in uneven chunks, give the same
    from ahrs_viz import jit

    warm = DecoupledFilter()._warm  # (the filter's own: its compiled step, decoupled_step)
    assert jit.warmer(kernel, kernel.reference_module(), warm, key="decoupled").wait(120)  # compiled step
    one = DecoupledFilter()
    per_sample = np.array([one.update(t[i], gyr[i], acc[i], mag[i]) for i in range(len(t))])
    assert np.abs(per_sample - expected).max() < 1e-9
    chunked = DecoupledFilter()
    parts = [chunked.run(t[a:b], gyr[a:b], acc[a:b], mag[a:b]) for a, b in ((0, 777), (777, 2500), (2500, len(t)))]
    assert np.abs(np.concatenate(parts) - expected).max() < 1e-9


def test_compiled_batch_with_a_speed_equals_the_reference():
    t, gyr, acc, mag = scenario(seed=3)
    speed = 15.0 + 5.0 * np.sin(t)  # m/s; unknown for a while (NaN), and over the gaps and time jumps
    speed[400:700] = np.nan
    expected = DecoupledReference().run(t, gyr, acc, mag, speed=speed)
    got = DecoupledFilter().run(t, gyr, acc, mag, speed=speed)
    assert np.abs(got - expected).max() < 1e-9
    assert np.abs(got - DecoupledFilter().run(t, gyr, acc, mag)).max() > 1e-3  # the speed does something
    one = DecoupledFilter()  # per sample with a held speed, as live
    per_sample = []
    for i in range(len(t)):
        one.set_speed(speed[i])
        per_sample.append(one.update(t[i], gyr[i], acc[i], mag[i]))
    assert np.abs(np.array(per_sample) - expected).max() < 1e-9


def test_compiled_six_axis_equals_the_reference():
    t, gyr, acc, _ = scenario(seed=5)
    expected = DecoupledReference(use_mag=False).run(t, gyr, acc)
    got = DecoupledFilter(use_mag=False).run(t, gyr, acc)
    assert np.abs(got - expected).max() < 1e-9


def test_state_reports_what_the_dashboard_shows():
    t, gyr, acc, mag = scenario()
    f = fusion.create("default")
    f.run(t[:1500], gyr[:1500], acc[:1500], mag[:1500])
    s = f.state()
    for key in ("flags", "gyro_bias", "rest", "mag_disturbed", "heading_offset", "mag_ref_norm"):
        assert key in s
    assert s["gyro_bias"].shape == (3,)
    assert {"rest", "mag_disturbed"} <= set(s["flags"])
    assert s["mag_ref_norm"] == pytest.approx(np.linalg.norm(FIELD), rel=0.05)


def test_params_are_frozen_and_overridable():
    f = fusion.create("default", tau_acc=1.0)
    assert f.params.tau_acc == 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        f.params.tau_acc = 2.0


def test_the_docs_describe_every_parameter():
    from pathlib import Path

    doc = (Path(__file__).resolve().parent.parent / "docs" / "default-filter.md").read_text()
    for p in fusion.describe_params(DecoupledFilter.Params):
        assert f"| `{p['name']}` |" in doc, p["name"]


def test_the_live_step_runs_as_plain_python_until_the_compiled_one_is_ready():
    import threading
    import types

    from ahrs_viz.jit import Warmer

    release = threading.Event()
    compiled, plain = types.SimpleNamespace(name="compiled"), types.SimpleNamespace(name="plain")
    w = Warmer(compiled, plain, lambda K: release.wait(10))
    assert w.module() is plain  # compiling (or loading): the live path does not wait for it
    release.set()
    assert w.wait(10) and w.module() is compiled


def test_an_expected_field_prior_rejects_a_field_disturbed_at_power_up():
    """Started next to a magnet, the filter learns the disturbed field as its reference and then
    rejects the true one; given the WMM's field as the prior, it rejects the disturbance instead."""
    from ahrs_viz.earth import magnetic_field

    F = magnetic_field(37.98, 23.73, 0.0, 2026.0)
    rate = 100.0
    t = np.arange(int(60 * rate)) / rate
    q = np.tile(rot.euler_to_quat(0.1, -0.05, 1.0), (len(t), 1))
    dist = np.zeros((len(t), 3))
    dist[t < 15.0] = [0.0, 30.0, 0.0]  # µT east for the first 15 s: +19 % in norm, 12° off in dip
    _, gyr, acc, mag = synthesize(q, rate, mag_dist=dist - FIELD + F.ned)
    prior = {"mag_prior_norm": F.total_uT, "mag_prior_dip": F.inclination_deg}
    learnt = fusion.create("default").run(t, gyr, acc, mag)
    with_prior = fusion.create("default", **prior).run(t, gyr, acc, mag)
    heading = lambda out: np.rad2deg(metrics.error_angles(out[-1], q[-1])["heading"])  # noqa: E731
    assert heading(learnt) > 40.0 and heading(with_prior) < 10.0
    n = 2500
    ref = DecoupledReference(**prior).run(t[:n], gyr[:n], acc[:n], mag[:n])
    assert np.abs(DecoupledFilter(**prior).run(t[:n], gyr[:n], acc[:n], mag[:n]) - ref).max() < 1e-9


def test_the_kernel_parameters_are_the_params_by_name_in_si_units():
    f = DecoupledFilter(rest_th_gyr=3.0, mag_rejection=False, mag_soft=True, tau_acc=2.5, mag_prior_norm=48.0)
    p = f._P[0]
    assert p.tau_acc == 2.5 and p.mag_rejection == 0.0 and p.mag_soft == 1.0  # bools as 0/1
    assert p.rest_th_gyr == pytest.approx(np.deg2rad(3.0))  # °/s -> rad/s
    assert p.mag_prior_norm == 48.0  # µT stays
    assert p.rest_th_gyr_sq == pytest.approx(np.deg2rad(3.0) ** 2)  # derived by the filter
    assert all(np.isfinite(f._P[name]).all() for name in f._P.dtype.names)  # every field set

    class Forgot(DecoupledFilter):
        derived_params = ()  # fields with no Params attribute, and not declared as derived

    with pytest.raises(TypeError, match="bias_var_init"):
        Forgot()
