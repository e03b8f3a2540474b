"""Speed (issue 9): every figure beside its target and the peers measured in the same run.

    python benchmarks/speed.py [--quick] [--soak-hours 24] [--soak-speedup 50] [--live-seconds 10]
                               [--retries 2] [--only throughput,process,replay,live,startup,soak] [--csv X.csv]

Figures, each printed with the 1-minute load average at the moment it was measured (the machine
may be shared: a timing that misses its target is measured again, up to --retries times, once the
load has settled; every attempt is printed):

- batch throughput, samples per CPU second of the thread (steadier than wall time on a shared
  machine) of each filter's own batch ``run`` over arrays (as VQF's ``updateBatch``; warm: each
  filter's one-time load printed apart) for every registered filter
  over the 8 BROAD trials concatenated (best of 5 runs; the default also through
  ``batch.run_filter``, which process and eval call); the default filter in turn with VQF's C++ ``updateBatch`` on the
  same samples in the same process, and their ratio (issue 22: >= 1.5 x); the other filters
  against 2 M samples/s; imufusion (per-sample C calls from Python) and ahrs.Madgwick over the
  first 50,000 samples beside;
- ``ahrs-viz process`` of a 1-hour 100 Hz plain CSV (the simulator's airshow, 360,000 rows with
  truth and temperature) to an estimates CSV, the whole process from start to exit, warm (fastest
  and median of 3), its CPU time, and the split of that same run (``process --timings``):
  start-up (the interpreter, the imports, the filter's one-time load, the exit: what is left of
  the whole), read, filter, write; beside the floor (``cat`` of the file, ``python -c pass``,
  ``python -c 'import numpy'``);
- replay of the same file ready to scrub: a fresh process importing ``ahrs_viz.replay`` and
  returning from ``open_replay(path)`` (the ``replay`` branch); "not available yet" until it is;
- line arrival -> pose queued for the browser at 100 Hz, p50/p99: a fake board (raw protocol,
  pseudo-terminal, its own process) read by ``SerialSource`` (arrival = the reader's clock when the
  line came in), the pipeline with the default filter and the dashboard; the pose is queued by
  dashboard/pose.py. With 1 and 5 websocket clients (another process, tests/viser_wire.py);
- pose updates reaching each browser per second, from those same runs;
- start-up: ``ahrs-viz demo`` until it prints its address and until a client sees the model move,
  on a warm numba cache, and the first run after install: the wheel ``pip install .`` builds (in
  pip's isolated build environment, as on a fresh machine; setup.py compiles the kernels into it)
  unpacked with its bytecode compiled, run with an empty NUMBA_CACHE_DIR: ``process`` of a BROAD
  trial with the default filter (target < 4 s; beside it the same from the source checkout, where
  everything compiles on first use), then the demo and ``process`` of the hour CSV with the
  default and the ekf filter;
- a 24-hour session at 100 Hz, accelerated (benchmarks/soak.py): RSS, threads and open files
  after the warm-up.

--quick: 2 simulated hours of soak and 5 s per live run, for a look; the full run takes about
as long as the soak (24 h at 50x: 29 minutes) plus 3 minutes.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(ROOT / "tests"))

import broad  # noqa: E402  (the peers' wrappers and the machine line)
import soak  # noqa: E402

RUNS = 5  # warm runs per throughput figure, the best counted
PEER_SAMPLES = 50_000
TARGETS = {
    "vs_vqf": 1.5,
    "other": 2_000_000,
    "process": 1.5,
    "replay": 3.0,
    "latency_p99": 2.0,
    "updates": 50.0,
    "demo": 5.0,
    "first": 4.0,
}
PEER_LABELS = {"vqf": "VQF C++ batch", "imufusion": "imufusion", "madgwick": "ahrs.Madgwick"}
LOAD_SETTLED = 1.5  # retry a missed timing once the 1-minute load average is below this (or after a wait)


def load1() -> float:
    return os.getloadavg()[0]


def wait_for_quiet(max_wait: float = 120.0) -> None:
    t0 = time.monotonic()
    while load1() > LOAD_SETTLED and time.monotonic() - t0 < max_wait:
        time.sleep(5.0)


class Table:
    def __init__(self) -> None:
        self.rows: list[tuple] = []

    def add(self, figure: str, target: str, measured: str, ok: bool | None, peers: str = "", load: float | None = None):
        verdict = "" if ok is None else ("met" if ok else "MISSED")
        self.rows.append((figure, target, measured, verdict, peers, "" if load is None else f"{load:.1f}"))
        print(
            f"  {figure}: {measured} (target {target}) {verdict}"
            + (f"; peers {peers}" if peers else "")
            + (f"; load {load:.1f}" if load is not None else ""),
            flush=True,
        )

    def print(self) -> None:
        head = ("figure", "target", "measured", "", "peers in the same run; notes", "load")
        w = [max(len(str(r[k])) for r in self.rows + [head]) for k in range(len(head))]
        line = "  ".join(f"{{:<{x}}}" for x in w)
        print()
        print(line.format(*head))
        print("  ".join("-" * x for x in w))
        for r in self.rows:
            print(line.format(*r))


def retried(measure, ok, retries: int):
    """measure() -> (value, load); again after the load settles while ok(value) fails. All attempts."""
    attempts = [measure()]
    while not ok(attempts[-1][0]) and len(attempts) <= retries:
        wait_for_quiet()
        attempts.append(measure())
    return attempts


def fmt_rate(r: float) -> str:
    return f"{r / 1e6:.2f} M/s" if r >= 1e6 else f"{r / 1e3:.0f} k/s"


# ----------------------------------------------------------------------------- batch throughput


def concatenated(trials):
    """The trials one after the other as one ImuData (each shifted in time to follow the last, one
    sample period apart), and the IMU's own axes of the same samples for the peers."""
    import dataclasses

    from ahrs_viz.formats.broad import BROAD_TO_FRD

    parts, t_end = [], 0.0
    for d in trials:
        parts.append(d.t - d.t[0] + t_end)
        t_end = parts[-1][-1] + 1.0 / d.sample_rate
    stack = {f: np.concatenate([getattr(d, f) for d in trials]) for f in ("gyr", "acc", "mag")}
    data = dataclasses.replace(
        trials[0], t=np.concatenate(parts), ref_q=None, movement=None, temp=None, speed=None, **stack
    )
    native = tuple(np.ascontiguousarray(stack[f] @ BROAD_TO_FRD) for f in ("gyr", "acc", "mag"))
    return data, native


def thread_seconds(fn) -> float:
    """CPU seconds of this thread in ``fn()``: both loops run on the calling thread, and its CPU
    time holds still on a shared machine where wall time does not (other work preempting it)."""
    t0 = time.thread_time()
    fn()
    return time.thread_time() - t0


def throughput(table: Table, retries: int) -> None:
    from ahrs_viz import batch, formats, fusion

    folder = Path(os.environ.get("AHRS_VIZ_SHARED", ROOT.parent / "shared")) / "data" / "broad"
    files = sorted(folder.glob("*.hdf5"))
    if not files:
        table.add("batch throughput", "", f"no BROAD trials in {folder}", None)
        return
    data, native = concatenated([formats.load(p) for p in files])
    print(
        f"batch throughput: {len(files)} BROAD trials concatenated, {len(data)} samples, best of {RUNS} warm runs "
        "each, ours and the peers in turn in this process",
        flush=True,
    )
    names = ["default"] + [n for n in fusion.FILTERS if n != fusion.resolve("default")]
    for n in names:
        print(f"  {n}: one-time load (numba, the compiled kernel) {batch.warm_up(n, data):.2f} s", flush=True)
    have_vqf = bool(broad.version("vqf"))

    def ours_and_vqf(name):
        def measure():
            mine, theirs = [], []
            for _ in range(RUNS):  # in turn, so that a burst of load hits both alike
                filt = fusion.create(name)
                mine.append(thread_seconds(lambda f=filt: f.run(data.t, data.gyr, data.acc, data.mag)))
                if have_vqf and name == "default":
                    from vqf import VQF

                    v = VQF(1.0 / data.sample_rate)
                    theirs.append(thread_seconds(lambda v=v: v.updateBatch(*native)))
            rate = len(data) / min(mine)
            return rate, load1(), (len(data) / min(theirs) if theirs else None)

        return measure

    others = []
    for key in ("imufusion", "madgwick"):  # per-sample from Python: over the first PEER_SAMPLES only
        dist, runner, _ = broad.PEERS[key]
        if broad.version(dist):
            part = data.slice(0, PEER_SAMPLES)
            sec = runner(part, tuple(a[:PEER_SAMPLES] for a in native), True)[1]
            others.append(f"{PEER_LABELS[key]} {fmt_rate(PEER_SAMPLES / sec)} (first {PEER_SAMPLES} samples)")
    for name in names:
        if name == "default":
            attempts = [ours_and_vqf(name)()]
            while len(attempts) <= retries and (
                attempts[-1][2] is None or attempts[-1][0] < TARGETS["vs_vqf"] * attempts[-1][2]
            ):
                wait_for_quiet()
                attempts.append(ours_and_vqf(name)())
            best = max(attempts, key=lambda a: a[0] / a[2] if a[2] else a[0])
            rate, load, vqf = best
            ratio = rate / vqf if vqf else float("nan")
            note = (
                ""
                if len(attempts) == 1
                else " (attempts: "
                + ", ".join(f"{a[0] / a[2]:.2f} x" if a[2] else fmt_rate(a[0]) for a in attempts)
                + ")"
            )
            via = len(data) / min(batch.run_filter(name, data)[1] for _ in range(RUNS))
            others.insert(
                0, f"through batch.run_filter (the Estimator's input checks, as process and eval) {fmt_rate(via)}"
            )
            table.add(
                f"batch throughput, default ({fusion.resolve('default')}) vs VQF C++ updateBatch",
                f">= {TARGETS['vs_vqf']:g} x VQF",
                f"{fmt_rate(rate)} vs {fmt_rate(vqf) if vqf else '-'}: {ratio:.2f} x{note}",
                vqf is not None and ratio >= TARGETS["vs_vqf"],
                "; ".join(others),
                load,
            )
            continue
        attempts = retried(lambda n=name: ours_and_vqf(n)()[:2], lambda r: r >= TARGETS["other"], retries)
        rate, load = max(attempts)
        note = "" if len(attempts) == 1 else " (attempts: " + ", ".join(fmt_rate(a) for a, _ in attempts) + ")"
        table.add(
            f"batch throughput, {name}",
            f">= {fmt_rate(TARGETS['other'])}",
            fmt_rate(rate) + note,
            rate >= TARGETS["other"],
            "",
            load,
        )


# ----------------------------------------------------------------------------- process and replay


def hour_csv(folder: Path) -> Path:
    from ahrs_viz.formats import plain_csv
    from ahrs_viz.sim import simulate

    path = folder / "airshow_1h_100hz.csv"
    t0 = time.perf_counter()
    plain_csv.write_csv(path, simulate("airshow", seconds=3600.0, rate=100.0, seed=1))
    print(f"made {path.name}: {path.stat().st_size / 1e6:.0f} MB in {time.perf_counter() - t0:.0f} s", flush=True)
    return path


# An installed package has its bytecode compiled (pip does it at install): the processes timed here
# may write theirs too, whatever PYTHONDONTWRITEBYTECODE the caller's shell has.
USER_ENV = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def timed(cmd, env=None, cwd=None) -> float:
    t0 = time.perf_counter()
    subprocess.run(
        cmd,
        check=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=USER_ENV if env is None else env,
        cwd=cwd,
    )
    return time.perf_counter() - t0


def timed_run(cmd) -> tuple[float, float, str]:
    """(wall s, CPU s of the child, its stderr)."""
    import resource

    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    p = subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=USER_ENV)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime), p.stderr


def process_floor(csv: Path) -> str:
    """What any process meets here: the file's bytes read (cat to /dev/null), Python started and
    numpy imported, each the best of 3."""
    cat = min(timed(["cat", str(csv)]) for _ in range(3))
    bare = min(timed([sys.executable, "-c", "pass"]) for _ in range(3))
    numpy_ = min(timed([sys.executable, "-c", "import numpy"]) for _ in range(3))
    return f"floor: cat the file {cat:.2f} s, python -c pass {bare:.2f} s, python -c 'import numpy' {numpy_:.2f} s"


def split_of(wall: float, cpu: float, stderr: str) -> str:
    """The run's own --timings line, and the start-up as what is left of the whole (the interpreter,
    the imports, the filter's one-time load, the exit)."""
    import re

    line = next((x for x in stderr.splitlines() if "timings:" in x), "")
    m = re.search(r"read ([\d.]+) s, filter ([\d.]+) s inside .* one-time load ([\d.]+) s, write ([\d.]+) s", line)
    if not m:
        return f"(no timings line: {stderr.strip()[-200:]})"
    read, inside, kernel, write = (float(x) for x in m.groups())
    startup = wall - read - inside - write
    return (
        f"start-up {startup:.2f} s (of which the filter's one-time load {kernel:.2f} s), read {read:.2f} s, "
        f"filter {inside:.2f} s, write {write:.2f} s; CPU {cpu:.2f} s"
    )


def process_figure(table: Table, csv: Path, retries: int) -> None:
    out = csv.with_name("estimates.csv")
    cmd = [sys.executable, "-m", "ahrs_viz", "process", str(csv), "--output", str(out), "--force", "--timings"]
    timed(cmd)  # the numba cache and the file in the page cache, as a user's second run
    floor = process_floor(csv)
    print(f"  {floor}", flush=True)

    def measure():
        runs = [timed_run(cmd) for _ in range(3)]
        fastest = min(runs)
        return fastest[0], load1(), statistics.median(r[0] for r in runs), fastest

    attempts = [measure()]
    while attempts[-1][0] > TARGETS["process"] and len(attempts) <= retries:
        wait_for_quiet()
        attempts.append(measure())
    best, load, median, (wall, cpu, err) = min(attempts)
    note = "" if len(attempts) == 1 else " (attempts: " + ", ".join(f"{a[0]:.2f} s" for a in attempts) + ")"
    table.add(
        "process, 1 h 100 Hz CSV -> estimates CSV, whole process, warm",
        f"<= {TARGETS['process']:g} s",
        f"{best:.2f} s (median of 3 {median:.2f} s){note}",
        best <= TARGETS["process"],
        f"{split_of(wall, cpu, err)}; {floor}",
        load,
    )


REPLAY = """
import sys, time
t0 = time.perf_counter()
from ahrs_viz.replay import open_replay
session = open_replay(sys.argv[1])
print(time.perf_counter() - t0)
"""

PARTS = """
import sys, time
t0 = time.perf_counter()
from ahrs_viz import batch, formats
d = formats.load(sys.argv[1])
batch.run_filter("default", d)
print(time.perf_counter() - t0)
"""


def replay_figure(table: Table, csv: Path, retries: int) -> None:
    spec = importlib.util.find_spec("ahrs_viz.replay")
    available = spec is not None and "open_replay" in Path(spec.origin).read_text()
    parts = float(
        subprocess.run([sys.executable, "-c", PARTS, str(csv)], capture_output=True, text=True, check=True).stdout
    )
    parts_text = f"what it relies on (fresh process: import, read, default filter): {parts:.2f} s"
    if not available:
        table.add(
            "replay, same file, ready to scrub",
            f"<= {TARGETS['replay']:g} s",
            "not available yet",
            None,
            parts_text,
            load1(),
        )
        return

    def measure():
        t0 = time.perf_counter()
        inner = float(
            subprocess.run(
                [sys.executable, "-c", REPLAY, str(csv)], capture_output=True, text=True, check=True
            ).stdout.split()[-1]
        )
        return time.perf_counter() - t0, load1(), inner

    attempts = [measure()]
    while attempts[-1][0] > TARGETS["replay"] and len(attempts) <= retries:
        wait_for_quiet()
        attempts.append(measure())
    best = min(attempts)
    table.add(
        "replay, same file, ready to scrub (process start to open_replay done)",
        f"<= {TARGETS['replay']:g} s",
        f"{best[0]:.2f} s (open_replay {best[2]:.2f} s)",
        best[0] <= TARGETS["replay"],
        parts_text,
        best[1],
    )


# ----------------------------------------------------------------------------- the live path


def device_process(link: str, ready, stop) -> None:
    soak.device_process(link, 100.0, 1.0, ready, stop)


@contextlib.contextmanager
def fake_board(ctx):
    """A fake raw board at 100 Hz in its own process (``ctx``: a multiprocessing context) on a
    pseudo-terminal: yields (a temporary folder, the port's path); stopped on leaving."""
    with tempfile.TemporaryDirectory() as tmp:
        link = str(Path(tmp) / "tty")
        ready, stop = ctx.Event(), ctx.Event()
        dev = ctx.Process(target=device_process, args=(link, ready, stop), daemon=True)
        dev.start()
        ready.wait(120)
        try:
            yield tmp, link
        finally:
            stop.set()
            dev.join(10)


def live_run(n_clients: int, seconds: float) -> dict:
    import logging

    logging.getLogger("viser").setLevel(logging.WARNING)
    import multiprocessing as mp

    from ahrs_viz.commands.serve import freeze_startup_objects
    from ahrs_viz.dashboard.app import Dashboard
    from ahrs_viz.pipeline import Pipeline
    from ahrs_viz.sources.serial import SerialSource

    class TimedSerial(SerialSource):
        """Notes each sample's line arrival (the reader's clock when the line came in)."""

        def __init__(self, *a, **kw):
            super().__init__(*a, **kw)
            self.arrival: dict[float, float] = {}
            self._now = 0.0

        def _handle(self, line, t_abs):
            self._now = t_abs
            super()._handle(line, t_abs)

        def _put(self, sample):
            self.arrival[sample.t] = self._now
            if len(self.arrival) > 4096:
                self.arrival.pop(next(iter(self.arrival)))
            super()._put(sample)

    ctx = mp.get_context("spawn")
    with fake_board(ctx) as (tmp, link):
        source = TimedSerial(link, "raw", record=Path(tmp) / "live.rec")
        pipeline = Pipeline(source, "default")
        dash = Dashboard(pipeline, host="127.0.0.1", port=0)
        freeze_startup_objects()  # as 'ahrs-viz live' does before it starts
        pipeline.start()
        latencies: list[float] = []
        lock = threading.Lock()

        def pushed(s, queued):
            a = source.arrival.get(s.t) if s is not None else None
            if a is not None:
                with lock:
                    latencies.append(queued - a)

        dash.pose.on_push = pushed
        dash.start()
        q = ctx.Queue()
        stop_clients = ctx.Event()
        cl = ctx.Process(target=soak.clients_process, args=(dash.url, n_clients, stop_clients, q), daemon=True)
        cl.start()
        time.sleep(3.0)  # connected, past the initial scene, the filter settled
        with lock:
            latencies.clear()
        t = os.times()
        c0, w0 = t.user + t.system, time.monotonic()
        time.sleep(seconds)
        t = os.times()
        cpu = (t.user + t.system - c0) / (time.monotonic() - w0) * 100.0
        with lock:
            lat = np.array(latencies) * 1000.0
        stop_clients.set()
        rates = q.get(timeout=30)
        cl.join(10)
        dash.stop()
        pipeline.stop()
    return {
        "p50": float(np.percentile(lat, 50)),
        "p99": float(np.percentile(lat, 99)),
        "max": float(lat.max()),
        "n": len(lat),
        "rates": rates,
        "cpu": cpu,
        "load": load1(),
    }


def bare_handoff(seconds: float) -> dict:
    """The floor any Python reader/pipeline pair meets on this machine: the same fake board over a
    pty, a thread reading lines (os.read) and putting each line's arrival time in a queue, another
    thread taking it: no decoding, no filter, no viser. And a sleeping process's 1 ms wake-ups, the
    machine's own scheduling jitter."""
    import multiprocessing as mp
    import queue
    import select

    ctx = mp.get_context("spawn")
    with fake_board(ctx) as (tmp, link):
        fd = os.open(link, os.O_RDONLY | os.O_NOCTTY | os.O_NONBLOCK)
        q: queue.Queue = queue.Queue()
        lat: list[float] = []
        done = threading.Event()

        def reader():
            buf = b""
            while not done.is_set():
                r, _, _ = select.select([fd], [], [], 0.1)
                if not r:
                    continue
                try:
                    buf += os.read(fd, 4096)
                except BlockingIOError:
                    continue
                now = time.monotonic()
                while b"\n" in buf:
                    _, buf = buf.split(b"\n", 1)
                    q.put(now)

        def consumer():
            while not done.is_set():
                try:
                    a = q.get(timeout=0.1)
                except queue.Empty:
                    continue
                lat.append(time.monotonic() - a)

        threads = [threading.Thread(target=reader, daemon=True), threading.Thread(target=consumer, daemon=True)]
        for t in threads:
            t.start()
        sleeper = subprocess.Popen([sys.executable, "-c", SLEEPER, str(seconds + 2)], stdout=subprocess.PIPE, text=True)
        time.sleep(2.0)
        lat.clear()
        time.sleep(seconds)
        done.set()
        for t in threads:
            t.join(2)
        os.close(fd)
        wake = [float(x) for x in sleeper.communicate(timeout=30)[0].split()]
    a = np.array(lat) * 1000.0
    return {
        "p50": float(np.percentile(a, 50)),
        "p99": float(np.percentile(a, 99)),
        "wake_p99": wake[0],
        "wake_over2": wake[1],
    }


SLEEPER = """
import sys, time
over = []
end = time.monotonic() + float(sys.argv[1])
while time.monotonic() < end:
    t = time.monotonic(); time.sleep(0.001); over.append(time.monotonic() - t - 0.001)
over.sort()
print(over[int(0.99 * len(over))] * 1000, sum(o > 0.002 for o in over) / len(over) * 100)
"""


def live_figures(table: Table, seconds: float, retries: int) -> None:
    from ahrs_viz.dashboard.pose import POSE_HZ

    print(
        f"live: raw protocol at 100 Hz over a pty, default filter, pose feed at {POSE_HZ:g} Hz, {seconds:g} s per run",
        flush=True,
    )
    floor = bare_handoff(seconds)
    floor_text = (
        f"floor here: a bare reader thread -> queue -> thread over the same pty p50 {floor['p50']:.2f} / "
        f"p99 {floor['p99']:.2f} ms; a sleeping process's 1 ms wake-up p99 {floor['wake_p99']:.2f} ms "
        f"({floor['wake_over2']:.1f} % late by over 2 ms)"
    )
    print(f"  {floor_text}", flush=True)
    for n in (1, 5):

        def measure(n=n):
            r = live_run(n, seconds)
            return r["p99"], r["load"], r

        attempts = [measure()]
        while (attempts[-1][0] > TARGETS["latency_p99"] or min(attempts[-1][2]["rates"]) < TARGETS["updates"]) and len(
            attempts
        ) <= retries:
            wait_for_quiet()
            attempts.append(measure())
        best = min(attempts, key=lambda a: a[0])
        r = best[2]
        note = "" if len(attempts) == 1 else " (attempts p99: " + ", ".join(f"{a[0]:.2f}" for a in attempts) + " ms)"
        table.add(
            f"line arrival -> pose queued at 100 Hz, {n} client(s)",
            f"p99 <= {TARGETS['latency_p99']:g} ms",
            f"p50 {r['p50']:.2f} / p99 {r['p99']:.2f} / max {r['max']:.1f} ms over {r['n']} poses{note}",
            r["p99"] <= TARGETS["latency_p99"],
            f"CPU {r['cpu']:.0f} % of a core; {floor_text}",
            best[1],
        )
        rates = max((a[2]["rates"] for a in attempts), key=min)
        table.add(
            f"pose updates reaching each browser, {n} client(s)",
            f">= {TARGETS['updates']:g}/s",
            f"{np.mean(rates):.1f}/s (slowest {min(rates):.1f})",
            min(rates) >= TARGETS["updates"],
            "",
            best[1],
        )


# ----------------------------------------------------------------------------- start-up


MOVING = 30  # pose updates a client must have had for the model to count as moving (0.5 s at 60/s)


def demo_start(env=None, timeout: float = 180.0, cwd=None) -> tuple[float, float]:
    """Seconds from launching ``ahrs-viz demo`` to its address line, and until a client has had
    MOVING pose updates (the first sample's pose comes before the filter's step has run)."""
    from viser_wire import WireClient

    env = dict(USER_ENV if env is None else env, PYTHONUNBUFFERED="1")
    t0 = time.monotonic()
    proc = subprocess.Popen(
        [sys.executable, "-m", "ahrs_viz", "demo", "--no-browser", "--port", "0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        env=env,
        cwd=cwd,
    )
    try:
        url = None
        for line in proc.stdout:
            if "dashboard at" in line:
                url = line.split("dashboard at", 1)[1].split()[0]
                break
        served = time.monotonic() - t0
        if url is None:
            return float("nan"), float("nan")
        with WireClient(url) as c:
            while c.updates < MOVING and time.monotonic() - t0 < timeout:
                time.sleep(0.01)
        return served, time.monotonic() - t0
    finally:
        proc.terminate()
        proc.wait(20)


def startup_figures(table: Table, csv: Path, retries: int) -> None:
    demo_start()  # warm: caches filled

    def measure():
        served, pose = demo_start()
        return served, load1(), pose

    attempts = [measure()]
    while attempts[-1][2] > TARGETS["demo"] and len(attempts) <= retries:
        wait_for_quiet()
        attempts.append(measure())
    served, load, pose = min(attempts, key=lambda a: a[2])
    table.add(
        "demo serves, warm cache (address printed / model moving at a client)",
        f"<= {TARGETS['demo']:g} s",
        f"{served:.2f} s / {pose:.2f} s",
        pose <= TARGETS["demo"],
        "",
        load,
    )
    with tempfile.TemporaryDirectory() as tmp:
        load = load1()
        site, note = installed_copy(Path(tmp))
        table.add(
            "the package build (pip wheel ., isolated, as pip install . does)", "once, at install", note, None, "", load
        )
        wait_for_quiet()  # (the build loaded both cores)
        cold_figures(table, csv, site, Path(tmp), retries)


def installed_copy(folder: Path) -> tuple[Path | None, str]:
    """The package as ``pip install .`` installs it on a fresh machine: the wheel pip builds in its
    isolated build environment (where setup.py compiles the kernels into the package), unpacked,
    its bytecode compiled as pip does. (None, why) when pip cannot build it."""
    import compileall
    import shutil
    import zipfile

    env = {k: v for k, v in USER_ENV.items() if k not in ("PYTHONPATH", "NUMBA_CACHE_DIR")}
    src = folder / "src"  # a copy: pip builds in the tree it is given (build/, *.egg-info)
    junk = (".git", "build", "*.egg-info", "__pycache__", "_compiled", ".*_cache", ".hypothesis")
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(*junk))
    t0 = time.perf_counter()
    r = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", str(src), "--no-deps", "-q", "-w", str(folder / "wheel")],
        capture_output=True,
        text=True,
        env=env,
    )
    build_s = time.perf_counter() - t0
    wheels = sorted((folder / "wheel").glob("*.whl"))
    if r.returncode != 0 or not wheels:
        return (
            None,
            f"pip wheel failed ({(r.stderr.strip().splitlines() or ['?'])[-1]}): timing the source checkout only",
        )
    site = folder / "site"
    with zipfile.ZipFile(wheels[0]) as z:
        z.extractall(site)
        shipped = sum(1 for n in z.namelist() if "/_compiled/" in n and n.endswith(".nbc"))
    compileall.compile_dir(str(site), quiet=1)
    return site, f"{build_s:.0f} s, the kernels compiled into the wheel: {shipped} functions"


def cold_figures(table: Table, csv: Path, site: Path | None, tmp: Path, retries: int) -> None:
    """The first runs with an empty numba cache: after ``pip install .`` (``site``) and from a
    source checkout (everything compiles on first use)."""

    def cold_env(cache: str, installed: bool) -> dict:
        env = dict(USER_ENV, NUMBA_CACHE_DIR=cache)  # pip compiles the bytecode at install; numba's is empty
        if installed:
            env["PYTHONPATH"] = str(site)
        return env

    where = {True: tmp, False: None}  # the installed copy runs outside the checkout (python -m takes the cwd first)
    broad = sorted((Path(os.environ.get("AHRS_VIZ_SHARED", ROOT.parent / "shared")) / "data" / "broad").glob("*.hdf5"))
    if broad:
        out = tmp / "cold_broad.csv"

        def first(installed: bool):
            def measure():
                with tempfile.TemporaryDirectory() as cache:
                    cmd = [sys.executable, "-m", "ahrs_viz", "process", str(broad[0]), "-o", str(out), "--force"]
                    return timed(cmd, cold_env(cache, installed), where[installed]), load1()

            return measure

        kinds = ([True] if site is not None else []) + [False]
        for installed in kinds:
            attempts = retried(first(installed), lambda s: s < TARGETS["first"], retries if installed else 0)
            seconds, load = min(attempts)
            label = "after pip install ." if installed else "from a source checkout (everything compiles)"
            table.add(
                f"first process of a BROAD trial ({broad[0].stem}) {label}, empty numba cache",
                f"< {TARGETS['first']:g} s" if installed else "none, beside it",
                f"{seconds:.1f} s"
                + ("" if len(attempts) == 1 else f" (attempts {', '.join(f'{a[0]:.1f}' for a in attempts)})"),
                seconds < TARGETS["first"] if installed else None,
                "the build compiled the kernels: loaded" if installed else "the default filter's kernel compiles once",
                load,
            )
    installed = site is not None
    with tempfile.TemporaryDirectory() as cache:
        cold = cold_env(cache, installed)
        served, pose = demo_start(cold, cwd=where[installed])
        out = tmp / "cold.csv"
        cmd = [sys.executable, "-m", "ahrs_viz", "process", str(csv), "-o", str(out), "--force"]
        p_default = timed(cmd, cold, where[installed])
        p_ekf = timed(cmd + ["--filter", "ekf"], cold, where[installed])
        p_again = timed(cmd, cold, where[installed])
    table.add(
        "first run after install (empty numba cache" + (")" if installed else "; a source checkout: no pip install)"),
        "reasonable",
        f"demo: address {served:.1f} s, model moving {pose:.1f} s; process: default {p_default:.1f} s, "
        f"then ekf {p_ekf:.1f} s, then default again {p_again:.1f} s",
        None,
        "the kernels the build compiled, loaded" if installed else "each kernel compiles once, on its first use",
        load1(),
    )


# ----------------------------------------------------------------------------- soak


def soak_figure(table: Table, hours: float, speedup: float) -> None:
    print(f"soak: {hours:g} h simulated at 100 Hz, {speedup:g}x ({hours * 3600 / speedup / 60:.0f} min)", flush=True)
    r = soak.soak(
        hours=hours,
        speedup=speedup,
        rate=100.0,
        clients=1,
        every_min=max(10.0, hours * 60 / 24),
        out=lambda s: print("    " + s, flush=True),
    )
    g = r["growth"]
    rows = r["rows"]
    table.add(
        f"{hours:g} h session at 100 Hz ({speedup:g}x soak)",
        "RSS bounded, no growth after warm-up",
        f"RSS {rows[-1]['rss']:.0f} MB, growth after warm-up {g['rss']:+.1f} MB ({r['slope_mb_per_h']:+.2f} MB/h), "
        f"threads {g['threads']:+d}, open files {g['files']:+d}, {rows[-1]['samples']} samples",
        r["flat"],
        "",
        load1(),
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="2 simulated hours of soak, 5 s per live run")
    ap.add_argument("--soak-hours", type=float, default=None, help="simulated hours of soak (default 24)")
    ap.add_argument("--soak-speedup", type=float, default=50.0, help="soak speed-up over real time (default 50)")
    ap.add_argument("--live-seconds", type=float, default=None, help="seconds per live run (default 10)")
    ap.add_argument("--retries", type=int, default=2, help="re-measure a missed timing this many times (default 2)")
    ap.add_argument(
        "--csv",
        type=Path,
        default=None,
        help="the 1-hour CSV to use (default: simulated here, 1-2 minutes; its estimates are written beside it)",
    )
    ap.add_argument(
        "--only",
        default="throughput,process,replay,live,startup,soak",
        help="comma-separated parts to run (default all)",
    )
    args = ap.parse_args(argv)
    parts = {p.strip() for p in args.only.split(",")}
    hours = args.soak_hours if args.soak_hours is not None else (2.0 if args.quick else 24.0)
    live_s = args.live_seconds if args.live_seconds is not None else (5.0 if args.quick else 10.0)
    print("machine:", broad.machine(), flush=True)
    table = Table()
    with tempfile.TemporaryDirectory() as tmp:
        csv = None
        if parts & {"process", "replay", "startup"}:
            csv = hour_csv(Path(tmp)) if args.csv is None else args.csv
        if "throughput" in parts:
            throughput(table, args.retries)
        if "process" in parts:
            process_figure(table, csv, args.retries)
        if "replay" in parts:
            replay_figure(table, csv, args.retries)
        if "live" in parts:
            live_figures(table, live_s, args.retries)
        if "startup" in parts:
            startup_figures(table, csv, args.retries)
        if "soak" in parts:
            soak_figure(table, hours, args.soak_speedup)
    table.print()
    print("\nmachine:", broad.machine())
    return 0


if __name__ == "__main__":
    sys.exit(main())
