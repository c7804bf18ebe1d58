"""Why an input is bad (ROS-free): the graph's error taxonomy, one kind per rule
(docs/topics.md, "Bad input"), raised by the codec (:mod:`bento_control.graph.codec`) and the
topics' rules (:mod:`bento_control.graph.validate`).
"""
from __future__ import annotations

#: Why an input is bad (:attr:`InputError.kind`): short, machine-readable. The value's kinds
#: (:mod:`bento_control.graph.validate`):
UNDECODABLE, EMPTY, WRONG_LENGTH = "undecodable", "empty", "wrong length"
UNKNOWN_JOINT, REPEATED_JOINT, JOINT_ORDER = "unknown joint", "repeated joint", "joint order"
NON_FINITE, OUT_OF_RANGE, MALFORMED = "non-finite", "out of range", "malformed"
#: ... and the stamp's, in real time (a node's clock, its maximum input age)
FUTURE_STAMP, OLD_STAMP, OUT_OF_ORDER = "future stamp", "old stamp", "out of order"
KINDS = (UNDECODABLE, EMPTY, WRONG_LENGTH, UNKNOWN_JOINT, REPEATED_JOINT, JOINT_ORDER,
         NON_FINITE, OUT_OF_RANGE, MALFORMED, FUTURE_STAMP, OLD_STAMP, OUT_OF_ORDER)


class InputError(ValueError):
    """An input its consumer must not use; :attr:`kind` (one of :data:`KINDS`) says why."""

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind


class CodecError(InputError):
    """Bytes that are not the topic's message (or a value that does not fit it)."""

    def __init__(self, message: str, kind: str = UNDECODABLE) -> None:
        super().__init__(kind, message)


class UnknownType(ValueError):
    """A message type name that is not ``pkg/msg/Type`` (or ``pkg/Type``) of an installed
    message package."""
