"""Switching controller node ``switching_controller`` (entry point ``bento-controller``).

The controller role (:mod:`bento_control.roles.controller`: its inputs and outputs) under
the generic driver (:mod:`bento_control.ros.driver`).

In:  /bento/user/command (sensor_msgs/Joy: axes[0] proportional, buttons[0] switch),
     /bento/arm/joint_states, /bento/learning/joint_predictions (sensor_msgs/JointState:
     name = joints, position = predictions; the ranking is their descending order;
     adaptive and autonomous methods), /bento/learning/autonomous_switch (sensor_msgs/Joy:
     buttons[0] = 1 requests a switch; autonomous method).
Out: /bento/arm/velocity_command, /bento/switching/state (diagnostic_msgs/DiagnosticArray,
     every step), /bento/switching/event (DiagnosticArray, one per switch and per ended
     sequence).

     /bento/study/hold (std_msgs/String, transient local: "" runs, "pause" or "estop" holds:
     the user's command and the autonomous request are not used and every velocity is 0;
     in real time a zero velocity command is published at once as well).

Which of these a step consumes at t_k and which at t_{k-1}: :mod:`bento_control.graph.step`.
Real time: each user command is answered at once, stamped like it (an input older than
``command_timeout`` s is dropped); no user command for ``command_timeout`` s -> velocity 0.
"""
from __future__ import annotations

from std_msgs.msg import String

from bento_control.graph import topics
from bento_control.roles.controller import velocity_value
from bento_control.ros.common import PLAN_QOS, main_for
from bento_control.ros.driver import RoleNode


class ControllerNode(RoleNode):
    ROLE = "controller"

    def __init__(self) -> None:
        super().__init__()
        self.get_logger().info(f"switching_controller: method {self.role.core.method}, "
                               f"{'lockstep' if self.lockstep else 'real time'}")

    def more_subscriptions(self) -> list:
        """The hold, handled the moment it arrives (transient local: a restart gets it)."""
        return [self.create_subscription(String, topics.STUDY_HOLD, self._on_hold, PLAN_QOS)]

    def _on_hold(self, msg: String) -> None:
        hold = msg.data if msg.data in ("pause", "estop") else ""
        if hold == self.role.hold:
            return
        self.role.hold = hold
        self.get_logger().warning(f"held: {hold}" if hold else "running again")
        if hold and not self.lockstep:  # the arm stops now, not at the next user command
            now_ns = self.get_clock().now().nanoseconds
            self.publish(now_ns, [(topics.VELOCITY_COMMAND,
                                   velocity_value({j: 0.0 for j in self.role.core.joints}))])


main = main_for(ControllerNode)

if __name__ == "__main__":
    main()
