"""``bento bench dxl``: the Dynamixel bus on the servo-bus emulator, and the driver in the graph
(not a test; prints numbers).

    bento bench dxl [--ticks N] [--duration S] [--json]

``tick_ms_p50``/``tick_ms_p99``: one driver tick (group bulk read of all five servos + group
sync write of all five goals, through dynamixel-sdk) at 1 Mbaud on the emulator's pty, ticked
every 50 ms; ``tick_share_of_period``: p99 / 50 ms. ``lost_reply_ms_p50``/``max``: a bulk read
whose first servo does not answer. ``graph_command_to_goal_ms_p50``/``p99``: in a real-time
``bento launch --arm dxl-emulated`` session with the simulated user, the user command's stamp
→ the goal written to the servos (the driver's own diagnostics in the bag), and the driver's
tick in the graph.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bento_control.cli.args import OneLineParser, results_option, save_results
from bento_control.core.dxl_arm import BusError, DxlArm
from bento_control.devices.dxl import DxlBus
from bento_control.evaluation import recording
from bento_control.graph.topics import DIAGNOSTICS_TOPIC
from bento_sim.description import load

PERIOD_S = 0.05


def bus_numbers(ticks: int) -> dict:
    arm = load()
    with tempfile.TemporaryDirectory(prefix="bento-bench-dxl-") as tmp:
        emu = subprocess.Popen([sys.executable, "-m", "bento_sim.dxl_emulator",
                                "--quit-on-stdin-eof"], text=True,
                               stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                               stderr=open(Path(tmp) / "emulator.log", "w"))
        try:
            bus = DxlBus(emu.stdout.readline().strip(), arm.baud, arm)
            driver = DxlArm(bus, arm, arm.horizon_s)
            driver.start()
            times, next_t = [], time.monotonic()
            for k in range(ticks):
                command = {"shoulder": 0.5 if (k // 40) % 2 else -0.5}
                t = time.perf_counter()
                driver.tick(command)
                times.append(time.perf_counter() - t)
                next_t += PERIOD_S
                time.sleep(max(0.0, next_t - time.monotonic()))
            emu.stdin.write("drop 1\n")
            emu.stdin.flush()
            emu.stdout.readline()
            lost = []
            for _ in range(20):
                t = time.perf_counter()
                try:
                    bus.read()
                except BusError:
                    lost.append(time.perf_counter() - t)
            stale = driver.counts["stale_ticks"]
            bus.close()
        finally:
            emu.terminate()
            emu.wait(10)
    ms = 1e3 * np.array(times)
    return {"ticks": ticks, "baud": arm.baud, "tick_ms_p50": round(float(np.percentile(ms, 50)), 3),
            "tick_ms_p99": round(float(np.percentile(ms, 99)), 3),
            "tick_ms_max": round(float(ms.max()), 3),
            "tick_share_of_period": round(float(np.percentile(ms, 99)) / (1e3 * PERIOD_S), 4),
            "stale_ticks": stale,
            "lost_reply_ms_p50": round(1e3 * float(np.median(lost)), 3) if lost else None,
            "lost_reply_ms_max": round(1e3 * max(lost), 3) if lost else None}


def graph_numbers(duration: float) -> dict:
    with tempfile.TemporaryDirectory(prefix="bento-bench-dxl-") as tmp:
        env = os.environ | {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
        out = subprocess.run([sys.executable, "-m", "bento_control.cli.main", "launch", "--arm",
                              "dxl-emulated", "--duration", str(duration), "--bag-dir", tmp,
                              "--json"], env=env, capture_output=True, text=True)
        if out.returncode != 0:
            raise RuntimeError(f"bento launch --arm dxl-emulated failed:\n{out.stderr[-2000:]}")
        summary = json.loads(out.stdout.strip().splitlines()[-1])
        last = {}
        for _, msg, _ in recording.open_bag(summary["bag"]).decoded([DIAGNOSTICS_TOPIC]):
            for status in msg.status:
                if status.name.startswith("arm_dxl"):
                    last = {v.key: v.value for v in status.values}
    pick = {"command_to_goal_ms_p50": "graph_command_to_goal_ms_p50",
            "command_to_goal_ms_p99": "graph_command_to_goal_ms_p99",
            "tick_ms_p50": "graph_tick_ms_p50", "tick_ms_p99": "graph_tick_ms_p99",
            "stale_ticks": "graph_stale_ticks", "ticks": "graph_ticks"}
    return {new: float(last[old]) for old, new in pick.items() if old in last} | {
        "graph_duration_s": duration, "graph_task_completions": summary["task_completions"]}


def main(argv: list[str] | None = None) -> int:
    ap = OneLineParser(prog="bento bench dxl", description=__doc__.split("\n\n")[0])
    ap.add_argument("--ticks", type=int, default=400, help="bus ticks at 20 Hz (default 400)")
    ap.add_argument("--duration", type=float, default=30.0, metavar="S",
                    help="s of the real-time session through the graph (0: skip it)")
    ap.add_argument("--json", action="store_true")
    results_option(ap)
    args = ap.parse_args(argv)
    result = bus_numbers(args.ticks) | (graph_numbers(args.duration) if args.duration > 0 else {})
    save_results(args, result)
    if args.json:
        print(json.dumps(result))
    else:
        for k, v in result.items():
            print(f"{k:32s} {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
