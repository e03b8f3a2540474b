"""File-level fuzzing for ``benchmarks/fuzz.py --files N``: hostile CSV, gzip, HDF5, YAML and recording
files, each read the way the commands read it; counted by outcome with time and memory peaks.

A file must load or end in one :class:`UserError` line naming it (< 600 characters); anything else
is a traceback, a run over :data:`HANG_S` a hang. Memory is the peak of Python and numpy allocations
(tracemalloc) while the file is read. HDF5 files are built structurally (shapes, dtypes, links,
external storage, attributes), not bit-flipped: libhdf5 itself is C, and its crashes on corrupt
bytes are not ahrs-viz's to catch.
"""

from __future__ import annotations

import gzip
import io
import random
import signal
import tempfile
import time
import tracemalloc
import zlib
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
HANG_S = 30.0
MAX_LINE = 600


class Hang(Exception):
    pass


def _alarm(signum, frame):
    raise Hang


def seed_csv(rng: random.Random) -> bytes:
    """A valid plain CSV (every column kind) of 1 to 400 rows."""
    import ahrs_viz.formats.plain_csv as pc

    n = rng.randint(1, 400)
    a = np.random.default_rng(rng.randint(0, 1 << 30))
    table = np.column_stack(
        [np.arange(n) * 0.01, a.normal(size=(n, 9)), np.tile([1.0, 0, 0, 0], (n, 1)), a.random(n) > 0.5]
    )
    buf = io.StringIO()
    buf.write(",".join(pc.REQUIRED + pc.MAG + pc.REF + ("movement",)) + "\n")
    pc.write_rows(buf, table, ["%.6f"] + ["%.7g"] * 9 + ["%.9f"] * 4 + ["%d"])
    return buf.getvalue().encode()


HOSTILE_TOKENS = [
    b"1.7e12",
    b"nan",
    b"inf",
    b"-inf",
    b"1e308",
    b"9" * 400,
    b"",
    b"\xef\xbb\xbf",
    b"\x00",
    b",,,,",
    b"#",
    b"\r",
    b"\n",
    b"t,gx,gy,gz,ax,ay,az",
    b"-0",
    b"0x10",
    b"1_000",
    b"\xff\xfe",
]


def mutate_text(data: bytes, rng: random.Random) -> bytes:
    b = bytearray(data)
    for _ in range(rng.randint(1, 8)):
        op = rng.randrange(7)
        i = rng.randrange(len(b) + 1)
        if op == 0 and b:
            b[min(i, len(b) - 1)] ^= 1 << rng.randrange(8)
        elif op == 1:
            b[i:i] = rng.choice(HOSTILE_TOKENS)
        elif op == 2:
            del b[i : i + rng.randint(1, 50)]
        elif op == 3:
            b = b[:i]
        elif op == 4:
            j = rng.randrange(len(b) + 1)
            b[i:i] = b[j : j + rng.randint(1, 200)] * rng.randint(1, 20)
        elif op == 5:
            b[i:i] = bytes(rng.randrange(256) for _ in range(rng.randint(1, 30)))
        elif op == 6:
            b[i:i] = b"," * rng.randint(1, 5) + b"1"
    return bytes(b)


def case_csv(rng, d: Path) -> Path:
    p = d / "f.csv"
    text = seed_csv(rng)
    if rng.random() < 0.15:  # a millisecond time, a BOM, a row too wide: the cases
        text = rng.choice(
            [text.replace(b"\n0.5", b"\n1.7e12", 1), b"\xef\xbb\xbf" + text, text + b"1,2,3,4,5,6,7,8,9\n"]
        )
    p.write_bytes(mutate_text(text, rng))
    return p


def case_gzip(rng, d: Path) -> Path:
    p = d / "f.csv.gz"
    kind = rng.randrange(4)
    if kind == 0:  # a bomb: one endless line, or endless short lines
        c = zlib.compressobj(9, zlib.DEFLATED, 16 + zlib.MAX_WBITS)
        block = (b"1" if rng.random() < 0.5 else b"0,0,0,0,0,0,-9.8\n") * (1 << 16)
        with open(p, "wb") as f:
            f.write(c.compress(b"t,gx,gy,gz,ax,ay,az\n"))
            for _ in range(rng.choice((64, 1024, 20000))):  # 4 MiB to 1.3 GiB (a bound of 1 GiB)
                f.write(c.compress(block))
            f.write(c.flush())
        return p
    raw = gzip.compress(seed_csv(rng))
    if kind == 1:
        raw = mutate_text(raw, rng)  # damaged compressed bytes
    elif kind == 2:
        raw = raw[: rng.randrange(len(raw))]  # cut off
    else:
        raw = gzip.compress(mutate_text(seed_csv(rng), rng)) * rng.randint(1, 3)  # members
    p.write_bytes(raw)
    return p


def case_hdf5(rng, d: Path) -> Path:
    import h5py

    p = d / "f.hdf5"
    other = d / "other.bin"
    other.write_bytes(b"root:x:0:0:root:/root:/bin/bash\n" * 256)
    n = rng.choice((0, 1, 10, 100))
    with h5py.File(p, "w") as f:
        for k, w in (("imu_gyr", 3), ("imu_acc", 3), ("imu_mag", 3), ("opt_quat", 4), ("movement", None)):
            r = rng.random()
            shape = (n,) if w is None else (n, w)
            if r < 0.6:
                f[k] = np.random.default_rng(rng.randrange(1 << 30)).normal(size=shape)
            elif r < 0.65:
                continue
            elif r < 0.7:
                f.create_group(k)
            elif r < 0.75:
                f.create_dataset(
                    k,
                    shape=(len(other.read_bytes()) // 24, 3),
                    dtype="<f8",
                    external=[(str(other), 0, h5py.h5f.UNLIMITED)],
                )
            elif r < 0.8:
                f[k] = h5py.ExternalLink(str(other), "/x")
            elif r < 0.85:
                f[k] = h5py.SoftLink("/" + k)  # a loop
            elif r < 0.9:
                f.create_dataset(k, shape=(2_000_000_000, 3), dtype="f8", chunks=(4096, 3))
            elif r < 0.95:
                f[k] = np.zeros(rng.choice([(), (n,), (n, 2), (n, 3, 2), (n + 1, w or 1)]))
            else:
                f[k] = np.array([b"text"] * max(n, 1))
        rate = rng.choice([100.0, 0.0, -1.0, float("nan"), 1e300, "fast", [100.0, 200.0], None, np.int8(50)])
        if rate is not None:
            f.attrs["sampling_rate"] = rate
    return p


YAML_SEED = (ROOT / "configs" / "maneuvers").glob("*.yaml")


def case_yaml(rng, d: Path) -> Path:
    p = d / "f.yaml"
    kind = rng.randrange(6)
    if kind == 0:
        text = "a: " + "[" * rng.choice((60, 1000, 20000)) + "]" * 20000
    elif kind == 1:
        text = "".join("  " * i + f"k{i}:\n" for i in range(rng.choice((60, 500))))
    elif kind == 2:
        text = "description: " + "9" * rng.choice((31, 5000, 100000))
    elif kind == 3:
        w = rng.randint(2, 12)
        text = (
            "a0: &a0 ["
            + ",".join(['"lol"'] * w)
            + "]\n"
            + "".join(f"a{i + 1}: &a{i + 1} [" + ",".join([f"*a{i}"] * w) + "]\n" for i in range(rng.randint(2, 12)))
        )
    else:
        seeds = sorted(YAML_SEED)
        text = mutate_text(rng.choice(seeds).read_bytes(), rng).decode("utf-8", "replace") if seeds else "x: 1"
    p.write_text(text, encoding="utf-8", errors="replace")
    return p


def seed_recording(rng) -> bytes:
    from ahrs_viz.formats import recording

    lines = [f"{recording.MAGIC} v{recording.VERSION}", "# protocol: raw", "# start: 2026-01-01T00:00:00+00:00"]
    if rng.random() < 0.3:
        lines.append(
            "# profile_data: "
            + rng.choice(
                ['{"name":"x"}', "[" * 100000 + "]" * 100000, '{"name":' * 5000 + "1" + "}" * 5000, "{" + "x" * 3000000]
            )
        )
    t = 0.0
    for i in range(rng.randint(0, 300)):
        t += 0.01
        lines.append(f"{t:.6f} L $RAW,{i},0,0,0,0,0,-9.8,20,0,40")
    return ("\n".join(lines) + "\n").encode()


def case_recording(rng, d: Path) -> Path:
    p = d / "f.rec"
    p.write_bytes(mutate_text(seed_recording(rng), rng) if rng.random() < 0.7 else seed_recording(rng))
    return p


KINDS = {"csv": case_csv, "gzip": case_gzip, "hdf5": case_hdf5, "yaml": case_yaml, "recording": case_recording}


def read(kind: str, path: Path) -> None:
    if kind == "yaml":
        from ahrs_viz.sim import load_maneuver

        load_maneuver(str(path))
    else:
        from ahrs_viz.formats import load

        load(path)


def fuzz_files(n: int, seed: int) -> dict:
    """Run ``n`` cases per kind; returns per kind: cases, loaded, refused, tracebacks, hangs, long
    lines, peak MiB, slowest s, and the first problems."""
    from ahrs_viz.errors import UserError

    rng = random.Random(seed)
    out = {}
    old = signal.signal(signal.SIGALRM, _alarm)
    try:
        for kind, make in KINDS.items():
            r = {
                "cases": 0,
                "loaded": 0,
                "refused": 0,
                "tracebacks": 0,
                "hangs": 0,
                "bad_lines": 0,
                "peak_mib": 0.0,
                "slowest_s": 0.0,
                "examples": [],
            }
            for _ in range(n):
                with tempfile.TemporaryDirectory() as tmp:
                    path = make(rng, Path(tmp))
                    tracemalloc.start()
                    t0 = time.perf_counter()
                    signal.setitimer(signal.ITIMER_REAL, HANG_S)
                    try:
                        read(kind, path)
                        r["loaded"] += 1
                    except UserError as e:
                        msg = str(e)
                        r["refused"] += 1
                        if "\n" in msg or len(msg) > MAX_LINE or str(path) not in msg:
                            r["bad_lines"] += 1
                            r["examples"].append(f"{kind}: not one bounded line naming the file: {msg[:200]!r}")
                    except Hang:
                        r["hangs"] += 1
                        r["examples"].append(f"{kind}: over {HANG_S:g} s")
                    except BaseException as e:  # noqa: BLE001 (what the fuzz counts)
                        r["tracebacks"] += 1
                        r["examples"].append(f"{kind}: {type(e).__name__}: {str(e)[:200]}")
                    finally:
                        signal.setitimer(signal.ITIMER_REAL, 0)
                        dt = time.perf_counter() - t0
                        peak = tracemalloc.get_traced_memory()[1] / 2**20
                        tracemalloc.stop()
                    r["cases"] += 1
                    r["peak_mib"] = max(r["peak_mib"], peak)
                    r["slowest_s"] = max(r["slowest_s"], dt)
            out[kind] = r
    finally:
        signal.signal(signal.SIGALRM, old)
    return out
