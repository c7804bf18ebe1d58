"""A third host's ordinary rclpy node (run by test_netns.py in its own namespace): it
publishes velocity commands for the shoulder at 10 Hz and reports, as one JSON line, the
other nodes it saw and the most subscribers its command publisher matched.

    python netns_probe.py DURATION_S [--until-matched N]

The ROS environment (ROS_DOMAIN_ID, ROS_STATIC_PEERS, a profiles file or none) is the
caller's. ``--until-matched N``: stop 8 s after the publisher first matched N subscribers
(a subscriber that matched knows this publisher, so its node's source check sees it)."""
import json
import sys
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState

from bento_control.graph import topics
from bento_control.ros.common import STEP_QOS


def main() -> None:
    duration = float(sys.argv[1])
    until_matched = int(sys.argv[sys.argv.index("--until-matched") + 1]) \
        if "--until-matched" in sys.argv else 0
    rclpy.init(args=[])
    node = rclpy.create_node("intruder")
    pub = node.create_publisher(JointState, topics.VELOCITY_COMMAND, STEP_QOS)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    seen, most, sent, matched_at = set(), 0, 0, None
    end = time.monotonic() + duration
    next_send = time.monotonic()
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.02)
        now = time.monotonic()
        if now >= next_send:
            msg = JointState()
            msg.header.stamp = node.get_clock().now().to_msg()
            msg.name, msg.velocity = ["shoulder"], [1.0]
            msg.position, msg.effort = [float("nan")], [float("nan")]
            pub.publish(msg)
            sent += 1
            next_send = now + 0.1
            seen |= {n for n, _ in node.get_node_names_and_namespaces()} - {"intruder"}
            most = max(most, pub.get_subscription_count())
            if until_matched and most >= until_matched and matched_at is None:
                matched_at = now
            if matched_at is not None and now - matched_at > 8.0:
                break
    print(json.dumps({"nodes_seen": sorted(seen), "most_subscribers": most, "sent": sent}),
          flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()
