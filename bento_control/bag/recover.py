"""``bento bag recover``: rescue what a killed writer left.

Every file of the bag without a summary (its writer was killed) is read front to back
without seeking (no summary, no index, no time-order buffering): every complete record —
and every complete chunk's messages — is kept, up to the first truncated or corrupt one.
The file is then rewritten as a valid MCAP file (schemas, channels with their metadata,
messages, summary); the damaged original is kept beside it as ``<name>.mcap.damaged``.
Files that are complete are left as they are. Then ``metadata.yaml`` is written for every
file of the bag (:mod:`.files`), so a split bag (a restarted recorder) is one bag again.
"""
from __future__ import annotations

import os
import shutil
import struct
from pathlib import Path

import zstandard
from mcap.exceptions import McapError
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from bento_control.bag import qos
from bento_control.bag.errors import BagError
from bento_control.bag.files import FileStats, file_stats, split_files
from bento_control.bag.writer import BagWriter, bag_metadata, write_metadata_yaml


def damaged(path: Path) -> bool:
    """Whether an .mcap file lacks its summary (its writer did not close it)."""
    try:
        file_stats(path)
    except BagError:
        return True
    return False


def recover_file(src: Path, compression: str = "zstd") -> tuple[int, dict[str, str]]:
    """Rewrite the damaged file ``src`` from its complete records, in place (the original
    kept as ``.damaged``); returns (messages saved, the session data written at its start,
    with ``recovered_from``)."""
    src = Path(src)
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    messages: list[Message] = []
    custom: dict[str, str] = {}
    try:
        with open(src, "rb") as fh:
            try:
                for record in StreamReader(fh, skip_magic=False, emit_chunks=False).records:
                    if isinstance(record, Schema):
                        schemas[record.id] = record
                    elif isinstance(record, Channel):
                        channels[record.id] = record
                    elif isinstance(record, Message):
                        messages.append(record)
                    elif isinstance(record, Metadata) and record.name == "bento_session":
                        custom.update(record.metadata)
            except (McapError, EOFError, ValueError, KeyError, RuntimeError, struct.error,
                    zstandard.ZstdError):
                pass  # the end of what was written completely
    except OSError as err:
        raise BagError(f"{src}: cannot read: {err}") from err
    tmp_dir = src.parent.with_name(src.parent.name + ".recovering")
    if tmp_dir.exists():
        shutil.rmtree(tmp_dir)
    custom["recovered_from"] = src.name
    with BagWriter(tmp_dir, compression=compression, custom_data=custom) as out:
        for cid, ch in channels.items():
            schema = schemas.get(ch.schema_id)
            if schema is None:
                continue
            out.add_topic(ch.topic, schema.name,
                          qos.load(ch.metadata.get("offered_qos_profiles", "") or []))
        saved = 0
        for m in messages:
            ch = channels.get(m.channel_id)
            if ch is not None and ch.topic in out.topics:
                out.write(ch.topic, m.data, m.log_time, m.publish_time)
                saved += 1
    src.replace(src.with_name(src.name + ".damaged"))
    (tmp_dir / f"{tmp_dir.name}_0.mcap").replace(src)
    shutil.rmtree(tmp_dir)
    return saved, custom


def recover_files(bag_dir: Path, compression: str = "zstd") -> tuple[list[FileStats], int,
                                                                       dict[str, str]]:
    """Recover every damaged file of a bag directory; returns (every file's stats, messages
    saved from damaged files, the session data of the first file)."""
    files = split_files(bag_dir) or sorted(Path(bag_dir).glob("*.mcap"))
    if not files:
        raise BagError(f"{bag_dir}: no .mcap file to recover")
    saved, rescued = 0, []
    for f in files:
        if damaged(f):
            saved += recover_file(f, compression)[0]
            rescued.append(f.name)
    stats = [file_stats(f) for f in files]
    custom = dict(stats[0].custom_data)
    if rescued:
        custom["recovered_from"] = ",".join(rescued)
    return stats, saved, custom


def recover(path: str | os.PathLike, compression: str = "zstd") -> tuple[Path, int]:
    """Recover a bag directory (or its .mcap); returns (bag directory, messages saved)."""
    path = Path(path)
    if not path.exists():
        raise BagError(f"{path}: no such bag")
    bag_dir = path.parent if path.is_file() else path
    if path.is_file():
        saved, custom = recover_file(path, compression) if damaged(path) else (0, {})
        stats = [file_stats(path)]
    else:
        stats, saved, custom = recover_files(bag_dir, compression)
    write_metadata_yaml(bag_dir, bag_metadata(stats, custom))
    return bag_dir, saved
