"""Bounded history of the pipeline's output: fixed-size ring buffers, so memory never grows."""

from __future__ import annotations

import threading
from collections.abc import Iterable

import numpy as np
from numpy.typing import ArrayLike


class RingBuffer:
    """The last ``capacity`` rows of a few named float columns, each of a fixed width."""

    def __init__(self, capacity: int, widths: dict[str, int]) -> None:
        self.capacity = int(capacity)
        self._data = {k: np.full((self.capacity, w), np.nan) for k, w in widths.items()}
        self._next = 0  # total rows ever appended
        self._lock = threading.Lock()

    def append(self, **row: ArrayLike | None) -> None:
        with self._lock:
            i = self._next % self.capacity
            for k, buf in self._data.items():
                v = row.get(k)
                buf[i] = np.nan if v is None else v
            self._next += 1

    def __len__(self) -> int:
        return min(self._next, self.capacity)

    @property
    def total(self) -> int:
        return self._next

    def snapshot(
        self, last: int | None = None, step: int = 1, columns: Iterable[str] | None = None
    ) -> dict[str, np.ndarray]:
        """Copies of the newest ``last`` rows (all kept rows by default), oldest first.

        ``step`` keeps every step-th row counted back from the newest (plots thin long windows);
        ``columns`` limits the copy to those names.
        """
        with self._lock:
            n = len(self)
            if last is not None:
                n = min(n, last)
            end = self._next % self.capacity
            idx = (np.arange(end - n, end)[::-1][:: max(1, int(step))][::-1]) % self.capacity
            names = self._data if columns is None else columns
            return {k: self._data[k][idx] for k in names}  # fancy indexing copies

    def clear_column(self, name: str) -> None:
        """Forget one column's past (NaN), keeping the others."""
        with self._lock:
            self._data[name].fill(np.nan)

    def clear(self) -> None:
        with self._lock:
            for buf in self._data.values():
                buf.fill(np.nan)
            self._next = 0
