"""The input role: the user's side of the loop, on the graph's values.

``source``:

* ``sim_user``: :class:`bento_sim.user.SimUser` perceives the joint states, the audible
  cue in the switching state and (``feedback``) the vibration, until ``feedback_until`` s
  of session time if that is >= 0 (the device taken off mid-session) (at which step:
  :mod:`bento_control.graph.step`); its intent is the command. Envelopes: the positive and negative parts of the proportional
  command through a moving average.
* ``emg_synthetic``: the same user, its intent turned into synthetic EMG and back through
  the EMG processing (:mod:`bento_control.core.emg`), as a real amplifier's signals would be.
* ``gamepad``: a Linux evdev device (``gamepad.device``), left stick vertical and one button.
* ``emg_lsl``: an LSL stream (``lsl.name`` or ``lsl.type``; ``lsl.channel_map`` = flexor,
  extensor, switch channels) through the EMG processing.

Outputs of step k: the user command (``axes[0]`` proportional in [-1, 1], ``buttons[0]``
switch, held 1 for one step per press; presses back to back wait for a release in
between), the EMG envelopes (``axes`` = [flexor, extensor], 0..1) and, for the simulated
user, the task report (at its first step and when its progress changes). A lost gamepad or
LSL stream gives velocity 0 (proportional 0, no press) and a reconnect attempt every
``reconnect_period`` s, logged once per loss.
"""
from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import fields

import numpy as np

from bento_control.core.emg import Calibration, CommandEnvelope, EmgProcessor, EmgSettings
from bento_control.core.switching import STATIC_ORDER
from bento_control.graph import topics
from bento_control.graph.step import INPUTS, SIMULATED_INPUTS, role_step
from bento_control.graph.values import Axes, Status
from bento_control.roles.base import Outputs, Role
from bento_control.units import NS_PER_S
from bento_sim.joints import POSITION_HIGH, POSITION_LOW
from bento_sim.user import Perception, SimUser, UserParams

_USER = UserParams()
PARAMS: dict[str, object] = {
    "source": "sim_user", "seed": 0, "task": "experiment2", "feedback": False,
    "feedback_until": -1.0, "dt": 0.05,
    "reconnect_period": 1.0,
    **{f"user.{f.name}": getattr(_USER, f.name) for f in fields(UserParams) if f.name != "speed"},
    "user.speed": [_USER.speed[j] for j in STATIC_ORDER],
    **{f"emg.{f.name}": getattr(EmgSettings(), f.name) for f in fields(EmgSettings)},
    "emg.calibration.rest": [0.02, 0.02, 0.02], "emg.calibration.mvc": [0.8, 0.8, 0.8],
    "gamepad.device": "/dev/input/event0", "gamepad.axis_code": 1, "gamepad.button_code": 0x131,
    "gamepad.axis_min": -32768, "gamepad.axis_max": 32767, "gamepad.invert": True,
    "gamepad.deadband": 0.1,
    "lsl.name": "", "lsl.type": "EMG", "lsl.channel_map": [0, 1, 2], "lsl.resolve_timeout": 0.2,
}


class InputRole(Role):
    NAME = "input"
    PARAMS = PARAMS

    def __init__(self, params: Mapping[str, object], sim_time: bool = True) -> None:
        self.p = p = self.params(params)
        self.source = str(p["source"])
        if self.source not in INPUTS:
            raise ValueError(f"input: source must be one of {INPUTS}, got {self.source!r}")
        self.simulated = self.source in SIMULATED_INPUTS
        self.feedback = bool(p["feedback"])
        self.feedback_until = float(p["feedback_until"])
        self.dt = float(p["dt"])
        self.settings = EmgSettings(**{f.name: p[f"emg.{f.name}"] for f in fields(EmgSettings)})
        self.calibration = Calibration(tuple(p["emg.calibration.rest"]),
                                       tuple(p["emg.calibration.mvc"]))
        self.step_spec = role_step("input", feedback=self.feedback, input=self.source,
                                   sim_time=sim_time)
        self.device = None
        if self.source == "gamepad":
            from bento_control.devices.gamepad import GamepadReader
            self.device = GamepadReader(
                p["gamepad.device"], axis_code=p["gamepad.axis_code"],
                button_code=p["gamepad.button_code"], axis_min=p["gamepad.axis_min"],
                axis_max=p["gamepad.axis_max"], invert=p["gamepad.invert"],
                deadband=p["gamepad.deadband"])
        elif self.source == "emg_lsl":
            from bento_control.devices.lsl import LslEmgSource
            self.device = LslEmgSource(EmgProcessor(self.calibration, self.settings),
                                       name=p["lsl.name"], stream_type=p["lsl.type"],
                                       channel_map=list(p["lsl.channel_map"]),
                                       resolve_timeout=p["lsl.resolve_timeout"])
        self.reset(int(p["seed"]))

    @classmethod
    def from_params(cls, given: Mapping[str, object], sim_time: bool = True) -> InputRole:
        return cls(given, sim_time)

    def reset(self, seed: int | None = None) -> None:
        p = self.p
        seed = int(p["seed"]) if seed is None else int(seed)
        self.envelope = CommandEnvelope(self.settings.window, 1.0 / self.dt)
        self._pending, self._button_last = 0, False
        self.lost, self._next_connect = False, 0.0
        if not self.simulated:
            return
        params = {f.name: p[f"user.{f.name}"] for f in fields(UserParams) if f.name != "speed"}
        params["speed"] = dict(zip(STATIC_ORDER, p["user.speed"]))
        # the user knows the arm's range as the arm description gives it
        self.user = SimUser(STATIC_ORDER, POSITION_LOW, POSITION_HIGH, task=str(p["task"]),
                            seed=seed, params=UserParams.from_mapping(params))
        if self.source == "emg_synthetic":
            from bento_control.devices.synthetic_emg import SyntheticEmg
            self.synth = SyntheticEmg(self.calibration, self.settings, seed=seed + 1)
            self.processor = EmgProcessor(self.calibration, self.settings)
        self._task_reported = None

    # -- the step -------------------------------------------------------------------------
    def step(self, t_ns: int, inputs: Mapping[str, object]) -> Outputs:
        if not self.simulated:
            return self._command(*self._poll())
        joints = inputs.get(topics.JOINT_STATES)
        if joints is None:  # real time: nothing perceived yet
            return []
        state = inputs.get(topics.SWITCHING_STATE)
        cue = (state.get("cue") or None) if state is not None else None
        vib = inputs.get(topics.VIBRATION)
        vibration = (float(vib.axes[0]) if vib.axes else 0.0) if vib is not None else None
        t = t_ns / NS_PER_S
        worn = self.feedback and (self.feedback_until < 0 or t < self.feedback_until)
        intent = self.user.step(Perception(t, joints.position, joints.velocity, joints.effort,
                                           cue, vibration if worn else None))
        task = self._task_report()
        if self.source == "emg_synthetic":
            raw = self.synth.samples(intent.proportional, intent.press, self.dt)
            p, pressed, env = self.processor.update(raw)
        else:
            p, pressed = intent.proportional, intent.press
            env = self.envelope.update(p)
        return self._command(p, pressed, env) + task

    def _task_report(self) -> Outputs:
        """The task report at the first step and whenever the user's progress changes."""
        u = self.user
        progress = (u.phase, tuple(u.repetitions), u.done)
        if progress == self._task_reported:
            return []
        self._task_reported = progress
        return [(topics.USER_TASK, Status("sim_user", {
            "task": u.task, "phase": str(u.phase), "repetitions": ",".join(map(str, u.repetitions)),
            "completions": str(sum(u.repetitions[1:])), "done": str(u.done).lower()}))]

    def _poll(self) -> tuple[float, int, np.ndarray]:
        """A hardware source's proportional, presses and envelopes (zero while it is lost)."""
        now = time.monotonic()
        if self.lost and now < self._next_connect:
            return 0.0, 0, np.zeros(2)
        try:
            if self.source == "gamepad":
                pressed = self.device.poll()  # a count: each press reaches the controller
                p = self.device.proportional
                env = self.envelope.update(p)
            else:
                p, pressed, env = self.device.poll()
            if self.lost:
                self.log.info(f"input: {self.source} connected again")
            self.lost = False
            return p, pressed, env
        except (OSError, RuntimeError) as err:  # DeviceLost, FileNotFoundError, StreamLost
            if not self.lost:
                self.log.error(f"input: {self.source} lost ({err}); velocity 0, "
                               f"retrying every {self.p['reconnect_period']} s")
            self.lost = True
            self._next_connect = now + float(self.p["reconnect_period"])
            if self.source == "gamepad":
                self.device.zero()
            return 0.0, 0, self.envelope.update(0.0)

    def _command(self, p: float, pressed: int, env) -> Outputs:
        self._pending += int(pressed)
        button = 1 if self._pending and not self._button_last else 0
        self._pending -= button
        self._button_last = bool(button)
        return [(topics.USER_COMMAND, Axes((float(p),), (button,))),
                (topics.EMG_ENVELOPE, Axes(tuple(float(e) for e in env)))]

    def close(self) -> None:
        close = getattr(self.device, "close", None)
        if close is not None:
            close()
