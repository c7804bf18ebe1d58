"""The verbs of ``bento topic`` (list, info, echo, hz) and ``bento node`` (list, info), each
``verb(graph, args) -> exit code``, and the subscription QoS of echo and hz."""
from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSPolicyKind, QoSProfile, ReliabilityPolicy

from bento_control.graph.topics import LAUNCH_PLAN, message_class
from bento_control.introspect.graph_state import PLAN_PENDING, SETTLE_S, GraphState, plan_missing
from bento_control.introspect.live_graph import LiveGraph
from bento_control.introspect.names import (GraphCliError, full_node_name, is_hidden_name,
                                            single_type, split_node_name)
from bento_control.introspect.rates import RateStats
from bento_control.introspect.render import (message_to_plain, parse_field_path, select_field,
                                             to_yaml)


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


def wait_for_list(graph: LiveGraph, args: argparse.Namespace, topics: bool,
                  hidden: bool = False) -> GraphState | None:
    """The graph settled for a list (see :mod:`bento_control.introspect.cli`'s doc): ready
    once a node ``node list`` would show is seen and every endpoint's node is known,
    complete once every node of the launch plan is seen and, with ``topics``, every topic
    of it (every participant discovered, so also the topics the plan does not name). What
    of the plan is still missing at the deadline is named in one warning line on stderr."""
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


def topic_list(graph: LiveGraph, args: argparse.Namespace) -> int:
    found = wait_for_list(graph, args, topics=True)
    for topic, types in found.topics if found else ():
        if is_hidden_name(topic) and not args.include_hidden_topics:
            continue
        print(f"{topic} [{', '.join(types)}]" if args.show_types else topic)
    return 0


def topic_info(graph: LiveGraph, args: argparse.Namespace) -> int:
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


def topic_echo(graph: LiveGraph, args: argparse.Namespace) -> int:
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


def topic_hz(graph: LiveGraph, args: argparse.Namespace) -> int:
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


def node_list(graph: LiveGraph, args: argparse.Namespace) -> int:
    found = wait_for_list(graph, args, topics=False, hidden=args.all)
    for name in found.nodes if found else ():
        print(name)
    return 0


NODE_SECTIONS = ("Subscribers", "Publishers", "Service Servers", "Service Clients",
                 "Action Servers", "Action Clients")


def node_info(graph: LiveGraph, args: argparse.Namespace) -> int:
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
