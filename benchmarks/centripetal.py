"""The speed channel: the default filter and the dcm on the aircraft maneuvers without a speed, with the
simulator's GPS-like speed (5 Hz, 0.1 m/s noise: the ``speed_mps`` column) and with the true speed.

    python benchmarks/centripetal.py [--rate HZ] [--seed N]

One pass of each maneuver (Table 1 sensors, the demo's ``airshow`` last). Figures: total error
against the truth (BROAD's angle between estimate and truth), RMS and maximum, in degrees.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

from ahrs_viz import fusion, metrics
from ahrs_viz.sim.simulator import Simulator

MANEUVERS = ("level", "turn", "loop", "aileron-roll", "climb-descent", "figure-eight", "airshow")
FILTERS = ("default", "dcm")


def machine() -> str:
    load = " ".join(f"{x:.1f}" for x in os.getloadavg())
    return (f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, load {load}, "
            f"Python {platform.python_version()}")


def errors(q, ref):
    e = np.rad2deg(metrics.error_angles(q, ref)["total"])
    return float(np.sqrt(np.mean(e ** 2))), float(e.max())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rate", type=float, default=100.0)
    ap.add_argument("--seed", type=int, default=3)
    a = ap.parse_args()
    print(f"machine: {machine()}")
    print(f"one pass of each maneuver at {a.rate:g} Hz, seed {a.seed}; total error (deg) RMS / max")
    print(f"{'maneuver':<14} {'s':>6} {'filter':<8} {'no speed':>15} {'GPS-like speed':>15} {'true speed':>15}"
          f" {'µs/sample':>10}")
    for name in MANEUVERS:
        d = Simulator(name, a.rate, seed=a.seed).run(10 ** 7, until_pass_end=True)
        for k, fname in enumerate(FILTERS):
            cells = []
            t0 = time.perf_counter()
            for speed in (None, d.speed, d.meta["speed"]):
                f = fusion.create(fname)
                q = f.run(d.t, d.gyr, d.acc, d.mag) if speed is None else f.run(d.t, d.gyr, d.acc, d.mag, speed=speed)
                rms, mx = errors(q, d.ref_q)
                cells.append(f"{rms:6.2f} / {mx:6.2f}")
            us = (time.perf_counter() - t0) / (3 * len(d)) * 1e6
            lead = f"{name:<14} {d.duration:6.1f}" if k == 0 else " " * 21
            print(f"{lead} {fname:<8} " + " ".join(f"{c:>15}" for c in cells) + f" {us:10.2f}")


if __name__ == "__main__":
    main()
