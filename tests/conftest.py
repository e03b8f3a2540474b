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
SLOW_MODULES = {"test_dashboard_browser.py", "test_replay_browser.py", "test_soak.py"}


def pytest_collection_modifyitems(config, items):
    """The tests marked ``slow`` run last, so that a broken unit shows within the first minutes; the
    order within each group stays as collected."""
    for item in items:
        if item.path.name in SLOW_MODULES:
            item.add_marker(pytest.mark.slow)
    items.sort(key=lambda item: item.get_closest_marker("slow") is not None)
