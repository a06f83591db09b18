"""A list-like log that keeps only its newest entries, with indices that never shift.

The simulated parts log what they did (every servo pose of the arm, every
grasp's error, every picture's displacement) for tests and benchmarks. Over
a two-week soak those logs would grow without bound, so they keep the last
``maxlen`` entries. Indices stay absolute: ``len(log)`` counts every entry
ever appended, and ``log[n:]`` is everything appended since ``len(log)`` was
``n`` (as far as it is still kept), which is how callers take "what happened
during this function". Reading an entry that was dropped raises IndexError.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterator
from typing import Generic, TypeVar, overload

__all__ = ["BoundedLog"]

T = TypeVar("T")


class BoundedLog(Generic[T]):
    def __init__(self, maxlen: int = 100_000) -> None:
        if maxlen < 1:
            raise ValueError("a BoundedLog keeps at least one entry")
        self._items: deque[T] = deque(maxlen=maxlen)
        self._total = 0

    @property
    def maxlen(self) -> int:
        return self._items.maxlen or 0

    @property
    def first(self) -> int:
        """The absolute index of the oldest entry still kept."""
        return self._total - len(self._items)

    def append(self, item: T) -> None:
        self._items.append(item)
        self._total += 1

    def clear(self) -> None:
        self._items.clear()

    def __len__(self) -> int:
        return self._total

    def __iter__(self) -> Iterator[T]:
        return iter(self._items)

    def __reversed__(self) -> Iterator[T]:
        return reversed(self._items)

    def __bool__(self) -> bool:
        return bool(self._items)

    def __eq__(self, other: object) -> bool:
        if isinstance(other, BoundedLog):
            return list(self._items) == list(other._items) and self._total == other._total
        if isinstance(other, list):
            return self._total == len(self._items) and list(self._items) == other
        return NotImplemented

    __hash__ = None  # type: ignore[assignment]

    @overload
    def __getitem__(self, k: int) -> T: ...
    @overload
    def __getitem__(self, k: slice) -> list[T]: ...

    def __getitem__(self, k: int | slice) -> T | list[T]:
        first = self.first
        if isinstance(k, slice):
            start, stop, step = k.indices(self._total)
            if step != 1:
                raise ValueError("BoundedLog slices take no step")
            start = max(start, first)
            if stop <= start:
                return []
            items = list(self._items)
            return items[start - first:stop - first]
        i = k + self._total if k < 0 else k
        if not first <= i < self._total:
            raise IndexError(f"entry {k} is not kept (entries {first} to {self._total - 1})")
        return self._items[i - first]

    def __repr__(self) -> str:
        return f"BoundedLog({len(self._items)} of {self._total} kept, maxlen={self.maxlen})"
