"""The sensor models: the seed's Table 1 by default, measured back from the simulator's output."""

import dataclasses
import math

import numpy as np
import pytest

from ahrs_viz.errors import UserError
from ahrs_viz.samples import GRAVITY
from ahrs_viz.sim import load_profile, simulate
from ahrs_viz.sim.allan import allan_deviation, noise_terms
from ahrs_viz.sim.sensors import Accelerometer, Gyroscope, Magnetometer, SensorProfile, Thermometer


def only(**sections):
    """A profile with nothing but the given sections (everything else ideal)."""
    return SensorProfile(**sections)


def test_the_default_profile_is_the_seeds_table_1():
    p = load_profile()
    assert p.name == "seed-table1"
    g, a, m = p.gyroscope.spec(), p.accelerometer.spec(), p.magnetometer.spec()
    deg = math.radians(1.0)
    # PSD (0.1/60)² (°/s)²/Hz -> 0.1 °/√h; (0.22/60)² (m/s²)²/Hz; 0.7² nT²/Hz
    assert g.noise_density == pytest.approx(0.1 / 60 * deg)
    assert a.noise_density == pytest.approx(0.22 / 60)
    assert m.noise_density == pytest.approx(0.7e-3)  # µT/√Hz
    assert g.bias == pytest.approx(15 / 3600 * deg) and g.bias_instability == pytest.approx(5 / 3600 * deg)
    assert a.bias == pytest.approx(9.81e-3) and a.bias_instability == pytest.approx(9.81e-3)
    assert m.bias == pytest.approx(0.020) and m.bias_instability == pytest.approx(0.004)
    assert g.bias_instability_time == a.bias_instability_time == m.bias_instability_time == 300
    assert g.temperature_shift == pytest.approx(2e-4 * deg) and a.temperature_shift == pytest.approx(9.81e-4)
    assert (g.scale_factor, a.scale_factor, m.scale_factor) == pytest.approx((150e-6, 300e-6, 500e-6))
    assert g.g_sensitivity == pytest.approx(3 / 3600 * deg / GRAVITY)
    assert g.g2_sensitivity == pytest.approx(0.6 / 3600 * deg / GRAVITY**2)
    assert (g.misalignment, a.misalignment, m.misalignment) == pytest.approx(
        (50e-6 / math.sqrt(2), 100e-6 / math.sqrt(2), 12000e-6 / math.sqrt(2))
    )
    assert (g.range, a.range, m.range) == pytest.approx((1000 * deg, 70 * GRAVITY, 200.0))


@pytest.fixture(scope="module")
def static_run():
    """Six hours of a board at rest at 10 Hz, Table 1 errors, at a constant temperature (so only
    the two random processes move the readings)."""
    p = load_profile()
    steady = dataclasses.replace(p, thermometer=dataclasses.replace(p.thermometer, warmup_c=0.0))
    return p, simulate("static", 6 * 3600, 10, seed=11, profile=steady)


@pytest.mark.parametrize("sensor, column", [("gyroscope", "gyr"), ("accelerometer", "acc"), ("magnetometer", "mag")])
def test_allan_deviation_gives_back_the_noise_density_and_bias_instability(static_run, sensor, column):
    profile, d = static_run
    spec = getattr(profile, sensor).spec()
    taus, adev, clusters = allan_deviation(getattr(d, column), 10.0)
    keep = clusters >= 10
    n, k = noise_terms(taus[keep], adev[keep], clusters[keep])
    assert n == pytest.approx(spec.noise_density, rel=0.2)
    # K √T: how far the bias wanders (1σ) over the Table's 300 s
    assert k * math.sqrt(300.0) == pytest.approx(spec.bias_instability, rel=0.2)
    # and the curve itself: white noise at 1 s, the random walk at an hour
    at = dict(zip(np.round(taus, 3), adev.mean(axis=1), strict=True))
    assert at[1.0] == pytest.approx(spec.noise_density, rel=0.1)


def test_allan_deviation_of_white_noise_falls_as_one_over_root_tau():
    x = np.random.default_rng(0).standard_normal((200000, 2)) * 0.5 * math.sqrt(100.0)
    taus, adev, _ = allan_deviation(x, 100.0, taus=[0.01, 0.1, 1.0, 10.0])
    assert adev.mean(axis=1) == pytest.approx(0.5 / np.sqrt(taus), rel=0.05)


def test_ideal_turns_every_error_off():
    p = load_profile("disturbed")  # iron, a magnet and taps as well as Table 1
    d = simulate("aileron-roll", 45, 50, ideal=True, seed=2, profile=p)
    tr = d.meta["truth"]
    assert np.array_equal(d.gyr, tr["gyro"]) and np.array_equal(d.acc, tr["specific_force"])
    assert np.array_equal(d.mag, tr["field"]) and np.array_equal(d.temp, tr["temperature"])
    e = simulate("aileron-roll", 45, 50, seed=2, profile=p)
    assert not np.allclose(e.gyr, d.gyr) and np.array_equal(e.ref_q, d.ref_q)  # same flight, real sensors


def test_the_seed_repeats_a_run_and_another_seed_does_not():
    a, b, c = (simulate("level", 5, 50, seed=s) for s in (4, 4, 5))
    assert np.array_equal(a.gyr, b.gyr) and np.array_equal(a.mag, b.mag) and np.array_equal(a.temp, b.temp)
    assert not np.allclose(a.gyr, c.gyr)
    assert a.meta["seed"] == 4
    fresh = simulate("level", 1, 10)
    assert isinstance(fresh.meta["seed"], int)  # reported, so the run can be repeated


def test_constant_errors_are_the_drawn_ones():
    prof = only(gyroscope=Gyroscope(bias_dph=3600.0, scale_factor_ppm=1000.0, misalignment_urad=1000.0))
    d = simulate("aileron-roll", 14, 50, seed=9, profile=prof)
    e = d.meta["sensor_errors"]["gyroscope"]
    C = (np.eye(3) + np.diag(e["scale_factor"])) @ (np.eye(3) + e["misalignment"])
    assert np.allclose(d.gyr, d.meta["truth"]["gyro"] @ C.T + e["bias"], atol=1e-12)
    assert np.abs(e["bias"]).max() > np.deg2rad(0.05)  # 1°/s 1σ: drawn, not zero
    assert np.count_nonzero(e["misalignment"]) == 6  # the off-diagonal elements only


def test_temperature_shift_follows_the_boards_warm_up():
    prof = only(
        gyroscope=Gyroscope(temperature_shift_dps_per_c=0.01),
        thermometer=Thermometer(warmup_c=10.0, warmup_time_s=20.0),
    )
    d = simulate("static", 60, 10, seed=1, profile=prof)
    temp = d.meta["truth"]["temperature"]
    assert temp[-1] - temp[0] == pytest.approx(10.0 * (1 - math.exp(-3)), rel=0.01)
    k = d.meta["sensor_errors"]["gyroscope"]["temperature_coefficient"]
    assert np.allclose(d.gyr, np.outer(temp - 25.0, k), atol=1e-15)


def test_gyro_g_sensitivity_responds_to_the_specific_force():
    prof = only(gyroscope=Gyroscope(g_sensitivity_dph_per_g=3600.0))
    d = simulate("loop", 25, 50, seed=1, profile=prof)
    g1 = d.meta["sensor_errors"]["gyroscope"]["g_sensitivity"]
    err = d.gyr - d.meta["truth"]["gyro"]
    assert np.allclose(err, d.meta["truth"]["specific_force"] @ g1.T, atol=1e-12)
    assert np.ptp(np.linalg.norm(err, axis=1)) > 0  # varies with the load in the loop


def test_saturation_and_quantisation():
    prof = only(
        gyroscope=Gyroscope(range_dps=60.0, resolution_dps=0.5),
        accelerometer=Accelerometer(range_g=2.0, resolution_mps2=0.01),
    )
    d = simulate("aileron-roll", 14, 50, seed=1, profile=prof)
    roll = np.rad2deg(d.gyr[:, 0])
    assert roll.max() == pytest.approx(60.0)  # the 90 °/s roll is clipped at full scale
    assert np.allclose(roll / 0.5, np.round(roll / 0.5), atol=1e-9)  # in steps of 0.5 °/s
    assert np.allclose(d.acc / 0.01, np.round(d.acc / 0.01), atol=1e-6)
    assert d.meta["sensor_errors"]["gyroscope"]["saturated_samples"] > 50


def test_hard_and_soft_iron():
    A = ((1.1, 0.05, 0.0), (0.05, 0.9, 0.02), (0.0, 0.02, 1.0))
    prof = only(magnetometer=Magnetometer(hard_iron_ut=(10.0, -5.0, 3.0), soft_iron=A))
    d = simulate("aileron-roll", 14, 50, seed=1, profile=prof)
    assert np.allclose(d.mag, d.meta["truth"]["field"] @ np.array(A).T + [10.0, -5.0, 3.0], atol=1e-12)


def test_a_magnet_passing_by_disturbs_the_field_for_a_moment():
    p = load_profile("disturbed")
    prof = SensorProfile(disturbances=p.disturbances)
    d = simulate("static", 40, 50, seed=1, profile=prof)
    dist = np.linalg.norm(d.mag - d.meta["truth"]["field"], axis=1)
    # a 1 A·m² dipole 10 cm away, moment across the line to it: µ0/4π · m / d³ = 100 µT
    assert dist.max() == pytest.approx(100.0, rel=0.01)
    assert d.t[np.argmax(dist)] == pytest.approx(20.0, abs=0.05)
    assert dist[np.abs(d.t - 20) > 5].max() < 1.0  # a metre away it is gone


@pytest.mark.parametrize("rate", [50.0, 200.0])
def test_taps_keep_their_impulse_at_any_rate(rate):
    p = load_profile("disturbed")
    prof = SensorProfile(disturbances=p.disturbances)
    d = simulate("static", 45, rate, seed=1, profile=prof)
    extra = d.acc - d.meta["truth"]["specific_force"]
    tap = p.disturbances.taps[0]
    impulse = np.sum(extra[:, 2]) / rate
    assert impulse == pytest.approx(tap.count * 2 * tap.peak_mps2 * tap.duration_s / math.pi, rel=1e-6)
    assert np.abs(extra[:, :2]).max() == 0.0  # along the tap's direction only
    assert np.abs(extra[d.t < 39.9]).max() == 0.0


def test_bad_profiles_name_the_file_key_and_value(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("gyroscope: {noise_density_dps_rthz: -1}\n")
    with pytest.raises(UserError, match=r"bad.yaml: gyroscope.noise_density_dps_rthz: -1"):
        load_profile(str(p))
    p.write_text("gyroscope: {noise: 1}\n")
    with pytest.raises(UserError, match=r"gyroscope.noise: unknown key"):
        load_profile(str(p))
    p.write_text("magnetometer: {soft_iron: [[1, 0, 0], [0, 1, 0], [0, 0, -1]]}\n")
    with pytest.raises(UserError, match=r"soft_iron.*mirror"):
        load_profile(str(p))
    with pytest.raises(UserError, match=r"unknown sensor profile 'nope' \(known: disturbed, iron, seed-table1"):
        load_profile("nope")
