"""One increasing log time base per file.

Simulated time restarts with every episode and the grid has no time at all, so the recorder keeps its own clock:
each episode starts just after the previous one ended, and times inside it are offsets from that start (simulated
seconds on the physical world, a fixed step length on the grid).  Every time handed out is strictly later than the
one before, so the file's log times never decrease in write order whatever the caller passes; the messages of one
step share its time, which is how Foxglove lines them up.
"""

from __future__ import annotations

import time

EPISODE_GAP_S = 0.5
"""Silence between two episodes in the log, so Foxglove's timeline shows where one ends and the next begins."""


class LogClock:
    def __init__(self, start_ns: int | None = None) -> None:
        self._episode_start = time.time_ns() if start_ns is None else start_ns
        self._last = self._episode_start - 1

    @property
    def last(self) -> int:
        return self._last

    def begin_episode(self) -> int:
        """Open a new episode after a gap; its offset 0 is the returned time."""
        if self._last >= self._episode_start:
            self._episode_start = self._last + round(EPISODE_GAP_S * 1e9)
        return self.at(0.0)

    def at(self, seconds_into_episode: float) -> int:
        ns = self._episode_start + round(seconds_into_episode * 1e9)
        if ns <= self._last:
            ns = self._last + 1
        self._last = ns
        return ns
