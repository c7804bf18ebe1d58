"""``bento bench graph [--json]``: the whole launched graph, timed (prints numbers).

``lockstep_x_realtime``: a recorded lockstep session of ``--duration`` simulated s
(default 180) per wall s, graph start-up excluded; ``lockstep_x_realtime_no_record`` the
same without the recorder; ``evaluate_s``: ``bento evaluate`` of that bag; ``latency_p50_ms``
/ ``latency_p99_ms``: in a real-time session, the arm node's receipt of a velocity command
minus the header stamp of the user command it answers; ``rss_mb``: resident memory of all
node processes of the recorded session at its end, every page counted once (summed PSS);
``rss_sum_mb``: their RSS summed (shared libraries counted in every process).
"""
from __future__ import annotations

import sys
import tempfile
import time

from bento_control.cli.args import OneLineParser, print_result
from bento_control.cli.launch import end_sessions_on_termination, run_session


def _run(argv: list[str]) -> dict:
    return run_session(argv + ["--json"])


def main(argv: list[str] | None = None) -> int:
    ap = OneLineParser(prog="bento bench graph", description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--duration", type=float, default=180.0, help="simulated s per lockstep run")
    ap.add_argument("--real-time-duration", type=float, default=20.0, help="s of the latency run")
    ap.add_argument("--domain-id", type=int, default=None)
    args = ap.parse_args(argv)
    end_sessions_on_termination()
    dom = [] if args.domain_id is None else ["--domain-id", str(args.domain_id)]
    with tempfile.TemporaryDirectory(prefix="bento-graph-bench-") as tmp:
        base = ["--bag-dir", tmp, *dom]
        rec = _run(base + ["--duration", str(args.duration), "--label", "bench"])
        t0 = time.perf_counter()
        from bento_control.evaluation import metrics, recording
        metrics.metrics(recording.load(rec["bag"]))
        evaluate_s = time.perf_counter() - t0
        plain = _run(base + ["--duration", str(args.duration), "--no-record"])
        rt = _run(base + ["--duration", str(args.real_time_duration), "--real-time", "--label", "rt"])
        diag = [kv for topic, msg, _ in recording.open_bag(rt["bag"]).decoded(["/diagnostics"])
                for kv in [recording.key_values(msg)] if "latency_p99_ms" in kv]
    if not diag:
        print("bento bench graph: the real-time session reported no latency", file=sys.stderr)
        return 1
    out = {"lockstep_x_realtime": rec["x_realtime"], "lockstep_x_realtime_no_record": plain["x_realtime"],
           "evaluate_s": round(evaluate_s, 3), "latency_p50_ms": float(diag[-1]["latency_p50_ms"]),
           "latency_p99_ms": float(diag[-1]["latency_p99_ms"]), "latency_n": int(diag[-1]["latency_n"]),
           "rss_mb": rec["graph_rss_mb"], "rss_sum_mb": rec["graph_rss_sum_mb"],
           "duration_s": args.duration}
    print_result(out, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
