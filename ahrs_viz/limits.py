"""Bounds every reader holds a file to, so that no file can make ahrs-viz use memory or time without
end: a file beyond them is refused with one line saying which bound and where.

Times: finite, and spanning at most :data:`MAX_SPAN_S` (a Unix time in milliseconds among seconds,
``t = 1.7e12``, would otherwise size timelines and charts from 54,000 years).
"""

from __future__ import annotations

import numpy as np

from .errors import FormatError

MAX_SAMPLES = 20_000_000  # rows of one file (55 h at 100 Hz; about 2 GB of arrays)
MAX_CSV_ROWS = 5_000_000  # lines of one CSV (14 h at 100 Hz): each is a Python string while parsed
MAX_SPAN_S = 30 * 86400.0  # s: from the first sample to the last
MAX_TEXT_BYTES = 256 << 20  # bytes of CSV text (decompressed): 256 MiB, some 3 million rows
MAX_RECORDING_BYTES = 1 << 30  # a recording: 1 GiB, some 50 hours at 100 Hz
MAX_LINE_BYTES = 1 << 16  # bytes of one line of text


def check_rows(path, n: int, what: str = "rows", limit: int = MAX_SAMPLES) -> None:
    if n > limit:
        raise FormatError(f"{path}: {n} {what}, more than the {limit} ahrs-viz reads from one file")


def check_times(path, t: np.ndarray, row0: int = 0, unit: str = "row") -> None:
    """Refuse times that are not finite or span more than :data:`MAX_SPAN_S`; ``row0`` is the file's
    number of the first row (a CSV's first data line) so that the message points at it."""
    t = np.asarray(t, dtype=float)
    if len(t) == 0:
        return
    bad = np.flatnonzero(~np.isfinite(t))
    if len(bad):
        raise FormatError(
            f"{path}: {unit} {row0 + int(bad[0])}: time {float(t[bad[0]])!r} is not a number ({len(bad)} such)"
        )
    lo, hi = int(np.argmin(t)), int(np.argmax(t))
    span = float(t[hi] - t[lo])
    if span > MAX_SPAN_S:
        # the row farthest from the median is the odd one (a millisecond time among seconds)
        med = float(np.median(t))
        odd = hi if t[hi] - med >= med - t[lo] else lo
        hint = " (a time in milliseconds among seconds?)" if t[odd] > 1e9 else ""
        raise FormatError(
            f"{path}: {unit} {row0 + odd}: time {t[odd]:.6g} s makes the file span {span:.3g} s, "
            f"more than {MAX_SPAN_S / 86400:.0f} days{hint}"
        )
