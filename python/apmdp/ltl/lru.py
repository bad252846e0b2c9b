"""A size-bounded cache that drops its least recently used entries first.

Safe to share between threads (a lost update only costs a recomputation).

The translator's memo of subformulas' DNFs is module-wide (as is its implication memo, a
``functools.lru_cache``), so that tasks sharing subformulas share the work; this bounds
it. The formulas themselves are interned in a table with weak values
(:mod:`apmdp.ltl.formula`), so a formula lives while a cache or a caller holds it.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Hashable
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
            try:  # (contextlib.suppress would cost a context manager per hit)  # noqa: SIM105
                data.move_to_end(key)
            except KeyError:  # another thread dropped it meanwhile
                pass
        return value

    def put(self, key: K, value: V) -> V:
        """Store ``value`` under ``key`` (dropping the oldest entry past the bound)."""
        data = self._data
        data[key] = value
        try:
            data.move_to_end(key)
            while len(data) > self.maxsize:
                data.popitem(last=False)
        except KeyError:  # as in get (popitem on a dict another thread emptied)
            pass
        return value

    def __contains__(self, key: object) -> bool:
        return key in self._data

    def __len__(self) -> int:
        return len(self._data)

    def clear(self) -> None:
        """Drop every entry."""
        self._data.clear()
