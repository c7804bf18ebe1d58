"""Names for ``bento topic`` and ``bento node``: the CLI's error, topic and node names
(expanded, validated, hidden or not; no graph needed). Message classes:
:func:`bento_control.graph.topics.message_class`."""
from __future__ import annotations

import os
import re
from collections.abc import Sequence


class GraphCliError(Exception):
    """A user-facing failure: printed as one line ``<prog>: <message>``, exit code 1."""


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
