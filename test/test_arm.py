"""ArmSim: determinism, limits, a grasp's load, bad commands, independent instances, URDF."""
import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from bento_sim.arm import ARM_URDF, JOINTS, WORKSPACE_URDF, ArmSim
from bento_sim.urdf import make_urdf

GRIPPER = JOINTS.index("gripper")


@pytest.fixture(scope="module")
def sim():
    with ArmSim() as s:
        yield s


def drive(sim, command, steps):
    for _ in range(steps):
        state = sim.step(command)
    return state


def test_state_fields_and_clock(sim):
    s0 = sim.reset()
    assert s0.names == JOINTS and s0.t == 0.0
    s = drive(sim, {"elbow": 0.5}, 3)
    assert s.t == pytest.approx(0.15)
    assert s.position.shape == s.velocity.shape == s.effort.shape == (5,)
    assert s.position[1] == pytest.approx(0.15 * 0.5, rel=0.05)  # velocity control, rad/s


def test_same_seed_same_trajectory_bit_for_bit():
    commands = [{"shoulder": math.sin(k / 7), "gripper": 0.2 * math.cos(k / 5), "elbow": 0.3}
                for k in range(120)]
    runs = []
    for _ in range(2):
        with ArmSim(seed=3, position_noise=1e-3) as s:
            runs.append([s.step(c) for c in commands])
    for a, b in zip(*runs):
        for field in ("position", "velocity", "effort"):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    with ArmSim(seed=3, position_noise=1e-3) as s:  # reset(seed) replays too
        drive(s, {"wrist_rotation": 1.0}, 10)
        s.reset(3)
        np.testing.assert_array_equal(s.step(commands[0]).position, runs[0][0].position)
        s.reset(4)
        assert not np.array_equal(s.step(commands[0]).position, runs[0][0].position)


@pytest.mark.parametrize("joint", JOINTS)
@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_joint_stops_at_its_position_limit(sim, joint, direction):
    sim.reset()
    j = JOINTS.index(joint)
    if joint != "elbow":  # lift the forearm clear of the table so the whole range is free
        drive(sim, {"elbow": 1.0}, 16)
    limit = sim.upper[j] if direction > 0 else sim.lower[j]
    speed = direction * 100.0  # far above the limit: clamped to max_velocity
    positions = [drive(sim, {joint: speed}, 1).position[j] for _ in range(60)]
    # PyBullet's limit constraint catches the last bit of momentum: <= 2 mrad at full speed
    assert all(sim.lower[j] - 5e-3 <= q <= sim.upper[j] + 5e-3 for q in positions)
    assert positions[-1] == pytest.approx(limit, abs=1e-3)
    assert abs(sim.state().velocity[j]) < 0.01 * sim.max_velocity[j]


def test_velocity_commands_are_clamped_to_the_joint_limit(sim):
    for joint, start in (("shoulder", {"shoulder": -100.0}), ("wrist_rotation", {})):
        sim.reset()
        j = JOINTS.index(joint)
        drive(sim, {"elbow": 1.0} | start, 16)
        peak = max(abs(drive(sim, {joint: 50.0}, 1).velocity[j]) for _ in range(8))
        assert 0.97 * sim.max_velocity[j] <= peak <= 1.01 * sim.max_velocity[j]


def test_gripper_closing_on_a_block_stops_short_and_pushes_at_its_force_limit(sim):
    f_max = sim.max_effort[GRIPPER]  # 50 N, the URDF effort limit of the velocity motor
    sim.reset()
    air = drive(sim, {"gripper": 0.2}, 20)  # closes on nothing up to its closed limit
    assert air.position[GRIPPER] == pytest.approx(sim.upper[GRIPPER], abs=1e-3)
    air_closing = []
    sim.reset()
    for _ in range(4):  # effort while moving through air, before the end stop
        air_closing.append(abs(sim.step({"gripper": 0.2}).effort[GRIPPER]))
    sim.reset()
    drive(sim, {"shoulder": 1.0}, 40)  # to the end of the shoulder's range: block between jaws
    grasp = drive(sim, {"gripper": 0.2}, 20)
    assert grasp.position[0] == pytest.approx(sim.upper[0], abs=1e-3)
    # stops where the block is (jaw travel 0.035 m for a 0.04 m block), well short of closed
    assert grasp.position[GRIPPER] == pytest.approx(0.035, abs=0.003)
    assert grasp.position[GRIPPER] < sim.upper[GRIPPER] - 0.03
    # a stalled velocity motor pushes with its force limit; in air it needs a small fraction
    assert grasp.effort[GRIPPER] >= 0.9 * f_max
    assert max(air_closing) <= 0.1 * f_max and abs(air.effort[GRIPPER]) <= 0.1 * f_max
    # opening again releases the load
    released = drive(sim, {"gripper": -0.2}, 10)
    assert abs(released.effort[GRIPPER]) <= 0.1 * f_max
    assert released.position[GRIPPER] == pytest.approx(0.0, abs=1e-3)


def test_blocks_stay_put(sim):
    sim.reset()
    c = sim._client
    before = [c.getBasePositionAndOrientation(sim.workspace), c.getAABB(sim.workspace)]
    drive(sim, {"gripper": 0.29}, 10)              # close, then sweep into the block
    drive(sim, {"shoulder": -4.0}, 30)
    drive(sim, {"shoulder": 4.0, "gripper": 0.29}, 30)
    assert [c.getBasePositionAndOrientation(sim.workspace), c.getAABB(sim.workspace)] == before


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_command_stops_that_joint_and_is_counted(sim, bad):
    sim.reset()
    count = sim.nonfinite_commands
    drive(sim, {"shoulder": 1.0}, 2)
    s = drive(sim, {"shoulder": bad, "elbow": 0.5}, 3)
    assert sim.nonfinite_commands == count + 3
    assert abs(s.velocity[0]) < 1e-3 and s.velocity[1] == pytest.approx(0.5, rel=0.05)
    assert np.isfinite(s.position).all()


def test_unknown_joint_is_refused_before_anything_moves(sim):
    sim.reset()
    with pytest.raises(ValueError, match="unknown joint 'knee'"):
        sim.step({"elbow": 1.0, "knee": 1.0})
    assert sim.state().t == 0.0 and sim.state().position[1] == 0.0


def test_two_instances_do_not_interfere():
    commands = [{"shoulder": 0.8, "gripper": 0.1}] * 30
    with ArmSim() as alone:
        expected = [alone.step(c).position for c in commands]
    with ArmSim() as a, ArmSim() as b:
        for k, c in enumerate(commands):
            pa = a.step(c).position
            pb = b.step({"elbow": 1.0}).position
            np.testing.assert_array_equal(pa, expected[k])
            assert pb[0] == 0.0 and pb[1] > 0.0


def test_bad_constructor_arguments(tmp_path):
    with pytest.raises(ValueError, match="dt"):
        ArmSim(dt=0.0)
    with pytest.raises(FileNotFoundError, match="no URDF"):
        ArmSim(urdf=tmp_path / "missing.urdf")
    bad = tmp_path / "bad.urdf"
    bad.write_text(ARM_URDF.read_text().replace('name="gripper"', 'name="hand_open"'))
    with pytest.raises(ValueError, match="lacks joints"):
        ArmSim(urdf=bad)


def test_committed_urdfs_match_their_generator():
    assert ARM_URDF.read_text() == make_urdf.arm_urdf()
    assert WORKSPACE_URDF.read_text() == make_urdf.workspace_urdf()


def test_urdf_joints_names_types_and_limits():
    root = ET.parse(ARM_URDF).getroot()
    joints = {j.get("name"): j for j in root.findall("joint")}
    assert list(joints) == list(JOINTS)
    assert joints["shoulder"].find("axis").get("xyz") == "0 0 1"  # vertical axis
    assert joints["gripper"].get("type") == "prismatic"
    for j in joints.values():
        lim = j.find("limit")
        assert float(lim.get("lower")) < float(lim.get("upper"))
        assert float(lim.get("effort")) > 0 and float(lim.get("velocity")) > 0
    for link in root.findall("link"):
        inertia = link.find("inertial/inertia")
        diag = [float(inertia.get(k)) for k in ("ixx", "iyy", "izz")]
        assert all(d > 0 for d in diag)
        assert diag[0] + diag[1] >= diag[2] and diag[1] + diag[2] >= diag[0]  # triangle rule


@pytest.mark.parametrize("pose", [{"elbow": 0.5, "wrist_flexion": 0.5},
                                  {"shoulder": -0.8, "elbow": -0.6, "wrist_flexion": -0.7}])
def test_zero_command_latches_every_joint_for_a_minute(sim, pose):
    """After a move, a zero command holds every joint where it stopped: no creep under
    gravity over 60 s (the velocity motor alone let wrist flexion sag ~1.3 mrad/s, 78 mrad
    a minute)."""
    sim.reset()
    moved = drive(sim, pose, 20)
    stopped = drive(sim, {}, 1)
    held = [drive(sim, {}, 20 * 10).position for _ in range(6)]  # 6 x 10 s
    assert np.abs(stopped.position - moved.position).max() < 0.03  # stopped within a step
    drift = np.abs(np.array(held) - stopped.position).max()
    assert drift < 1e-3, f"joints drifted {drift * 1e3:.3f} mrad over 60 s at zero command"
    # a new command moves the joint again, and stopping latches the new position
    s = drive(sim, {"wrist_flexion": 0.4}, 10)
    assert s.position[3] > held[-1][3] + 0.15
    after = drive(sim, {}, 1).position
    assert np.abs(drive(sim, {}, 400).position - after).max() < 1e-3


def test_a_held_position_survives_snapshot_and_restore():
    from bento_control.roles.arm import ArmRole
    a, b = ArmRole(), ArmRole()
    try:
        a.step(0, {})
        a.sim.step({"wrist_flexion": 0.5})
        for _ in range(3):
            a.sim.step({})
        b.restore(a.snapshot())
        assert b.sim.hold == a.sim.hold and None not in b.sim.hold
        assert (a.sim.step({}).position == b.sim.step({}).position).all()
    finally:
        a.close()
        b.close()


def test_a_released_physics_client_is_reused_and_replays_a_new_clients_trajectory():
    """A closed arm's client goes back to this process's pool (its world emptied) and the
    next arm takes it: a worker running many sessions connects once, and the reused client
    gives the trajectory a new one gives, bit for bit, whatever the last arm did in it."""
    from bento_sim import _quiet
    while _quiet._idle:  # start from a new client
        _quiet._idle.pop().disconnect()
    commands = [{"shoulder": math.sin(k / 7), "gripper": -0.3, "elbow": 0.4} for k in range(150)]
    with ArmSim(seed=5, position_noise=1e-3) as fresh:
        client = fresh._client
        expected = [fresh.step(c) for c in commands]
    assert _quiet._idle == [client]
    with ArmSim(seed=9) as other:  # dirties the world: a grasp, other joints at their limits
        assert other._client is client
        drive(other, {"wrist_flexion": 2.0, "gripper": -1.0, "elbow": -1.0}, 200)
    with ArmSim(seed=5, position_noise=1e-3) as reused:
        assert reused._client is client
        for a, c in zip(expected, commands):
            b = reused.step(c)
            for field in ("position", "velocity", "effort"):
                np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    with ArmSim(), ArmSim(), ArmSim():  # three closed at once: the pool keeps IDLE_MAX
        pass
    assert len(_quiet._idle) == _quiet.IDLE_MAX
