import os
from pathlib import Path

import pytest
from shared_data import BROAD, HOW_TO, ROOT, SHARED  # noqa: F401 (the tests import them from here)

# A `python -m ahrs_viz` the tests start from the clone's folder imports the installed package, as the
# `ahrs-viz` script does, not the source tree in the current folder (Python 3.11+): the installed one
# has its kernels compiled by the build, the source tree would compile every one again (CI: about a
# minute of CPU). PYTHONPATH and an editable install still point where they did.
os.environ.setdefault("PYTHONSAFEPATH", "1")


def broad_trial(prefix: str) -> Path:
    """Path of the shared BROAD trial whose name starts with ``prefix`` (skips where absent)."""
    matches = sorted(BROAD.glob(f"{prefix}*.hdf5"))
    if not matches:
        pytest.skip(f"BROAD trial {prefix}* not found in {BROAD}: {HOW_TO}")
    return matches[0]


@pytest.fixture
def trial02() -> Path:
    return broad_trial("02_")


# End-to-end modules of 10 s or more (a real browser, a soak) are marked here, in one place, rather
# than in each file (tests/test_readme.py marks its own). `pytest -m "not slow"` leaves them out while working.
SLOW_MODULES = {"test_dashboard_browser.py", "test_dashboard_layout.py", "test_replay_browser.py", "test_soak.py"}


# On xdist workers the browser group is handed out when this share of the other tests is left: about a
# minute of them on one worker, the time the browser tests take on another (2 busy cores).
BROWSER_BEFORE_THE_END = 0.4


def pytest_collection_modifyitems(config, items):
    """The browser tests run last, together, so that one Chromium (``chromium`` below) serves them
    all; those on the still dashboard first, then the replay's, so that each dashboard and its tab
    are made once and live only while used. In one process the other tests marked ``slow`` run just
    before them, so that a broken unit shows within the first minutes. The order within each group
    stays as collected.

    On pytest-xdist workers (addopts: ``--dist loadgroup --no-loadscope-reorder``: handed out in this
    order) the browser tests are one group, run by one worker: one Chromium and each shared tab
    loaded once, not once per worker. A tab costs CPU for as long as its dashboard sends it updates,
    and more, the longer a busy machine makes it take: not at the start, beside the other slow
    tests, the warm-up and the imports, but when ``BROWSER_BEFORE_THE_END`` of the short tests are
    left, which the other worker runs meanwhile. The other slow tests go first, one per free
    worker: a minute-long test left for the end would keep one worker busy while the other has
    nothing left to do."""
    on_workers = hasattr(config, "workerinput")
    for item in items:
        if item.path.name in SLOW_MODULES:
            item.add_marker(pytest.mark.slow)
        if "chromium" in item.fixturenames:
            item.add_marker(pytest.mark.xdist_group("browser"))

    def order(item):
        slow = item.get_closest_marker("slow") is not None
        return (
            "chromium" in item.fixturenames,
            not slow if on_workers else slow,
            "replay_dashboard" in item.fixturenames,
            "replay_page" in item.fixturenames,
        )

    items.sort(key=order)
    if on_workers:  # the browser group where the short tests left after it keep the other worker busy
        browser = [item for item in items if "chromium" in item.fixturenames]
        rest = items[: len(items) - len(browser)]
        at = round(len(rest) * (1.0 - BROWSER_BEFORE_THE_END))
        items[:] = rest[:at] + browser + rest[at:]


_warm_proc = None


def pytest_sessionstart(session):
    """Compile the numba kernels into their on-disk cache in a background process (tests/warm_kernels.py),
    on the other core, while the first tests run: on a fresh install the cache is empty and each kernel's
    first user would compile it in turn. A kernel not reached yet is compiled by its user, as without it."""
    global _warm_proc
    import subprocess
    import sys

    if hasattr(session.config, "workerinput"):
        return  # a pytest-xdist worker: the controlling process started it once for all
    if getattr(session.config.option, "collectonly", False) or os.environ.get("AHRS_VIZ_TEST_NO_WARM"):
        return  # (AHRS_VIZ_TEST_NO_WARM=1: without it, to measure what it saves)
    _warm_proc = subprocess.Popen(
        [sys.executable, str(Path(__file__).with_name("warm_kernels.py"))],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )


def pytest_sessionfinish(session, exitstatus):
    while _KEPT:  # (an interrupted run: no teardown closed them)
        _KEPT.popitem()[1][1]()
    if _warm_proc is not None and _warm_proc.poll() is None:
        _warm_proc.kill()
        _warm_proc.wait()


# --------------------------------------------------------------------------- the browser tests' shared setup
# Starting Chromium takes a second and loading the dashboard in a tab (viser's client, the 3D scene in
# software WebGL) several: the browser tests share one browser, two served dashboards and a loaded tab
# on each, set what they need (a replay's position, a viewport) and leave the settings as they found
# them. They are kept while the tests that follow use them and closed as soon as the next test does
# not (``_KEPT``): a served dashboard and a tab on it cost CPU for as long as they live, visible or
# not (a still dashboard's shown tab about a core of software rendering, a hidden one a third), and
# on an xdist worker other tests follow the browser group. Run in any other order, a resource closed
# early is simply made again by the next test that asks for it.

_KEPT: dict[str, tuple[object, object]] = {}  # fixture name -> (value, close), in the order they were made


def _kept(name: str, make):
    """The value of ``make()`` (a ``(value, close)`` pair) kept across the tests that use ``name``."""
    if name not in _KEPT:
        _KEPT[name] = make()
    value, _ = _KEPT[name]
    if isinstance(value, pytest.skip.Exception):
        raise value  # (Chromium missing: each browser test skips saying why, without retrying)
    return value


@pytest.hookimpl(trylast=True)
def pytest_runtest_teardown(item, nextitem):
    """Close what the next test does not use: a tab before its dashboard and its browser."""
    needed = set(nextitem.fixturenames) if nextitem is not None else set()
    for name in reversed(list(_KEPT)):
        if name not in needed:
            _, close = _KEPT.pop(name)
            close()


def _nothing():
    pass


def _start_chromium():
    from headless import Chromium, ChromiumError, find_chromium

    if find_chromium() is None:
        why = "chromium is not installed (Debian: apt-get install chromium; .ci/run does)"
        return pytest.skip.Exception(why), _nothing
    browser = Chromium(width=1600, height=1000)
    try:
        browser.__enter__()
    except ChromiumError as e:
        return pytest.skip.Exception(f"chromium cannot run here: {e}"), _nothing
    return browser, lambda: browser.__exit__(None, None, None)


@pytest.fixture
def chromium():
    """One headless Chromium for the browser tests (``chromium.tab(w, h)`` opens a tab closed after use);
    skips saying why where Chromium is missing or cannot start."""
    return _kept("chromium", _start_chromium)


def _serve_still():
    import numpy as np
    from dashboard_data import STILL_DEG, still_data

    from ahrs_viz.dashboard.app import Dashboard
    from ahrs_viz.pipeline import Pipeline
    from ahrs_viz.sources.replay import ReplaySource

    data = still_data(*np.deg2rad(STILL_DEG), n=100_000)  # 1000 s: longer than the browser tests
    p = Pipeline(ReplaySource(data), "dcm").start()
    dash = Dashboard(p, host="127.0.0.1", port=0).start()

    def close():
        dash.stop()
        p.stop()

    return dash, close


@pytest.fixture
def still_dashboard():
    """The dashboard of a body held still at ``dashboard_data.STILL_DEG``, live through dcm."""
    return _kept("still_dashboard", _serve_still)


def _loaded_tab(chromium, url: str, width: int, height: int, *shown: str):
    """A tab on ``url`` once each JavaScript condition of ``shown`` holds and the 3D model is drawn,
    and what closes it."""
    from headless import SCENE_DRAWN

    tab = chromium.tab(width, height)
    page = tab.__enter__()
    try:
        page.open(url)
        for condition in (*shown, SCENE_DRAWN):
            page.wait_for(condition, timeout=60)
    except BaseException:
        tab.__exit__(None, None, None)
        raise
    return page, lambda: tab.__exit__(None, None, None)


@pytest.fixture
def still_page(chromium, still_dashboard):
    """A 1600×1000 tab on ``still_dashboard``, its instruments, plots and 3D model drawn."""
    return _kept(
        "still_page",
        lambda: _loaded_tab(
            chromium,
            still_dashboard.url,
            1600,
            1000,
            "document.getElementById('compass-heading') !== null",
            "document.querySelectorAll('.uplot').length >= 5",
        ),
    )


def _serve_replay():
    from replay_data import events_data

    from ahrs_viz.dashboard.app import Dashboard
    from ahrs_viz.replay import Player, session_from_data

    dash = Dashboard(Player(session_from_data(events_data(), ["default"]), playing=False), host="127.0.0.1", port=0)
    dash.start()
    return dash, dash.stop


@pytest.fixture
def replay_dashboard():
    """The dashboard of a replay (tests/replay_data.py's 20 s with a turn, rest and a gap), paused at
    the start; ``.pipeline`` is its Player, which each test puts where it needs it."""
    return _kept("replay_dashboard", _serve_replay)


@pytest.fixture
def replay_page(chromium, replay_dashboard):
    """A 1280×720 tab on ``replay_dashboard``, its timeline, instruments and 3D model drawn."""
    return _kept(
        "replay_page",
        lambda: _loaded_tab(
            chromium,
            replay_dashboard.url,
            1280,
            720,
            "document.getElementById('timeline-status') !== null",
            "document.getElementById('compass-heading') !== null",
        ),
    )
