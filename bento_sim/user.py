"""The simulated user: performs the paper's tasks from what a person perceives (ROS-free).

Perceives each 50 ms step: the arm (joint positions, velocities, gripper load), the audible
cue of a switch (the joint that got selected, and that it happened), and, only when feedback
is on, the vibration level (0..1). Never the predictions. Produces intent: a proportional
command in [-1, 1] for the selected joint and momentary switch presses.

Model (parameters under ``user`` in ``config/input.yaml``, fixed before any experiment is
measured):

* A task is a list of subgoals ``(joint, action)``: drive a joint to its +/- position limit,
  close the gripper until it grips (load >= ``grasp_force``) or is closed, open it fully.
* Between subgoals the user takes a reaction time (lognormal, median ``reaction_median``,
  log-sd ``reaction_spread``, at least ``reaction_min``), then acts.
* To reach a joint the user presses the switch, listens to each cue, and presses again
  after ``press_interval`` (same distribution shape) until the wanted joint is announced.
  With probability ``extra_press_p`` per switching episode one press too many is made
  (a user error), which has to be walked around the list.
* Motion: the user pushes at ``speed[joint]`` (fraction of the joint's maximum velocity).
* Autonomous switching, without feedback: the user cannot tell whether the arm will switch;
  with probability ``wait_p`` they hold on up to ``wait_max`` s before pressing; if an
  automatic switch arrives in the last ``commit_time`` s before they would have pressed,
  they press anyway with probability ``err_p`` (an error to correct).
* With feedback: while the vibration is above ``feel_threshold`` the user waits (up to
  ``wait_feedback_max`` s) for the arm to switch; with no vibration they press at once.
* After an automatic switch the user checks the announced joint: the wanted one is used
  after a reaction time, a wrong one is corrected by pressing.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

LIMIT_POS, LIMIT_NEG, CLOSE, OPEN = "to_upper", "to_lower", "close", "open"


@dataclass(frozen=True)
class UserParams:
    """Simulated-user parameters; times in s, forces in N, speeds as fractions of max."""

    reaction_median: float = 0.45
    reaction_spread: float = 0.25
    reaction_min: float = 0.15
    press_interval: float = 0.35
    extra_press_p: float = 0.05
    speed: Mapping[str, float] = field(default_factory=lambda: {
        "shoulder": 0.25, "elbow": 0.2, "wrist_rotation": 0.15, "wrist_flexion": 0.15,
        "gripper": 0.5})
    grasp_force: float = 20.0
    wait_p: float = 0.3
    wait_max: float = 0.6
    commit_time: float = 0.2
    err_p: float = 0.3
    feel_threshold: float = 0.15
    wait_feedback_max: float = 1.5
    limit_tolerance: float = 0.01
    max_phase1_reps: int = 30

    @classmethod
    def from_mapping(cls, values: Mapping[str, object]) -> UserParams:
        known = set(cls.__dataclass_fields__)
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"UserParams: unknown parameters {unknown}")
        return cls(**values)


@dataclass(frozen=True)
class Intent:
    """What the user does this step: proportional in [-1, 1] and whether the switch is pressed."""

    proportional: float = 0.0
    press: bool = False


@dataclass
class Perception:
    """What a person perceives this step."""

    t: float  #: s
    position: np.ndarray  #: joint order
    velocity: np.ndarray
    effort: np.ndarray
    cue: str | None = None  #: joint announced by a switch this step
    vibration: float | None = None  #: 0..1, None when feedback is off


def experiment2() -> tuple[list, list]:
    """(set-up, repeated cycle) of Experiment 2: open at one end, rotate, close, and back."""
    setup = [("shoulder", LIMIT_NEG), ("gripper", CLOSE)]
    cycle = [("gripper", OPEN), ("shoulder", LIMIT_POS), ("gripper", CLOSE),
             ("gripper", OPEN), ("shoulder", LIMIT_NEG), ("gripper", CLOSE)]
    return setup, cycle


def experiment1() -> tuple[list, list, list]:
    """(set-up, phase 1 cycle, phase 2 cycle) of Experiment 1 ("left" = the upper limit).

    "Open and close the gripper" is done as close-then-open, so that the open gripper can
    arrive around the block at the other end (a closed one would hit it)."""
    setup = [("shoulder", LIMIT_POS)]
    phase1 = [("gripper", CLOSE), ("gripper", OPEN), ("shoulder", LIMIT_NEG),
              ("gripper", CLOSE), ("gripper", OPEN), ("shoulder", LIMIT_POS)]
    phase2 = [("gripper", CLOSE), ("gripper", OPEN), ("shoulder", LIMIT_NEG),
              ("shoulder", LIMIT_POS)]
    return setup, phase1, phase2


class SimUser:
    """Seeded simulated user; call :meth:`step` once per control step."""

    def __init__(self, joints, lower, upper, task: str = "experiment2", seed: int = 0,
                 params: UserParams = UserParams(), selected: str | None = None) -> None:
        self.joints = tuple(joints)
        self.lower, self.upper = np.asarray(lower, float), np.asarray(upper, float)
        self.p = params
        self.rng = np.random.default_rng(seed)
        self.task = task
        if task == "experiment2":
            setup, cycle = experiment2()
            self._plan = [setup, cycle]
        elif task == "experiment1":
            setup, phase1, phase2 = experiment1()
            self._plan = [setup, phase1, phase2]
        else:
            raise ValueError(f"SimUser: unknown task {task!r} (experiment1, experiment2)")
        self.phase = 0  # index into _plan
        self.repetitions = [0] * len(self._plan)  #: completed cycles per phase
        self._queue = list(self._plan[0])
        self.goal = self._queue.pop(0)
        self.selected = selected or self.joints[0]  # known from the start configuration
        self.done = False
        self.presses = 0
        self._mode = "decide"
        self._at = self._reaction()
        self._release = False
        self._extra_pending = False
        self._auto_in_rep = self._switches_in_rep = 0
        self._waiting_since = None
        self._auto_seen = False  # an automatic switch came in this decision: do not wait again

    # -- timing draws ---------------------------------------------------------------------
    def _lognormal(self, median: float) -> float:
        return max(self.p.reaction_min, median * math.exp(self.p.reaction_spread * self.rng.normal()))

    def _reaction(self, now: float = 0.0) -> float:
        return now + self._lognormal(self.p.reaction_median)

    # -- task bookkeeping -----------------------------------------------------------------
    def _goal_reached(self, s: Perception) -> bool:
        joint, action = self.goal
        j = self.joints.index(joint)
        q, tol = s.position[j], self.p.limit_tolerance * (self.upper[j] - self.lower[j])
        if action == LIMIT_POS:
            return q >= self.upper[j] - tol
        if action == LIMIT_NEG:
            return q <= self.lower[j] + tol
        if action == CLOSE:
            return s.effort[j] >= self.p.grasp_force or q >= self.upper[j] - tol
        return q <= self.lower[j] + tol  # OPEN

    def _next_goal(self) -> None:
        if not self._queue:
            self._finish_cycle()
            if self.done:
                return
        self.goal = self._queue.pop(0)

    def _finish_cycle(self) -> None:
        self.repetitions[self.phase] += 1
        all_auto = self._switches_in_rep > 0 and self._auto_in_rep == self._switches_in_rep
        self._auto_in_rep = self._switches_in_rep = 0
        if self.task == "experiment2":
            self.phase = 1
        elif self.phase == 0:
            self.phase = 1
        elif self.phase == 1 and (all_auto or self.repetitions[1] >= self.p.max_phase1_reps):
            self.phase = 2
        elif self.phase == 2 and self.repetitions[2] >= 5:
            self.done = True
            return
        self._queue = list(self._plan[self.phase])

    # -- the step -------------------------------------------------------------------------
    def step(self, s: Perception) -> Intent:
        """React to what is perceived at ``s.t``; returns this step's intent."""
        auto = False
        if s.cue is not None:
            auto = not self._release and self._mode != "switching_sent"
            self.selected = s.cue
            self._switches_in_rep += 1
            self._auto_in_rep += int(auto)
        if self._release:  # a press lasts one step; release before the next
            self._release = False
            if self._mode == "switching_sent":
                self._mode = "switching"
            return Intent()
        if self.done:
            return Intent()
        joint = self.goal[0]
        if self._mode == "moving":
            if self.selected != joint:  # should not happen while moving; re-plan
                self._mode, self._at = "decide", self._reaction(s.t)
                return Intent()
            if self._goal_reached(s):
                self._next_goal()
                self._mode, self._at = "decide", self._reaction(s.t)
                self._auto_seen = False
                return Intent()
            return Intent(proportional=self._push())
        if self._mode == "decide":
            self._auto_seen |= auto
            if auto and s.vibration is None and self._at - s.t <= self.p.commit_time \
                    and self.rng.random() < self.p.err_p:
                return self._press(s.t)  # already committed to pressing: presses anyway
            if auto and self.selected == joint:
                self._at = self._reaction(s.t)  # take the gift after a reaction time
            if s.t < self._at:
                return Intent()
            if self.selected == joint:
                self._mode = "moving"
                return Intent(proportional=self._push())
            if self._should_wait(s):
                return Intent()
            self._extra_pending = self.rng.random() < self.p.extra_press_p
            return self._press(s.t)
        if self._mode == "switching":
            if s.t < self._at:
                return Intent()
            if self.selected == joint and not self._extra_pending:
                self._mode, self._at = "decide", self._reaction(s.t)
                return Intent()
            if self.selected == joint:
                self._extra_pending = False
            return self._press(s.t)
        return Intent()

    def _should_wait(self, s: Perception) -> bool:
        """Hold on for a possible automatic switch instead of pressing now?"""
        if self._auto_seen:
            return False
        if self._waiting_since is None:
            self._waiting_since = s.t
            if s.vibration is None:
                self._wait_limit = self.p.wait_max if self.rng.random() < self.p.wait_p else 0.0
            else:
                self._wait_limit = self.p.wait_feedback_max
        waited = s.t - self._waiting_since
        if s.vibration is None:
            keep = waited < self._wait_limit
        else:
            keep = s.vibration >= self.p.feel_threshold and waited < self._wait_limit
        if not keep:
            self._waiting_since = None
        return keep

    def _press(self, now: float) -> Intent:
        self.presses += 1
        self._release = True
        self._mode = "switching_sent"
        self._waiting_since = None
        self._at = now + self._lognormal(self.p.press_interval)
        return Intent(press=True)

    def _push(self) -> float:
        joint, action = self.goal
        direction = 1.0 if action in (LIMIT_POS, CLOSE) else -1.0
        return direction * self.p.speed[joint]
