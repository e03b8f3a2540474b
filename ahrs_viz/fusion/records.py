"""A kernel's state and parameter records as the plain-Python execution of its source reads them.

Compiled, ``S[0].bias`` is numba's record access. As plain Python the same source runs on
:class:`PlainRecords`: the same memory, through field views made once, since numpy's record-array
attribute access costs 1-3 µs a field and a step reads dozens (it made the reference 2-3 x slower).
"""

from __future__ import annotations


class PlainRecords:
    """A one-element structured array as the plain-Python kernels read it, ``R[0].field``: through
    views made once (numpy's record-array attribute access costs 1-3 µs a field, a kernel step reads
    dozens). Array fields are their views, scalar fields read and write through a (1,) view."""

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
