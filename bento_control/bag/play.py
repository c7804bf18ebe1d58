"""Timing of ``bento bag play`` (ROS-free): which messages, and when, relative to the start.

A message logged at ``log_ns`` is due ``(log_ns - start_ns - offset) / rate`` wall seconds
after playback starts; ``start_ns`` is the bag's first log time, ``offset`` the
``--start-offset`` (s of bag time skipped).
"""
from __future__ import annotations

from collections.abc import Iterator, Sequence

from bento_control.bag.errors import BagError
from bento_control.bag.reader import Bag
from bento_control.units import NS_PER_S


#: played only when named in ``--topics``: replaying them into a live graph would drive an arm
COMMAND_TOPICS = ("/bento/arm/velocity_command",)


def check_topics(bag: Bag, topics: Sequence[str] | None) -> list[str]:
    """The topics to play (all but :data:`COMMAND_TOPICS` when none are given); an unknown
    one is a :class:`BagError`."""
    if not topics:
        return sorted(t for t in bag.topics if t not in COMMAND_TOPICS)
    unknown = [t for t in topics if t not in bag.topics]
    if unknown:
        raise BagError(f"{bag.path}: no topic {', '.join(unknown)} in the bag "
                       f"(it has {', '.join(sorted(bag.topics)) or 'no topics'})")
    return list(topics)


def check_timing(rate: float, start_offset_s: float) -> None:
    """:class:`BagError` unless rate > 0 and the start offset is >= 0 s."""
    if not rate > 0:
        raise BagError(f"rate must be > 0, got {rate}")
    if not start_offset_s >= 0:
        raise BagError(f"start offset must be >= 0 s, got {start_offset_s}")


def schedule(bag: Bag, topics: Sequence[str] | None = None, rate: float = 1.0,
             start_offset_s: float = 0.0) -> Iterator[tuple[float, str, bytes, int]]:
    """(due s after start, topic, CDR bytes, log time ns) in log-time order."""
    check_timing(rate, start_offset_s)
    first_ns = bag.start_ns + round(start_offset_s * NS_PER_S)
    for topic, data, log_ns, _ in bag.messages(check_topics(bag, topics)):
        if log_ns >= first_ns:
            yield (log_ns - first_ns) / NS_PER_S / rate, topic, data, log_ns
