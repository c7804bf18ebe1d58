"""Learner nodes: ``switching_learner`` (adaptive) and ``switch_predictor`` (autonomous).

Thin adapters around :class:`~bento_learning.adaptive.AdaptiveSwitching` and
:class:`~bento_learning.autonomous.AutonomousSwitching`; see those modules for exactly how
cumulants, gamma and rho are computed from what these nodes receive.

switching_learner (entry point ``bento-learner``)
    in   /bento/arm/joint_states
    out  /bento/learning/joint_predictions (sensor_msgs/JointState: name = joints,
         position = predictions, velocity/effort NaN), /bento/learning/ranking (JointState:
         name = joints ranked, position = their predictions), every step, stamped like the
         joint_states they answer. header.frame_id = "stale" marks predictions from a
         sample that could not be used (NaN) or, in real time, from input older than
         ``stale_after`` s.
switch_predictor (entry point ``bento-predictor``)
    in   /bento/arm/joint_states, /bento/emg/envelope, /bento/switching/state (its
         ``step_switches``: the switches the controller made in that step)
    out  /bento/learning/switch_prediction (JointState: position = prediction per GVF,
         velocity = UDE per GVF, effort = threshold in force per GVF),
         /bento/learning/autonomous_switch (sensor_msgs/Joy: axes = [prediction of the
         last-moved joint's GVF, its threshold], buttons = [request, stale]), every step.

Lockstep: the learner answers joint_states(k); the predictor waits for joint_states(k),
envelope(k) and switching state(k-1). Checkpoints: with ``checkpoint_dir`` set, every
``checkpoint_period`` s (wall clock, off the tick) and on shutdown; ``resume: true`` loads
the last one if it matches the configuration.
"""
from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import JointState, Joy

from bento_control import topics
from bento_control.lockstep import StepInputs
from bento_control.node_common import (NS_PER_S, STEP_QOS, NodeFailure, SubscriptionPump,
                                       joint_array, key_values, main_for, set_stamp, stamp_ns,
                                       steady_timer)

from . import _kernels, checkpoint
from .adaptive import AdaptiveSwitching
from .autonomous import AutonomousSwitching
from .errors import CheckpointError
from .persist import CheckpointWriter


def named_array(t_ns: int, names, position, velocity=None, effort=None, stale=False) -> JointState:
    """Predictions as a stamped named array; ``frame_id`` "stale" marks unusable input."""
    return joint_array(t_ns, names, position, velocity, effort, "stale" if stale else "")


def parse_switches(text: str) -> list[tuple[str, str, str]]:
    """'manual:shoulder>elbow;auto:elbow>gripper' -> [(kind, from, to), ...]."""
    out = []
    for item in filter(None, text.split(";")):
        kind, _, pair = item.partition(":")
        a, _, b = pair.partition(">")
        out.append((kind, a, b))
    return out


class _LearnerNode(Node):
    """Shared plumbing: parameters, lockstep inputs, bad-input logging, checkpoints."""

    def __init__(self, name: str, current, previous) -> None:
        super().__init__(name)
        _kernels.warm_up()
        d = self.declare_parameter
        self.lockstep = bool(d("lockstep", True).value)
        self.dt_ns = round(d("dt", 0.05).value * NS_PER_S)
        self.stale_after = d("stale_after", 0.25).value
        self.move_threshold = list(d("move_threshold", [0.05, 0.05, 0.05, 0.05, 0.01]).value)
        self.checkpoint_dir = d("checkpoint_dir", "").value
        self.checkpoint_period = d("checkpoint_period", 5.0).value
        self.resume = bool(d("resume", False).value)
        self.lockstep_timeout = d("lockstep_timeout", 30.0).value
        self.tiles = {"n_tiles": d("tiles", 6).value, "n_tilings": d("tilings", 4).value,
                      "memory": d("memory", 2**20).value, "seed": d("tile_seed", 0).value}
        self.inputs = StepInputs(current, previous, self.dt_ns)
        if self.lockstep:
            self.lockstep_timer = steady_timer(self, 0.5, self.check_lockstep)
        self.latest: dict = {}
        self.last_input = time.monotonic()
        self._bad_burst = False
        self.bad_ticks = 0

    def learner_and_config(self):
        raise NotImplementedError

    def setup_checkpoints(self) -> None:
        learner, config = self.learner_and_config()
        self.writer = None
        if not self.checkpoint_dir:
            return
        path = Path(self.checkpoint_dir) / f"{self.get_name()}.npz"
        path.parent.mkdir(parents=True, exist_ok=True)
        if self.resume and path.exists():
            try:
                restored, extra = checkpoint.load_with_extra(path, config)
                self.restore(restored, extra)
                if extra.get("t_ns") is not None:  # go on with the step after it
                    self.inputs.start_at(int(extra["t_ns"]) + self.dt_ns)
                self.get_logger().info(f"resumed from {path} (step at {extra.get('t_ns')} ns)")
            except CheckpointError as err:
                self.get_logger().warning(f"not resuming: {err}")
        self.writer = CheckpointWriter(path, config, self.checkpoint_period,
                                       on_error=self.get_logger().error)

    def take(self, name: str, msg, value) -> None:
        if name == "joints":  # the arm is what makes predictions current
            self.last_input = time.monotonic()
        if not self.lockstep:
            self.latest[name] = value
            if name == self.inputs.current[0]:
                self.run(self.get_clock().now().nanoseconds, self.latest)
            return
        for t_ns, values in self.inputs.feed(name, stamp_ns(msg.header.stamp), value):
            self.run(t_ns, values)

    def check_lockstep(self) -> None:
        if (stalled := self.inputs.stall(self.lockstep_timeout)) is not None:
            raise NodeFailure(stalled)

    def note_bad(self, bad: bool, what: str) -> None:
        if bad:
            self.bad_ticks += 1
            if not self._bad_burst:
                self.get_logger().warning(f"non-finite {what}: tick skipped")
        self._bad_burst = bad

    def checkpoint_tick(self, learner, touched, extra) -> None:
        if self.writer is not None:
            self.writer.tick(learner, touched, extra)

    def destroy_node(self) -> None:
        if getattr(self, "writer", None) is not None:
            learner, _ = self.learner_and_config()
            self.writer.close(learner, self.touched(), self.extra())
        super().destroy_node()


class SwitchingLearnerNode(_LearnerNode):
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


class SwitchPredictorNode(_LearnerNode):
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


learner_main = main_for(SwitchingLearnerNode)
predictor_main = main_for(SwitchPredictorNode)
