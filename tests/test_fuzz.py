"""The decoders fuzzed with mutated real lines (hypothesis; benchmarks/fuzz.py runs a million): no
exception escapes, every rejected line is counted under a reason, a sample is well formed, and
nothing non-finite reaches a filter's arithmetic behind the Estimator."""

import functools
import math
import random

import numpy as np
import pytest
from fuzz_lines import CONFIGS, NMEA, Boundary, Mutator, finite_sample_problems, nmea_checksum, profile_for, streams
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ahrs_viz.sensors.device import Device
from ahrs_viz.sensors.gps import NmeaDecoder
from ahrs_viz.sensors.protocols import decoder_for
from ahrs_viz.sensors.protocols.base import MAX_REASONS, BoundedCounter, parse_numbers
from ahrs_viz.sources.serial import MAX_LINE, LineFramer


@functools.lru_cache(maxsize=1)
def real_lines():
    return streams(seconds=3.0)


def run_stream(config, lines):
    """The lines framed as the serial source frames them, through the device and a watched filter."""
    name, protocol, prof, _ = config
    dev = Device(protocol, profile_for(prof))
    boundary = Boundary("default")
    framed = LineFramer().feed(b"\r\n".join(lines) + b"\r\n")
    for i, line in enumerate(framed):
        r = dev.feed(line, 0.01 * i)  # must not raise
        assert r.bad is None or (isinstance(r.bad, str) and r.bad), r
        assert not (r.bad and r.sample is not None)
        if r.sample is not None:
            assert not finite_sample_problems(r.sample), (line, r.sample)
            boundary.feed(r.sample)
    d = dev.decoder
    assert d.lines == len(framed) and d.bad == sum(d.reasons.values())
    assert not [k for k in d.reasons if k.startswith("decoder error")], dict(d.reasons)
    assert boundary.leaks == 0, boundary.examples
    assert boundary.bad_outputs == 0
    return dev, boundary


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(
    config=st.sampled_from(CONFIGS),
    start=st.integers(0, 10_000),
    n=st.integers(1, 120),
    seed=st.integers(0, 2**32 - 1),
    rate=st.floats(0.0, 1.0),
)
def test_mutated_real_lines_are_decoded_or_counted_and_never_leak_nan_into_a_filter(config, start, n, seed, rate):
    lines = real_lines()[config[0]]
    rng = random.Random(seed)
    mut = Mutator(rng)
    chosen = [lines[(start + i) % len(lines)] for i in range(n)]
    chosen = [mut.mutate(x, lines[rng.randrange(len(lines))]) if rng.random() < rate else x for x in chosen]
    run_stream(config, chosen)


@pytest.mark.parametrize("config", CONFIGS, ids=[c[0] for c in CONFIGS])
def test_the_real_lines_themselves_decode_without_a_rejection(config):
    dev, boundary = run_stream(config, real_lines()[config[0]])
    assert dev.decoder.bad == 0 and dev.decoder.samples > 100
    if config[0] not in ("pololu-ang", "razor-ypr"):  # (attitude-only lines never reach a filter)
        assert boundary.steps > 100


@settings(max_examples=200, deadline=None)
@given(base=st.sampled_from(NMEA), seed=st.integers(0, 2**32 - 1), fix_sum=st.booleans())
def test_mutated_nmea_sentences_are_counted_and_fixes_are_finite(base, seed, fix_sum):
    dec = NmeaDecoder()
    line = Mutator(random.Random(seed)).mutate(base, NMEA[seed % len(NMEA)])
    fix = dec.feed(nmea_checksum(line) if fix_sum else line, 1.0)
    assert dec.bad == sum(dec.reasons.values()) and dec.bad + dec.fixes + dec.no_fix + dec.ignored == dec.lines
    assert not [k for k in dec.reasons if k.startswith("decoder error")]
    if fix is not None:
        for v in (fix.lat_deg, fix.lon_deg, fix.alt_m, fix.speed_mps, fix.course_deg, fix.hdop):
            assert v is None or math.isfinite(v)


def test_numbers_a_device_cannot_print_are_nan_never_inf():
    got = parse_numbers([b"inf", b"-inf", b"ovf", b"1e309", b"99999999999999999999", b"1e12", b"-4294967295"])
    assert all(math.isnan(x) for x in got[:5]) and got[5:] == [1e12, -4294967295.0]
    d = decoder_for("raw")
    r = d.feed(b"$RAW,10,inf,0,0,0,0,-9.8,20,0,1e300", 0.0)
    assert r.bad is None and d.nan_lines == 1 and np.isnan(r.sample.gyr[0]) and np.isnan(r.sample.mag[2])


def test_a_stream_of_distinct_garbage_cannot_grow_the_reason_counters():
    decoders = [decoder_for(p) for p in ("pololu", "razor", "raw")]
    gps = NmeaDecoder()
    for i in range(5000):
        for d in decoders:
            d.feed(b"$RAW,%d" % i + b",1" * (i % 40), 0.0)  # reasons that quote a count
            d.feed(b"accel x,y,z %d=1" % i, 0.0)  # a Razor note keyed by the line's text
        gps.feed(b"$GPGGA,1%05d,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47" % i)
    for c in [d.reasons for d in decoders] + [d.notes for d in decoders] + [gps.reasons]:
        assert len(c) <= MAX_REASONS + 1
    assert sum(decoders[2].reasons.values()) == decoders[2].bad  # nothing lost from the totals
    assert gps.bad == sum(gps.reasons.values())
    c = BoundedCounter()
    c.update(str(i) for i in range(200))
    assert len(c) == MAX_REASONS + 1 and sum(c.values()) == 200


def test_framing_a_flood_without_newlines_holds_at_most_one_line():
    f = LineFramer()
    out = 0
    for _ in range(2000):  # 2 MB
        out += len(f.feed(b"x" * 1000))
        assert len(f.buf) < MAX_LINE
    assert out == 2_000_000 // MAX_LINE and f.cut == out
