"""A recorded session, loaded from its bag into arrays (ROS-free: bags are decoded from
their own schemas).

:func:`load` reads what a session bag holds (:class:`Recording`): joint states, the
controller's switching state, the learners' predictions, the simulated user's task.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from bento_control.bag.errors import BagError, damage
from bento_control.bag.reader import Bag, open_bag
from bento_control.core.switching import STATIC_ORDER
from bento_control.graph import topics
from bento_control.paths import config_file

NS = 1e9
#: the autonomous-switch threshold of the paper (a bag's own is in its metadata)
THRESHOLD = 0.3
NEEDED = (topics.JOINT_STATES, topics.SWITCHING_STATE)


@dataclass
class Recording:
    """A session's recorded signals; times in s (header stamps), joints in static order."""

    path: Path
    custom: dict[str, str]
    t: np.ndarray  #: joint_states stamps
    position: np.ndarray  #: (steps, 5) rad (gripper m)
    velocity: np.ndarray
    effort: np.ndarray
    switches: list[tuple[float, str, str, str]]  #: (t, kind, from, to)
    recorded_sequences: list[dict[str, str]]  #: the controller's own sequence events
    decision_t: np.ndarray  #: autonomous_switch stamps
    decision: np.ndarray  #: the deciding prediction (axes[0]); empty without a predictor
    task: list[tuple[float, dict[str, str]]]  #: the simulated user's reports
    launch_events: list[dict[str, str]] = field(default_factory=list)
    t_ns: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))  #: joint_states stamps (ns)
    switch_ns: list[int] = field(default_factory=list)  #: header stamp (ns) of each switch event
    vibration_t: np.ndarray = field(default_factory=lambda: np.zeros(0))  #: vibration stamps
    vibration: np.ndarray = field(default_factory=lambda: np.zeros(0))  #: axes[0], 0..1

    @property
    def method(self) -> str:
        return self.custom.get("method", "?")

    @property
    def move_threshold(self) -> np.ndarray:
        """The controller's motion thresholds the session ran with (recorded by the
        launcher; else config/controller.yaml's)."""
        text = self.custom.get("move_threshold")
        if not text:
            return move_threshold()
        try:
            values = np.array([float(v) for v in text.split(",")])
        except ValueError:
            values = np.zeros(0)
        if len(values) != len(STATIC_ORDER):
            raise BagError(f"{self.path}: custom data move_threshold={text!r} is not "
                           f"{len(STATIC_ORDER)} numbers")
        return values

    @property
    def switch_threshold(self) -> float:
        """The autonomous-switch threshold the session ran with (else 0.3)."""
        text = self.custom.get("switch_threshold", THRESHOLD)
        try:
            return float(text)
        except ValueError:
            raise BagError(f"{self.path}: custom data switch_threshold={text!r} "
                           "is not a number") from None

    def phase_at(self, t: float) -> int | None:
        """The simulated user's task phase at ``t`` (None without task reports)."""
        phase = None
        for tt, kv in self.task:
            if tt > t + 1e-9:
                break
            phase = int(kv.get("phase", 0))
        return phase


def key_values(msg) -> dict[str, str]:
    """The key/values of a decoded DiagnosticArray's first status (as node_common's, for
    messages decoded without ROS)."""
    return {kv.key: kv.value for kv in msg.status[0].values} if msg.status else {}


def _stamp_ns(msg) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def _stamp(msg) -> float:
    return _stamp_ns(msg) / NS


def _field(kv: dict[str, str], key: str, parse=str):
    """``parse(kv[key])``; a ValueError that names the key if it is missing or unparsable."""
    if key not in kv:
        raise ValueError(f"no {key!r} among {sorted(kv)}")
    try:
        return parse(kv[key])
    except ValueError:
        raise ValueError(f"{key}={kv[key]!r}") from None


def _switch(msg) -> tuple[float, str, str, str, int]:
    """(t, kind, from, to, stamp ns) of a switch event, its values checked."""
    kv = key_values(msg)
    t = _field(kv, "t", float)
    kind, a, b = _field(kv, "kind"), _field(kv, "from"), _field(kv, "to")
    if (not math.isfinite(t) or kind not in ("manual", "auto") or a not in STATIC_ORDER
            or b not in STATIC_ORDER):
        raise ValueError(f"a switch {kind!r} from {a!r} to {b!r} at t={t}")
    return t, kind, a, b, _stamp_ns(msg)


def _task(msg) -> tuple[float, dict[str, str]]:
    """(stamp s, key/values) of a task report whose phase, completions and repetitions parse."""
    kv = key_values(msg)
    _field(kv, "phase", int)
    _field(kv, "completions", int)
    _field(kv, "repetitions", lambda text: [int(r) for r in text.split(",")])
    return _stamp(msg), kv


def load(path: str | Path) -> Recording:
    """Read one session bag; :class:`BagError` if it has no switching topics."""
    bag: Bag = open_bag(path)
    missing = [t for t in NEEDED if t not in bag.topics or not bag.topics[t].count]
    if missing:
        raise BagError(f"{bag.path}: not a switching session (no messages on {', '.join(missing)})")
    pos, vel, eff, switches, seqs, dt_, dec, task, launch = [], [], [], [], [], [], [], [], []
    vib_t, vib, t_ns = [], [], []
    wanted = [topics.JOINT_STATES, topics.SWITCHING_EVENT, topics.AUTONOMOUS_SWITCH,
              topics.USER_TASK, topics.LAUNCH_EVENT, topics.VIBRATION]
    for topic, msg, log_ns in bag.decoded([w for w in wanted if w in bag.topics]):
        try:
            if topic == topics.JOINT_STATES:
                if list(msg.name) != list(STATIC_ORDER):
                    raise BagError(f"{bag.path}: joint_states with joints {list(msg.name)}")
                sizes = {len(msg.position), len(msg.velocity), len(msg.effort)}
                if sizes != {len(STATIC_ORDER)}:
                    raise ValueError(f"position/velocity/effort of {len(msg.position)}/"
                                     f"{len(msg.velocity)}/{len(msg.effort)} values")
                t_ns.append(_stamp_ns(msg))
                pos.append(msg.position)
                vel.append(msg.velocity)
                eff.append(msg.effort)
            elif topic == topics.SWITCHING_EVENT:
                name = msg.status[0].name if msg.status else None
                if name == "switch":
                    switches.append(_switch(msg))
                elif name == "sequence":
                    seqs.append(key_values(msg))
            elif topic == topics.AUTONOMOUS_SWITCH:
                dt_.append(_stamp(msg))
                dec.append(msg.axes[0] if len(msg.axes) else math.nan)
            elif topic == topics.USER_TASK:
                task.append(_task(msg))
            elif topic == topics.LAUNCH_EVENT:
                launch.append(key_values(msg))
            elif topic == topics.VIBRATION:
                vib_t.append(_stamp(msg))
                vib.append(msg.axes[0] if len(msg.axes) else math.nan)
        except ValueError as err:  # a message that decodes but makes no sense: a damaged bag
            raise BagError(f"{bag.path}: the {topic} message logged at {log_ns} ns: "
                           f"{damage(err)}") from err
    order = np.argsort(t_ns, kind="stable")
    arr = lambda rows: np.asarray(rows, float).reshape(-1, len(STATIC_ORDER))[order]
    switches.sort(key=lambda s: s[4])  # stable: a step's switches keep their order
    stamps = np.asarray(t_ns, dtype=np.int64)[order]
    return Recording(bag.path, bag.custom_data, stamps / NS, arr(pos), arr(vel), arr(eff),
                     [s[:4] for s in switches], seqs, np.asarray(dt_), np.asarray(dec),
                     sorted(task, key=lambda x: x[0]), launch,
                     stamps, [s[4] for s in switches],
                     np.asarray(vib_t), np.asarray(vib))


def move_threshold() -> np.ndarray:
    """The controller's ``move_threshold`` from config/controller.yaml (rad/s, gripper m/s)."""
    data = yaml.safe_load(config_file("controller").read_text())
    return np.asarray(data["switching_controller"]["ros__parameters"]["move_threshold"], float)


