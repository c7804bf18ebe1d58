"""A minimal Foxglove WebSocket client (what the live view's bench and tests connect with).

It speaks the subprotocol ``foxglove-sdk``'s server serves (``foxglove.sdk.v1``): the
server's JSON ``serverInfo`` and ``advertise`` messages, a JSON ``subscribe``, and binary
message-data frames (opcode 1, subscription id u32, log time u64 ns, payload), all little
endian. Foxglove itself (desktop app or browser) is the client a person uses.
"""
from __future__ import annotations

import json
import re
import struct
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA = 0x01
_FRAME = struct.Struct("<BIQ")


class LiveClientError(RuntimeError):
    """The server cannot be reached or did not send what was asked for (one line)."""


def announced_url(bag_dir: str | Path) -> str | None:
    """The live view's address as a session under ``bag_dir`` logged it (``--live-port 0``
    picks a free port), or None while no recorder or live node has announced it."""
    for log in sorted(Path(bag_dir).glob("*.logs/*.log")):
        if log.stem in ("recorder", "live"):
            m = re.search(r"live view at (ws://\S+)", log.read_text(errors="replace"))
            if m:
                return m.group(1)
    return None


@dataclass(frozen=True)
class Frame:
    """One message the server sent: its channel's topic, log time (ns), payload, and when
    this client received it (``time.time_ns()``)."""

    topic: str
    log_ns: int
    payload: bytes
    received_ns: int


class LiveClient:
    """A connection to a live view; ``with`` closes it."""

    def __init__(self, url: str, timeout_s: float = 10.0) -> None:
        self.url = url
        try:
            self.ws = connect(url, subprotocols=[SUBPROTOCOL], open_timeout=timeout_s,
                              max_size=None).__enter__()  # closed by close()
        except (OSError, TimeoutError) as err:
            raise LiveClientError(f"{url}: cannot connect: {err}") from err
        self.subprotocol = self.ws.subprotocol
        self.server_info: dict = {}
        self.channels: dict[str, dict] = {}  #: topic -> its advertisement
        self._subs: dict[int, str] = {}
        self._pending: list[Frame] = []

    def _take(self, raw) -> Frame | None:
        if isinstance(raw, str):
            msg = json.loads(raw)
            if msg.get("op") == "serverInfo":
                self.server_info = msg
            elif msg.get("op") == "advertise":
                self.channels.update({c["topic"]: c for c in msg["channels"]})
            elif msg.get("op") == "unadvertise":
                ids = set(msg["channelIds"])
                self.channels = {t: c for t, c in self.channels.items() if c["id"] not in ids}
            return None
        if len(raw) >= _FRAME.size and raw[0] == MESSAGE_DATA:
            _, sub, log_ns = _FRAME.unpack_from(raw)
            if sub in self._subs:
                return Frame(self._subs[sub], log_ns, bytes(raw[_FRAME.size:]), time.time_ns())
        return None

    def wait_channels(self, topics: Iterable[str], timeout_s: float = 30.0) -> None:
        """Read until every topic is advertised; LiveClientError naming the missing ones."""
        wanted = set(topics)
        deadline = time.monotonic() + timeout_s
        while not wanted <= set(self.channels):
            left = deadline - time.monotonic()
            if left <= 0:
                raise LiveClientError(f"{self.url}: not advertised after {timeout_s:g} s: "
                                      + ", ".join(sorted(wanted - set(self.channels))))
            try:
                frame = self._take(self.ws.recv(timeout=left))
            except TimeoutError:
                continue
            except ConnectionClosed as err:
                raise LiveClientError(f"{self.url}: closed while waiting for channels") from err
            if frame is not None:
                self._pending.append(frame)

    def subscribe(self, topics: Iterable[str]) -> None:
        """Subscribe advertised topics (one subscription each)."""
        subs = []
        for topic in topics:
            sub_id = len(self._subs) + 1
            self._subs[sub_id] = topic
            subs.append({"id": sub_id, "channelId": self.channels[topic]["id"]})
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    def frames(self, idle_timeout_s: float = 10.0) -> Iterator[Frame]:
        """The subscribed messages as they come, until the server closes the connection or
        sends nothing for ``idle_timeout_s``."""
        yield from self._pending
        self._pending = []
        while True:
            try:
                frame = self._take(self.ws.recv(timeout=idle_timeout_s))
            except (TimeoutError, ConnectionClosed):
                return
            if frame is not None:
                yield frame

    def close(self) -> None:
        self.ws.close()

    def __enter__(self) -> LiveClient:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
