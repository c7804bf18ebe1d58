"""``bento bag recover``: rescue what a killed writer left.

The damaged ``.mcap`` is read front to back without seeking (no summary, no index, no
time-order buffering): every complete record — and every complete chunk's messages — is
kept, up to the first truncated or corrupt one (a chunk whose CRC does not match, a
channel whose QoS metadata does not parse). Reading stops at the end of the data section:
the summary after it only repeats what the data section holds. The file is then rewritten
as a valid bag (schemas, channels with their metadata, messages, summary,
``metadata.yaml``); the damaged original is kept beside it as ``<name>.mcap.damaged``. A
file that does not even start with the MCAP magic is left alone (:class:`BagError`).
"""
from __future__ import annotations

import os
import shutil
from pathlib import Path

from mcap.records import Channel, DataEnd, Message, Metadata, Schema
from mcap.stream_reader import MAGIC_SIZE, StreamReader

from bento_control.bag import qos
from bento_control.bag.errors import DAMAGED, BagError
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
    offered: dict[int, list] = {}  # channel id -> its QoS profiles
    messages: list[Message] = []
    custom: dict[str, str] = {}
    try:
        with open(src, "rb") as fh:
            _check_magic(fh, src)
            try:
                for record in StreamReader(fh, skip_magic=False, emit_chunks=False,
                                           validate_crcs=True).records:
                    if isinstance(record, Schema):
                        schemas[record.id] = record
                    elif isinstance(record, Channel):
                        offered[record.id] = qos.load(
                            record.metadata.get("offered_qos_profiles", "") or [])
                        channels[record.id] = record
                    elif isinstance(record, Message):
                        messages.append(record)
                    elif isinstance(record, Metadata) and record.name == "bento_session":
                        custom.update(record.metadata)
                    elif isinstance(record, DataEnd):
                        break
            except OSError:
                raise
            except DAMAGED:
                pass  # the end of what was written completely
    except OSError as err:
        raise BagError(f"{src}: cannot read: {err}") from err
    damaged = src.with_name(src.name + ".damaged")
    tmp_dir = bag_dir.with_name(bag_dir.name + ".recovering")
    if tmp_dir.exists():
        shutil.rmtree(tmp_dir)
    custom["recovered_from"] = src.name
    try:
        with BagWriter(tmp_dir, compression=compression, custom_data=custom) as out:
            for cid, ch in channels.items():
                schema = schemas.get(ch.schema_id)
                if schema is None:
                    continue
                out.add_topic(ch.topic, schema.name, offered[cid])
            saved = 0
            for m in messages:
                ch = channels.get(m.channel_id)
                if ch is not None and ch.topic in out.topics:
                    out.write(ch.topic, m.data, m.log_time, m.publish_time)
                    saved += 1
    except BagError:  # e.g. a schema of a type not installed here: no half-written bag left
        shutil.rmtree(tmp_dir, ignore_errors=True)
        raise
    src.replace(damaged)
    (tmp_dir / f"{tmp_dir.name}_0.mcap").replace(src)
    (tmp_dir / "metadata.yaml").replace(bag_dir / "metadata.yaml")
    text = (bag_dir / "metadata.yaml").read_text().replace(f"{tmp_dir.name}_0.mcap", src.name)
    (bag_dir / "metadata.yaml").write_text(text)
    shutil.rmtree(tmp_dir)
    return bag_dir, saved


def _check_magic(fh, src: Path) -> None:
    """:class:`BagError` unless the file starts as an MCAP file does (else nothing in it is
    ours to recover, and it is left as it is)."""
    head = fh.read(MAGIC_SIZE)
    if head != MCAP_MAGIC:
        what = ("empty" if not head else f"{len(head)} bytes" if MCAP_MAGIC.startswith(head)
                else f"not an MCAP file (it starts {head!r})")
        raise BagError(f"{src}: {what}: nothing to recover")
    fh.seek(0)


MCAP_MAGIC = b"\x89MCAP0\r\n"
