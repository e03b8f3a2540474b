"""Where numba keeps the package's compiled functions: keyed by their sources, and shipped by the build.

A compiled function is looked up in two places, the first that holds it for these sources, this
numba and this machine's CPU wins, and it is compiled (and written to the first) otherwise:

1. the user's numba cache, numba's own places (``NUMBA_CACHE_DIR``, the source's ``__pycache__``,
   the user's cache folder), written by a first use;
2. read-only, a ``_compiled`` folder beside the function's source, filled by the package build
   (``setup.py`` runs :mod:`ahrs_viz.precompile`, which sets :data:`BUILD_ENV`): an installed
   package's first run loads its kernels instead of compiling them (the default filter's batch
   loop: 9 s of CPU on a 2-core machine).

The key is a hash of the source files a caller names (:func:`files_stamp`), not numba's own
(the one file's modification time and size): that changes with an install, and misses an edit of
another file whose code the compiled function has built in.
"""

from __future__ import annotations

import functools
import hashlib
import os
from collections.abc import Callable

SHIPPED = "_compiled"  # the folder beside a source with what the package build compiled from it
BUILD_ENV = "AHRS_VIZ_COMPILE_INTO_PACKAGE"  # set: compile into SHIPPED instead of the user's cache


def shipped_folder(py_file: str) -> str:
    """Where the package build puts the compiled functions of source file ``py_file``."""
    return os.path.join(os.path.dirname(os.path.abspath(py_file)), SHIPPED)


@functools.cache
def _hash(paths: tuple[str, ...], stats: tuple) -> str:
    h = hashlib.sha256()
    for path in paths:
        with open(path, "rb") as f:
            h.update(f.read())
    return h.hexdigest()


def files_stamp(paths: tuple[str, ...]) -> str:
    """A hash of the files' contents, read again when one changes on disk."""
    stats = []
    for path in paths:
        st = os.stat(path)
        stats.append((st.st_mtime_ns, st.st_size))
    return _hash(paths, tuple(stats))


def use_cache(dispatcher, stamp: Callable[[str], str]):
    """``dispatcher`` (numba's, not compiled yet) cached as this module says, keyed by
    ``stamp(source file)``."""
    dispatcher._cache = cache_class(stamp)(dispatcher.py_func)  # what numba's cache=True does, with our places
    return dispatcher


@functools.cache
def cache_class(stamp: Callable[[str], str]) -> type:
    """numba's FunctionCache with the two places, keyed by ``stamp(source file)``."""
    from numba.core import caching

    class Stamp:
        _py_file: str  # set by numba's locator classes this is mixed into

        def get_source_stamp(self):
            return ("ahrs-viz sources", stamp(self._py_file))

    class ShippedLocator(Stamp, caching._CacheLocator):
        """The package's own folder: the same file names wherever the package is installed (numba's
        other places hash the source's full path into theirs)."""

        def __init__(self, py_func, py_file):
            self._py_file = py_file
            self._lineno = py_func.__code__.co_firstlineno

        def get_cache_path(self):
            return shipped_folder(self._py_file)

        def get_disambiguator(self):
            return str(self._lineno)

        @classmethod
        def from_function(cls, py_func, py_file):
            if not os.environ.get(BUILD_ENV) and not os.path.isdir(shipped_folder(py_file)):
                return None
            return cls(py_func, py_file)

    def cache(name: str, locators: list, shipped: type | None = None) -> type:
        impl = type(name + "Impl", (caching.CompileResultCacheImpl,), {"_locator_classes": locators})
        attrs: dict = {"_impl_class": impl}
        if shipped is not None:

            def __init__(self, py_func):
                caching.FunctionCache.__init__(self, py_func)
                try:
                    self._shipped = shipped(py_func)
                except RuntimeError:  # no such folder (a source checkout): the user's cache only
                    self._shipped = None

            def _load_overload(self, sig, target_context):
                data = caching.FunctionCache._load_overload(self, sig, target_context)
                if data is None and self._shipped is not None:
                    data = self._shipped._load_overload(sig, target_context)
                return data

            attrs.update(__init__=__init__, _load_overload=_load_overload)
        return type(name, (caching.FunctionCache,), attrs)

    shipped = cache("ShippedCache", [ShippedLocator])
    if os.environ.get(BUILD_ENV):
        return shipped
    locators = [
        type(cls.__name__, (Stamp, cls), {})
        for cls in (caching.UserProvidedCacheLocator, caching.InTreeCacheLocator, caching.UserWideCacheLocator)
    ]
    return cache("Cache", locators, shipped)
