"""Garbage-collector pauses of a node process: frozen start-up, measured collections; and
the p50/p99/max of the durations a node reports (:func:`p50_p99_max`).

A node's start-up leaves tens of thousands of long-lived objects (rclpy, numpy, the
role); a full (generation 2) collection scans them all — 8–20 ms here — and stops the
node meanwhile, a tail in the control path's latency. So after start-up
:func:`freeze_startup` collects once and moves what is left to the permanent generation
(:func:`gc.freeze`): later full collections scan only what was allocated since.
:class:`GcPauses` times every collection (``gc.callbacks``) for the node's log.
"""
from __future__ import annotations

import gc
import time
from bento_control.units import NS_PER_MS


def p50_p99_max(values_ns) -> tuple[float, float, float]:
    """p50, p99 and max of durations in ns, as ms (the nearest-rank values; non-empty)."""
    d = sorted(values_ns)
    return (d[len(d) // 2] / NS_PER_MS, d[min(len(d) - 1, int(0.99 * len(d)))] / NS_PER_MS,
            d[-1] / NS_PER_MS)


def freeze_startup() -> None:
    """Collect what start-up left as garbage, then exempt the rest from later scans."""
    gc.collect()
    gc.freeze()


class GcPauses:
    """Counts and times the collections of this process, per generation (ms)."""

    def __init__(self) -> None:
        self.count = [0, 0, 0]
        self.total_ms = [0.0, 0.0, 0.0]
        self.max_ms = [0.0, 0.0, 0.0]
        self._start = 0.0

    def install(self) -> GcPauses:
        gc.callbacks.append(self._callback)
        return self

    def uninstall(self) -> None:
        if self._callback in gc.callbacks:
            gc.callbacks.remove(self._callback)

    def _callback(self, phase: str, info: dict) -> None:
        if phase == "start":
            self._start = time.perf_counter()
            return
        g = int(info.get("generation", 0))
        ms = (time.perf_counter() - self._start) * 1e3
        self.count[g] += 1
        self.total_ms[g] += ms
        self.max_ms[g] = max(self.max_ms[g], ms)

    def summary(self) -> str:
        """One line: per generation, collections and their longest pause."""
        return "gc: " + ", ".join(f"gen{g} {self.count[g]} collections (max {self.max_ms[g]:.2f} "
                                  f"ms)"
                                  for g in range(3)) + f"; {gc.get_freeze_count()} objects frozen"
