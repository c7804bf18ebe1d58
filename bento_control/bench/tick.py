"""``bento bench``: one full learning tick timed against a dense reference
(:func:`bento_learning.tools.bench.run`; exit 1 if their predictions differ).

    bento bench [--ticks N] [--dense-ticks N] [--seed S] [--json]
"""
from __future__ import annotations

import json
import sys

from bento_control.cli.args import OneLineParser, results_option, save_results
from bento_learning.tools.bench import TOLERANCE, run


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(prog="bento bench", description=__doc__.split("\n")[0])
    parser.add_argument("--ticks", type=int, default=3600, help="sparse ticks (default 3600)")
    parser.add_argument("--dense-ticks", type=int, default=50,
                        help="dense reference ticks (default 50)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true", help="print one JSON line")
    results_option(parser)
    args = parser.parse_args(argv)
    if args.ticks < 1 or not 1 <= args.dense_ticks <= args.ticks:
        parser.error("need --ticks >= 1 and 1 <= --dense-ticks <= --ticks")
    if not args.json:
        print(f"bench: {args.ticks} sparse ticks, {args.dense_ticks} dense reference ticks "
              f"(the dense part takes a few seconds)...", file=sys.stderr)
    r = run(args.ticks, args.dense_ticks, args.seed)
    ok = r["max_prediction_error"] <= TOLERANCE
    save_results(args, r | {"ok": ok})
    if args.json:
        print(json.dumps(r | {"ok": ok}))
    else:
        print(f"learning tick (tile-code 11+13 inputs, 5-head TD(lambda) + 5-head GTD(lambda), "
              f"predict), 2^20 features, {r['ticks']} ticks:")
        print(f"  sparse:  median {r['tick_us_median']:8.1f} us   p99 {r['tick_us_p99']:8.1f} us")
        print(f"  dense:   median {r['dense_tick_us_median']:8.1f} us   "
              f"(first {r['dense_ticks']} ticks)")
        print(f"  speedup: {r['speedup']:.0f}x    state: {r['state_mb']:.1f} MB    "
              f"start-up (numba load/compile): {r['startup_s']:.2f} s")
        print(f"  active trace entries at end: TD {r['active_trace_td']}, "
              f"GTD max {r['active_trace_gtd_max']}")
        print(f"  max |sparse - dense| prediction: {r['max_prediction_error']:.2e} "
              f"({'ok' if ok else 'FAIL'}: tolerance {TOLERANCE:g})")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
