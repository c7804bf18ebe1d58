"""A study's marks in a trial's bag (ROS-free): what the console did, and the trial's outcome.

Each mark is a launch event (``/bento/launch/event``, the launcher's own topic) with
``event=study``, ``action`` (:data:`ACTIONS`) and ``t`` (s of trial time); the ``end`` mark
carries the ``outcome``. Written by :mod:`bento_control.study.trials` and
:mod:`bento_control.study.graph_trial`, read by evaluation.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence

ACTIONS = ("start", "pause", "resume", "abort", "estop", "end")


def mark(action: str, t_s: float, **extra: str) -> dict[str, str]:
    """The values of a study event in the bag."""
    if action not in ACTIONS:
        raise ValueError(f"study event: action must be one of {ACTIONS}, got {action!r}")
    return {"event": "study", "action": action, "t": f"{t_s:.3f}", **extra}


def outcome_of(events: Sequence[Mapping[str, str]]) -> str:
    """A trial's outcome from its bag's launch events: ``estopped``, ``aborted``, ``done``
    (an ``end`` mark), or ``unfinished`` (no end: the study was killed)."""
    study = [e for e in events if e.get("event") == "study"]
    actions = [e.get("action") for e in study]
    if "estop" in actions:
        return "estopped"
    if "abort" in actions:
        return "aborted"
    return "done" if "end" in actions else "unfinished"
