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
that adapts to what discovery does (:func:`.graph_state.settle_window`): at least
``SETTLE_S``, as long as the first answer took to come (on a loaded CPU all of discovery
is slow) and twice the longest pause seen between two changes since then (participants
come one after another, in no particular order), at most ``MAX_SETTLE_S``. Once a node of
a ``bento launch`` graph is seen, the launcher's plan (/bento/launch/plan, transient
local: its nodes and the topics they publish) is waited for too, and then ``node list``
waits until every node of the plan is listed, ``topic list`` until every node and every
topic of it is seen; the plan complete, the pause term is dropped (the plan says what was
still to come). What is still missing at the deadline is named in one warning line on
stderr (the list is printed all the same, exit code 0). ``topic info`` and ``node info``
settle the same way, without a plan. The topic verbs also wait for the nodes of the
topic's endpoints, ``node info`` for the node's endpoints. ``echo --once`` and
``hz --count`` also give up when no message comes within ``--timeout``; without them they
run, like ros2, until Ctrl-C. Errors are one line on stderr (``bento topic echo: ...``) with
exit code 1, 2 for usage errors; Ctrl-C ends a verb quietly with exit code 0.

Each verb's participant talks to the graph over loopback UDP only, without shared memory,
as the graph's own participants do (``bento`` configures its process so:
``config/fastdds.xml``; many verbs started at once made Fast DDS 2.14 contend for
shared-memory ports), unless the environment names a profiles file of its own.

The CLI's own node is hidden (``_bento_cli_<pid>``), creates no rosout publisher and no
parameter services, and is left out of every listing. ROS arguments after ``--ros-args``
are passed to ``rclpy.init``.
"""
from __future__ import annotations

import argparse
import os
import signal
import sys
from collections.abc import Sequence

from rclpy.executors import ExternalShutdownException

from bento_control.cli.args import OneLineParser
from bento_control.graph.errors import UnknownType
from bento_control.introspect.live_graph import LiveGraph
from bento_control.introspect.names import GraphCliError, cli_node_name, expand_topic
from bento_control.introspect.rates import DEFAULT_WINDOW
from bento_control.introspect.render import DEFAULT_TRUNCATE_LENGTH
from bento_control.introspect.verbs import (node_info, node_list, topic_echo, topic_hz, topic_info,
                                            topic_list)

#: How long a verb waits for what it was asked about (s), unless --timeout says otherwise:
#: discovering all 8 participants of a real-time session took 2-3.5 s on a quiet 2-core
#: machine, up to 4.5 s on a loaded one. A list with a launch plan returns once the plan is
#: complete, so only an incomplete graph or an empty domain waits this long.
DEFAULT_TIMEOUT_S = 10.0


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
    parser = OneLineParser(prog="bento topic",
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
    parser = OneLineParser(prog="bento node",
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
        graph = LiveGraph(ros_args)
        return args.run(graph, args)
    except (GraphCliError, UnknownType) as err:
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
    """``topic ...`` or ``node ...`` (for ``python -m bento_control.introspect.cli``)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    commands = {"topic": topic_main, "node": node_main}
    usage = "usage: python -m bento_control.introspect.cli {topic,node} VERB ..."
    if argv[:1] in (["-h"], ["--help"]):
        print(usage)
        return 0
    if not argv or argv[0] not in commands:
        print(f"{usage}\npython -m bento_control.introspect.cli: error: the first argument "
              "must be 'topic' or 'node'", file=sys.stderr)
        return 2
    return commands[argv[0]](argv[1:])


if __name__ == "__main__":
    from bento_control.launch import transport
    signal.signal(signal.SIGPIPE, signal.SIG_DFL)
    transport.local_environment(os.environ)  # as `bento` does (bento_control.cli.main)
    sys.exit(main(sys.argv[1:]))
