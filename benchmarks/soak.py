"""A long live session, accelerated: RSS, threads and open files over (simulated) time.

A fake device (a pseudo-terminal, in a child process) plays the simulator's airshow in the raw
protocol (MinIMU-9 v5 counts) at ``--rate`` lines per simulated second, its clock running
``--speedup`` times faster than the wall clock. This process reads it as it would a real board:
``SerialSource`` (the recording streaming to a temporary file, on the same accelerated clock), the
pipeline with the default filter, the dashboard (pose feed, instruments and plots at their normal
wall-clock rates) and ``--clients`` websocket clients in a second child process. So 24 simulated
hours at 100 Hz put 8.64 million lines through the real path.

Every ``--every`` simulated minutes it prints: simulated and wall time, samples fused and their
share of the lines sent (below 100 %: this process does not keep up), samples the reader dropped
(the pipeline behind the reader), RSS, threads, open files, the recording's size. At the end: the growth of each after the warm-up (the
first tenth of the run) and the RSS slope, and a verdict. ``--check`` makes a growing figure
exit non-zero (for CI or another benchmark).

    python benchmarks/soak.py [--hours 24] [--speedup 50] [--rate 100] [--clients 1] [--every 60]

At --speedup 50 a simulated day takes 29 minutes. The highest speedup this process keeps up with
shows as dropped samples: lower it until they stay 0.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))  # viser_wire: the bare websocket client

RSS_TOLERANCE_MB = 10.0  # growth after warm-up that still counts as flat (allocator noise)


class Clock:
    """A monotonic clock running ``speedup`` times faster than the wall clock."""

    def __init__(self, speedup: float) -> None:
        self.speedup = float(speedup)
        self.t0 = time.monotonic()

    def __call__(self) -> float:
        return self.t0 + (time.monotonic() - self.t0) * self.speedup


def device_process(link: str, rate: float, speedup: float, ready, stop) -> None:
    """The fake board: the airshow looped, raw protocol, on an accelerated clock."""
    from ahrs_viz.sensors import profiles
    from ahrs_viz.sensors.protocols import ENCODERS
    from ahrs_viz.sim import simulate
    from ahrs_viz.sources.fake_device import FakeDevice

    data = simulate("airshow", seconds=120.0, rate=rate, seed=1)
    field = float(np.nanmedian(np.linalg.norm(data.mag, axis=1)))
    encoder = ENCODERS["raw"](profiles.shipped_profile("minimu9-v5"), field_ut=field)
    fake = FakeDevice(encoder, data, link, rate=rate, clock=Clock(speedup))
    fake.start()
    ready.set()
    stop.wait()
    fake.stop()


def clients_process(url: str, n: int, stop, out) -> None:
    from viser_wire import WireClient

    clients = [WireClient(url) for _ in range(n)]
    for c in clients:
        c.__enter__()
    t0 = time.monotonic()
    stop.wait()
    seconds = time.monotonic() - t0
    out.put([c.updates / seconds for c in clients])
    for c in clients:
        c.__exit__(None, None, None)


def rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def open_files() -> int:
    return len(os.listdir("/proc/self/fd"))


def threads() -> int:
    return len(os.listdir("/proc/self/task"))  # every OS thread: Python's, viser's, numba's


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    load = " ".join(f"{x:.1f}" for x in os.getloadavg())
    return (
        f"{platform.node()}: {cpu}, {os.cpu_count()} CPUs, {platform.system()} {platform.release()}, "
        f"Python {platform.python_version()}; load average {load}"
    )


def soak(
    hours: float = 24.0,
    speedup: float = 50.0,
    rate: float = 100.0,
    clients: int = 1,
    every_min: float = 60.0,
    out=print,
) -> dict:
    """Run the session; returns the rows and the verdict (also printed through ``out``)."""
    import logging

    logging.getLogger("viser").setLevel(logging.WARNING)
    from ahrs_viz.commands.serve import freeze_startup_objects
    from ahrs_viz.dashboard.app import Dashboard
    from ahrs_viz.pipeline import Pipeline
    from ahrs_viz.sources.serial import SerialSource

    ctx = mp.get_context("spawn")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        link = str(Path(tmp) / "tty")
        ready, stop = ctx.Event(), ctx.Event()
        dev = ctx.Process(target=device_process, args=(link, rate, speedup, ready, stop), daemon=True)
        dev.start()
        if not ready.wait(120):
            raise RuntimeError("the fake device did not start")
        clock = Clock(speedup)
        rec = Path(tmp) / "soak.rec"
        source = SerialSource(link, "raw", record=rec, clock=clock)
        pipeline = Pipeline(source, "default")
        dash = Dashboard(pipeline, host="127.0.0.1", port=0)
        freeze_startup_objects()  # as 'ahrs-viz live' does before it starts
        pipeline.start()
        dash.start()
        cl = q = None
        if clients:
            q = ctx.Queue()
            cl = ctx.Process(target=clients_process, args=(dash.url, clients, stop, q), daemon=True)
            cl.start()
        out(
            f"{'simulated':>10} {'wall':>8} {'samples':>10} {'kept':>6} {'dropped':>8} {'RSS MB':>8} "
            f"{'threads':>8} {'files':>6} {'rec MB':>8}"
        )
        while pipeline.latest().samples == 0 and time.monotonic() - clock.t0 < 60:
            time.sleep(0.05)  # the reader has found the device and the first lines are fused
        t_wall0 = time.monotonic()
        sim0 = clock()
        samples0 = pipeline.latest().samples
        next_report = 0.0
        end = hours * 3600.0
        try:
            while True:
                sim = clock() - sim0
                if sim >= next_report:
                    st = source.status()
                    row = {
                        "sim_h": sim / 3600.0,
                        "wall_s": time.monotonic() - t_wall0,
                        "samples": pipeline.latest().samples - samples0,
                        "dropped": st.get("dropped", 0),
                        "rss": rss_mb(),
                        "threads": threads(),
                        "files": open_files(),
                        "rec_mb": rec.stat().st_size / 1e6 if rec.exists() else 0.0,
                    }
                    rows.append(row)
                    kept = min(1.0, row["samples"] / (sim * rate)) if sim > 1.0 else 1.0
                    out(
                        f"{row['sim_h']:>9.2f}h {row['wall_s']:>7.0f}s {row['samples']:>10d} {kept:>6.1%} "
                        f"{row['dropped']:>8} {row['rss']:>8.1f} {row['threads']:>8d} {row['files']:>6d} {row['rec_mb']:>8.1f}"
                    )
                    next_report += every_min * 60.0
                if sim >= end:
                    break
                time.sleep(min(1.0, max(0.05, (min(next_report, end) - sim) / speedup)))
        finally:
            stop.set()
            rates = q.get(timeout=30) if q is not None else []
            dash.stop()
            pipeline.stop()
            dev.join(10)
            if cl is not None:
                cl.join(10)
    return verdict(rows, rates, out)


def verdict(rows: list[dict], rates, out=print) -> dict:
    warm = max(2, len(rows) // 10)
    after = rows[warm:] or rows[-1:]
    base = rows[warm - 1] if len(rows) > 1 else rows[0]
    rss = np.array([r["rss"] for r in after])
    h = np.array([r["sim_h"] for r in after])
    slope = float(np.polyfit(h, rss, 1)[0]) if len(after) >= 3 and np.ptp(h) > 0 else 0.0
    growth = {k: max(r[k] for r in after) - base[k] for k in ("rss", "threads", "files")}
    flat = growth["rss"] <= RSS_TOLERANCE_MB and growth["threads"] <= 0 and growth["files"] <= 0
    out(
        f"after the warm-up ({base['sim_h']:.1f} h simulated): RSS {base['rss']:.1f} -> max {base['rss'] + growth['rss']:.1f} MB "
        f"(growth {growth['rss']:+.1f} MB, slope {slope:+.2f} MB per simulated hour), threads {growth['threads']:+d}, "
        f"open files {growth['files']:+d}"
    )
    if rates:
        out(f"pose updates per client: {np.mean(rates):.1f}/s (min {min(rates):.1f})")
    out("verdict: " + ("flat (bounded: no growth after warm-up)" if flat else "GROWING"))
    return {"rows": rows, "growth": growth, "slope_mb_per_h": slope, "flat": flat, "client_rates": rates}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--hours", type=float, default=24.0, help="simulated hours (default 24)")
    ap.add_argument("--speedup", type=float, default=50.0, help="simulated seconds per wall second (default 50)")
    ap.add_argument("--rate", type=float, default=100.0, help="lines per simulated second (default 100)")
    ap.add_argument("--clients", type=int, default=1, help="websocket clients watching the dashboard (default 1)")
    ap.add_argument("--every", type=float, default=60.0, help="report every this many simulated minutes (default 60)")
    ap.add_argument("--check", action="store_true", help="exit 1 when RSS, threads or open files grow")
    args = ap.parse_args(argv)
    print(f"machine: {machine()}")
    print(
        f"soak: {args.hours:g} h simulated at {args.rate:g} Hz, {args.speedup:g}x real time "
        f"({args.hours * 3600 / args.speedup / 60:.1f} min), raw protocol over a pty, recording, default filter, "
        f"dashboard, {args.clients} client(s)",
        flush=True,
    )
    result = soak(args.hours, args.speedup, args.rate, args.clients, args.every, out=lambda s: print(s, flush=True))
    return 1 if args.check and not result["flat"] else 0


if __name__ == "__main__":
    sys.exit(main())
