"""Calibration on the live path: the gyro bias learnt at rest, the temperature model applied per
sample, and what the status and the dashboard's lamp say about them."""

import math

import numpy as np
import pytest

from ahrs_viz.dashboard.view import status_rows, view_model
from ahrs_viz.pipeline import Snapshot
from ahrs_viz.samples import GRAVITY, ImuSample
from ahrs_viz.sensors import profiles
from ahrs_viz.sensors.calibration import RestBiasLearner
from ahrs_viz.sensors.device import CalibrationStage, Device

RATE = 100.0
BIAS = np.array([0.012, -0.02, 0.007])  # rad/s


def feed(learner, gyr, acc, t0=0.0, speed=None):
    states = []
    for i in range(len(gyr)):
        states.append(learner.feed(t0 + i / RATE, gyr[i], acc[i], speed))
    return np.array(states)


def still(n, rng, bias=BIAS, f=(0.0, 0.0, -GRAVITY)):
    return bias + rng.normal(0, 0.003, (n, 3)), np.asarray(f) + rng.normal(0, 0.02, (n, 3))


def test_the_bias_is_learnt_from_a_still_period_and_calibrating_says_when():
    rng = np.random.default_rng(1)
    learner = RestBiasLearner()
    moving_g = BIAS + np.column_stack([np.sin(np.arange(300) / 10), np.cos(np.arange(300) / 7), np.zeros(300)])
    moving_a = np.tile([0.0, 0.0, -GRAVITY], (300, 1)) + rng.normal(0, 0.5, (300, 3))
    assert not feed(learner, moving_g, moving_a).any() and learner.bias is None
    g, a = still(500, rng)
    cal = feed(learner, g, a, t0=3.0)
    assert not cal[:90].any() and cal[110:].all()  # a second of stillness first, then measuring
    assert learner.bias == pytest.approx(BIAS, abs=0.001) and learner.periods == 1
    assert learner.bias_rest_s == pytest.approx(5.0, abs=0.1)
    feed(learner, moving_g, moving_a, t0=8.0)
    assert not learner.calibrating and learner.bias == pytest.approx(BIAS, abs=0.001)  # kept while moving
    g2, a2 = still(150, rng, bias=BIAS + 0.01)  # 1.5 s: too short to replace it
    feed(learner, g2, a2, t0=11.0)
    assert learner.bias == pytest.approx(BIAS, abs=0.001)


def test_steady_motion_is_not_taken_for_rest():
    rng = np.random.default_rng(2)
    # a steady pull: constant rate, |f| 8 % above 1 g
    g, a = still(600, rng, bias=BIAS + [0, 0, 0.01], f=(0.0, 4.0, -GRAVITY))
    turning = RestBiasLearner()
    assert not feed(turning, g, a).any() and turning.bias is None
    fast = RestBiasLearner()  # a steady rate above 2 °/s is motion
    g, a = still(600, rng, bias=[0.0, 0.0, math.radians(3.0)])
    assert not feed(fast, g, a).any()
    moving = RestBiasLearner()  # a forward speed says it moves, however still it looks
    g, a = still(600, rng)
    assert not feed(moving, g, a, speed=15.0).any() and moving.bias is None


def si_profile(**gyroscope):
    return profiles.profile_from_dict({"name": "t", "units": "si", "gyroscope": gyroscope})


def raw_line(t_ms, gyr, acc=(0.0, 0.0, -GRAVITY), mag=(20.0, 0.0, 40.0), temp=25.0):
    vals = [t_ms, *gyr, *acc, *mag, temp]
    return ("$RAW," + ",".join(f"{v:.6f}" for v in vals)).encode()


def test_the_temperature_model_applies_per_sample_and_the_bias_learnt_at_rest_is_on_top():
    k = np.array([2e-4, -3e-4, 1e-4])  # rad/s per °C
    p = si_profile(bias=list(BIAS), temp_coeff=list(k), temp_ref_c=25.0)
    dev = Device("raw", p)
    residual = np.array([0.002, 0.0, -0.001])  # what the profile does not know: learnt at rest
    rng = np.random.default_rng(3)
    out = []
    for i in range(800):
        temp = 20.0 + 20.0 * i / 800  # warming up while it lies still
        gyr = BIAS + k * (temp - 25.0) + residual + rng.normal(0, 0.001, 3)
        s = dev.feed(raw_line(i * 10, gyr, temp=temp), i / RATE).sample
        out.append(s.gyr)
    out = np.array(out)
    assert np.abs(out[300:].mean(axis=0)).max() < 5e-4  # profile's slope + the learnt offset: ~0 at every temperature
    assert np.abs(out[:100].mean(axis=0) - residual).max() < 5e-4  # before the learner had a still period
    st = dev.status()
    assert st["calibration"].startswith("gyro bias+temp, gyro bias at rest (")
    assert st["calibrating"] is True
    assert dev.calibration.learnt_gyro_bias == pytest.approx(residual, abs=5e-4)
    off = Device("raw", p, learn_gyro_bias=False)
    assert off.status()["calibration"] == "gyro bias+temp" and off.status()["calibrating"] is False
    assert CalibrationStage.of(p.calibration()).active() == ["gyro bias+temp"]


def test_the_dashboard_shows_the_active_calibrations_and_lights_calibrating():
    src = {
        "kind": "serial",
        "name": "/dev/ttyACM0",
        "calibration": "mag ellipsoid, gyro bias at rest (0.3 °/s, 4 s still)",
        "calibrating": True,
    }
    s = Snapshot(samples=10, source=src, flags={"initialising": False}, filter_name="default", speed=12.5)
    rows = dict(status_rows(s))
    assert rows["calibration"] == "mag ellipsoid, gyro bias at rest (0.3 °/s, 4 s still)"
    assert rows["speed"] == "12.5 m/s (centripetal correction)"
    lamps = {key: on for key, _, on, _ in view_model(s).flags}
    assert lamps["calibrating"] is True
    s2 = Snapshot(samples=10, source={"kind": "serial", "calibration": "none", "calibrating": False})
    assert dict(status_rows(s2))["calibration"] == "none"
    assert {key: on for key, _, on, _ in view_model(s2).flags}["calibrating"] is False
    assert isinstance(ImuSample(0.0, None, None).speed, type(None))
