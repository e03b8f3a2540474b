"""Dashboard throughput, latency and CPU: a 100 Hz live-like source, 0, 1 and 5 websocket clients.

The source makes one ``$RAW`` line every 10 ms in real time and decodes it with the raw protocol,
as a serial source does; the moment each line "arrives" is noted. Figures, per configuration:

- updates/s: 3D pose updates (viser SetOrientationMessage of the body) that reached each client,
  per second (mean and the slowest client); the pose follows the samples at up to 60 Hz
  (dashboard/pose.py), the instruments refresh at 30 Hz;
- latency: from a line's arrival to the dashboard queueing the pose that shows it (p50/p99), for
  every pose pushed;
- CPU: the server process (source, pipeline, dashboard, viser) in % of one core. The clients run
  in another process, so their decoding is not counted.

Peers in the same run: the pipeline alone (no dashboard) and the dashboard with no client.

    python benchmarks/dashboard.py [--seconds 10]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import platform
import sys
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))  # viser_wire: the bare websocket client the tests use

RATE = 100.0


class RawLineSource:
    """$RAW lines at RATE Hz in real time, decoded as a serial source would; notes arrivals."""

    kind = "serial"

    def __init__(self) -> None:
        from ahrs_viz.sensors.protocols import decoder_for

        self.decoder = decoder_for("raw")
        self.arrival: dict[float, float] = {}
        self.n = 0

    def samples(self, stop: threading.Event):
        t0 = time.monotonic()
        i = 0
        while not stop.is_set():
            due = t0 + i / RATE
            delay = due - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            t = i / RATE
            a = 0.6 * np.sin(0.5 * t)  # a slow roll and yaw swing, so every refresh has a new pose
            line = (
                f"$RAW,{t * 1000:.0f},{0.3 * np.cos(0.5 * t):.5f},0.0,{0.2:.5f},"
                f"0.0,{9.81 * np.sin(a):.4f},{-9.81 * np.cos(a):.4f},20.0,0.0,40.0"
            ).encode()
            arrived = time.monotonic()
            res = self.decoder.feed(line, arrived)
            if res.sample is not None:
                self.arrival[res.sample.t] = arrived
                self.n += 1
                yield res.sample
            i += 1

    def status(self) -> dict:
        return {"kind": self.kind, "name": "benchmark", "protocol": "raw", "samples": self.n}

    def close(self) -> None:
        pass


def clients_process(url: str, n: int, seconds: float, out) -> None:
    from viser_wire import WireClient

    clients = [WireClient(url) for _ in range(n)]
    for c in clients:
        c.__enter__()
    time.sleep(1.0)  # connected and past the initial scene
    start = [c.updates for c in clients]
    time.sleep(seconds)
    rates = [(c.updates - s) / seconds for c, s in zip(clients, start, strict=True)]
    for c in clients:
        c.__exit__(None, None, None)
    out.put(rates)


def cpu_seconds() -> float:
    t = os.times()
    return t.user + t.system


def run(n_clients: int | None, seconds: float) -> dict:
    """n_clients None: the pipeline alone; otherwise the dashboard with that many clients."""
    from ahrs_viz.dashboard.app import Dashboard
    from ahrs_viz.pipeline import Pipeline

    src = RawLineSource()
    p = Pipeline(src, "default").start()
    dash = None
    latencies: list[float] = []
    if n_clients is not None:
        dash = Dashboard(p, host="127.0.0.1", port=0)

        def pushed(s, queued):
            if s is not None and s.t in src.arrival:
                latencies.append(queued - src.arrival[s.t])

        dash.pose.on_push = pushed
        dash.start()
    proc = q = None
    if n_clients:
        q = mp.get_context("spawn").Queue()
        proc = mp.get_context("spawn").Process(target=clients_process, args=(dash.url, n_clients, seconds, q))
        proc.start()
        time.sleep(2.5)  # the client process starts, connects, settles
    latencies.clear()
    c0, w0 = cpu_seconds(), time.monotonic()
    if proc is not None:
        rates = q.get(timeout=seconds + 60)
        proc.join(10)
    else:
        time.sleep(seconds)
        rates = []
    cpu = (cpu_seconds() - c0) / (time.monotonic() - w0) * 100.0
    if dash is not None:
        dash.stop()
    p.stop()
    lat = np.array(latencies) * 1000.0
    return {"rates": rates, "cpu": cpu, "lat": lat}


def machine() -> str:
    cpu = platform.processor() or ""
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    import viser

    load = "load average {:.1f} {:.1f} {:.1f}".format(*os.getloadavg()) if hasattr(os, "getloadavg") else ""
    return (
        f"{platform.node()}: {cpu}, {os.cpu_count()} CPUs, {platform.system()} {platform.release()}, "
        f"Python {platform.python_version()}, viser {viser.__version__}; {load}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="measuring time per configuration")
    args = ap.parse_args()
    import logging

    logging.getLogger("viser").setLevel(logging.WARNING)
    print(f"machine: {machine()}")
    from ahrs_viz import fusion
    from ahrs_viz.dashboard.app import REFRESH_HZ
    from ahrs_viz.dashboard.pose import POSE_HZ

    print(
        f"input: $RAW lines at {RATE:.0f} Hz; filter {fusion.resolve('default')}; pose up to {POSE_HZ:.0f} Hz, "
        f"instruments {REFRESH_HZ:.0f} Hz; {args.seconds:.0f} s per row\n"
    )
    print(f"{'configuration':28s} {'updates/s per client':>22s} {'latency p50/p99 (ms)':>22s} {'CPU (% core)':>13s}")
    for label, n in (
        ("pipeline only", None),
        ("dashboard, 0 clients", 0),
        ("dashboard, 1 client", 1),
        ("dashboard, 5 clients", 5),
    ):
        r = run(n, args.seconds)
        if r["rates"]:
            rates = f"{np.mean(r['rates']):.1f} (min {min(r['rates']):.1f})"
        else:
            rates = "—"
        lat = f"{np.percentile(r['lat'], 50):.1f} / {np.percentile(r['lat'], 99):.1f}" if len(r["lat"]) else "—"
        print(f"{label:28s} {rates:>22s} {lat:>22s} {r['cpu']:>13.1f}", flush=True)


if __name__ == "__main__":
    main()
