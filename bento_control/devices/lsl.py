"""EMG from a Lab Streaming Layer stream (ROS-free): resolve, pull, process, reconnect.

Importing this module points liblsl at ``config/lsl_api.cfg`` (``LSLAPICFG``) unless the
environment already names a configuration, so stream discovery stays on this host
(``ResolveScope = machine``, ``KnownPeers = {127.0.0.1}``, IPv6 off).
"""
from __future__ import annotations

import os
import time

import numpy as np

from bento_control.core.emg import EmgProcessor
from bento_control.paths import share_dir

os.environ.setdefault("LSLAPICFG", str(share_dir() / "config" / "lsl_api.cfg"))
import pylsl  # noqa: E402  (after LSLAPICFG: liblsl reads it once)
from pylsl.util import LostError  # noqa: E402


class StreamLost(RuntimeError):
    """The LSL stream is gone (or was never found)."""


class LslEmgSource:
    """An inlet on the first stream matching ``name`` (or ``stream_type``), through EMG processing.

    Args:
        processor: EMG processing of the (flexor, extensor, switch) channels.
        name: stream name to resolve (preferred); else ``stream_type`` (e.g. 'EMG').
        channel_map: indices of the flexor, extensor and switch channels in the stream.
        resolve_timeout: s to look for the stream on each (re)connect attempt.
        stale_after: s without samples after which the stream counts as lost (before
            liblsl notices, which can take longer): command 0 and reconnect.
    """

    def __init__(self, processor: EmgProcessor, name: str = "", stream_type: str = "EMG",
                 channel_map=(0, 1, 2), resolve_timeout: float = 1.0,
                 stale_after: float = 0.25) -> None:
        if len(channel_map) != 3:
            raise ValueError(f"LslEmgSource: channel_map needs 3 indices, got {channel_map}")
        self.processor, self.name, self.stream_type = processor, name, stream_type
        self.channel_map = list(channel_map)
        self.resolve_timeout, self.stale_after = resolve_timeout, stale_after
        self.inlet: pylsl.StreamInlet | None = None
        self._last, self._last_data = (0.0, np.zeros(2)), -float("inf")

    @property
    def query(self) -> str:
        return f"name={self.name!r}" if self.name else f"type={self.stream_type!r}"

    def connect(self) -> None:
        """Resolve and open the stream; StreamLost if it is not found within the timeout."""
        prop, value = ("name", self.name) if self.name else ("type", self.stream_type)
        found = pylsl.resolve_byprop(prop, value, timeout=self.resolve_timeout)
        if not found:
            raise StreamLost(f"no LSL stream with {self.query}")
        info = found[0]
        if max(self.channel_map) >= info.channel_count():
            raise StreamLost(f"LSL stream {info.name()!r} has {info.channel_count()} channels; "
                             f"channel_map {self.channel_map} needs more")
        rate = self.processor.s.rate
        if info.nominal_srate() > 0 and abs(info.nominal_srate() - rate) > 0.01 * rate:
            raise StreamLost(f"LSL stream {info.name()!r} runs at {info.nominal_srate():g} Hz "
                             f"but emg.rate is {rate:g} Hz (windows would be wrong)")
        self.inlet = pylsl.StreamInlet(info, max_buflen=2, recover=False)
        self.inlet.open_stream(timeout=self.resolve_timeout)
        self._last_data = time.monotonic()

    def poll(self) -> tuple[float, bool, np.ndarray]:
        """Process everything received; (proportional, switch pressed, motion envelopes)."""
        if self.inlet is None:
            self.connect()
        try:
            samples, _ = self.inlet.pull_chunk(timeout=0.0)
        except LostError as err:
            self.inlet = None
            raise StreamLost(f"LSL stream with {self.query} lost") from err
        now = time.monotonic()
        if not samples:
            if now - self._last_data > self.stale_after:  # a gap in the data: lost
                self.close()
                raise StreamLost(f"no samples from the LSL stream with {self.query} "
                                 f"for {self.stale_after} s")
            return self._last[0], False, self._last[1]
        chunk = np.asarray(samples, dtype=float)[:, self.channel_map]
        p, pressed, env = self.processor.update(chunk)
        self._last, self._last_data = (p, env), now
        return p, pressed, env

    def close(self) -> None:
        if self.inlet is not None:
            self.inlet.close_stream()
            self.inlet = None
