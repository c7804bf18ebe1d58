"""Reading bags: our own, ``rosbags``' (rosbag2 versions 8 and 9) and bare ``.mcap`` files.

``open_bag(path)`` takes a bag directory (with or without ``metadata.yaml``) or an
``.mcap`` file and gives a :class:`Bag`: its files, topics (type, count, serialisation
format, offered QoS), start/end/duration in ns, the bag's custom data, and its messages in
log-time order. zstd, lz4 and uncompressed chunks are read.
"""
from __future__ import annotations

import heapq
import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from mcap.exceptions import McapError
from mcap.reader import make_reader

from bento_control.bag import qos
from bento_control.bag.errors import BagError
from bento_control.bag.files import split_files


@dataclass
class TopicInfo:
    name: str
    type: str
    count: int
    serialization_format: str
    offered_qos: list[dict[str, Any]] = field(default_factory=list)


@dataclass
class Bag:
    path: Path  #: the directory (or the file, for a bare .mcap)
    files: list[Path]
    topics: dict[str, TopicInfo]
    start_ns: int
    end_ns: int
    message_count: int
    custom_data: dict[str, str]
    ros_distro: str = ""
    storage_id: str = "mcap"

    @property
    def duration_ns(self) -> int:
        return max(0, self.end_ns - self.start_ns)

    @property
    def size_bytes(self) -> int:
        return sum(f.stat().st_size for f in self.files)

    def messages(self, topics: Sequence[str] | None = None,
                 log_time_order: bool = True) -> Iterator[tuple[str, bytes, int, int]]:
        """(topic, CDR bytes, log_time ns, publish_time ns) in log-time order over every file
        of the bag (or, with ``log_time_order`` False, in the order they were written)."""
        wanted = list(topics) if topics else None

        def one(path: Path):
            try:
                with open(path, "rb") as fh:
                    for _, channel, message in make_reader(fh).iter_messages(
                            topics=wanted, log_time_order=log_time_order):
                        yield channel.topic, message.data, message.log_time, message.publish_time
            except (McapError, OSError, ValueError) as err:
                raise BagError(f"{path}: cannot read messages: {err}") from err
        yield from _merged([one(f) for f in self.files], 2, log_time_order)

    def decoded(self, topics: Sequence[str]) -> Iterator[tuple[str, Any, int]]:
        """(topic, decoded message, log_time ns) in log-time order over every file, decoded
        from the bag's own ``ros2msg`` schemas (mcap-ros2-support; no ROS installation needed)."""
        from mcap_ros2.decoder import DecoderFactory

        def one(path: Path):
            try:
                with open(path, "rb") as fh:
                    reader = make_reader(fh, decoder_factories=[DecoderFactory()])
                    for _, channel, message, msg in reader.iter_decoded_messages(
                            topics=list(topics), log_time_order=True):
                        yield channel.topic, msg, message.log_time
            except (McapError, OSError, ValueError) as err:
                raise BagError(f"{path}: cannot decode messages: {err}") from err
        yield from _merged([one(f) for f in self.files], 2, True)


def _merged(streams: list[Iterator[tuple]], time_index: int, by_time: bool) -> Iterator[tuple]:
    """One stream of the files' messages: merged by log time (a restarted recorder's file
    can begin with messages older than the previous file's last), or one file after another."""
    if len(streams) == 1 or not by_time:
        for s in streams:
            yield from s
        return
    yield from heapq.merge(*streams, key=lambda m: m[time_index])


def _mcap_files(path: Path) -> list[Path]:
    if path.is_file():
        return [path]
    meta = path / "metadata.yaml"
    if meta.is_file():
        info = _load_yaml(meta).get("rosbag2_bagfile_information", {})
        names = info.get("relative_file_paths") or []
        files = [path / n for n in names]
        # unless a restarted recorder has added a file since metadata.yaml was written
        if files and all(f.is_file() for f in files) and set(split_files(path)) <= set(files):
            return files
    files = split_files(path) or sorted(path.glob("*.mcap"))
    if not files:
        raise BagError(f"{path}: no .mcap file in the bag")
    return files


def _load_yaml(path: Path) -> dict[str, Any]:
    try:
        return yaml.safe_load(path.read_text()) or {}
    except (OSError, yaml.YAMLError) as err:
        raise BagError(f"{path}: unreadable metadata: {err}") from err


def open_bag(path: str | os.PathLike) -> Bag:
    """Summarise a bag directory or .mcap file (from the MCAP summaries; no full scan)."""
    path = Path(path)
    if not path.exists():
        raise BagError(f"{path}: no such bag")
    files = _mcap_files(path)
    topics: dict[str, TopicInfo] = {}
    start, end, count, custom, distro = None, None, 0, {}, ""
    for f in files:
        try:
            with open(f, "rb") as fh:
                reader = make_reader(fh)
                summary = reader.get_summary()
                if summary is None:
                    raise BagError(f"{f}: no summary (a recorder that was killed?): "
                                   f"try `bento bag recover {path}`")
                stats = summary.statistics
                for cid, ch in summary.channels.items():
                    schema = summary.schemas.get(ch.schema_id)
                    t = topics.setdefault(ch.topic, TopicInfo(
                        ch.topic, schema.name if schema else "", 0, ch.message_encoding,
                        qos.load(ch.metadata.get("offered_qos_profiles", "") or [])))
                    t.count += stats.channel_message_counts.get(cid, 0) if stats else 0
                if stats and stats.message_count:
                    start = stats.message_start_time if start is None else min(start, stats.message_start_time)
                    end = stats.message_end_time if end is None else max(end, stats.message_end_time)
                    count += stats.message_count
                for record in reader.iter_metadata():
                    if record.name == "rosbag2":
                        meta = yaml.safe_load(record.metadata.get("serialized_metadata", "")) or {}
                        custom.update(meta.get("custom_data") or {})
                        distro = meta.get("ros_distro", distro) or distro
        except (McapError, OSError, ValueError, yaml.YAMLError) as err:
            raise BagError(f"{f}: not a readable MCAP file ({err}); if its writer was killed, "
                           f"`bento bag recover {path}` saves what it wrote") from err
    meta_path = path / "metadata.yaml" if path.is_dir() else None
    if meta_path and meta_path.is_file():
        info = _load_yaml(meta_path).get("rosbag2_bagfile_information", {})
        custom.update(info.get("custom_data") or {})
        distro = info.get("ros_distro", distro) or distro
    return Bag(path, files, topics, start or 0, end or 0, count,
               {str(k): str(v) for k, v in custom.items()}, distro)
