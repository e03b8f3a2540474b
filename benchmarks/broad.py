"""Accuracy on BROAD: every registered filter beside VQF, Madgwick and imufusion, in one run.

    python benchmarks/broad.py [FOLDER] [--filters default,dcm] [--no-peers] [--no-offline]

FOLDER defaults to ../shared/data/broad from the repository root. For each trial and filter it
prints BROAD's total, heading and inclination RMSE (ahrs_viz.metrics, over the ``movement``
samples), their means, and the throughput inside the filter (runs under 1 s are timed --repeat
times and the fastest kept, the same for every filter); then the 6-axis comparison
(inclination only: without a magnetometer the heading is unobservable), and the machine.

Beside the default filter, its offline estimate (``default --offline``: ``ahrs_viz.offline``,
a forward and a backward pass combined; ``--no-offline`` skips it) and, among the peers, VQF's
offline mode (``vqf.offlineVQF``, forward-backward with its own smoothing of the bias).

Peers (``pip install -e '.[bench]'``), default parameters, one causal pass each (but offlineVQF):

- ``vqf.VQF`` (C++ batch, ``updateBatch``): earth frame ENU (z up, y north), body = its input.
- ``ahrs.filters.Madgwick`` with β = 0.12 (BROAD's best common gain): earth frame NWU. Its MARG run
  starts from ``ecompass(frame='NED')`` although it updates in NWU, so its start depends on the
  sensor axes; like the published figure it is fed the IMU's own axes.
- ``imufusion.Ahrs`` with its default settings and the trial's sample rate: earth frame NWU,
  gyro in °/s, specific force in g.

Every peer gets the trial in the IMU's own axes (BROAD's, z up) and its output is turned into
ahrs-viz's body FRD -> NED before scoring, the same as ours. Published means on these 8 trials:
VQF 2.46°, Madgwick 4.79°, imufusion 7.80° (shared/README.md).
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

from ahrs_viz import fusion, metrics, offline  # noqa: E402
from ahrs_viz import rotation as rot  # noqa: E402
from ahrs_viz.formats import load  # noqa: E402
from ahrs_viz.formats.broad import BROAD_TO_FRD  # noqa: E402
from ahrs_viz.samples import GRAVITY  # noqa: E402

PUBLISHED = {"vqf": 2.46, "madgwick": 4.79, "imufusion": 7.80}


def version(dist: str) -> str:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return ""


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    load_avg = " ".join(f"{x:.1f}" for x in os.getloadavg()) if hasattr(os, "getloadavg") else "?"
    libs = ", ".join(f"{d} {version(d)}" for d in ("numpy", "numba", "vqf", "ahrs", "imufusion") if version(d))
    return (
        f"{platform.platform()}; {cpu}; {os.cpu_count()} logical CPUs; load average {load_avg}; "
        f"Python {platform.python_version()}; {libs}"
    )


# ----------------------------------------------------------------------------- runners
# Each returns (q body FRD -> NED (N, 4), seconds inside the filter). ``data`` is the ImuData in
# ahrs-viz's frames; ``native`` is (gyr, acc, mag) in the IMU's own axes for the peers.


def run_ours(name, data, native, use_mag=True, **params):
    f = fusion.create(name, use_mag=use_mag, **params)
    t0 = time.perf_counter()
    q = f.run(data.t, data.gyr, data.acc, data.mag if use_mag else None)
    return q, time.perf_counter() - t0


def run_offline(name, data, native, use_mag=True, **params):
    """Our forward-backward estimate (ahrs_viz.offline, what ``--offline`` runs)."""
    t0 = time.perf_counter()
    q = offline.smooth(name, data.t, data.gyr, data.acc, data.mag if use_mag else None, use_mag=use_mag, **params)
    return q, time.perf_counter() - t0


def to_ahrs_viz(q_native, frame):
    """A peer's attitude (IMU axes -> its earth frame) as body FRD -> NED."""
    return rot.remap_attitude(rot.earth_frame_to_ned(q_native, frame), BROAD_TO_FRD)


def run_vqf(data, native, use_mag=True):
    from vqf import VQF

    gyr, acc, mag = (np.ascontiguousarray(a) for a in native)
    v = VQF(1.0 / data.sample_rate)
    t0 = time.perf_counter()
    out = v.updateBatch(gyr, acc, mag) if use_mag else v.updateBatch(gyr, acc)
    seconds = time.perf_counter() - t0
    return to_ahrs_viz(out["quat9D" if use_mag else "quat6D"], "ENU"), seconds


def run_vqf_offline(data, native, use_mag=True):
    from vqf import offlineVQF

    gyr, acc, mag = (np.ascontiguousarray(a) for a in native)
    t0 = time.perf_counter()
    out = offlineVQF(gyr, acc, mag if use_mag else None, 1.0 / data.sample_rate)
    seconds = time.perf_counter() - t0
    return to_ahrs_viz(out["quat9D" if use_mag else "quat6D"], "ENU"), seconds


def run_madgwick(data, native, use_mag=True):
    from ahrs.filters import Madgwick

    gyr, acc, mag = native
    t0 = time.perf_counter()
    m = Madgwick(gyr=gyr, acc=acc, mag=mag if use_mag else None, frequency=data.sample_rate, gain=0.12)
    seconds = time.perf_counter() - t0
    return to_ahrs_viz(m.Q, "NWU"), seconds


def run_imufusion(data, native, use_mag=True):
    import imufusion

    gyr, acc, mag = native
    gyr_dps = np.rad2deg(gyr)
    acc_g = acc / GRAVITY
    a = imufusion.Ahrs()
    a.set_sample_period(1.0 / data.sample_rate)
    q = np.empty((len(gyr), 4))
    t0 = time.perf_counter()
    for i in range(len(gyr)):
        if use_mag:
            a.update(gyr_dps[i], acc_g[i], mag[i])
        else:
            a.update_no_magnetometer(gyr_dps[i], acc_g[i])
        q[i] = a.get_quaternion()
    seconds = time.perf_counter() - t0
    return to_ahrs_viz(q, "NWU"), seconds


PEERS = {
    "vqf": ("vqf", run_vqf, "vqf {v} (C++ batch)"),
    "vqf_offline": ("vqf", run_vqf_offline, "vqf {v} offline (offlineVQF)"),
    "madgwick": ("ahrs", run_madgwick, "madgwick (ahrs {v}, β=0.12)"),
    "imufusion": ("imufusion", run_imufusion, "imufusion {v} (defaults)"),
}


# ----------------------------------------------------------------------------- table


def fmt_rate(samples, seconds):
    if seconds <= 0:
        return "inf"
    r = samples / seconds
    return f"{r / 1e6:.2f} M/s" if r >= 1e6 else f"{r / 1e3:.0f} k/s"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folder", nargs="?", default=str(ROOT.parent / "shared" / "data" / "broad"))
    ap.add_argument(
        "--filters",
        default="all",
        help="comma-separated registered filters ('default' included); 'all' (default) runs every one",
    )
    ap.add_argument("--no-peers", action="store_true", help="skip vqf, ahrs.Madgwick and imufusion")
    ap.add_argument("--no-offline", action="store_true", help="skip the default filter's --offline estimate")
    ap.add_argument(
        "--repeat",
        type=int,
        default=5,
        help="time runs shorter than 1 s this many times and keep the fastest (default 5)",
    )
    ap.add_argument(
        "--wmm",
        metavar="LAT,LON[,ALT_M[,DATE]]",
        help="also run the default filter with the World Magnetic Model's field at that place as "
        "its magnetic reference prior (BROAD was recorded in Berlin: 52.512,13.327,50,2020-06-01)",
    )
    args = ap.parse_args(argv)

    files = sorted(Path(args.folder).glob("*.hdf5"))
    if not files:
        print(f"no BROAD trials (*.hdf5) in {args.folder}", file=sys.stderr)
        return 2
    default_name = fusion.resolve("default")
    if args.filters == "all":
        ours = ["default"] + [n for n in fusion.FILTERS if n != default_name]
    else:
        ours = [s.strip() for s in args.filters.split(",") if s.strip()]
        for n in ours:
            fusion.resolve(n)  # unknown names fail here, before the long run
    peers = {} if args.no_peers else {k: v for k, v in PEERS.items() if version(v[0])}

    print("BROAD benchmark:", len(files), "trials in", args.folder)
    print("machine:", machine())
    missing = [k for k in PEERS if k not in peers and not args.no_peers]
    if missing:
        print("peers not installed (pip install -e '.[bench]'):", ", ".join(missing))

    # warm the compiled kernels so the first trial's figure is not the numba cache load
    warm = load(files[0]).slice(0, 200)
    for n in ours:
        fusion.create(n).run(warm.t, warm.gyr, warm.acc, warm.mag)

    labels = {}
    for n in ours:
        labels[n] = f"default ({default_name})" if n == "default" else n
        if n == "default" and not args.no_offline:
            labels["offline"] = f"default ({default_name}) --offline"
    variants = {}  # our filters with other parameters: key -> (name, params)
    if args.wmm:
        from ahrs_viz.earth import parse_location

        field = parse_location(args.wmm, "--wmm").magnetic_field()
        variants["wmm"] = ("default", {"mag_prior_norm": field.total_uT, "mag_prior_dip": field.inclination_deg})
        labels["wmm"] = f"default, WMM prior {field.total_uT:.1f} µT dip {field.inclination_deg:.1f}°"
    for k, (dist, _, label) in peers.items():
        labels[k] = label.format(v=version(dist))
    rows9 = {k: [] for k in labels}  # per trial: (total, heading, inclination, samples, seconds)
    rows6 = {k: [] for k in ("default", "offline", "vqf", "vqf_offline") if k in labels}
    trial_ids = []
    for path in files:
        data = load(path)
        native = tuple(np.asarray(a) @ BROAD_TO_FRD for a in (data.gyr, data.acc, data.mag))
        trial_ids.append(path.name[:2])
        print(f"  {path.name}: {len(data)} samples at {data.sample_rate:.1f} Hz", flush=True)
        for k in labels:
            for use_mag, rows in ((True, rows9), (False, rows6)):
                if k not in rows:
                    continue
                if k == "offline":

                    def runner(d, nat, um):
                        return run_offline("default", d, nat, um)
                elif k in variants:

                    def runner(d, nat, um, k=k):
                        return run_ours(variants[k][0], d, nat, um, **variants[k][1])
                else:
                    runner = peers[k][1] if k in peers else (lambda d, nat, um, k=k: run_ours(k, d, nat, um))
                q, sec = runner(data, native, use_mag)
                for _ in range(args.repeat - 1 if sec < 1.0 else 0):  # fast runs: keep the quickest timing
                    sec = min(sec, runner(data, native, use_mag)[1])
                m = metrics.rmse_deg(q, data.ref_q, data.movement)
                assert np.all(np.isfinite(q)), f"{k} gave NaN on {path.name}"
                rows[k].append((m["total_rmse_deg"], m["heading_rmse_deg"], m["inclination_rmse_deg"], len(q), sec))

    width = max(len(v) for v in labels.values()) + len(", use_mag=False") + 1
    head = "".join(f"{t:>7}" for t in trial_ids)

    def table(title, rows, col, means):
        print()
        print(title)
        print(f"{'filter':<{width}}{head}" + "".join(f"{h:>8}" for h in means) + f"{'samples/s':>12}")
        for k, r in rows.items():
            a = np.array([x[:3] for x in r])
            n = sum(x[3] for x in r)
            sec = sum(x[4] for x in r)
            line = f"{labels[k]:<{width}}" + "".join(f"{x:7.2f}" for x in a[:, col])
            line += "".join(f"{a[:, c].mean():8.2f}" for c in range(3) if means[c])
            print(line + f"{fmt_rate(n, sec):>12}")

    table(
        "9-axis: total RMSE (°) per trial; means of total, heading, inclination (°); throughput inside the filter",
        rows9,
        0,
        ["total", "heading", "incl"],
    )
    for c, name in ((1, "heading"), (2, "inclination")):
        print()
        print(f"9-axis: {name} RMSE (°) per trial")
        print(f"{'filter':<{width}}{head}{'mean':>8}")
        for k, r in rows9.items():
            a = np.array([x[c] for x in r])
            print(f"{labels[k]:<{width}}" + "".join(f"{x:7.2f}" for x in a) + f"{a.mean():8.2f}")
    if rows6:
        print()
        print("6-axis (no magnetometer): inclination RMSE (°) per trial (heading is unobservable)")
        print(f"{'filter':<{width}}{head}{'mean':>8}{'samples/s':>12}")
        for k, r in rows6.items():
            a = np.array([x[2] for x in r])
            rate = fmt_rate(sum(x[3] for x in r), sum(x[4] for x in r))
            label = labels[k] + (" 6D" if k in peers else ", use_mag=False")
            print(f"{label:<{width}}" + "".join(f"{x:7.2f}" for x in a) + f"{a.mean():8.2f}{rate:>12}")

    print()
    if peers:
        print(
            "published mean total RMSE on these trials:",
            ", ".join(f"{k} {PUBLISHED[k]:.2f}°" for k in peers if k in PUBLISHED),
        )
    if "default" in rows9 and "vqf" in rows9:
        ours_mean = np.mean([x[0] for x in rows9["default"]])
        vqf_mean = np.mean([x[0] for x in rows9["vqf"]])
        verdict = "below" if ours_mean < vqf_mean else "NOT below"
        print(f"default mean total RMSE {ours_mean:.3f}° is {verdict} VQF's {vqf_mean:.3f}° in this run")
        if "default" in rows6 and "vqf" in rows6:
            o6 = np.mean([x[2] for x in rows6["default"]])
            v6 = np.mean([x[2] for x in rows6["vqf"]])
            print(f"6-axis mean inclination RMSE: default {o6:.3f}°, VQF {v6:.3f}°")
    if "offline" in rows9 and "vqf_offline" in rows9:
        o = np.mean([x[0] for x in rows9["offline"]])
        v = np.mean([x[0] for x in rows9["vqf_offline"]])
        print(
            f"offline mean total RMSE: default --offline {o:.3f}°, VQF offline {v:.3f}° "
            f"({'below' if o < v else 'NOT below'})"
        )
    print("data: BROAD (Laidig, Caruso, Cereatti, Seel, Data 6(7), 2021), CC BY 4.0")
    return 0


if __name__ == "__main__":
    sys.exit(main())
