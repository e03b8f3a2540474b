"""Which ``$RAW`` lines the bulk path may read (:meth:`.raw.RawDecoder.canonical`), compiled: the
regular expression ``\\$RAW,N(,N){9,10}`` (N: :data:`.base._NUMBER`, the numbers ``parse_numbers``
reads with ``float()``) as a state machine over the bytes of all lines at once. Python's ``re``
takes half a second over an hour-long recording; this, milliseconds. ``tests/test_recording_bulk.py``
holds it to the regular expression, which stays the reference (and the path without numba).
"""

from __future__ import annotations

import numpy as np

from ...jit import decorator

_PLAIN = globals().get("_PLAIN", False)
_jit, _jit_loop, COMPILED = decorator(_PLAIN)

# _NUMBER = [+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)? as states: 0 start, 1 sign, 2 digits, 3 digits
# after a point, 4 a point with no digit yet, 5 e, 6 the exponent's sign, 7 the exponent's digits;
# a number may end in 2, 3 or 7.
PREFIX = np.frombuffer(b"$RAW,", dtype=np.uint8)


@_jit_loop
def canonical(buf, starts, lengths, max_length, prefix, out):
    """``out[i]``: line i (``buf[starts[i]:starts[i] + lengths[i]]``) is canonical."""
    for i in range(starts.shape[0]):
        a, n = starts[i], lengths[i]
        ok = n <= max_length and n > prefix.shape[0]
        if ok:
            for k in range(prefix.shape[0]):
                if buf[a + k] != prefix[k]:
                    ok = False
        state = 0
        fields = 0
        j = a + prefix.shape[0]
        while ok and j < a + n:
            c = buf[j]
            digit = 48 <= c <= 57
            sign = c == 43 or c == 45
            e = c == 101 or c == 69
            if c == 44:  # ','
                if state == 2 or state == 3 or state == 7:
                    fields += 1
                    state = 0
                else:
                    ok = False
            elif state == 0 or state == 1:
                if digit:
                    state = 2
                elif c == 46:
                    state = 4
                elif sign and state == 0:
                    state = 1
                else:
                    ok = False
            elif state == 2:
                if c == 46:
                    state = 3
                elif e:
                    state = 5
                elif not digit:
                    ok = False
            elif state == 3:
                if e:
                    state = 5
                elif not digit:
                    ok = False
            elif state == 4:
                if digit:
                    state = 3
                else:
                    ok = False
            elif state == 5:
                if sign:
                    state = 6
                elif digit:
                    state = 7
                else:
                    ok = False
            else:  # 6, 7
                if digit:
                    state = 7
                else:
                    ok = False
            j += 1
        if ok:
            ok = (state == 2 or state == 3 or state == 7) and (fields == 9 or fields == 10)
        out[i] = ok
