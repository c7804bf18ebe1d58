"""Study trials on the launched graph, each scenario in a process of its own, as
``bento study run`` runs them (its first ROS participant is the launcher's, with the
project's Fast DDS profile): ``python -m test.study_graph_probe SCENARIO OUT`` prints one
JSON line for test/test_study_console.py, which checks the bags.

estop  a real-time trial e-stopped the first time the arm moves after 2 s
dxl    the same on the emulated Dynamixel arm, e-stopped at 2 s (torque off)
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

from bento_control.graph.plan import plan
from bento_control.study.graph_trial import GraphTrial


def estop(out: Path) -> dict:
    bag = out / "graph-estop"
    trial = GraphTrial(plan("static", "sim_user", False, 5, 40.0, bag, True), bag, bag)
    seen = {}

    def tick(t: GraphTrial) -> None:
        st = t.status()
        if not t.ended and st.t_s >= 2.0 and st.moving:
            seen["at"] = st.t_s
            t.estop()
        elif not t.ended and st.t_s >= 30.0:
            t.end("done")
    summary = trial.run(tick)
    return {"bag": str(bag), "outcome": trial.outcome, "moving_at": seen.get("at"),
            "interrupted": summary["interrupted"]}


def dxl(out: Path) -> dict:
    from bento_control.launch.emulator import emulated_bus
    bag, logs = out / "dxl-estop", out / "dxl-estop.logs"
    with emulated_bus(logs) as port:
        p = plan("static", "sim_user", False, 5, 40.0, bag, True, arm="dxl-emulated", port=port)
        trial = GraphTrial(p, bag, bag, torque_off=True)
        trial.run(lambda t: t.estop() if not t.ended and t.status().t_s >= 2.0 else None)
    return {"bag": str(bag), "outcome": trial.outcome, "message": trial.estop_message,
            "emulator_log": str(logs / "dxl_emulator.jsonl")}


if __name__ == "__main__":
    scenario, out = sys.argv[1], Path(sys.argv[2])
    print(json.dumps({"estop": estop, "dxl": dxl}[scenario](out)))
