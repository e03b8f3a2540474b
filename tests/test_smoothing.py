"""The seed's scalar Kalman filter as a smoother of displayed angles."""

import math

import numpy as np
import pytest

from ahrs_viz.dashboard.smoothing import AngleSmoother, ScalarKalman, smooth_angles


def test_it_is_the_seeds_five_lines():
    # p += q; k = p/(p + r); x += k (z − x); p *= 1 − k — checked against the seed's own run
    # (figure 7.3: q = 4, r = 10 settles at p ≈ 4.633, k ≈ 0.4633).
    f = ScalarKalman(q=4.0, r=10.0, p0=1.0)
    f.update(0.0)
    for z in np.random.default_rng(0).normal(0, 3, 200):
        f.update(z)
    assert f.p == pytest.approx(4.6332, abs=1e-3)
    assert f.k == pytest.approx(0.46332, abs=1e-4)
    assert f.k == pytest.approx(f.steady_gain, rel=1e-9)
    g = ScalarKalman(q=4.0, r=10.0, p0=1.0)
    g.update(1.0)
    x = g.update(3.0)
    assert x == pytest.approx(1.0 + (5.0 / 15.0) * 2.0)  # p = 1 + 4, k = 5/15
    assert g.p == pytest.approx(5.0 * (1 - 5.0 / 15.0))


def test_it_reduces_jitter_and_follows_a_step():
    rng = np.random.default_rng(1)
    z = 0.5 + rng.normal(0, 0.01, 2000)
    f = ScalarKalman(q=1e-5, r=1e-4)
    x = np.array([f.update(v) for v in z])
    assert np.std(x[500:]) < 0.5 * np.std(z[500:])
    assert np.mean(x[500:]) == pytest.approx(0.5, abs=2e-3)
    f.reset()
    x = np.array([f.update(v) for v in [0.0] * 10 + [1.0] * 100])
    lag = 1.0 / f.steady_gain - 1.0  # samples: the low-pass filter's delay
    assert x[10] < 1.0 and x[-1] == pytest.approx(1.0, abs=1e-6)
    assert 0 < lag < 10


def test_yaw_through_the_wrap_point_does_not_swing_the_long_way():
    yaw = np.deg2rad(np.linspace(170, 190, 200))  # crosses ±180°
    yaw = (yaw + np.pi) % (2 * np.pi) - np.pi
    f = ScalarKalman(q=1e-5, r=1e-4, wrap=True)
    out = np.array([f.update(a) for a in yaw])
    step = np.abs(np.angle(np.exp(1j * np.diff(out))))
    assert step.max() < np.deg2rad(1.0)
    assert np.all((-np.pi <= out) & (out < np.pi))
    assert abs(np.angle(np.exp(1j * (out[-1] - yaw[-1])))) < np.deg2rad(2.0)


def test_angle_smoother_and_the_batch_function_agree_and_skip_non_finite():
    rng = np.random.default_rng(2)
    euler = np.column_stack(
        [rng.normal(0.1, 0.01, 300), rng.normal(-0.2, 0.01, 300), rng.normal(math.pi - 0.01, 0.02, 300)]
    )
    euler[100] = np.nan
    s = AngleSmoother()
    a = np.array([s.update(e) for e in euler])
    b = smooth_angles(euler)
    assert np.array_equal(a, b)
    assert np.all(np.isfinite(a))
    assert np.array_equal(a[100], a[99])


def test_bad_noise_parameters_are_refused():
    with pytest.raises(ValueError):
        ScalarKalman(q=-1.0, r=1.0)
    with pytest.raises(ValueError):
        ScalarKalman(q=1.0, r=0.0)
