"""``bento experiment unlearning|compare``: the paper's Experiments 1 and 2, from bags.

Every session is a launched, recorded graph (``bento launch``) with the simulated user of
``config/input.yaml``, evaluated afterwards from its bag only (``bento evaluate``).

    bento experiment unlearning [--seed N] [--method M] [--json] [--out DIR]
    bento experiment compare [--trials T] [--duration S] [--seed N] [--seeds K] [--json]
                             [--out DIR]
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from bento_control.bag.errors import BagError
from bento_control.cli.args import OneLineParser, print_result
from bento_control.cli.launch import end_sessions_on_termination, run_session
from bento_control.evaluation.stats import Progress, mean_interval
from bento_control.graph.plan import METHODS, PlanError
from bento_control.launch.session import LaunchError

COMPARE_KEYS = ("manual_switches_per_sequence", "autonomous_switches", "seconds_per_sequence",
                "time_switching_s", "task_completions", "duration_s")


def _session(bag_dir: str, domain_id: int | None, **kw) -> dict:
    """Launch one recorded simulated session (quiet); returns the launch summary."""
    argv = ["--bag-dir", bag_dir, "--json"]
    if domain_id is not None:
        argv += ["--domain-id", str(domain_id)]
    for k, v in kw.items():
        argv += [f"--{k.replace('_', '-')}", str(v)]
    return run_session(argv)


def trial_orders(trials: int, seed: int) -> list[list[str]]:
    """The paper's semi-random order: the same sequence of methods in every trial, each
    trial starting at a random method (seeded)."""
    rng = np.random.default_rng(seed)
    starts = rng.integers(0, len(METHODS), size=trials)
    return [list(METHODS[s:] + METHODS[:s]) for s in starts]


def unlearning(args) -> dict:
    from bento_control.evaluation import metrics, plots, recording
    result = _session(args.bag_dir, args.domain_id, method=args.method, task="experiment1",
                      duration=args.max_duration, seed=args.seed,
                      label=f"unlearning-seed{args.seed}")
    s = recording.load(result["bag"])
    out = metrics.unlearning(s)
    if args.out:
        d = Path(args.out)
        out["figures"] = [str(plots.predictions(s, d / f"fig2-predictions-seed{args.seed}.png")),
                          str(plots.visit_predictions(metrics.visits(s),
                                                      d / f"fig3-visits-seed{args.seed}.png"))]
    return out


def compare(args) -> dict:
    from bento_control.evaluation import metrics, plots, recording
    seeds = [args.seed + i for i in range(args.seeds or 1)]
    plan = [(seed, trial, method) for seed in seeds
            for trial, order in enumerate(trial_orders(args.trials, seed)) for method in order]
    progress = Progress(len(plan), "compare")
    rows = []
    for seed, trial, method in plan:
        # trial i of every method sees the same simulated user (seed) and arm
        launched = _session(args.bag_dir, args.domain_id, method=method, duration=args.duration,
                            seed=seed * 1000 + trial, label=f"compare-{method}-s{seed}-t{trial}")
        row = metrics.metrics(recording.load(launched["bag"])) | {"seed_group": seed, "trial": trial}
        rows.append(row)
        progress.step(f"{method} seed {seed} trial {trial}")
    methods: dict[str, dict] = {}
    for m in METHODS:
        mine = [r for r in rows if r["method"] == m]
        entry = {k: _mean([r[k] for r in mine]) for k in COMPARE_KEYS}
        if args.seeds:
            per_seed = {k: [_mean([r[k] for r in mine if r["seed_group"] == s]) for s in seeds]
                        for k in COMPARE_KEYS}
            entry["intervals"] = {k: [round(x, 4) for x in mean_interval(
                [v for v in vals if v is not None])[1]] for k, vals in per_seed.items()}
        methods[m] = entry
    out = {"methods": methods, "bags": [r["bag"] for r in rows]}
    if args.out:
        d = Path(args.out)
        d.mkdir(parents=True, exist_ok=True)
        (d / "compare.md").write_text(markdown(methods))
        (d / "compare-sessions.json").write_text(json.dumps(rows, indent=1))
        figs = [str(plots.method_means(rows, d / "fig5-method-means.png"))]
        first = {r["method"]: r for r in reversed(rows) if r["trial"] == 0 and r["seed_group"] == seeds[0]}
        for m, r in first.items():
            figs.append(str(plots.sequence_costs(recording.load(r["bag"]), d / f"fig4-sequences-{m}.png")))
        out["figures"] = figs
    return out


def _mean(values) -> float | None:
    vals = [v for v in values if v is not None]
    return round(float(np.mean(vals)), 4) if vals else None


def markdown(methods: dict) -> str:
    """The four-method table (means over trials; 95% intervals over seeds when run)."""
    head = ["method", *COMPARE_KEYS]
    lines = ["| " + " | ".join(h.replace("_", " ") for h in head) + " |",
             "|" + "---|" * len(head)]
    for m, e in methods.items():
        cells = []
        for k in COMPARE_KEYS:
            v = e[k]
            cell = "-" if v is None else f"{v:.2f}"
            if "intervals" in e and v is not None:
                lo, hi = e["intervals"][k]
                cell += f" [{lo:.2f}, {hi:.2f}]"
            cells.append(cell)
        lines.append(f"| {m} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = OneLineParser(prog="bento experiment", description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="which", required=True, metavar="EXPERIMENT")
    u = sub.add_parser("unlearning", help="Experiment 1: learning, then unlearning, a switch")
    u.add_argument("--seed", type=int, default=0)
    u.add_argument("--method", default="autonomous", choices=("autonomous", "autonomous-feedback"))
    u.add_argument("--max-duration", type=float, default=1500.0, metavar="S",
                   help="simulated s at most (the task normally ends first)")
    c = sub.add_parser("compare", help="Experiment 2: the four methods in semi-random trials")
    c.add_argument("--trials", type=int, default=4)
    c.add_argument("--duration", type=float, default=180.0, metavar="S")
    c.add_argument("--seed", type=int, default=0)
    c.add_argument("--seeds", type=int, default=0, metavar="K",
                   help="repeat over K seeds and give 95%% intervals over seeds")
    for p in (u, c):
        p.add_argument("--json", action="store_true", help="one JSON line")
        p.add_argument("--out", metavar="DIR", help="figures (and the table) go here")
        p.add_argument("--bag-dir", default="bags", metavar="DIR")
        p.add_argument("--domain-id", type=int, default=None, metavar="N")
    args = ap.parse_args(argv)
    if args.which == "compare" and (args.trials < 1 or args.seeds < 0):
        print("bento experiment compare: --trials must be >= 1 and --seeds >= 0", file=sys.stderr)
        return 2
    end_sessions_on_termination()
    try:
        out = unlearning(args) if args.which == "unlearning" else compare(args)
    except (PlanError, LaunchError, BagError, OSError) as err:
        print(f"bento experiment {args.which}: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"\nbento experiment {args.which}: interrupted; the bags so far are in "
              f"{args.bag_dir}", file=sys.stderr)
        return 130
    if args.which == "compare" and not args.json:
        print(markdown(out["methods"]), end="")
        print(f"{len(out['bags'])} sessions; bags under {args.bag_dir}"
              + (f"; table and figures in {args.out}" if args.out else ""))
    else:
        print_result(out, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
