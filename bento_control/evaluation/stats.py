"""Small statistics and progress helpers for evaluations and experiments (ROS-free)."""
from __future__ import annotations

import math
import sys
import time
from collections.abc import Sequence

# two-sided 95% Student t quantiles by degrees of freedom (1..30); beyond: 1.96
_T95 = [12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179,
        2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064,
        2.060, 2.056, 2.052, 2.048, 2.045, 2.042]


def mean_interval(values: Sequence[float]) -> tuple[float, tuple[float, float]]:
    """(mean, 95% t interval of the mean); one value: a zero-width interval; none: NaN."""
    vals = [float(v) for v in values]
    if not vals:
        return math.nan, (math.nan, math.nan)
    mean = sum(vals) / len(vals)
    if len(vals) < 2:
        return mean, (mean, mean)
    sd = math.sqrt(sum((v - mean) ** 2 for v in vals) / (len(vals) - 1))
    t = _T95[len(vals) - 2] if len(vals) - 1 <= len(_T95) else 1.96
    half = t * sd / math.sqrt(len(vals))
    return mean, (mean - half, mean + half)


class Progress:
    """A one-line progress bar on stderr: done/total, elapsed and estimated time left."""

    def __init__(self, total: int, what: str, stream=None) -> None:
        self.total, self.what, self.done = int(total), what, 0
        self.stream = stream or sys.stderr
        self.start = time.monotonic()

    def step(self, label: str = "") -> None:
        self.done += 1
        elapsed = time.monotonic() - self.start
        left = elapsed / self.done * (self.total - self.done)
        width = 24
        bar = "#" * round(width * self.done / self.total) if self.total else ""
        self.stream.write(f"\r{self.what} [{bar:<{width}}] {self.done}/{self.total} "
                          f"{elapsed:.0f} s, ~{left:.0f} s left {label[:40]:<40}")
        if self.done >= self.total:
            self.stream.write("\n")
        self.stream.flush()
