"""Compiles the package's numba kernels into their on-disk cache, for tests/conftest.py to run in a
background process at the start of a session.

On a fresh install the cache is empty and the first test (or CLI subprocess) needing a filter's
kernel compiles it, seconds of CPU apiece, one after another. Started at the session's start on the
machine's other core, this fills the cache meanwhile and the tests load the kernels from it. It only
speeds the suite up: a kernel it has not reached yet is compiled by whoever needs it, as without it,
and its failures are no test's (the tests that use a kernel report them).
"""

from __future__ import annotations

import numpy as np


def main() -> None:
    from ahrs_viz import fusion, jit
    from ahrs_viz.commands.eval import _warm
    from ahrs_viz.formats.fixed_text import format_fixed

    format_fixed(np.zeros((2, 3)), [3, 3, 3], ["%.3f"] * 3)
    _warm(list(fusion.FILTERS))  # the batch kernels first: most tests and every CLI command run them
    for name in fusion.FILTERS:  # then the one-sample steps the live path takes
        f = fusion.create(name)
        live = getattr(f, "_live", None)
        if live is None:
            continue
        live(start=True)
        for w in list(jit._warmers.values()):
            w.wait()


if __name__ == "__main__":
    main()
