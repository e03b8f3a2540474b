"""Where the time of `ahrs-viz replay FILE` goes, on a first launch (an empty numba cache, as after an
install) and on the next one: until the dashboard serves, and until the main filter's estimates are in
(the command serves first and computes them in the background).

    python benchmarks/launch.py [FILE]     (default: the BROAD trial 07 under ../shared/data/broad)

Each stage runs in a fresh process: the imports, reading the file, the session (the filters run
over the whole file: on a first launch this includes compiling them), building the dashboard; then
switching the main filter to mahony as the dashboard does (the call returns at once: 'switch';
its estimates in: 'switched'); then the real command's time to print its address ('serves') and to
say its estimates are ready ('estimates'). The load average is printed beside each figure.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

STAGES = r"""
import time, sys, contextlib, io
t0 = time.perf_counter()
from ahrs_viz.commands import load
from ahrs_viz.replay import Player, session_from_data
from ahrs_viz.dashboard.app import Dashboard
t1 = time.perf_counter()
data = load(sys.argv[1]); t2 = time.perf_counter()
s = session_from_data(data, ["default"], lambda *a: None); t3 = time.perf_counter()
with contextlib.redirect_stdout(io.StringIO()):
    d = Dashboard(Player(s, playing=False), port=0)
t4 = time.perf_counter()
p = d.pipeline
p.set_filter("mahony"); t5 = time.perf_counter()  # the dashboard's switch: returns at once
p.wait(); t6 = time.perf_counter()
with contextlib.redirect_stdout(io.StringIO()):
    d.stop()
print(f"{t1 - t0:.2f} {t2 - t1:.2f} {t3 - t2:.2f} {t4 - t3:.2f} {t5 - t4:.2f} {t6 - t4:.2f}")
"""


def serve_time(file: str, env) -> tuple[float, float]:
    """The real command: seconds until it prints its address, and until its estimates are ready."""
    t0 = time.monotonic()
    p = subprocess.Popen(
        [sys.executable, "-m", "ahrs_viz", "replay", file, "--no-browser", "--port", "0", "--no-compare"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
    )
    served = ready = float("nan")
    try:
        for line in p.stdout:
            if "dashboard at" in line:
                served = time.monotonic() - t0
            elif "estimates ready" in line:
                ready = time.monotonic() - t0
            if served == served and ready == ready:
                break
        return served, ready
    finally:
        p.send_signal(signal.SIGINT)
        try:
            p.wait(20)
        except subprocess.TimeoutExpired:
            p.kill()


def main() -> int:
    root = Path(__file__).resolve().parent.parent
    shared = Path(os.environ.get("AHRS_VIZ_SHARED", root.parent / "shared"))
    file = sys.argv[1] if len(sys.argv) > 1 else str(shared / "data/broad/07_undisturbed_fast_rotation_B.hdf5")
    if not Path(file).exists():
        print(f"{file}: not found (give a file, or set AHRS_VIZ_SHARED)")
        return 1
    print(f"{Path(file).name}; {os.cpu_count()} cores")
    cols = (("imports", 9), ("read", 8), ("session", 9), ("dashboard", 11), ("switch", 8), ("switched", 10))
    print(f"{'':24}" + "".join(f"{c:>{w}}" for c, w in cols) + f"{'serves':>9}{'estimates':>11}   load avg")
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, PYTHONPATH=str(root), NUMBA_CACHE_DIR=cache)
        for label in ("first launch (no cache)", "second launch"):
            out = subprocess.run(
                [sys.executable, "-c", STAGES, file], capture_output=True, text=True, env=env, check=False
            )
            stages = out.stdout.split() if out.returncode == 0 else ["?"] * len(cols)
            if label.startswith("first"):  # the real command, on a fresh cache again
                with tempfile.TemporaryDirectory() as cache2:
                    served, ready = serve_time(file, dict(env, NUMBA_CACHE_DIR=cache2))
            else:
                served, ready = serve_time(file, env)
            la = os.getloadavg()[0]
            print(
                f"{label:24}"
                + "".join(f"{s:>{w}}" for s, (_, w) in zip(stages, cols, strict=False))
                + f"{served:>9.2f}{ready:>11.2f}   {la:.2f}"
            )
    print(
        "seconds; 'session': the filters run eagerly (compiling them on a first launch: numba); 'switch': "
        "the dashboard's switch to mahony returning, 'switched': its estimates in; the real command: 'serves' "
        "until it prints its address, 'estimates' until the main filter's are in"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
