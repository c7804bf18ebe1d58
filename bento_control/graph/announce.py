"""The launch plan: what ``bento launch`` announces on /bento/launch/plan so that ``bento
node list`` and ``bento topic list`` know what is still to be discovered.

One definition for the launcher, which writes it, and the CLI, which reads it (ROS-free;
the topic's QoS is :data:`bento_control.ros.common.PLAN_QOS`).
"""
from __future__ import annotations

from dataclasses import dataclass

from bento_control.graph import topics
from bento_control.graph.plan import Plan
from bento_control.graph.nodes import NODES

#: The launcher's own node; it publishes the plan.
LAUNCHER_NODE = "bento_launch"
#: The ROS node name of each plan node (each node module names its own node).
NODE_NAMES = {n.name: "/" + n.ros_name for n in NODES}
#: Every node a ``bento launch`` graph can have, fully qualified.
LAUNCH_NODES = frozenset({"/" + LAUNCHER_NODE, *NODE_NAMES.values()})


@dataclass(frozen=True)
class LaunchPlan:
    """Fully qualified node names and the topics those nodes publish (a union over the
    plan's publishers, e.g. the launchers of a graph split over two machines)."""

    nodes: frozenset[str] = frozenset()
    topics: frozenset[str] = frozenset()

    @classmethod
    def from_key_values(cls, values: dict[str, str]) -> LaunchPlan:
        """From the message's key/values: ``nodes`` and ``topics``, names separated by spaces."""
        return cls(frozenset(values.get("nodes", "").split()),
                   frozenset(values.get("topics", "").split()))

    def key_values(self) -> dict[str, str]:
        """The message's key/values (a ROS name has no spaces); see :meth:`from_key_values`."""
        return {"nodes": " ".join(sorted(self.nodes)), "topics": " ".join(sorted(self.topics))}

    def __or__(self, other: LaunchPlan) -> LaunchPlan:
        return LaunchPlan(self.nodes | other.nodes, self.topics | other.topics)


def plan_contents(plan: Plan) -> dict[str, list[str]]:
    """What the launcher announces on /bento/launch/plan: the fully qualified names of the
    plan's nodes and its own, and the topics they publish (``nodes``, ``topics``)."""
    return {"nodes": sorted({"/" + s.ros_name for s in plan.nodes} | {"/" + LAUNCHER_NODE}),
            "topics": sorted({t for s in plan.nodes for t in s.publishes}
                             | {topics.LAUNCH_EVENT, topics.LAUNCH_PLAN})}
