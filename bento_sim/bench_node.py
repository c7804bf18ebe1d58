"""ROS side of ``bento_sim.bench``: a minimal lockstep controller against the arm node.

``StepController`` answers every joint_states with a velocity command stamped like it
(as the real controller will), driving the shoulder back and forth and the gripper.
"""
from __future__ import annotations

import tempfile
import time

import rclpy
from rclpy.node import Node
from sensor_msgs.msg import JointState

from bento_control.controller_node import velocity_msg
from bento_control.node_common import STEP_QOS, SubscriptionPump, stamp_ns
from bento_control.procs import ros_env, start_node, stop

from .node import JOINT_STATES, VELOCITY_COMMAND


def command_msg(stamp, velocities: dict[str, float]) -> JointState:
    """A velocity command for the arm node, stamped with (a copy of) ``stamp``."""
    return velocity_msg(velocities, stamp_ns(stamp))


class StepController(Node):
    """Answers joint_states(k) with command(k) until ``steps`` commands are sent."""

    def __init__(self, steps: int, name: str = "bench_controller", **node_kwargs) -> None:
        super().__init__(name, **node_kwargs)
        self.steps, self.sent = steps, 0
        self.stamps: list[int] = []
        self.wall: list[float] = []
        self.pub = self.create_publisher(JointState, VELOCITY_COMMAND, STEP_QOS)
        self.sub = self.create_subscription(JointState, JOINT_STATES, self.on_state, STEP_QOS)

    def policy(self, k: int) -> dict[str, float]:
        return {"shoulder": 1.0 if (k // 40) % 2 == 0 else -1.0,
                "gripper": 0.1 if (k // 10) % 2 == 0 else -0.1}

    def on_state(self, msg: JointState) -> None:
        self.stamps.append(stamp_ns(msg.header.stamp))
        self.wall.append(time.perf_counter())
        if self.sent < self.steps:
            self.pub.publish(command_msg(msg.header.stamp, self.policy(self.sent)))
            self.sent += 1


def lockstep_x_realtime(steps: int = 1000, domain_id: int = 117, dt: float = 0.05,
                        timeout: float = 120.0) -> float:
    """Simulated seconds per wall second of the arm node in lockstep against StepController."""
    with tempfile.TemporaryDirectory(prefix="bento-bench-") as tmp:
        env = ros_env(domain_id, tmp)
        proc = start_node("bento_sim.node", {"lockstep": True, "dt": dt}, env=env,
                          log_path=f"{tmp}/arm_sim.log")
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=domain_id)
        try:
            node = StepController(steps, context=context)
            pump = SubscriptionPump(node, [node.sub])
            deadline = time.monotonic() + timeout
            while len(node.stamps) <= steps:
                if time.monotonic() > deadline or proc.poll() is not None:
                    raise RuntimeError(f"lockstep bench: {len(node.stamps)} of {steps + 1} "
                                       f"steps; arm node log:\n{open(f'{tmp}/arm_sim.log').read()}")
                pump.pump(0.1)
            wall = node.wall[-1] - node.wall[0]
            sim = (node.stamps[-1] - node.stamps[0]) / 1e9
            node.destroy_node()
        finally:
            rclpy.try_shutdown(context=context)
            stop(proc)
    return sim / wall
