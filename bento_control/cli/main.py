"""The ``bento`` command: one entry point for the project's verbs.

    bento bench [--json] ...    time one learning tick (see bento_learning.tools.bench)
    bento demo ...              show the learners on a scripted task (bento_control.cli.demo)
    bento session ...           simulated sessions on the in-process engine (bento_control.cli.session)
    bento bag info|play|recover rosbag2-compatible MCAP bags (bento_control.bag)
    bento launch ...            the whole graph, recorded and summarised (bento_control.cli.launch)
    bento evaluate BAG...       metrics and figures from bags (bento_control.cli.evaluate)
    bento experiment ...        the paper's Experiments 1 and 2 (bento_control.cli.experiment)
    bento study run|calibrate   a study with people: protocols, calibration, console (bento_control.cli.study)
    bento arm estop             emergency stop of the Dynamixel arm (bento_control.cli.arm)
    bento topic|node ...        ros2-style introspection of the live graph (bento_control.introspect.cli)
    bento bench graph|floor|bag|arm|engine|soak|dxl|link  the graph, its messaging floor, the recorder, the arm,
                                the in-process engine against the graph, a long real-time soak,
                                the Dynamixel bus on the emulator, a two-host link

Verbs are imported only when used, so ``bento --help`` is fast and ROS-free.
"""
from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys

from bento_control.cli.args import keep_stdout_for_results
from bento_control.launch import transport

#: verb -> (module with ``main(argv) -> int``, one-line help)
VERBS = {
    "bench": ("bento_learning.tools.bench", "time one full learning tick against a dense reference"),
    "demo": ("bento_control.cli.demo", "show both GVF sets learning a scripted switching task"),
    "bag": ("bento_control.cli.bag", "bag info / play / recover (rosbag2-compatible MCAP)"),
    "launch": ("bento_control.cli.launch", "start, supervise and record the whole graph; print a summary"),
    "evaluate": ("bento_control.cli.evaluate", "metrics, figures and a re-learning counterfactual from bags"),
    "experiment": ("bento_control.cli.experiment", "the paper's Experiments 1 (unlearning) and 2 (compare), parameter sweeps; on workers, from bags"),
    "topic": ("bento_control.introspect.cli", "topic list|info|echo|hz on the live graph (like ros2 topic)"),
    "node": ("bento_control.introspect.cli", "node list|info on the live graph (like ros2 node)"),
    "session": ("bento_control.cli.session", "a whole simulated session without ROS (quick studies, figures)"),
    "study": ("bento_control.cli.study", "run a study with people (protocol, subject, EMG calibration, console); rehearse it with the simulated user"),
    "arm": ("bento_control.cli.arm", "arm estop: torque off on the real (or emulated) Bento Arm at once"),
}
#: ``bento bench WHAT``: the other benchmarks
BENCHES = {"graph": "bento_control.bench.launch_speed", "bag": "bento_control.bench.bag",
           "arm": "bento_control.bench.arm",
           "floor": "bento_control.bench.floor", "engine": "bento_control.bench.engine",
           "soak": "bento_control.bench.soak", "experiments": "bento_control.bench.experiments",
           "dxl": "bento_control.bench.dxl", "link": "bento_control.bench.link"}


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    signal.signal(signal.SIGPIPE, signal.SIG_DFL)  # `bento ... | head` ends quietly
    keep_stdout_for_results()
    # every participant of this process is configured like the graph's (config/fastdds.xml)
    transport.local_environment(os.environ)
    parser = argparse.ArgumentParser(
        prog="bento", description="bento_switching: adaptive and autonomous switching.",
        epilog="Run 'bento VERB --help' for a verb's options.")
    parser.add_argument("verb", choices=sorted(VERBS), metavar="VERB",
                        help="; ".join(f"{v}: {h}" for v, (_, h) in VERBS.items()))
    parser.add_argument("args", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)
    ns = parser.parse_args(argv[:1])
    rest = argv[1:]
    if ns.verb == "bench" and rest[:1] and rest[0] in BENCHES:  # bento bench graph|floor|bag
        return int(importlib.import_module(BENCHES[rest[0]]).main(rest[1:]) or 0)
    module = importlib.import_module(VERBS[ns.verb][0])
    run = getattr(module, f"{ns.verb}_main", module.main)  # introspect.cli: topic_main, node_main
    return int(run(rest) or 0)


if __name__ == "__main__":
    sys.exit(main())
