"""The source check on a node (:mod:`bento_control.graph.sources`): the publishers of its
guarded topics, looked at every ``period_s`` through the graph's discovery data."""
from __future__ import annotations

import time
from collections.abc import Callable

from rclpy.node import Node

from bento_control.graph import sources
from bento_control.ros.common import NodeFailure, steady_timer


def source_guard(node: Node, param: list[str], on_change: Callable[[], None]) -> SourceGuard | None:
    """The guard a node's ``source_check`` parameter asks for (None: no check);
    NodeFailure for a parameter that is not ``<topic>=<node>,...``."""
    try:
        rule = sources.from_param(param)
    except ValueError as err:
        raise NodeFailure(str(err)) from err
    return SourceGuard(node, rule, on_change) if rule else None


def qualified(namespace: str, name: str) -> str:
    """``/ns/name`` (``/name`` in the root namespace)."""
    return f"{namespace.rstrip('/')}/{name}"


class SourceGuard:
    """Watches the publishers of ``rule``'s topics; :attr:`blocked` names the topics that
    have a foreign one now. ``on_change()`` is called when that set changes. A publisher
    whose node is not known yet counts once it has stayed nameless for ``UNKNOWN_GRACE_S``
    (a DDS participant that is no ROS node never gets a name)."""

    REPORT_EVERY_S = 5.0

    def __init__(self, node: Node, rule: dict[str, set[str]], on_change: Callable[[], None],
                 period_s: float = 0.2) -> None:
        self.node, self.rule, self.on_change = node, rule, on_change
        self.foreign: dict[str, list[str]] = {}
        self.replaced = 0  #: messages replaced by their stop value
        self._reported = 0.0
        self._nameless: dict[bytes, float] = {}  #: endpoint gid -> when first seen nameless
        self.timer = steady_timer(node, period_s, self.check)
        node.get_logger().info("source check on " + "; ".join(
            f"{t} (allowed: {', '.join(sorted(n)) or 'none'})" for t, n in rule.items()))

    @property
    def blocked(self) -> dict[str, list[str]]:
        return self.foreign

    def check(self) -> None:
        t, nameless, seen = time.monotonic(), {}, {}
        for topic in self.rule:
            endpoints = [(bytes(e.endpoint_gid), qualified(e.node_namespace, e.node_name))
                         for e in self.node.get_publishers_info_by_topic(topic)]
            seen[topic], still = sources.named(endpoints, t, self._nameless)
            nameless |= still
        self._nameless = nameless
        now = sources.foreign(self.rule, seen)
        log = self.node.get_logger()
        if now != self.foreign:
            left = sorted(set(self.foreign) - set(now))
            self.foreign = now
            if now:
                log.error(f"foreign publisher on {self.describe()}: stopping the arm until "
                          "it leaves (a node the launch plan does not name; --no-source-check "
                          "turns this off)")
                self._reported = time.monotonic()
            if left:
                log.warning(f"foreign publishers left {', '.join(left)}: commands accepted again")
            self.on_change()
        elif now and time.monotonic() - self._reported >= self.REPORT_EVERY_S:
            log.error(f"still a foreign publisher on {self.describe()}; the arm stays stopped "
                      f"({self.replaced} messages stopped so far)")
            self._reported = time.monotonic()

    def describe(self) -> str:
        """``topic: node, node; topic: ...`` of the foreign publishers now."""
        return "; ".join(f"{t}: {', '.join(n)}" for t, n in self.foreign.items())

    def filter(self, topic: str, value):
        """``value`` of ``topic``, or its stop value while the topic has a foreign publisher."""
        if topic in self.foreign:
            self.replaced += 1
            return sources.neutral(topic, value)
        return value
