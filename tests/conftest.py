import os
from pathlib import Path

import pytest
from shared_data import BROAD, HOW_TO, ROOT, SHARED  # noqa: F401 (the tests import them from here)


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


def pytest_collection_modifyitems(config, items):
    """The tests marked ``slow`` run last, so that a broken unit shows within the first minutes; the
    order within each group stays as collected."""
    for item in items:
        if item.path.name in SLOW_MODULES:
            item.add_marker(pytest.mark.slow)
    items.sort(key=lambda item: item.get_closest_marker("slow") is not None)


_warm_proc = None


def pytest_sessionstart(session):
    """Compile the numba kernels into their on-disk cache in a background process (tests/warm_kernels.py),
    on the other core, while the first tests run: on a fresh install the cache is empty and each kernel's
    first user would compile it in turn. A kernel not reached yet is compiled by its user, as without it."""
    global _warm_proc
    import subprocess
    import sys

    if getattr(session.config.option, "collectonly", False) or os.environ.get("AHRS_VIZ_TEST_NO_WARM"):
        return  # (AHRS_VIZ_TEST_NO_WARM=1: without it, to measure what it saves)
    _warm_proc = subprocess.Popen(
        [sys.executable, str(Path(__file__).with_name("warm_kernels.py"))],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )


def pytest_sessionfinish(session, exitstatus):
    if _warm_proc is not None and _warm_proc.poll() is None:
        _warm_proc.kill()
        _warm_proc.wait()
