"""Names and types for ``bento topic`` and ``bento node``: the CLI's error, topic and node
names (expanded, validated, hidden or not) and message classes (no graph needed)."""
from __future__ import annotations

import importlib
import os
import re
from collections.abc import Sequence
from typing import Any


class GraphCliError(Exception):
    """A user-facing failure: printed as one line ``<prog>: <message>``, exit code 1."""


def is_message(value: Any) -> bool:
    """True for a ROS message instance (or class)."""
    return hasattr(value, "get_fields_and_field_types")


def message_class(type_name: str) -> type:
    """The Python class of ``pkg/msg/Type`` (or ``pkg/Type``), imported as ``pkg.msg.Type``."""
    parts = type_name.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(parts):
        raise GraphCliError(f"unknown message type '{type_name}': expected pkg/msg/Type")
    module_name, class_name = ".".join(parts[:2]), parts[2]
    try:
        cls = getattr(importlib.import_module(module_name), class_name)
    except (ImportError, AttributeError) as err:
        raise GraphCliError(f"unknown message type '{type_name}': cannot import "
                            f"{module_name}.{class_name} ({err})") from None
    if not is_message(cls):
        raise GraphCliError(f"unknown message type '{type_name}': "
                            f"{module_name}.{class_name} is not a message class")
    return cls


def expand_topic(name: str, node_name: str, namespace: str = "/") -> str:
    """``name`` fully qualified and validated (relative names resolve against ``namespace``).

    Raises GraphCliError with rcl's reason, on one line, for a bad name.
    """
    from rclpy.exceptions import NameValidationException
    from rclpy.expand_topic_name import expand_topic_name
    from rclpy.validate_full_topic_name import validate_full_topic_name
    try:
        full = expand_topic_name(name, node_name, namespace)
        validate_full_topic_name(full)
    except NameValidationException as err:
        reason = str(err).splitlines()[0].removeprefix("Invalid topic name: ").rstrip(":")
        raise GraphCliError(f"invalid topic name '{name}': {reason}") from None
    except ValueError as err:  # from rcl's expansion; drop its ", at file.c:NN" suffix
        reason = re.sub(r", at \S+:\d+$", "", str(err).splitlines()[0])
        reason = reason.removeprefix(f"topic name '{name}' is invalid: ")
        raise GraphCliError(f"invalid topic name '{name}': {reason}") from None
    return full


def split_node_name(name: str) -> tuple[str, str]:
    """``'/ns/node'`` (or ``'node'``) -> ``('node', '/ns')``, validated."""
    from rclpy.exceptions import InvalidNamespaceException, InvalidNodeNameException
    from rclpy.validate_namespace import validate_namespace
    from rclpy.validate_node_name import validate_node_name
    full = name if name.startswith("/") else "/" + name
    namespace, _, base = full.rpartition("/")
    namespace = namespace or "/"
    try:
        validate_node_name(base)
        validate_namespace(namespace)
    except (InvalidNodeNameException, InvalidNamespaceException) as err:
        reason = str(err).splitlines()[0].rstrip(":")
        raise GraphCliError(f"invalid node name '{name}': {reason}") from None
    return base, namespace


def full_node_name(name: str, namespace: str) -> str:
    return namespace.rstrip("/") + "/" + name


def cli_node_name() -> str:
    """This process's hidden node name (``_bento_cli_<pid>``, like ros2's ``_ros2cli_<pid>``)."""
    return f"_bento_cli_{os.getpid()}"


def is_hidden_name(name: str) -> bool:
    """A topic, service or node name with a token starting with '_' (ros2 hides those)."""
    return any(token.startswith("_") for token in name.split("/"))


def single_type(topic: str, types: Sequence[str]) -> str:
    if len(types) != 1:
        raise GraphCliError(f"topic '{topic}' has more than one type: {', '.join(types)}")
    return types[0]
