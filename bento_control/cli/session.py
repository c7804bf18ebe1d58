"""``bento session``: a whole session without ROS (bento_control.engine.loop), for quick studies.

    bento session [--task experiment1|experiment2] [--method static|adaptive|autonomous]
                  [--feedback] [--seconds S] [--seeds 0-9] [--position-noise SD]
                  [--plot FILE.png] [--json]

Prints, per seed, switches, sequences and (Experiment 1 with autonomous switching) the
manual visits at the right end before the first automatic switch there and the number of
automatic switches the user corrected there. ``--plot`` draws the first seed's deciding
prediction against the threshold, the switches and the vibration.
"""
from __future__ import annotations

import argparse
import json
import sys


def parse_seeds(text: str) -> list[int]:
    out: list[int] = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out += list(range(int(a), int(b) + 1)) if b else [int(a)]
    return out


def plot(result, path: str, threshold: float = 0.3) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    tr = result.trace
    t = tr["t"]
    fig, (ax, bx) = plt.subplots(2, 1, sharex=True, figsize=(10, 5), height_ratios=[3, 1])
    ax.plot(t, tr["prediction"], lw=1, label="switch prediction (last-moved joint's GVF)")
    ax.axhline(threshold, color="k", ls="--", lw=0.8, label=f"threshold {threshold}")
    events = result.controller.list.events
    auto = [e.t for e in events if e.kind == "auto"]
    manual = [e.t for e in events if e.kind == "manual"]
    ax.plot(auto, [1.02] * len(auto), "v", color="tab:red", label="automatic switch")
    ax.plot(manual, [-0.04] * len(manual), "|", color="tab:gray", label="manual switch")
    ax.set_ylim(-0.1, 1.1)
    ax.set_ylabel("prediction")
    ax.legend(loc="upper left", fontsize=8, ncol=2)
    bx.plot(t, tr["vibration"], color="tab:purple", lw=1)
    bx.set_ylabel("vibration")
    bx.set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="bento session", description=__doc__.split("\n")[0])
    parser.add_argument("--task", default="experiment1", choices=["experiment1", "experiment2"])
    parser.add_argument("--method", default="autonomous", choices=["static", "adaptive", "autonomous"])
    parser.add_argument("--feedback", action="store_true")
    parser.add_argument("--seconds", type=float, default=600.0)
    parser.add_argument("--seeds", default="0")
    parser.add_argument("--position-noise", type=float, default=0.0,
                        help="std of joint position measurement noise (rad; gripper m)")
    parser.add_argument("--plot")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    from bento_control.engine.loop import learn_and_unlearn, run
    rows = []
    for i, seed in enumerate(parse_seeds(args.seeds)):
        r = run(args.task, args.seconds, seed, method=args.method, feedback=args.feedback,
                position_noise=args.position_noise)
        events = r.controller.list.events
        row = {"seed": seed, "duration_s": round(r.trace["t"][-1] + 0.05, 2),
               "manual_switches": sum(e.kind == "manual" for e in events),
               "autonomous_switches": sum(e.kind == "auto" for e in events),
               "sequences": len(r.controller.list.sequences.done),
               "repetitions": r.user.repetitions, "done": r.user.done}
        if args.task == "experiment1" and args.method == "autonomous":
            row["visits_to_learn"], row["corrections_to_unlearn"] = learn_and_unlearn(r)
        rows.append(row)
        print(json.dumps(row) if args.json else
              "  ".join(f"{k}={v}" for k, v in row.items()), flush=True)
        if i == 0 and args.plot:
            plot(r, args.plot)
    return 0


if __name__ == "__main__":
    sys.exit(main())
