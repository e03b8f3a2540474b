"""The speed-up of ``ahrs-viz eval --jobs N`` over ``--jobs 1`` on this machine.

    python benchmarks/eval_jobs.py [--files 6] [--seconds 120] [--jobs 2] [--filters default,dcm]

Writes FILES simulated flights (airshow, 100 Hz, SECONDS each) as plain CSV in a temporary folder,
then times the real CLI (a fresh process each, as a user runs it) over all of them with one job
and with JOBS, twice each, keeping the faster. Prints the wall times, the speed-up, the ideal
(min(JOBS, cores, files)), the load average and the machine's idle CPU share during each run
beside them: on a shared machine the other processes take their share of the cores, so the
figure is this machine's at this moment.
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def machine() -> str:
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return (
        f"{platform.platform()}; {platform.processor() or platform.machine()}; {os.cpu_count()} CPUs; "
        f"load average {load:.2f}; Python {platform.python_version()}"
    )


def cpu_times() -> tuple[float, float]:
    """(idle, total) jiffies of the whole machine (Linux /proc/stat; zeros elsewhere)."""
    try:
        with open("/proc/stat") as f:
            v = [float(x) for x in f.readline().split()[1:]]
        return v[3] + v[4], sum(v)
    except (OSError, ValueError, IndexError):
        return 0.0, 0.0


IDLE: list[float] = []  # the machine's idle share during each timed run


def timed(cmd: list[str]) -> float:
    i0, a0 = cpu_times()
    t0 = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True, check=False)
    dt = time.perf_counter() - t0
    i1, a1 = cpu_times()
    IDLE.append((i1 - i0) / (a1 - a0) if a1 > a0 else float("nan"))
    if r.returncode != 0:
        sys.exit(f"failed: {' '.join(cmd)}\n{r.stderr}")
    return dt


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--files", type=int, default=6)
    ap.add_argument("--seconds", type=float, default=120.0)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--filters", default="default,dcm")
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT))
    from ahrs_viz.formats.plain_csv import write_csv
    from ahrs_viz.sim.simulator import simulate

    print(machine())
    with tempfile.TemporaryDirectory() as tmp:
        files = []
        for k in range(args.files):
            p = Path(tmp) / f"flight{k}.csv"
            write_csv(p, simulate("airshow", args.seconds, 100.0, seed=k))
            files.append(str(p))
        filters = [x for f in args.filters.split(",") for x in ("--filter", f)]
        base = [sys.executable, "-m", "ahrs_viz", "eval", *files, *filters, "--json"]
        timed(base + ["--jobs", "1"])  # warm: compiled kernels cached on disk, files in the page cache
        one = min(timed(base + ["--jobs", "1"]) for _ in range(2))
        many = min(timed(base + ["--jobs", str(args.jobs)]) for _ in range(2))
    ideal = min(args.jobs, os.cpu_count() or 1, args.files)
    print(f"eval of {args.files} files x {args.seconds:.0f} s at 100 Hz, filters {args.filters}:")
    print(f"  --jobs 1: {one:6.2f} s")
    print(f"  --jobs {args.jobs}: {many:6.2f} s   speed-up {one / many:.2f}x (ideal {ideal}x)")
    print(
        f"  the machine's idle CPU share during the runs: {', '.join(f'{x:.0%}' for x in IDLE[1:])} "
        "(near 0 %: other processes hold the cores, no speed-up is possible)"
    )
    print(machine())
    return 0


if __name__ == "__main__":
    sys.exit(main())
