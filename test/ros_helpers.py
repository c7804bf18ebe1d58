"""Real rclpy in the test process, node processes beside it, polling instead of sleeping."""
from __future__ import annotations

import contextlib
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import rclpy
from rclpy.executors import SingleThreadedExecutor

from bento_control.launch.procs import ros_env, start_node, stop
from bento_control.ros.common import STEP_QOS

#: How long a test waits for discovery or a node's start-up (s): both take up to ~3 s here and
#: several times that with a second test batch on the same 2 cores; a pass is never slower.
DISCOVERY_S = 30.0


class RosHarness:
    """One rclpy context and node for a test module; spins until a condition holds."""

    def __init__(self, name: str) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=int(os.environ["ROS_DOMAIN_ID"]))
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_until(self, condition, timeout: float, what="condition") -> None:
        """Spin until ``condition()`` is true; AssertionError naming ``what`` (text, or a
        callable giving it then) after ``timeout`` s."""
        deadline = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out after {timeout} s waiting for "
                                     f"{what() if callable(what) else what}")
            self.executor.spin_once(timeout_sec=0.01)

    def spin_for(self, seconds: float) -> None:
        """Spin for ``seconds``: for pacing what the test sends, or to give a node the chance
        to do what it must not do (then assert it did not); never to wait for something."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.005)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


#: characters of a node's log shown with a failure (node_process)
LOG_TAIL = 3000


def native_stacks(pid: int, name: str, limit: int = 8000) -> str:
    """Every thread's native stack of process ``pid`` (gdb, if this machine has it): where a
    node that did not answer was (Fast DDS, numba, the interpreter)."""
    gdb = shutil.which("gdb")
    if gdb is None:
        return f"{name}: no native stacks (gdb is not installed)"
    try:
        out = subprocess.run([gdb, "-p", str(pid), "-batch", "-ex", "thread apply all bt 25"],
                             capture_output=True, text=True, timeout=60,
                             stdin=subprocess.DEVNULL)
        text = out.stdout + out.stderr
    except subprocess.TimeoutExpired:
        text = "(gdb did not finish in 60 s)"
    return f"{name}'s native stacks (gdb, pid {pid}):\n{text[-limit:]}"


@contextlib.contextmanager
def node_process(module: str, params: dict, log_dir: Path, name: str, params_file=None,
                 base_env: dict[str, str] | None = None):
    """Run ``module`` as a node process in this test's ROS domain (in the node environment
    made from ``base_env``, ours by default); yields (proc, log path). A failure inside
    carries the node's log (stopped first, so its shutdown lines are there: what it
    rejected, what it published), since pytest's temporary directories do not last."""
    log = log_dir / f"{name}.log"
    env = ros_env(int(os.environ["ROS_DOMAIN_ID"]), os.environ["ROS_LOG_DIR"], base_env)
    proc = start_node(module, params, env=env, log_path=log, params_file=params_file)
    try:
        yield proc, log
    except BaseException as err:
        if proc.poll() is None and "timed out" in str(err):  # a hang: where is it?
            err.add_note(native_stacks(proc.pid, name))
        stop(proc)
        text = log.read_text(errors="replace") if log.exists() else "(no log)"
        err.add_note(f"{name}'s log ({log}), its last {LOG_TAIL} characters:\n"
                     f"{text[-LOG_TAIL:]}")
        raise
    finally:
        stop(proc)


def published(log_text: str, what: str = "published at shutdown:") -> dict[str, int]:
    """A node's shutdown counts per topic (or, with ``what="last stamps at shutdown:"``, the
    stamp of its last publication per topic, ns)."""
    line = next(x for x in log_text.splitlines() if what in x)
    return {t: int(n) for t, n in re.findall(r"(/\S+)=(\d+)", line)}


class Collector:
    """Subscribes a topic and keeps (receive time, message) pairs."""

    def __init__(self, ros: RosHarness, msg_type, topic: str, qos=STEP_QOS) -> None:
        self.ros, self.items = ros, []
        self.sub = ros.node.create_subscription(
            msg_type, topic, lambda m: self.items.append((time.monotonic(), m)), qos)

    def last(self):
        return self.items[-1][1]

    def close(self) -> None:
        self.ros.node.destroy_subscription(self.sub)


@contextlib.contextmanager
def launched(ros: RosHarness, argv: list[str], subscriptions=()):
    """``bento launch ARGV`` (stdout and stderr piped, text) beside the test; yields the
    process. However the test ends, the test's ``subscriptions`` are destroyed and a launcher
    still running is killed (its nodes die with it: ``PR_SET_PDEATHSIG``) and reaped: the
    one teardown of every test that starts a session and signals it."""
    proc = subprocess.Popen([sys.executable, "-m", "bento_control.cli.main", "launch", *argv],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        yield proc
    finally:
        for sub in subscriptions:
            ros.node.destroy_subscription(sub)
        if proc.poll() is None:
            proc.kill()
            proc.communicate()


def end(proc: subprocess.Popen, timeout: float = 120.0) -> tuple[str, str]:
    """SIGTERM to a :func:`launched` session (what a terminal's close sends: it stops its nodes
    in order, exit 130); its (stdout, stderr)."""
    import signal
    proc.send_signal(signal.SIGTERM)
    return proc.communicate(timeout=timeout)


# -- node processes as /proc shows them, and what they leave on disk --------------------------
def _stat(pid: int | str) -> list[str]:
    """The fields of /proc/<pid>/stat after the command name (state, ppid, ...)."""
    return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()


def children(parent: int) -> list[int]:
    """The pids of ``parent``'s child processes."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            if int(_stat(stat.parent.name)[1]) == parent:
                out.append(int(stat.parent.name))
        except (OSError, IndexError, ValueError):
            continue
    return out


def child(parent: int, module: str) -> int | None:
    """The pid of ``parent``'s child running ``python -m module``; None if there is none."""
    for pid in children(parent):
        try:
            if module.encode() in Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0"):
                return pid
        except OSError:
            continue
    return None


def alive(pid: int) -> bool:
    """The process exists and is not a zombie."""
    try:
        return _stat(pid)[0] != "Z"
    except (OSError, IndexError):
        return False


def learner_checkpoint_t_ns(path: Path) -> int | None:
    """The step time (ns) of the switching learner's checkpoint at ``path``; None if none yet."""
    from bento_learning import checkpoint
    from bento_learning.adaptive import AdaptiveSwitching
    if not path.exists():
        return None
    return int(checkpoint.load_with_extra(path, AdaptiveSwitching().coder.config)[1]["t_ns"])
