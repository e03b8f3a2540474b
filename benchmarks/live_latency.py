"""How fast the live path is: from start to the board's attitude, and what an unplug costs.

Through the fake device (a pseudo-terminal), for each protocol:

- ``first attitude``: from creating the serial source until the pipeline's estimate is within 1° of
  the board's true roll, pitch and yaw (what the dashboard then shows on its next refresh); roll and
  pitch only for Razor's ``#YPRAG``, which has no magnetometer (the host's 6-axis heading is relative);
- ``unplug 1 s``: the longest gap in the recorded data around a 1.0 s unplug;
- ``cli to url``: from starting ``ahrs-viz live --serial PATH --no-browser`` until it prints the
  dashboard's address (Python start, imports, the viser server);
- ``line arrival -> pose queued``: p50 and p99 from the reader getting a line to the dashboard
  queueing the pose it gives (a raw board at 100 Hz, the default filter, one browser client), beside
  the machine's floor measured in the same run: a bare reader thread -> queue -> thread over the
  same pseudo-terminal (benchmarks/speed.py's ``live_run`` and ``bare_handoff``), and their ratio;
- ``after a 1 s unplug``: a Razor board's p90 error over the 3 s after the gap, re-acquired at the
  gap and (for comparison) integrating across it;
- ``stalled host``: a Pololu board at its 50 Hz loop whose lines are held back 0.3 s every 2 s
  and then delivered at once (what a stalled host reads), recorded by the serial source and decoded
  from the recording as ``process`` does: the default filter's RMS error against the truth with
  the device clock, with the same samples at their exact device times, and with the host receive
  times as sample times (how it was before the device clock).

    python benchmarks/live_latency.py [--seconds S]
"""

from __future__ import annotations

import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from ahrs_viz import rotation as rot
from ahrs_viz.formats import recording
from ahrs_viz.pipeline import Pipeline
from ahrs_viz.samples import GRAVITY, ImuData
from ahrs_viz.sensors import profiles
from ahrs_viz.sensors.protocols import ENCODERS
from ahrs_viz.sources.fake_device import FakeDevice
from ahrs_viz.sources.serial import SerialSource

TRUTH = np.radians([20.0, -10.0, 60.0])
FIELD = np.array([20.0, 0.0, 40.0])


def still(seconds=10.0, rate=100.0) -> ImuData:
    n = int(seconds * rate)
    R = rot.euler_to_dcm(*TRUTH)
    return ImuData(
        t=np.arange(n) / rate,
        gyr=np.zeros((n, 3)),
        acc=np.tile(R.T @ [0, 0, -GRAVITY], (n, 1)),
        mag=np.tile(R.T @ FIELD, (n, 1)),
    )


def encoder(protocol, **kw):
    profile = profiles.shipped_profile("minimu9-v5") if protocol == "raw" else profiles.default_profile(protocol)
    return ENCODERS[protocol](profile, field_ut=float(np.linalg.norm(FIELD)), **kw)


def first_attitude(link: Path, enc, heading: bool = True) -> tuple[float, float]:
    def close(q) -> bool:
        e = rot.quat_to_euler(q)
        err = np.degrees(np.abs(rot.wrap_angle(e - TRUTH)))
        return bool(np.all(err < 1.0) if heading else np.all(err[:2] < 1.0))

    with FakeDevice(enc, still(), link) as fake:
        rec = link.with_suffix(".rec")
        t0 = time.monotonic()
        source = SerialSource(str(link), "auto", record=rec)
        pipeline = Pipeline(source, "dcm").start()
        try:
            while True:
                s = pipeline.latest()
                if s.samples and close(s.q):
                    first = time.monotonic() - t0
                    break
                if time.monotonic() - t0 > 30:
                    first = float("nan")
                    break
                time.sleep(0.002)
            fake.unplug()
            time.sleep(1.0)
            fake.replug()
            n = pipeline.latest().samples
            while pipeline.latest().samples < n + 20 and time.monotonic() - t0 < 60:
                time.sleep(0.01)
        finally:
            pipeline.stop()
    t = np.array([e.t for e in recording.read_recording(rec).entries if e.kind == "L"])
    return first, float(np.max(np.diff(t)))


def cli_to_url(link: Path) -> float:
    with FakeDevice(encoder("pololu"), still(), link):
        t0 = time.monotonic()
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "ahrs_viz",
                "live",
                "--serial",
                str(link),
                "--no-browser",
                "--port",
                "0",
                "--no-record",
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
            env=dict(os.environ, PYTHONUNBUFFERED="1"),
        )
        try:
            for line in proc.stdout:
                if "dashboard at" in line:
                    return time.monotonic() - t0
            return float("nan")
        finally:
            proc.terminate()
            proc.wait(15)


def stalled_host(link: Path, seconds: float) -> dict:
    """RMS error (°) of the default filter on a stalled host's recording: device clock, exact device
    times, host receive times."""
    from ahrs_viz import fusion
    from ahrs_viz.estimator import Estimator
    from ahrs_viz.sensors.device import Device
    from ahrs_viz.sim import simulate

    period = 0.02
    data = simulate("desk", seconds + 30.0, 1.0 / period, seed=5)
    enc = encoder("pololu")
    rec = link.with_suffix(".rec")
    with FakeDevice(enc, data, link, loop=False, stall=0.3, stall_every=2.0) as fake:
        source = SerialSource(str(link), "pololu", record=rec).start()
        time.sleep(seconds)
        source.close()
        first = fake.opened_at_frame[-1]
    entries = [e for e in recording.read_recording(rec).entries if e.kind in "LB"]
    dev = Device("pololu", profiles.default_profile("pololu"))
    samples, rows, t_host = [], [], []
    k = -1  # the data line's number since the board booted: the row of the data it was made from
    for e in entries:
        if e.payload.startswith(b"!"):
            k += 1
        r = dev.feed(e.payload, e.t)
        if r.sample is not None and r.sample.gyr is not None:
            samples.append(r.sample)
            rows.append(first + k)
            t_host.append(e.t)
    got = ImuData.from_samples(samples)
    truth = data.ref_q[np.array(rows)]

    def rms(t) -> float:
        d = got.slice(0, len(got))
        d.t = np.asarray(t, dtype=float)
        q = Estimator(fusion.create("default")).run(d)[0]
        e = np.degrees(rot.quat_angle(rot.quat_multiply(q, rot.quat_conjugate(truth))))
        return float(np.sqrt(np.mean(e[len(e) // 10 :] ** 2)))  # after the start-up

    return {
        "clock": rms(got.t),
        "device": rms(np.array(rows) * period),
        "host": rms(t_host),
        "n": len(got),
        "bursts": int((np.diff(t_host) < 1e-4).sum()),
    }


def after_unplug(link: Path) -> dict:
    """p90 error (°) of the default filter in the 3 s after a 1 s unplug of a Razor board (sensor
    frames), decoded from the recording as ``process`` does: re-acquired at the gap, and not."""
    from ahrs_viz import fusion
    from ahrs_viz.estimator import Estimator
    from ahrs_viz.sensors.device import Device
    from ahrs_viz.sim import simulate

    data = simulate("desk", 40.0, 50.0, seed=6)
    rec = link.with_suffix(".rec")
    with FakeDevice(encoder("razor", mode="sensors"), data, link, loop=False) as fake:
        source = SerialSource(str(link), "razor", record=rec).start()
        time.sleep(6.0)
        fake.unplug()
        time.sleep(1.0)
        fake.replug()
        time.sleep(4.0)
        source.close()
        opened = list(fake.opened_at_frame)
    dev = Device("razor", profiles.default_profile("razor"))
    samples, rows = [], []
    seg, k, seen = -1, 0, False
    for e in recording.read_recording(rec).entries:
        if e.kind == "E":
            if e.payload.startswith(b"connected "):
                seg, k = seg + 1, 0
                if seen:
                    dev.mark_gap()
            continue
        seen = True
        r = dev.feed(e.payload, e.t)
        if r.sample is not None and r.sample.gyr is not None:
            samples.append(r.sample)
            rows.append(opened[seg] + k)
        if e.payload.startswith(b"#G-"):
            k += 1
    got = ImuData.from_samples(samples)
    truth = data.ref_q[np.array(rows)]
    at = int(np.flatnonzero(got.gap)[0]) if got.gap is not None else len(got)
    window = slice(at, at + 150)

    def p90(d) -> float:
        q = Estimator(fusion.create("default")).run(d)[0]
        e = np.degrees(rot.quat_angle(rot.quat_multiply(q, rot.quat_conjugate(truth))))
        return float(np.percentile(e[window], 90))

    plain = got.slice(0, len(got))
    plain.gap = None
    return {"reacquired": p90(got), "not": p90(plain), "gaps": 0 if got.gap is None else int(got.gap.sum())}


def latency(seconds: float) -> tuple[dict, dict]:
    sys.path.insert(0, str(Path(__file__).parent))
    import speed

    return speed.live_run(1, seconds), speed.bare_handoff(seconds)


def main() -> None:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="length of the latency and stall runs (default 10)")
    args = ap.parse_args()
    print(
        f"machine: {platform.node()} {platform.machine()} {platform.processor() or ''} {os.cpu_count()} CPUs, "
        f"Python {platform.python_version()}, {platform.system()} {platform.release()}"
    )
    print(f"{'protocol':<22} {'first attitude (ms)':>20} {'unplug 1 s: gap (s)':>20}")
    with tempfile.TemporaryDirectory() as tmp:
        for name, enc in (
            ("pololu AN", encoder("pololu")),
            ("pololu ANG only", encoder("pololu", analogs=False)),
            ("razor #YPR", encoder("razor")),
            ("razor #YPRAG", encoder("razor", mode="yprag")),
            ("raw (minimu9-v5)", encoder("raw")),
        ):
            link = Path(tmp) / name.replace(" ", "_").replace("(", "").replace(")", "").replace("#", "")
            first, gap = first_attitude(link, enc, heading=name != "razor #YPRAG")
            print(f"{name:<22} {first * 1000:>20.0f} {gap:>20.2f}")
        print(f"cli start to dashboard url: {cli_to_url(Path(tmp) / 'cli'):.2f} s")
        st = stalled_host(Path(tmp) / "stalled", max(args.seconds, 10.0))
        print(
            f"stalled host (0.3 s every 2 s, {st['n']} samples, {st['bursts']} lines within 0.1 ms of the one "
            f"before): RMS error {st['clock']:.2f}° with the device clock, {st['device']:.2f}° at the exact device "
            f"times ({(st['clock'] / st['device'] - 1) * 100:+.0f} %), {st['host']:.2f}° with host receive times"
        )
        un = after_unplug(Path(tmp) / "unplug")
        print(
            f"after a 1 s unplug (razor sensor frames, {un['gaps']} gap marked): p90 error over the next 3 s "
            f"{un['reacquired']:.2f}° re-acquired, {un['not']:.2f}° integrating across the gap"
        )
    live, floor = latency(args.seconds)
    print(
        f"line arrival -> pose queued: p50 {live['p50']:.2f} ms, p99 {live['p99']:.2f} ms ({live['n']} samples); "
        f"floor here (bare reader thread -> queue -> thread, same pty): p50 {floor['p50']:.2f} ms, "
        f"p99 {floor['p99']:.2f} ms; ratio p50 {live['p50'] / floor['p50']:.1f}x, p99 {live['p99'] / floor['p99']:.1f}x"
    )


if __name__ == "__main__":
    main()
