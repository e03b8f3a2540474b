"""What every line decoder shares: counting, reasons, number parsing and a result type."""

from __future__ import annotations

import math
import re
from collections import Counter
from typing import ClassVar, NamedTuple

from ...samples import ImuSample


class LineResult(NamedTuple):
    """What one line gave: a sample, or nothing (banner, reply, status) or a rejection."""

    sample: ImuSample | None = None
    bad: str | None = None  # why the line was rejected; None when it was accepted


_NUMBER = re.compile(rb"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
# What Arduino's Print::printFloat writes for values it cannot print as digits.
_NOT_FINITE = (b"nan", b"-nan", b"inf", b"-inf", b"ovf")
# No device prints a larger magnitude (Arduino prints "ovf" above 4294967040; a millisecond clock
# wraps at 2^32): larger numbers are line noise. Beyond it even sums of squares stay finite.
MAX_ABS = 1e12
MAX_REASONS = 64  # distinct rejection reasons (or notes) a decoder keeps apart; the rest are "other"


def parse_numbers(fields: list[bytes]) -> list[float] | None:
    """The fields as floats, or None if any is not a number.

    ``nan``, ``inf``, ``ovf`` and numbers beyond :data:`MAX_ABS` are values the device could not
    read: they become NaN (never inf), so nothing downstream overflows. Stricter than ``float()``:
    no spaces, underscores or words, so line noise (a wrong baud rate) does not pass for data.
    """
    out = []
    for f in fields:
        if _NUMBER.fullmatch(f):
            x = float(f)
            out.append(x if -MAX_ABS <= x <= MAX_ABS else math.nan)
        elif f.lower() in _NOT_FINITE:
            out.append(math.nan)
        else:
            return None
    return out


class BoundedCounter(Counter):
    """A Counter that keeps at most ``MAX_REASONS`` distinct keys; later new keys count under
    :attr:`OTHER`. Reasons may quote what they rejected, so a stream of distinct garbage must not
    grow the counter for as long as a session runs."""

    OTHER = f"other reasons (more than {MAX_REASONS} kinds)"

    def __setitem__(self, key, value) -> None:
        if key not in self and len(self) >= MAX_REASONS and key != self.OTHER:
            key, value = self.OTHER, self.get(self.OTHER, 0) + value
        super().__setitem__(key, value)


class Decoder:
    """Base of the line decoders. Subclasses implement :meth:`_decode`.

    Counters: ``lines`` received, ``samples`` produced, ``bad`` rejected, with ``reasons`` (a
    Counter of rejection reasons) and ``last_reason``; ``nan_lines``: accepted lines holding a value
    the device could not read (``nan``); ``notes``: what the device said that is not data (a reset,
    a reply), counted by kind.
    """

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    default_baud: ClassVar[int] = 115200
    nominal_rate_hz: ClassVar[float] = 50.0
    max_line_length: ClassVar[int] = 512
    device_time: ClassVar[bool] = False  # samples carry the device's clock (else the host receive time)
    mag_calibrated_on_device: ClassVar[bool] = False  # the firmware applies its magnetometer calibration

    def __init__(self, profile=None) -> None:
        self.profile = profile
        self.lines = 0
        self.samples = 0
        self.bad = 0
        self.nan_lines = 0
        self.reasons: Counter[str] = BoundedCounter()
        self.notes: Counter[str] = BoundedCounter()
        self.last_reason: str | None = None

    def feed(self, line: bytes, t_host: float) -> LineResult:
        """Decode one line received at host time ``t_host`` (s). Never raises."""
        self.lines += 1
        if len(line) > self.max_line_length:
            result = LineResult(bad=f"line longer than {self.max_line_length} bytes")
        else:
            try:
                result = self._decode(line, t_host)
            except Exception as e:  # a decoder bug must not stop the stream; count it like a bad line
                result = LineResult(bad=f"decoder error: {type(e).__name__}: {e}")
        if result.bad is not None:
            self.bad += 1
            self.reasons[result.bad] += 1
            self.last_reason = result.bad
        elif result.sample is not None:
            self.samples += 1
        return result

    def _decode(self, line: bytes, t_host: float) -> LineResult:
        raise NotImplementedError

    @classmethod
    def recognises(cls, line: bytes) -> bool:
        """True when ``line`` is typical of this protocol (for ``--protocol auto``)."""
        return False

    def counters(self) -> dict:
        return {
            "lines": self.lines,
            "samples": self.samples,
            "bad": self.bad,
            "nan_lines": self.nan_lines,
            "last_reason": self.last_reason,
        }
