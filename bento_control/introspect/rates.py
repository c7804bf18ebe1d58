"""Receive-rate statistics for ``bento topic hz`` (no graph needed)."""
from __future__ import annotations

import math
from collections import deque

from bento_control.units import NS_PER_S

#: ros2 topic hz's default window (intervals).
DEFAULT_WINDOW = 10000


class RateStats:
    """Receive-rate statistics of one topic, computed the way ros2 topic hz does.

    :meth:`add` takes each message's receive time; :meth:`report` returns a text block
    once at least a second of new messages has come since the last report, else None.
    """

    def __init__(self, window: int = DEFAULT_WINDOW) -> None:
        self.intervals: deque[int] = deque(maxlen=window)
        self.last_ns: int | None = None
        self.reported_ns: int | None = None

    def add(self, t_ns: int) -> None:
        if self.last_ns is not None:
            if t_ns < self.last_ns:  # clock went back: start over
                self.intervals.clear()
                self.reported_ns = None
            else:
                self.intervals.append(t_ns - self.last_ns)
        self.last_ns = t_ns

    def stats(self) -> tuple[float, float, float, float, int]:
        """(rate Hz, min s, max s, std dev s, window) over the intervals now held."""
        n = len(self.intervals)
        mean = sum(self.intervals) / n
        std = math.sqrt(sum((x - mean) ** 2 for x in self.intervals) / n)
        rate = NS_PER_S / mean if mean > 0 else 0.0
        return (rate, min(self.intervals) / NS_PER_S, max(self.intervals) / NS_PER_S,
                std / NS_PER_S, n)

    def report(self) -> str | None:
        if not self.intervals:
            return None
        if self.reported_ns is None:  # like ros2: the first block a second after this
            self.reported_ns = self.last_ns
            return None
        if self.last_ns < self.reported_ns + NS_PER_S:
            return None
        self.reported_ns = self.last_ns
        rate, lo, hi, std, n = self.stats()
        return (f"average rate: {rate:.3f}\n"
                f"\tmin: {lo:.3f}s max: {hi:.3f}s std dev: {std:.5f}s window: {n}")
