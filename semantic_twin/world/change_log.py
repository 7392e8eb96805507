"""The recent committed changes of each home graph, as N-Triples deltas between revisions.

Copies of a home kept elsewhere (the query workers' in-memory copies) are brought to a revision by
replaying these instead of being rebuilt: O(change) per write, not O(home).
"""

from __future__ import annotations

import threading
from collections import deque
from typing import NamedTuple

DEFAULT_KEEP = 256  # deltas per home; a copy further behind than this is rebuilt
MAX_CHARS = 4_000_000  # of N-Triples per home: a big write (a bulk SPARQL update) is cheaper to copy anew


class Delta(NamedTuple):
    """One committed write to a home graph: the revision it replaced and set, and its facts."""

    old: str
    new: str
    deletes: tuple[str, ...]
    inserts: tuple[str, ...]


class ChangeLog:
    """The last `keep` deltas of each home (at most `max_chars` of N-Triples), appended by the writer and
    read from any thread."""

    def __init__(self, keep: int = DEFAULT_KEEP, max_chars: int = MAX_CHARS) -> None:
        if keep < 1 or max_chars < 1:
            raise ValueError("keep and max_chars must be at least 1")
        self.keep, self.max_chars = keep, max_chars
        self._homes: dict[str, deque[tuple[Delta, int]]] = {}  # each delta with its size in characters
        self._chars: dict[str, int] = {}
        self._lock = threading.Lock()

    def append(self, home: str, delta: Delta) -> None:
        """Record a committed write; the home's chain is restarted if it does not follow the last one.

        The oldest deltas go once there are `keep` or they pass `max_chars`; a delta larger than
        `max_chars` on its own is not kept (so the chain to it is broken, and copies are rebuilt).
        """
        size = sum(map(len, delta.deletes)) + sum(map(len, delta.inserts))
        with self._lock:
            log = self._homes.get(home)
            if log is None or (log and log[-1][0].new != delta.old) or size > self.max_chars:
                log = self._homes[home] = deque()
                self._chars[home] = 0
                if size > self.max_chars:
                    return
            log.append((delta, size))
            self._chars[home] += size
            while len(log) > self.keep or self._chars[home] > self.max_chars:
                self._chars[home] -= log.popleft()[1]

    def forget(self, home: str) -> None:
        """Drop a home's deltas (it was deleted or rewritten whole)."""
        with self._lock:
            self._homes.pop(home, None)
            self._chars.pop(home, None)

    def between(self, home: str, since: str, until: str) -> list[Delta] | None:
        """The deltas that take `since` to `until` in order ([] if equal), or None if they are not all kept."""
        if since == until:
            return []
        with self._lock:
            log = [d for d, _ in self._homes.get(home, ())]
        end = next((i for i in range(len(log) - 1, -1, -1) if log[i].new == until), None)
        if end is None:
            return None
        start = next((i for i in range(end, -1, -1) if log[i].old == since), None)
        return None if start is None else log[start:end + 1]


__all__ = ["DEFAULT_KEEP", "MAX_CHARS", "ChangeLog", "Delta"]
