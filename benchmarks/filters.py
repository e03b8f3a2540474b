"""BROAD accuracy and throughput of every registered filter, beside the peers, in one run.

    python benchmarks/filters.py [FOLDER] [--filters a,b] [--trials 02,07] [--no-peers]

FOLDER defaults to ``../shared/data/broad`` next to the repository. For each trial: BROAD's total,
heading and inclination RMSE (degrees, over the ``movement`` samples) and the throughput inside the
filter (samples/s), then the means over the trials. Peers, where installed (``pip install
'.[bench]'``), run in the same process on the same data:

- ``vqf`` (Laidig and Seel 2023), its C++ batch ``updateBatch``, ``quat9D``: earth frame ENU;
- ``imufusion`` (x-io Fusion), per sample, default settings at the trial's rate: earth frame NWU;
- ``ahrs.Madgwick`` (beta 0.12), its own batch loop: earth frame NWU (x north, z up: its gravity
  reference is +z for a specific force and its field reference ``(b_x, 0, b_z)``).

Peers are given the trial's own IMU axes, as BROAD publishes them (our reader turns them into FRD
for our filters); each estimate is then converted to body FRD → NED before the same metrics. That
matters only for a peer's start-up (``ahrs.Madgwick`` starts from its NED e-compass, whatever the
axes), and it is how the figures in the BROAD README of ../shared were obtained.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from ahrs_viz import formats, fusion, metrics  # noqa: E402
from ahrs_viz import rotation as rot  # noqa: E402
from ahrs_viz.formats.broad import BROAD_TO_FRD  # noqa: E402

DEFAULT_FOLDER = ROOT.parent / "shared" / "data" / "broad"
GRAVITY = 9.80665


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    versions = []
    for pkg in ("numpy", "vqf", "imufusion", "ahrs"):
        try:
            versions.append(f"{pkg} {importlib.metadata.version(pkg)}")
        except importlib.metadata.PackageNotFoundError:
            versions.append(f"{pkg} (not installed)")
    return (
        f"{cpu}, {os.cpu_count()} logical CPUs; {platform.system()} {platform.release()}; "
        f"Python {platform.python_version()}; " + ", ".join(versions)
    )


def to_ned_frd(q_peer, frame: str):
    """A peer's estimate (IMU axes -> its earth frame) as our attitude (FRD -> NED)."""
    return rot.remap_attitude(rot.earth_frame_to_ned(q_peer, frame), BROAD_TO_FRD)


def peer_vqf(gyr, acc, mag, rate):
    from vqf import VQF

    g, a, m = (np.ascontiguousarray(x) for x in (gyr, acc, mag))
    t0 = time.perf_counter()
    out = VQF(1.0 / rate).updateBatch(g, a, m)
    return to_ned_frd(out["quat9D"], "ENU"), time.perf_counter() - t0


def peer_imufusion(gyr, acc, mag, rate):
    import imufusion

    ahrs = imufusion.Ahrs()
    settings = imufusion.AhrsSettings()
    settings.sample_rate = rate
    ahrs.set_settings(settings)
    g = np.ascontiguousarray(np.rad2deg(gyr))  # it takes °/s and g
    a = np.ascontiguousarray(acc / GRAVITY)
    m = np.ascontiguousarray(mag)
    q = np.empty((len(g), 4))
    t0 = time.perf_counter()
    for i in range(len(g)):
        ahrs.update(g[i], a[i], m[i])
        q[i] = ahrs.get_quaternion()
    return to_ned_frd(q, "NWU"), time.perf_counter() - t0


def peer_ahrs_madgwick(gyr, acc, mag, rate):
    from ahrs.filters import Madgwick

    t0 = time.perf_counter()
    q = Madgwick(gyr=gyr, acc=acc, mag=mag, frequency=rate, beta=0.12).Q
    return to_ned_frd(q, "NWU"), time.perf_counter() - t0


PEERS = {
    "vqf": ("vqf", peer_vqf),
    "imufusion": ("imufusion", peer_imufusion),
    "ahrs.Madgwick(0.12)": ("ahrs", peer_ahrs_madgwick),
}


def available_peers() -> dict:
    out = {}
    for name, (module, fn) in PEERS.items():
        try:
            importlib.import_module(module)
        except ImportError:
            print(f"peer {name}: not installed (pip install '.[bench]')")
            continue
        out[name] = fn
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("folder", nargs="?", default=str(DEFAULT_FOLDER), help="folder of BROAD .hdf5 trials")
    ap.add_argument("--filters", help="comma-separated filter names (default: every registered filter)")
    ap.add_argument("--trials", help="comma-separated trial name prefixes (default: every trial)")
    ap.add_argument("--no-peers", action="store_true", help="leave the peers out")
    args = ap.parse_args(argv)

    files = sorted(Path(args.folder).glob("*.hdf5"))
    if args.trials:
        prefixes = args.trials.split(",")
        files = [f for f in files if any(f.name.startswith(p) for p in prefixes)]
    if not files:
        print(f"no BROAD trials (*.hdf5) in {args.folder}", file=sys.stderr)
        return 1
    names = args.filters.split(",") if args.filters else list(fusion.FILTERS)
    for n in names:
        fusion.resolve(n)
    peers = {} if args.no_peers else available_peers()

    print(f"machine: {machine()}")
    print(f"trials: {len(files)} in {args.folder}\n")
    rows: dict[str, list[dict]] = {n: [] for n in names + list(peers)}
    warm = formats.load(files[0]).slice(0, 200)
    for n in names:  # the compiled kernels loaded (or compiled) outside the timing
        fusion.create(n).run(warm.t, warm.gyr, warm.acc, warm.mag)
    header = f"{'trial':<34} {'filter':<20} {'total°':>7} {'heading°':>9} {'incl.°':>7} {'samples/s':>11}"
    print(header)
    print("-" * len(header))
    for path in files:
        data = formats.load(path)
        rate = data.sample_rate
        raw = [x @ BROAD_TO_FRD for x in (data.gyr, data.acc, data.mag)]  # back to the IMU's own axes
        runs = {}
        for n in names:
            f = fusion.create(n)
            t0 = time.perf_counter()
            q = f.run(data.t, data.gyr, data.acc, data.mag)
            runs[n] = (q, time.perf_counter() - t0)
        for n, fn in peers.items():
            runs[n] = fn(*raw, rate)
        for n, (q, seconds) in runs.items():
            m = metrics.rmse_deg(q, data.ref_q, data.movement)
            m["rate"] = len(q) / seconds
            m["n"], m["seconds"] = len(q), seconds
            rows[n].append(m)
            print(
                f"{path.stem[:34]:<34} {n:<20} {m['total_rmse_deg']:>7.2f} {m['heading_rmse_deg']:>9.2f} "
                f"{m['inclination_rmse_deg']:>7.2f} {m['rate']:>11,.0f}",
                flush=True,
            )

    print(f"\nmeans over {len(files)} trials (throughput: all samples / all time inside the filter)\n")
    print("| filter | total RMSE ° | heading RMSE ° | inclination RMSE ° | worst trial total ° | samples/s |")
    print("| --- | ---: | ---: | ---: | ---: | ---: |")
    for n, ms in rows.items():
        mean = {k: np.mean([m[k] for m in ms]) for k in ("total_rmse_deg", "heading_rmse_deg", "inclination_rmse_deg")}
        worst = max(m["total_rmse_deg"] for m in ms)
        rate = sum(m["n"] for m in ms) / sum(m["seconds"] for m in ms)
        print(
            f"| {n} | {mean['total_rmse_deg']:.2f} | {mean['heading_rmse_deg']:.2f} | "
            f"{mean['inclination_rmse_deg']:.2f} | {worst:.2f} | {rate:,.0f} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
