"""A scripted, seeded stream of arm states for the benchmark and the learning demonstration.

It imitates the paper's Experiment 2 task at 20 Hz without the simulator: open the gripper
with the shoulder at one end of its range, pause, switch to the shoulder, rotate it to the
other end, pause, switch to the gripper, close it, pause, switch, rotate back, and so on.
The labels a question would derive (which joint moves, switching spans) come from the
script itself; the real question classes compute them from joint states instead.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SHOULDER, GRIPPER = 0, 4

#: Input ranges of the 11-input adaptive-switching state (rad, rad/s, N).
LOW_11 = [-1.6, -0.2, -1.6, -1.0, 0.0] + [-1.5] * 5 + [0.0]
HIGH_11 = [1.6, 2.0, 1.6, 1.0, 1.0] + [1.5] * 5 + [20.0]
#: ... and of the 13-input autonomous-switching state (adds two envelopes, normalised 0..1).
LOW_13, HIGH_13 = LOW_11 + [0.0, 0.0], HIGH_11 + [1.0, 1.0]


@dataclass
class Tick:
    """One 50 ms step of the stream."""

    state11: np.ndarray  #: positions (5, rad), velocities (5, rad/s), gripper effort (N)
    state13: np.ndarray  #: state11 and two motion-channel envelopes (0..1)
    moving: int  #: index of the joint in motion, or -1
    switching: bool  #: inside a switching span (arm still, from motion to next motion)
    start_joint: int  #: joint active when the current/last switching span began


class ScriptedTask:
    """Seeded generator of :class:`Tick` s; same seed, same stream."""

    def __init__(self, seed: int = 0, dt: float = 0.05) -> None:
        self.rng = np.random.default_rng(seed)
        self.dt = dt

    #: One repetition: (joint, target position); the shoulder goes to the other end (None).
    SEGMENTS = ((GRIPPER, 0.9), (SHOULDER, None), (GRIPPER, 0.1), (SHOULDER, None))

    def ticks(self, n: int):
        """Yield ``n`` ticks."""
        rng = self.rng
        pos = np.array([-1.4, 0.8, 0.0, 0.0, 0.1])
        emitted, start_joint, prev = 0, GRIPPER, GRIPPER
        while True:
            for joint, target in self.SEGMENTS:
                if target is None:
                    target = -1.4 * np.sign(pos[joint])
                # switching span: still arm for a reaction time, then the user's switches
                for _ in range(int(rng.integers(6, 14))):
                    if emitted == n:
                        return
                    start_joint = prev
                    yield self._tick(pos, np.zeros(5), -1, True, start_joint)
                    emitted += 1
                speed = rng.uniform(0.6, 0.9) * (1.0 if target > pos[joint] else -1.0)
                while (target - pos[joint]) * np.sign(speed) > 0:
                    if emitted == n:
                        return
                    vel = np.zeros(5)
                    vel[joint] = speed + rng.normal(0, 0.05)
                    pos = pos + vel * self.dt
                    yield self._tick(pos, vel, joint, False, start_joint)
                    emitted += 1
                prev = joint

    def _tick(self, pos, vel, moving, switching, start_joint) -> Tick:
        effort = 12.0 + self.rng.normal(0, 0.5) if pos[GRIPPER] < 0.3 else 0.0
        state11 = np.concatenate([pos + self.rng.normal(0, 0.002, 5), vel, [effort]])
        drive = vel[moving] if moving >= 0 else 0.0
        env = np.clip([max(drive, 0.0), max(-drive, 0.0)] + self.rng.normal(0, 0.01, 2), 0, 1)
        return Tick(state11, np.concatenate([state11, env]), moving, switching, start_joint)


def questions(prev: Tick, tick: Tick) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
    """Cumulants and gamma/rho of the two GVF sets for the transition prev -> tick.

    Returns ``(z_td, z_gtd, gamma_gtd, rho)``: joint-moving cumulants (5), the switch
    acceptance cumulant per head (1 when a switching span ends in a different joint), the
    span-conditional gamma, and rho (1 for the head of the span's start joint inside it).
    """
    z_td = np.zeros(5)
    if tick.moving >= 0:
        z_td[tick.moving] = 1.0
    z_gtd = np.zeros(5)
    rho = np.zeros(5)
    if prev.switching:
        rho[prev.start_joint] = 1.0
        if not tick.switching and tick.moving != prev.start_joint:
            z_gtd[prev.start_joint] = 1.0
    return z_td, z_gtd, 1.0 if tick.switching else 0.0, rho
