"""Comparing two session bags step topic by step topic (ROS-free): the identity check of the
two engines.

Two bags are equal on a topic when they hold the same number of messages and, in order,
the same header stamps and the same field values bit for bit (NaN compared by its bits):
each message is decoded with the graph's codec and encoded again, which gives one
canonical byte string per value (padding zeroed). Not compared: log and publish times,
the order across topics, bag metadata, topics that are not step topics.
"""
from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass

from bento_control.bag.reader import open_bag
from bento_control.graph import codec


@dataclass(frozen=True)
class TopicDifference:
    """The first difference on one topic (index into the topic's messages)."""

    topic: str
    counts: tuple[int, int]
    index: int | None
    detail: str

    def __str__(self) -> str:
        where = "" if self.index is None else f" first at message {self.index}"
        return f"{self.topic}: {self.counts[0]} vs {self.counts[1]} messages;{where} {self.detail}"


def canonical(topic: str, data: bytes) -> tuple[int | None, bytes]:
    """(stamp ns, canonical bytes) of one message."""
    stamp, value = codec.decode(topic, data)
    return stamp, codec.encode(topic, stamp, value)


def _messages(path: str | os.PathLike, topic: str) -> list[tuple[int | None, bytes]]:
    bag = open_bag(path)
    if topic not in bag.topics:
        return []
    return [canonical(topic, data) for _, data, _, _ in bag.messages([topic], log_time_order=False)]


def compare(a: str | os.PathLike, b: str | os.PathLike,
            step_topics: Sequence[str]) -> list[TopicDifference]:
    """The step topics on which bags ``a`` and ``b`` differ (empty: equal)."""
    out = []
    for topic in step_topics:
        ma, mb = _messages(a, topic), _messages(b, topic)
        first = next((i for i, (x, y) in enumerate(zip(ma, mb)) if x != y), None)
        if first is None and len(ma) == len(mb):
            continue
        if first is None:
            detail = "the shorter one is a prefix of the longer"
        else:
            (sa, va), (sb, vb) = ma[first], mb[first]
            detail = (f"stamps {sa} vs {sb}" if sa != sb else
                      f"values {codec.decode(topic, va)[1]!r} vs {codec.decode(topic, vb)[1]!r}")
        out.append(TopicDifference(topic, (len(ma), len(mb)), first, detail))
    return out
