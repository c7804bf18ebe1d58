"""Message definitions from the installed interface files (``share/<pkg>/msg/<T>.msg``/``.json``).

``schema_text`` builds the ``ros2msg`` text rosbag2 stores in MCAP schemas: the type's own
``.msg`` file, then for every type it depends on (depth first, each once) a line of 80
``=``, a ``MSG: pkg/Type`` line and that type's ``.msg`` text. ``type_hash`` is the RIHS01
hash from the ``.json`` type description rosidl generated next to it.
"""
from __future__ import annotations

import json
import re
import sys
from functools import lru_cache
from pathlib import Path

from bento_control.bag.errors import BagError

PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
              "int32", "uint32", "int64", "uint64", "string", "wstring"}
SEPARATOR = "=" * 80


def share_roots() -> list[Path]:
    """Where interface packages are installed (this interpreter's prefix first)."""
    roots = [Path(sys.prefix) / "share"]
    return [r for r in roots if r.is_dir()]


def split_type(type_name: str) -> tuple[str, str]:
    """'sensor_msgs/msg/JointState' or 'sensor_msgs/JointState' -> ('sensor_msgs', 'JointState')."""
    parts = type_name.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise BagError(f"{type_name!r}: not a message type name (pkg/msg/Type)")


def _file(type_name: str, suffix: str) -> Path:
    pkg, name = split_type(type_name)
    for root in share_roots():
        path = root / pkg / "msg" / f"{name}{suffix}"
        if path.is_file():
            return path
    raise BagError(f"{type_name}: no {name}{suffix} installed under share/{pkg}/msg")


@lru_cache(maxsize=None)
def msg_text(type_name: str) -> str:
    """The installed .msg text of a type."""
    return _file(type_name, ".msg").read_text()


def dependencies(type_name: str, text: str) -> list[str]:
    """Complex field types of a .msg text, as 'pkg/Type', in order of appearance."""
    pkg, _ = split_type(type_name)
    out: list[str] = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        field_type = re.split(r"\s+", line, maxsplit=1)[0]
        base = re.sub(r"\[.*\]$", "", field_type)
        base = re.sub(r"<=\d+$", "", base)
        if base in PRIMITIVES:  # constants ("type NAME=value") are always primitive
            continue
        dep = base if "/" in base else f"{pkg}/{base}"
        if dep.count("/") == 2:
            dep = "/".join(split_type(dep))
        if dep not in out:
            out.append(dep)
    return out


@lru_cache(maxsize=None)
def schema_text(type_name: str) -> str:
    """The full ros2msg schema text: the type's .msg and every dependency's, depth first."""
    pkg, name = split_type(type_name)
    seen: list[str] = []

    def visit(t: str) -> None:
        for dep in dependencies(t, msg_text(t)):
            if dep not in seen:
                seen.append(dep)
                visit(dep)
    visit(f"{pkg}/{name}")
    text = msg_text(f"{pkg}/{name}")
    for dep in seen:
        text += f"\n{SEPARATOR}\nMSG: {dep}\n{msg_text(dep)}"
    return text


@lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    """The RIHS01 type hash of a message type, from its installed .json description."""
    path = _file(type_name, ".json")
    pkg, name = split_type(type_name)
    try:
        hashes = json.loads(path.read_text())["type_hashes"]
        full = f"{pkg}/msg/{name}"
        return next(h["hash_string"] for h in hashes if h["type_name"] == full)
    except (ValueError, KeyError, StopIteration) as err:
        raise BagError(f"{path}: no type hash for {type_name}") from err


def starts_with_stamp(type_name: str) -> bool:
    """Whether the type's first field is a std_msgs/Header or a builtin_interfaces/Time (its
    CDR bytes then begin with a stamp: :func:`bento_control.graph.codec.cdr_stamp_ns`)."""
    for line in msg_text(type_name).splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            return line.split()[0] in ("std_msgs/Header", "Header", "builtin_interfaces/Time")
    return False
