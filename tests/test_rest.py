"""The one rest test (ahrs_viz/rest.py), streaming and over a file."""

import math

import numpy as np

from ahrs_viz.rest import REST_WINDOW_S, RestDetector, detect_rest
from ahrs_viz.samples import GRAVITY

RATE = 100.0


def stream(seconds: float, rate_rad_s: float = 0.0, shake: float = 0.0, seed: int = 0):
    rng = np.random.default_rng(seed)
    n = int(seconds * RATE)
    t = np.arange(n) / RATE
    gyr = np.full((n, 3), [0.002, -0.001, rate_rad_s]) + rng.normal(0, 0.001, (n, 3))
    acc = np.full((n, 3), [0.0, 0.0, -GRAVITY]) + rng.normal(0, 0.01, (n, 3)) + shake * np.sin(40 * t)[:, None]
    return t, gyr, acc


def feed_all(det: RestDetector, t, gyr, acc) -> np.ndarray:
    return np.array([det.feed(float(t[i]), *map(float, gyr[i]), *map(float, acc[i])) for i in range(len(t))])


def test_the_streaming_detector_says_still_once_a_whole_still_window_has_passed():
    t, gyr, acc = stream(3.0)
    still = feed_all(RestDetector(), t, gyr, acc)
    first = int(np.argmax(still))
    assert abs(t[first] - REST_WINDOW_S) < 1.5 / RATE  # not before the window is whole
    assert still[first:].all()


def test_shaking_is_not_rest_and_a_bad_sample_or_time_going_back_starts_the_window_again():
    t, gyr, acc = stream(3.0, shake=1.0)
    assert not feed_all(RestDetector(), t, gyr, acc).any()
    t, gyr, acc = stream(3.0)
    gyr[150] = np.nan
    t[220:] -= 0.05  # the clock steps back
    still = feed_all(RestDetector(), t, gyr, acc)
    assert not still[150 : 150 + int(REST_WINDOW_S * RATE)].any()  # half a second to be sure again
    assert not still[220 : 220 + int(REST_WINDOW_S * RATE)].any()
    assert still[-1]


def test_a_steady_turn_is_rest_to_the_spread_alone_and_not_with_a_rate_limit():
    t, gyr, acc = stream(4.0, rate_rad_s=0.2)  # 11 °/s, steady: the spread is only noise
    assert detect_rest(t, gyr, acc).mean() > 0.9
    assert not detect_rest(t, gyr, acc, max_rate=0.1).any()
    assert not feed_all(RestDetector(max_rate=0.1), t, gyr, acc).any()
    assert feed_all(RestDetector(max_rate=math.radians(20)), t, gyr, acc)[-1]


def test_the_streaming_and_file_forms_agree_on_a_still_and_moving_recording():
    parts = [stream(2.0, seed=1), stream(2.0, shake=1.0, seed=2), stream(2.0, seed=3)]
    t = np.concatenate([p[0] + 2.0 * i for i, p in enumerate(parts)])
    gyr = np.vstack([p[1] for p in parts])
    acc = np.vstack([p[2] for p in parts])
    batch = detect_rest(t, gyr, acc)
    live = feed_all(RestDetector(), t, gyr, acc)
    lag = int(round(REST_WINDOW_S * RATE / 2))  # the file's window is centred, the live one trails
    shifted = live[lag:]
    core = np.abs(t[:-lag] % 2.0 - 1.0) < 0.6  # away from the edges of the three parts
    assert np.array_equal(batch[:-lag][core], shifted[core])


def test_an_absurd_reading_is_not_rest_and_warns_nothing():
    """A damaged file's 1e308 overflows the window sums: that window is motion, the rest still rest,
    and no numpy warning reaches the user's terminal (replay marks rest on every file it opens)."""
    import warnings

    t, gyr, acc = stream(6.0)
    gyr[300] = [1e308, 0.0, 0.0]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        still = detect_rest(t, gyr, acc)
    assert not still[300] and still[:200].all() and still[-100:].all()
