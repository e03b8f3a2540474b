"""How fast a file is ready to scrub, and what a seek costs.

    python benchmarks/replay.py [--hours H] [--rate HZ] [--filters default,dcm] [--keep DIR]

Makes an H-hour flight at HZ (default 1 h at 100 Hz: 360,000 samples; the simulator's airshow,
seed 1) as plain CSV, .csv.gz and a raw-protocol recording (cached in --keep, default the temp
folder), then times ``open_replay`` on each: in a fresh Python process (what a user waits for:
imports, the compiled kernel loaded from numba's cache, reading, filtering, indexing) and in this
one, stage by stage (read; inside the filter; chunking and checkpoints; errors against the truth;
markers). Then the cost of one seek as the dashboard pays it (snapshot, view model and SVG
instruments, the plots' window, the filter's state at the instant for the theory panel, the
timeline's error charts over the file). The target of issue 7: ready to scrub in 3 s or less for
one hour at 100 Hz with the default filter. And the recording's decoding, in bulk (the default)
beside the per-line path it must equal.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def machine() -> str:
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return (
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, Python "
        f"{platform.python_version()}, load average {load:.2f}"
    )


def make_files(folder: Path, hours: float, rate: float) -> dict[str, Path]:
    from ahrs_viz.formats import recording
    from ahrs_viz.formats.plain_csv import write_csv
    from ahrs_viz.sensors.protocols import raw

    stem = f"replay_bench_{hours:g}h_{rate:g}hz"
    paths = {"csv": folder / f"{stem}.csv", "csv.gz": folder / f"{stem}.csv.gz", "recording": folder / f"{stem}.rec"}
    if all(p.exists() for p in paths.values()):
        return paths
    from ahrs_viz.sim import simulate

    t0 = time.perf_counter()
    data = simulate("airshow", hours * 3600.0, rate, seed=1)
    print(f"simulated {len(data)} samples in {time.perf_counter() - t0:.1f} s")
    write_csv(paths["csv"], data)
    write_csv(paths["csv.gz"], data)
    with open(paths["recording"], "w", encoding="ascii") as f:  # what a raw board recorded live looks like
        f.write(recording.header_text({"protocol": "raw", "profile": "", "port": "sim", "baud": "", "start": "-"}))
        for i in range(len(data)):
            line = raw.encode(data.t[i], data.gyr[i], data.acc[i], data.mag[i], float(data.temp[i]))
            f.write(recording.entry_text(float(data.t[i]), "L", line))
    return paths


FRESH = """
import time; t0 = time.perf_counter()
from ahrs_viz.replay import open_replay
s = open_replay({path!r}, {filters!r})
print(time.perf_counter() - t0, len(s))
"""


def fresh_process(path: Path, filters: list[str]) -> float:
    out = subprocess.run(
        [sys.executable, "-c", FRESH.format(path=str(path), filters=filters)],
        capture_output=True,
        text=True,
        check=True,
    )
    return float(out.stdout.split()[0])


def stages(path: Path, filters: list[str]) -> dict[str, float]:
    from ahrs_viz.replay import open_replay

    t0 = time.perf_counter()
    s = open_replay(path, filters)
    total = time.perf_counter() - t0
    out = {"read": s.timings["read"]}
    for n, tr in s.tracks.items():
        wall = s.timings[f"filter {n}"]
        out[f"{n}: inside the filter"] = tr.seconds
        out[f"{n}: errors vs truth"] = tr.error_seconds
        out[f"{n}: chunks + checkpoints"] = wall - tr.seconds - tr.error_seconds
    out["markers"] = s.timings["markers"]
    out["total"] = total
    return out


def seek_costs(path: Path, filters: list[str], seeks: int = 40) -> None:
    from ahrs_viz.dashboard import plots
    from ahrs_viz.dashboard.timeline_view import error_charts_svg
    from ahrs_viz.dashboard.view import Display, render_instruments, view_model
    from ahrs_viz.replay import Player, open_replay

    s = open_replay(path, filters)
    p = Player(s, playing=False)
    rng = np.random.default_rng(0)
    times = rng.uniform(0, s.duration, seeks)
    d = Display()
    cost: dict[str, list[float]] = {
        "snapshot + view model + instruments": [],
        "plots (20 s window)": [],
        "filter state at the instant": [],
    }
    for t in times:
        p.seek(float(t))
        t0 = time.perf_counter()
        render_instruments(view_model(p.latest(), d))
        t1 = time.perf_counter()
        plots.plot_data(plots.window_rows(p.history, 20.0, s.rate), d, p.compare_names)
        t2 = time.perf_counter()
        p.filter_state()
        t3 = time.perf_counter()
        cost["snapshot + view model + instruments"].append(t1 - t0)
        cost["plots (20 s window)"].append(t2 - t1)
        cost["filter state at the instant"].append(t3 - t2)
    t0 = time.perf_counter()
    svg = error_charts_svg(s, 0.0, s.duration, now=s.duration / 2)
    charts = time.perf_counter() - t0
    print(
        f"\none seek in {path.name} ({len(s)} samples, filters {', '.join(s.filters)}), median of {seeks} "
        "random instants:"
    )
    for k, v in cost.items():
        print(f"  {k:<40} {1000 * statistics.median(v):7.2f} ms   (max {1000 * max(v):.2f})")
    print(f"  {'error charts over the whole file':<40} {1000 * charts:7.2f} ms   ({len(svg) / 1000:.0f} kB of SVG)")


def decode_costs(path: Path) -> dict[str, float]:
    """The bulk path against the per-line one (every line through Device.feed) in this process."""
    from ahrs_viz.formats import recording

    out = {}
    t0 = time.perf_counter()
    rec = recording.read_recording(path)
    out["read_recording (the entries)"] = time.perf_counter() - t0
    for name, bulk in (("bulk (default)", True), ("per line (bulk=False)", False)):
        t0 = time.perf_counter()
        recording.load_recording(path, bulk=bulk)
        out[f"load_recording, {name}"] = time.perf_counter() - t0
    del rec
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=1.0)
    ap.add_argument("--rate", type=float, default=100.0)
    ap.add_argument("--filters", default="default", help="comma-separated (the first is the main one)")
    ap.add_argument("--keep", default=tempfile.gettempdir(), help="where the generated files are cached")
    args = ap.parse_args()
    filters = args.filters.split(",")
    print(f"machine: {machine()}")
    paths = make_files(Path(args.keep), args.hours, args.rate)
    fresh_process(paths["csv"], filters)  # numba's cache filled, the file in the page cache
    print(f"\nready to scrub (open_replay, filters {', '.join(filters)}), {args.hours:g} h at {args.rate:g} Hz:")
    print(f"{'file':<12} {'MB':>7} {'fresh process':>14} {'in process':>11}")
    for kind, path in paths.items():
        fresh = min(fresh_process(path, filters) for _ in range(2))
        st = stages(path, filters)
        print(f"{kind:<12} {path.stat().st_size / 1e6:7.1f} {fresh:13.2f}s {st['total']:10.2f}s")
    print(f"\ndecoding the recording (load_recording, in process, {paths['recording'].name}):")
    for k, v in decode_costs(paths["recording"]).items():
        print(f"  {k:<40} {v:6.3f} s")
    print("\nwhere the time goes (in process, csv):")
    for k, v in stages(paths["csv"], filters).items():
        print(f"  {k:<40} {v:6.3f} s")
    seek_costs(paths["csv"], filters)
    return 0


if __name__ == "__main__":
    sys.exit(main())
