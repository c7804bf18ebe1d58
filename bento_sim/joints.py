"""The Bento Arm's five joints: their names, ranges and the speed at which one "moves".

The one definition every package uses (the arm, the learners' state, the controller, the
evaluation). Order everywhere: shoulder, elbow, wrist_rotation, wrist_flexion, gripper.
Units: rad, rad/s; the gripper in m (jaw travel, 0 = open), m/s, and N. Ranges and limits
come from the arm description, ``config/bento_arm_dxl.yaml`` (:mod:`bento_sim.description`),
which the URDF, the driver and the emulator share.
"""
from __future__ import annotations

from bento_sim.description import JOINT_ORDER, load

ARM = load()
JOINTS = JOINT_ORDER
#: Position limits (rad; gripper m).
POSITION_LOW = tuple(float(j.range[0]) for j in ARM.joints)
POSITION_HIGH = tuple(float(j.range[1]) for j in ARM.joints)
#: Velocity limits (rad/s; gripper m/s).
VELOCITY_LIMIT = tuple(j.velocity_limit for j in ARM.joints)
#: Effort limits (N·m; gripper N): what each joint's motor applies at most.
EFFORT_LIMIT = tuple(j.effort_limit for j in ARM.joints)
#: Range of the gripper force (N).
EFFORT_RANGE = (0.0, ARM.joints[-1].effort_limit)
#: Measured speed above which a joint has "moved" (rad/s; gripper m/s): ends a switching
#: sequence (paper II.E), and is the adaptive learners' cumulant.
MOVE_THRESHOLD = (0.05, 0.05, 0.05, 0.05, 0.01)
