"""The live view: a Foxglove WebSocket server relaying a session as it runs (ROS-free).

:class:`LiveServer` serves, with ``foxglove-sdk``'s server (``foxglove.start_server``):

- every recorded topic as the CDR bytes it was received with, under its ``ros2msg`` schema
  (``schema_of(type)``: the recorder gives the text the bags carry,
  :func:`bento_control.bag.msgdef.schema_text`): no message is decoded or re-encoded to be
  relayed;
- ``/robot_description`` (``std_msgs/msg/String``): the arm's URDF, sent to each client that
  subscribes;
- ``/bento/live/transforms`` (``foxglove.FrameTransforms``): the arm's joint frames from the
  latest joint state (:mod:`bento_control.live.kinematics`), with the URDF the 3D arm;
- ``/bento/live/switching`` (JSON): the switching state as values and a line of text
  (:mod:`bento_control.live.view`), and ``/bento/live/switches`` (JSON): one marker per switch.

The derived channels are computed at most ``rate_hz`` times a wall second from the latest
messages (a 15x-real-time session is drawn at the viewer's pace, not decoded step by step),
and only while a client subscribes. A client that does not keep up loses its oldest data
messages (``backlog`` per client), never stalls the caller. The server is read-only: it
advertises no client-publish capability, so a viewer cannot publish into the graph. Bound to
127.0.0.1 unless told otherwise.
"""
from __future__ import annotations

import struct
import time
from collections.abc import Callable

import foxglove
from foxglove.channels import FrameTransformsChannel
from foxglove.messages import FrameTransform, FrameTransforms, Quaternion, Timestamp, Vector3
from foxglove.websocket import ServerListener

from bento_control.graph.nodes import LIVE_HOST, LIVE_PORT
from bento_control.live.kinematics import ARM_URDF, Kinematics
from bento_control.live.view import SUMMARY_SCHEMA, SWITCH_SCHEMA, SwitchingView
from bento_control.units import NS_PER_S

DESCRIPTION_TOPIC = "/robot_description"
TRANSFORMS_TOPIC = "/bento/live/transforms"
SWITCHING_TOPIC = "/bento/live/switching"
SWITCHES_TOPIC = "/bento/live/switches"
#: the channels the live view adds to the graph's topics
DERIVED_TOPICS = (DESCRIPTION_TOPIC, TRANSFORMS_TOPIC, SWITCHING_TOPIC, SWITCHES_TOPIC)
STRING = "std_msgs/msg/String"


class LiveError(RuntimeError):
    """The live view cannot start (one line: the address and why)."""


def string_cdr(text: str) -> bytes:
    """CDR (little endian) of a ``std_msgs/msg/String``."""
    raw = text.encode()
    return b"\x00\x01\x00\x00" + struct.pack("<I", len(raw) + 1) + raw + b"\x00"


def _timestamp(ns: int) -> Timestamp:
    return Timestamp(ns // NS_PER_S, ns % NS_PER_S)


class LiveServer:
    """A Foxglove WebSocket server for one session; :meth:`close` (or ``with``) stops it."""

    def __init__(self, schema_of: Callable[[str], str], host: str = LIVE_HOST,
                 port: int = LIVE_PORT, urdf=ARM_URDF, rate_hz: float = 20.0,
                 backlog: int = 256, name: str = "bento_switching") -> None:
        self.schema_of = schema_of
        self.kinematics = Kinematics(urdf)
        self.view = SwitchingView()
        self.period_s = 1.0 / rate_hz
        self._next = 0.0
        self.channels: dict[str, foxglove.Channel] = {}
        self.description = foxglove.Channel(
            DESCRIPTION_TOPIC, schema=foxglove.Schema(name=STRING, encoding="ros2msg",
                                                      data=schema_of(STRING).encode()),
            message_encoding="cdr")
        self._description_cdr = string_cdr(self.kinematics.text)
        self.transforms = FrameTransformsChannel(TRANSFORMS_TOPIC)
        self.switching = foxglove.Channel(SWITCHING_TOPIC, schema=SUMMARY_SCHEMA)
        self.switches = foxglove.Channel(SWITCHES_TOPIC, schema=SWITCH_SCHEMA)
        self.sent = 0  #: relayed messages (to at least one subscriber)
        try:
            self.server = foxglove.start_server(name=name, host=host, port=port,
                                                server_listener=_Listener(self),
                                                message_backlog_size=backlog)
        except Exception as err:  # the SDK raises its own error types for a taken port
            raise LiveError(f"live view on {host}:{port}: {err}") from err
        self.host, self.port = host, self.server.port

    @property
    def url(self) -> str:
        """The address to open in Foxglove (Open connection → Foxglove WebSocket)."""
        return f"ws://{self.host}:{self.port}"

    def add_topic(self, topic: str, type_name: str) -> None:
        """Advertise ``topic`` (its ``ros2msg`` schema, ``schema_of(type_name)``)."""
        if topic in self.channels:
            return
        schema = foxglove.Schema(name=type_name, encoding="ros2msg",
                                 data=self.schema_of(type_name).encode())
        self.channels[topic] = foxglove.Channel(topic, schema=schema, message_encoding="cdr")

    def relay(self, topic: str, data: bytes, log_ns: int) -> None:
        """Pass one message on as it came (CDR bytes, log time ns); the view reads its own."""
        channel = self.channels.get(topic)
        if channel is not None and channel.has_sinks():
            channel.log(bytes(data), log_time=int(log_ns))
            self.sent += 1
        self.view.read(topic, data)

    def tick(self, now_s: float | None = None) -> None:
        """Send the derived channels when due (``now_s``: monotonic s)."""
        now_s = time.monotonic() if now_s is None else now_s
        for stamp, marker in self.view.take_switches():
            self.switches.log(marker, log_time=stamp)
        if now_s < self._next or not self.view.changed:
            return
        self._next = now_s + self.period_s
        stamp = self.view.joint_stamp_ns
        if stamp is not None and self.transforms.has_sinks():
            ts = _timestamp(stamp)
            self.transforms.log(FrameTransforms(transforms=[
                FrameTransform(timestamp=ts, parent_frame_id=t.parent, child_frame_id=t.child,
                               translation=Vector3(x=t.translation[0], y=t.translation[1],
                                                   z=t.translation[2]),
                               rotation=Quaternion(x=t.rotation[0], y=t.rotation[1],
                                                   z=t.rotation[2], w=t.rotation[3]))
                for t in self.kinematics.transforms(self.view.joint_positions)]), log_time=stamp)
        if self.view.state_ns is not None:
            self.switching.log(self.view.summary(), log_time=self.view.state_ns)

    def send_description(self, stamp_ns: int | None = None) -> None:
        """The URDF, to every subscriber of ``/robot_description``."""
        stamp = self.view.joint_stamp_ns if stamp_ns is None else stamp_ns
        self.description.log(self._description_cdr, log_time=int(stamp or 0))

    def close(self) -> None:
        self.server.stop()

    def __enter__(self) -> LiveServer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class _Listener(ServerListener):
    """Sends the URDF to a client that subscribes to it (it is published only then)."""

    def __init__(self, live: LiveServer) -> None:
        self.live = live

    def on_subscribe(self, client, channel) -> None:
        if channel.topic == DESCRIPTION_TOPIC:
            self.live.send_description()
