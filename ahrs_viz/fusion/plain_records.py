"""Quick field access to one-element record arrays for a kernel run as plain Python.

Compiled, ``s = S[0]; s.delta`` is a load from memory. As plain Python, ``np.record`` attribute
access costs about a microsecond (numpy raises and catches an AttributeError inside for every field
read), which made the default filter's plain-Python execution 4 x slower than with a flat array.
:func:`plain_entry` wraps a kernel entry for plain runs: its record-array arguments index (``S[0]``)
to a :class:`Record` on the same memory, fields as properties (a scalar reads as a numpy float, as
numba's arithmetic has it, and writes through; an array field is a cached view). The arithmetic, and
so every result, is unchanged.
"""

from __future__ import annotations

import functools

import numpy as np


@functools.cache
def _record_class(dtype: np.dtype) -> type:
    def array(name: str) -> property:
        return property(lambda self: self._v[name])

    def scalar(name: str) -> property:
        return property(lambda self: self._v[name][0], lambda self, x: self._v[name].__setitem__(0, x))

    names = dtype.names or ()
    fields = {n: (array(n) if dtype[n].shape else scalar(n)) for n in names}
    return type("Record", (), {"__slots__": ("_v",), **fields})


class _Indexed:
    """Stands in for the one-element array: ``[0]`` is the record."""

    __slots__ = ("rec",)

    def __init__(self, a: np.ndarray) -> None:
        arr = a.view(np.ndarray)
        rec = _record_class(arr.dtype)()
        rec._v = {n: (arr[n][0] if arr.dtype[n].shape else arr[n]) for n in arr.dtype.names}
        self.rec = rec

    def __getitem__(self, i):
        return self.rec


def _indexed(a):
    if not isinstance(a, np.recarray):
        return a
    cached = a.__dict__.get("_plain_indexed")
    if cached is None:
        cached = a.__dict__["_plain_indexed"] = _Indexed(a)
    return cached


def record(a: np.ndarray):
    """The record of one-element record array ``a``, with quick field access (reads; writes go through)."""
    return _indexed(a)[0]


def plain_entry(f):
    """``f`` with its record-array arguments given as quick records (plain Python only)."""

    @functools.wraps(f)
    def wrapped(*args):
        return f(*[_indexed(a) for a in args])

    return wrapped
