"""An experiment's rows averaged into its table: per method (``compare``) or per grid point
(``sweep``); means over sessions, 95 % t intervals over the seeds' means.

A row is one session's metrics (:func:`bento_control.experiments.sessions.evaluate`) with
its tags (``seed_group``, ``trial``, ``point``); failed sessions have no metrics and count
in ``failed``, never in a mean.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from bento_control.evaluation.stats import mean_interval
from bento_control.experiments.sessions import UNLEARNING_KEYS as SESSION_UNLEARNING_KEYS

COMPARE_KEYS = ("manual_switches_per_sequence", "autonomous_switches", "seconds_per_sequence",
                "time_switching_s", "task_completions", "duration_s")
#: a sweep of Experiment 1 with autonomous switching adds these (a session's unlearning keys)
UNLEARNING_KEYS = SESSION_UNLEARNING_KEYS


def mean(values) -> float | None:
    vals = [v for v in values if v is not None]
    return round(float(np.mean(vals)), 4) if vals else None


def entry(rows: Sequence[dict], keys: Sequence[str], intervals: bool,
          group: str = "seed_group") -> dict:
    """Means of ``keys`` over the rows; with ``intervals``, the 95 % interval of the mean
    over seeds (``group``, default ``seed_group``: each seed's mean over its trials; a study
    groups by trial or by subject). A session whose value is None (no sequence, never
    learned) is left out of that key's numbers; ``n`` counts them in."""
    ok = [r for r in rows if "error" not in r]
    out: dict = {k: mean(r.get(k) for r in ok) for k in keys}
    out["n"] = {k: sum(r.get(k) is not None for r in ok) for k in keys}
    out["sessions"], out["failed"] = len(ok), len(rows) - len(ok)
    if intervals:
        seeds = sorted({r[group] for r in ok})
        out["intervals"] = {}
        for k in keys:
            per_seed = [mean(r.get(k) for r in ok if r[group] == s) for s in seeds]
            lo_hi = mean_interval([v for v in per_seed if v is not None])[1]
            out["intervals"][k] = [None if np.isnan(x) else round(x, 4) for x in lo_hi]
    return out


def by_method(rows: Sequence[dict], methods: Sequence[str], intervals: bool) -> dict[str, dict]:
    return {m: entry([r for r in rows if r["method"] == m], COMPARE_KEYS, intervals)
            for m in methods}


def by_point(rows: Sequence[dict], points: Sequence[dict], keys: Sequence[str]) -> list[dict]:
    """One entry per grid point (``points[i]``: parameter -> value), intervals over seeds."""
    return [{"point": p} | entry([r for r in rows if r["point"] == i], keys, True)
            for i, p in enumerate(points)]


def cell(e: dict, k: str) -> str:
    """``mean [lo, hi]``, and ``(n/N)`` when only n of the N sessions have a value."""
    v, n = e[k], e["n"][k]
    if v is None:
        return f"- (0/{e['sessions']})" if e["sessions"] else "-"
    text = f"{v:.2f}"
    lo, hi = e.get("intervals", {}).get(k, (None, None))
    if lo is not None:
        text += f" [{lo:.2f}, {hi:.2f}]"
    if n < e["sessions"]:
        text += f" ({n}/{e['sessions']})"
    return text


def markdown(heads: Sequence[str], labels: Sequence[Sequence[str]], entries: Sequence[dict],
             keys: Sequence[str]) -> str:
    """A table: the label columns, then each key's mean [95 % interval]; a failed session
    is named below it."""
    cols = [*heads, *(k.replace("_", " ") for k in keys)]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for label, e in zip(labels, entries):
        lines.append("| " + " | ".join([*label, *(cell(e, k) for k in keys)]) + " |")
    failed = sum(e["failed"] for e in entries)
    if failed:
        lines.append(f"\n**{failed} session(s) failed** and are not in the means "
                     "(see `failed` in the JSON and the manifest).")
    return "\n".join(lines) + "\n"
