"""A test-sized soak: the live path (fake board at 20x real time, serial source, recording, pipeline,
dashboard with a browser client) with unplugs and garbage keeps its threads and open files flat and its
memory bounded after a warm-up. benchmarks/soak.py runs the long version (a simulated 24 h)."""

import os
import threading
import time

from test_live import encoder, motion, wait_for
from viser_wire import WireClient

from ahrs_viz.dashboard.app import Dashboard
from ahrs_viz.formats import recording
from ahrs_viz.pipeline import Pipeline
from ahrs_viz.sources.fake_device import FakeDevice
from ahrs_viz.sources.serial import SerialSource

SPEEDUP = 20.0  # (benchmarks/soak.py: 50x; here the suite shares two cores with it)


def rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6


def resources() -> tuple[int, int]:
    pool = sum(t.name.startswith("ThreadPoolExecutor") for t in threading.enumerate())  # viser's, bounded
    return threading.active_count() - pool, len(os.listdir("/proc/self/fd"))


def test_an_accelerated_live_session_keeps_threads_files_and_memory_flat(tmp_path):
    t0 = time.monotonic()

    def fast():  # the board's clock: SPEEDUP seconds of data every real second
        return t0 + SPEEDUP * (time.monotonic() - t0)

    link, rec = tmp_path / "tty", tmp_path / "soak.rec"
    fake = FakeDevice(
        encoder("raw"), motion(seconds=60.0, omega=(0.2, 0.1, 0.3)), link, clock=fast, garbage=0.02
    ).start()
    source = SerialSource(str(link), "raw", record=rec)
    pipeline = Pipeline(source, "default").start()
    dash = Dashboard(pipeline, host="127.0.0.1", port=0).start()
    samples = []
    try:
        with WireClient(dash.url) as client:
            wait_for(lambda: source.status()["samples"] > 1000, timeout=30, what="samples")
            for second in range(6):
                if second % 2 == 1:  # unplugged every other second
                    fake.unplug()
                    wait_for(lambda: source.status()["state"].startswith("waiting"), what="waiting")
                    fake.replug()
                    wait_for(lambda: source.status()["state"] == "connected", what="connected")
                time.sleep(0.7)
                samples.append((resources(), rss_mb(), source.status()["samples"], client.updates))
            assert client.error is None
        assert pipeline.running and not pipeline.latest().error
    finally:
        dash.stop()
        pipeline.stop()
        fake.stop()
    warm = samples[2:]  # after the warm-up: numba, viser and the buffers are all there
    print("threads, fds, RSS MB, samples, browser updates:", [(r, round(m, 1), n, u) for r, m, n, u in samples])
    assert len({r for r, _, _, _ in warm}) == 1, samples  # threads and open files exactly flat
    assert warm[-1][1] - warm[0][1] < 15.0, samples  # memory: no growth with the samples (allocator noise)
    assert warm[-1][2] - warm[0][2] > 1000  # and the session did go on (up to 2000 samples/s)
    assert warm[-1][3] > warm[0][3]  # and so did the browser's updates
    assert source.status()["reconnects"] == 3
    assert len(recording.read_recording(rec).entries) > warm[-1][2]
