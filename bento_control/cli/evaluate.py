"""``bento evaluate BAG... [--json] [--plots DIR] [--relearn CONFIG]``: metrics from bags.

``bento evaluate DIR``: DIR a study folder (``bento study run --out``) or one subject's
folder in it: per subject and method, the means over the done trials (95 % intervals over
trials), aborted or e-stopped attempts listed; for a study, per method the mean of the
subjects' means (95 % intervals over subjects); ``--plots DIR``: Figs 4-5 per subject.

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
    ap.add_argument("bags", nargs="+", metavar="BAG",
                    help="session bag directories (or .mcap), or study/subject folders")
    ap.add_argument("--json", action="store_true",
                    help="one JSON line per bag (folders: one JSON document)")
    ap.add_argument("--plots", metavar="DIR", help="write Figs 2-5 (PNG) here")
    ap.add_argument("--relearn", metavar="CONFIG",
                    help="switching_learner parameters (ROS parameter file) to re-learn with")
    args = ap.parse_args(argv)
    from mcap.exceptions import McapError

    from bento_control.study.evaluation import is_bag
    folders = [p for p in args.bags if Path(p).is_dir() and not is_bag(Path(p))]
    if folders:
        return _study_main(args, folders)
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
                                                            out / f"{name}-fig3-visits.png",
                                                            s.switch_threshold)))
    return row


def _study_main(args, folders: list[str]) -> int:
    """``bento evaluate DIR...``: a subject folder's table, or a study folder's (each
    subject's and the study's); ``--plots``: Figs 4 (done trials) and 5 per subject."""
    from mcap.exceptions import McapError

    from bento_control.study import evaluation as study

    def fail(text: str) -> int:
        print(f"bento evaluate: {text}", file=sys.stderr)
        return 1
    if len(folders) < len(args.bags):
        bags = [p for p in args.bags if p not in folders]
        return fail(f"{bags[0]}: give bags or study/subject folders, not both")
    if args.relearn:
        return fail("--relearn evaluates bags, not study folders")
    found = []
    for folder in folders:
        try:
            f = study.find(folder)
        except study.StudyEvalError as err:
            return fail(str(err))
        for text in f.errors:
            print(f"bento evaluate: {text}", file=sys.stderr)
        if not f.trials:
            return fail(f"{folder}: no study trials (bags with subject metadata) found")
        if f.ordinary:
            print(f"bento evaluate: {folder}: left out {len(f.ordinary)} bag(s) without subject "
                  f"metadata (not study trials): "
                  + ", ".join(p.name for p in f.ordinary[:3])
                  + (", ..." if len(f.ordinary) > 3 else ""), file=sys.stderr)
        found.append(f)
    failed = sum(len(f.errors) for f in found)
    paths = [p for f in found for p in f.trials]
    progress = Progress(len(paths), "evaluate") if len(paths) > 1 else None
    rows = []
    for path in paths:
        try:
            rows.append(_trial(path, args.plots))
        except (BagError, McapError, OSError, ValueError, KeyError, TypeError) as err:
            failed += 1
            text = str(err) if isinstance(err, BagError) else f"{path}: {type(err).__name__}: {err}"
            print(f"{chr(10) if progress else ''}bento evaluate: {text}", file=sys.stderr)
        if progress:
            progress.step(path.name)
    if not rows:
        return 1
    doc = study.report(rows, any(f.kind == "study" for f in found) or len(found) > 1)
    doc["folders"] = [str(f.path) for f in found]
    doc["ordinary"] = [str(p) for f in found for p in f.ordinary]
    if args.plots:
        from bento_control.evaluation import plots
        for code, s in doc["subjects"].items():
            done = [r for r in s["rows"] if r["outcome"] == "done"]
            if done:
                out = Path(args.plots) / study.folder_name(code) / "fig5-method-means.png"
                try:
                    s["plots"] = [str(plots.method_means(done, out))]
                except OSError as err:
                    return fail(f"{out}: {err}")
    if args.json:
        print(json.dumps(doc, indent=1))
        return 1 if failed else 0
    print(study.text(doc), end="")
    if args.plots:
        print(f"\nfigures in {args.plots}/<subject>/ (per done trial: fig4; "
              "fig5-method-means.png)")
    return 1 if failed else 0


def _trial(path: Path, plots_dir: str | None) -> dict:
    """One study trial's row (and, done, its Fig 4 under ``plots_dir/<subject>/``)."""
    from bento_control.evaluation import recording
    from bento_control.study import evaluation as study
    try:
        s = recording.load(path)
    except BagError:  # an attempt stopped before its first step is listed, not averaged
        if (row := study.unstepped_row(path)) is None:
            raise
        return row
    row = study.trial_row(s)
    if plots_dir and row["outcome"] == "done":
        from bento_control.evaluation import plots
        out = Path(plots_dir) / study.folder_name(row["subject"].get("code", ""))
        fig4 = out / f"{Path(s.path).name}-fig4-sequences.png"
        row["plots"] = [str(plots.sequence_costs(s, fig4))]
    return row


if __name__ == "__main__":
    sys.exit(main())
