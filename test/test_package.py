"""Package install and the command-line entry points (the layout rules: test_layout)."""
import json
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest

from bento_control.paths import config_file, share_dir

ROOT = Path(__file__).resolve().parents[1]


def test_package_xml():
    root = ET.parse(ROOT / "package.xml").getroot()
    assert root.tag == "package" and root.get("format") == "3"
    assert root.findtext("name") == "bento_switching"
    assert root.findtext("export/build_type") == "ament_python"
    exec_deps = {e.text for e in root.findall("exec_depend")}
    assert {"rclpy", "std_msgs", "sensor_msgs", "rosgraph_msgs", "diagnostic_msgs"} <= exec_deps
    assert "python3-pytest" in {e.text for e in root.findall("test_depend")}


def test_share_dir_holds_package_xml_and_config():
    assert (share_dir() / "package.xml").is_file()
    assert config_file("paper") == share_dir() / "config" / "paper.yaml"
    with pytest.raises(FileNotFoundError, match="available: .*paper.yaml"):
        config_file("nonexistent")


def test_wheel_installs_ament_marker_package_xml_and_config(tmp_path):
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w",
                    str(tmp_path), str(ROOT)], check=True, capture_output=True, timeout=300)
    (wheel,) = tmp_path.glob("bento_switching-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    data = "bento_switching-0.1.0.data/data/share/"
    assert {data + "ament_index/resource_index/packages/bento_switching",
            data + "bento_switching/package.xml",
            data + "bento_switching/config/paper.yaml"} <= names
    assert not any(n.startswith("test/") for n in names)
    assert "bento_learning/td.py" in names
    assert {"bento_sim/urdf/bento_arm.urdf", "bento_sim/urdf/workspace.urdf",
            data + "bento_switching/urdf/bento_arm.urdf"} <= names


def bento(*args, timeout=300):
    exe = Path(sys.executable).with_name("bento")
    return subprocess.run([str(exe), *args], capture_output=True, text=True, timeout=timeout)


def test_bento_bench_json_reports_the_keys_and_agrees_with_dense():
    r = bento("bench", "--json", "--ticks", "200", "--dense-ticks", "3")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    for key in ("tick_us_median", "tick_us_p99", "dense_tick_us_median", "speedup", "state_mb"):
        assert out[key] > 0
    assert out["ok"] and out["max_prediction_error"] <= 1e-6


def test_bento_demo_learns_the_scripted_task():
    r = bento("demo", "--ticks", "2400")
    assert r.returncode == 0, r.stderr
    m = re.search(r"\((\d+) switching spans\): ranking right in (\d+), "
                  r"switch prediction above 0.3 in (\d+)", r.stdout)
    assert m, r.stdout
    spans, right, auto = map(int, m.groups())
    assert spans >= 10 and right == spans and auto >= spans // 2


@pytest.mark.parametrize("args, code, text", [
    (["--help"], 0, "bench"), (["nonsense"], 2, "invalid choice"), ([], 2, "VERB"),
    (["--version"], 0, "bento_switching 0.1.0"), (["bench", "--help"], 0, "more benchmarks")])
def test_bento_cli_usage(args, code, text):
    r = bento(*args)
    assert r.returncode == code
    assert text in r.stdout + r.stderr


def test_what_a_c_library_prints_on_stdout_goes_to_stderr_and_results_stay_clean():
    """Fast DDS logs its errors on file descriptor 1: a `--json` line must survive that."""
    code = ("import os, subprocess, sys\n"
            "from bento_control.cli.args import keep_stdout_for_results\n"
            "keep_stdout_for_results()\n"
            "os.write(1, b'[RTPS_TRANSPORT_SHM Error] Failed init_port\\n')\n"
            "subprocess.run([sys.executable, '-c', 'print(\"child\")'])\n"
            "print('{\"ok\": true}')\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout == '{"ok": true}\n'
    assert "Failed init_port" in r.stderr and "child" in r.stderr


def test_sim_bench_is_rosfree_and_measures_armsim_alone():
    r = subprocess.run([sys.executable, "-m", "bento_sim.bench", "--steps", "100", "--json"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert set(json.loads(r.stdout)) == {"sim_x_realtime"}


def test_arm_bench_json(tmp_path):
    r = bento("bench", "arm", "--steps", "100", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["sim_x_realtime"] > 1 and out["lockstep_x_realtime"] > 1


def test_node_processes_get_a_host_local_environment():
    from bento_control.launch.procs import node_command, ros_env
    env = ros_env(7, "/tmp/x", base={"PATH": "/bin", "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"})
    # the range under which rmw adds no transport to our profile's (test_transport.py)
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SYSTEM_DEFAULT"
    assert env["ROS_DOMAIN_ID"] == "7" and env["ROS_LOG_DIR"] == "/tmp/x"
    with pytest.raises(ValueError, match="0..232"):
        ros_env(233)
    # our Fast DDS defaults (heartbeat 100 ms), unless the user names a profiles file
    xml = Path(env["FASTRTPS_DEFAULT_PROFILES_FILE"])
    assert xml.name == "fastdds.xml" and env["FASTDDS_DEFAULT_PROFILES_FILE"] == str(xml)
    period = ET.parse(xml).getroot().find(".//{*}data_writer[@is_default_profile='true']"
                                          "/{*}times/{*}heartbeatPeriod")
    assert (period.findtext("{*}sec"), period.findtext("{*}nanosec")) == ("0", "100000000")
    # (its transports: test_transport.py); a lab's own file is kept, discovery on this host
    own = ros_env(base={"FASTRTPS_DEFAULT_PROFILES_FILE": "/lab/profiles.xml"})
    assert own["FASTRTPS_DEFAULT_PROFILES_FILE"] == "/lab/profiles.xml"
    assert own["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert "FASTDDS_DEFAULT_PROFILES_FILE" not in own
    argv = node_command("bento_control.ros.arm_node", {"lockstep": True, "dt": 0.05}, "p.yaml")
    assert argv[0] == sys.executable and "-S" not in argv
    assert argv[3:] == ["--ros-args", "--params-file", "p.yaml", "-p", "lockstep:=true",
                        "-p", "dt:=0.05"]
