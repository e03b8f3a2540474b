"""How the package's numba kernels (fusion's filters, the raw decoder, the bias learner) are
compiled, or not.

A kernel module is scalar code written once. Imported normally, its functions are compiled by
numba (machine code, cached on disk); loaded again by :func:`load_plain`, the same source runs as
plain Python, sample by sample, for tests and debugging; without numba installed it runs as plain
Python too (slow, still correct). A kernel module takes its helper modules through
:func:`kernel_module`, so a plain module calls plain helpers and a compiled one compiled helpers.

The on-disk cache is keyed by the sources of *all* the fusion kernel modules (:data:`KERNEL_SOURCES`)
and the function's own file, not by the one file as numba's own key is: a compiled function has its
helpers from other files built into it, and numba would not notice an edit of a helper's file.
Where compiled kernels are kept and found: :mod:`ahrs_viz.jitcache`.
"""

from __future__ import annotations

import functools
import importlib
import importlib.util
import os
import sys
import threading

from .jitcache import files_stamp, use_cache

HERE = os.path.dirname(os.path.abspath(__file__))  # the package: KERNEL_SOURCES are relative to it
# every file whose code ends up inside a compiled fusion kernel (their helpers included)
KERNEL_SOURCES = (
    "jit.py",
    "fusion/quat.py",
    "fusion/rules.py",
    "fusion/mag_check.py",
    "fusion/kernels.py",
    "fusion/dcm_kernel.py",
    "fusion/ekf_kernel.py",
    "fusion/decoupled_kernel.py",
    "fusion/decoupled_clip.py",
    "fusion/decoupled_bias.py",
)


def decorator(plain: bool):
    """``(jit, jit_loop, compiled)``: the decorators a kernel module applies to its functions, and
    whether they compile. ``jit`` is for the functions called from compiled code only: they get no
    wrapper for calls from Python (a quarter of the compile time saved); a function Python calls
    (the one-sample step, the state set-up) takes :func:`entry`'s decorator. ``jit_loop`` is for
    the batch loops: they release the GIL while they run (``nogil``), so the dashboard and the
    readers go on meanwhile. The per-sample functions keep it: a call that releases the GIL must
    take it back afterwards and waits, on a busy process, for whichever thread got it (up to the
    5 ms switch interval: measured as the live path's p99)."""
    numba = _numba(plain)
    if numba is None:
        return (lambda f: f), (lambda f: f), False
    # error_model="numpy": a division by zero gives inf/NaN (caught by the filters' finiteness checks)
    # instead of raising inside the compiled loop.
    inner = numba.njit(error_model="numpy", no_cpython_wrapper=True, no_cfunc_wrapper=True)
    return _cached(inner, python_callable=False), _cached(numba.njit(nogil=True, error_model="numpy")), True


def entry(plain: bool, inline: bool = False):
    """The decorator of a kernel function Python calls (compiled, with its Python wrapper);
    ``inline``: also inlined where compiled code calls it (numba's ``inline="always"``)."""
    numba = _numba(plain)
    if numba is None:
        return lambda f: f
    return _cached(numba.njit(error_model="numpy", inline="always" if inline else "never"))


def inlined(plain: bool):
    """The decorator of a function called from compiled code only and inlined there (numba's
    ``inline="always"``): for a stage a loop calls once per sample, whose call costs more than
    its work (arrays and a dozen scalars passed each time; the default filter's step and its four
    stages: 1.05 -> 1.2 x VQF's speed, its first compile 7.2 -> 8.3 s of CPU). Not for a helper
    called from many places: each call site is a copy to compile (the low-pass and clip helpers
    too: 12 s, for no more speed)."""
    numba = _numba(plain)
    if numba is None:
        return lambda f: f
    return _cached(
        numba.njit(error_model="numpy", no_cpython_wrapper=True, no_cfunc_wrapper=True, inline="always"),
        python_callable=False,
    )


def _numba(plain: bool):
    if plain:
        return None
    try:
        import numba
    except ImportError:  # pragma: no cover - numba is a dependency; plain Python still works
        return None
    return numba


def _cached(jit, python_callable: bool = True):
    """``jit`` with the on-disk cache keyed by :func:`sources_stamp`, compiling one version of a
    function whatever constants it is called with."""
    from numba.core import types

    def deco(f):
        d = jit(f)
        if not python_callable:
            base: type = type(d)  # (a numba Dispatcher class; mypy's type[Any] is not Hashable to functools.cache)
            d.__class__ = _inner_dispatcher(base)  # a call from Python: a clear error, not a crash
        use_cache(d, sources_stamp)
        # numba types a constant argument (an index into the state) as a literal and compiles one
        # version per value (15 of one low-pass helper); plain types give one version.
        template = d.get_call_template
        d.get_call_template = lambda args, kws: template(tuple(types.unliteral(a) for a in args), kws)
        return d

    return deco


@functools.cache
def _inner_dispatcher(base: type) -> type:
    def __call__(self, *args, **kwargs):
        raise TypeError(
            f"{self.py_func.__qualname__} is compiled for calls from kernels only (jit.entry: for Python too)"
        )

    return type("KernelOnlyDispatcher", (base,), {"__call__": __call__})


def sources_stamp(own: str | None = None) -> str:
    """A hash of every kernel source file and of ``own``, the file of the function cached (a kernel
    module outside fusion/, such as the bias learner's, is keyed by its own source too), re-read
    when one changes on disk."""
    paths = tuple(os.path.join(HERE, name) for name in KERNEL_SOURCES)
    if own is not None and os.path.abspath(own) not in paths:
        paths += (os.path.abspath(own),)
    return files_stamp(paths)


def kernel_module(name: str, plain: bool, package: str | None = None):
    """The kernel module ``name`` (relative to ``package`` when it starts with a dot, as for
    ``importlib.import_module``: ``kernel_module(".quat", _PLAIN, __package__)``), compiled, or
    loaded as plain Python with ``plain``, as the kernel module asking for it is."""
    full = importlib.util.resolve_name(name, package)
    if not plain:
        return importlib.import_module(full)
    spec = importlib.util.find_spec(full)
    if spec is None or spec.origin is None:
        raise ImportError(f"no kernel module {full}")
    return load_plain(full, spec.origin)


def load_plain(name: str, path: str):
    """The kernel module ``name`` (source file ``path``) loaded again as plain Python."""
    plain = name + "_reference"
    if plain in sys.modules:
        return sys.modules[plain]
    spec = importlib.util.spec_from_file_location(plain, path)
    if spec is None or spec.loader is None:
        raise ImportError(f"cannot load {path} as a Python module")
    mod = importlib.util.module_from_spec(spec)
    mod.__dict__["_PLAIN"] = True  # (read by the module's own code: a run as plain Python)
    sys.modules[plain] = mod
    spec.loader.exec_module(mod)
    return mod


class PlainRecords:
    """A one-element structured array (a kernel's state or parameter record) as its plain-Python
    execution reads it, ``R[0].field``, where compiled code has numba's record access: through views
    made once (numpy's record-array attribute access costs 1-3 µs a field, a kernel step reads
    dozens: it made the reference 2-3 x slower). Array fields are their views, scalar fields read
    and write through a (1,) view."""

    def __init__(self, a) -> None:
        self._record = _PlainRecord(a)

    def __getitem__(self, i):
        if i != 0:
            raise IndexError(i)
        return self._record


class _PlainRecord:
    __slots__ = ("_views",)

    def __init__(self, a) -> None:
        views = {n: (a[n][0], False) if a.dtype[n].shape else (a[n], True) for n in a.dtype.names or ()}
        object.__setattr__(self, "_views", views)

    def __getattr__(self, name):
        if name == "_views":  # (not set yet: a copy being made)
            raise AttributeError(name)
        try:
            view, scalar = self._views[name]
        except KeyError:
            raise AttributeError(name) from None
        return view[0] if scalar else view

    def __setattr__(self, name, value) -> None:
        view, scalar = self._views[name]
        if scalar:
            view[0] = value
        else:
            view[...] = value


class Warmer:
    """A kernel module for per-sample calls that never waits for the compiler.

    The first call of a compiled function loads it from numba's on-disk cache (milliseconds) or,
    the first time in a source checkout (an installed package has it compiled by its build),
    compiles it (the default filter's one-sample step: ~15 s on a 2-core machine). A live session must not freeze for that: :meth:`module` gives the plain
    Python module (the same source: same state layout, same results to rounding) until a
    background thread has called ``warm(compiled)``, and the compiled module from then on.
    """

    def __init__(self, compiled, plain, warm) -> None:
        self.compiled = compiled
        self.plain = plain
        self.ready = threading.Event()
        self.error: BaseException | None = None
        name = f"ahrs-viz-warm-{getattr(compiled, '__name__', 'kernel')}"
        self._thread = threading.Thread(target=self._warm, args=(warm,), name=name, daemon=True)
        self._thread.start()

    def _warm(self, warm) -> None:
        try:
            warm(self.compiled)
        except BaseException as e:  # pragma: no cover - then the plain module stays (slow, still correct)
            self.error = e
            return
        self.ready.set()

    def module(self):
        return self.compiled if self.ready.is_set() else self.plain

    def wait(self, timeout: float | None = None) -> bool:
        return self.ready.wait(timeout)


_warmers: dict[str, Warmer] = {}
_warmers_lock = threading.Lock()


def warmer(compiled, plain, warm, start: bool = True, key: str = "") -> Warmer | None:
    """The process's one :class:`Warmer` of a kernel module (of its functions for ``key``, where a
    module holds several filters' kernels), started on the first request with ``start`` (None
    before that when ``start`` is False)."""
    name = compiled.__name__ + (":" + key if key else "")
    with _warmers_lock:
        w = _warmers.get(name)
        if w is None and start:
            w = _warmers[name] = Warmer(compiled, plain, warm)
        return w
