"""bento topic/node (bento_control.graph_cli): the pure formatting parts in-process, the
verbs as real CLI processes against a real publisher process in this test's ROS domain."""
from __future__ import annotations

import os
import re
import select
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from bento_control import graph_cli as g
from bento_control.procs import ros_env, stop

JOINTS_TOPIC = "/bento/test/joint_states"
CHATTER_TOPIC = "/bento/test/chatter"
COMMAND_TOPIC = "/bento/test/command"
BEST_EFFORT_TOPIC = "/bento/test/best_effort"
TALKER = "/bento_test/graph_cli_talker"

#: The publisher process: JointState (the graph's step QoS), String (reliable and best
#: effort) at 20 Hz, and one subscription, so node info has something in both sections.
TALKER_SCRIPT = f"""
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, String
from bento_control.node_common import STEP_QOS

rclpy.init()
node = rclpy.create_node("graph_cli_talker", namespace="/bento_test")
joints = node.create_publisher(JointState, "{JOINTS_TOPIC}", STEP_QOS)
chatter = node.create_publisher(String, "{CHATTER_TOPIC}", 10)
best_effort = node.create_publisher(String, "{BEST_EFFORT_TOPIC}", qos_profile_sensor_data)
node.create_subscription(Float64, "{COMMAND_TOPIC}", lambda m: None, 10)

def tick():
    msg = JointState(name=["shoulder", "elbow"], position=[0.5, -1.25])
    msg.header.stamp = node.get_clock().now().to_msg()
    msg.header.frame_id = "base_link"
    joints.publish(msg)
    chatter.publish(String(data="hello: world"))
    best_effort.publish(String(data="hello"))

node.create_timer(0.05, tick)
print("ready", flush=True)
try:
    rclpy.spin(node)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
"""

#: Generous for verbs that should succeed (discovery here takes 0.05-1.7 s, several seconds
#: with the batch's 22 processes on a loaded CPU); short for the ones that should fail.
FOUND_TIMEOUT = "15"
ABSENT_TIMEOUT = "1"
#: A hung CLI process fails the batch after this (s): well above FOUND_TIMEOUT plus the
#: Python and rclpy start-up of a process that shares a loaded CPU with the batch.
PROCESS_TIMEOUT = 90.0


def _env() -> dict[str, str]:
    return ros_env(int(os.environ["ROS_DOMAIN_ID"]), os.environ["ROS_LOG_DIR"])


def cli_command(*args: str) -> list[str]:
    return [sys.executable, "-m", "bento_control.graph_cli", *args]


def run_cli(*args: str, timeout: float = PROCESS_TIMEOUT) -> subprocess.CompletedProcess:
    return subprocess.run(cli_command(*args), env=_env(), capture_output=True, text=True,
                          timeout=timeout, stdin=subprocess.DEVNULL)


@pytest.fixture(scope="module")
def talker(tmp_path_factory):
    """The publisher process, started once for the module and stopped (SIGINT, then kill)."""
    log = Path(tmp_path_factory.mktemp("graph_cli")) / "talker.log"
    with open(log, "wb") as out:
        proc = subprocess.Popen([sys.executable, "-c", TALKER_SCRIPT], env=_env(),
                                stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 30
        while "ready" not in log.read_text():
            assert proc.poll() is None, f"talker exited: {log.read_text()}"
            assert time.monotonic() < deadline, "talker not ready within 30 s"
            time.sleep(0.05)
        yield proc
    finally:
        stop(proc)


#: The verbs that only read the graph, run all at once against the talker (on two CPUs the
#: batch takes ~3 s instead of ~20 s one after another). name -> argv.
BATCH = {
    "list": ["topic", "list", "--timeout", FOUND_TIMEOUT],
    "list_types": ["topic", "list", "-t", "--timeout", FOUND_TIMEOUT],
    "info": ["topic", "info", JOINTS_TOPIC, "--timeout", FOUND_TIMEOUT],
    "info_verbose": ["topic", "info", "-v", JOINTS_TOPIC, "--timeout", FOUND_TIMEOUT],
    "echo": ["topic", "echo", JOINTS_TOPIC, "--once", "--timeout", FOUND_TIMEOUT],
    "echo_string": ["topic", "echo", CHATTER_TOPIC, "--once", "--timeout", FOUND_TIMEOUT],
    "echo_field": ["topic", "echo", JOINTS_TOPIC, "--once", "--field", "name",
                   "--timeout", FOUND_TIMEOUT],
    "echo_best_effort": ["topic", "echo", CHATTER_TOPIC, "--once", "--qos-reliability",
                         "best_effort", "--field", "data", "--timeout", FOUND_TIMEOUT],
    "echo_best_effort_publisher": ["topic", "echo", BEST_EFFORT_TOPIC, "--once",
                                   "--timeout", FOUND_TIMEOUT],
    "node_list": ["node", "list", "--timeout", FOUND_TIMEOUT],
    "node_info": ["node", "info", TALKER, "--timeout", FOUND_TIMEOUT],
    "node_info_relative": ["node", "info", TALKER.lstrip("/"), "--timeout", FOUND_TIMEOUT],
    # failures: one stderr line, exit code 1
    "err_echo_absent": ["topic", "echo", "/bento/test/absent", "--timeout", ABSENT_TIMEOUT],
    "err_info_absent": ["topic", "info", "/bento/test/absent", "--timeout", ABSENT_TIMEOUT],
    "err_hz_absent": ["topic", "hz", "/bento/test/absent", "--timeout", ABSENT_TIMEOUT],
    "err_bad_name": ["topic", "echo", "bad topic"],
    "err_bad_name_slashes": ["topic", "info", "/bento//test"],
    "err_bad_field": ["topic", "echo", JOINTS_TOPIC, "--field", "nme",
                      "--timeout", FOUND_TIMEOUT],
    "err_field_of_sequence": ["topic", "echo", JOINTS_TOPIC, "--field", "name.first",
                              "--timeout", FOUND_TIMEOUT],
    "err_incompatible_qos": ["topic", "echo", BEST_EFFORT_TOPIC, "--once",
                             "--qos-reliability", "reliable", "--timeout", "2"],
    "err_node_absent": ["node", "info", "/bento_test/nobody", "--timeout", ABSENT_TIMEOUT],
    "err_bad_node_name": ["node", "info", "/bento test"],
}


@pytest.fixture(scope="module")
def out(talker) -> dict[str, subprocess.CompletedProcess]:
    with ThreadPoolExecutor(max_workers=len(BATCH)) as pool:
        futures = {name: pool.submit(run_cli, *argv) for name, argv in BATCH.items()}
        return {name: f.result() for name, f in futures.items()}


def ok(result: subprocess.CompletedProcess) -> str:
    assert result.returncode == 0, result
    assert result.stderr == "", result
    return result.stdout


# --- verbs against the talker ---------------------------------------------------------

def test_topic_list(out):
    lines = ok(out["list"]).splitlines()
    assert JOINTS_TOPIC in lines and CHATTER_TOPIC in lines and COMMAND_TOPIC in lines
    assert lines == sorted(lines)


def test_topic_list_with_types(out):
    lines = ok(out["list_types"]).splitlines()
    assert f"{JOINTS_TOPIC} [sensor_msgs/msg/JointState]" in lines
    assert f"{CHATTER_TOPIC} [std_msgs/msg/String]" in lines
    assert lines == sorted(lines)


def test_topic_info(out):
    # other verbs of the batch may be subscribed at the time
    assert re.fullmatch(r"Type: sensor_msgs/msg/JointState\nPublisher count: 1\n"
                        r"Subscription count: \d+\n", ok(out["info"]))


def test_topic_info_verbose_shows_the_publisher_and_its_qos(out):
    text = ok(out["info_verbose"])
    assert text.startswith("Type: sensor_msgs/msg/JointState\n\nPublisher count: 1\n\n"
                           "Node name: graph_cli_talker\nNode namespace: /bento_test\n")
    publisher = text.split("Subscription count")[0]
    assert "Endpoint type: PUBLISHER" in publisher
    assert "  Reliability: RELIABLE" in publisher
    assert "  Durability: TRANSIENT_LOCAL" in publisher


def test_topic_echo_once(out):
    text = ok(out["echo"])
    assert re.fullmatch(
        r"header:\n  stamp:\n    sec: \d+\n    nanosec: \d+\n  frame_id: base_link\n"
        r"name:\n- shoulder\n- elbow\nposition:\n- 0\.5\n- -1\.25\nvelocity: \[\]\n"
        r"effort: \[\]\n---\n", text), text


def test_topic_echo_quotes_strings_like_yaml(out):
    assert ok(out["echo_string"]) == "data: 'hello: world'\n---\n"


def test_topic_echo_field(out):
    assert ok(out["echo_field"]) == "- shoulder\n- elbow\n---\n"


def test_topic_echo_best_effort(out):
    assert ok(out["echo_best_effort"]) == "'hello: world'\n---\n"
    assert ok(out["echo_best_effort_publisher"]) == "data: hello\n---\n"


def test_node_list(out):
    lines = ok(out["node_list"]).splitlines()
    assert TALKER in lines
    assert lines == sorted(lines)
    # the batch's own CLI nodes are hidden (_bento_cli_<pid>) and left out
    assert not [n for n in lines if n.rsplit("/", 1)[-1].startswith("_")]


def test_node_info(out):
    text = ok(out["node_info"])
    lines = text.splitlines()
    assert lines[:3] == [TALKER, "  Subscribers:", f"    {COMMAND_TOPIC}: std_msgs/msg/Float64"]
    sections = [line for line in lines if re.fullmatch(r"  \S.*:", line)]
    assert sections == ["  Subscribers:", "  Publishers:", "  Service Servers:",
                        "  Service Clients:", "  Action Servers:", "  Action Clients:"]
    publishers = text.split("  Publishers:\n")[1].split("  Service Servers:")[0]
    assert f"    {JOINTS_TOPIC}: sensor_msgs/msg/JointState\n" in publishers
    assert f"    {CHATTER_TOPIC}: std_msgs/msg/String\n" in publishers
    assert f"    {TALKER}/get_parameters: rcl_interfaces/srv/GetParameters" in lines
    assert ok(out["node_info_relative"]) == text


@pytest.mark.parametrize("name, prog, pattern", [
    ("err_echo_absent", "bento topic echo", r"topic '/bento/test/absent' not found .*1 s"),
    ("err_info_absent", "bento topic info", r"topic '/bento/test/absent' not found .*1 s"),
    ("err_hz_absent", "bento topic hz", r"topic '/bento/test/absent' not found .*1 s"),
    ("err_bad_name", "bento topic echo", r"invalid topic name 'bad topic': .*alphanumerics.*"),
    ("err_bad_name_slashes", "bento topic info", r"invalid topic name '/bento//test': .*'/'"),
    ("err_bad_field", "bento topic echo",
     r"invalid field 'nme': sensor_msgs/msg/JointState has no field 'nme' "
     r"\(fields: header, name, position, velocity, effort\)"),
    ("err_field_of_sequence", "bento topic echo",
     r"invalid field 'name.first': 'name' is a sequence<string>, it has no fields"),
    ("err_incompatible_qos", "bento topic echo",
     r"no message on '/bento/test/best_effort' within 2 s "
     r"\(a publisher offers incompatible QoS: RELIABILITY\)"),
    ("err_node_absent", "bento node info", r"node '/bento_test/nobody' not found .*1 s"),
    ("err_bad_node_name", "bento node info", r"invalid node name '/bento test': .*"),
])
def test_errors_are_one_line(out, name, prog, pattern):
    result = out[name]
    assert result.returncode == 1, result
    assert result.stdout == ""
    assert len(result.stderr.splitlines()) == 1, result.stderr
    assert re.fullmatch(f"{re.escape(prog)}: {pattern}\n", result.stderr), result.stderr


def test_topic_hz(talker):
    result = run_cli("topic", "hz", JOINTS_TOPIC, "--count", "1", "--timeout", FOUND_TIMEOUT)
    m = re.fullmatch(r"average rate: (\d+\.\d{3})\n\tmin: \d\.\d{3}s max: \d\.\d{3}s "
                     r"std dev: \d\.\d{5}s window: (\d+)\n", ok(result))
    assert m, result.stdout
    assert abs(float(m[1]) - 20.0) < 0.15 * 20.0, result.stdout
    assert int(m[2]) >= 15


def test_echo_ends_quietly_on_ctrl_c(talker):
    proc = subprocess.Popen(cli_command("topic", "echo", CHATTER_TOPIC, "--timeout",
                                        FOUND_TIMEOUT), env=_env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, stdin=subprocess.DEVNULL)
    try:
        seen, deadline = b"", time.monotonic() + 20
        while seen.count(b"---\n") < 2:
            assert time.monotonic() < deadline, f"no messages echoed: {seen!r}"
            if select.select([proc.stdout], [], [], 0.1)[0]:
                chunk = os.read(proc.stdout.fileno(), 4096)
                assert chunk, f"echo exited: {proc.wait()} {proc.stderr.read()!r}"
                seen += chunk
        assert seen.startswith(b"data: 'hello: world'\n---\n")
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=60) == 0  # generous: a loaded machine tears DDS down slowly
        assert proc.stderr.read() == b""
    finally:
        stop(proc)
        proc.stdout.close()
        proc.stderr.close()


def test_usage_errors_exit_2():
    result = run_cli("topic", "echo")
    assert result.returncode == 2
    assert "the following arguments are required: topic" in result.stderr
    assert run_cli("graph").returncode == 2


# --- formatting and helpers, in-process -----------------------------------------------

def test_yaml_of_a_joint_state():
    from sensor_msgs.msg import JointState
    msg = JointState(name=["a", "b"], position=[1.0, 2.5e-07], effort=[float("nan")])
    msg.header.stamp.sec, msg.header.frame_id = 3, "world"
    assert g.to_yaml(g.message_to_plain(msg)) == (
        "header:\n  stamp:\n    sec: 3\n    nanosec: 0\n  frame_id: world\n"
        "name:\n- a\n- b\nposition:\n- 1.0\n- 2.5e-07\nvelocity: []\neffort:\n- .nan\n")


def test_yaml_strings_bytes_and_nested_sequences():
    from bento_control.node_common import diagnostic_array
    msg = diagnostic_array(0, "arm", {"mode": "lockstep", "ok": True}, message="x: y")
    assert g.to_yaml(g.message_to_plain(msg.status)) == (
        '- level: "\\0"\n  name: arm\n  message: \'x: y\'\n  hardware_id: \'\'\n'
        "  values:\n  - key: mode\n    value: lockstep\n  - key: ok\n    value: 'True'\n")
    assert g.to_yaml("plain") == "plain\n"
    assert g.to_yaml("") == "''\n"
    assert g.to_yaml(3) == "3\n"


def test_yaml_fixed_arrays_and_truncation():
    from std_msgs.msg import Float64MultiArray, UInt8MultiArray
    from geometry_msgs.msg import PoseWithCovariance  # float64[36] (a numpy array)
    cov = g.message_to_plain(PoseWithCovariance())["covariance"]
    assert cov == [0.0] * 36 and all(type(v) is float for v in cov)
    long = g.message_to_plain(Float64MultiArray(data=list(range(200))), truncate_length=128)
    assert len(long["data"]) == 129 and long["data"][-1] == "..."
    assert g.message_to_plain(UInt8MultiArray(data=[1, 2]))["data"] == [1, 2]
    assert g.message_to_plain("x" * 5, truncate_length=3) == "xxx..."


def test_select_field():
    from sensor_msgs.msg import JointState
    msg = JointState(name=["a"])
    msg.header.frame_id = "f"
    assert g.select_field(msg, ["header", "frame_id"], "sensor_msgs/msg/JointState") == "f"
    with pytest.raises(g.GraphCliError, match=r"std_msgs/Header has no field 'frame' "
                                               r"\(fields: stamp, frame_id\)"):
        g.select_field(msg, ["header", "frame"], "sensor_msgs/msg/JointState")
    with pytest.raises(g.GraphCliError, match="empty field path"):
        g.parse_field_path("..")
    assert g.parse_field_path("a.b") == ["a", "b"]


def test_message_class():
    from std_msgs.msg import String
    assert g.message_class("std_msgs/msg/String") is String
    assert g.message_class("std_msgs/String") is String
    for bad in ["nope_msgs/msg/Thing", "std_msgs/msg/Nope", "std_msgs"]:
        with pytest.raises(g.GraphCliError, match=f"unknown message type '{bad}'"):
            g.message_class(bad)


def test_expand_topic():
    assert g.expand_topic("chatter", "_cli") == "/chatter"
    assert g.expand_topic("/bento/arm/joint_states", "_cli") == "/bento/arm/joint_states"
    for bad in ["bad topic", "/a//b", "/x/", "", "/1a"]:
        with pytest.raises(g.GraphCliError) as err:
            g.expand_topic(bad, "_cli")
        assert "\n" not in str(err.value) and " at /" not in str(err.value)


def test_rate_stats_report_like_ros2_hz():
    stats = g.RateStats(window=1000)
    reports = []
    for i in range(70):  # 3.5 s at 20 Hz, 1 ms of jitter on odd messages
        stats.add(i * 50_000_000 + (1_000_000 if i % 2 else 0))
        if (text := stats.report()) is not None:
            reports.append((i, text))
    assert [i for i, _ in reports] == [21, 41, 61]
    # the first block: 21 intervals (11 of 51 ms, 10 of 49 ms) over 1.051 s
    assert reports[0][1] == ("average rate: 19.981\n\tmin: 0.049s max: 0.051s "
                             "std dev: 0.00100s window: 21")
    assert g.RateStats(window=5).intervals.maxlen == 5


def test_echo_qos_matches_the_publishers():
    from bento_control.node_common import STEP_QOS
    from rclpy.qos import (DurabilityPolicy as D, QoSProfile, ReliabilityPolicy as R)
    volatile_best_effort = QoSProfile(depth=1, reliability=R.BEST_EFFORT)
    qos = g.echo_qos([STEP_QOS])
    assert (qos.reliability, qos.durability) == (R.RELIABLE, D.TRANSIENT_LOCAL)
    qos = g.echo_qos([STEP_QOS, volatile_best_effort])
    assert (qos.reliability, qos.durability) == (R.BEST_EFFORT, D.VOLATILE)
    qos = g.echo_qos([STEP_QOS], reliability="best_effort")
    assert (qos.reliability, qos.durability) == (R.BEST_EFFORT, D.VOLATILE)
    assert g.echo_qos([]).reliability == R.BEST_EFFORT


def test_the_cli_node_is_hidden():
    assert g.cli_node_name().startswith("_")
    assert g.is_hidden_name("/a/_b") and not g.is_hidden_name("/a/b")
    assert g.split_node_name("ns/node") == ("node", "/ns")
    assert g.split_node_name("/node") == ("node", "/")


class _FakeGraph(g.Graph):
    """Graph.wait_for on a fake clock that each poll (spin_once) moves on by POLL_S; no
    rclpy. ``answers``: (from time s, answer) in time order, the answer until the next."""

    def __init__(self, answers):
        self.now = 0.0
        self.started = 0.0
        self.answers = answers
        self.clock = lambda: self.now

    def spin_once(self, timeout_s: float = g.POLL_S) -> None:
        self.now += timeout_s

    def probe(self):
        return [a for t, a in self.answers if t <= self.now + 1e-9][-1]


def test_wait_for_settles_for_as_long_as_discovery_took():
    # quiet machine: the answer after 0.1 s, settled SETTLE_S later
    graph = _FakeGraph([(0.0, None), (0.1, "a")])
    assert graph.wait_for(graph.probe, 5.0, g.SETTLE_S) == "a"
    assert graph.now == pytest.approx(0.1 + g.SETTLE_S, abs=0.03)
    # loaded CPU: the first part after 2 s, the rest 1 s later (a pause far longer than
    # SETTLE_S): the first answer has to stay for 2 s, so the complete one is returned
    graph = _FakeGraph([(0.0, None), (2.0, "part"), (3.0, "all")])
    assert graph.wait_for(graph.probe, 15.0, g.SETTLE_S) == "all"
    assert graph.now == pytest.approx(5.0, abs=0.03)
    # no settling asked for: the first answer
    graph = _FakeGraph([(0.0, None), (2.0, "part"), (3.0, "all")])
    assert graph.wait_for(graph.probe, 15.0) == "part"
    # the deadline: the last answer, or None
    graph = _FakeGraph([(0.0, None), (0.5, "a"), (1.0, "b"), (1.5, "c")])
    assert graph.wait_for(graph.probe, 1.2, g.SETTLE_S) == "b"
    graph = _FakeGraph([(0.0, None)])
    assert graph.wait_for(graph.probe, 1.0, g.SETTLE_S) is None
    assert graph.now == pytest.approx(1.0, abs=0.03)


def test_wait_for_waits_for_a_ready_answer():
    # e.g. node list: only other CLI processes (hidden) seen at first, the talker later
    graph = _FakeGraph([(0.0, None), (0.2, ()), (1.5, ("/talker",))])
    assert graph.wait_for(graph.probe, 15.0, g.SETTLE_S, ready=bool) == ("/talker",)
    assert graph.now == pytest.approx(3.0, abs=0.03)  # settled as long as it took: 1.5 s
    # never ready: the last answer at the deadline
    graph = _FakeGraph([(0.0, None), (0.2, ())])
    assert graph.wait_for(graph.probe, 2.0, g.SETTLE_S, ready=bool) == ()
    assert graph.now == pytest.approx(2.0, abs=0.03)


def test_endpoints_of_undiscovered_nodes_are_not_known():
    from rclpy.topic_endpoint_info import TopicEndpointInfo
    assert g.endpoint_node_known(TopicEndpointInfo(node_name="talker", node_namespace="/"))
    assert not g.endpoint_node_known(TopicEndpointInfo(node_name=g.UNKNOWN_NODE_NAME,
                                                       node_namespace=g.UNKNOWN_NODE_NAMESPACE))
