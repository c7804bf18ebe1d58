"""What the two learner nodes share: ``switching_learner`` (adaptive) and ``switch_predictor`` (autonomous).

Thin adapters around :class:`~bento_learning.adaptive.AdaptiveSwitching` and
:class:`~bento_learning.autonomous.AutonomousSwitching`; see those modules for exactly how
cumulants, gamma and rho are computed from what these nodes receive.

switching_learner (:mod:`bento_control.ros.learner_node`, entry point ``bento-learner``)
    in   /bento/arm/joint_states
    out  /bento/learning/joint_predictions (sensor_msgs/JointState: name = joints,
         position = predictions, velocity/effort NaN), /bento/learning/ranking (JointState:
         name = joints ranked, position = their predictions), every step, stamped like the
         joint_states they answer. header.frame_id = "stale" marks predictions from a
         sample that could not be used (NaN) or, in real time, from input older than
         ``stale_after`` s.
switch_predictor (:mod:`bento_control.ros.predictor_node`, entry point ``bento-predictor``)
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

import time
from pathlib import Path

from rclpy.node import Node
from sensor_msgs.msg import JointState

from bento_control.graph.lockstep import StepInputs
from bento_control.ros.common import NS_PER_S, NodeFailure, joint_array, stamp_ns, steady_timer
from bento_learning import _kernels, checkpoint
from bento_learning.errors import CheckpointError
from bento_learning.persist import CheckpointWriter
from bento_sim.joints import MOVE_THRESHOLD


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


class LearnerNode(Node):
    """Shared plumbing: parameters, lockstep inputs, bad-input logging, checkpoints."""

    def __init__(self, name: str, current, previous) -> None:
        super().__init__(name)
        _kernels.warm_up()
        d = self.declare_parameter
        self.lockstep = bool(d("lockstep", True).value)
        self.dt_ns = round(d("dt", 0.05).value * NS_PER_S)
        self.stale_after = d("stale_after", 0.25).value
        self.move_threshold = list(d("move_threshold", list(MOVE_THRESHOLD)).value)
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


