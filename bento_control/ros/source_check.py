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
    """Watches the publishers of ``rule``'s topics. :attr:`blocked`: the topics whose
    messages get their stop value now — those with a foreign publisher (:attr:`foreign`,
    reported) and those with a publisher whose node's name discovery has not brought yet
    (stopped, not reported: after :data:`~bento_control.graph.sources.UNKNOWN_GRACE_S` it is
    foreign). ``on_change()`` is called when the blocked set changes. A message that comes
    while its subscription has matched more publishers than the last look saw (one matched
    since) has the guard look again at once, and gets its stop value while discovery has
    not brought that publisher's endpoint: no message of an unchecked publisher is passed."""

    REPORT_EVERY_S = 5.0

    def __init__(self, node: Node, rule: dict[str, set[str]], on_change: Callable[[], None],
                 period_s: float = 0.2) -> None:
        self.node, self.rule, self.on_change = node, rule, on_change
        self.foreign: dict[str, list[str]] = {}
        self.blocked: set[str] = set()
        self.seen: dict[str, list[str]] = {}  #: the named publishers of each topic, last look
        self.replaced = 0  #: messages replaced by their stop value
        self._reported = 0.0
        self._nameless: dict[bytes, float] = {}  #: endpoint gid -> when first seen nameless
        self.looked: dict[str, int] = {}  #: topic -> publishers (named or not) at the last look
        self.timer = steady_timer(node, period_s, self.check)
        node.get_logger().info("source check on " + "; ".join(
            f"{t} (allowed: {', '.join(sorted(n)) or 'none'})" for t, n in rule.items()))

    def check(self) -> None:
        t, nameless, seen, pending = time.monotonic(), {}, {}, set()
        for topic in self.rule:
            endpoints = [(bytes(e.endpoint_gid), qualified(e.node_namespace, e.node_name))
                         for e in self.node.get_publishers_info_by_topic(topic)]
            seen[topic], still = sources.named(endpoints, t, self._nameless)
            self.looked[topic] = len(endpoints)
            if any(t - since < sources.UNKNOWN_GRACE_S for since in still.values()):
                pending.add(topic)
            nameless |= still
        self._nameless, self.seen = nameless, seen
        now = sources.foreign(self.rule, seen)
        log = self.node.get_logger()
        if now != self.foreign:
            left = sorted(set(self.foreign) - set(now))
            self.foreign = now
            if now:
                log.error(f"foreign publisher on {self.describe()}: stopping the arm until "
                          "it leaves (a node the launch plan does not name; --no-source-check "
                          "turns this off)")
                self._reported = t
            if left:
                log.warning(f"foreign publishers left {', '.join(left)}: commands accepted again")
        elif now and t - self._reported >= self.REPORT_EVERY_S:
            log.error(f"still a foreign publisher on {self.describe()}; the arm stays stopped "
                      f"({self.replaced} messages stopped so far)")
            self._reported = t
        blocked = set(now) | pending
        if blocked != self.blocked:
            self.blocked = blocked
            self.on_change()

    def describe(self) -> str:
        """``topic: node, node; topic: ...`` of the foreign publishers now."""
        return "; ".join(f"{t}: {', '.join(n)}" for t, n in self.foreign.items())

    def describe_seen(self) -> str:
        """``topic: node, node; ...`` of every named publisher at the last look."""
        return "; ".join(f"{t}: {', '.join(sorted(n))}" for t, n in self.seen.items())

    def report(self, values: dict[str, str], level: int, message: str) -> tuple[int, str]:
        """An arm's diagnostics with the check in them: ``foreign_publishers`` and
        ``command_publishers`` added to ``values``; (level, message) raised to 2, "stopped"
        while a publisher is foreign (a worse level is kept)."""
        values["foreign_publishers"] = self.describe()
        values["command_publishers"] = self.describe_seen()
        if self.foreign and level < 2:
            return 2, "stopped: a foreign publisher on the command topic"
        return level, message

    def filter(self, topic: str, value, matched: int | None = None):
        """``value`` of ``topic``, or its stop value while the topic is blocked or while
        ``matched`` (the receiving subscription's matched publishers) is more than the last
        look saw and a look now does not see them all."""
        if matched is not None and matched > self.looked.get(topic, 0):
            self.check()  # a publisher matched since the last look
            if matched > self.looked.get(topic, 0):  # its endpoint is not discovered yet
                self.replaced += 1
                return sources.neutral(topic, value)
        if topic in self.blocked:
            self.replaced += 1
            return sources.neutral(topic, value)
        return value
