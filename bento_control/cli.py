"""The ``bento`` command: one entry point for the project's verbs.

    bento bench [--json] ...    time one learning tick (see bento_learning.bench)
    bento demo ...              show the learners on a scripted task (bento_learning.demo)
    bento session ...           a whole simulated session without ROS (bento_control.session_cli)
    bento bag info|recover PATH rosbag2-compatible MCAP bags (bento_control.bag)

Verbs are imported only when used, so ``bento --help`` is fast and ROS-free.
"""
from __future__ import annotations

import argparse
import importlib
import signal
import sys

#: verb -> (module with ``main(argv) -> int``, one-line help)
VERBS = {
    "bench": ("bento_learning.bench", "time one full learning tick against a dense reference"),
    "demo": ("bento_learning.demo", "show both GVF sets learning a scripted switching task"),
    "bag": ("bento_control.bag.cli", "bag info / recover (rosbag2-compatible MCAP)"),
    "launch": ("bento_control.launch", "start, supervise and record the whole graph; print a summary"),
    "evaluate": ("bento_control.evaluate_cli", "metrics, figures and a re-learning counterfactual from bags"),
    "experiment": ("bento_control.experiment_cli", "the paper's Experiments 1 (unlearning) and 2 (compare), from bags"),
    "session": ("bento_control.session_cli", "a whole simulated session without ROS (quick studies, figures)"),
}


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    signal.signal(signal.SIGPIPE, signal.SIG_DFL)  # `bento ... | head` ends quietly
    parser = argparse.ArgumentParser(
        prog="bento", description="bento_switching: adaptive and autonomous switching.",
        epilog="Run 'bento VERB --help' for a verb's options.")
    parser.add_argument("verb", choices=sorted(VERBS), metavar="VERB",
                        help="; ".join(f"{v}: {h}" for v, (_, h) in VERBS.items()))
    parser.add_argument("args", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)
    ns = parser.parse_args(argv[:1])
    module = importlib.import_module(VERBS[ns.verb][0])
    return int(module.main(argv[1:]) or 0)


if __name__ == "__main__":
    sys.exit(main())
