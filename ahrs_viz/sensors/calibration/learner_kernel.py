""":class:`~.gyro.RestBiasLearner` over a whole run of samples, compiled (the bulk decoding of a
recording, :func:`ahrs_viz.formats.recording.load_recording`).

The same arithmetic as ``RestBiasLearner.feed`` (and its :class:`ahrs_viz.rest.RestDetector`) in the same order, so the bias after every sample is
bit for bit the per-sample one (``tests/test_recording_bulk.py``): the window's running sums add and
subtract in the same sequence; a square that ``feed`` takes with Python's ``**`` (the C library's
``pow``, which differs from ``x * x`` in the last bit for about one value in a thousand) is taken
here with ``math.pow`` of a run-time exponent, which numba leaves to the same C library; a new
still period's sums are Python's ``sum()`` (compensated from Python 3.12 on: ``neumaier``).

State in and out (what ``RestBiasLearner.feed_run`` copies from and back to the learner):
the window as times ``win_t[head:tail]`` and their twelve terms ``win_x[head:tail]`` (Σω, Σω², Σf,
Σf² per axis), its sums ``S``, the still period ``period`` (n, Σω) and the scalars in ``st``
(indices below).
"""

from __future__ import annotations

import math

from ...jit import decorator, entry, load_plain

_PLAIN = globals().get("_PLAIN", False)  # set by load_plain() before this source runs
_jit, _jit_loop, COMPILED = decorator(_PLAIN)

# st[]: the learner's scalar state
T0 = 0  # the still period's start (NaN: none)
COUNTED = 1  # the period gave a bias already (0/1)
CALIBRATING = 2
REST_S = 3  # bias_rest_s
PERIODS = 4
HAS_BIAS = 5
BIAS = 6  # 6..8

# P[]: the learner's parameters
WINDOW_S, VG, VA, MIN_REST_S, MAX_BIAS, G_TOLERANCE, G, TWO = range(8)


@entry(_PLAIN)  # Python calls it too: tests hold it to the built-in sum() to the bit
def _py_sum(win_x, head, tail, k, neumaier):
    """Python's ``sum(w[1][k] for w in win)`` (int 0 first, then floats)."""
    f = 0.0 + win_x[head, k]
    c = 0.0
    for j in range(head + 1, tail):
        x = win_x[j, k]
        if neumaier:  # CPython >= 3.12: Neumaier's compensated sum (bltinmodule.c, builtin_sum_impl)
            s = f + x
            if abs(f) >= abs(x):
                c += (f - s) + x
            else:
                c += (x - s) + f
            f = s
        else:
            f += x
    if neumaier and c != 0.0 and math.isfinite(c):
        f += c
    return f


@_jit
def _end_period(period, st):
    for k in range(4):
        period[k] = 0.0
    st[T0] = math.nan
    st[COUNTED] = 0.0
    st[CALIBRATING] = 0.0


@_jit
def _sq(x, two):
    return math.pow(abs(x), two)  # CPython's float ** 2: pow(|x|, 2.0)


@_jit_loop
def learn(t, gyr, acc, P, win_t, win_x, head, tail, S, period, st, neumaier, out):
    """Feed samples ``t`` (n,), ``gyr``, ``acc`` (n, 3) in order; ``out`` gets each gyro reading minus
    the bias known after it (the reading itself before any). The window buffers hold ``tail`` + n
    rows. Returns the window's new ``(head, tail)``."""
    two = P[TWO]
    for i in range(t.shape[0]):
        ti = t[i]
        g0, g1, g2 = gyr[i, 0], gyr[i, 1], gyr[i, 2]
        a0, a1, a2 = acc[i, 0], acc[i, 1], acc[i, 2]
        check = g0 * g0 + g1 * g1 + g2 * g2 + a0 * a0 + a1 * a1 + a2 * a2 + ti
        if not math.isfinite(check) or (tail > head and ti <= win_t[tail - 1]):
            head = 0  # _clear_window, _end_period
            tail = 0
            for k in range(12):
                S[k] = 0.0
            _end_period(period, st)
        else:
            win_t[tail] = ti
            x = win_x[tail]
            x[0], x[1], x[2] = g0, g1, g2
            x[3], x[4], x[5] = g0 * g0, g1 * g1, g2 * g2
            x[6], x[7], x[8] = a0, a1, a2
            x[9], x[10], x[11] = a0 * a0, a1 * a1, a2 * a2
            tail += 1
            for k in range(12):
                S[k] += x[k]
            while tail - head > 2 and ti - win_t[head + 1] >= P[WINDOW_S]:
                for k in range(12):
                    S[k] -= win_x[head, k]
                head += 1
            n = tail - head
            still = False
            if n >= 3 and ti - win_t[head] >= P[WINDOW_S]:
                m = S / n
                still = True
                for k in range(3):
                    if not (m[3 + k] - _sq(m[k], two) < P[VG]):
                        still = False
                    if not (m[9 + k] - _sq(m[6 + k], two) < P[VA]):
                        still = False
                if not (math.sqrt(_sq(m[0], two) + _sq(m[1], two) + _sq(m[2], two)) < P[MAX_BIAS]):
                    still = False
                if not (
                    abs(math.sqrt(_sq(m[6], two) + _sq(m[7], two) + _sq(m[8], two)) - P[G]) < P[G_TOLERANCE] * P[G]
                ):
                    still = False
            if not still:
                _end_period(period, st)
            else:
                if period[0] == 0.0:  # a new still period starts with the whole still window
                    period[0] = float(n)
                    for k in range(3):
                        period[1 + k] = _py_sum(win_x, head, tail, k, neumaier)
                    st[T0] = win_t[head]
                else:
                    period[0] += 1.0
                    period[1] += g0
                    period[2] += g1
                    period[3] += g2
                st[CALIBRATING] = 1.0
                lasted = ti - st[T0]
                if lasted >= P[MIN_REST_S]:
                    st[BIAS] = period[1] / period[0]
                    st[BIAS + 1] = period[2] / period[0]
                    st[BIAS + 2] = period[3] / period[0]
                    st[HAS_BIAS] = 1.0
                    st[REST_S] = lasted
                    if st[COUNTED] == 0.0:
                        st[PERIODS] += 1.0
                        st[COUNTED] = 1.0
        if st[HAS_BIAS] != 0.0:
            out[i, 0] = g0 - st[BIAS]
            out[i, 1] = g1 - st[BIAS + 1]
            out[i, 2] = g2 - st[BIAS + 2]
        else:
            out[i, 0] = g0
            out[i, 1] = g1
            out[i, 2] = g2
    return head, tail


def reference_module():
    """This source as plain Python (the tests' check that the compiled loop is the same code)."""
    return load_plain(__name__, __file__)
