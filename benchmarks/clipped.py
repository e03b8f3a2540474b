"""A gyroscope that clips: the default filter beside VQF and Madgwick when fast motion exceeds the range.

    python benchmarks/clipped.py [FOLDER] [--share 0.01,0.03] [--no-sim]

Two sources of clipped data (issue 20):

- the simulator with its saturation on, the profile's ``range_dps`` set so that 0.5-3 % of samples
  clip (seeds 1-3): a board tumbled faster than its gyro's range at constant rates that start and
  stop at once (``FAST``: a worst case for putting back the hidden turn, which assumes a smooth
  peak), and a board turned fast by hand, smooth random tilts and turns (``SHAKE``);
- BROAD's fast trials (07 fast rotation, 16 fast translation, and 31, whose magnet is passed
  quickly) with the gyro clipped in software at a range below their peak: the range at which the
  given share of samples has a component at the limit (``--share``; 1 % and 3 % by default).

Rows: ``default`` (the default filter, range unknown: it finds clipping as a flat run at the
largest rate seen), ``default, range known`` (``gyro_range`` set to the range), ``default, no clip
handling`` (``sat_recovery_time=0``: as before issue 20), VQF (C++, default parameters) and
Madgwick (ahrs, β 0.12), each one causal pass. Figures are BROAD's total, heading and inclination
RMSE (ahrs_viz.metrics) over the reference's valid samples (BROAD: its ``movement`` mask).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))
sys.path.insert(0, str(ROOT))

import broad  # noqa: E402  (the benchmark next to this file: machine(), the peers' runners)

from ahrs_viz import metrics  # noqa: E402
from ahrs_viz.formats import load  # noqa: E402
from ahrs_viz.formats.broad import BROAD_TO_FRD  # noqa: E402
from ahrs_viz.sim import sensors  # noqa: E402
from ahrs_viz.sim.simulator import simulate  # noqa: E402

FAST = """description: a board at rest, tumbled faster than its gyro's range, then turned slowly
vehicle: board
start: {altitude_m: 0.75, heading_deg: 0}
segments:
  - still: {duration_s: 5}
  - rates: {r_dps: 200, duration_s: 3}
  - rates: {p_dps: 800, q_dps: 300, duration_s: 0.4}
  - rates: {r_dps: -150, q_dps: 40, duration_s: 4}
  - rates: {q_dps: -700, r_dps: 500, duration_s: 0.4}
  - rates: {p_dps: 60, r_dps: 90, duration_s: 6}
  - rates: {p_dps: -900, duration_s: 0.3}
  - rates: {r_dps: 45, duration_s: 10}
  - still: {duration_s: 5}
"""
SHAKE = """description: a board turned fast by hand, smooth random tilts and turns
vehicle: board
start: {altitude_m: 0.75, heading_deg: 0}
segments:
  - still: {duration_s: 5}
  - desk: {duration_s: 40, tilt_deg: 45, yaw_deg: 120, move_m: 0.1, slowest_hz: 0.3, fastest_hz: 1.5}
  - still: {duration_s: 5}
"""
SIM_RANGE_DPS = 500.0  # below the tumbles' peaks: about 1 % of the samples clip
SHAKE_RANGE_DPS = 88.0  # below the shake's peaks (about 94 °/s): 1-3 % of the samples clip
SIM_RATE = 200.0
TRIALS = ("07", "16", "31")


def clip(gyr, share):
    """The gyro clipped at the range where ``share`` of the samples have a component at the limit."""
    lim = float(np.quantile(np.abs(gyr).max(axis=1), 1.0 - share))
    return np.clip(gyr, -lim, lim), lim


def rows(data, gyr, lim):
    """(label, q) for every filter on data with gyro ``gyr`` (ahrs-viz frames) clipped at ``lim``."""
    d = dataclasses.replace(data, gyr=gyr)
    native = tuple(np.asarray(a) @ BROAD_TO_FRD for a in (gyr, data.acc, data.mag))
    out = []
    for label, kw in (
        ("default", {}),
        ("default, range known", {"gyro_range": np.degrees(lim)}),
        ("default, no clip handling", {"sat_recovery_time": 0.0}),
    ):
        out.append((label, broad.run_ours("default", d, native, **kw)[0]))
    out.append(("vqf", broad.run_vqf(d, native)[0]))
    out.append(("madgwick", broad.run_madgwick(d, native)[0]))
    return out


def table(title, cases):
    """cases: [(column label, {row label: metrics})] -> a table of total (heading / inclination)."""
    print()
    print(title)
    labels = list(cases[0][1])
    w = max(len(x) for x in labels) + 2
    print(f"{'filter':<{w}}" + "".join(f"{c:>22}" for c, _ in cases) + f"{'mean total':>12}")
    for lab in labels:
        cells = [m[lab] for _, m in cases]
        print(
            f"{lab:<{w}}"
            + "".join(
                f"{m['total_rmse_deg']:8.2f} ({m['heading_rmse_deg']:5.2f}/{m['inclination_rmse_deg']:5.2f})"
                for m in cells
            )
            + f"{np.mean([m['total_rmse_deg'] for m in cells]):12.2f}"
        )
    print("cells: total RMSE (heading / inclination), degrees")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", nargs="?", default=str(ROOT.parent / "shared" / "data" / "broad"))
    ap.add_argument("--share", default="0.01,0.03", help="shares of clipped samples for BROAD (comma-separated)")
    ap.add_argument("--no-sim", action="store_true", help="skip the simulator's runs")
    args = ap.parse_args(argv)
    if not args.no_sim:
        import tempfile

        base = sensors.load_profile(None)
        with tempfile.TemporaryDirectory() as tmp:
            for title, text, seconds, lim in (
                ("the tumble (rate steps)", FAST, 38.0, SIM_RANGE_DPS),
                ("the shake by hand (smooth)", SHAKE, 50.0, SHAKE_RANGE_DPS),
            ):
                prof = dataclasses.replace(base, gyroscope=dataclasses.replace(base.gyroscope, range_dps=lim))
                path = Path(tmp) / "clipped.yaml"
                path.write_text(text)
                cases = []
                for seed in (1, 2, 3):
                    d = simulate(str(path), seconds, SIM_RATE, seed=seed, profile=prof)
                    n = d.meta["sensor_errors"]["gyroscope"]["saturated_samples"]
                    m = {lab: metrics.rmse_deg(q, d.ref_q) for lab, q in rows(d, d.gyr, np.radians(lim))}
                    cases.append((f"seed {seed}, {100 * n / len(d):.1f} % clip", m))
                table(f"simulator: {title} at {SIM_RATE:g} Hz, gyro range ±{lim:g} °/s", cases)
    folder = Path(args.folder)
    files = [p for p in sorted(folder.glob("*.hdf5")) if p.name[:2] in TRIALS]
    if not files:
        print(f"\nno BROAD trials {', '.join(TRIALS)} under {folder}: BROAD part skipped")
    for share in (float(s) for s in args.share.split(",")):
        cases = []
        for p in files:
            d = load(p)
            g, lim = clip(d.gyr, share)
            m = {lab: metrics.rmse_deg(q, d.ref_q, d.movement) for lab, q in rows(d, g, lim)}
            cases.append((f"{p.name[:2]} at ±{np.degrees(lim):.0f} °/s", m))
        if cases:
            table(f"BROAD, gyro clipped so {100 * share:g} % of samples are at the limit", cases)
    print()
    print(broad.machine())
    return 0


if __name__ == "__main__":
    sys.exit(main())
