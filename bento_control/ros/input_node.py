"""Input node ``input`` (entry point ``bento-input``): the user's side of the loop.

Parameter ``source``:

* ``sim_user`` (default): :class:`bento_sim.user.SimUser` perceives joint_states, the
  audible cue in /bento/switching/state and (``feedback: true``) the vibration on
  /bento/feedback/vibration; its intent is the command. Envelopes: the positive and
  negative parts of the proportional command through a moving average.
* ``emg_synthetic``: the same user, its intent turned into synthetic EMG and back through
  the EMG processing (``bento_control.core.emg``), as a real amplifier's signals would be.
* ``gamepad``: a Linux evdev device (``gamepad.device``), left stick vertical and one button.
* ``emg_lsl``: an LSL stream (``lsl.name`` or ``lsl.type``; ``lsl.channel_map`` = flexor,
  extensor, switch channels) through the EMG processing.

Out: /bento/user/command (sensor_msgs/Joy: axes[0] proportional in [-1, 1], buttons[0]
switch, held 1 for one step per press), /bento/emg/envelope (sensor_msgs/Joy: axes =
[flexor, extensor] normalised envelopes, 0..1), /bento/user/task (simulated user only;
diagnostic_msgs/DiagnosticArray at its first step and when its progress changes: ``task``,
``phase``, ``repetitions`` per phase, ``completions`` = completed repetitions after the
set-up, ``done``). In lockstep (simulated sources only) step
k is answered when joint_states(k), the switching state of k-1 and, with feedback, the
vibration of k-1 are in; otherwise a 20 Hz wall-clock timer publishes. A lost gamepad or
LSL stream gives velocity 0 (proportional 0, no press) and a reconnect attempt every
``reconnect_period`` s, logged once per loss.
"""
from __future__ import annotations

import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import JointState, Joy

from bento_control.core.emg import Calibration, CommandEnvelope, EmgProcessor, EmgSettings
from bento_control.core.switching import STATIC_ORDER
from bento_control.graph import topics
from bento_control.graph.lockstep import StepInputs
from bento_control.ros.common import (NS_PER_S, STEP_QOS, SubscriptionPump, diagnostic_array,
                                      key_values, main_for, set_stamp, stamp_ns, steady_timer)

SOURCES = ("sim_user", "emg_synthetic", "gamepad", "emg_lsl")


def joy(t_ns: int, axes, buttons=()) -> Joy:
    msg = Joy(axes=[float(a) for a in axes], buttons=[int(b) for b in buttons])
    set_stamp(msg.header.stamp, t_ns)
    return msg


class InputNode(Node):
    def __init__(self) -> None:
        super().__init__("input")
        d = self.declare_parameter
        self.source = d("source", "sim_user").value
        if self.source not in SOURCES:
            raise ValueError(f"input: source must be one of {SOURCES}, got {self.source!r}")
        self.simulated = self.source in ("sim_user", "emg_synthetic")
        self.lockstep = bool(d("lockstep", self.simulated).value) and self.simulated
        self.dt = d("dt", 0.05).value
        self.feedback = bool(d("feedback", False).value)
        self.reconnect_period = d("reconnect_period", 1.0).value
        settings = EmgSettings(**{f: d(f"emg.{f}", getattr(EmgSettings(), f)).value
                                  for f in EmgSettings.__dataclass_fields__})
        cal = Calibration(tuple(d("emg.calibration.rest", [0.02, 0.02, 0.02]).value),
                          tuple(d("emg.calibration.mvc", [0.8, 0.8, 0.8]).value))
        self.envelope = CommandEnvelope(settings.window, 1.0 / self.dt)
        self.cmd_pub = self.create_publisher(Joy, topics.USER_COMMAND, STEP_QOS)
        self.env_pub = self.create_publisher(Joy, topics.EMG_ENVELOPE, STEP_QOS)
        self.lost = False
        self._next_connect = 0.0
        if self.simulated:
            self._init_user(d, cal, settings)
        elif self.source == "gamepad":
            from bento_control.devices.gamepad import GamepadReader
            self.device = GamepadReader(
                d("gamepad.device", "/dev/input/event0").value,
                axis_code=d("gamepad.axis_code", 1).value, button_code=d("gamepad.button_code", 0x131).value,
                axis_min=d("gamepad.axis_min", -32768).value, axis_max=d("gamepad.axis_max", 32767).value,
                invert=d("gamepad.invert", True).value, deadband=d("gamepad.deadband", 0.1).value)
        else:
            from bento_control.devices.lsl import LslEmgSource
            self.device = LslEmgSource(EmgProcessor(cal, settings), name=d("lsl.name", "").value,
                                       stream_type=d("lsl.type", "EMG").value,
                                       channel_map=list(d("lsl.channel_map", [0, 1, 2]).value),
                                       resolve_timeout=d("lsl.resolve_timeout", 0.2).value)
        self._pending, self._button_last = 0, False
        if self.lockstep:
            previous = ["state"] + (["vibration"] if self.feedback else [])
            self.inputs = StepInputs(["joints"], previous, round(self.dt * NS_PER_S))
            self.pump = SubscriptionPump(self, self.subs)
        else:
            self.timer = steady_timer(self, self.dt, self.tick)
        self.get_logger().info(f"input: source {self.source}, "
                               f"{'lockstep' if self.lockstep else 'real time'}")

    def _init_user(self, d, cal, settings) -> None:
        from dataclasses import fields

        from bento_sim.user import SimUser, UserParams
        defaults = UserParams()
        params = {f.name: d(f"user.{f.name}", getattr(defaults, f.name)).value
                  for f in fields(UserParams) if f.name != "speed"}
        speed = d("user.speed", [defaults.speed[j] for j in STATIC_ORDER]).value
        params["speed"] = dict(zip(STATIC_ORDER, speed))
        seed = d("seed", 0).value
        self.user = SimUser(STATIC_ORDER, d("joint_lower", [-1.2, -0.05, -1.6, -1.0, 0.0]).value,
                            d("joint_upper", [1.2, 2.0, 1.6, 1.0, 0.075]).value,
                            task=d("task", "experiment2").value, seed=seed,
                            params=UserParams.from_mapping(params))
        if self.source == "emg_synthetic":
            from bento_control.devices.synthetic_emg import SyntheticEmg
            self.synth = SyntheticEmg(cal, settings, seed=seed + 1)
            self.processor = EmgProcessor(cal, settings)
        self.latest = {"joints": None, "state": None, "vibration": None}
        self.task_pub = self.create_publisher(DiagnosticArray, topics.USER_TASK, STEP_QOS)
        self._task_reported = None
        self.subs = [
            self.create_subscription(JointState, topics.JOINT_STATES, self.on_joints, STEP_QOS),
            self.create_subscription(DiagnosticArray, topics.SWITCHING_STATE, self.on_state, STEP_QOS)]
        if self.feedback:
            self.subs.append(self.create_subscription(Joy, topics.VIBRATION, self.on_vibration,
                                                      STEP_QOS))

    # -- simulated user -------------------------------------------------------------------
    def on_joints(self, msg: JointState) -> None:
        self._take("joints", msg, msg)

    def on_state(self, msg: DiagnosticArray) -> None:
        self._take("state", msg, key_values(msg).get("cue") or None)

    def on_vibration(self, msg: Joy) -> None:
        self._take("vibration", msg, float(msg.axes[0]) if msg.axes else 0.0)

    def _take(self, name: str, msg, value) -> None:
        if not self.lockstep:
            if name == "state" and value is None and self.latest["state"] is not None:
                return  # real time: keep an unconsumed cue
            self.latest[name] = value
            return
        for t_ns, v in self.inputs.feed(name, stamp_ns(msg.header.stamp), value):
            self.user_step(t_ns, v["joints"], v["state"], v.get("vibration"))

    def user_step(self, t_ns: int, joints: JointState, cue, vibration) -> None:
        from bento_sim.user import Perception
        s = Perception(t_ns / NS_PER_S, np.asarray(joints.position), np.asarray(joints.velocity),
                       np.asarray(joints.effort), cue, vibration if self.feedback else None)
        intent = self.user.step(s)
        self.report_task(t_ns)
        if self.source == "emg_synthetic":
            raw = self.synth.samples(intent.proportional, intent.press, self.dt)
            p, pressed, env = self.processor.update(raw)
        else:
            p, pressed = intent.proportional, intent.press
            env = self.envelope.update(p)
        self.publish(t_ns, p, pressed, env)

    def report_task(self, t_ns: int) -> None:
        """/bento/user/task at the first step and whenever the user's task progress changes."""
        u = self.user
        progress = (u.phase, tuple(u.repetitions), u.done)
        if progress == self._task_reported:
            return
        self._task_reported = progress
        self.task_pub.publish(diagnostic_array(t_ns, "sim_user", {
            "task": u.task, "phase": u.phase, "repetitions": ",".join(map(str, u.repetitions)),
            "completions": sum(u.repetitions[1:]), "done": str(u.done).lower()}))

    # -- hardware and real time -----------------------------------------------------------
    def tick(self) -> None:
        now_ns = self.get_clock().now().nanoseconds
        if self.simulated:
            if self.latest["joints"] is not None:
                cue, self.latest["state"] = self.latest["state"], None
                self.user_step(now_ns, self.latest["joints"], cue, self.latest["vibration"])
            return
        p, pressed, env = 0.0, False, np.zeros(2)
        now = time.monotonic()
        if not self.lost or now >= self._next_connect:
            try:
                if self.source == "gamepad":
                    pressed = self.device.poll()  # a count: each press reaches the controller
                    p = self.device.proportional
                    env = self.envelope.update(p)
                else:
                    p, pressed, env = self.device.poll()
                if self.lost:
                    self.get_logger().info(f"input: {self.source} connected again")
                self.lost = False
            except (OSError, RuntimeError) as err:  # DeviceLost, FileNotFoundError, StreamLost
                if not self.lost:
                    self.get_logger().error(f"input: {self.source} lost ({err}); velocity 0, "
                                            f"retrying every {self.reconnect_period} s")
                self.lost = True
                self._next_connect = now + self.reconnect_period
                if self.source == "gamepad":
                    self.device.zero()
                p, pressed, env = 0.0, False, self.envelope.update(0.0)
        self.publish(now_ns, p, pressed, env)

    def publish(self, t_ns: int, p: float, pressed: int, env) -> None:
        # a press is buttons[0] = 1 for one message; presses that come back to back wait
        # for a release in between, so the controller sees every edge
        self._pending += int(pressed)
        button = 1 if self._pending and not self._button_last else 0
        self._pending -= button
        self._button_last = bool(button)
        self.cmd_pub.publish(joy(t_ns, [p], [button]))
        self.env_pub.publish(joy(t_ns, list(env)))


main = main_for(InputNode)

if __name__ == "__main__":
    main()
