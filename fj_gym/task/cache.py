"""The one small cache of the task layer: at most ``maxsize`` entries, least recently used out first."""
from __future__ import annotations

from collections import OrderedDict
from typing import Any, Callable, Hashable

_MISSING = object()


class LRUCache:
    """A mapping of at most ``maxsize`` entries; `get`, `get_or_build` and `put` mark an entry as just used."""

    def __init__(self, maxsize: int):
        if maxsize < 1:
            raise ValueError(f"maxsize must be >= 1, got {maxsize}")
        self.maxsize = int(maxsize)
        self._entries: OrderedDict = OrderedDict()

    def __contains__(self, key: Hashable) -> bool:
        return key in self._entries

    def __len__(self) -> int:
        return len(self._entries)

    def get(self, key: Hashable, default: Any = None) -> Any:
        """The value of ``key`` (marked as just used), or ``default``."""
        value = self._entries.get(key, _MISSING)
        if value is _MISSING:
            return default
        self._entries.move_to_end(key)
        return value

    def get_or_build(self, key: Hashable, build: Callable[[], Any]) -> Any:
        """The value of ``key``; on a miss, ``build()``'s value, stored under it first.

        A build that raises stores nothing, so a bad input is refused again on the next call.
        """
        value = self._entries.get(key, _MISSING)
        if value is _MISSING:
            value = build()
            self.put(key, value)
        else:
            self._entries.move_to_end(key)
        return value

    def put(self, key: Hashable, value: Any) -> None:
        """Store ``value`` under ``key``, then forget the least recently used entries beyond ``maxsize``."""
        self._entries[key] = value
        self._entries.move_to_end(key)
        while len(self._entries) > self.maxsize:
            self._entries.popitem(last=False)

    def clear(self) -> None:
        self._entries.clear()
