"""Study protocol files (``config/studies/*.yaml``): read, validate, order the trials (ROS-free).

A protocol names its methods, how many blocks of them a subject does and in which order
(``semi_random``: the paper's rule — the same sequence in every block, each block starting
at a method drawn at random; ``fixed``; ``random``: a permutation per block), the trial's
task, duration (s) and stop rule (``duration``: ends after ``duration_s``; ``task``: ends
when the task is done — the simulated user's report, or the experimenter's ``d`` key — at
the latest after ``duration_s``), the input it expects, the rest between trials (s), the
instructions shown before each trial, and whether the learners carry over from a
method's previous trial (``carry``) or start fresh (``fresh``). Every field is checked on
load; a bad one is a :class:`ProtocolError` of one line naming the file and the field.

The order is seeded per subject (:func:`subject_seed`: the protocol's ``seed`` and the
subject code), so a subject's order is the same every time the study is run or resumed.
"""
from __future__ import annotations

import hashlib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from bento_control.graph.plan import INPUTS, METHODS, TASKS  # the launcher's choices
from bento_sim import yamlio

ORDERS = ("semi_random", "fixed", "random")
STOPS = ("duration", "task")
LEARNERS = ("fresh", "carry")
#: top-level fields: name -> required
FIELDS = {"study": True, "title": False, "description": False, "task": True, "input": True,
          "methods": True, "blocks": False, "order": False, "seed": False, "duration_s": True,
          "stop": False, "rest_s": False, "learners": False, "instructions": False,
          "practice_s": False}


class ProtocolError(ValueError):
    """A protocol file that cannot be used (one line: the file, the field, what is wrong)."""


@dataclass(frozen=True)
class Trial:
    """One trial of a subject's study, in the order the subject does them."""

    index: int  #: 1-based position in the subject's order
    block: int  #: 1-based block
    method: str
    task: str
    duration_s: float  #: s of trial (the longest, with ``stop: task``)
    stop: str  #: duration | task
    instruction: str

    @property
    def label(self) -> str:
        """Unique within a subject's study: ``t03-b1-adaptive``."""
        return f"t{self.index:02d}-b{self.block}-{self.method}"


@dataclass(frozen=True)
class Protocol:
    """A validated protocol file."""

    path: Path
    sha256: str  #: of the file's bytes
    study: str  #: short name (letters, digits, -, _)
    title: str
    task: str
    input: str  #: what the protocol is run with unless ``--input`` says otherwise
    methods: tuple[str, ...]
    blocks: int
    order: str
    seed: int
    duration_s: float
    stop: str
    rest_s: float
    learners: str
    instructions: Mapping[str, str]  #: "before_study", each method, "rest"
    practice_s: float

    def trials(self, subject: str) -> list[Trial]:
        """The subject's trials in order (seeded by :func:`subject_seed`)."""
        rng = np.random.default_rng(subject_seed(self, subject))
        out: list[Trial] = []
        for block in range(1, self.blocks + 1):
            methods = list(self.methods)
            if self.order == "semi_random":
                start = int(rng.integers(0, len(methods)))
                methods = methods[start:] + methods[:start]
            elif self.order == "random":
                methods = [methods[i] for i in rng.permutation(len(methods))]
            for m in methods:
                out.append(Trial(len(out) + 1, block, m, self.task, self.duration_s, self.stop,
                                 self.instructions.get(m, "")))
        return out


def subject_seed(protocol: Protocol, subject: str) -> int:
    """The seed of a subject's order and simulated sessions: from the protocol's ``seed``
    and the subject code (SHA-256, so it does not depend on Python's hash salt)."""
    digest = hashlib.sha256(f"{protocol.seed}:{subject}".encode()).digest()
    return int.from_bytes(digest[:4], "big")


def load(path: str | Path) -> Protocol:
    """Read and validate a protocol file; :class:`ProtocolError` names the field."""
    path = Path(path)
    try:
        raw = path.read_bytes()
        data = yamlio.safe_load(raw)
    except OSError as err:
        raise ProtocolError(f"{path}: cannot read the protocol: {err.strerror or err}") from err
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" (line {mark.line + 1})" if mark is not None else ""
        raise ProtocolError(f"{path}: not valid YAML{where}: "
                            f"{getattr(err, 'problem', None) or err}") from err
    if not isinstance(data, Mapping):
        raise ProtocolError(f"{path}: a protocol is a mapping of fields "
                            f"({', '.join(FIELDS)})")
    return _validate(path, hashlib.sha256(raw).hexdigest(), data)


def _validate(path: Path, sha: str, d: Mapping[str, Any]) -> Protocol:
    def fail(field: str, text: str) -> ProtocolError:
        return ProtocolError(f"{path}: {field}: {text}")

    unknown = [k for k in d if k not in FIELDS]
    if unknown:
        raise fail(str(unknown[0]), f"unknown field (fields: {', '.join(FIELDS)})")
    missing = [k for k, need in FIELDS.items() if need and k not in d]
    if missing:
        raise fail(missing[0], "missing (a protocol needs " +
                   ", ".join(k for k, need in FIELDS.items() if need) + ")")

    def choice(field: str, options: tuple[str, ...], default: str | None = None) -> str:
        v = d.get(field, default)
        if v not in options:
            raise fail(field, f"must be one of {', '.join(options)}, got {v!r}")
        return v

    def number(field: str, default: float | None, low: float, integer: bool = False) -> float:
        v = d.get(field, default)
        if isinstance(v, bool) or not isinstance(v, int if integer else (int, float)) \
                or not np.isfinite(v) or v < low:
            kind = "an integer" if integer else "a number"
            raise fail(field, f"must be {kind} >= {low:g}, got {v!r}")
        return v

    study = d["study"]
    if not isinstance(study, str) or not study or \
            not all(c.isalnum() or c in "-_" for c in study):
        raise fail("study", f"a short name of letters, digits, - and _, got {study!r}")
    methods = d["methods"]
    if not isinstance(methods, list) or not methods:
        raise fail("methods", f"a non-empty list of {', '.join(METHODS)}")
    for i, m in enumerate(methods):
        if m not in METHODS:
            raise fail(f"methods[{i}]", f"must be one of {', '.join(METHODS)}, got {m!r}")
    if len(set(methods)) != len(methods):
        raise fail("methods", "a method is listed twice (use blocks to repeat them)")
    instructions = d.get("instructions") or {}
    if not isinstance(instructions, Mapping):
        raise fail("instructions", "a mapping of before_study, rest and method -> text")
    for k, v in instructions.items():
        if k not in ("before_study", "rest", *methods):
            raise fail(f"instructions.{k}", "not before_study, rest or one of the methods")
        if not isinstance(v, str):
            raise fail(f"instructions.{k}", f"must be text, got {type(v).__name__}")
    duration = number("duration_s", None, 1.0)
    for field in ("title", "description"):
        if field in d and not isinstance(d[field], str):
            raise fail(field, "must be text")
    return Protocol(path, sha, study, str(d.get("title", study)),
                    choice("task", TASKS), choice("input", INPUTS), tuple(methods),
                    int(number("blocks", 1, 1, integer=True)),
                    choice("order", ORDERS, "semi_random"),
                    int(number("seed", 0, 0, integer=True)), float(duration),
                    choice("stop", STOPS, "duration"), float(number("rest_s", 0.0, 0.0)),
                    choice("learners", LEARNERS, "fresh"),
                    {str(k): v.strip() for k, v in instructions.items()},
                    float(number("practice_s", 0.0, 0.0)))


def shipped() -> list[Path]:
    """The protocols installed with the package (``config/studies/*.yaml``)."""
    from bento_control.paths import share_dir
    return sorted((share_dir() / "config" / "studies").glob("*.yaml"))
