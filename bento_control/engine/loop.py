"""A whole simulated session without ROS: the graph's cores (arm, user, controller,
learners, haptic mapping) called in one loop (``bento session``).

Per step k, meant to follow the lockstep graph: the arm's state S_k; the simulated user perceives it,
the cue of step k-1 and (with feedback) the vibration of k-1; the learners see S_k (the
predictor also the envelopes of k and the switches of k-1); the haptic mapping turns the
prediction of k into the vibration of k; the controller acts on the user's command of k and
the learners' outputs of k-1; the arm steps. For tests, quick experiments and figures; the
graph itself is what sessions are recorded from. Not checked against the graph, and not the
same configuration: the learners get their constructors' defaults, not ``config/paper.yaml``
(whose predictor tile seed is 1, here 0), and the predictor is not given ``selected_prev``.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from bento_control.core.controller import SwitchingController
from bento_control.core.emg import CommandEnvelope
from bento_control.core.haptic import HapticMapper, HapticSettings
from bento_sim.arm import JOINTS, ArmSim
from bento_sim.user import Perception, SimUser, UserParams


@dataclass
class LoopResult:
    """What one loop run leaves: the controller and user (their counters), states, trace."""

    controller: SwitchingController
    user: SimUser
    states: list = field(default_factory=list)  #: ArmState per step
    trace: dict[str, list] = field(default_factory=dict)  #: per-step signals (see run)


def run(task: str = "experiment2", seconds: float = 60.0, seed: int = 0,
        params: UserParams = UserParams(), method: str = "static", feedback: bool = False,
        predictor_kw: dict | None = None, position_noise: float = 0.0) -> LoopResult:
    """Run ``seconds`` of simulated time (or until the task is done).

    ``trace`` keys: ``t``, ``prediction`` (the deciding GVF's), ``head``, ``request``,
    ``vibration``, ``selected``, ``auto`` (an automatic switch in this step).
    ``position_noise``: std of the arm's position measurement noise (rad, gripper m).
    """
    from bento_learning.adaptive import AdaptiveSwitching
    from bento_learning.autonomous import AutonomousSwitching

    sim = ArmSim(seed=seed, position_noise=position_noise)
    try:
        controller = SwitchingController(method, JOINTS, sim.max_velocity.tolist())
        user = SimUser(JOINTS, sim.lower, sim.upper, task=task, seed=seed, params=params)
        adaptive = AdaptiveSwitching() if method != "static" else None
        predictor = AutonomousSwitching(**(predictor_kw or {})) if method == "autonomous" else None
        haptic = HapticMapper(HapticSettings(enabled=feedback))
        envelope = CommandEnvelope(0.1, 1.0 / sim.dt)
        result = LoopResult(controller, user, [sim.state()],
                            {k: [] for k in ("t", "prediction", "head", "request",
                                             "vibration", "selected", "auto")})
        cue, vibration, ranking, request, switches, auto = None, 0.0, None, False, [], False
        for k in range(round(seconds / sim.dt)):
            t, state = k * sim.dt, result.states[-1]
            intent = user.step(Perception(t, state.position, state.velocity, state.effort, cue,
                                          vibration if feedback else None))
            env = envelope.update(intent.proportional)
            ranking_k = adaptive.step(state.position, state.velocity, state.effort).ranking \
                if adaptive else None
            if predictor:
                d = predictor.step(k, t - sim.dt, switches, state.position, state.velocity,
                                   state.effort, env)
                prediction, head, request_k = d.prediction, d.head, d.request
            else:
                prediction, head, request_k = float("nan"), "", False
            vibration, _ = haptic.step(t, prediction, auto)
            step = controller.step(t, intent.proportional, intent.press, state.velocity,
                                   ranking, request)
            ranking, request = ranking_k, request_k
            switches = [(e.kind, e.from_joint, e.to_joint) for e in step.events]
            auto = any(e.kind == "auto" for e in step.events)
            cue = step.events[-1].to_joint if step.events else None
            for key, value in (("t", t), ("prediction", prediction), ("head", head),
                               ("request", request_k), ("vibration", vibration),
                               ("selected", controller.list.selected), ("auto", auto)):
                result.trace[key].append(value)
            result.states.append(sim.step(step.velocity))
            if user.done:
                break
        return result
    finally:
        sim.close()


def learn_and_unlearn(result: LoopResult) -> tuple[int | None, int]:
    """Experiment 1 at the right end (shoulder at its lower limit, shoulder selected).

    Returns (the number of manual visits there before the first automatic switch, or None
    if none came; the number of automatic switches there that the user corrected back to
    the shoulder). In phase 2 the user keeps the shoulder there, so every automatic switch
    there is corrected, until the arm stops making them.
    """
    states = result.states
    right = [s for s in result.controller.list.sequences.done if s.start_joint == "shoulder"
             and states[min(len(states) - 1, round(s.start_t / 0.05))].position[0] < -1.15]
    learned = next((i for i, s in enumerate(right) if s.auto), None)
    corrected = sum(1 for s in right if s.auto and s.end_joint == "shoulder")
    return learned, corrected
