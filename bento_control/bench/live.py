"""The live view's cost and latency, for ``bento bench graph --live`` (prints nothing itself).

:class:`Watcher` is a viewer: a thread that waits for a session under a bag directory to
announce its live view, connects (:class:`bento_control.live.client.LiveClient`), subscribes
to every channel and reads everything until the session ends. In a real-time session the
joint states' latency is the client's receipt (``time.time_ns()``) minus the message's
header stamp (the arm's wall clock at the step): joint state -> WebSocket frame, on this host,
in the steady state: the first ``warm_up_s`` of joint states are left out (the first few
arrive up to ~0.1 s late, while the subscriptions of a starting graph are still being
matched: one reliable heartbeat period).
"""
from __future__ import annotations

import threading
import time
from pathlib import Path

from bento_control.graph import topics
from bento_control.graph.codec import cdr_stamp_ns
from bento_control.live.client import LiveClient, LiveClientError, announced_url
from bento_control.ros.pauses import p50_p99_max
from bento_control.units import NS_PER_S


class Watcher:
    """A viewer of the session that will run under ``bag_dir``; ``with`` starts and joins it."""

    def __init__(self, bag_dir: Path, timeout_s: float = 120.0, warm_up_s: float = 1.0) -> None:
        self.bag_dir, self.timeout_s = Path(bag_dir), timeout_s
        self.warm_up_ns = int(warm_up_s * NS_PER_S)
        self.frames = 0
        self.latencies_ns: list[int] = []
        self.error: str | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="live-watcher", daemon=True)

    def _run(self) -> None:
        deadline = time.monotonic() + self.timeout_s
        while (url := announced_url(self.bag_dir)) is None:
            if self._stop.wait(0.05) or time.monotonic() > deadline:
                self.error = "the session never announced its live view"
                return
        try:
            with LiveClient(url) as client:
                client.wait_channels([topics.JOINT_STATES], self.timeout_s)
                client.subscribe(list(client.channels))
                first = None
                for f in client.frames(idle_timeout_s=30.0):
                    self.frames += 1
                    if f.topic == topics.JOINT_STATES:
                        stamp = cdr_stamp_ns(f.payload)
                        first = stamp if first is None else first
                        if stamp - first >= self.warm_up_ns:
                            self.latencies_ns.append(f.received_ns - stamp)
        except LiveClientError as err:
            self.error = str(err)

    def latency_ms(self) -> tuple[float, float] | tuple[None, None]:
        """p50 and p99 of the joint states' latency (ms; nearest rank, as every latency the
        project reports: ``ros.pauses.p50_p99_max``), None without any."""
        if not self.latencies_ns:
            return None, None
        p50, p99, _ = p50_p99_max(self.latencies_ns)
        return round(p50, 3), round(p99, 3)

    def __enter__(self) -> Watcher:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join(timeout=60.0)
