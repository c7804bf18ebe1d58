"""A load generator for the recorder bench: ``python -m bento_control.bench.bag_publisher``.

Publishes ``rate`` JointState messages per second (five joints, like the arm's) spread over
``topics`` topics under ``/bento/bench/<name>/``, STEP_QOS, for ``duration`` s once every
topic has ``subscribers`` subscribers; then prints one JSON line ``{topic: sent}``.
"""
from __future__ import annotations

import argparse
import json
import sys
import time

import rclpy
from sensor_msgs.msg import JointState

from bento_control.ros.common import STEP_QOS, joint_array
from bento_sim.joints import JOINTS


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bento_control.bench.bag_publisher")
    ap.add_argument("--name", default="p0")
    ap.add_argument("--rate", type=float, required=True, help="messages/s over all topics")
    ap.add_argument("--topics", type=int, default=3)
    ap.add_argument("--duration", type=float, default=3.0, help="s")
    ap.add_argument("--subscribers", type=int, default=1)
    ap.add_argument("--timeout", type=float, default=20.0, help="s to wait for subscribers")
    args = ap.parse_args(argv)
    rclpy.init(args=[])
    node = rclpy.create_node(f"bench_pub_{args.name}")
    try:
        pubs = [node.create_publisher(JointState, f"/bento/bench/{args.name}/t{i}", STEP_QOS)
                for i in range(args.topics)]
        deadline = time.monotonic() + args.timeout
        while any(p.get_subscription_count() < args.subscribers for p in pubs):
            if time.monotonic() > deadline:
                print(f"bench_node: no subscriber within {args.timeout} s", file=sys.stderr)
                return 1
            time.sleep(0.01)
        sent = [0] * len(pubs)
        period = 1.0 / args.rate
        start = time.monotonic()
        k = 0
        while (now := time.monotonic()) - start < args.duration:
            due = start + k * period
            if due > now:
                time.sleep(due - now)
            i = k % len(pubs)
            pubs[i].publish(joint_array(time.time_ns(), JOINTS, range(5), range(5), range(5)))
            sent[i] += 1
            k += 1
        for p in pubs:
            p.wait_for_all_acked(rclpy.duration.Duration(seconds=5.0))
        print(json.dumps({p.topic_name: n for p, n in zip(pubs, sent)}))
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
