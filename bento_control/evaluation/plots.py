"""Figures in the style of the paper's Figs 2-5 (matplotlib, Agg; evaluation code only)."""
from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from bento_control.evaluation.metrics import Visit, sequences
from bento_control.evaluation.recording import Recording

METHOD_ORDER = ("static", "adaptive", "autonomous", "autonomous-feedback")
SHORT = {"autonomous": "autonomous", "autonomous-feedback": "autonomous\n+ feedback"}


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def predictions(s: Recording, path: Path, threshold: float | None = None) -> Path:
    """Fig 2: the deciding prediction against the threshold, with the switches."""
    threshold = s.switch_threshold if threshold is None else threshold
    plt = _plt()
    fig, ax = plt.subplots(figsize=(11, 3.6))
    if len(s.decision):
        ax.plot(s.decision_t, s.decision, lw=0.9, label="switch prediction (deciding GVF)")
    ax.axhline(threshold, color="k", ls="--", lw=0.8, label=f"threshold {threshold}")
    auto = [t for t, k, _, _ in s.switches if k == "auto"]
    manual = [t for t, k, _, _ in s.switches if k == "manual"]
    ax.plot(auto, [1.03] * len(auto), "v", color="tab:red", ms=5, label="automatic switch")
    ax.plot(manual, [-0.05] * len(manual), "|", color="tab:gray", ms=8, label="manual switch")
    ax.set(xlabel="time (s)", ylabel="prediction", ylim=(-0.1, 1.1),
           title=f"{Path(s.path).name}: predictions and switches")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.2), fontsize=8, ncol=4, frameon=False)
    return _save(fig, path)


def visit_predictions(vs: Sequence[Visit], path: Path, threshold: float) -> Path:
    """Fig 3: the still, pre-switch prediction at each repeated visit of the two ends,
    against the session's ``threshold``."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 3.6))
    for side, marker in (("right", "o"), ("left", "s")):
        mine = [v for v in vs if v.side == side]
        x = np.arange(1, len(mine) + 1)
        ax.plot(x, [v.prediction for v in mine], marker=marker, lw=1, label=f"{side} end")
        p2 = [i + 1 for i, v in enumerate(mine) if v.phase == 2]
        if p2 and side == "right":
            ax.axvspan(p2[0] - 0.5, x[-1] + 0.5, color="0.9", zorder=0,
                       label="phase 2 (no gripper at the right)")
    ax.axhline(threshold, color="k", ls="--", lw=0.8)
    ax.set(xlabel="visit", ylabel="prediction before switching", ylim=(-0.05, 1.05),
           title="prediction at repeated visits")
    ax.legend(fontsize=8)
    return _save(fig, path)


def sequence_costs(s: Recording, path: Path) -> Path:
    """Fig 4: manual switches and seconds per switching sequence over the session."""
    plt = _plt()
    seqs = sequences(s)
    fig, (ax, bx) = plt.subplots(2, 1, sharex=True, figsize=(9, 4.5))
    t = [q.start_t for q in seqs]
    ax.plot(t, [q.manual for q in seqs], "o", ms=3, label="manual")
    ax.plot(t, [q.auto for q in seqs], "v", ms=3, color="tab:red", label="automatic")
    ax.set(ylabel="switches / sequence", title=f"{Path(s.path).name} ({s.method})")
    ax.legend(fontsize=8)
    bx.plot(t, [q.duration for q in seqs], "o", ms=3, color="tab:green")
    bx.set(xlabel="time (s)", ylabel="s / sequence")
    return _save(fig, path)


def method_means(rows: Sequence[dict], path: Path,
                 keys: Sequence[str] = ("manual_switches_per_sequence", "time_switching_s",
                                        "task_completions", "autonomous_switches")) -> Path:
    """Fig 5: per method, the mean over sessions with 95% intervals (t) as error bars."""
    from bento_control.evaluation.stats import mean_interval
    plt = _plt()
    methods = [m for m in METHOD_ORDER if any(r.get("method") == m for r in rows)]
    fig, axes = plt.subplots(1, len(keys), figsize=(3.2 * len(keys), 3.4))
    for ax, key in zip(np.atleast_1d(axes), keys):
        means, errs = [], []
        for m in methods:
            vals = [r[key] for r in rows if r.get("method") == m and r.get(key) is not None]
            mean, (lo, hi) = mean_interval(vals)
            means.append(mean)
            errs.append([mean - lo, hi - mean])
        ax.bar(range(len(methods)), means, yerr=np.array(errs).T if errs else None,
               capsize=4, color=["0.6", "tab:blue", "tab:orange", "tab:red"][:len(methods)])
        ax.set_xticks(range(len(methods)), [SHORT.get(m, m) for m in methods], fontsize=8)
        ax.set_title(key.replace("_", " "), fontsize=9)
    return _save(fig, path)


def sweep(points: Sequence[dict], param: str, keys: Sequence[str], path: Path) -> Path:
    """A sweep's figure for one parameter: each key's mean against the parameter's value,
    95 % intervals over seeds as error bars; one line per combination of the other swept
    parameters (``points``: :func:`bento_control.experiments.tables.by_point`'s entries)."""
    plt = _plt()
    lines: dict[tuple, list[dict]] = {}
    for e in points:
        others = tuple((k, json.dumps(v)) for k, v in e["point"].items() if k != param)
        lines.setdefault(others, []).append(e)
    values = list(dict.fromkeys(json.dumps(e["point"][param]) for e in points))
    numeric = all(isinstance(e["point"][param], int | float) and
                  not isinstance(e["point"][param], bool) for e in points)
    cols = min(4, len(keys))
    rows = -(-len(keys) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 3.0 * rows), squeeze=False)
    for ax in axes.flat[len(keys):]:
        ax.set_visible(False)
    for ax, key in zip(axes.flat, keys):
        for others, es in lines.items():
            xs = [e["point"][param] if numeric else values.index(json.dumps(e["point"][param]))
                  for e in es]
            ys = [np.nan if e[key] is None else e[key] for e in es]
            lo_hi = [e["intervals"][key] for e in es]
            err = [[0 if y != y or lo is None else y - lo for y, (lo, _) in zip(ys, lo_hi)],
                   [0 if y != y or hi is None else hi - y for y, (_, hi) in zip(ys, lo_hi)]]
            label = ", ".join(f"{k}={v}" for k, v in others) or None
            ax.errorbar(xs, ys, yerr=err, marker="o", ms=4, capsize=3, label=label)
        if not numeric:
            ax.set_xticks(range(len(values)), values, fontsize=7)
        else:  # every panel over every value, also where a key has none (never unlearned)
            xs = [e["point"][param] for e in points]
            pad = 0.05 * ((max(xs) - min(xs)) or 1.0)
            ax.set_xlim(min(xs) - pad, max(xs) + pad)
        ax.set_xlabel(param, fontsize=8)
        ax.set_title(key.replace("_", " "), fontsize=9)
    if len(lines) > 1:
        axes.flat[0].legend(fontsize=6)
    return _save(fig, path)


def _save(fig, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    import matplotlib.pyplot as plt
    plt.close(fig)
    return path
