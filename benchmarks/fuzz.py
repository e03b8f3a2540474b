"""Fuzz the line decoders with mutated real lines and count what happens, up to the filter.

    python benchmarks/fuzz.py [--lines 1000000] [--seed 0] [--filter all|NAME,NAME] [--files 100]

``--files N`` also fuzzes whole files, N of each kind (plain CSV, gzip, BROAD HDF5, YAML,
recordings; benchmarks/fuzz_files.py): each must load or end in one line naming it; printed per
kind: tracebacks, hangs, lines that are not one bounded line, the peak memory and the slowest read.
``--lines 0`` runs the files alone.

The real lines are what each protocol's encoder writes (every output mode of the MinIMU-9 sketch,
the Razor firmware and the raw protocol) for the simulator's airshow, the shipped recording and two
BROAD trials (tests/fuzz_lines.py). A third of them go through as they are, the rest mutated (bit
flips, random bytes, cuts, splices, nan/inf/ovf, overflowing digits, dropped or doubled fields,
swapped prefixes); they are framed as the serial source frames them (CR/LF, 1024-byte cut) and fed
to the device (decoder + calibration stage), whose samples go through the Estimator into every
registered filter (``--filter``), each with its step watched. NMEA sentences (the GPS) are fuzzed the same way. Prints, per protocol: lines,
accepted, rejected by reason, samples with a non-finite value, and the invariants: exceptions that
escaped, rejected lines without a reason, "decoder error" reasons (a bug caught by the safety net),
malformed samples, non-finite values that reached the filter's step, non-unit or NaN estimates.
Exits non-zero when an invariant is broken.
"""

from __future__ import annotations

import argparse
import collections
import os
import platform
import random
import sys
import time
import traceback
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))  # fuzz_lines: the real lines and the mutator the tests use

from fuzz_lines import CONFIGS, NMEA, Boundary, Mutator, finite_sample_problems, profile_for, streams  # noqa: E402

from ahrs_viz.sensors.device import Device  # noqa: E402
from ahrs_viz.sensors.gps import NmeaDecoder  # noqa: E402
from ahrs_viz.sources.serial import LineFramer  # noqa: E402


def machine() -> str:
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return (
        f"{platform.platform()}; {platform.processor() or platform.machine()}; {os.cpu_count()} CPUs; "
        f"load average {load:.2f}; Python {platform.python_version()}; numpy {np.__version__}"
    )


class Problems(collections.Counter):
    """Counts of each kind of problem, with the first few examples of each."""

    def __init__(self) -> None:
        super().__init__()
        self.examples: list[str] = []

    def add(self, kind: str, text: str) -> None:
        self[kind] += 1
        if self[kind] <= 3:
            self.examples.append(text)


def mutated(lines, i, rng, mut) -> bytes:
    """Line ``i`` of the real lines: as it is a third of the time, else mutated."""
    line = lines[i % len(lines)]
    return mut.mutate(line, lines[rng.randrange(len(lines))]) if rng.random() < 2 / 3 else line


def fuzz_protocol(config, lines, n, rng, filter_names, problems):
    name, protocol, prof, _ = config
    dev = Device(protocol, profile_for(prof))
    boundaries = [Boundary(f) for f in filter_names]  # each sample into every filter, each behind an Estimator
    mut = Mutator(rng)
    framer = LineFramer()
    fed = nonfinite = samples = k = 0
    while fed < n:
        chunk = [mutated(lines, k + j, rng, mut) for j in range(256)]
        k += 256
        for line in framer.feed(b"\r\n".join(chunk) + b"\r\n"):
            fed += 1
            try:
                r = dev.feed(line, fed * 0.01)
                if r.bad is not None and not r.bad:
                    problems.add("no_reason", f"{name}: a rejection without a reason for {line[:80]!r}")
                if r.sample is None:
                    continue
                samples += 1
                s = r.sample
                wrong = finite_sample_problems(s)
                if wrong:
                    problems.add("malformed", f"{name}: malformed sample {wrong} from {line[:80]!r}")
                if any(v is not None and not np.all(np.isfinite(v)) for v in (s.gyr, s.acc, s.mag)):
                    nonfinite += 1
                for b in boundaries:
                    b.feed(s)
            except Exception:
                problems.add("escaped", f"{name}: exception escaped for {line[:80]!r}:\n{traceback.format_exc()}")
    d = dev.decoder
    problems["uncounted"] += d.bad - sum(d.reasons.values())
    problems["unseen"] += fed - d.lines
    for b in boundaries:
        problems["leaks"] += b.leaks
        problems["bad_outputs"] += b.bad_outputs
        for ex in b.examples[:2]:
            problems.examples.append(f"{name}: {b.filter.name}: reached _step: {ex}")
    for r, c in d.reasons.items():
        if r.startswith("decoder error"):
            problems.add("bugs", f"{name}: {c} x {r}")
    return {
        "name": name,
        "lines": d.lines,
        "accepted": d.lines - d.bad,
        "bad": d.bad,
        "reasons": d.reasons,
        "samples": samples,
        "nonfinite_samples": nonfinite,
        "steps": boundaries[0].steps,
        "all_steps": sum(b.steps for b in boundaries),
    }


def fuzz_nmea(n, rng, problems):
    dec = NmeaDecoder()
    mut = Mutator(rng)
    for i in range(n):
        line = mutated(NMEA, i, rng, mut)
        try:
            fix = dec.feed(line, i * 0.1)
        except Exception:
            problems.add("escaped", f"nmea: exception escaped for {line!r}:\n{traceback.format_exc()}")
            continue
        values = () if fix is None else (fix.lat_deg, fix.lon_deg, fix.alt_m, fix.speed_mps, fix.course_deg, fix.hdop)
        if any(v is not None and not np.isfinite(v) for v in values):
            problems.add("gps_nonfinite", f"nmea: non-finite value in a fix from {line!r}: {fix}")
    problems["uncounted"] += dec.bad - sum(dec.reasons.values())
    for r, c in dec.reasons.items():
        if r.startswith("decoder error"):
            problems.add("bugs", f"nmea: {c} x {r}")
    return {"lines": dec.lines, "bad": dec.bad, "fixes": dec.fixes, "reasons": dec.reasons}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lines", type=int, default=1_000_000, help="device lines in all (default 1000000)")
    ap.add_argument("--nmea", type=int, default=100_000, help="NMEA lines (default 100000)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--filter",
        default="all",
        help="the filter(s) behind the estimator, comma-separated (default: all: every registered one)",
    )
    ap.add_argument("--seconds", type=float, default=20.0, help="seconds of each motion encoded (default 20)")
    ap.add_argument("--files", type=int, default=0, help="hostile files of each kind (default 0: none)")
    args = ap.parse_args()
    print(f"machine: {machine()}")
    bad_files = fuzz_files_report(args.files, args.seed) if args.files > 0 else 0
    if args.lines <= 0:
        return 1 if bad_files else 0
    t0 = time.perf_counter()
    real = streams(args.seconds, args.seed)
    print(
        f"real lines: {sum(map(len, real.values()))} from {len(CONFIGS)} encoder configurations "
        f"({time.perf_counter() - t0:.1f} s to encode)"
    )
    from ahrs_viz import fusion

    filters = sorted(fusion.FILTERS) if args.filter == "all" else [fusion.resolve(f) for f in args.filter.split(",")]
    rng = random.Random(args.seed)
    per = args.lines // len(CONFIGS)
    problems = Problems()
    results = []
    t0 = time.perf_counter()
    print(
        f"\n{'configuration':<15} {'lines':>8} {'accepted':>9} {'rejected':>9} {'samples':>8} {'with nan':>9} "
        f"{'reasons':>8} {'steps':>8} {'lines/s':>8}"
    )  # steps: of each filter
    for config in CONFIGS:
        t1 = time.perf_counter()
        r = fuzz_protocol(config, real[config[0]], per, rng, filters, problems)
        dt = time.perf_counter() - t1
        results.append(r)
        print(
            f"{r['name']:<15} {r['lines']:>8} {r['accepted']:>9} {r['bad']:>9} {r['samples']:>8} "
            f"{r['nonfinite_samples']:>9} {len(r['reasons']):>8} {r['steps']:>8} {r['lines'] / dt:>8.0f}"
        )
    nmea = fuzz_nmea(args.nmea, rng, problems)
    total = time.perf_counter() - t0
    print(
        f"{'nmea (gps)':<15} {nmea['lines']:>8} {nmea['lines'] - nmea['bad']:>9} {nmea['bad']:>9} "
        f"{nmea['fixes']:>8} {'':>9} {len(nmea['reasons']):>8}"
    )
    lines = sum(r["lines"] for r in results)
    print(f"\n{lines} device lines + {nmea['lines']} NMEA lines in {total:.1f} s")

    print("\nrejection reasons (all protocols, most common first):")
    reasons = collections.Counter()
    for r in results:
        reasons.update({f"{r['name'].split('-')[0].split('+')[0]}: {k}": v for k, v in r["reasons"].items()})
    for k, v in reasons.most_common(25):
        print(f"  {v:>8}  {k}")
    if len(reasons) > 25:
        print(f"  ... {len(reasons) - 25} more")

    labels = {
        "escaped": "exceptions that escaped a decoder or the estimator",
        "uncounted": "rejected lines not counted under a reason",
        "no_reason": "rejections without a reason text",
        "unseen": "lines the framer gave that the decoder did not count",
        "bugs": "'decoder error' reasons (a bug caught by the safety net)",
        "malformed": "malformed samples (time not finite, bad shapes, a non-unit device attitude)",
        "gps_nonfinite": "non-finite numbers in a GPS fix",
        "leaks": "non-finite or zero inputs (or a bad dt) that reached a filter's step",
        "bad_outputs": "estimates that are not a finite unit quaternion",
    }
    print(f"\ninvariants ({sum(r['all_steps'] for r in results)} filter steps, filters {', '.join(filters)}):")
    for k, text in labels.items():
        print(f"  {problems[k]:>8}  {text}")
    if problems.examples:
        print("\nfirst problems:")
        for line in problems.examples[:20]:
            print("  " + line)
    return 1 if any(problems.values()) or bad_files else 0


def fuzz_files_report(n: int, seed: int) -> int:
    """Print the file fuzzing's table; returns the number of broken invariants."""
    import resource

    from fuzz_files import HANG_S, fuzz_files

    t0 = time.perf_counter()
    res = fuzz_files(n, seed)
    print(f"\nfiles ({n} of each kind, {time.perf_counter() - t0:.1f} s; a hang is over {HANG_S:g} s):")
    print(
        f"{'kind':<10} {'cases':>6} {'loaded':>7} {'refused':>8} {'tracebacks':>11} {'hangs':>6} "
        f"{'not 1 line':>11} {'peak MiB':>9} {'slowest s':>10}"
    )
    for kind, r in res.items():
        print(
            f"{kind:<10} {r['cases']:>6} {r['loaded']:>7} {r['refused']:>8} {r['tracebacks']:>11} {r['hangs']:>6} "
            f"{r['bad_lines']:>11} {r['peak_mib']:>9.1f} {r['slowest_s']:>10.2f}"
        )
    print(f"process peak RSS: {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")
    examples = [e for r in res.values() for e in r["examples"]]
    for e in examples[:20]:
        print("  " + e)
    return sum(r["tracebacks"] + r["hangs"] + r["bad_lines"] for r in res.values())


if __name__ == "__main__":
    raise SystemExit(main())
