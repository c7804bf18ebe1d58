"""The ``switching_learner`` node (adaptive switching; entry point ``bento-learner``).

See :mod:`bento_control.ros.learning_nodes` for its topics and lockstep.
"""
from __future__ import annotations

import numpy as np
from sensor_msgs.msg import JointState

from bento_control.graph import topics
from bento_control.ros.common import STEP_QOS, SubscriptionPump, main_for
from bento_control.ros.learning_nodes import LearnerNode, named_array
from bento_learning.adaptive import AdaptiveSwitching


class SwitchingLearnerNode(LearnerNode):
    def __init__(self) -> None:
        super().__init__("switching_learner", ["joints"], [])
        d = self.declare_parameter
        self.model = AdaptiveSwitching(d("alpha", 0.0025).value, d("lambda", 0.99).value,
                                       d("gamma", 0.9).value, self.move_threshold,
                                       d("trace_threshold", 1e-6).value, self.tiles)
        self.pred_pub = self.create_publisher(JointState, topics.JOINT_PREDICTIONS, STEP_QOS)
        self.rank_pub = self.create_publisher(JointState, topics.RANKING, STEP_QOS)
        sub = self.create_subscription(JointState, topics.JOINT_STATES,
                                       lambda m: self.take("joints", m, m), STEP_QOS)
        self.last_t_ns = None
        self.setup_checkpoints()
        if self.lockstep:
            self.pump = SubscriptionPump(self, [sub])

    def learner_and_config(self):
        return self.model.td, self.model.coder.config

    def touched(self):
        return self.model.touched

    def extra(self) -> dict:
        x = self.model._x_prev
        return {"t_ns": self.last_t_ns, "x_prev": None if x is None else x.tolist(),
                "touched": sorted(self.model.touched)}

    def restore(self, learner, extra) -> None:
        self.model.td = learner
        self.model.touched = set(extra.get("touched", []))
        x = extra.get("x_prev")  # lockstep: the next step continues the same transition
        self.model._x_prev = None if x is None or not self.lockstep else np.asarray(x, dtype=np.int64)

    def run(self, t_ns: int, inputs) -> None:
        js = inputs["joints"]
        out = self.model.step(js.position, js.velocity, js.effort)
        self.note_bad(out.skipped, "joint state")
        self.last_t_ns = t_ns
        joints = self.model.joints
        self.pred_pub.publish(named_array(t_ns, joints, out.predictions, stale=out.skipped))
        order = [joints.index(j) for j in out.ranking]
        self.rank_pub.publish(named_array(t_ns, out.ranking, out.predictions[order],
                                          stale=out.skipped))
        self.checkpoint_tick(self.model.td, self.model.touched, self.extra())



main = main_for(SwitchingLearnerNode)

if __name__ == "__main__":
    main()
