"""Numbers as fixed-point text (printf's ``%.Nf``), compiled: the byte-for-byte text Python's ``%``
writes, ten times faster, for the big tables (the estimates of an hour: 2.9 million numbers).

A value ``x`` with ``N`` decimals is the integer nearest to ``|x| * 10**N``. The product is computed
in floating point, within half an ulp of the exact one; where the exact product could lie on
either side of a rounding boundary (its fraction within an ulp of one half) or the product is
beyond 2**52, the row is left to Python's ``%`` (correctly rounded, ties to even), so that every
row comes out as Python writes it.
"""

from __future__ import annotations

import math

import numpy as np

from ..jitcache import files_stamp, use_cache

try:
    import numba
except ImportError:  # pragma: no cover - numba is a dependency; write_rows formats in Python then
    numba = None  # type: ignore[assignment]

BIG = 2.0**52  # a product at or beyond it has no fractional bits left: the row goes to Python
PAIRS = np.frombuffer("".join(f"{k:02d}" for k in range(100)).encode(), np.uint8).copy()  # "00".."99"
ULP = 2.0**-51  # above an ulp of y (at most y * 2**-52) relative to y: the margin of a near-tie


def _format_rows(table: np.ndarray, decimals: np.ndarray, out: np.ndarray) -> tuple[int, np.ndarray, np.ndarray]:
    """Rows of ``table`` (float64, 2-D) as CSV text into ``out`` (uint8); column k with
    ``decimals[k]`` decimals. Returns (bytes written, start offset of each row, whether each row
    needs Python: such a row is written as nothing)."""
    n, m = table.shape
    starts = np.empty(n + 1, np.int64)
    python = np.zeros(n, np.bool_)
    digits = np.empty(24, np.uint8)
    power = np.empty(m)
    scale = np.empty(m, np.int64)
    for j in range(m):  # per column, not per number
        power[j], scale[j] = 1.0, 1
        for _ in range(decimals[j]):  # (products of tens are exact up to 10**22)
            power[j] *= 10.0
            scale[j] *= 10
    pos = 0
    for i in range(n):
        starts[i] = pos
        row0 = pos
        for j in range(m):
            x = table[i, j]
            d = decimals[j]
            if j > 0:
                out[pos] = 44  # ','
                pos += 1
            if math.isnan(x):
                out[pos] = 110  # 'nan' (Python writes no sign for a NaN)
                out[pos + 1] = 97
                out[pos + 2] = 110
                pos += 3
                continue
            if math.copysign(1.0, x) < 0.0:
                out[pos] = 45  # '-' (also for -0.0 and what rounds to zero)
                pos += 1
            a = abs(x)
            if math.isinf(a):
                out[pos] = 105  # 'inf'
                out[pos + 1] = 110
                out[pos + 2] = 102
                pos += 3
                continue
            y = a * power[j]
            if y >= BIG:
                python[i] = True
                break
            whole = math.floor(y)
            frac = y - whole  # exact
            if abs(frac - 0.5) <= y * ULP:
                python[i] = True  # the exact product may be on either side of the tie
                break
            k = np.int64(whole) + (1 if frac > 0.5 else 0)
            ip = k // scale[j]
            fp = k - ip * scale[j]
            nd = 0
            while True:
                digits[nd] = 48 + ip % 10
                nd += 1
                ip //= 10
                if ip == 0:
                    break
            for q in range(nd):
                out[pos + q] = digits[nd - 1 - q]
            pos += nd
            if d > 0:
                out[pos] = 46  # '.'
                pos += 1
                q = d
                while q >= 2:  # two digits per division
                    r = 2 * (fp % 100)
                    fp //= 100
                    out[pos + q - 1] = PAIRS[r + 1]
                    out[pos + q - 2] = PAIRS[r]
                    q -= 2
                if q == 1:
                    out[pos] = 48 + fp
                pos += d
        if python[i]:
            pos = row0
        else:
            out[pos] = 10  # '\n'
            pos += 1
    starts[n] = pos
    return pos, starts, python


def _own_source(py_file: str) -> str:
    return files_stamp((py_file,))


if numba is not None:  # cached on disk, and shipped compiled by the package build (ahrs_viz.jitcache)
    _format_rows = use_cache(numba.njit(nogil=True)(_format_rows), _own_source)


def row_bytes(decimals: list[int]) -> int:
    """The most bytes a row of fixed fields may take: sign, 16 integer digits, point, decimals, comma."""
    return sum(19 + d for d in decimals) + 1


def format_fixed(table: np.ndarray, decimals: list[int], fmts: list[str]) -> bytes:
    """``table``'s rows as the text ``"%.Nf,...\\n" % row`` gives, row after row."""
    table = np.ascontiguousarray(table, dtype=np.float64)
    out = np.empty(len(table) * row_bytes(decimals), np.uint8)
    pos, starts, python = _format_rows(table, np.asarray(decimals, np.int64), out)
    if not python.any():
        return out[:pos].tobytes()
    row = ",".join(fmts) + "\n"
    pieces = []
    last = 0
    for i in np.flatnonzero(python):
        pieces.append(out[starts[last] : starts[i]].tobytes())
        pieces.append((row % tuple(table[i].tolist())).encode())
        last = i + 1
    pieces.append(out[starts[last] : pos].tobytes())
    return b"".join(pieces)
