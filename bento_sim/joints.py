"""The Bento Arm's five joints: their names, ranges and the speed at which one "moves".

The one definition every package uses (the arm, the learners' state, the controller, the
evaluation). Order everywhere: shoulder, elbow, wrist_rotation, wrist_flexion, gripper.
Units: rad, rad/s; the gripper in m (jaw travel, 0 = open), m/s, and N.
"""
from __future__ import annotations

JOINTS = ("shoulder", "elbow", "wrist_rotation", "wrist_flexion", "gripper")
#: Position limits of the URDF (rad; gripper m).
POSITION_LOW = (-1.2, -0.05, -1.6, -1.0, 0.0)
POSITION_HIGH = (1.2, 2.0, 1.6, 1.0, 0.075)
#: Velocity limits of the URDF (rad/s; gripper m/s).
VELOCITY_LIMIT = (4.7, 4.7, 6.6, 5.8, 0.29)
#: Effort limits of the URDF (N·m; gripper N): what each joint's motor applies at most.
EFFORT_LIMIT = (8.4, 8.4, 6.0, 2.5, 50.0)
#: Range of the gripper force (N).
EFFORT_RANGE = (0.0, 50.0)
#: Measured speed above which a joint has "moved" (rad/s; gripper m/s): ends a switching
#: sequence (paper II.E), and is the adaptive learners' cumulant.
MOVE_THRESHOLD = (0.05, 0.05, 0.05, 0.05, 0.01)
