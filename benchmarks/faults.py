"""The real CLI against a misbehaving board: garbage, unplugs, a flood, SIGKILL. Prints the figures.

    python benchmarks/fuzz.py                  # (the decoders; this is the live path)
    python benchmarks/faults.py [--seconds 60] [--unplug-every 3] [--garbage 0.05] [--kills 5]

1. ``ahrs-viz live --headless --record`` reads a fake raw board (tests' motion at 100 Hz) through a
   pseudo-terminal with ``--garbage`` of its lines followed by random bytes, unplugged every
   ``--unplug-every`` s for 0.3 to 1.5 s. Printed: reconnections and their latency after the port's
   return (the issue's bar: under 2 s each), the longest data gap against the unplug it came from, lines
   the board handed to the port against the lines in the recording (every good line must be there),
   bad lines, the process's memory, threads and open files at the start and the end, and whether any
   traceback appeared.
2. A flood: 50 MB without a newline into the same session; its memory before and after.
3. ``--kills`` times: SIGKILL at a random moment while recording at 100 Hz; the seconds of lines not in
   the file (the bar: 0.5 s), and whether the file opens.
"""

from __future__ import annotations

import argparse
import os
import platform
import random
import signal
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

from cli_proc import Cli, run_cli  # noqa: E402
from test_faults import RAW_LINE, assert_lossless, good_lines  # noqa: E402
from test_live import encoder, motion  # noqa: E402

from ahrs_viz import formats  # noqa: E402
from ahrs_viz.formats import recording  # noqa: E402
from ahrs_viz.sources.fake_device import FakeDevice  # noqa: E402
from ahrs_viz.sources.serial import MAX_LINE  # noqa: E402


def machine() -> str:
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return (
        f"{platform.platform()}; {platform.processor() or platform.machine()}; {os.cpu_count()} CPUs; "
        f"load average {load:.2f}; Python {platform.python_version()}"
    )


def proc_resources(pid: int) -> tuple[float, int, int]:
    """(RSS MB, threads, open files) of process ``pid``."""
    with open(f"/proc/{pid}/statm") as f:
        rss = int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6
    return rss, len(os.listdir(f"/proc/{pid}/task")), len(os.listdir(f"/proc/{pid}/fd"))


class OpenWatch:
    """Notes when the host opens the board's port (the fake board counts the openings' flushes)."""

    def __init__(self, fake) -> None:
        self.fake, self.times = fake, []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        seen = self.fake.opens
        while not self._stop.is_set():
            if self.fake.opens != seen:
                seen = self.fake.opens
                self.times.append(time.monotonic())
            time.sleep(0.002)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2)


def session(args, tmp: Path) -> bool:
    link, rec = tmp / "tty", tmp / "session.rec"
    rng = random.Random(args.seed)
    data = motion(seconds=120.0, rate=100.0, omega=(0.2, 0.1, 0.3))
    ok = True
    with FakeDevice(encoder("raw"), data, link, garbage=args.garbage, seed=args.seed, keep_sent=True) as fake:
        watch = OpenWatch(fake)
        with Cli("live", "--serial", link, "--headless", "--record", rec) as cli:
            cli.wait_for_text("samples", timeout=60)
            time.sleep(2.0)  # warm-up: numba compiled, buffers allocated
            start = proc_resources(cli.proc.pid)
            t_end = time.monotonic() + args.seconds
            unplugs, latencies = [], []
            while time.monotonic() < t_end - args.unplug_every:
                time.sleep(args.unplug_every)
                n_open = len(watch.times)
                fake.unplug(drain=1.0)
                off = rng.uniform(0.3, 1.5)
                time.sleep(off)
                back = time.monotonic()
                fake.replug()
                deadline = back + 10
                while len(watch.times) == n_open and time.monotonic() < deadline:
                    time.sleep(0.005)
                latencies.append(watch.times[-1] - back if len(watch.times) > n_open else float("inf"))
                unplugs.append(off)
            time.sleep(1.0)
            end = proc_resources(cli.proc.pid)
            print("\nflood: 50 MB without a newline into the same session")
            before = proc_resources(cli.proc.pid)
            chunk = bytes(range(14, 256)) * 256
            for _ in range(50_000_000 // len(chunk)):
                while fake._out:
                    time.sleep(0.001)
                fake.inject(chunk)
            fake.inject(b"\r\n")
            time.sleep(2.0)
            after = proc_resources(cli.proc.pid)
            fake.unplug(drain=2.0)
            cli.wait_for_text("waiting for", timeout=30, stream="out")
            status = cli.stop()
            err, out = cli.stderr, cli.stdout
        watch.stop()
        print(
            f"  RSS {before[0]:.1f} MB -> {after[0]:.1f} MB, threads {before[1]} -> {after[1]}, "
            f"open files {before[2]} -> {after[2]}"
        )
        ok &= after[0] - before[0] < 20.0
        entries = recording.read_recording(rec).entries
        lossless = True
        try:
            assert_lossless(fake, entries)
        except AssertionError as e:
            lossless = False
            print("  NOT lossless:", str(e)[:300])
        recorded = {e.payload for e in entries if e.kind == "L"}
        good = good_lines(fake)
        missing = sum(ln not in recorded for ln in good)
        t = np.array([e.t for e in entries if e.kind == "L"])
        gaps = np.sort(np.diff(t))[::-1][: len(unplugs)]
    print(
        f"\nsession: {args.seconds:g} s, {args.garbage:.0%} garbage, unplugged {len(unplugs)} times for "
        f"{min(unplugs):.2f} to {max(unplugs):.2f} s"
    )
    print(
        f"  reconnection after the port's return: max {max(latencies):.3f} s, median "
        f"{np.median(latencies):.3f} s (bar: < 2 s each)"
    )
    print(
        f"  longest data gaps {', '.join(f'{g:.2f}' for g in gaps[:3])} s for unplugs of at most {max(unplugs):.2f} s"
        f" (plus the drain before each)"
    )
    print(
        f"  good lines the board sent: {len(good)}; missing from the recording: {missing}; every byte recorded "
        f"per connection: {'yes' if lossless else 'NO'}"
    )
    flood = sum(e.kind == "B" and len(e.payload) == MAX_LINE for e in entries)
    print(
        f"  recording: {len(entries)} entries, {sum(e.kind == 'B' for e in entries) - flood} bad lines "
        f"(and the flood's {flood} pieces of {MAX_LINE} bytes), "
        f"{sum(e.kind == 'E' and e.payload.startswith(b'gap:') for e in entries)} gap markers"
    )
    print(
        f"  CLI process: RSS {start[0]:.1f} -> {end[0]:.1f} MB, threads {start[1]} -> {end[1]}, "
        f"open files {start[2]} -> {end[2]}; exit status {status}; traceback: "
        f"{'YES' if 'Traceback' in err + out else 'none'}"
    )
    ok &= max(latencies) < 2.0 and missing == 0 and lossless and status == 0 and "Traceback" not in err + out
    ok &= end[1:] == start[1:]
    return ok


def kills(args, tmp: Path) -> bool:
    rng = random.Random(args.seed + 1)
    losses, opened = [], 0
    for k in range(args.kills):
        link, rec = tmp / f"k{k}.tty", tmp / f"k{k}.rec"
        with (
            FakeDevice(encoder("raw"), motion(rate=100.0), link, rate=100.0, keep_sent=True) as fake,
            Cli("live", "--serial", link, "--headless", "--record", rec, "--protocol", "raw") as cli,
        ):
            cli.wait_for_text("samples", timeout=60)
            time.sleep(rng.uniform(0.5, 3.0))
            cli.proc.kill()
            sent = bytes(fake.sent[-1])
            cli.wait(10)
        last_sent = int(RAW_LINE.findall(sent)[-1])
        kept = RAW_LINE.findall(rec.read_bytes())
        losses.append((last_sent - int(kept[-1])) / 1000.0 if kept else float("inf"))
        try:
            formats.load(rec)
            opened += run_cli("process", rec, "--output", tmp / f"k{k}.csv").returncode == 0
        except Exception as e:
            print(f"  kill {k}: the file does not open: {e}")
    print(
        f"\nSIGKILL while recording at 100 Hz, {args.kills} times: lost {', '.join(f'{x:.3f}' for x in losses)} s "
        f"(max {max(losses):.3f} s; bar 0.5 s); the file opens and processes: {opened}/{args.kills}"
    )
    return max(losses) <= 0.5 and opened == args.kills


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--unplug-every", type=float, default=3.0)
    ap.add_argument("--garbage", type=float, default=0.05)
    ap.add_argument("--kills", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    print(f"machine: {machine()}")
    with tempfile.TemporaryDirectory(prefix="ahrs-viz-faults-") as d:
        ok = session(args, Path(d))
        ok &= kills(args, Path(d))
    print("\nall bars met" if ok else "\nSOME BAR NOT MET")
    return 0 if ok else 1


if __name__ == "__main__":
    signal.signal(signal.SIGINT, signal.default_int_handler)
    raise SystemExit(main())
