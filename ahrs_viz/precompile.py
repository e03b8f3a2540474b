"""Compile the package's kernels into the package itself, for the build (``setup.py``) to ship.

    AHRS_VIZ_COMPILE_INTO_PACKAGE=1 python -m ahrs_viz.precompile [FILTER ...]

With :data:`.jitcache.BUILD_ENV` set, every function compiled in this process is written to the
``_compiled`` folder beside its source (:func:`.jitcache.shipped_folder`) instead of the user's
numba cache; an installed package then loads them on its first run instead of compiling them.
Compiled here: each named filter's batch loop (the one ``process``, ``eval`` and ``replay`` run;
the same types whatever the input, ``KernelFilter.run`` makes them so) and its one-sample step
(the live path), no names: every registered filter; and the CSV writer's number formatter.
Machine code is for this machine's CPU and this numba: a wheel taken elsewhere finds it does not
match and compiles on first use, as without it.
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np


def compile_filter(name: str) -> None:
    """Compile filter ``name``'s batch loop and its one-sample step (a few samples through each)."""
    from . import jit
    from .fusion import create

    n = 4
    t = np.arange(n) * 0.01
    gyr = np.zeros((n, 3))
    acc = np.tile([0.0, 0.0, -9.8], (n, 1))
    mag = np.tile([20.0, 0.0, 40.0], (n, 1))
    create(name).run(t, gyr, acc, mag)
    live = create(name)
    for i in range(n):  # the live path: its first steps start the compile of the one-sample step
        live.update(t[i], gyr[i], acc[i], mag[i])
    for w in list(getattr(jit, "_warmers", {}).values()):  # (jit.Warmer: compiling in the background)
        w._thread.join()  # (a failed compile leaves it unready: the error, not a wait forever)
        if w.error is not None:
            raise w.error


def main(argv: list[str] | None = None) -> int:
    from .formats.fixed_text import format_fixed
    from .fusion import FILTERS, resolve
    from .jitcache import BUILD_ENV

    if not os.environ.get(BUILD_ENV):
        print(f"precompile: set {BUILD_ENV}=1 (it writes into the package)", file=sys.stderr)
        return 2
    names = [resolve(n) for n in (sys.argv[1:] if argv is None else argv)] or list(FILTERS)
    format_fixed(np.zeros((2, 3)), [3, 3, 3], ["%.3f"] * 3)
    for name in names:
        t0 = time.perf_counter()
        compile_filter(name)
        print(f"precompile: {name} {time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
