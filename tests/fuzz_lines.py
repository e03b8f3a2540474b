"""Real device lines and the ways a cheap USB adapter, a wrong baud rate or a flaky cable break them.

Shared by the decoder fuzz tests (tests/test_fuzz.py) and benchmarks/fuzz.py:

- :func:`streams`: the exact lines each protocol's encoder writes (boot lines included) for motion
  from the simulator, the shipped recording and the BROAD trials, in every output mode a board has;
- :class:`Mutator`: bit flips, random bytes, cuts, splices of two lines, numbers replaced by what
  Arduino prints when it cannot (``nan``, ``inf``, ``ovf``), overflowing or endless digits, fields
  dropped or doubled, prefixes swapped, NMEA lines with their checksum made right again;
- :class:`Boundary`: a filter behind the :class:`~ahrs_viz.estimator.Estimator` whose ``_step`` is
  watched: it counts what reached the filter's arithmetic that should not have.
"""

from __future__ import annotations

import functools
import math
import random
import re
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from shared_data import BROAD, ROOT

from ahrs_viz import fusion
from ahrs_viz.estimator import Estimator
from ahrs_viz.fusion.base import _usable
from ahrs_viz.sensors import profiles
from ahrs_viz.sensors.protocols import ENCODERS

SHIPPED = ROOT / "recordings" / "broad_02_undisturbed_slow_rotation.csv.gz"
FIELD_UT = 50.0

# (name, protocol, profile name or None, encoder keyword arguments): every output a board can give
CONFIGS = [
    ("pololu", "pololu", "minimu9-v2", {}),
    ("pololu+dcm", "pololu", "minimu9-v2", {"dcm": True}),
    ("pololu-ang", "pololu", "minimu9-v2", {"analogs": False}),
    ("razor-ypr", "razor", "razor", {"mode": "ypr"}),
    ("razor-yprag", "razor", "razor", {"mode": "yprag"}),
    ("razor-sensors", "razor", "razor", {"mode": "sensors"}),
    ("raw-si", "raw", None, {}),
    ("raw-v5", "raw", "minimu9-v5", {}),
    ("raw-v2", "raw", "minimu9-v2", {}),
]

NMEA = [
    b"$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47",
    b"$GPRMC,123519,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W*6A",
    b"$GPVTG,054.7,T,034.4,M,005.5,N,010.2,K*48",
    b"$GNRMC,083559.00,A,4717.11437,N,00833.91522,E,0.004,77.52,091202,,,A*57",
    b"$GPGSV,3,1,11,03,03,111,00,04,15,270,00,06,01,010,00,13,06,292,00*74",
]


def profile_for(name: str | None):
    return None if name is None else profiles.shipped_profile(name)


def motions(seconds: float = 20.0, seed: int = 0, broad: bool = True) -> list:
    """ImuData to encode: the simulator's airshow, the shipped recording and (where present and
    ``broad``) two BROAD trials. ``broad=False``: the same lines with or without the data."""
    from ahrs_viz import formats
    from ahrs_viz.sim import simulate

    out = [simulate("airshow", seconds, 100.0, seed=seed)]
    if SHIPPED.exists():
        d = formats.load(SHIPPED)
        out.append(d.slice(0, min(len(d), int(seconds * 100))))
    for trial in [t for p in ("02_", "07_") for t in sorted(BROAD.glob(p + "*.hdf5"))[:1]] if broad else []:
        d = formats.load(trial)
        out.append(d.slice(0, min(len(d), int(seconds * 100))))
    for d in out:
        if d.device_q is None and d.ref_q is not None:
            d.device_q = d.ref_q  # the attitude a board prints (BROAD's optical truth has gaps: nan)
    return out


def encode(config, data) -> list[bytes]:
    """The lines ``config``'s board writes for ``data``, boot lines first."""
    _, protocol, prof, kw = config
    enc = ENCODERS[protocol](profile_for(prof), field_ut=FIELD_UT, **kw)
    lines = list(enc.boot())
    t = data.t - data.t[0]
    for i in range(len(data)):
        lines.extend(enc.frame(float(t[i]), data.sample(i)))
    return lines


class Streams(Mapping):
    """{config name: real lines}, every motion encoded by that config when first asked for: a test that
    wants one board's lines does not pay for the nine (3 to 9 s each time on a busy machine)."""

    def __init__(self, data: list) -> None:
        self._data = data
        self._lines: dict[str, list[bytes]] = {}

    def __getitem__(self, name: str) -> list[bytes]:
        if name not in self._lines:
            config = next((c for c in CONFIGS if c[0] == name), None)
            if config is None:
                raise KeyError(name)
            self._lines[name] = [line for d in self._data for line in encode(config, d)]
        return list(self._lines[name])  # a copy: one test's edits never reach the next

    def __iter__(self):
        return (c[0] for c in CONFIGS)

    def __len__(self) -> int:
        return len(CONFIGS)


@functools.lru_cache(maxsize=8)
def streams(seconds: float = 20.0, seed: int = 0, broad: bool = True) -> Streams:
    """{config name: real lines}, every motion encoded by every config; made once per arguments."""
    return Streams(motions(seconds, seed, broad))


_NUM = re.compile(rb"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
SPECIAL = [
    b"nan",
    b"-nan",
    b"inf",
    b"-inf",
    b"ovf",
    b"NaN",
    b"1e309",
    b"-1e309",
    b"1e-400",
    b"99999999999999999999",
    b"-0",
    b"0",
    b"",
    b"1" * 400,
    b"0." + b"0" * 300 + b"1",
    b"1e308",
    b"4.9e-324",
    b"1.7976931348623157e308",
    b"1e155",
    b"65535",
    b"-32768",
    b"2147483648",
    b" 1",
    b"1,2",
    b"0x10",
    b"+",
    b"-",
    b".",
    b"e5",
]
PREFIXES = [
    b"!ANG:",
    b",AN:",
    b",DCM:",
    b"#YPR=",
    b"#YPRAG=",
    b"#A-C=",
    b"#M-C=",
    b"#G-C=",
    b"#A-R=",
    b"#G-R=",
    b"$RAW,",
    b"#ahrs-viz-raw v1 board=",
    b"#SYNCH",
    b"Pololu MinIMU-9 + Arduino AHRS",
    b"$GPRMC,",
]


def nmea_checksum(line: bytes) -> bytes:
    """``line`` with its ``*HH`` checksum made right (so the fuzz gets past pynmea2's first check)."""
    start = line.find(b"$")
    star = line.rfind(b"*")
    if start < 0:
        return line
    body = line[start + 1 : star if star > start else len(line)]
    c = 0
    for b in body:
        c ^= b
    return line[:start] + b"$" + body + b"*%02X" % c


@dataclass
class Mutator:
    rng: random.Random = field(default_factory=lambda: random.Random(0))
    counts: dict = field(default_factory=dict)

    def ops(self):
        return [
            self.flip_bit,
            self.random_byte,
            self.insert_bytes,
            self.delete_span,
            self.truncate,
            self.duplicate_span,
            self.special_number,
            self.special_number,
            self.huge_digits,
            self.swap_fields,
            self.drop_field,
            self.extra_field,
            self.swap_prefix,
            self.nul,
        ]

    def mutate(self, line: bytes, other: bytes) -> bytes:
        r = self.rng
        if r.random() < 0.12:
            op = self.splice
            out = op(line, other)
        else:
            out = line
            for _ in range(1 + int(r.random() < 0.3) + int(r.random() < 0.1)):
                op = r.choice(self.ops())
                out = op(out)
        self.counts[op.__name__] = self.counts.get(op.__name__, 0) + 1
        if b"$G" in out[:8] and r.random() < 0.5:
            out = nmea_checksum(out)
        return out

    def _pos(self, line: bytes) -> int:
        return self.rng.randrange(len(line) + 1)

    def flip_bit(self, line: bytes) -> bytes:
        if not line:
            return line
        i = self.rng.randrange(len(line))
        return line[:i] + bytes([line[i] ^ (1 << self.rng.randrange(8))]) + line[i + 1 :]

    def random_byte(self, line: bytes) -> bytes:
        if not line:
            return line
        i = self.rng.randrange(len(line))
        return line[:i] + bytes([self.rng.randrange(256)]) + line[i + 1 :]

    def insert_bytes(self, line: bytes) -> bytes:
        i = self._pos(line)
        junk = bytes(self.rng.randrange(256) for _ in range(self.rng.randrange(1, 40)))
        return line[:i] + junk + line[i:]

    def delete_span(self, line: bytes) -> bytes:
        i = self._pos(line)
        return line[:i] + line[i + self.rng.randrange(1, 20) :]

    def truncate(self, line: bytes) -> bytes:
        return line[: self._pos(line)]

    def duplicate_span(self, line: bytes) -> bytes:
        i = self._pos(line)
        j = min(len(line), i + self.rng.randrange(1, 30))
        return line[:j] + line[i:j] + line[j:]

    def splice(self, line: bytes, other: bytes) -> bytes:
        return line[: self._pos(line)] + other[self._pos(other) :]

    def special_number(self, line: bytes) -> bytes:
        nums = list(_NUM.finditer(line))
        if not nums:
            return line
        m = self.rng.choice(nums)
        return line[: m.start()] + self.rng.choice(SPECIAL) + line[m.end() :]

    def huge_digits(self, line: bytes) -> bytes:
        nums = list(_NUM.finditer(line))
        if not nums:
            return line
        m = self.rng.choice(nums)
        digits = b"9" * self.rng.choice([10, 20, 40, 310, 2000])
        return line[: m.start()] + self.rng.choice([b"", b"-"]) + digits + line[m.end() :]

    def swap_fields(self, line: bytes) -> bytes:
        f = line.split(b",")
        if len(f) < 2:
            return line
        i, j = self.rng.randrange(len(f)), self.rng.randrange(len(f))
        f[i], f[j] = f[j], f[i]
        return b",".join(f)

    def drop_field(self, line: bytes) -> bytes:
        f = line.split(b",")
        if len(f) < 2:
            return line
        del f[self.rng.randrange(len(f))]
        return b",".join(f)

    def extra_field(self, line: bytes) -> bytes:
        f = line.split(b",")
        f.insert(self.rng.randrange(len(f) + 1), self.rng.choice(SPECIAL + [b"1.00", b"256"]))
        return b",".join(f)

    def swap_prefix(self, line: bytes) -> bytes:
        for p in PREFIXES:
            if line.startswith(p):
                return self.rng.choice(PREFIXES) + line[len(p) :]
        return self.rng.choice(PREFIXES) + line

    def nul(self, line: bytes) -> bytes:
        i = self._pos(line)
        return line[:i] + b"\x00" * self.rng.randrange(1, 5) + line[i:]


def finite_sample_problems(sample) -> list[str]:
    """What is wrong with a decoded sample's shape (NaN inside is allowed: the device said so)."""
    bad = []
    if not math.isfinite(sample.t):
        bad.append("time not finite")
    for name in ("gyr", "acc", "mag"):
        v = getattr(sample, name)
        if v is not None and np.shape(v) != (3,):
            bad.append(f"{name} shape {np.shape(v)}")
    if sample.device_q is not None:
        q = np.asarray(sample.device_q)
        if q.shape != (4,) or not np.all(np.isfinite(q)) or abs(float(q @ q) - 1.0) > 1e-6:
            bad.append(f"device_q {q}")
    return bad


class Boundary:
    """A filter behind the Estimator (the live pipeline's and batch's path), its ``_step`` watched."""

    def __init__(self, name: str = "default") -> None:
        self.filter = fusion.create(name)
        self.estimator = Estimator(self.filter)
        self.steps = 0
        self.leaks = 0  # non-finite or zero vectors, or a bad dt, that reached _step
        self.bad_outputs = 0  # estimates that are not a finite unit quaternion
        self.examples: list = []
        f = self.filter
        step = f._step

        def watched(dt, gyr, acc, mag):
            self.steps += 1
            ok = (
                math.isfinite(dt)
                and 0.0 <= dt <= f.params.max_dt
                and bool(np.all(np.isfinite(gyr)))
                and (acc is None or _usable(acc))
                and (mag is None or _usable(mag))
            )
            if not ok:
                self.leaks += 1
                if len(self.examples) < 5:
                    self.examples.append((dt, gyr, acc, mag))
            return step(dt, gyr, acc, mag)

        f._step = watched

    def feed(self, s) -> np.ndarray:
        q = self.estimator.update(s.t, s.gyr, s.acc, s.mag, s.device_q)
        if not (np.all(np.isfinite(q)) and abs(float(q @ q) - 1.0) < 1e-6):
            self.bad_outputs += 1
            if len(self.examples) < 5:
                self.examples.append(("output", q, s))
        return q
