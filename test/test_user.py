"""The simulated user, in closed loop with ArmSim and the controller (the in-process engine)."""
from types import SimpleNamespace

import numpy as np
import pytest

from bento_control.engine.engine import simulate
from bento_control.graph import topics
from bento_sim.arm import JOINTS
from bento_sim.user import Perception, SimUser, UserParams

NO_ERRORS = {"user.extra_press_p": 0.0}


def run(task: str, seconds: float, seed: int, params: dict | None = None):
    """A static-list session: its user, its controller core and the arm's states."""
    states = []

    def keep(t_ns, role, outputs):
        states.extend(v for topic, v in outputs if topic == topics.JOINT_STATES)
    r = simulate(task, seconds, seed, overrides={"input": params or {}}, observer=keep)
    return SimpleNamespace(user=r.roles["input"].user, controller=r.roles["controller"].core,
                           states=states)

LOWER = [-1.2, -0.05, -1.6, -1.0, 0.0]
UPPER = [1.2, 2.0, 1.6, 1.0, 0.075]


@pytest.fixture(scope="module")
def exp2():
    return run("experiment2", seconds=120.0, seed=0, params=NO_ERRORS)


def test_completes_experiment2_with_the_static_list(exp2):
    user, states = exp2.user, exp2.states
    assert user.repetitions[1] >= 5  # cycles of open-rotate-close-open-rotate-close
    shoulder = np.array([s.position[0] for s in states])
    assert shoulder.max() > 1.19 and shoulder.min() < -1.19  # both ends, many times
    grips = np.array([s.effort[4] for s in states])
    assert (grips > 20.0).sum() > 10  # closed on the blocks


def test_four_presses_from_shoulder_to_gripper_one_back(exp2):
    seqs = exp2.controller.list.sequences.done
    to_gripper = [s.manual for s in seqs if (s.start_joint, s.end_joint) == ("shoulder", "gripper")]
    to_shoulder = [s.manual for s in seqs if (s.start_joint, s.end_joint) == ("gripper", "shoulder")]
    assert len(to_gripper) >= 5 and set(to_gripper) == {4}
    assert len(to_shoulder) >= 5 and set(to_shoulder) == {1}
    assert all(s.auto == 0 for s in seqs)


def test_extra_presses_are_walked_around_the_list():
    r = run("experiment2", seconds=120.0, seed=3, params={"user.extra_press_p": 0.5})
    counts = {s.manual for s in r.controller.list.sequences.done if s.end_joint == "gripper"}
    assert 9 in counts  # 4 + one too many + 4 around again
    assert r.user.repetitions[1] >= 3


def test_same_seed_same_session():
    a = run("experiment2", seconds=30.0, seed=5)
    b = run("experiment2", seconds=30.0, seed=5)
    c = run("experiment2", seconds=30.0, seed=6)
    key = lambda r: [(e.kind, e.to_joint, e.t) for e in r.controller.list.events]
    assert key(a) == key(b) and key(a) != key(c)


def test_experiment1_phases():
    params = NO_ERRORS | {"user.max_phase1_reps": 2}  # static list: never all automatic
    r = run("experiment1", seconds=300.0, seed=1, params=params)
    assert r.user.done and r.user.repetitions == [1, 2, 5]


def perceive(t, cue=None, vibration=None):
    z = np.zeros(5)
    return Perception(t, z, z, z, cue, vibration)


def first_press(user, vibration, until=5.0, dt=0.05):
    for k in range(int(until / dt)):
        if user.step(perceive(k * dt, vibration=vibration)).press:
            return k * dt
    return None


def waiting_user(seed=0, **kw):
    # experiment 2 starts by driving the shoulder: with the gripper selected, that needs a switch
    return SimUser(JOINTS, LOWER, UPPER, task="experiment2", seed=seed,
                   params=UserParams(extra_press_p=0.0, **kw), selected="gripper")


def test_with_feedback_the_user_waits_while_it_vibrates_and_not_without():
    quiet = first_press(waiting_user(), vibration=0.0)
    buzzing = first_press(waiting_user(), vibration=0.8)
    assert quiet is not None and quiet < 1.0
    assert buzzing - quiet == pytest.approx(UserParams().wait_feedback_max, abs=0.06)


def test_an_automatic_switch_to_the_wanted_joint_is_used():
    user = waiting_user()
    for k in range(4):
        assert not user.step(perceive(k * 0.05, vibration=0.8)).press
    user.step(perceive(0.2, cue="shoulder", vibration=0.8))  # the arm switched for the user
    intents = [user.step(perceive(0.25 + k * 0.05, vibration=0.0)) for k in range(40)]
    assert not any(i.press for i in intents) and intents[-1].proportional < 0  # drives to lower


def test_bad_task_and_parameters():
    with pytest.raises(ValueError, match="unknown task"):
        SimUser(JOINTS, LOWER, UPPER, task="juggling")
    with pytest.raises(ValueError, match="unknown parameters"):
        UserParams.from_mapping({"reaction_median": 0.4, "patience": 3})


def test_without_feedback_a_committed_user_presses_over_a_correct_automatic_switch():
    user = waiting_user(err_p=1.0, reaction_spread=0.0, reaction_median=0.4)
    t = 0.0
    while t < 0.3:  # reacting; the press is due at 0.4 s
        assert not user.step(perceive(t)).press
        t += 0.05
    assert user.step(perceive(t, cue="shoulder")).press  # 0.05 s before it: too late to stop
