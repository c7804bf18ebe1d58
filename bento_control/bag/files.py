"""The files of a bag directory: ``<name>_0.mcap``, ``<name>_1.mcap``... (a rosbag2 split bag).

A session is one bag directory. Its first file is ``<name>_0.mcap``; a restarted recorder
adds ``<name>_1.mcap`` and so on, and ``metadata.yaml`` lists them all
(``relative_file_paths`` and ``files``), as rosbag2 does for a bag split by size. What each
file holds (its topics and counts, its first and last log time) comes from the file's MCAP
summary: :func:`file_stats`.
"""
from __future__ import annotations

import io
import re
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.reader import make_reader

from bento_control.bag import qos
from bento_control.bag.errors import DAMAGED, BagError, damage

#: the end of a damaged file's error: what may save its intact part
RECOVER_HINT = " (the file is damaged: `bento bag recover` saves the messages before the damage)"


def check_summary(fh, path: Path) -> None:
    """:class:`BagError` if the file's summary section (channels, schemas, statistics, chunk
    indexes) does not match the footer's CRC: the seeking reader trusts it unchecked."""
    fh.seek(0, io.SEEK_END)
    size = fh.tell()
    if size < 8 + FOOTER_SIZE + 8:
        raise BagError(f"{path}: {size} bytes, too short for an MCAP file{RECOVER_HINT}")
    fh.seek(size - 8 - FOOTER_SIZE)
    opcode, _, summary_start, _, crc = struct.unpack("<BQQQI", fh.read(FOOTER_SIZE))
    if opcode != FOOTER_OPCODE or crc == 0 or summary_start == 0:
        return  # no footer (the reader says so), or no summary or no CRC to check
    if not 8 <= summary_start <= size - 8 - FOOTER_SIZE:
        raise BagError(f"{path}: the footer points outside the file{RECOVER_HINT}")
    fh.seek(summary_start)
    data = fh.read(size - 8 - 4 - summary_start)  # up to the footer's summary CRC
    if zlib.crc32(data) != crc:
        raise BagError(f"{path}: the summary section is damaged (CRC mismatch){RECOVER_HINT}")
    fh.seek(0)


FOOTER_OPCODE, FOOTER_SIZE = 0x02, 1 + 8 + 8 + 8 + 4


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
            check_summary(fh, Path(path))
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
    except DAMAGED as err:
        raise BagError(f"{path}: not a readable MCAP file: {damage(err)}{RECOVER_HINT}") from err
    return out
