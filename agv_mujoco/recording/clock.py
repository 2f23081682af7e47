"""One increasing log time base per file.

Simulated time restarts with every episode and the grid has no time at all, so the recorder keeps its own clock:
each episode starts just after the previous one ended, and times inside it are offsets from that start (simulated
seconds on the physical world, a fixed step length on the grid).  Every time handed out is strictly later than the
one before, so the file's log times never decrease in write order whatever the caller passes; the messages of one
step share its time, which is how Foxglove lines them up.
"""

from __future__ import annotations

import time
from collections.abc import Iterable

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
        return self.at_each((seconds_into_episode,), 0.0)[0]

    def at_each(self, sim_times: Iterable[float], sim_start: float) -> list[int]:
        """`at(t - sim_start)` for each of `sim_times` in turn: the motion samples of a move at once."""
        start, last, stamps = self._episode_start, self._last, []
        for sim_time in sim_times:
            ns = start + round((sim_time - sim_start) * 1e9)
            if ns <= last:
                ns = last + 1
            stamps.append(ns)
            last = ns
        self._last = last
        return stamps
