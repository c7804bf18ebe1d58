"""``bento bag recover``: rescue what a killed writer left.

The damaged ``.mcap`` is read front to back without seeking (no summary, no index, no
time-order buffering): every complete record — and every complete chunk's messages — is
kept, up to the first truncated or corrupt one. The file is then rewritten as a valid bag
(schemas, channels with their metadata, messages, summary, ``metadata.yaml``); the damaged
original is kept beside it as ``<name>.mcap.damaged``.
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
from bento_control.bag.writer import BagWriter


def recover(path: str | os.PathLike, compression: str = "zstd") -> tuple[Path, int]:
    """Recover a bag directory (or its .mcap); returns (bag directory, messages saved)."""
    path = Path(path)
    bag_dir = path.parent if path.is_file() else path
    files = [path] if path.is_file() else sorted(bag_dir.glob("*.mcap"))
    if not files:
        raise BagError(f"{path}: no .mcap file to recover")
    src = files[0]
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
    damaged = src.with_name(src.name + ".damaged")
    tmp_dir = bag_dir.with_name(bag_dir.name + ".recovering")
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
    src.replace(damaged)
    (tmp_dir / f"{tmp_dir.name}_0.mcap").replace(src)
    (tmp_dir / "metadata.yaml").replace(bag_dir / "metadata.yaml")
    text = (bag_dir / "metadata.yaml").read_text().replace(f"{tmp_dir.name}_0.mcap", src.name)
    (bag_dir / "metadata.yaml").write_text(text)
    shutil.rmtree(tmp_dir)
    return bag_dir, saved
