"""``bento topic`` and ``bento node``: ros2-style introspection of the running graph.

    bento topic list [-t] [--include-hidden-topics] [--timeout S]
    bento topic info TOPIC [-v] [--timeout S]
    bento topic echo TOPIC [--once] [--field A.B] [--qos-reliability reliable|best_effort]
                     [-l N | -f] [--timeout S]
    bento topic hz TOPIC [--window N] [--count K] [--timeout S]
    bento node list [-a] [--timeout S]
    bento node info NODE [--include-hidden] [--timeout S]

The output is shaped like the ros2 CLI's (ros2cli is not installed here). Every verb polls
the graph (never a fixed sleep) until what it was asked about appears, for at most
``--timeout`` seconds. A list waits until a node it would show (for ``topic list``: a node
``node list`` would show) is seen, the node of every endpoint is known, and the graph (its
nodes, topics and endpoints, so its participants) has stopped changing for a settle window
that adapts to what discovery does (:func:`settle_window`): at least ``SETTLE_S``, as long
as the first answer took to come (on a loaded CPU all of discovery is slow) and twice the
longest pause seen between two changes since then (participants come one after another,
in no particular order), at most ``MAX_SETTLE_S``. Once a node of a ``bento launch``
graph is seen, the launcher's plan (/bento/launch/plan, transient local: its nodes and the
topics they publish) is waited for too, and then ``node list`` waits until every node of
the plan is listed, ``topic list`` until every node and every topic of it is seen; the
plan complete, the pause term is dropped (the plan says what was still to come). What is
still missing at the deadline is named in one warning line on stderr (the list is printed
all the same, exit code 0). ``topic info`` and ``node info`` settle the same way, without
a plan. The topic verbs also wait for the nodes of the topic's endpoints, ``node info`` for
the node's endpoints. ``echo --once`` and ``hz --count`` also give up when no message comes
within ``--timeout``; without them they run, like ros2, until Ctrl-C.
Errors are one line on stderr (``bento topic echo: ...``) with exit code 1, 2 for usage
errors; Ctrl-C ends a verb quietly with exit code 0.

The CLI's own node is hidden (``_bento_cli_<pid>``), creates no rosout publisher and no
parameter services, and is left out of every listing. ROS arguments after ``--ros-args``
are passed to ``rclpy.init``.
"""
from __future__ import annotations

import argparse
import importlib
import math
import os
import re
import signal
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

from dataclasses import dataclass, field

import rclpy
import yaml
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSPolicyKind, QoSProfile,
                       ReliabilityPolicy)

from bento_control.launch.announce import LAUNCH_NODES, PLAN_QOS, LaunchPlan
from bento_control.ros.common import key_values
from bento_control.graph.topics import LAUNCH_PLAN

#: How long a verb waits for what it was asked about (s), unless --timeout says otherwise:
#: discovering all 8 participants of a real-time session took 2-3.5 s on a quiet 2-core
#: machine, up to 4.5 s on a loaded one. A list with a launch plan returns once the plan is
#: complete, so only an incomplete graph or an empty domain waits this long.
DEFAULT_TIMEOUT_S = 10.0
#: A graph answer counts as complete once it has not changed for this long (s), and for at
#: least as long as the first answer took to come (see :func:`settle_window`).
SETTLE_S = 0.3
#: ... and for this many times the longest pause between two changes seen so far,
GAP_FACTOR = 2.0
#: ... but never for longer than this (s); the verb's --timeout bounds the whole wait.
MAX_SETTLE_S = 5.0
#: Poll period while waiting for the graph (s).
POLL_S = 0.02
#: ros2 topic echo's default truncation of strings and sequences.
DEFAULT_TRUNCATE_LENGTH = 128
#: ros2 topic hz's default window (intervals).
DEFAULT_WINDOW = 10000
NS_PER_S = 1_000_000_000

T = TypeVar("T")


class GraphCliError(Exception):
    """A user-facing failure: printed as one line ``<prog>: <message>``, exit code 1."""


# ---------------------------------------------------------------------------------------
# Messages as YAML, field selection, message classes (no graph needed)
# ---------------------------------------------------------------------------------------

def is_message(value: Any) -> bool:
    """True for a ROS message instance (or class)."""
    return hasattr(value, "get_fields_and_field_types")


def message_to_plain(value: Any, truncate_length: int | None = None) -> Any:
    """A message (or field value) as plain dicts, lists and scalars, fields in .msg order.

    Like rosidl_runtime_py's ``message_to_ordereddict``: ``byte`` values become text, numpy
    and ``array.array`` values lists, and strings and sequences longer than
    ``truncate_length`` are cut, with ``'...'`` marking the cut.
    """
    if isinstance(value, (bytes, str)):
        text = value if isinstance(value, str) else "".join(chr(c) for c in value)
        if truncate_length is not None and len(text) > truncate_length:
            return text[:truncate_length] + "..."
        return text
    if isinstance(value, (bool, int, float)):
        return value
    if is_message(value):
        return {name: message_to_plain(getattr(value, name), truncate_length)
                for name in value.get_fields_and_field_types()}
    if not isinstance(value, (list, tuple)) and hasattr(value, "tolist"):
        value = value.tolist()  # numpy array or scalar, array.array
        if not isinstance(value, list):
            return value
    if isinstance(value, (list, tuple)):
        items = [message_to_plain(v, truncate_length) for v in value[:truncate_length]]
        if truncate_length is not None and len(value) > truncate_length:
            items.append("...")
        return items
    raise TypeError(f"cannot show a value of type {type(value).__name__}: {value!r}")


def to_yaml(value: Any) -> str:
    """``value`` (from :func:`message_to_plain`) as block YAML the way ros2 topic echo
    prints it: two-space nesting, ``- item`` sequences, strings quoted only where YAML
    needs it; ends with a newline."""
    text = yaml.safe_dump(value, allow_unicode=True, width=sys.maxsize,
                          default_flow_style=False, sort_keys=False)
    if not isinstance(value, (dict, list)) and text.endswith("\n...\n"):
        text = text[:-4]  # a bare scalar: drop YAML's document-end marker
    return text


def parse_field_path(text: str) -> list[str]:
    """``'a.b'`` -> ``['a', 'b']``; an empty path is an error."""
    parts = [p for p in text.split(".") if p]
    if not parts:
        raise GraphCliError(f"invalid field '{text}': empty field path")
    return parts


def select_field(msg: Any, path: Sequence[str], type_name: str) -> Any:
    """The value at dotted ``path`` inside ``msg`` (of type ``type_name``).

    Raises GraphCliError naming the valid fields where the path goes wrong.
    """
    value, where = msg, type_name
    for i, part in enumerate(path):
        if not is_message(value):
            raise GraphCliError(f"invalid field '{'.'.join(path)}': "
                                f"'{'.'.join(path[:i])}' is a {where}, it has no fields")
        fields = value.get_fields_and_field_types()
        if part not in fields:
            raise GraphCliError(f"invalid field '{'.'.join(path)}': {where} has no field "
                                f"'{part}' (fields: {', '.join(fields) or 'none'})")
        value, where = getattr(value, part), fields[part]
    return value


def message_class(type_name: str) -> type:
    """The Python class of ``pkg/msg/Type`` (or ``pkg/Type``), imported as ``pkg.msg.Type``."""
    parts = type_name.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(parts):
        raise GraphCliError(f"unknown message type '{type_name}': expected pkg/msg/Type")
    module_name, class_name = ".".join(parts[:2]), parts[2]
    try:
        cls = getattr(importlib.import_module(module_name), class_name)
    except (ImportError, AttributeError) as err:
        raise GraphCliError(f"unknown message type '{type_name}': cannot import "
                            f"{module_name}.{class_name} ({err})") from None
    if not is_message(cls):
        raise GraphCliError(f"unknown message type '{type_name}': "
                            f"{module_name}.{class_name} is not a message class")
    return cls


def expand_topic(name: str, node_name: str, namespace: str = "/") -> str:
    """``name`` fully qualified and validated (relative names resolve against ``namespace``).

    Raises GraphCliError with rcl's reason, on one line, for a bad name.
    """
    from rclpy.exceptions import NameValidationException
    from rclpy.expand_topic_name import expand_topic_name
    from rclpy.validate_full_topic_name import validate_full_topic_name
    try:
        full = expand_topic_name(name, node_name, namespace)
        validate_full_topic_name(full)
    except NameValidationException as err:
        reason = str(err).splitlines()[0].removeprefix("Invalid topic name: ").rstrip(":")
        raise GraphCliError(f"invalid topic name '{name}': {reason}") from None
    except ValueError as err:  # from rcl's expansion; drop its ", at file.c:NN" suffix
        reason = re.sub(r", at \S+:\d+$", "", str(err).splitlines()[0])
        reason = reason.removeprefix(f"topic name '{name}' is invalid: ")
        raise GraphCliError(f"invalid topic name '{name}': {reason}") from None
    return full


def split_node_name(name: str) -> tuple[str, str]:
    """``'/ns/node'`` (or ``'node'``) -> ``('node', '/ns')``, validated."""
    from rclpy.exceptions import InvalidNamespaceException, InvalidNodeNameException
    from rclpy.validate_namespace import validate_namespace
    from rclpy.validate_node_name import validate_node_name
    full = name if name.startswith("/") else "/" + name
    namespace, _, base = full.rpartition("/")
    namespace = namespace or "/"
    try:
        validate_node_name(base)
        validate_namespace(namespace)
    except (InvalidNodeNameException, InvalidNamespaceException) as err:
        reason = str(err).splitlines()[0].rstrip(":")
        raise GraphCliError(f"invalid node name '{name}': {reason}") from None
    return base, namespace


def full_node_name(name: str, namespace: str) -> str:
    return namespace.rstrip("/") + "/" + name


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


# ---------------------------------------------------------------------------------------
# The graph
# ---------------------------------------------------------------------------------------

def cli_node_name() -> str:
    """This process's hidden node name (``_bento_cli_<pid>``, like ros2's ``_ros2cli_<pid>``)."""
    return f"_bento_cli_{os.getpid()}"


def is_hidden_name(name: str) -> bool:
    """A topic, service or node name with a token starting with '_' (ros2 hides those)."""
    return any(token.startswith("_") for token in name.split("/"))


#: What the graph cache says for an endpoint whose participant's node list has not been
#: discovered yet (rmw_dds_common): discovery of that participant is still going on.
UNKNOWN_NODE_NAME = "_NODE_NAME_UNKNOWN_"
UNKNOWN_NODE_NAMESPACE = "_NODE_NAMESPACE_UNKNOWN_"


def endpoint_node_known(info: Any) -> bool:
    """False for a TopicEndpointInfo whose node the graph does not know yet."""
    return (info.node_name != UNKNOWN_NODE_NAME
            and info.node_namespace != UNKNOWN_NODE_NAMESPACE)


def settle_window(settle_s: float, first_s: float, longest_gap_s: float,
                  cap_s: float = MAX_SETTLE_S) -> float:
    """How long a graph answer must stay unchanged to count as complete (s).

    ``settle_s`` at least; at least ``first_s``, how long the first ready answer took to
    come after discovery started (on a loaded CPU all of discovery is slow, and a pause of a
    fixed length between two of its steps does not mean that it is over); at least
    ``GAP_FACTOR`` times ``longest_gap_s``, the longest pause seen between two successive
    changes (discovery comes in bursts, one participant after the other); at most ``cap_s``.
    0 when ``settle_s`` is 0 (no settling asked for).
    """
    if settle_s <= 0:
        return 0.0
    return min(cap_s, max(settle_s, first_s, GAP_FACTOR * longest_gap_s))


#: :attr:`Graph.plan` while a node of a launch graph is seen but no plan has come yet.
PLAN_PENDING = "pending"


def plan_missing(plan: LaunchPlan | str | None, nodes: Sequence[str],
                 topics: Sequence[str] | None = None) -> list[str]:
    """The plan's nodes not in ``nodes`` and, with ``topics``, its topics not in ``topics``
    (sorted, nodes first); the plan topic while no plan has come; nothing without a plan."""
    if plan is None:
        return []
    if plan == PLAN_PENDING:
        return [LAUNCH_PLAN]
    return (sorted(plan.nodes - set(nodes))
            + (sorted(plan.topics - set(topics)) if topics is not None else []))


@dataclass(frozen=True)
class GraphState:
    """What a list sees: the other nodes (fully qualified, hidden ones only if asked for),
    the topics with their types, and the endpoints of nodes shown (topic, kind, gid, node),
    so their participants too. Endpoints whose node is not known yet are only counted
    (``unknown``, not compared): once known they show up as endpoints of their node."""

    nodes: tuple[str, ...]
    topics: tuple[tuple[str, tuple[str, ...]], ...]
    endpoints: frozenset = frozenset()
    unknown: int = field(default=0, compare=False)

    @property
    def topic_names(self) -> list[str]:
        return [t for t, _ in self.topics]


class Graph:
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

    def __enter__(self) -> Graph:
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


def single_type(topic: str, types: Sequence[str]) -> str:
    if len(types) != 1:
        raise GraphCliError(f"topic '{topic}' has more than one type: {', '.join(types)}")
    return types[0]


def echo_qos(publishers_qos: Sequence[QoSProfile], reliability: str | None = None) -> QoSProfile:
    """The subscription QoS of ros2 topic echo: best effort and volatile, except reliable
    (transient local) when every publisher offers it; ``reliability`` given, that instead."""
    profile = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                         reliability=ReliabilityPolicy.BEST_EFFORT,
                         durability=DurabilityPolicy.VOLATILE)
    if reliability is not None:
        profile.reliability = (ReliabilityPolicy.RELIABLE if reliability == "reliable"
                               else ReliabilityPolicy.BEST_EFFORT)
        return profile
    if publishers_qos and all(q.reliability == ReliabilityPolicy.RELIABLE
                              for q in publishers_qos):
        profile.reliability = ReliabilityPolicy.RELIABLE
    if publishers_qos and all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL
                              for q in publishers_qos):
        profile.durability = DurabilityPolicy.TRANSIENT_LOCAL
    return profile


#: ros2 topic hz's subscription: best effort and volatile match every publisher, and a
#: transient-local publisher's history does not arrive as one burst.
HZ_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                    reliability=ReliabilityPolicy.BEST_EFFORT,
                    durability=DurabilityPolicy.VOLATILE)


# ---------------------------------------------------------------------------------------
# Verbs
# ---------------------------------------------------------------------------------------

def wait_for_list(graph: Graph, args: argparse.Namespace, topics: bool,
                  hidden: bool = False) -> GraphState | None:
    """The graph settled for a list (see the module's doc): ready once a node ``node list``
    would show is seen and every endpoint's node is known, complete once every node of the
    launch plan is seen and, with ``topics``, every topic of it (every participant
    discovered, so also the topics the plan does not name). What of the plan is still
    missing at the deadline is named in one warning line on stderr."""
    def missing(state: GraphState | None) -> list[str]:
        return plan_missing(graph.plan, state.nodes if state else (),
                            (state.topic_names if state else ()) if topics else None)

    def ready(state: GraphState) -> bool:
        # without -a, other CLI processes (hidden nodes) alone are not the graph asked about
        return bool(state.nodes) and not state.unknown

    def complete(state: GraphState) -> bool | None:
        return None if graph.plan is None else not missing(state)

    found = graph.wait_for(lambda: graph.graph_state(hidden), args.timeout, SETTLE_S,
                           ready, complete)
    if graph.plan == PLAN_PENDING:
        print(f"{args.prog}: warning: nodes of a bento launch graph are seen but not the "
              f"launcher's plan ({LAUNCH_PLAN}) within {args.timeout:g} s: the list may be "
              f"incomplete", file=sys.stderr, flush=True)
    elif names := missing(found):
        print(f"{args.prog}: warning: in the launch plan but not seen within "
              f"{args.timeout:g} s: {', '.join(names)}", file=sys.stderr, flush=True)
    return found


def topic_list(graph: Graph, args: argparse.Namespace) -> int:
    found = wait_for_list(graph, args, topics=True)
    for topic, types in found.topics if found else ():
        if is_hidden_name(topic) and not args.include_hidden_topics:
            continue
        print(f"{topic} [{', '.join(types)}]" if args.show_types else topic)
    return 0


def topic_info(graph: Graph, args: argparse.Namespace) -> int:
    types, publishers, subscriptions = graph.wait_for_topic(args.topic, args.timeout, SETTLE_S,
                                                            subscriptions=True)
    end = "\n\n" if args.verbose else "\n"
    print(f"Type: {', '.join(types)}", end=end)
    print(f"Publisher count: {len(publishers)}", end=end)
    if args.verbose:
        for info in publishers:
            print(info, end=end)
    print(f"Subscription count: {len(subscriptions)}", end=end)
    if args.verbose:
        for info in subscriptions:
            print(info, end=end)
    return 0


def topic_echo(graph: Graph, args: argparse.Namespace) -> int:
    topic = args.topic
    field = parse_field_path(args.field) if args.field is not None else None
    # settled: the publishers' QoS decides the subscription's
    types, publishers, _ = graph.wait_for_topic(topic, args.timeout, SETTLE_S)
    type_name = single_type(topic, types)
    cls = message_class(type_name)
    if field is not None:
        select_field(cls(), field, type_name)  # a bad field fails now, not per message
    truncate = None if args.full_length else args.truncate_length
    qos = echo_qos([i.qos_profile for i in publishers], args.qos_reliability)
    received = 0

    def on_message(msg) -> None:
        nonlocal received
        if args.once and received:
            return
        received += 1
        value = select_field(msg, field, type_name) if field is not None else msg
        print(to_yaml(message_to_plain(value, truncate)), end="---\n", flush=True)

    incompatible: list[str] = []  # QoS policies a publisher offers incompatibly

    def on_incompatible_qos(event) -> None:
        policy = QoSPolicyKind(event.last_policy_kind).name
        if not incompatible and not args.once:
            print(f"{args.prog}: warning: a publisher on '{topic}' offers incompatible QoS "
                  f"({policy}); it sends nothing here", file=sys.stderr, flush=True)
        incompatible.append(policy)

    graph.node.create_subscription(
        cls, topic, on_message, qos,
        event_callbacks=SubscriptionEventCallbacks(incompatible_qos=on_incompatible_qos))
    deadline = time.monotonic() + args.timeout
    while not (args.once and received):
        if args.once and time.monotonic() > deadline:
            why = (f" (a publisher offers incompatible QoS: {incompatible[-1]})"
                   if incompatible else "")
            raise GraphCliError(f"no message on '{topic}' within {args.timeout:g} s{why}")
        graph.spin_once(0.05)
    return 0


def topic_hz(graph: Graph, args: argparse.Namespace) -> int:
    topic = args.topic
    cls = message_class(single_type(topic, graph.wait_for_topic(topic, args.timeout)[0]))
    stats = RateStats(args.window)
    graph.node.create_subscription(cls, topic, lambda _raw: stats.add(time.monotonic_ns()),
                                   HZ_QOS, raw=True)
    deadline = time.monotonic() + args.timeout
    reports = 0
    while args.count is None or reports < args.count:
        graph.spin_once(0.05)
        if args.count is not None and stats.last_ns is None and time.monotonic() > deadline:
            raise GraphCliError(f"no message on '{topic}' within {args.timeout:g} s")
        text = stats.report()
        if text is not None:
            print(text, flush=True)
            reports += 1
    return 0


def node_list(graph: Graph, args: argparse.Namespace) -> int:
    found = wait_for_list(graph, args, topics=False, hidden=args.all)
    for name in found.nodes if found else ():
        print(name)
    return 0


NODE_SECTIONS = ("Subscribers", "Publishers", "Service Servers", "Service Clients",
                 "Action Servers", "Action Clients")


def node_info(graph: Graph, args: argparse.Namespace) -> int:
    name, namespace = split_node_name(args.node)
    # a node seen without any endpoint: its endpoints are still being discovered (every
    # rclpy and rclcpp node publishes /parameter_events unless told not to)
    found = graph.wait_for(lambda: graph.node_interfaces(name, namespace), args.timeout,
                           SETTLE_S, ready=any)
    if found is None:
        raise GraphCliError(f"node '{full_node_name(name, namespace)}' not found in the "
                            f"graph within {args.timeout:g} s")
    lines = [full_node_name(name, namespace)]
    for title, entries in zip(NODE_SECTIONS, found):
        lines.append(f"  {title}:")
        shown = [f"    {n}: {', '.join(types)}" for n, types in entries
                 if args.include_hidden or not is_hidden_name(n)]
        lines += shown or [""]  # like ros2: an empty section is one blank line
    print("\n".join(lines))
    return 0


# ---------------------------------------------------------------------------------------
# Command lines
# ---------------------------------------------------------------------------------------

def _positive_float(text: str) -> float:
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return value


def _positive_int(text: str) -> int:
    value = int(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text}")
    return value


def _add_timeout(parser: argparse.ArgumentParser, what: str) -> None:
    parser.add_argument("--timeout", type=_positive_float, default=DEFAULT_TIMEOUT_S,
                        metavar="S", help=f"seconds to wait for {what} "
                                          f"(default {DEFAULT_TIMEOUT_S:g})")


def _topic_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="bento topic",
                                     description="Inspect the topics of the running graph.")
    verbs = parser.add_subparsers(dest="verb", required=True, metavar="VERB")

    p = verbs.add_parser("list", help="the topics, sorted")
    p.add_argument("-t", "--show-types", action="store_true", help="show each topic's type")
    p.add_argument("--include-hidden-topics", action="store_true",
                   help="also topics with a name token starting with '_'")
    _add_timeout(p, "the graph")
    p.set_defaults(run=topic_list)

    p = verbs.add_parser("info", help="a topic's type and publisher/subscription counts")
    p.add_argument("topic", help="topic name, e.g. /bento/arm/joint_states")
    p.add_argument("-v", "--verbose", action="store_true",
                   help="also each endpoint's node, namespace and QoS")
    _add_timeout(p, "the topic")
    p.set_defaults(run=topic_info)

    p = verbs.add_parser("echo", help="print a topic's messages as YAML")
    p.add_argument("topic", help="topic name")
    p.add_argument("--once", action="store_true", help="print one message and exit")
    p.add_argument("--field", metavar="A.B", help="print only this (dotted) field")
    p.add_argument("--qos-reliability", choices=["reliable", "best_effort"],
                   help="subscribe with this reliability (and volatile durability) instead "
                        "of matching the publishers")
    p.add_argument("-l", "--truncate-length", type=_positive_int,
                   default=DEFAULT_TRUNCATE_LENGTH, metavar="N",
                   help=f"cut strings and sequences after N items "
                        f"(default {DEFAULT_TRUNCATE_LENGTH})")
    p.add_argument("-f", "--full-length", action="store_true", help="never cut")
    _add_timeout(p, "the topic (and, with --once, for its first message)")
    p.set_defaults(run=topic_echo)

    p = verbs.add_parser("hz", help="a topic's receive rate, about once per second")
    p.add_argument("topic", help="topic name")
    p.add_argument("-w", "--window", type=_positive_int, default=DEFAULT_WINDOW, metavar="N",
                   help=f"intervals to average over (default {DEFAULT_WINDOW})")
    p.add_argument("--count", type=_positive_int, metavar="K",
                   help="stop after K reports (default: run until Ctrl-C)")
    _add_timeout(p, "the topic (and, with --count, for its first message)")
    p.set_defaults(run=topic_hz)
    return parser


def _node_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="bento node",
                                     description="Inspect the nodes of the running graph.")
    verbs = parser.add_subparsers(dest="verb", required=True, metavar="VERB")

    p = verbs.add_parser("list", help="fully qualified node names, sorted")
    p.add_argument("-a", "--all", action="store_true",
                   help="also hidden nodes (names starting with '_')")
    _add_timeout(p, "the graph")
    p.set_defaults(run=node_list)

    p = verbs.add_parser("info", help="a node's topics, services and actions")
    p.add_argument("node", help="node name, e.g. /bento_arm_sim")
    p.add_argument("--include-hidden", action="store_true",
                   help="also hidden topics and services")
    _add_timeout(p, "the node")
    p.set_defaults(run=node_info)
    return parser


def _run(parser: argparse.ArgumentParser, argv: Sequence[str]) -> int:
    """Parse (ROS args split off), run the chosen verb; errors as one line, exit codes."""
    argv = list(argv)
    ros_args: list[str] = []
    if "--ros-args" in argv:
        from rclpy.utilities import remove_ros_args
        user = remove_ros_args(["bento", *argv])[1:]
        ros_args = argv[argv.index("--ros-args"):]
        argv = user
    try:
        args = parser.parse_args(argv)
    except SystemExit as stop:  # usage error (2) or --help (0)
        return int(stop.code or 0)
    prog = args.prog = f"{parser.prog} {args.verb}"
    graph = None
    try:
        if hasattr(args, "topic"):
            args.topic = expand_topic(args.topic, cli_node_name())
        graph = Graph(ros_args)
        return args.run(graph, args)
    except GraphCliError as err:
        print(f"{prog}: {err}", file=sys.stderr)
        return 1
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    except BrokenPipeError:
        sys.stderr.close()  # `| head` closed our stdout: nothing left to say
        return 0
    except Exception as err:  # an rclpy/rmw failure: one line, not a traceback
        print(f"{prog}: {type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''}",
              file=sys.stderr)
        return 1
    finally:
        if graph is not None:
            graph.close()


def topic_main(argv: list[str]) -> int:
    """``bento topic VERB ...``; returns the exit code."""
    return _run(_topic_parser(), argv)


def node_main(argv: list[str]) -> int:
    """``bento node VERB ...``; returns the exit code."""
    return _run(_node_parser(), argv)


def main(argv: list[str] | None = None) -> int:
    """``topic ...`` or ``node ...`` (for ``python -m bento_control.introspect.graph_cli``)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    commands = {"topic": topic_main, "node": node_main}
    usage = "usage: python -m bento_control.introspect.graph_cli {topic,node} VERB ..."
    if argv[:1] in (["-h"], ["--help"]):
        print(usage)
        return 0
    if not argv or argv[0] not in commands:
        print(f"{usage}\npython -m bento_control.introspect.graph_cli: error: the first argument "
              "must be 'topic' or 'node'", file=sys.stderr)
        return 2
    return commands[argv[0]](argv[1:])


if __name__ == "__main__":
    import signal
    signal.signal(signal.SIGPIPE, signal.SIG_DFL)
    sys.exit(main(sys.argv[1:]))
