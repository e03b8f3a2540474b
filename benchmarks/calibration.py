"""Magnetometer calibration: ellipsoid fit against the sketch's min/max, over how much of the sphere
the samples cover, on synthetic data with a known distortion and on the BROAD trials.

    python benchmarks/calibration.py [--broad DIR]

Prints the figures behind the refusal thresholds in docs/calibration.md. Never part of the tests.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from ahrs_viz import rotation as rot  # noqa: E402
from ahrs_viz.sensors import calibration as cal  # noqa: E402

FIELD = 48.0
DIP = math.radians(60.0)
EARTH = FIELD * np.array([math.cos(DIP), 0.0, math.sin(DIP)])
HARD = np.array([12.0, -7.5, 20.0])
_R = rot.quat_to_dcm(rot.quat_from_axis_angle([1.0, 2.0, 3.0], 0.7))
DIST = _R @ np.diag([1.15, 0.95, 0.88]) @ _R.T
TRUE_S = np.linalg.inv(DIST) / np.cbrt(np.linalg.det(np.linalg.inv(DIST)))


def machine() -> str:
    return (
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"numpy {np.__version__}"
    )


def cap_run(cap_deg: float, rng, n=3000, noise=0.25):
    """Attitudes whose body-frame field lies within ``cap_deg`` of one body direction."""
    axis = np.array([0.3, 0.5, 0.8]) / np.linalg.norm([0.3, 0.5, 0.8])
    qs, got = [], 0
    while got < n:
        q = rot.quat_normalize(rng.normal(size=(20000, 4)))
        b = np.einsum("nji,j->ni", rot.quat_to_dcm(q), EARTH / FIELD)
        q = q[b @ axis >= math.cos(math.radians(cap_deg))]
        qs.append(q)
        got += len(q)
    q = np.vstack(qs)[:n]
    body = np.einsum("nji,j->ni", rot.quat_to_dcm(q), EARTH)
    return body @ DIST.T + HARD + rng.normal(scale=noise, size=body.shape), q


def heading_rms(mag, q) -> float:
    return math.degrees(float(np.sqrt(np.mean(cal.heading_errors(mag, q) ** 2))))


def synthetic() -> None:
    print(
        f"synthetic: |B| = {FIELD} µT, dip 60°, hard iron {HARD} µT, soft iron axes 1.15/0.95/0.88 turned 0.7 rad, "
        "noise 0.25 µT per axis, 3000 samples; 5 runs per row, mean"
    )
    print(
        f"{'cap':>5} {'coverage':>9} | {'ellipsoid: |Δh|/B':>18} {'ΔS':>7} {'heading°':>9} | "
        f"{'min/max: |Δh|/B':>16} {'heading°':>9}"
    )
    rng = np.random.default_rng(0)
    for cap in (45, 60, 75, 90, 105, 120, 150, 180):
        rows = []
        for _ in range(5):
            raw, q = cap_run(cap, rng)
            e = cal.fit_ellipsoid(raw, min_coverage=0, max_residual=1)
            S = e.S / np.cbrt(np.linalg.det(e.S))
            lo, hi = raw.min(axis=0), raw.max(axis=0)
            r = (hi - lo) / 2
            mm_h = (hi + lo) / 2
            mm = (raw - mm_h) / r
            rows.append(
                (
                    e.coverage,
                    np.linalg.norm(e.h - HARD) / FIELD,
                    np.linalg.norm(S - TRUE_S) / np.linalg.norm(TRUE_S),
                    heading_rms(e.apply(raw), q),
                    np.linalg.norm(mm_h - HARD) / FIELD,
                    heading_rms(mm, q),
                )
            )
        m = np.mean(rows, axis=0)
        print(f"{cap:>4}° {m[0]:>9.2f} | {m[1]:>17.2%} {m[2]:>7.2%} {m[3]:>9.2f} | {m[4]:>15.2%} {m[5]:>9.2f}")
    raw, _ = cap_run(180, rng, n=20000)
    t0 = time.perf_counter()
    for _ in range(5):
        cal.fit_ellipsoid(raw)
    print(f"ellipsoid fit of 20000 samples: {(time.perf_counter() - t0) / 5 * 1e3:.1f} ms")


def broad(folder: Path) -> None:
    from ahrs_viz import formats

    files = sorted(folder.glob("*.hdf5"))
    if not files:
        print(f"(no BROAD trials under {folder})")
        return
    print(
        "\nBROAD trials (their magnetometer comes already calibrated: the accepted fits find at most 2 µT of "
        "hard iron):\nthe compass heading against the optical reference, roll/pitch from the reference, constant "
        "offset removed, RMS°"
    )
    print(f"{'trial':<36} {'coverage':>9} {'residual':>9} {'raw':>7} {'ellipsoid':>10} {'min/max':>8}  refused")
    for f in files:
        d = formats.load(f)
        ok = np.all(np.isfinite(d.ref_q), axis=1)
        lo, hi = d.mag.min(axis=0), d.mag.max(axis=0)
        mm = (d.mag - (hi + lo) / 2) / ((hi - lo) / 2)

        def rms(m, ok=ok, d=d):  # this file's mask and reference
            return math.degrees(float(np.sqrt(np.mean(cal.heading_errors(m[ok], d.ref_q[ok], True) ** 2))))

        try:
            cal.fit_ellipsoid(d.mag)
            why = ""
        except cal.CalibrationError as err:
            why = str(err).split(":")[0]
        try:
            e = cal.fit_ellipsoid(d.mag, min_coverage=0, max_residual=1)
            fit = f"{e.coverage:>9.2f} {e.residual / e.field:>9.1%} {rms(d.mag):>7.2f} {rms(e.apply(d.mag)):>10.2f}"
        except cal.CalibrationError:
            fit = f"{'—':>9} {'—':>9} {rms(d.mag):>7.2f} {'—':>10}"
        print(f"{f.name[:36]:<36} {fit} {rms(mm):>8.2f}  {why}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--broad", type=Path, default=ROOT.parent / "shared" / "data" / "broad")
    args = p.parse_args()
    print(f"machine: {machine()}\n")
    synthetic()
    broad(args.broad)


if __name__ == "__main__":
    main()
