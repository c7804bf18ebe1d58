"""``bento evaluate BAG... [--json] [--plots DIR] [--relearn CONFIG]``: metrics from bags.

Needs no running graph. Per bag: manual switches per sequence, automatic switches, seconds
per sequence, time switching, task completions (complete repetitions only), duration — the
``bento launch`` summary's keys — from the sequences rebuilt from the bag (paper II.E).
``--plots DIR``: Figs 2-4 per bag and Fig 5 (method means) over all bags. ``--relearn
CONFIG``: the switches each sequence would have needed under the static list and under
the ranking of a learner re-run over the recorded states with CONFIG's parameters.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

from bento_control.bag.errors import BagError
from bento_control.cli.args import OneLineParser
from bento_control.evaluation.stats import Progress


def _fmt(v, spec=".2f") -> str:
    return "-" if v is None else format(v, spec) if isinstance(v, float) else str(v)


def table(rows: list[dict]) -> str:
    """A plain-text table of per-bag metrics."""
    head = ("bag", "method", "manual", "auto", "seq", "manual/seq", "s/seq", "switching s",
            "completions", "duration s")
    keys = ("manual_switches", "autonomous_switches", "sequences", "manual_switches_per_sequence",
            "seconds_per_sequence", "time_switching_s", "task_completions", "duration_s")
    lines = ["  ".join(head)]
    for r in rows:
        lines.append("  ".join([Path(r["bag"]).name, r["method"]] + [_fmt(r[k]) for k in keys]))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = OneLineParser(prog="bento evaluate", description=__doc__.split("\n\n")[0])
    ap.add_argument("bags", nargs="+", metavar="BAG", help="session bag directories (or .mcap)")
    ap.add_argument("--json", action="store_true", help="one JSON line per bag")
    ap.add_argument("--plots", metavar="DIR", help="write Figs 2-5 (PNG) here")
    ap.add_argument("--relearn", metavar="CONFIG",
                    help="switching_learner parameters (ROS parameter file) to re-learn with")
    args = ap.parse_args(argv)
    from mcap.exceptions import McapError

    from bento_control.evaluation.relearn import relearn_params
    failed = 0
    try:
        params = relearn_params(args.relearn) if args.relearn else None
    except BagError as err:
        print(f"bento evaluate: {err}", file=sys.stderr)
        return 1
    progress = Progress(len(args.bags), "evaluate") if len(args.bags) > 1 else None
    rows = []
    for path in args.bags:
        try:
            rows.append(_evaluate(path, params, args.plots))
        except (BagError, McapError, OSError, ValueError, KeyError, TypeError) as err:
            failed += 1
            text = str(err) if isinstance(err, BagError) else f"{path}: {type(err).__name__}: {err}"
            print(f"{chr(10) if progress else ''}bento evaluate: {text}", file=sys.stderr)
        if progress:
            progress.step(Path(path).name)
    if not rows:
        return 1
    if args.plots:
        from bento_control.evaluation import plots
        try:
            fig5 = plots.method_means(rows, Path(args.plots) / "fig5-method-means.png")
        except OSError as err:
            print(f"bento evaluate: {args.plots}: {err}", file=sys.stderr)
            return 1
    if args.json:
        for r in rows:
            print(json.dumps(r))
        return 1 if failed else 0
    print(table(rows))
    for r in rows:
        if "relearn" in r:
            tot = r["relearn"]["totals"]
            print(f"{Path(r['bag']).name}: re-learned ranking would need {tot['relearned']} "
                  f"switches, the static list {tot['static']}, the user made {tot['made']} "
                  f"over {len(r['relearn']['sequences'])} sequences")
    if args.plots:
        print(f"figures in {args.plots} (per bag: fig2/fig3/fig4; {fig5.name})")
    return 1 if failed else 0


def _evaluate(path: str, params: dict | None, plots_dir: str | None) -> dict:
    """One bag's row (and figures)."""
    from bento_control.evaluation import metrics, recording, relearn
    s = recording.load(path)
    if s.skipped:  # bad input recorded beside the session's own (docs/evaluation.md)
        print(f"bento evaluate: {Path(s.path).name}: left out {sum(s.skipped.values())} messages "
              f"no node would have used: " + ", ".join(
                  f"{t} [{k}]={n}" for (t, k), n in sorted(s.skipped.items())), file=sys.stderr)
    row = metrics.metrics(s)
    if params is not None:
        row["relearn"] = relearn.relearn(s, params)
    if plots_dir:
        from bento_control.evaluation import plots
        out = Path(plots_dir)
        name = Path(s.path).name
        row["plots"] = [str(plots.sequence_costs(s, out / f"{name}-fig4-sequences.png"))]
        if len(s.decision):
            row["plots"].append(str(plots.predictions(s, out / f"{name}-fig2-predictions.png")))
            row["plots"].append(str(plots.visit_predictions(metrics.visits(s),
                                                            out / f"{name}-fig3-visits.png")))
    return row


if __name__ == "__main__":
    sys.exit(main())
