"""A whole session without ROS: ArmSim + SwitchingController + SimUser in one loop.

The node graph does the same over topics; this loop is for tests and quick checks of the
user model. Learners are not in it (static method, or rankings handed in by a callback).
"""
from __future__ import annotations

from bento_control.controller import SwitchingController

from .arm import JOINTS, ArmSim
from .user import Perception, SimUser, UserParams


def run(task: str = "experiment2", seconds: float = 60.0, seed: int = 0,
        params: UserParams = UserParams(), method: str = "static"):
    """Run ``seconds`` of simulated time; returns (controller, user, states)."""
    sim = ArmSim(seed=seed)
    try:
        controller = SwitchingController(method, JOINTS, sim.max_velocity.tolist())
        user = SimUser(JOINTS, sim.lower, sim.upper, task=task, seed=seed, params=params)
        state = sim.state()
        cue = None
        states = [state]
        for k in range(round(seconds / sim.dt)):
            t = k * sim.dt
            intent = user.step(Perception(t, state.position, state.velocity, state.effort, cue))
            result = controller.step(t, intent.proportional, intent.press, state.velocity)
            cue = result.events[-1].to_joint if result.events else None
            state = sim.step(result.velocity)
            states.append(state)
            if user.done:
                break
        return controller, user, states
    finally:
        sim.close()
