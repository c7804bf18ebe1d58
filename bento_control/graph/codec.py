"""Topic value <-> ROS message bytes, in one place (ROS-free): the graph's only codec.

Every topic of the graph has one message type (:data:`TYPES`); :func:`encode` writes a
value (:mod:`bento_control.graph.values`) stamped ``t_ns`` as the CDR bytes of that message
(XCDR1, little endian: what rclpy and rosbag2 write), :func:`decode` reads any CDR bytes of
it back (either endianness). Both drivers — the ROS nodes and the in-process engine — pass
every input through encode -> decode, so a role sees exactly the same numbers in both: the
float32 of ``Joy.axes``, the text of step switches, cues and counters. The ROS nodes publish
and subscribe these bytes raw; the engine writes them to the bag.
"""
from __future__ import annotations

import struct
from collections.abc import Callable

import numpy as np

from bento_control.graph import topics
from bento_control.graph.values import Axes, Feedback, Named, Stamp, Status

NS_PER_S = 1_000_000_000
JOINT_STATE = "sensor_msgs/msg/JointState"
JOY = "sensor_msgs/msg/Joy"
DIAGNOSTICS = "diagnostic_msgs/msg/DiagnosticArray"
FEEDBACK_ARRAY = "sensor_msgs/msg/JoyFeedbackArray"
FEEDBACK = "sensor_msgs/msg/JoyFeedback"
CLOCK = "rosgraph_msgs/msg/Clock"
CLOCK_TOPIC = "/clock"
DIAGNOSTICS_TOPIC = "/diagnostics"
JOY_FEEDBACK_TOPIC = "/joy/set_feedback"

#: topic -> ROS message type
TYPES: dict[str, str] = {
    topics.JOINT_STATES: JOINT_STATE, topics.VELOCITY_COMMAND: JOINT_STATE,
    topics.JOINT_PREDICTIONS: JOINT_STATE, topics.RANKING: JOINT_STATE,
    topics.SWITCH_PREDICTION: JOINT_STATE,
    topics.USER_COMMAND: JOY, topics.EMG_ENVELOPE: JOY, topics.AUTONOMOUS_SWITCH: JOY,
    topics.VIBRATION: JOY,
    topics.SWITCHING_STATE: DIAGNOSTICS, topics.SWITCHING_EVENT: DIAGNOSTICS,
    topics.USER_TASK: DIAGNOSTICS, topics.LAUNCH_EVENT: DIAGNOSTICS,
    topics.LAUNCH_PLAN: DIAGNOSTICS, DIAGNOSTICS_TOPIC: DIAGNOSTICS,
    topics.HAPTIC: FEEDBACK_ARRAY, JOY_FEEDBACK_TOPIC: FEEDBACK,
    CLOCK_TOPIC: CLOCK, topics.RECORDER_PROGRESS: CLOCK,
}
#: topics whose messages carry no stamp (t_ns is not encoded; decode gives None)
UNSTAMPED = {topics.HAPTIC, JOY_FEEDBACK_TOPIC}
_HEADER = b"\x00\x01\x00\x00"  # CDR, little endian


class CodecError(ValueError):
    """Bytes that are not the topic's message (or a value that does not fit it)."""


# -- writing ------------------------------------------------------------------------------
class _Out:
    __slots__ = ("buf",)

    def __init__(self) -> None:
        self.buf = bytearray(_HEADER)

    def align(self, n: int) -> None:
        pad = (-(len(self.buf) - 4)) % n
        if pad:
            self.buf += b"\x00" * pad

    def pack(self, fmt: str, size: int, *values) -> None:
        self.align(size)
        self.buf += struct.pack("<" + fmt, *values)

    def string(self, text: str) -> None:
        data = text.encode()
        self.pack("I", 4, len(data) + 1)
        self.buf += data + b"\x00"

    def time(self, t_ns: int) -> None:
        sec, nsec = divmod(int(t_ns), NS_PER_S)
        self.pack("iI", 4, sec, nsec)

    def header(self, t_ns: int, frame_id: str = "") -> None:
        self.time(t_ns)
        self.string(frame_id)

    def doubles(self, values: np.ndarray) -> None:
        self.pack("I", 4, len(values))
        if len(values):
            self.align(8)
            self.buf += np.asarray(values, dtype="<f8").tobytes()


def _joint_state(o: _Out, t_ns: int, v: Named) -> None:
    o.header(t_ns, v.frame_id)
    o.pack("I", 4, len(v.names))
    for name in v.names:
        o.string(name)
    for column in (v.position, v.velocity, v.effort):
        o.doubles(column)


def _joy(o: _Out, t_ns: int, v: Axes) -> None:
    o.header(t_ns)
    o.pack(f"I{len(v.axes)}f", 4, len(v.axes), *v.axes)
    o.pack(f"I{len(v.buttons)}i", 4, len(v.buttons), *v.buttons)


def _diagnostics(o: _Out, t_ns: int, v: Status) -> None:
    o.header(t_ns)
    o.pack("I", 4, 1)
    o.buf.append(int(v.level) & 0xFF)
    for text in (v.name, v.message, v.hardware_id):
        o.string(text)
    o.pack("I", 4, len(v.values))
    for key, value in v.values.items():
        o.string(str(key))
        o.string(str(value))


def _feedback_array(o: _Out, t_ns: int, v: Feedback) -> None:
    o.pack("I", 4, len(v.items))
    for kind, ident, intensity in v.items:
        o.buf += struct.pack("<BB", kind, ident)
        o.pack("f", 4, intensity)


def _feedback(o: _Out, t_ns: int, v: Feedback) -> None:
    (kind, ident, intensity), = v.items
    o.buf += struct.pack("<BB", kind, ident)
    o.pack("f", 4, intensity)


def _clock(o: _Out, t_ns: int, v) -> None:
    o.time(t_ns)


_WRITERS: dict[str, Callable] = {JOINT_STATE: _joint_state, JOY: _joy, DIAGNOSTICS: _diagnostics,
                                 FEEDBACK_ARRAY: _feedback_array, FEEDBACK: _feedback,
                                 CLOCK: _clock}


def encode(topic: str, t_ns: int | None, value) -> bytes:
    """The CDR bytes of ``value`` as the message of ``topic`` stamped ``t_ns`` (ns)."""
    try:
        kind = TYPES[topic]
    except KeyError:
        raise CodecError(f"{topic}: not a topic of the graph") from None
    o = _Out()
    try:
        _WRITERS[kind](o, 0 if t_ns is None else t_ns, value)
    except (struct.error, AttributeError, TypeError, ValueError) as err:
        raise CodecError(f"{topic}: cannot encode {value!r} as {kind}: {err}") from err
    return bytes(o.buf)


# -- reading ------------------------------------------------------------------------------
class _In:
    __slots__ = ("data", "pos", "end")

    def __init__(self, data: bytes) -> None:
        if len(data) < 4 or data[0] != 0 or data[1] not in (0, 1):
            raise CodecError("not CDR (bad encapsulation header)")
        self.data, self.pos = memoryview(data), 4
        self.end = "<" if data[1] == 1 else ">"

    def align(self, n: int) -> None:
        self.pos += (-(self.pos - 4)) % n

    def unpack(self, fmt: str, size: int) -> tuple:
        self.align(size)
        s = struct.Struct(self.end + fmt)
        out = s.unpack_from(self.data, self.pos)
        self.pos += s.size
        return out

    def u32(self) -> int:
        return self.unpack("I", 4)[0]

    def string(self) -> str:
        n = self.u32()
        if n == 0 or self.pos + n > len(self.data):
            raise CodecError("bad string length")
        text = bytes(self.data[self.pos:self.pos + n - 1]).decode()
        self.pos += n
        return text

    def byte(self) -> int:
        b = self.data[self.pos]
        self.pos += 1
        return b

    def time(self) -> int:
        sec, nsec = self.unpack("iI", 4)
        return sec * NS_PER_S + nsec

    def doubles(self) -> np.ndarray:
        n = self.u32()
        if n:
            self.align(8)
        out = np.frombuffer(self.data, dtype=self.end + "f8", count=n, offset=self.pos)
        self.pos += 8 * n
        return out.astype(np.float64)


def _read_joint_state(i: _In):
    t = i.time()
    frame = i.string()
    names = tuple(i.string() for _ in range(i.u32()))
    return t, Named(names, i.doubles(), i.doubles(), i.doubles(), frame)


def _read_joy(i: _In):
    t = i.time()
    i.string()
    n = i.u32()
    axes = i.unpack(f"{n}f", 4) if n else ()
    n = i.u32()
    buttons = i.unpack(f"{n}i", 4) if n else ()
    return t, Axes(tuple(float(a) for a in axes), tuple(buttons))


def _read_diagnostics(i: _In):
    t = i.time()
    i.string()
    statuses = []
    for _ in range(i.u32()):
        level = i.byte()
        name, message, hardware = i.string(), i.string(), i.string()
        values = {}
        for _ in range(i.u32()):
            key = i.string()
            values[key] = i.string()
        statuses.append(Status(name, values, level, message, hardware))
    return t, statuses[0] if statuses else Status("")


def _read_feedback_item(i: _In) -> tuple[int, int, float]:
    kind, ident = i.byte(), i.byte()
    return kind, ident, float(i.unpack("f", 4)[0])


def _read_feedback_array(i: _In):
    return None, Feedback(tuple(_read_feedback_item(i) for _ in range(i.u32())))


def _read_feedback(i: _In):
    return None, Feedback((_read_feedback_item(i),))


def _read_clock(i: _In):
    return i.time(), Stamp()


_READERS: dict[str, Callable] = {JOINT_STATE: _read_joint_state, JOY: _read_joy,
                                 DIAGNOSTICS: _read_diagnostics,
                                 FEEDBACK_ARRAY: _read_feedback_array, FEEDBACK: _read_feedback,
                                 CLOCK: _read_clock}


def decode(topic: str, data: bytes):
    """(stamp ns or None, value) of the CDR bytes of a ``topic`` message; CodecError if not."""
    try:
        kind = TYPES[topic]
    except KeyError:
        raise CodecError(f"{topic}: not a topic of the graph") from None
    try:
        return _READERS[kind](_In(bytes(data)))
    except (struct.error, IndexError, UnicodeDecodeError, ValueError) as err:
        if isinstance(err, CodecError):
            raise CodecError(f"{topic}: {err}") from err
        raise CodecError(f"{topic}: not a {kind} message ({err})") from err


def stamp_of(data: bytes) -> int:
    """The stamp (ns) of CDR bytes that begin with a Header or a Time, without decoding."""
    return _In(bytes(data[:12])).time()


def round_trip(topic: str, t_ns: int | None, value):
    """What a consumer of ``topic`` receives for ``value``: decode(encode(value))[1]."""
    return decode(topic, encode(topic, t_ns, value))[1]
