"""Topic names of the graph and each one's message type (one place; see docs/topics.md).

:func:`message_class` gives a type's Python class (message classes need no rclpy).
"""
from __future__ import annotations

import importlib

from bento_control.graph.errors import UnknownType

JOINT_STATES = "/bento/arm/joint_states"
VELOCITY_COMMAND = "/bento/arm/velocity_command"
USER_COMMAND = "/bento/user/command"
USER_TASK = "/bento/user/task"
LAUNCH_EVENT = "/bento/launch/event"
LAUNCH_PLAN = "/bento/launch/plan"
EMG_ENVELOPE = "/bento/emg/envelope"
SWITCHING_STATE = "/bento/switching/state"
SWITCHING_EVENT = "/bento/switching/event"
JOINT_PREDICTIONS = "/bento/learning/joint_predictions"
AUTONOMOUS_SWITCH = "/bento/learning/autonomous_switch"
SWITCH_PREDICTION = "/bento/learning/switch_prediction"
HAPTIC = "/bento/feedback/haptic"
VIBRATION = "/bento/feedback/vibration"
RANKING = "/bento/learning/ranking"
RECORDER_PROGRESS = "/bento/recorder/progress"
CLOCK_TOPIC = "/clock"
DIAGNOSTICS_TOPIC = "/diagnostics"
JOY_FEEDBACK_TOPIC = "/joy/set_feedback"
STUDY_HOLD = "/bento/study/hold"  #: std_msgs/String: "", "pause", "estop" (bento study run)

#: the message types
JOINT_STATE = "sensor_msgs/msg/JointState"
JOY = "sensor_msgs/msg/Joy"
DIAGNOSTICS = "diagnostic_msgs/msg/DiagnosticArray"
FEEDBACK_ARRAY = "sensor_msgs/msg/JoyFeedbackArray"
FEEDBACK = "sensor_msgs/msg/JoyFeedback"
CLOCK = "rosgraph_msgs/msg/Clock"

#: topic -> ROS message type
TYPES: dict[str, str] = {
    JOINT_STATES: JOINT_STATE, VELOCITY_COMMAND: JOINT_STATE,
    JOINT_PREDICTIONS: JOINT_STATE, RANKING: JOINT_STATE,
    SWITCH_PREDICTION: JOINT_STATE,
    USER_COMMAND: JOY, EMG_ENVELOPE: JOY, AUTONOMOUS_SWITCH: JOY,
    VIBRATION: JOY,
    SWITCHING_STATE: DIAGNOSTICS, SWITCHING_EVENT: DIAGNOSTICS,
    USER_TASK: DIAGNOSTICS, LAUNCH_EVENT: DIAGNOSTICS,
    LAUNCH_PLAN: DIAGNOSTICS, DIAGNOSTICS_TOPIC: DIAGNOSTICS,
    HAPTIC: FEEDBACK_ARRAY, JOY_FEEDBACK_TOPIC: FEEDBACK,
    CLOCK_TOPIC: CLOCK, RECORDER_PROGRESS: CLOCK,
}
#: topics whose messages carry no stamp (t_ns is not encoded; decode gives None)
UNSTAMPED = {HAPTIC, JOY_FEEDBACK_TOPIC}


def is_message(value: object) -> bool:
    """True for a ROS message instance (or class)."""
    return hasattr(value, "get_fields_and_field_types")


def message_class(type_name: str) -> type:
    """The Python class of ``pkg/msg/Type`` (or ``pkg/Type``), imported when asked;
    :class:`~bento_control.graph.errors.UnknownType` if there is no such installed type."""
    parts = type_name.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(parts):
        raise UnknownType(f"unknown message type '{type_name}': expected pkg/msg/Type")
    module_name, class_name = ".".join(parts[:2]), parts[2]
    try:
        cls = getattr(importlib.import_module(module_name), class_name)
    except (ImportError, AttributeError) as err:
        raise UnknownType(f"unknown message type '{type_name}': cannot import "
                          f"{module_name}.{class_name} ({err})") from None
    if not is_message(cls):
        raise UnknownType(f"unknown message type '{type_name}': "
                          f"{module_name}.{class_name} is not a message class")
    return cls
