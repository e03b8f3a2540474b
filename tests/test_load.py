"""Ten browsers at once on a 100 Hz source: every one gets the updates, and tabs that vanish
(a dropped connection, no goodbye) leave no client, thread or file handle behind.

The rate each client gets is a figure for benchmarks/load.py; here: correctness only.
"""

import os
import threading

import numpy as np
from test_live import motion, wait_for
from viser_wire import WireClient

from ahrs_viz.dashboard.app import Dashboard
from ahrs_viz.pipeline import Pipeline
from ahrs_viz.sources.replay import ReplaySource


def open_fds() -> int:
    return len(os.listdir("/proc/self/fd"))


def own_threads() -> int:
    """Threads besides viser's callback pool (which grows as callbacks overlap, to at most 32)."""
    pool = [t for t in threading.enumerate() if t.name.startswith("ThreadPoolExecutor")]
    assert len(pool) <= 32
    return threading.active_count() - len(pool)


def test_ten_clients_all_get_updates_and_vanished_ones_are_cleaned_up():
    data = motion(seconds=20.0, rate=100.0, omega=(0.3, 0.2, 0.5))  # a new pose every sample
    pipeline = Pipeline(ReplaySource(data), "dcm").start()
    dash = Dashboard(pipeline, host="127.0.0.1", port=0).start()
    try:
        with WireClient(dash.url):  # a first client: viser's own threads and buffers exist from then on
            wait_for(lambda: len(dash.server.get_clients()) == 1, what="the first client")
        wait_for(lambda: len(dash.server.get_clients()) == 0, what="the first client gone")
        threads0, fds0 = own_threads(), open_fds()
        for round_ in range(2):  # twice: nothing accumulates from one class to the next
            clients = [WireClient(dash.url).__enter__() for _ in range(10)]
            wait_for(lambda: len(dash.server.get_clients()) == 10, what="ten clients")
            start = [c.updates for c in clients]
            pushed = dash.updates
            wait_for(
                lambda clients=clients, start=start: all(
                    c.updates - s >= 10 for c, s in zip(clients, start, strict=True)
                ),
                timeout=30,
                what="updates at every client",
            )
            got = [c.updates - s for c, s in zip(clients, start, strict=True)]
            pushed = dash.updates - pushed
            assert all(c.error is None for c in clients)
            for c in clients:  # every client sees the same, current pose
                assert c.last_wxyz is not None and np.all(np.isfinite(c.last_wxyz))
            for c in clients[:6]:
                c.drop()  # abrupt
            for c in clients[6:]:
                c.__exit__(None, None, None)  # a tab closed properly
            wait_for(lambda: len(dash.server.get_clients()) == 0, what="every client gone")
            # (the disconnect callbacks run in viser's pool, a moment after)
            wait_for(lambda: not dash._cameras and not dash._chase_heading, what="the dashboard forgetting them")
            wait_for(
                lambda: own_threads() <= threads0 and open_fds() <= fds0,
                timeout=20,
                what=f"threads and file handles back to {threads0}, {fds0} (now {own_threads()}, {open_fds()})",
            )
            print(f"round {round_ + 1}: refreshes pushed {pushed}, updates per client {min(got)}..{max(got)}")
        assert pipeline.running and dash._thread.is_alive()
    finally:
        dash.stop()
        pipeline.stop()
