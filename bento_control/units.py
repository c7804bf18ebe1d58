"""Time units, defined once: stamps and steps count integer nanoseconds (as bags and ROS
messages do); seconds and milliseconds are derived here.

A ROS stamp is (``sec``, ``nanosec``) with ``0 <= nanosec < NS_PER_S``.
"""
from __future__ import annotations

NS_PER_S = 1_000_000_000  #: ns in one s
NS_PER_MS = 1_000_000  #: ns in one ms


def stamp_to_ns(sec: int, nanosec: int) -> int:
    """A ROS stamp (s, ns) -> ns."""
    return sec * NS_PER_S + nanosec


def ns_to_stamp(ns: int) -> tuple[int, int]:
    """ns -> a ROS stamp (s, ns), nanosec in [0, NS_PER_S)."""
    return divmod(int(ns), NS_PER_S)
