"""Offline evaluation of recorded sessions (ROS-free: bags are decoded from their own schemas).

:func:`load` reads what a session bag holds into arrays (:class:`Session`); :func:`metrics`
rebuilds the switching sequences (paper II.E, with the controller's own rule: the
selected joint's measured speed above its ``move_threshold`` ends a sequence) and gives the
keys of the ``bento launch`` summary; :func:`visits` finds the arm at rest at the ends of
the shoulder's range (Experiment 1); :func:`relearn` re-runs the switching-list learner
over the recorded states with other parameters and counts, per sequence, the switches the
static list and the re-learned ranking would have needed.
"""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from bento_control.graph import topics
from bento_control.bag.errors import BagError
from bento_control.bag.reader import Bag, open_bag
from bento_control.graph.plan import summary
from bento_control.paths import config_file
from bento_learning.sequences import Sequence as SwitchSequence
from bento_learning.sequences import SequenceTracker
from bento_control.core.switching import STATIC_ORDER

NS = 1e9
THRESHOLD = 0.3
NEEDED = (topics.JOINT_STATES, topics.SWITCHING_STATE)


@dataclass
class Session:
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

    @property
    def method(self) -> str:
        return self.custom.get("method", "?")

    @property
    def move_threshold(self) -> np.ndarray:
        """The controller's motion thresholds the session ran with (recorded by the
        launcher; else config/controller.yaml's)."""
        text = self.custom.get("move_threshold")
        return np.array([float(v) for v in text.split(",")]) if text else move_threshold()

    @property
    def switch_threshold(self) -> float:
        """The autonomous-switch threshold the session ran with (else 0.3)."""
        return float(self.custom.get("switch_threshold", THRESHOLD))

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


def _stamp(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec / NS


def load(path: str | Path) -> Session:
    """Read one session bag; :class:`BagError` if it has no switching topics."""
    bag: Bag = open_bag(path)
    missing = [t for t in NEEDED if t not in bag.topics or not bag.topics[t].count]
    if missing:
        raise BagError(f"{bag.path}: not a switching session (no messages on {', '.join(missing)})")
    t, pos, vel, eff, switches, seqs, dt_, dec, task, launch = [], [], [], [], [], [], [], [], [], []
    wanted = [topics.JOINT_STATES, topics.SWITCHING_EVENT, topics.AUTONOMOUS_SWITCH,
              topics.USER_TASK, topics.LAUNCH_EVENT]
    for topic, msg, _ in bag.decoded([w for w in wanted if w in bag.topics]):
        if topic == topics.JOINT_STATES:
            if list(msg.name) != list(STATIC_ORDER):
                raise BagError(f"{bag.path}: joint_states with joints {list(msg.name)}")
            t.append(_stamp(msg))
            pos.append(msg.position)
            vel.append(msg.velocity)
            eff.append(msg.effort)
        elif topic == topics.SWITCHING_EVENT:
            kv = key_values(msg)
            if msg.status[0].name == "switch":
                switches.append((float(kv["t"]), kv["kind"], kv["from"], kv["to"]))
            elif msg.status[0].name == "sequence":
                seqs.append(kv)
        elif topic == topics.AUTONOMOUS_SWITCH:
            dt_.append(_stamp(msg))
            dec.append(msg.axes[0] if len(msg.axes) else math.nan)
        elif topic == topics.USER_TASK:
            task.append((_stamp(msg), key_values(msg)))
        elif topic == topics.LAUNCH_EVENT:
            launch.append(key_values(msg))
    order = np.argsort(t, kind="stable")
    arr = lambda rows: np.asarray(rows, float).reshape(-1, len(STATIC_ORDER))[order]
    return Session(bag.path, bag.custom_data, np.asarray(t)[order], arr(pos), arr(vel), arr(eff),
                   sorted(switches, key=lambda s: s[0]), seqs, np.asarray(dt_), np.asarray(dec),
                   sorted(task, key=lambda x: x[0]), launch)


def move_threshold() -> np.ndarray:
    """The controller's ``move_threshold`` from config/controller.yaml (rad/s, gripper m/s)."""
    data = yaml.safe_load(config_file("controller").read_text())
    return np.asarray(data["switching_controller"]["ros__parameters"]["move_threshold"], float)


def sequences(s: Session, threshold: np.ndarray | None = None) -> list[SwitchSequence]:
    """The session's switching sequences, rebuilt as the controller segments them: per step,
    the selected joint's motion first, then that step's switches."""
    threshold = s.move_threshold if threshold is None else threshold
    tracker = SequenceTracker()
    selected = STATIC_ORDER[0]
    pending = list(s.switches)  # (t, kind, from, to), in time order
    i = 0
    for k, tk in enumerate(s.t):
        j = STATIC_ORDER.index(selected)
        if abs(s.velocity[k, j]) > threshold[j]:  # NaN compares False: not moving
            tracker.motion(selected, True, float(tk))
        # this step's switches: those before the next joint state (in sim time stamped t_k
        # exactly; in real time stamped by the user's command, between two joint states)
        t_next = s.t[k + 1] if k + 1 < len(s.t) else math.inf
        while i < len(pending) and pending[i][0] < t_next - 1e-6:
            t_sw, kind, a, b = pending[i]
            tracker.switch(kind, a, b, t_sw)
            selected = b
            i += 1
    return tracker.done


def completions(s: Session) -> int | None:
    """Completed task repetitions (after the set-up) by the end; None without task reports."""
    return int(s.task[-1][1]["completions"]) if s.task else None


def metrics(s: Session) -> dict:
    """The launch-summary keys for one bag (same function as ``bento launch``)."""
    seqs = sequences(s)
    manual = sum(k == "manual" for _, k, _, _ in s.switches)
    auto = sum(k == "auto" for _, k, _, _ in s.switches)
    state = {"manual_switches": manual, "autonomous_switches": auto, "sequences": len(seqs),
             "time_switching_s": sum(q.duration for q in seqs)}
    task = {"completions": str(completions(s))} if s.task else None
    duration = float(s.t[-1] - s.t[0]) if len(s.t) else 0.0
    out = summary(state, task, duration)
    return out | {"method": s.method, "seed": s.custom.get("seed"), "bag": str(s.path)}


# -- Experiment 1: visits at the ends of the shoulder's range ----------------------------------
@dataclass
class Visit:
    side: str  #: "right" (shoulder at its lower limit) or "left" (upper)
    start_t: float  #: s, first still step at the end
    end_t: float  #: s, the shoulder leaves the end
    phase: int | None
    prediction: float  #: the deciding prediction, still and before the visit's first switch
    switches: list[tuple[float, str, str, str]]

    @property
    def corrected(self) -> bool:
        """An automatic switch that the user switched back (a manual switch after it)."""
        kinds = [k for _, k, _, _ in self.switches]
        return "auto" in kinds and "manual" in kinds[kinds.index("auto"):]


def visits(s: Session, lower: float = -1.2, upper: float = 1.2, tolerance: float = 0.05,
           threshold: np.ndarray | None = None) -> list[Visit]:
    """Visits: the arm at rest (every joint's speed under its threshold) with the shoulder
    within ``tolerance`` rad of an end of its range, until the shoulder leaves that end."""
    threshold = s.move_threshold if threshold is None else threshold
    still = (np.abs(s.velocity) <= threshold).all(axis=1)
    q = s.position[:, 0]
    side = np.where(q <= lower + tolerance, 1, np.where(q >= upper - tolerance, 2, 0))
    decision = dict(zip(np.round(s.decision_t, 3), s.decision))
    out: list[Visit] = []
    k, n = 0, len(s.t)
    while k < n:
        if side[k] and still[k]:
            end = k
            while end + 1 < n and side[end + 1] == side[k]:
                end += 1
            t0, t1 = float(s.t[k]), float(s.t[end])
            sw = [x for x in s.switches if t0 <= x[0] <= t1]
            first_switch = sw[0][0] if sw else math.inf
            pre = [decision.get(round(float(tt), 3), math.nan) for kk, tt in enumerate(s.t[k:end + 1])
                   if still[k + kk] and tt < first_switch]
            pre = [p for p in pre if math.isfinite(p)]
            out.append(Visit("right" if side[k] == 1 else "left", t0, t1, s.phase_at(t0),
                             max(pre) if pre else math.nan, sw))
            k = end + 1
        else:
            k += 1
    return out


def unlearning(s: Session, threshold: float | None = None) -> dict:
    """Experiment 1's numbers from one session (see ``bento experiment unlearning``)."""
    threshold = s.switch_threshold if threshold is None else threshold
    vs = visits(s)
    by_side = {}
    for side in ("left", "right"):
        mine = [v for v in vs if v.side == side]
        by_side[side] = next((i for i, v in enumerate(mine) if v.prediction > threshold), None)
    learned = [n for n in by_side.values() if n is not None]
    right2 = [v for v in vs if v.side == "right" and v.phase == 2]
    corrections, answer = 0, None
    for v in right2:
        if v.prediction < threshold:
            answer = corrections
            break
        corrections += int(v.corrected)
    autos = [t for t, k, _, _ in s.switches if k == "auto"]
    return {"right_phase2_predictions": [round(v.prediction, 4) for v in right2],
            "right_phase2_corrections": sum(v.corrected for v in right2),
            "visits_to_learn": max(learned) if len(learned) == 2 else None,
            "visits_to_learn_by_side": by_side, "corrections_to_unlearn": answer,
            "first_auto_switch_s": round(autos[0], 3) if autos else None,
            "phase1_repetitions": int(s.task[-1][1]["repetitions"].split(",")[1]) if s.task else None,
            "bag": str(s.path)}


# -- counterfactual: the same states under other learning parameters ---------------------------
def presses(order: Sequence[str], start: str, end: str) -> int:
    """Presses from ``start`` to reach ``end`` walking ``order`` (the presentation rule)."""
    if start == end:
        return 0
    others = [j for j in order if j != start] + [start]
    return others.index(end) + 1


def static_order_from(start: str) -> list[str]:
    i = STATIC_ORDER.index(start)
    return list(STATIC_ORDER[i + 1:] + STATIC_ORDER[:i])


def relearn(s: Session, params: Mapping[str, object]) -> dict:
    """Re-run the switching-list learner (``params``: the switching_learner parameters) over
    the recorded states; per sequence, the switches the static list and the re-learned
    ranking at the sequence's start would have needed, beside those the user made."""
    from bento_learning.adaptive import AdaptiveSwitching
    p = dict(params)
    tiles = {"n_tiles": p.get("tiles", 6), "n_tilings": p.get("tilings", 4),
             "memory": p.get("memory", 2**20), "seed": p.get("tile_seed", 0)}
    learner = AdaptiveSwitching(p.get("alpha", 0.0025), p.get("lambda", 0.99), p.get("gamma", 0.9),
                                p.get("move_threshold", tuple(s.move_threshold)),
                                p.get("trace_threshold", 1e-6), tiles)
    rankings = []
    for k in range(len(s.t)):
        rankings.append(learner.step(s.position[k], s.velocity[k], s.effort[k]).ranking)
    index = {round(float(t), 3): k for k, t in enumerate(s.t)}
    rows = []
    for q in sequences(s):
        k = index.get(round(q.start_t, 3), 0)
        ranking = rankings[k - 1] if k > 0 else list(STATIC_ORDER)  # what the list had then
        rows.append({"start_t": round(q.start_t, 3), "from": q.start_joint, "to": q.end_joint,
                     "made": q.manual + q.auto,
                     "static": presses([q.start_joint] + static_order_from(q.start_joint),
                                       q.start_joint, q.end_joint),
                     "relearned": presses(ranking, q.start_joint, q.end_joint)})
    total = {k: sum(r[k] for r in rows) for k in ("made", "static", "relearned")}
    return {"bag": str(s.path), "params": {k: v for k, v in p.items()}, "sequences": rows,
            "totals": total}


def relearn_params(path: str | Path) -> dict:
    """The ``switching_learner`` parameters of a ROS parameter file (or a plain mapping)."""
    try:
        data = yaml.safe_load(Path(path).read_text()) or {}
    except (OSError, yaml.YAMLError) as err:
        raise BagError(f"{path}: cannot read the relearn config: {err}") from err
    if "switching_learner" in data:
        data = data["switching_learner"].get("ros__parameters", {})
    if not isinstance(data, dict):
        raise BagError(f"{path}: expected switching_learner parameters")
    return data
