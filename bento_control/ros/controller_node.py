"""Switching controller node ``switching_controller`` (entry point ``bento-controller``).

A thin adapter around :class:`bento_control.core.controller.SwitchingController`.

In:  /bento/user/command (sensor_msgs/Joy: axes[0] proportional, buttons[0] switch),
     /bento/arm/joint_states, /bento/learning/joint_predictions (sensor_msgs/JointState:
     name = joints, position = predictions; the ranking is their descending order;
     adaptive and autonomous methods), /bento/learning/autonomous_switch (sensor_msgs/Joy:
     buttons[0] = 1 requests a switch; autonomous method).
Out: /bento/arm/velocity_command, /bento/switching/state (diagnostic_msgs/DiagnosticArray,
     every step), /bento/switching/event (DiagnosticArray, one per switch and per ended
     sequence).

Lockstep: step k runs when the user command and joint_states stamped t_k, and the
learners' outputs stamped t_{k-1} (those the method uses), are in. Real time: each user
command is answered at once (a command older than ``command_timeout`` s is dropped); no user
command for ``command_timeout`` s -> velocity 0.
"""
from __future__ import annotations

import math
import time

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import JointState, Joy

from bento_control.core.controller import SwitchingController
from bento_control.core.switching import STATIC_ORDER
from bento_control.graph import topics
from bento_control.graph.lockstep import StepInputs
from bento_control.ros.common import (NS_PER_S, STEP_QOS, NodeFailure, SubscriptionPump,
                                      diagnostic_array, joint_array, main_for, stamp_ns,
                                      steady_timer)
from bento_sim.joints import MOVE_THRESHOLD


def velocity_msg(velocity: dict[str, float], t_ns: int) -> JointState:
    """A velocity command (position/effort NaN: not commanded) stamped ``t_ns``."""
    return joint_array(t_ns, list(velocity), velocity=list(velocity.values()))


class ControllerNode(Node):
    def __init__(self) -> None:
        super().__init__("switching_controller")
        p = {name: self.declare_parameter(name, default).value for name, default in (
            ("method", "static"), ("lockstep", True), ("dt", 0.05),
            ("max_velocity", [4.7, 4.7, 6.6, 5.8, 0.29]),
            ("move_threshold", list(MOVE_THRESHOLD)),
            ("command_timeout", 0.25), ("lockstep_timeout", 30.0), ("selected", ""))}
        self.core = SwitchingController(p["method"], STATIC_ORDER, p["max_velocity"],
                                        p["move_threshold"])
        if p["selected"]:  # a restart: go on with the joint the user had selected
            if p["selected"] not in STATIC_ORDER:
                raise ValueError(f"switching_controller: unknown joint {p['selected']!r} "
                                 f"(joints: {', '.join(STATIC_ORDER)})")
            self.core.list.selected = p["selected"]
        self.lockstep, self.dt_ns = bool(p["lockstep"]), round(p["dt"] * NS_PER_S)
        self.command_timeout, self.lockstep_timeout = p["command_timeout"], p["lockstep_timeout"]
        self.vel_pub = self.create_publisher(JointState, topics.VELOCITY_COMMAND, STEP_QOS)
        self.state_pub = self.create_publisher(DiagnosticArray, topics.SWITCHING_STATE, STEP_QOS)
        self.event_pub = self.create_publisher(DiagnosticArray, topics.SWITCHING_EVENT, STEP_QOS)
        subs = [self.create_subscription(Joy, topics.USER_COMMAND, self.on_user, STEP_QOS),
                self.create_subscription(JointState, topics.JOINT_STATES, self.on_joints, STEP_QOS)]
        previous = []
        if self.core.method != "static":
            subs.append(self.create_subscription(JointState, topics.JOINT_PREDICTIONS,
                                                 self.on_ranking, STEP_QOS))
            previous.append("ranking")
        if self.core.method == "autonomous":
            subs.append(self.create_subscription(Joy, topics.AUTONOMOUS_SWITCH, self.on_auto,
                                                 STEP_QOS))
            previous.append("auto")
        self.inputs = StepInputs(["user", "joints"], previous, self.dt_ns)
        self.latest = {"joints": None, "ranking": None, "auto": False}
        self.counters = {"rejected_rankings": 0, "nonfinite_inputs": 0, "stale_stops": 0,
                         "rejected_autonomous": 0, "old_commands": 0}
        self._nonfinite_burst = False
        self._stale = False
        self.last_user = time.monotonic()
        # real time too: one hop, no executor wake-up; the stale-command watchdog on time
        self.pump = SubscriptionPump(self, subs, tick=None if self.lockstep
                                     else (p["dt"], self.check_stale))
        if self.lockstep:
            self.check_timer = steady_timer(self, 0.5, self.check_lockstep)
        self.get_logger().info(f"switching_controller: method {self.core.method}, "
                               f"{'lockstep' if self.lockstep else 'real time'}")

    # -- inputs ---------------------------------------------------------------------------
    def on_user(self, msg: Joy) -> None:
        user = (msg.axes[0] if msg.axes else 0.0, bool(msg.buttons[0]) if msg.buttons else False)
        if self.lockstep:
            self._put("user", msg, user)
            return
        if self._old(msg):
            self.counters["old_commands"] += 1  # e.g. a publisher's history: never act on it
            return
        stamp = stamp_ns(msg.header.stamp)
        self.last_user = time.monotonic()
        # stamped with the command it answers: the arm measures the graph's latency from it
        self.run_step(stamp, user, self.latest["joints"],
                      self.latest["ranking"], self.latest["auto"])
        self.latest["auto"] = False

    def on_joints(self, msg: JointState) -> None:
        velocity = list(msg.velocity)
        if list(msg.name) != list(self.core.joints) or len(velocity) != len(self.core.joints):
            self.get_logger().warning(f"ignored joint_states with joints {list(msg.name)}")
            return
        self.latest["joints"] = velocity
        if self.lockstep:
            self._put("joints", msg, velocity)

    def _old(self, msg) -> bool:
        """Real time: older than ``command_timeout`` (e.g. a publisher's history on restart)."""
        return (not self.lockstep and
                time.time_ns() - stamp_ns(msg.header.stamp) > self.command_timeout * NS_PER_S)

    def on_ranking(self, msg: JointState) -> None:
        if self._old(msg):
            return
        try:
            ranking = self.core.ranking_from(list(msg.name), list(msg.position))
        except ValueError as err:
            self.counters["rejected_rankings"] += 1
            self.get_logger().warning(f"rejected ranking: {err}")
            ranking = None  # the step still happens, with the ranking it had
        self.latest["ranking"] = ranking or self.latest["ranking"]
        if self.lockstep:
            self._put("ranking", msg, ranking)

    def on_auto(self, msg: Joy) -> None:
        if self._old(msg):
            return  # never switch on a request made for another moment
        request = bool(msg.buttons[0]) if msg.buttons else False
        self.latest["auto"] = self.latest["auto"] or request
        if self.lockstep:
            self._put("auto", msg, request)

    def _put(self, name: str, msg, value) -> None:
        for t_ns, v in self.inputs.feed(name, stamp_ns(msg.header.stamp), value):
            self.run_step(t_ns, v["user"], v["joints"], v.get("ranking"), bool(v.get("auto")))

    # -- the step -------------------------------------------------------------------------
    def run_step(self, t_ns: int, user, joint_velocity, ranking, auto: bool) -> None:
        t = t_ns / NS_PER_S
        proportional, button = user
        result = self.core.step(t, proportional, button,
                                joint_velocity if joint_velocity is not None else [math.nan] * 5,
                                ranking, auto)
        if result.nonfinite_input:
            self.counters["nonfinite_inputs"] += 1
            if not self._nonfinite_burst:
                self.get_logger().warning(f"non-finite proportional input {proportional}: using 0")
        self._nonfinite_burst = result.nonfinite_input
        self.counters["rejected_autonomous"] += int(result.auto_rejected)
        self.vel_pub.publish(velocity_msg(result.velocity, t_ns))
        sl = self.core.list
        for e in result.events:
            self.event_pub.publish(diagnostic_array(t_ns, "switch", {
                "kind": e.kind, "from": e.from_joint, "to": e.to_joint, "t": f"{e.t:.3f}"}))
        if sl.sequences.done and sl.sequences.done[-1].end_t == t:
            s = sl.sequences.done[-1]
            self.event_pub.publish(diagnostic_array(t_ns, "sequence", {
                "start_t": f"{s.start_t:.3f}", "end_t": f"{s.end_t:.3f}",
                "start_joint": s.start_joint, "end_joint": s.end_joint,
                "manual": s.manual, "auto": s.auto}))
        cue = result.events[-1] if result.events else None
        self.state_pub.publish(diagnostic_array(t_ns, "switching_controller", {
            "method": self.core.method, "selected": sl.selected,
            "cue": cue.to_joint if cue else "", "cue_kind": cue.kind if cue else "",
            "step_switches": ";".join(f"{e.kind}:{e.from_joint}>{e.to_joint}" for e in result.events),
            "in_sequence": str(sl.sequences.in_sequence).lower(),
            "arm_moving": str(self.core.arm_moving).lower(),
            "manual_switches": sum(e.kind == "manual" for e in sl.events),
            "autonomous_switches": sum(e.kind == "auto" for e in sl.events),
            "sequences": len(sl.sequences.done),
            "time_switching_s": f"{sum(q.duration for q in sl.sequences.done):.3f}",
            "presentation": ",".join(sl.presentation()),
            **self.counters}))

    # -- timers ---------------------------------------------------------------------------
    def check_stale(self) -> None:
        stale = time.monotonic() - self.last_user > self.command_timeout
        if stale:
            if not self._stale:
                self.counters["stale_stops"] += 1
                self.get_logger().warning(f"no user command for {self.command_timeout} s: velocity 0")
            self.vel_pub.publish(velocity_msg({j: 0.0 for j in self.core.joints},
                                              self.get_clock().now().nanoseconds))
        self._stale = stale

    def check_lockstep(self) -> None:
        if (stalled := self.inputs.stall(self.lockstep_timeout)) is not None:
            raise NodeFailure(stalled)


main = main_for(ControllerNode)

if __name__ == "__main__":
    main()
