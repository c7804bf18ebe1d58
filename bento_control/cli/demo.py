"""``bento demo``: both GVF sets learning a scripted switching task
(:func:`bento_learning.tools.demo.run`), one line per switching span.

    bento demo [--seed S] [--ticks N] [--threshold P]

The threshold's default is the predictor's, from config/paper.yaml.
"""
from __future__ import annotations

import sys

from bento_control.cli.args import OneLineParser
from bento_control.graph.config import effective
from bento_control.paths import config_file
from bento_learning.tools.demo import run
from bento_control.graph.nodes import NODE_OF


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(prog="bento demo",
                           description=__doc__.split("\n")[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--ticks", type=int, default=3600,
                        help="20 Hz steps (default 3600 = 3 min)")
    threshold = effective([config_file("paper")], NODE_OF["predictor"], "threshold")
    parser.add_argument("--threshold", type=float, default=threshold,
                        help="the autonomous-switch threshold (default: config/paper.yaml's, "
                        "%(default)s)")
    args = parser.parse_args(argv)
    spans = run(args.seed, args.ticks, args.threshold)
    print(f"{'t (s)':>7}  {'from':<9} {'ranked first':<13} {'moved next':<11} "
          f"{'switch pred':>11}  auto-switch?")
    for s in spans:
        mark = "yes" if s["would_switch"] else "no"
        print(f"{s['t_s']:7.2f}  {s['from']:<9} {s['predicted_next']:<13} {s['actual_next']:<11} "
              f"{s['switch_prediction']:11.3f}  {mark}")
    later = spans[len(spans) // 2:]
    right = sum(s["predicted_next"] == s["actual_next"] for s in later)
    auto = sum(s["would_switch"] for s in later)
    print(f"second half of the session ({len(later)} switching spans): ranking right in "
          f"{right}, switch prediction above {args.threshold} in {auto}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
