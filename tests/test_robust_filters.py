"""Every registered filter fed what a broken device, a fuzzed line or a bad file can give it: NaN,
inf, zero vectors, saturated and absurd values, a dt of 0, negative or huge. The output is never
NaN (and always a unit quaternion), ``run`` agrees with the per-sample loop, and a state that
breaks is flagged and re-initialised from the next usable sample."""

import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ahrs_viz import fusion
from ahrs_viz import rotation as rot
from ahrs_viz.fusion.base import _usable

ALL = sorted(fusion.FILTERS)
LEVEL = np.array([0.0, 0.0, -9.81])
FIELD = np.array([20.0, 1.0, 40.0])
ODD = [
    np.nan,
    np.inf,
    -np.inf,
    0.0,
    -0.0,
    5e-324,
    1e-200,
    1e30,
    -1e30,
    1e100,
    1e150,
    1e155,
    1e300,
    -1e300,
    34.9,
    -34.9,
    156.9,
    -156.9,
]  # 34.9 rad/s = 2000 °/s, 156.9 m/s² = 16 g: full scale
# dt choices: normal, zero, negative, over max_dt, huge, not a number
DTS = [0.01, 0.01, 0.01, 0.0, -0.3, 0.5, 1e9, np.nan, np.inf]

component = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=64), st.sampled_from(ODD))
vector = st.one_of(st.just(None), st.tuples(component, component, component).map(np.array))


def rows(draw_vec, n, rng):
    """A mostly healthy motion with some samples from ``draw_vec``."""
    t = 0.0
    out = []
    for _ in range(n):
        t += DTS[rng.integers(len(DTS))] if rng.random() < 0.15 else 0.01
        g = rng.normal(0, 0.2, 3)
        a = LEVEL + rng.normal(0, 0.2, 3)
        m = FIELD + rng.normal(0, 0.5, 3)
        pick = rng.random()
        if pick < 0.1:
            g = draw_vec()
        elif pick < 0.2:
            a = draw_vec()
        elif pick < 0.3:
            m = draw_vec()
        out.append((t, g, a, m))
    return out


def check(name, samples, use_mag=True):
    f = fusion.create(name, use_mag=use_mag)
    seen_bad = []
    real_step = f._step

    def watched(dt, gyr, acc, mag):  # what reaches the filter's own arithmetic
        ok = (
            np.isfinite(dt)
            and 0.0 <= dt <= f.params.max_dt
            and np.all(np.isfinite(gyr))
            and (acc is None or _usable(acc))
            and (mag is None or _usable(mag))
        )
        if not ok:
            seen_bad.append((dt, gyr, acc, mag))
        return real_step(dt, gyr, acc, mag)

    f._step = watched
    with warnings.catch_warnings():
        # Overflow inside a step on 1e300 is expected; it is flagged, never a warning on the terminal.
        warnings.simplefilter("error", RuntimeWarning)
        for t, g, a, m in samples:
            q = f.update(t, np.full(3, np.nan) if g is None else g, a, m)
            assert np.all(np.isfinite(q)) and abs(np.linalg.norm(q) - 1.0) < 1e-6, (name, t, g, a, m, q)
    assert not seen_bad, f"{name}: non-finite or zero input reached _step: {seen_bad[:3]}"
    return f


@pytest.mark.parametrize("name", ALL)
@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), data=st.data())
def test_any_input_gives_a_unit_quaternion_and_bad_numbers_never_reach_the_step(name, seed, data):
    rng = np.random.default_rng(seed)
    samples = rows(lambda: data.draw(vector), 120, rng)
    check(name, samples, use_mag=data.draw(st.booleans()))


def _arrays(samples):
    t = np.array([s[0] for s in samples])

    def col(k):
        return np.array([np.full(3, np.nan) if s[k] is None else s[k] for s in samples], dtype=float)

    return t, col(1), col(2), col(3)


@pytest.mark.parametrize("name", ALL)
def test_run_over_arrays_agrees_with_the_per_sample_loop_on_bad_input(name):
    rng = np.random.default_rng(7)
    samples = rows(lambda: np.array([ODD[rng.integers(len(ODD))] for _ in range(3)]), 3000, rng)
    t, g, a, m = _arrays(samples)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # (as above)
        f = fusion.create(name)
        loop = np.array([f.update(t[i], g[i], a[i], m[i]) for i in range(len(t))])
        batch = fusion.create(name).run(t, g, a, m)
    assert np.all(np.isfinite(batch)) and np.allclose(np.linalg.norm(batch, axis=1), 1.0)
    assert np.allclose(batch, loop, atol=1e-9)


@pytest.mark.parametrize("name", ALL)
def test_saturated_gyro_and_accelerometer_for_seconds_keep_a_unit_attitude(name):
    f = fusion.create(name)
    t = 0.0
    for _ in range(600):  # 6 s pinned at full scale on every axis
        t += 0.01
        q = f.update(t, np.array([34.9, -34.9, 34.9]), np.array([156.9, 156.9, -156.9]), FIELD)
        assert np.all(np.isfinite(q)) and abs(np.linalg.norm(q) - 1.0) < 1e-6
    for _ in range(1500):  # then level and still: it settles (tilt at least) again
        t += 0.01
        q = f.update(t, np.zeros(3), LEVEL, FIELD)
    if name != "quaternion":  # (the gyro-only filter has nothing to settle with)
        roll, pitch, _ = np.degrees(rot.quat_to_euler(q))
        assert abs(roll) < 2.0 and abs(pitch) < 2.0


@pytest.mark.parametrize("name", ALL)
@pytest.mark.parametrize("how", ["nan", "zero", "raise"])
def test_a_broken_state_is_flagged_and_reinitialised_from_the_next_usable_sample(name, how):
    f = fusion.create(name)
    q_true = rot.euler_to_quat(0.3, -0.2, 1.0)
    acc = rot.quat_rotate(rot.quat_conjugate(q_true), LEVEL)
    mag = rot.quat_rotate(rot.quat_conjugate(q_true), FIELD)
    for i in range(10):
        f.update(0.01 * i, np.zeros(3), acc, mag)
    real_step = f._step

    def breaks(dt, gyr, a, m):
        if how == "raise":
            raise ArithmeticError("simulated")
        real_step(dt, gyr, a, m)
        # as if the arithmetic had overflowed, or a DCM collapsed to zero (seen in benchmarks/fuzz.py)
        f._set_attitude(np.full(4, np.nan) if how == "nan" else np.zeros(4))

    f._step = breaks
    q = f.update(0.1, np.zeros(3), acc, mag)
    assert np.all(np.isfinite(q))
    assert f.flags.initialising and not f.initialised and "re-initialising" in f.flags.reason
    f._step = real_step
    q = f.update(0.11, np.zeros(3), acc, mag)
    assert f.initialised and not f.flags.initialising
    assert rot.quat_angle(rot.quat_multiply(q, rot.quat_conjugate(rot.attitude_from_acc_mag(acc, mag)))) < 1e-6


def test_an_absurd_gyro_rate_is_skipped_not_integrated():
    # 1e200 rad/s is finite, but its square is not: no filter can integrate it (math.sin(inf))
    for name in ALL:
        f = fusion.create(name)
        f.update(0.0, np.zeros(3), LEVEL, FIELD)
        q0 = f.quaternion
        q = f.update(0.01, np.array([1e200, 0.0, 0.0]), LEVEL, FIELD)
        assert f.flags.skipped and np.array_equal(q, q0), name


def test_the_estimator_ignores_a_device_attitude_it_cannot_normalise():
    from ahrs_viz.estimator import DEVICE, Estimator

    e = Estimator(fusion.create("dcm"))
    q1 = rot.euler_to_quat(0.1, 0.2, 0.3)
    assert np.allclose(e.update(0.0, None, None, None, q1), q1) and e.source == DEVICE
    for bad in (np.zeros(4), np.full(4, 1e200), np.array([np.nan, 1, 0, 0]), np.array([np.inf, 0, 0, 0])):
        q = e.update(0.01, None, None, None, bad)
        assert np.array_equal(q, q1)  # the last estimate holds
