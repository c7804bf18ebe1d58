"""``bento launch``: start the whole graph, supervise it, record it, summarise it.

    bento launch [--config FILE] [--method static|adaptive|autonomous|autonomous-feedback]
                 [--input sim_user|gamepad|emg_lsl|emg_synthetic] [--duration S]
                 [--sim-time|--real-time] [--seed N] [--bag-dir DIR] [--label L]
                 [--no-record] [--domain-id N] [--nodes a,b,...] [--network] [--json]

Every node is its own process (this venv's python, ``--ros-args --params-file``). The
launcher starts the recorder and the nodes, waits until every expected topic has its
publisher, starts the arm (the clock) last, restarts a node that dies (with backoff; the
event is logged and published on /bento/launch/event, so the bag has it), and at the end of
``--duration`` (s of simulated time in a simulated session), when the simulated user's task
is done, or on Ctrl-C stops the nodes in order (the recorder last), and prints the bag path
and a summary computed from the controller's live counters. It announces its plan (the
nodes' names and the topics they publish) once on /bento/launch/plan, transient local, so
that ``bento node list`` and ``bento topic list`` can wait until all of it is discovered.
"""
from __future__ import annotations

import argparse
import functools
import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

from bento_control.cli.args import OneLineParser
from bento_control.graph import topics
from bento_control.bag.errors import BagError
from bento_control.bag.record import DEFAULT_EXCLUDE, DEFAULT_PREFIXES, DEFAULT_TOPICS, new_bag_path, wanted
from bento_control.launch.announce import LAUNCHER_NODE, NODE_NAMES, PLAN_QOS, LaunchPlan
from bento_control.graph.plan import INPUTS, METHODS, NodeSpec, Plan, PlanError, plan, summary
from bento_control.ros.common import (NS_PER_S, STEP_QOS, SubscriptionPump, cdr_stamp_ns, diagnostic_array,
                          key_values)
from bento_control.launch.procs import cpu_s, pss_mb, realtime_scheduled, ros_env, rss_mb, start_node

MAX_RESTARTS = 5
#: lockstep nodes whose state cannot be rebuilt mid-session (the clock, the switching list,
#: the simulated user): their death ends a simulated session
LOCKSTEP_FATAL = ("arm", "controller", "input")
#: controller counters that the summary adds up over the controller's lifetimes
COUNTERS = ("manual_switches", "autonomous_switches", "sequences", "time_switching_s")


def plan_contents(graph: Plan) -> dict[str, list[str]]:
    """What the launcher announces on /bento/launch/plan: the fully qualified names of the
    plan's nodes and its own, and the topics they publish (``nodes``, ``topics``)."""
    return {"nodes": sorted({NODE_NAMES[s.name] for s in graph.nodes} | {"/" + LAUNCHER_NODE}),
            "topics": sorted({t for s in graph.nodes for t in s.publishes}
                             | {topics.LAUNCH_EVENT, topics.LAUNCH_PLAN})}


class LaunchError(RuntimeError):
    """The session cannot go on (one line for the command line)."""


@dataclass
class Running:
    spec: NodeSpec
    proc: subprocess.Popen
    log: Path
    restarts: int = 0
    restart_at: float | None = None  #: monotonic s of a pending restart


def _status(msg: str) -> None:
    print(f"bento launch: {msg}", file=sys.stderr, flush=True)


class Session:
    """One launched session: processes, a small monitor node, the summary."""

    def __init__(self, graph: Plan, session_dir: Path, bag: Path | None, domain_id: int | None,
                 network: bool = False, discovery_timeout_s: float = 30.0,
                 quiet: bool = False) -> None:
        self.graph, self.bag = graph, bag
        self.logs = session_dir.with_name(session_dir.name + ".logs")
        self.logs.mkdir(parents=True, exist_ok=True)
        self.env = ros_env(domain_id, self.logs / "ros")
        if network:  # the default range (SUBNET) for the nodes and for our monitor
            self.env.pop("ROS_AUTOMATIC_DISCOVERY_RANGE", None)
            os.environ.pop("ROS_AUTOMATIC_DISCOVERY_RANGE", None)
        else:
            os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        self.discovery_timeout_s = discovery_timeout_s
        self.quiet = quiet
        self.running: dict[str, Running] = {}
        self._raw_state: bytes | None = None
        self.state_ns = -1
        self.task: dict[str, str] | None = None
        self._raw_predictions: dict[str, bytes] = {}
        self._counter_offset: dict[str, float] = {}
        self._selected = ""  #: the joint selected when the controller died
        self._first_state: tuple[float, int] | None = None  #: (monotonic s, stamp ns)
        self.end_t: float | None = None  #: session time (s) at the end, frozen
        self.interrupted = False  #: ended by Ctrl-C (or SIGTERM/SIGHUP)
        self.x_realtime: float | None = None  #: session s per wall s (start-up excluded)
        #: real time: whether every control-path node got SCHED_FIFO (None in lockstep)
        self.realtime_scheduling: bool | None = None
        self.stall_timeout_s = 60.0  #: wall s without simulated progress before giving up
        self.events: list[dict[str, str]] = []
        self.started_wall: float | None = None
        self.wall_s: float | None = None  #: wall s from graph up to the end (start-up excluded)
        #: resident memory of the node processes at the end (MB): every page once (summed
        #: PSS), and summed per-process RSS (shared libraries counted in every process)
        self.rss_mb: float | None = None
        self.rss_sum_mb: float | None = None
        self.cpu_s: dict[str, float] = {}  #: CPU s of each node process during the session

    # -- processes ------------------------------------------------------------------------
    def _start(self, spec: NodeSpec, restarts: int = 0,
               extra: dict[str, object] | None = None) -> subprocess.Popen:
        params = spec.restart_params(restarts) if restarts else spec.params
        log = self.logs / f"{spec.name}.log"
        proc = start_node(spec.module, params | (extra or {}), env=self.env, log_path=log,
                          params_file=spec.params_files, supervised=True, nice=spec.nice,
                          rt_priority=spec.rt_priority)
        if spec.name in self.running:
            self.running[spec.name].proc = proc
        else:
            self.running[spec.name] = Running(spec, proc, log)
        return proc

    def _supervise(self) -> None:
        now = time.monotonic()
        for r in self.running.values():
            if r.restart_at is not None:
                if now >= r.restart_at:
                    r.restart_at = None
                    extra = ({"selected": self._selected} if r.spec.name == "controller"
                             and self._selected else {})
                    self._start(r.spec, restarts=r.restarts, extra=extra)
                    self._event("restarted", r.spec.name, restarts=r.restarts)
                continue
            code = r.proc.poll()
            if code is None:
                continue
            if self.graph.sim_time and r.spec.name in LOCKSTEP_FATAL:
                raise LaunchError(f"{r.spec.name} died (exit {code}) in a lockstep session, which "
                                  f"cannot go on deterministically without it; see {r.log}")
            if r.spec.name == "controller":  # its counters start again from 0
                self._selected = self.state.get("selected", "")  # the restart keeps it
                for k, v in self.state.items():
                    if k in COUNTERS:
                        self._counter_offset[k] = self._counter_offset.get(k, 0.0) + float(v)
                self._raw_state = None
            if r.restarts >= MAX_RESTARTS:
                raise LaunchError(f"{r.spec.name} died {r.restarts + 1} times (exit {code}); "
                                  f"see {r.log}")
            backoff = min(8.0, 0.5 * 2 ** r.restarts)
            r.restarts += 1
            r.restart_at = now + backoff
            self._event("died", r.spec.name, exit_code=code, restart_in_s=backoff)

    def _event(self, what: str, node: str, **values) -> None:
        values = {"event": what, "node": node, **{k: str(v) for k, v in values.items()}}
        self.events.append(values)
        _status(f"{node} {what} " + " ".join(f"{k}={v}" for k, v in values.items()
                                             if k not in ("event", "node")))
        self.event_pub.publish(diagnostic_array(time.time_ns(), "launch", values, level=1))

    def stop_all(self) -> None:
        """Stop every node in order (SIGINT, then SIGKILL); a second Ctrl-C does not cut it short."""
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
        try:
            self._stop_in_order()
        finally:
            for r in self.running.values():  # whatever is left, e.g. after an exception
                if r.proc.poll() is None:
                    r.proc.kill()
                    r.proc.wait()
            signal.signal(signal.SIGINT, previous)

    def _stop_in_order(self) -> None:
        for spec in self.graph.stop_order():
            r = self.running.get(spec.name)
            if r is None or r.proc.poll() is not None:
                continue
            r.proc.send_signal(signal.SIGINT)
            try:
                r.proc.wait(10 if spec.name == "recorder" else 5)
            except subprocess.TimeoutExpired:
                _status(f"{spec.name} did not stop on SIGINT; killing it")
                r.proc.kill()
                r.proc.wait()

    # -- monitor --------------------------------------------------------------------------
    def _monitor(self) -> None:
        self.context = rclpy.Context()
        domain = int(self.env["ROS_DOMAIN_ID"]) if "ROS_DOMAIN_ID" in self.env else None
        rclpy.init(args=[], context=self.context,
                   **({"domain_id": domain} if domain is not None else {}))
        node = rclpy.create_node(LAUNCHER_NODE, context=self.context)
        self.node = node
        self.event_pub = node.create_publisher(DiagnosticArray, topics.LAUNCH_EVENT, STEP_QOS)
        # the plan, for `bento node list` and `bento topic list` (they wait until it is seen)
        contents = plan_contents(self.graph)
        self.plan_pub = node.create_publisher(DiagnosticArray, topics.LAUNCH_PLAN, PLAN_QOS)
        self.plan_pub.publish(diagnostic_array(
            time.time_ns(), "launch plan",
            LaunchPlan(frozenset(contents["nodes"]), frozenset(contents["topics"])).key_values()))
        # raw: the per-step topics are only kept as bytes (the stamp read from them) and
        # deserialised when needed, so watching the session costs the graph little CPU
        subs = [node.create_subscription(DiagnosticArray, topics.SWITCHING_STATE,
                                         self._on_state, STEP_QOS, raw=True),
                node.create_subscription(DiagnosticArray, topics.USER_TASK, self._on_task,
                                         STEP_QOS, raw=True)]
        for topic in (topics.JOINT_PREDICTIONS, topics.SWITCH_PREDICTION):
            subs.append(node.create_subscription(
                JointState, topic, functools.partial(self._on_prediction, topic), STEP_QOS,
                raw=True))
        self.pump = SubscriptionPump(node, subs)

    def _on_state(self, data: bytes) -> None:
        t = cdr_stamp_ns(data)
        if self._first_state is None:
            self._first_state = (time.monotonic(), t)
        if t >= self.state_ns:
            self.state_ns, self._raw_state = t, data

    def _on_prediction(self, topic: str, data: bytes) -> None:
        old = self._raw_predictions.get(topic)
        if old is None or cdr_stamp_ns(data) >= cdr_stamp_ns(old):
            self._raw_predictions[topic] = data

    def _on_task(self, data: bytes) -> None:
        self.task = key_values(deserialize_message(data, DiagnosticArray))

    @property
    def state(self) -> dict[str, str]:
        """The controller's last switching state (its live counters)."""
        if self._raw_state is None:
            return {}
        return key_values(deserialize_message(self._raw_state, DiagnosticArray))

    def counters(self) -> dict[str, str]:
        """The controller's counters, added up over its lifetimes (real-time restarts)."""
        out = dict(self.state)
        for k, v in self._counter_offset.items():
            out[k] = str(float(out.get(k, 0)) + v)
        return out

    @property
    def predictions(self) -> dict[str, dict[str, float]]:
        out = {}
        for topic, data in self._raw_predictions.items():
            msg = deserialize_message(data, JointState)
            out[topic] = {n: round(float(p), 4) for n, p in zip(msg.name, msg.position)}
        return out

    def _spin_until(self, condition, timeout_s: float, what) -> None:
        """Supervise and take messages until ``condition()``; ``what`` (text or a callable
        giving it) names what was missing when it times out."""
        deadline = time.monotonic() + timeout_s
        while not condition():
            self._supervise()
            if time.monotonic() > deadline:
                raise LaunchError(f"timed out after {timeout_s:g} s waiting for "
                                  f"{what() if callable(what) else what}")
            self.pump.pump(0.02)

    def _publishers_missing(self, specs) -> list[str]:
        return [t for s in specs for t in s.publishes if self.node.count_publishers(t) == 0]

    def _unrecorded(self, specs) -> list[str]:
        """Topics the ``specs`` publish that the recorder records but has not subscribed yet
        (as this node sees the graph). A node stopped before the recorder matched its
        publisher would leave its topic out of the bag, history and all."""
        if "recorder" not in self.running:
            return []
        return [t for s in specs for t in s.publishes if wanted(t, DEFAULT_PREFIXES, DEFAULT_TOPICS, DEFAULT_EXCLUDE)
                and not any(i.node_name == "recorder"
                            for i in self.node.get_subscriptions_info_by_topic(t))]

    # -- the session ----------------------------------------------------------------------
    def run(self) -> dict:
        self._monitor()
        try:
            specs = {s.name: s for s in self.graph.nodes}
            if "recorder" in specs:
                self._start(specs["recorder"])
                self._spin_until(lambda: self.bag.exists(), self.discovery_timeout_s,
                                 "the recorder to create the bag")
            for s in self.graph.nodes:
                if s.name not in ("recorder", "arm"):
                    self._start(s)
            others = [s for s in self.graph.nodes if s.name != "arm"]
            self._spin_until(lambda: not self._publishers_missing(others),
                             self.discovery_timeout_s,
                             lambda: f"publishers of {', '.join(self._publishers_missing(others))}")
            self._spin_until(lambda: not self._unrecorded(others), self.discovery_timeout_s,
                             lambda: f"the recorder to subscribe {', '.join(self._unrecorded(others))}")
            if "arm" in specs:
                if self.node.count_publishers(topics.JOINT_STATES):
                    raise LaunchError("an arm already publishes /bento/arm/joint_states in this "
                                      "ROS domain (another session?): use another --domain-id")
                self._start(specs["arm"])
            self._spin_until(lambda: not self._publishers_missing(self.graph.nodes),
                             self.discovery_timeout_s, "the arm's joint_states")
            self._check_scheduling()
            if not self.quiet:
                _status("graph up; session running (Ctrl-C ends it)")
            self.started_wall = time.monotonic()
            self._cpu0 = {r.proc.pid: cpu_s(r.proc.pid) for r in self.running.values()}
            self._cpu0[os.getpid()] = cpu_s(os.getpid())
            self._wait_for_end()
        except KeyboardInterrupt:
            _status("Ctrl-C: stopping")
            self.interrupted = True
            self._finish()
        finally:
            # stop first, then read what is left (the last steps' counters)
            self.stop_all()
            for _ in range(5):
                self.pump.pump(0.01)
            self.node.destroy_node()
            rclpy.try_shutdown(context=self.context)
        return self.result()

    def _check_scheduling(self) -> None:
        fifo = [realtime_scheduled(r.proc.pid) for r in self.running.values() if r.spec.rt_priority]
        if not fifo:
            return
        self.realtime_scheduling = all(fifo)
        if not self.realtime_scheduling:
            _status("note: the control path (input, controller, arm) runs at normal priority: "
                    "SCHED_FIFO is not permitted here (`ulimit -r` is 0; README: Priorities)")

    def _t(self) -> float:
        """Session time so far (s): sim time of the last state, or wall time."""
        if self.graph.sim_time:
            return max(0, self.state_ns) / NS_PER_S
        return 0.0 if self.started_wall is None else time.monotonic() - self.started_wall

    def _wait_for_end(self) -> None:
        end = self.graph.duration_s
        last_report = time.monotonic()
        next_supervise = 0.0
        progress = (self.state_ns, time.monotonic())
        while True:
            if time.monotonic() >= next_supervise:  # process checks ~10 times a second
                self._supervise()
                next_supervise = time.monotonic() + 0.1
            self.pump.pump(0.05)
            t = self._t()
            task_done = self.task is not None and self.task.get("done") == "true"
            if t >= end - 1e-9 or (task_done and self.state_ns >= 0):
                self._finish()
                return
            if self.state_ns != progress[0]:
                progress = (self.state_ns, time.monotonic())
            elif self.graph.sim_time and time.monotonic() - progress[1] > self.stall_timeout_s:
                raise LaunchError(f"the simulated session made no progress for "
                                  f"{self.stall_timeout_s:g} s at t = {t:.2f} s (a lockstep node "
                                  f"waits for an input that never comes; see {self.logs})")
            if not self.quiet and time.monotonic() - last_report >= 5.0:
                last_report = time.monotonic()
                _status(f"t = {t:.1f} / {end:g} s, {self.state.get('manual_switches', 0)} manual / "
                        f"{self.state.get('autonomous_switches', 0)} automatic switches")

    def _finish(self) -> None:
        """Freeze the session's end: time, wall time, memory and CPU of the graph."""
        if self.started_wall is None or self.end_t is not None:
            return
        self.end_t = self._t()
        self.wall_s = time.monotonic() - self.started_wall
        if self._first_state is not None:  # speed: from the first step the launcher saw
            wall, stamp = self._first_state
            span = time.monotonic() - wall
            t0 = stamp / NS_PER_S if self.graph.sim_time else 0.0
            self.x_realtime = round((self.end_t - t0) / span, 2) if span > 0 else None
        alive = [r for r in self.running.values() if r.proc.poll() is None]
        self.rss_mb = sum(pss_mb(r.proc.pid) for r in alive)
        self.rss_sum_mb = sum(rss_mb(r.proc.pid) for r in alive)
        self.cpu_s = {r.spec.name: round(cpu_s(r.proc.pid) - self._cpu0.get(r.proc.pid, 0.0), 2)
                      for r in alive}
        self.cpu_s["launcher"] = round(cpu_s(os.getpid()) - self._cpu0[os.getpid()], 2)

    def result(self) -> dict:
        t = self.end_t if self.end_t is not None else self._t()
        out = summary(self.counters(), self.task, t)
        out |= {"method": self.graph.method, "input": self.graph.input, "seed": self.graph.seed,
                "clock": "sim_time" if self.graph.sim_time else "system_time",
                "restarts": sum(r.restarts for r in self.running.values()),
                "events": self.events,
                "final_predictions": self.predictions,
                "wall_s": None if self.wall_s is None else round(self.wall_s, 3),
                "x_realtime": self.x_realtime,
                "realtime_scheduling": self.realtime_scheduling,
                "interrupted": self.interrupted,
                "graph_rss_mb": None if self.rss_mb is None else round(self.rss_mb, 1),
                "graph_rss_sum_mb": None if self.rss_sum_mb is None else round(self.rss_sum_mb, 1),
                "cpu_s": self.cpu_s,
                "bag": str(self.bag) if self.bag else None}
        return out


def _interrupt(signum, frame) -> None:
    raise KeyboardInterrupt  # SIGTERM/SIGHUP end a session like Ctrl-C: nodes stopped, bag closed


def format_summary(s: dict) -> str:
    """One screen of the launch summary."""
    def num(v, fmt):
        return "-" if v is None else format(v, fmt)
    lines = [f"session: method {s['method']}, input {s['input']}, seed {s['seed']}, "
             f"{s['clock'].replace('_', ' ')}, {s['duration_s']:.1f} s",
             f"  switches:        {s['manual_switches']} manual, {s['autonomous_switches']} automatic",
             f"  sequences:       {s['sequences']} "
             f"({num(s['manual_switches_per_sequence'], '.2f')} manual switches and "
             f"{num(s['seconds_per_sequence'], '.2f')} s each)",
             f"  time switching:  {s['time_switching_s']:.1f} s",
             f"  task completions: {num(s['task_completions'], 'd')}"]
    for topic, values in s["final_predictions"].items():
        lines.append(f"  final {topic.rsplit('/', 1)[-1]}: " +
                     ", ".join(f"{k} {v:.3f}" for k, v in values.items()))
    if s["restarts"]:
        lines.append(f"  node restarts:   {s['restarts']}")
    if s["x_realtime"]:
        lines.append(f"  speed:           {s['x_realtime']:.1f}x real time "
                     f"({s['wall_s']:.1f} s wall, start-up excluded), graph {s['graph_rss_mb']:.0f} MB")
    lines.append(f"  bag:             {s['bag'] or '(not recorded)'}")
    return "\n".join(lines)


def parser() -> argparse.ArgumentParser:
    ap = OneLineParser(prog="bento launch", description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", action="append", default=[], metavar="FILE",
                    help="a ROS parameter file applied after config/*.yaml (repeatable)")
    ap.add_argument("--method", default="autonomous-feedback", choices=METHODS)
    ap.add_argument("--input", default="sim_user", choices=INPUTS)
    ap.add_argument("--task", default="experiment2", choices=("experiment1", "experiment2"),
                    help="the simulated user's task")
    ap.add_argument("--duration", type=float, default=180.0, metavar="S",
                    help="s of session (simulated s in a simulated session); default 180")
    clock = ap.add_mutually_exclusive_group()
    clock.add_argument("--sim-time", dest="sim_time", action="store_true", default=None,
                       help="lockstep on simulated time (default for simulated inputs)")
    clock.add_argument("--real-time", dest="sim_time", action="store_false",
                       help="wall clock, 20 Hz (default for hardware inputs)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--bag-dir", default="bags", metavar="DIR")
    ap.add_argument("--label", default=None, help="bag name suffix (default: the method)")
    ap.add_argument("--no-record", action="store_true")
    ap.add_argument("--domain-id", type=int, default=None, metavar="N",
                    help="ROS_DOMAIN_ID 0..232 (default: inherited)")
    ap.add_argument("--nodes", default=None, metavar="a,b,...",
                    help="start only these nodes (recorder, learner, predictor, haptic, "
                         "controller, input, arm): one graph over two machines")
    ap.add_argument("--network", action="store_true",
                    help="let DDS discovery leave this host (two-machine graphs)")
    ap.add_argument("--json", action="store_true", help="print the summary as one JSON line")
    return ap


def launch(args: argparse.Namespace) -> dict:
    """Plan and run one session from parsed arguments; returns the summary dict."""
    if args.domain_id is not None and not 0 <= args.domain_id <= 232:
        raise PlanError(f"--domain-id must be in 0..232, got {args.domain_id}")
    label = args.label or args.method
    session_dir = new_bag_path(args.bag_dir, label)
    record = not args.no_record
    only = args.nodes.split(",") if args.nodes else None
    graph = plan(args.method, args.input, args.sim_time, args.seed, args.duration,
                 session_dir if record else None, record, [Path(c) for c in args.config], only,
                 checkpoint_dir=session_dir.with_name(session_dir.name + ".logs") / "checkpoints",
                 task=args.task)
    session = Session(graph, session_dir, session_dir if record else None, args.domain_id,
                      args.network, quiet=args.json)
    return session.run()


def end_sessions_on_termination() -> None:
    """SIGTERM and SIGHUP (a closed terminal, `kill`) end a session like Ctrl-C does."""
    for sig in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, _interrupt)


def session(argv: list[str]) -> dict:
    """Run ``bento launch ARGV --json``-style in this process (for experiments and benches);
    Ctrl-C stops the session and is re-raised, so no further sessions start."""
    result = launch(parser().parse_args(argv))
    if result["interrupted"]:
        raise KeyboardInterrupt
    return result


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    end_sessions_on_termination()
    try:
        result = launch(args)
    except (PlanError, LaunchError, BagError, OSError) as err:
        print(f"bento launch: {err}", file=sys.stderr)
        return 1
    print(json.dumps(result) if args.json else format_summary(result))
    return 130 if result["interrupted"] else 0


if __name__ == "__main__":
    sys.exit(main())
