"""Messages as YAML and field selection for ``bento topic echo`` (no graph needed)."""
from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import Any

import yaml

from bento_control.graph.topics import is_message
from bento_control.introspect.names import GraphCliError

#: ros2 topic echo's default truncation of strings and sequences.
DEFAULT_TRUNCATE_LENGTH = 128


def message_to_plain(value: Any, truncate_length: int | None = None) -> Any:
    """A message (or field value) as plain dicts, lists and scalars, fields in .msg order.

    Like rosidl_runtime_py's ``message_to_ordereddict``: ``byte`` values become text, numpy
    and ``array.array`` values lists, and strings and sequences longer than
    ``truncate_length`` are cut, with ``'...'`` marking the cut.
    """
    if isinstance(value, (bytes, str)):
        text = value if isinstance(value, str) else "".join(chr(c) for c in value)
        if truncate_length is not None and len(text) > truncate_length:
            return text[:truncate_length] + "..."
        return text
    if isinstance(value, (bool, int, float)):
        return value
    if is_message(value):
        return {name: message_to_plain(getattr(value, name), truncate_length)
                for name in value.get_fields_and_field_types()}
    if not isinstance(value, (list, tuple)) and hasattr(value, "tolist"):
        value = value.tolist()  # numpy array or scalar, array.array
        if not isinstance(value, list):
            return value
    if isinstance(value, (list, tuple)):
        items = [message_to_plain(v, truncate_length) for v in value[:truncate_length]]
        if truncate_length is not None and len(value) > truncate_length:
            items.append("...")
        return items
    raise TypeError(f"cannot show a value of type {type(value).__name__}: {value!r}")


def to_yaml(value: Any) -> str:
    """``value`` (from :func:`message_to_plain`) as block YAML the way ros2 topic echo
    prints it: two-space nesting, ``- item`` sequences, strings quoted only where YAML
    needs it; ends with a newline."""
    text = yaml.safe_dump(value, allow_unicode=True, width=sys.maxsize,
                          default_flow_style=False, sort_keys=False)
    if not isinstance(value, (dict, list)) and text.endswith("\n...\n"):
        text = text[:-4]  # a bare scalar: drop YAML's document-end marker
    return text


def parse_field_path(text: str) -> list[str]:
    """``'a.b'`` -> ``['a', 'b']``; an empty path is an error."""
    parts = [p for p in text.split(".") if p]
    if not parts:
        raise GraphCliError(f"invalid field '{text}': empty field path")
    return parts


def select_field(msg: Any, path: Sequence[str], type_name: str) -> Any:
    """The value at dotted ``path`` inside ``msg`` (of type ``type_name``).

    Raises GraphCliError naming the valid fields where the path goes wrong.
    """
    value, where = msg, type_name
    for i, part in enumerate(path):
        if not is_message(value):
            raise GraphCliError(f"invalid field '{'.'.join(path)}': "
                                f"'{'.'.join(path[:i])}' is a {where}, it has no fields")
        fields = value.get_fields_and_field_types()
        if part not in fields:
            raise GraphCliError(f"invalid field '{'.'.join(path)}': {where} has no field "
                                f"'{part}' (fields: {', '.join(fields) or 'none'})")
        value, where = getattr(value, part), fields[part]
    return value
