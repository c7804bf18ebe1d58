"""The files of a bag directory: ``<name>_0.mcap``, ``<name>_1.mcap``... (a rosbag2 split bag).

A session is one bag directory. Its first file is ``<name>_0.mcap``; a restarted recorder
adds ``<name>_1.mcap`` and so on, and ``metadata.yaml`` lists them all
(``relative_file_paths`` and ``files``), as rosbag2 does for a bag split by size. What each
file holds (its topics and counts, its first and last log time) comes from the file's MCAP
summary: :func:`file_stats`.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.exceptions import McapError
from mcap.reader import make_reader

from bento_control.bag import qos
from bento_control.bag.errors import BagError


def file_name(bag_dir: Path, index: int) -> str:
    """The name of file ``index`` of the bag in ``bag_dir``: ``<dir name>_<index>.mcap``."""
    return f"{Path(bag_dir).name}_{int(index)}.mcap"


def split_files(bag_dir: Path) -> list[Path]:
    """The bag's own ``<name>_<i>.mcap`` files, by index (other .mcap files are not its)."""
    pattern = re.compile(rf"^{re.escape(Path(bag_dir).name)}_(\d+)\.mcap$")
    found = [(int(m.group(1)), p) for p in Path(bag_dir).glob("*.mcap")
             if (m := pattern.match(p.name))]
    return [p for _, p in sorted(found)]


@dataclass
class FileStats:
    """What one file of a bag holds (from its summary); times in ns."""

    path: Path
    start_ns: int | None = None
    end_ns: int | None = None
    count: int = 0
    #: topic -> {"type", "qos" (rosbag2 v9 dicts), "count"}
    topics: dict[str, dict[str, Any]] = field(default_factory=dict)
    custom_data: dict[str, str] = field(default_factory=dict)


def file_stats(path: Path) -> FileStats:
    """The summary of one complete (closed or recovered) MCAP file; BagError if it has none."""
    out = FileStats(Path(path))
    try:
        with open(path, "rb") as fh:
            reader = make_reader(fh)
            summary = reader.get_summary()
            if summary is None:
                raise BagError(f"{path}: no summary (a recorder that was killed?)")
            stats = summary.statistics
            for cid, ch in summary.channels.items():
                schema = summary.schemas.get(ch.schema_id)
                t = out.topics.setdefault(ch.topic, {
                    "type": schema.name if schema else "", "count": 0,
                    "qos": qos.load(ch.metadata.get("offered_qos_profiles", "") or [])})
                t["count"] += stats.channel_message_counts.get(cid, 0) if stats else 0
            if stats and stats.message_count:
                out.start_ns, out.end_ns = stats.message_start_time, stats.message_end_time
                out.count = stats.message_count
            for record in reader.iter_metadata():
                if record.name == "bento_session":
                    out.custom_data.update(record.metadata)
    except (McapError, OSError, ValueError, KeyError) as err:
        raise BagError(f"{path}: not a readable MCAP file: {err}") from err
    return out
