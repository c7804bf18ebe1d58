"""The live graph: one rclpy context with the CLI's hidden node, polled (never a fixed
sleep) until a probe's answer is ready and has settled; watches for the launch plan."""
from __future__ import annotations

import signal
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from bento_control.graph.announce import LAUNCH_NODES, LaunchPlan
from bento_control.graph.topics import LAUNCH_PLAN
from bento_control.introspect.graph_state import (PLAN_PENDING, GraphState, endpoint_node_known,
                                                  settle_window)
from bento_control.introspect.names import GraphCliError, cli_node_name, full_node_name
from bento_control.ros.common import PLAN_QOS, key_values

#: Poll period while waiting for the graph (s).
POLL_S = 0.02

T = TypeVar("T")


class LiveGraph:
    """One rclpy context with the CLI's hidden node; polls the graph until a probe answers."""

    #: The clock of :meth:`wait_for` (s).
    clock: Callable[[], float] = staticmethod(time.monotonic)

    def __init__(self, ros_args: Sequence[str] = ()) -> None:
        #: When discovery started (the context's participant is created by rclpy.init).
        self.started = self.clock()
        self.context = rclpy.Context()
        self.node = None
        self.executor = None
        self.interrupted = False
        self._plan_sub = None
        self._plan: LaunchPlan | None = None  #: the union of the plans received
        if threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGINT, self._on_sigint)
        rclpy.init(args=["bento", *ros_args], context=self.context)
        try:
            self.node = rclpy.create_node(cli_node_name(), context=self.context,
                                          enable_rosout=False, start_parameter_services=False)
            self.executor = SingleThreadedExecutor(context=self.context)
            self.executor.add_node(self.node)
        except BaseException:
            self.close()
            raise

    def _on_sigint(self, signum, frame) -> None:
        self.interrupted = True  # acted on in spin_once

    def close(self) -> None:
        if self.executor is not None:
            self.executor.shutdown(timeout_sec=0.0)
        if self.node is not None:
            self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)

    def __enter__(self) -> LiveGraph:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def name(self) -> str:
        return self.node.get_name()

    def spin_once(self, timeout_s: float = POLL_S) -> None:
        """Run one ready callback, or wait up to ``timeout_s``; raise if ROS was shut down.

        Ctrl-C is turned into KeyboardInterrupt here, between two waits, never inside
        rclpy (an interrupt inside the executor could leave it holding a lock, and the
        clean-up after it would hang)."""
        if not self.context.ok():
            raise ExternalShutdownException()
        self.executor.spin_once(timeout_sec=timeout_s)
        if self.interrupted:
            raise KeyboardInterrupt

    def wait_for(self, probe: Callable[[], T | None], timeout_s: float,
                 settle_s: float = 0.0,
                 ready: Callable[[T], bool] | None = None,
                 complete: Callable[[T], bool | None] | None = None) -> T | None:
        """Poll ``probe()`` until its answer is not None, ``ready(answer)`` (if given), not
        ``complete(answer) is False`` (if given) and the answer has not changed for a
        while; returns the last answer at the deadline (None if there never was one), ready
        or not.

        "A while" is :func:`settle_window` of ``settle_s``, of how long the first ready
        answer took to come after discovery started, and of the longest pause between two
        successive changes since then (the first ready answer counting as one); with
        ``settle_s`` == 0 the first ready answer is returned. ``complete`` says whether
        everything known to be coming has come (e.g. everything of the launch plan seen),
        None if nothing is known (no plan): it does not count for how long the first ready
        answer took, and once it is True the pause term is dropped (the pauses only matter
        while it is not known what is still to come).
        """
        deadline = self.clock() + timeout_s
        value: T | None = None
        since = 0.0  # when the answer last changed
        first_s: float | None = None  # how long the first ready answer took to come
        changed_at = 0.0  # the last change since the first ready answer (or that answer)
        longest_gap = 0.0  # the longest pause between two of these
        while True:
            now = self.clock()
            current = probe()
            if current is None or value is None or current != value:
                since = now
                if first_s is not None:
                    longest_gap = max(longest_gap, now - changed_at)
                    changed_at = now
            value = current  # equal, it can still differ in what is not compared (readiness)
            is_ready = value is not None and (ready is None or ready(value))
            if is_ready and first_s is None:
                first_s, changed_at = now - self.started, now
            done = None if complete is None or not is_ready else complete(value)
            if is_ready and done is not False:
                gap = 0.0 if done else longest_gap
                if now - since >= settle_window(settle_s, first_s, gap):
                    return value
            if now >= deadline:
                return value
            self.spin_once()

    # --- graph queries (the CLI's own node left out) ----------------------------------

    def other_nodes(self) -> list[tuple[str, str]]:
        """(name, namespace) of every node but this one."""
        return [(n, ns) for n, ns in self.node.get_node_names_and_namespaces()
                if not (n == self.name and ns == self.node.get_namespace())]

    def topic_types(self) -> dict[str, list[str]]:
        """topic -> types, leaving out topics that only this node uses (/parameter_events,
        the launch plan after its launcher has gone)."""
        n, ns = self.name, self.node.get_namespace()
        own_pub = {t for t, _ in self.node.get_publisher_names_and_types_by_node(n, ns)}
        own_sub = {t for t, _ in self.node.get_subscriber_names_and_types_by_node(n, ns)}
        out = {}
        for topic, types in self.node.get_topic_names_and_types():
            mine = (int(topic in own_pub), int(topic in own_sub))
            if any(mine) and self.node.count_publishers(topic) <= mine[0] \
                    and self.node.count_subscribers(topic) <= mine[1]:
                continue
            out[topic] = list(types)
        return out

    def graph_state(self, hidden: bool = False) -> GraphState | None:
        """The graph as a list sees it (see :class:`GraphState`; hidden nodes and their
        endpoints only with ``hidden``); None while no other node, not even a hidden one,
        is seen. Watches for the launch plan (see :attr:`plan`) on the way."""
        others = self.other_nodes()
        if not others:
            return None
        nodes = tuple(sorted({full_node_name(n, ns) for n, ns in others
                              if hidden or not n.startswith("_")}))
        self._watch_plan(nodes)
        types = self.topic_types()
        mine = (self.name, self.node.get_namespace())
        endpoints, unknown = set(), 0
        for topic in types:
            for kind, infos in (("publisher", self.node.get_publishers_info_by_topic(topic)),
                                ("subscription",
                                 self.node.get_subscriptions_info_by_topic(topic))):
                for i in infos:
                    if not endpoint_node_known(i):
                        unknown += 1
                    elif (i.node_name, i.node_namespace) != mine \
                            and (hidden or not i.node_name.startswith("_")):
                        endpoints.add((topic, kind, bytes(i.endpoint_gid),
                                       full_node_name(i.node_name, i.node_namespace)))
        return GraphState(nodes, tuple(sorted((t, tuple(ty)) for t, ty in types.items())),
                          frozenset(endpoints), unknown)

    # --- the launch plan --------------------------------------------------------------

    @property
    def plan(self) -> LaunchPlan | str | None:
        """The launch plan(s) received (:class:`LaunchPlan`), PLAN_PENDING while a node of a
        launch graph is seen but no plan has come yet, None otherwise."""
        if self._plan is not None:
            return self._plan
        return PLAN_PENDING if self._plan_sub is not None else None

    def _watch_plan(self, nodes: Sequence[str]) -> None:
        """Subscribe to the launch plan once a node of a launch graph is seen (not on the
        plan topic alone: a bag being played back can have it)."""
        if self._plan_sub is None and not LAUNCH_NODES.isdisjoint(nodes):
            from diagnostic_msgs.msg import DiagnosticArray
            self._plan_sub = self.node.create_subscription(DiagnosticArray, LAUNCH_PLAN,
                                                           self._on_plan, PLAN_QOS)

    def _on_plan(self, msg: Any) -> None:
        plan = LaunchPlan.from_key_values(key_values(msg))
        self._plan = plan if self._plan is None else self._plan | plan

    def node_interfaces(self, name: str, namespace: str) -> tuple | None:
        """The node's (subscribers, publishers, service servers, service clients, action
        servers, action clients), each a tuple of (name, types); None if it is not seen."""
        from rclpy.action import (get_action_client_names_and_types_by_node,
                                  get_action_server_names_and_types_by_node)
        from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
        if (name, namespace) not in self.other_nodes():
            return None
        n = self.node
        try:
            lists = (n.get_subscriber_names_and_types_by_node(name, namespace),
                     n.get_publisher_names_and_types_by_node(name, namespace),
                     n.get_service_names_and_types_by_node(name, namespace),
                     n.get_client_names_and_types_by_node(name, namespace),
                     get_action_server_names_and_types_by_node(n, name, namespace),
                     get_action_client_names_and_types_by_node(n, name, namespace))
        except _rclpy.NodeNameNonExistentError:
            return None
        return tuple(tuple(sorted((t, tuple(ty)) for t, ty in lst)) for lst in lists)

    def topic(self, topic: str, subscriptions: bool = True
              ) -> tuple[tuple[str, ...], tuple, tuple] | None:
        """The topic's (types, publishers, subscriptions), the endpoints TopicEndpointInfo in
        the graph's order and the CLI's own left out (subscriptions empty unless asked for);
        None if the topic is not seen."""
        types = self.topic_types().get(topic)
        if not types:
            return None
        mine = (self.name, self.node.get_namespace())

        def others(infos):
            return tuple(i for i in infos if (i.node_name, i.node_namespace) != mine)
        return (tuple(types), others(self.node.get_publishers_info_by_topic(topic)),
                others(self.node.get_subscriptions_info_by_topic(topic)) if subscriptions
                else ())

    def wait_for_topic(self, topic: str, timeout_s: float, settle_s: float = 0.0,
                       subscriptions: bool = False) -> tuple[tuple[str, ...], tuple, tuple]:
        """The topic's (types, publishers, subscriptions) (see :meth:`topic`) once it is in
        the graph, waiting also for the nodes of these endpoints (an endpoint can be
        discovered before its node is), and with ``settle_s`` until they stop changing;
        GraphCliError if the topic is not seen within ``timeout_s``."""
        found = self.wait_for(lambda: self.topic(topic, subscriptions), timeout_s, settle_s,
                              ready=lambda t: all(map(endpoint_node_known, t[1] + t[2])))
        if found is None:
            raise GraphCliError(f"topic '{topic}' not found in the graph "
                                f"within {timeout_s:g} s")
        return found
