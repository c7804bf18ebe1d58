"""Starting node processes: the same venv's python, a host-local ROS environment (ROS-free).

Every process we start keeps DDS on this host (our local Fast DDS profile,
``config/fastdds.xml``; ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` with a lab's own profile)
and inherits the ROS-wheels bootstrap of this interpreter (so it is started
with ``sys.executable``, never ``python -S``).
"""
from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path

from bento_control.launch import transport


def ros_env(domain_id: int | None = None, log_dir: str | os.PathLike | None = None,
            base: Mapping[str, str] | None = None) -> dict[str, str]:
    """Environment for a node process: optional domain and log dir, and our local Fast DDS
    profile (:func:`transport.local_environment`: loopback UDP, no shared memory, reliable
    writers' heartbeat every 100 ms), or the discovery range ``LOCALHOST`` beside a
    profiles file the environment names of its own."""
    env = dict(os.environ if base is None else base)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    transport.local_environment(env)
    if domain_id is not None:
        if not 0 <= int(domain_id) <= 232:
            raise ValueError(f"ROS_DOMAIN_ID must be in 0..232, got {domain_id}")
        env["ROS_DOMAIN_ID"] = str(int(domain_id))
    if log_dir is not None:
        env["ROS_LOG_DIR"] = str(log_dir)
    env.setdefault("PYTHONUNBUFFERED", "1")
    return env


def _param_text(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(_param_text(v) if not isinstance(v, str) else repr(v)
                              for v in value) + "]"
    return str(value)


def node_command(module: str, params: Mapping[str, object] | None = None,
                 params_file: str | os.PathLike | Sequence[str | os.PathLike] | None = None,
                 args: Sequence[str] = ()) -> list[str]:
    """argv running ``python -m module [args]`` with ROS parameters (files in order, then
    overrides)."""
    argv = [sys.executable, "-m", module, *args, "--ros-args"]
    files = [] if params_file is None else (
        [params_file] if isinstance(params_file, (str, os.PathLike)) else list(params_file))
    for f in files:
        argv += ["--params-file", str(Path(f))]
    for name, value in (params or {}).items():
        argv += ["-p", f"{name}:={_param_text(value)}"]
    return argv


def _die_with_parent() -> None:
    """In a child, before exec: die with SIGKILL when the parent dies (Linux)."""
    import ctypes
    import signal
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except OSError:
        pass


class _Preexec:
    """What a child does before exec: die with a supervising parent; lower its priority."""

    def __init__(self, supervised: bool, nice: int, rt_priority: int) -> None:
        self.supervised, self.nice, self.rt_priority = supervised, nice, rt_priority

    def __call__(self) -> None:
        if self.supervised:
            _die_with_parent()
        if self.nice:
            os.nice(self.nice)
        if self.rt_priority:
            try:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self.rt_priority))
            except OSError:
                pass  # not permitted (ulimit -r): normal scheduling; see realtime_scheduled()


def realtime_scheduled(pid: int) -> bool:
    """Whether a process runs under SCHED_FIFO (False if it is gone)."""
    try:
        return os.sched_getscheduler(pid) == os.SCHED_FIFO
    except OSError:
        return False


def start_node(module: str, params: Mapping[str, object] | None = None, *,
               env: Mapping[str, str], log_path: str | os.PathLike,
               params_file: str | os.PathLike | Sequence[str | os.PathLike] | None = None,
               supervised: bool = False, nice: int = 0, rt_priority: int = 0,
               args: Sequence[str] = ()) -> subprocess.Popen:
    """Start a node process whose stdout and stderr go to ``log_path``.

    ``supervised``: for a launcher — the node gets its own session (a terminal's Ctrl-C
    reaches only the launcher, which stops the nodes in order) and dies with the launcher.
    ``nice``: added to the node's niceness (lower CPU priority than the control path).
    ``rt_priority``: SCHED_FIFO priority (1-99) for a real-time control-path node, where the
    system permits it (root, or an ``rtprio`` limit); otherwise it runs normally.
    """
    extra = {"start_new_session": True} if supervised else {}
    if supervised or nice or rt_priority:
        extra["preexec_fn"] = _Preexec(supervised, nice, rt_priority)
    log = open(log_path, "ab")
    try:
        return subprocess.Popen(node_command(module, params, params_file, args), env=dict(env),
                                stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                **extra)
    finally:
        log.close()


def stop(proc: subprocess.Popen, timeout: float = 5.0) -> int:
    """SIGINT, then SIGKILL after ``timeout`` s (:func:`stop_together` of one); returns the
    exit code."""
    stop_together([proc], [timeout])
    return proc.returncode


def stop_together(procs: list[subprocess.Popen], graces_s: list[float]) -> list[int]:
    """SIGINT to every process of ``procs`` still running, then SIGKILL to each one still
    running its grace (s) after; returns the indices of those killed."""
    started = time.monotonic()
    running = [i for i, p in enumerate(procs) if p.poll() is None]
    for i in running:
        procs[i].send_signal(subprocess.signal.SIGINT)
    killed = []
    for i in running:
        try:
            procs[i].wait(max(0.0, started + graces_s[i] - time.monotonic()))
        except subprocess.TimeoutExpired:
            procs[i].kill()
            procs[i].wait()
            killed.append(i)
    return killed


def cpu_s(pid: int) -> float:
    """User + system CPU s of a process so far, from /proc (0 if it is gone)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return 0.0
