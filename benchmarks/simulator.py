"""The simulator: its speed, the noise terms measured back from a static run, and every registered
filter's error on every shipped maneuver (Table 1 sensors, then a rest in level flight or still).

    python benchmarks/simulator.py [--rate HZ] [--seed N] [--hours H]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import platform
import tempfile
import time

import numpy as np

from ahrs_viz import fusion, metrics
from ahrs_viz.sim import load_maneuver, load_profile, maneuver_names, simulate
from ahrs_viz.sim.allan import allan_deviation, noise_terms
from ahrs_viz.sim.simulator import Simulator

REST_S = 20.0


def machine() -> str:
    return f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}"


def allan_table(hours: float, seed: int) -> None:
    p = load_profile()
    steady = dataclasses.replace(p, thermometer=dataclasses.replace(p.thermometer, warmup_c=0.0))
    t0 = time.perf_counter()
    d = simulate("static", hours * 3600, 10, seed=seed, profile=steady)
    print(f"\nstatic run: {hours:g} h at 10 Hz in {time.perf_counter() - t0:.1f} s; Allan fit vs the profile")
    print(
        f"{'sensor':<14} {'N (SI/√Hz)':>12} {'Table 1':>12} {'ratio':>6}   {'σ_b(300 s) meas.':>17} "
        f"{'Table 1':>10} {'ratio':>6}"
    )
    for name, col, unit in (("gyroscope", "gyr", "°/h"), ("accelerometer", "acc", "mg"), ("magnetometer", "mag", "nT")):
        spec = getattr(p, name).spec()
        taus, adev, cl = allan_deviation(getattr(d, col), 10.0)
        keep = cl >= 10
        n, k = noise_terms(taus[keep], adev[keep], cl[keep])
        scale = {"°/h": math.degrees(1) * 3600, "mg": 1000 / 9.80665, "nT": 1000}[unit]
        bi, bi_ref = k * math.sqrt(300) * scale, spec.bias_instability * scale
        print(
            f"{name:<14} {n:12.4g} {spec.noise_density:12.4g} {n / spec.noise_density:6.3f}   "
            f"{bi:13.3f} {unit:<3} {bi_ref:10.3f} {bi / bi_ref:6.3f}"
        )


def maneuvers_table(rate: float, seed: int) -> None:
    folder = tempfile.mkdtemp()
    print(f"\nfilters on the maneuvers at {rate:g} Hz, seed {seed}: total error (deg), then after {REST_S:g} s at rest")
    print(f"{'maneuver':<14} {'s':>6} {'sim µs/sample':>14} {'filter':<10} {'RMS':>7} {'max':>7} {'after':>7}")
    for name in maneuver_names():
        if name == "static":
            continue
        m = load_maneuver(name)
        rest = "level" if m.vehicle.kind == "aircraft" else "still"
        path = os.path.join(folder, f"{name}.yaml")
        with open(path, "w") as f:
            start = {k: v for k, v in dataclasses.asdict(m.start).items() if v is not None}
            f.write(
                f"vehicle: {m.vehicle.kind}\nstart: {json.dumps(start)}\nsegments:\n"
                f"  - include: {name}\n  - {rest}: {{duration_s: {REST_S}}}\n"
            )
        t0 = time.perf_counter()
        d = Simulator(path, rate, seed=seed).run(10**7, until_pass_end=True)
        us = (time.perf_counter() - t0) / len(d) * 1e6
        for k, fname in enumerate(sorted(fusion.FILTERS)):
            q = fusion.create(fname).run(d.t, d.gyr, d.acc, d.mag)
            e = np.rad2deg(metrics.error_angles(q, d.ref_q)["total"])
            tail = e[d.t > d.t[-1] - 10]
            lead = f"{name:<14} {d.duration:6.1f} {us:14.0f}" if k == 0 else " " * 36
            print(f"{lead} {fname:<10} {np.sqrt(np.mean(e**2)):7.2f} {e.max():7.2f} {tail.max():7.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rate", type=float, default=50.0)
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--hours", type=float, default=6.0)
    a = ap.parse_args()
    print(f"machine: {machine()}")
    allan_table(a.hours, a.seed)
    maneuvers_table(a.rate, a.seed)


if __name__ == "__main__":
    main()
