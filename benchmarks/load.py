"""Ten browsers at once: the updates each receives per second at 100 Hz input, and what vanished tabs leave.

    python benchmarks/load.py [--seconds 10] [--clients 10]

The source replays the simulator's airshow at 100 Hz in real time through the pipeline (default
filter) to the dashboard (30 Hz refresh). The websocket clients (tests/viser_wire.py, what a browser
tab receives) run in another process, so their decoding does not compete with the server's CPU
accounting; on a 2-core machine they still compete for the cores. Printed per configuration (1 client,
the peer, and N): updates/s per client (min, mean), the dashboard's refreshes/s, server CPU in % of
one core. Then the clients vanish, half by a cut TCP connection and half by a proper close, three
times over: the server's clients, threads (besides viser's callback pool, bounded at 32 workers, whose size
is printed) and open files after a warm-up round and after the clients vanished.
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

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))  # viser_wire: the bare websocket client the tests use


def machine() -> str:
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return (
        f"{platform.platform()}; {platform.processor() or platform.machine()}; {os.cpu_count()} CPUs; "
        f"load average {load:.2f}; Python {platform.python_version()}"
    )


def vanish(clients) -> None:
    for i, c in enumerate(clients):
        c.drop() if i % 2 == 0 else c.__exit__(None, None, None)


def clients_process(url: str, n: int, seconds: float, out, go, drop_rounds: int) -> None:
    from viser_wire import WireClient

    vanish([WireClient(url).__enter__() for _ in range(n)])  # warm-up: viser's pools grow to their size
    out.put("warm")
    go.wait(60)
    clients = [WireClient(url).__enter__() for _ in range(n)]
    time.sleep(1.0)  # past the initial scene
    start = [c.updates for c in clients]
    time.sleep(seconds)
    out.put([(c.updates - s) / seconds for c, s in zip(clients, start, strict=True)])
    vanish(clients)
    for _ in range(drop_rounds - 1):  # classes come and go: connect, vanish
        clients = [WireClient(url).__enter__() for _ in range(n)]
        time.sleep(1.0)
        vanish(clients)
    out.put("done")


def cpu_seconds() -> float:
    t = os.times()
    return t.user + t.system


def open_fds() -> int:
    return len(os.listdir("/proc/self/fd"))


def pool_threads() -> int:
    """viser's callback pool: it grows as callbacks overlap, up to its bound (32), and stays."""
    return sum(t.name.startswith("ThreadPoolExecutor") for t in threading.enumerate())


def own_threads() -> int:
    return threading.active_count() - pool_threads()


def run(n: int, seconds: float, drop_rounds: int) -> dict:
    from ahrs_viz.dashboard.app import Dashboard
    from ahrs_viz.pipeline import Pipeline
    from ahrs_viz.sim import simulate
    from ahrs_viz.sources.replay import ReplaySource

    data = simulate("airshow", 120.0, 100.0, seed=1)
    p = Pipeline(ReplaySource(data), "default").start()
    dash = Dashboard(p, host="127.0.0.1", port=0).start()
    ctx = mp.get_context("spawn")
    q, go = ctx.Queue(), ctx.Event()
    proc = ctx.Process(target=clients_process, args=(dash.url, n, seconds, q, go, drop_rounds))
    proc.start()
    assert q.get(timeout=120) == "warm"
    deadline = time.monotonic() + 20
    while len(dash.server.get_clients()) and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(2.0)
    before = (len(dash.server.get_clients()), own_threads(), open_fds())
    go.set()
    deadline = time.monotonic() + 60
    while len(dash.server.get_clients()) < n and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(1.0)
    c0, w0, u0 = cpu_seconds(), time.monotonic(), dash.updates
    rates = q.get(timeout=seconds + 60)
    wall = time.monotonic() - w0
    cpu = (cpu_seconds() - c0) / wall * 100.0
    refresh = (dash.updates - u0) / wall
    q.get(timeout=120)
    proc.join(30)
    proc.close()  # its sentinel is a file handle of ours
    deadline = time.monotonic() + 20
    while len(dash.server.get_clients()) and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(2.0)  # viser's per-client tasks wind down
    after = (len(dash.server.get_clients()), own_threads(), open_fds())
    pool = pool_threads()
    if after[2] > before[2]:
        print("  open files left:", sorted(os.readlink(f"/proc/self/fd/{fd}") for fd in os.listdir("/proc/self/fd")))
    dash.stop()
    p.stop()
    return {"rates": rates, "cpu": cpu, "refresh": refresh, "before": before, "after": after, "pool": pool}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--clients", type=int, default=10)
    ap.add_argument("--rounds", type=int, default=3, help="connect-and-vanish rounds (default 3)")
    args = ap.parse_args()
    print(f"machine: {machine()}")
    from ahrs_viz.dashboard import app

    print(f"100 Hz input, {app.REFRESH_HZ:g} Hz refresh, {args.seconds:g} s measured per configuration\n")
    print(
        f"{'clients':>7} {'updates/s min':>14} {'mean':>6} {'refreshes/s':>12} {'server CPU %':>13}   "
        f"{'clients, threads, fds after warm-up -> after vanishing':<40} pool"
    )
    ok = True
    for n in (1, args.clients):
        r = run(n, args.seconds, args.rounds)
        rates = r["rates"]
        print(
            f"{n:>7} {min(rates):>14.1f} {sum(rates) / len(rates):>6.1f} {r['refresh']:>12.1f} {r['cpu']:>13.0f}   "
            f"{r['before']} -> {r['after']}   {r['pool']}"
        )
        rate_ok = min(rates) >= 30.0
        clean = r["after"][0] == 0 and r["after"][1:] <= r["before"][1:]
        print(
            f"{'':>7} every client >= 30 updates/s: {'yes' if rate_ok else 'no'}; "
            f"nothing left behind: {'yes' if clean else 'no'}"
        )
        ok &= rate_ok and clean
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
