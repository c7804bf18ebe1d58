"""Does a publisher killed with SIGKILL mid-stream spoil a subscriber's shared-memory port? (a
measurement for docs/testing.md's flakes table, not a test). One long-lived subscriber (as a
test module's probe) and publishers started one after another (as the node processes), each
killed while publishing in a tight loop; a later publisher must still reach the subscriber.
One line per round; stops at the first round whose publisher got nothing through in 30 s.

    sudo ROUNDS=80 .venv/bin/python test/shm_kill.py [SEED]

Runs in its own /dev/shm and network namespace (our local profile, range LOCALHOST), so
nothing else on the host is touched.
"""
import os
import random
import signal
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def publish(tag: str) -> None:
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String
    rclpy.init()
    n = rclpy.create_node("shm_kill_pub")
    p = n.create_publisher(String, "shm_kill", QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    k = 0
    while True:
        p.publish(String(data=f"{tag} {k}" + "x" * 200))
        k += 1
        if k % 50 == 0:
            rclpy.spin_once(n, timeout_sec=0)


def main(seed: int) -> None:
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String
    rclpy.init()
    n = rclpy.create_node("shm_kill_sub")
    got: dict[str, int] = {}

    def count(m) -> None:
        tag = m.data.split()[0]
        got[tag] = got.get(tag, 0) + 1
    s = n.create_subscription(String, "shm_kill", count, QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    rng = random.Random(seed)
    for r in range(int(os.environ.get("ROUNDS", "60"))):
        tag = f"r{r}"
        pub = subprocess.Popen([sys.executable, __file__, "--publish", tag])
        t0 = time.monotonic()
        while got.get(tag, 0) < 20 and time.monotonic() - t0 < 30:
            rclpy.spin_once(n, timeout_sec=0.05)
        first, ok = time.monotonic() - t0, got.get(tag, 0) >= 20
        end = time.monotonic() + (rng.uniform(0.05, 0.5) if ok else 0)
        while time.monotonic() < end:  # receiving, then killed mid-stream
            rclpy.spin_once(n, timeout_sec=0.01)
        pub.send_signal(signal.SIGKILL)
        pub.wait()
        print(f"round {r}: {'ok' if ok else 'NOTHING'} received={got.get(tag, 0)} in {first:.1f} s, "
              f"matched={s.get_publisher_count()} load={os.getloadavg()[0]:.1f}", flush=True)
        if not ok:
            break


if __name__ == "__main__":
    if sys.argv[1:2] == ["--publish"]:
        publish(sys.argv[2])
    elif not os.environ.get("IN_NS"):
        inner = f"mount -t tmpfs tmpfs /dev/shm && ip link set lo up && exec {sys.executable} {__file__} " \
                + " ".join(sys.argv[1:])
        env = os.environ | {"IN_NS": "1", "ROS_DOMAIN_ID": "9", "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
                            "ROS_LOG_DIR": tempfile.mkdtemp(prefix="shm-kill-log-"),
                            "FASTRTPS_DEFAULT_PROFILES_FILE": os.path.join(ROOT, "config", "fastdds.xml")}
        os.execvpe("unshare", ["unshare", "-m", "-n", "--propagation", "private", "sh", "-c", inner], env)
    else:
        main(int(sys.argv[1]) if sys.argv[1:] else 0)
