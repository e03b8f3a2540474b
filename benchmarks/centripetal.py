"""The speed channel: the default filter and the dcm on the aircraft maneuvers without a speed, with the
simulator's GPS-like speed (5 Hz, 0.1 m/s noise: the ``speed_mps`` column), with what a receiver says
(the simulator's NMEA at 5 Hz, 10 m position noise): its raw ground speed (RMC), and the position
track's speed (``ahrs_viz.fusion.track``, causal, as live) without and with its along-track
acceleration ``v̇`` taken off the accelerometer's x, and with the true speed. ``throttle`` (level
flight whose speed changes, written here: the shipped maneuvers hold theirs) is where ``v̇`` matters.

    python benchmarks/centripetal.py [--rate HZ] [--seed N] [--gps-noise M] [--maneuvers a,b]

One pass of each maneuver (Table 1 sensors, the demo's ``airshow`` last). Figures: total error
against the truth (BROAD's angle between estimate and truth), RMS and maximum, in degrees.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

from ahrs_viz import fusion, metrics
from ahrs_viz.batch import attach_gps, run_estimator
from ahrs_viz.estimator import Estimator
from ahrs_viz.sensors.gps import attach_track, decode_lines
from ahrs_viz.sim.gps import simulated_receiver
from ahrs_viz.sim.simulator import Simulator

MANEUVERS = ("level", "turn", "loop", "aileron-roll", "climb-descent", "figure-eight", "airshow", "throttle")
# The shipped maneuvers hold their speed (v̇ ≈ 0); this one changes it, at the autopilot's 3 m/s².
THROTTLE = """description: level flight with throttle changes, 50 -> 80 -> 35 -> 50 m/s
vehicle: aircraft
start: {speed_mps: 50, altitude_m: 300, heading_deg: 0}
segments:
  - level: {duration_s: 10}
  - level: {duration_s: 20, speed_mps: 80}
  - level: {duration_s: 25, speed_mps: 35}
  - level: {duration_s: 20, speed_mps: 50}
"""
FILTERS = ("default", "dcm")


def machine() -> str:
    load = " ".join(f"{x:.1f}" for x in os.getloadavg())
    return (
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, load {load}, "
        f"Python {platform.python_version()}"
    )


def errors(q, ref):
    e = np.rad2deg(metrics.error_angles(q, ref)["total"])
    return float(np.sqrt(np.mean(e**2))), float(e.max())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rate", type=float, default=100.0)
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--gps-noise", type=float, default=10.0, help="the receiver's position noise, m (default 10)")
    ap.add_argument("--maneuvers", default=",".join(MANEUVERS), help="comma-separated (default all aircraft ones)")
    a = ap.parse_args()
    print(f"machine: {machine()}")
    print(
        f"one pass of each maneuver at {a.rate:g} Hz, seed {a.seed}, receiver 5 Hz with {a.gps_noise:g} m noise; "
        "total error (deg) RMS / max"
    )
    cols = ("no speed", "GPS-like speed", "receiver RMC", "track", "track + v̇", "true speed")
    print(f"{'maneuver':<14} {'s':>6} {'filter':<8} " + " ".join(f"{c:>15}" for c in cols) + f" {'µs/sample':>10}")
    tmp = tempfile.TemporaryDirectory()
    throttle = Path(tmp.name) / "throttle.yaml"
    throttle.write_text(THROTTLE)
    for name in a.maneuvers.split(","):
        sim = Simulator(str(throttle) if name == "throttle" else name, a.rate, seed=a.seed)
        d = sim.run(10**7, until_pass_end=True)
        nmea = decode_lines(simulated_receiver(d, sim.maneuver.environment, sim.gps_rng, noise_m=a.gps_noise))
        rmc = attach_track(d, nmea)
        tracked = attach_gps(d, nmea)
        runs = (d.speed, None, rmc.speed, tracked.speed, None, d.meta["speed"])
        for k, fname in enumerate(FILTERS):
            cells = []
            t0 = time.perf_counter()
            for j, speed in enumerate(runs):
                est = Estimator(fusion.create(fname))
                if j == 1:  # no speed at all
                    data = dataclasses.replace(d, speed=None)
                elif j == 4:  # the track's speed and v̇, as --gps FILE.nmea hands them to the filters
                    data = tracked
                else:
                    data = dataclasses.replace(d, speed=speed, speed_dot=None)
                q, _ = run_estimator(est, data)
                rms, mx = errors(q, d.ref_q)
                cells.append(f"{rms:6.2f} / {mx:6.2f}")
            cells = [cells[1], cells[0]] + cells[2:]
            us = (time.perf_counter() - t0) / (len(runs) * len(d)) * 1e6
            lead = f"{name:<14} {d.duration:6.1f}" if k == 0 else " " * 21
            print(f"{lead} {fname:<8} " + " ".join(f"{c:>15}" for c in cells) + f" {us:10.2f}")


if __name__ == "__main__":
    main()
