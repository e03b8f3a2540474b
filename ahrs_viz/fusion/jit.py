"""How the fusion kernels (:mod:`.decoupled_kernel`, :mod:`.kernels`) are compiled, or not.

A kernel module is scalar code written once. Imported normally, its functions are compiled by
``numba.njit(cache=True)`` (machine code, cached on disk next to the source); loaded again by
:func:`load_plain`, the same source runs as plain Python, sample by sample, for tests and
debugging; without numba installed it runs as plain Python too (slow, still correct).
"""

from __future__ import annotations

import importlib.util
import sys


def decorator(plain: bool):
    """``(jit, compiled)``: the decorator a kernel module applies to its functions, and whether it
    compiles."""
    numba = None
    if not plain:
        try:
            import numba
        except ImportError:  # pragma: no cover - numba is a dependency; plain Python still works
            numba = None
    if numba is None:
        return (lambda f: f), False
    # error_model="numpy": a division by zero gives inf/NaN (caught by the filters' finiteness checks)
    # instead of raising inside the compiled loop.
    return numba.njit(cache=True, nogil=True, error_model="numpy"), True


def load_plain(name: str, path: str):
    """The kernel module ``name`` (source file ``path``) loaded again as plain Python."""
    plain = name + "_reference"
    if plain in sys.modules:
        return sys.modules[plain]
    spec = importlib.util.spec_from_file_location(plain, path)
    mod = importlib.util.module_from_spec(spec)
    mod._PLAIN = True
    sys.modules[plain] = mod
    spec.loader.exec_module(mod)
    return mod
