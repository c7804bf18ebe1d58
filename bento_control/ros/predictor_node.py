"""The ``switch_predictor`` node (autonomous switching; entry point ``bento-predictor``).

See :mod:`bento_control.ros.learning_nodes` for its topics and lockstep.
"""
from __future__ import annotations

import math
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState, Joy

from bento_control.graph import topics
from bento_control.ros.common import (NS_PER_S, STEP_QOS, SubscriptionPump, key_values, main_for,
                                      set_stamp, steady_timer)
from bento_control.ros.learning_nodes import LearnerNode, named_array, parse_switches
from bento_learning.autonomous import AutonomousSwitching


class SwitchPredictorNode(LearnerNode):
    def __init__(self) -> None:
        super().__init__("switch_predictor", ["joints", "envelope"], ["state"])
        d = self.declare_parameter
        self.model = AutonomousSwitching(
            d("alpha", 0.025).value, d("beta", 0.000025).value, d("lambda", 1.0).value,
            d("threshold", 0.3).value, d("threshold_mode", "fixed").value,
            d("ude_gain", 1.0).value, d("ude_beta", 0.01).value, self.move_threshold,
            d("trace_threshold", 1e-6).value, self.tiles)
        self.pred_pub = self.create_publisher(JointState, topics.SWITCH_PREDICTION, STEP_QOS)
        self.req_pub = self.create_publisher(Joy, topics.AUTONOMOUS_SWITCH, STEP_QOS)
        subs = [self.create_subscription(JointState, topics.JOINT_STATES,
                                         lambda m: self.take("joints", m, m), STEP_QOS),
                self.create_subscription(Joy, topics.EMG_ENVELOPE,
                                         lambda m: self.take("envelope", m, list(m.axes)), STEP_QOS),
                self.create_subscription(DiagnosticArray, topics.SWITCHING_STATE, self.on_state,
                                         STEP_QOS)]
        self.k = 0
        self.last_t_ns = None
        self.pending_switches: list = []
        self.selected: str | None = None
        self.setup_checkpoints()
        if self.lockstep:
            self.pump = SubscriptionPump(self, subs)
        else:
            self.stale_timer = steady_timer(self, self.dt_ns / NS_PER_S, self.check_stale)

    def on_state(self, msg: DiagnosticArray) -> None:
        values = key_values(msg)
        switches = parse_switches(values.get("step_switches", ""))
        if self.lockstep:
            self.take("state", msg, (switches, values.get("selected")))
        else:
            self.pending_switches += switches
            self.selected = values.get("selected")

    def learner_and_config(self):
        return self.model.gtd, self.model.coder.config

    def touched(self):
        return self.model.touched

    def extra(self) -> dict:
        return {"t_ns": self.last_t_ns, "touched": sorted(self.model.touched)}

    def restore(self, learner, extra) -> None:
        self.model.gtd = learner
        self.model.touched = set(extra.get("touched", []))

    def run(self, t_ns: int, inputs) -> None:
        js, env = inputs["joints"], inputs.get("envelope")
        if self.lockstep:
            switches, selected = inputs["state"] or ([], None)
        else:
            switches, self.pending_switches = self.pending_switches, []
            selected = self.selected
        if env is None or len(env) != 2:
            env = [math.nan, math.nan]
        d = self.model.step(self.k, (t_ns - self.dt_ns) / NS_PER_S, switches, js.position,
                            js.velocity, js.effort, env, selected)
        self.k += 1
        self.last_t_ns = t_ns
        self.note_bad(d.stale, "joint state or envelope")
        self.publish(t_ns, d.predictions, d.confidence, d.thresholds, d.prediction,
                     float(d.thresholds[self.model.joints.index(d.head)]), d.request, d.stale)
        self.checkpoint_tick(self.model.gtd, self.model.touched, self.extra())

    def publish(self, t_ns, predictions, confidence, thresholds, prediction, threshold,
                request, stale) -> None:
        self.pred_pub.publish(named_array(t_ns, self.model.joints, predictions, confidence,
                                          thresholds, stale=stale))
        msg = Joy(axes=[float(prediction), float(threshold)],
                  buttons=[int(request), int(stale)])
        set_stamp(msg.header.stamp, t_ns)
        self.req_pub.publish(msg)

    def check_stale(self) -> None:
        """Real time: without input for stale_after s, say so and request nothing."""
        if time.monotonic() - self.last_input > self.stale_after:
            nan = np.full(len(self.model.joints), np.nan)
            self.publish(self.get_clock().now().nanoseconds, nan, nan, self.model.thresholds(),
                         math.nan, self.model.threshold, False, True)



main = main_for(SwitchPredictorNode)

if __name__ == "__main__":
    main()
