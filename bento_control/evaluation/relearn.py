"""The re-learning counterfactual: the same recorded states under other learning parameters.

:func:`relearn` re-runs the switching-list learner over the recorded states with other
parameters and counts, per sequence, the switches the static list and the re-learned
ranking would have needed.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import yaml

from bento_control.bag.errors import BagError
from bento_control.core.switching import STATIC_ORDER
from bento_control.evaluation.metrics import sequences
from bento_control.evaluation.recording import Recording


def presses(order: Sequence[str], start: str, end: str) -> int:
    """Presses from ``start`` to reach ``end`` walking ``order`` (the presentation rule)."""
    if start == end:
        return 0
    others = [j for j in order if j != start] + [start]
    return others.index(end) + 1


def static_order_from(start: str) -> list[str]:
    i = STATIC_ORDER.index(start)
    return list(STATIC_ORDER[i + 1:] + STATIC_ORDER[:i])


def relearn(s: Recording, params: Mapping[str, object]) -> dict:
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
