"""One trial of a study, run by a driver the console can pause, e-stop and end (ROS-free).

Both drivers — :class:`EngineTrial` (the in-process engine: the simulated user, in
simulated time, or paced to the wall clock when a person watches the console) and
:class:`~bento_control.study.graph_trial.GraphTrial` (the launched graph: people, real
time) — offer the same calls: :meth:`run` with a ``tick(trial)`` callback (the console:
keys and screen, ~20 times a second), :meth:`status`, :meth:`pause`, :meth:`resume`,
:meth:`estop`, :meth:`end`. A hold (pause, e-stop) is the controller's: from its next step
the user's command and the autonomous request are not used and every velocity command is 0
(:attr:`bento_control.roles.controller.ControllerRole.hold`). Every action is marked in the
trial's bag (:mod:`bento_control.evaluation.marks`), so the bag alone says how the trial
went.
"""
from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

from bento_control.engine.interrupts import BetweenSteps
from bento_control.evaluation.marks import mark
from bento_control.graph import topics
from bento_control.units import NS_PER_S


@dataclass
class TrialStatus:
    """What the console shows of a running trial."""

    t_s: float  #: trial time so far, s (pauses excluded)
    duration_s: float
    threshold: float  #: the autonomous-switch threshold the session runs with (its plan's)
    manual: int = 0
    auto: int = 0
    sequences: int = 0
    completions: int | None = None
    prediction: float | None = None  #: the largest switch prediction (autonomous methods)
    selected: str = ""
    held: str = ""  #: "", "pause", "estop"
    task_done: bool = False
    moving: bool = False  #: the controller sees the arm move


def status_from(t_s: float, duration_s: float, state: Mapping[str, str],
                task: Mapping[str, str] | None, predictions: Mapping[str, Mapping[str, float]],
                threshold: float, held: str) -> TrialStatus:
    """A :class:`TrialStatus` from the switching state, the task report and the switch
    predictions, as the launcher's monitor and the engine both keep them."""
    def count(key: str) -> int:
        try:
            return int(state.get(key, 0))
        except ValueError:
            return 0
    preds = predictions.get(topics.SWITCH_PREDICTION) or {}
    finite = [v for v in preds.values() if math.isfinite(v)]
    completions = None
    if task is not None and "completions" in task:
        try:
            completions = int(task["completions"])
        except ValueError:
            completions = None
    return TrialStatus(t_s, duration_s, threshold, count("manual_switches"),
                       count("autonomous_switches"), count("sequences"), completions,
                       (max(finite) if finite else math.nan) if preds else None,
                       state.get("selected", ""), held,
                       task is not None and task.get("done") == "true",
                       state.get("arm_moving") == "true")


class EngineTrial:
    """A trial on the in-process engine (simulated inputs). ``paced``: one step per ``dt``
    of wall time (a person watches); else as fast as it goes. Pausing stops the steps, so
    simulated time stands still; an e-stop runs one more step (its velocity command is 0:
    in the bag) and ends the trial."""

    def __init__(self, plan, bag: Path | None, custom_data: Mapping[str, str] | None,
                 paced: bool, restore: Callable[[dict], None] | None = None) -> None:
        from bento_control.engine.engine import Engine
        self.plan, self.paced = plan, paced
        self.bag, self.custom_data = bag, custom_data
        self.engine = Engine(plan)
        if restore is not None:
            restore(self.engine.roles)
        self.run_ = None  #: the engine's run, from :meth:`run` on (its bag opened then)
        self.dt_s = self.engine.dt_ns / NS_PER_S
        self.held, self.ended, self.outcome = "", False, "done"
        self.quit, self.estop_message = False, ""
        #: called with the roles before they are closed (e.g. to keep the learners)
        self.on_end: Callable[[dict], None] | None = None
        self._wall0: float | None = None
        self._paused_at: float | None = None
        self._paused_s = 0.0

    @property
    def t_s(self) -> float:
        return self.run_.result.end_ns / NS_PER_S if self.run_ is not None and self.run_.k else 0.0

    def status(self) -> TrialStatus:
        if self.run_ is None:
            return TrialStatus(0.0, self.plan.duration_s, self.plan.switch_threshold)
        r = self.run_.result
        return status_from(self.t_s, self.plan.duration_s, r.state, r.task, r.predictions,
                           self.plan.switch_threshold, self.held)

    def run(self, tick: Callable[[EngineTrial], None]) -> dict:
        """Step the trial to its end, calling ``tick(self)`` after every step (and every 50 ms
        of wall time while paused); returns the session summary (``bento launch --json``'s keys)."""
        from bento_control.engine.engine import session_summary
        try:
            # signals held from the bag's opening to its close: never a torn record
            with BetweenSteps() as signals:
                try:
                    self.run_ = self.engine.start(self.bag, self.custom_data)
                except Exception:  # e.g. the bag cannot be written: nothing left open
                    self.engine.close()
                    raise
                try:
                    self._wall0 = time.monotonic()
                    self.run_.mark(mark("start", 0.0))
                    self._steps(tick, signals)
                except KeyboardInterrupt:  # Ctrl-C, SIGTERM, between steps: the trial is
                    self.run_.result.interrupted = True  # aborted, its bag marked and closed
                    self.end("aborted")
                finally:
                    self._close()
        except KeyboardInterrupt:  # it came while the bag was closing: closed, then taken
            self.run_.result.interrupted = True
        return session_summary(self.plan, self.run_.result)

    def _steps(self, tick: Callable[[EngineTrial], None], signals: BetweenSteps) -> None:
        """Step until the trial has ended; signals are acted on between steps."""
        next_tick = 0.0
        while not self.ended:
            signals.deliver()
            now = time.monotonic()
            if self.held != "pause":
                if self.run_.done:
                    self.end("done")
                    break
                if not self.paced or self.run_.k * self.dt_s <= now - self._wall0 - self._paused_s:
                    self.run_.step()
                    tick(self)  # after every step: what it sees does not depend on speed
                    next_tick = now + 0.05
                    continue
                if now < next_tick:
                    time.sleep(min(self.dt_s / 4, next_tick - now))
            if now >= next_tick:
                tick(self)
                next_tick = now + 0.05
            elif self.held == "pause":
                time.sleep(0.01)

    def _close(self) -> None:
        """The bag closed, the learners handed on (a done trial), the engine closed."""
        self.run_.close()
        try:
            if self.on_end is not None and self.outcome == "done":
                self.on_end(self.engine.roles)
        finally:
            self.engine.close()

    def pause(self) -> None:
        if self.held or self.ended:
            return
        self.held = self.engine.roles["controller"].hold = "pause"
        self._paused_at = time.monotonic()
        self.run_.mark(mark("pause", self.t_s))

    def resume(self) -> None:
        if self.held != "pause" or self.ended:
            return
        self.held = self.engine.roles["controller"].hold = ""
        self._paused_s += time.monotonic() - (self._paused_at or time.monotonic())
        self.run_.mark(mark("resume", self.t_s))

    def estop(self) -> None:
        """Zero the velocity commands from the next step on, run that step, mark, end."""
        if self.ended:
            return
        self.held = self.engine.roles["controller"].hold = "estop"
        self.run_.mark(mark("estop", self.t_s))
        if not self.run_.done:
            self.run_.step()  # its velocity command is 0: the bag shows the stop
        self._finish("estopped")

    def end(self, outcome: str = "done") -> None:
        """End the trial now (``done``: complete; ``aborted``: the experimenter stopped it)."""
        if self.ended:
            return
        if outcome == "aborted":
            self.run_.mark(mark("abort", self.t_s))
        self._finish(outcome)

    def _finish(self, outcome: str) -> None:
        self.run_.mark(mark("end", self.t_s, outcome=outcome))
        self.outcome, self.ended = outcome, True
