"""``bento bench experiments [--seeds K] [--trials T] [--duration S] [--subset-seeds K] [--json]``:
how fast whole experiments run (prints numbers).

``compare_s``: wall s of ``bento experiment compare --trials T --duration S --seeds K``
(default 4 × 180 s × 20 seeds: 320 sessions, 16 h of arm time, each recorded and
evaluated from its bag), as one command with its default workers (one per core), start-up,
table and figures included; ``arm_x_realtime``: simulated arm time / ``compare_s``;
``sessions_per_min``. ``speedup_2_workers``: the sessions' throughput (from the workers
up to the last session's row: start-up, table and figures left out) of the same comparison
on a subset (one trial, ``--subset-seeds`` seeds: 32 sessions) with ``--workers 2`` over
``--workers 1``; ``speedup_2_workers_whole_command``: the same for the whole commands.
Targets on a 2-core machine: ``compare_s`` <= 900 and ``speedup_2_workers`` >= 1.7.
"""
from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time

from bento_control.cli.args import OneLineParser, print_result, results_option, save_results
from bento_control.launch.run import end_sessions_on_termination

TARGETS = {"compare_s": 900.0, "speedup_2_workers": 1.7}


def timed_compare(out: str, trials: int, duration: float, seeds: int,
                  workers: int | None = None) -> tuple[float, dict]:
    """(wall s, JSON result) of one ``bento experiment compare`` process; its progress bar
    goes to this stderr."""
    argv = [sys.executable, "-m", "bento_control.cli.main", "experiment", "compare",
            "--trials", str(trials), "--duration", f"{duration:g}", "--seeds", str(seeds),
            "--json", "--out", out]
    if workers is not None:
        argv += ["--workers", str(workers)]
    start = time.monotonic()
    r = subprocess.run(argv, stdout=subprocess.PIPE, text=True)
    wall = time.monotonic() - start
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(argv[3:])} exited with {r.returncode}")
    return wall, json.loads(r.stdout)


def main(argv: list[str] | None = None) -> int:
    ap = OneLineParser(prog="bento bench experiments", description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--trials", type=int, default=4)
    ap.add_argument("--duration", type=float, default=180.0, metavar="S")
    ap.add_argument("--subset-seeds", type=int, default=8, metavar="K",
                    help="seeds of the one-trial subset timed with 1 and 2 workers")
    ap.add_argument("--keep", metavar="DIR",
                    help="keep the comparison's output (manifest, table, bags) here")
    ap.add_argument("--json", action="store_true")
    results_option(ap)
    args = ap.parse_args(argv)
    end_sessions_on_termination()
    out: dict = {}
    try:
        with tempfile.TemporaryDirectory(prefix="bento-bench-experiments-") as tmp:
            wall, result = timed_compare(args.keep or f"{tmp}/full", args.trials, args.duration,
                                         args.seeds)
            n = len(result["sessions"])
            arm_s = sum(s["duration_s"] for s in result["sessions"])
            out |= {"sessions": n, "failed": len(result["failed"]), "compare_s": round(wall, 1),
                    "arm_x_realtime": round(arm_s / wall, 1),
                    "sessions_per_min": round(n / wall * 60, 1)}
            _, one = timed_compare(f"{tmp}/w1", 1, args.duration, args.subset_seeds, 1)
            _, two = timed_compare(f"{tmp}/w2", 1, args.duration, args.subset_seeds, 2)
            one_s, two_s = one["timing"]["sessions_s"], two["timing"]["sessions_s"]
            out |= {"subset_sessions": len(one["sessions"]), "subset_1_worker_s": one_s,
                    "subset_2_workers_s": two_s, "speedup_2_workers": round(one_s / two_s, 2),
                    "speedup_2_workers_whole_command": round(one["timing"]["wall_s"] /
                                                             two["timing"]["wall_s"], 2)}
    except RuntimeError as err:
        print(f"bento bench experiments: {err}", file=sys.stderr)
        return 1
    full = (args.seeds, args.trials, args.duration) == (20, 4, 180.0)
    out["targets_met"] = {k: (out[k] <= v if k == "compare_s" else out[k] >= v)
                          for k, v in TARGETS.items()} if full else None
    save_results(args, out)
    print_result(out, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
