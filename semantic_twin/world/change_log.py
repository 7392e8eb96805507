"""The recent committed changes of each home graph, as N-Triples deltas between revisions.

Copies of a home kept elsewhere (the query workers' in-memory copies) are brought to a revision by
replaying these instead of being rebuilt: O(change) per write, not O(home).
"""

from __future__ import annotations

import threading
from collections import deque
from typing import NamedTuple

DEFAULT_KEEP = 256  # per home; a copy further behind than this is rebuilt


class Delta(NamedTuple):
    """One committed write to a home graph: the revision it replaced and set, and its facts."""

    old: str
    new: str
    deletes: tuple[str, ...]
    inserts: tuple[str, ...]


class ChangeLog:
    """The last `keep` deltas of each home, appended by the writer and read from any thread."""

    def __init__(self, keep: int = DEFAULT_KEEP) -> None:
        if keep < 1:
            raise ValueError("keep must be at least 1")
        self.keep = keep
        self._homes: dict[str, deque[Delta]] = {}
        self._lock = threading.Lock()

    def append(self, home: str, delta: Delta) -> None:
        """Record a committed write; the home's chain is restarted if it does not follow the last one."""
        with self._lock:
            log = self._homes.get(home)
            if log is None or (log and log[-1].new != delta.old):
                log = self._homes[home] = deque(maxlen=self.keep)
            log.append(delta)

    def forget(self, home: str) -> None:
        """Drop a home's deltas (it was deleted or rewritten whole)."""
        with self._lock:
            self._homes.pop(home, None)

    def between(self, home: str, since: str, until: str) -> list[Delta] | None:
        """The deltas that take `since` to `until` in order ([] if equal), or None if they are not all kept."""
        if since == until:
            return []
        with self._lock:
            log = list(self._homes.get(home, ()))
        end = next((i for i in range(len(log) - 1, -1, -1) if log[i].new == until), None)
        if end is None:
            return None
        start = next((i for i in range(end, -1, -1) if log[i].old == since), None)
        return None if start is None else log[start:end + 1]


__all__ = ["DEFAULT_KEEP", "ChangeLog", "Delta"]
