"""What the graph answers while it is polled: how long an answer must stay unchanged to
count as complete (:func:`settle_window`), what a list sees (:class:`GraphState`), whether
an endpoint's node is known yet, and what of a launch plan is still missing."""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from bento_control.graph.announce import LaunchPlan
from bento_control.graph.topics import LAUNCH_PLAN

#: A graph answer counts as complete once it has not changed for this long (s), and for at
#: least as long as the first answer took to come (see :func:`settle_window`).
SETTLE_S = 0.3
#: ... and for this many times the longest pause between two changes seen so far,
GAP_FACTOR = 2.0
#: ... but never for longer than this (s); the verb's --timeout bounds the whole wait.
MAX_SETTLE_S = 5.0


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


#: :attr:`LiveGraph.plan` while a node of a launch graph is seen but no plan has come yet.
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
