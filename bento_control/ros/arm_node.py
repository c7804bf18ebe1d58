"""Arm node ``arm_sim``: the simulated Bento Arm on ROS topics (entry point ``bento-arm-sim``).

Topics:
    /bento/arm/joint_states      out  sensor_msgs/JointState: name, position (rad; gripper m),
                                      velocity (rad/s; m/s), effort (N·m; gripper N), at 20 Hz
    /bento/arm/velocity_command  in   sensor_msgs/JointState: ``name`` + ``velocity`` (rad/s,
                                      gripper m/s) of the joints to drive; ``position`` and
                                      ``effort`` are ignored (publishers fill them with NaN so
                                      every field decodes everywhere); in lockstep the header
                                      stamp says which step the command is for
    /clock                       out  rosgraph_msgs/Clock, in lockstep only
    /diagnostics                 out  diagnostic_msgs/DiagnosticArray, once a second (real
                                      time: ``latency_p50_ms``/``latency_p99_ms`` of the last
                                      2000 commands, receipt minus header stamp, from 1 s
                                      after the first command: not the history at matching)

Parameters (``config/sim.yaml``): ``lockstep`` (false: real time on a wall-clock timer;
true: simulated time), ``dt`` (s), ``substeps``, ``seed``, ``watchdog_timeout`` (s, real
time: no joint moves on a command older than this, by its header stamp or by its arrival;
a step that would end past the deadline runs with every joint stopped), ``lockstep_timeout`` (s of wall
time to wait for a step's command before failing), ``expected_subscribers`` (lockstep starts
when joint_states has this many subscribers and the command topic a publisher),
``stop_after`` (lockstep: s of simulated time after which the arm no longer steps; 0: no
end), ``recorder_lag_steps`` (lockstep: 0, or hold a step while the recorder's progress is more
than this many steps behind, so a fast session slows down instead of losing messages).

Lockstep (docs/architecture.md, "Lockstep"): joint_states(k) is stamped t_k = k·dt (integer ns) and follows
/clock(t_k); the node steps to k+1 only when the command stamped t_k has arrived.
"""
from __future__ import annotations

import collections
import math
import time

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from bento_control.graph.topics import JOINT_STATES, RECORDER_PROGRESS, VELOCITY_COMMAND
from bento_control.ros.common import (NS_PER_S, STEP_QOS, NodeFailure, SubscriptionPump,
                                      diagnostic_array, joint_array, main_for, set_stamp, stamp_ns,
                                      steady_timer)
from bento_sim.arm import JOINTS, ArmSim, ArmState


def parse_command(msg: JointState) -> dict[str, float]:
    """Joint -> velocity from a command message; ValueError says what is wrong with it."""
    names, velocity = list(msg.name), list(msg.velocity)
    if len(names) != len(velocity):
        raise ValueError(f"{len(names)} names but {len(velocity)} velocities")
    unknown = [n for n in names if n not in JOINTS]
    if unknown:
        raise ValueError(f"unknown joints {unknown} (joints: {', '.join(JOINTS)})")
    if len(set(names)) != len(names):
        raise ValueError(f"repeated joint names {names}")
    return dict(zip(names, velocity))


class ArmSimNode(Node):
    """Thin adapter: commands in -> :class:`ArmSim` steps -> joint states out."""

    def __init__(self) -> None:
        super().__init__("arm_sim")
        p = {name: self.declare_parameter(name, default).value for name, default in (
            ("lockstep", False), ("dt", 0.05), ("substeps", 12), ("seed", 0),
            ("watchdog_timeout", 0.25), ("lockstep_timeout", 30.0),
            ("expected_subscribers", 1), ("diagnostics_period", 1.0),
            ("recorder_lag_steps", 0), ("stop_after", 0.0))}
        self.lockstep = bool(p["lockstep"])
        self.dt_ns = round(p["dt"] * NS_PER_S)
        self.watchdog_timeout, self.lockstep_timeout = p["watchdog_timeout"], p["lockstep_timeout"]
        self.expected_subscribers = int(p["expected_subscribers"])
        self.sim = ArmSim(seed=p["seed"], dt=p["dt"], substeps=p["substeps"])
        self.state = self.sim.reset()
        self.step_k = 0
        self.stats = {"steps": 0, "missed_steps": 0, "rejected_commands": 0,
                      "stale_commands": 0, "watchdog_stops": 0}
        self.js_pub = self.create_publisher(JointState, JOINT_STATES, STEP_QOS)
        self.command_sub = self.create_subscription(JointState, VELOCITY_COMMAND,
                                                    self.on_command, STEP_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.command: dict[str, float] = {}
        self.stop_after_ns = round(p["stop_after"] * NS_PER_S)
        self.recorder_lag_ns = int(p["recorder_lag_steps"]) * self.dt_ns
        self.recorder_ns = 0  # how far the recorder has caught up (sim ns)
        self.held: dict[str, float] | None = None  # a command waiting for the recorder
        #: real time: command receipt minus its header stamp (the user command it answers), ns
        self.latency_ns: collections.deque[int] = collections.deque(maxlen=2000)
        self.born_ns = time.time_ns()  # real time: older commands were for no arm of ours
        self.first_command: float | None = None  # monotonic s
        self.last_command = -math.inf  # monotonic s
        self.last_tick = None
        self._diag_mark = (time.monotonic(), 0)
        if self.lockstep:
            self.clock_pub = self.create_publisher(Clock, "/clock", STEP_QOS)
            self.started = False
            self.waiting_since = time.monotonic()
            self.lockstep_timer = steady_timer(self, 0.05, self.lockstep_check)
            subs = [self.command_sub]
            self.progress_sub = None
            if self.recorder_lag_ns:
                self.progress_sub = self.create_subscription(Clock, RECORDER_PROGRESS,
                                                             self.on_recorder_progress, STEP_QOS)
                subs.append(self.progress_sub)
            self.pump = SubscriptionPump(self, subs)
        else:
            # commands are taken as they come (no executor wake-up per message); the step
            # runs on time between them
            self.pump = SubscriptionPump(self, [self.command_sub],
                                         tick=(p["dt"], self.real_time_tick))
        self.diag_timer = steady_timer(self, p["diagnostics_period"], self.publish_diagnostics)
        self.get_logger().info(f"arm_sim: {'lockstep (simulated time)' if self.lockstep else 'real time'}, "
                               f"dt {p['dt']} s, {p['substeps']} substeps")

    # -- messages ---------------------------------------------------------------------------
    def on_command(self, msg: JointState) -> None:
        try:
            command = parse_command(msg)
        except ValueError as err:
            self.stats["rejected_commands"] += 1
            self.get_logger().warning(f"rejected velocity command: {err}")
            return
        if not self.lockstep:
            stamp = stamp_ns(msg.header.stamp)
            age_ns = time.time_ns() - stamp
            if age_ns > self.watchdog_timeout * NS_PER_S or stamp < self.born_ns:
                self.stats["stale_commands"] += 1  # e.g. a publisher's history: never act on it
                return
            self.command, self.last_command = command, time.monotonic()
            self.first_command = self.first_command or self.last_command
            if self.last_command - self.first_command > 1.0:  # not the history at matching
                self.latency_ns.append(age_ns)
            return
        stamp = stamp_ns(msg.header.stamp)
        expected = self.step_k * self.dt_ns
        if not self.started or stamp < expected:
            self.stats["stale_commands"] += 1
            return
        if stamp > expected:
            self.stats["rejected_commands"] += 1
            self.get_logger().warning(f"rejected velocity command stamped {stamp} ns: "
                                      f"step {self.step_k} (t = {expected} ns) has not run yet")
            return
        if self.finished:
            return
        if (self.recorder_lag_ns and self.recorder_ns < expected - self.recorder_lag_ns
                and self.progress_sub.get_publisher_count()):
            self.held = command  # the recorder is behind: wait for it rather than lose data
            return
        self.advance(command)

    @property
    def finished(self) -> bool:
        """Lockstep with ``stop_after``: the last step has run; the arm idles."""
        return bool(self.stop_after_ns) and self.step_k * self.dt_ns >= self.stop_after_ns

    def on_recorder_progress(self, msg: Clock) -> None:
        self.recorder_ns = stamp_ns(msg.clock)
        if self.held is not None and self.recorder_ns >= self.step_k * self.dt_ns - self.recorder_lag_ns:
            command, self.held = self.held, None
            self.advance(command)

    def advance(self, command: dict[str, float]) -> None:
        self.state = self.sim.step(command)
        self.step_k += 1
        self.stats["steps"] += 1
        self.waiting_since = time.monotonic()
        self.publish_state(self.step_k * self.dt_ns)

    def publish_state(self, t_ns: int) -> None:
        if self.lockstep:
            clock = Clock()
            set_stamp(clock.clock, t_ns)
            self.clock_pub.publish(clock)
        self.js_pub.publish(joint_state(self.state, t_ns))

    # -- timers (wall clock) ---------------------------------------------------------------
    def real_time_tick(self) -> None:
        now = time.monotonic()
        if self.last_tick is not None:
            self.stats["missed_steps"] += max(0, round((now - self.last_tick) * NS_PER_S / self.dt_ns) - 1)
        self.last_tick = now
        # no joint moves on a command older than watchdog_timeout: a step that would end
        # past the deadline is not started with it
        if self.command and now + self.dt_ns / NS_PER_S - self.last_command > self.watchdog_timeout:
            self.command = {}
            self.stats["watchdog_stops"] += 1
            self.get_logger().warning(f"no velocity command for {self.watchdog_timeout} s: stopping")
        self.state = self.sim.step(self.command)
        self.stats["steps"] += 1
        self.publish_state(self.get_clock().now().nanoseconds)

    def lockstep_check(self) -> None:
        now = time.monotonic()
        if not self.started:
            if (self.js_pub.get_subscription_count() >= self.expected_subscribers
                    and self.command_sub.get_publisher_count() >= 1):
                self.started = True
                self.waiting_since = now
                self.get_logger().info("lockstep: subscribers matched, starting at t = 0")
                self.publish_state(0)
            return
        if self.held is not None and not self.progress_sub.get_publisher_count():
            command, self.held = self.held, None  # the recorder is gone: do not wait for it
            self.advance(command)
            return
        if now - self.waiting_since > self.lockstep_timeout and not self.finished:
            t = self.step_k * self.dt_ns / NS_PER_S
            if self.held is not None:
                raise NodeFailure(f"lockstep: step {self.step_k} (t = {t:.2f} s) waited for the "
                                  f"recorder to catch up (/bento/recorder/progress) for "
                                  f"{self.lockstep_timeout} s")
            raise NodeFailure(f"lockstep: no velocity command for step {self.step_k} "
                              f"(t = {t:.2f} s) within {self.lockstep_timeout} s")

    def publish_diagnostics(self) -> None:
        now = time.monotonic()
        mark_t, mark_steps = self._diag_mark
        rate = (self.stats["steps"] - mark_steps) / max(now - mark_t, 1e-9)
        self._diag_mark = (now, self.stats["steps"])
        values = {"mode": "lockstep" if self.lockstep else "real_time", "rate_hz": f"{rate:.2f}",
                  "sim_time_s": f"{self.step_k * self.dt_ns / NS_PER_S:.3f}" if self.lockstep
                  else f"{self.sim.t:.3f}",
                  "nonfinite_commands": str(self.sim.nonfinite_commands)}
        values |= {k: str(v) for k, v in self.stats.items()}
        if self.latency_ns:
            lat = sorted(self.latency_ns)
            values |= {"latency_p50_ms": f"{lat[len(lat) // 2] / 1e6:.3f}",
                       "latency_p99_ms": f"{lat[min(len(lat) - 1, int(0.99 * len(lat)))] / 1e6:.3f}",
                       "latency_n": str(len(lat))}
        bad = self.stats["rejected_commands"] or self.stats["missed_steps"]
        self.diag_pub.publish(diagnostic_array(
            self.get_clock().now().nanoseconds, "arm_sim: simulated Bento Arm", values,
            level=1 if bad else 0, hardware_id="pybullet",
            message="commands rejected or steps missed" if bad else "ok"))

    def destroy_node(self) -> None:
        self.sim.close()
        super().destroy_node()


def joint_state(state: ArmState, t_ns: int) -> JointState:
    """A JointState message (all four fields) of ``state`` stamped ``t_ns``."""
    return joint_array(t_ns, state.names, state.position, state.velocity, state.effort)


main = main_for(ArmSimNode)

if __name__ == "__main__":
    main()
