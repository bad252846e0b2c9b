"""A size-bounded cache that drops its least recently used entries first.

Safe to share between threads (a lost update only costs a recomputation).

The translator's memo tables (implication tests, DNFs of subformulas) are module-wide,
so that tasks sharing subformulas share the work; this bounds them. The formulas
themselves are interned in a table with weak values (:mod:`apmdp.ltl.formula`), so a
formula lives while a cache or a caller holds it.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Hashable
from contextlib import suppress
from typing import Generic, TypeVar

__all__ = ["Lru"]

K = TypeVar("K", bound=Hashable)
V = TypeVar("V")


class Lru(Generic[K, V]):
    """A mapping of at most ``maxsize`` entries, least recently used dropped first.

    Attributes:
        maxsize: the most entries kept.
    """

    __slots__ = ("_data", "maxsize")

    def __init__(self, maxsize: int) -> None:
        if isinstance(maxsize, bool) or not isinstance(maxsize, int) or maxsize < 1:
            raise ValueError(f"maxsize must be a positive int, got {maxsize!r}")
        self.maxsize = maxsize
        self._data: OrderedDict[K, V] = OrderedDict()

    def get(self, key: K) -> V | None:
        """The value of ``key`` (now the most recently used), or None."""
        data = self._data
        value = data.get(key)
        if value is not None:
            with suppress(KeyError):  # another thread may have dropped it meanwhile
                data.move_to_end(key)
        return value

    def put(self, key: K, value: V) -> V:
        """Store ``value`` under ``key`` (dropping the oldest entry past the bound)."""
        data = self._data
        data[key] = value
        with suppress(KeyError):  # as in get
            data.move_to_end(key)
        while len(data) > self.maxsize:
            with suppress(KeyError):
                data.popitem(last=False)
        return value

    def __contains__(self, key: object) -> bool:
        return key in self._data

    def __len__(self) -> int:
        return len(self._data)

    def clear(self) -> None:
        """Drop every entry."""
        self._data.clear()
