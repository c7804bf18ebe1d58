"""``bento launch``: start the whole graph, supervise it, record it, summarise it.

    bento launch [--config FILE] [--method static|adaptive|autonomous|autonomous-feedback]
                 [--input sim_user|gamepad|emg_lsl|emg_synthetic] [--duration S]
                 [--sim-time|--real-time] [--seed N] [--bag-dir DIR] [--label L]
                 [--no-record] [--domain-id N] [--nodes a,b,...]
                 [--network [--interface IF] [--peers HOST,...] [--no-source-check]]
                 [--let-cpus-idle] [--engine graph|inproc] [--json]
                 [--live] [--live-port P] [--live-host H]
                 [--arm sim|dxl|dxl-emulated] [--port DEV] [--baud B]

Plans the session (:mod:`bento_control.graph.plan`), runs it — on the graph, one process per
node (:class:`~bento_control.launch.session.LaunchedSession`, the default), or on the
in-process engine (:class:`~bento_control.engine.engine.Engine`: the same roles, steps and
bag, without processes; simulated inputs in simulated time only) — and prints the bag path
and a summary computed from the controller's counters.
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import sys
from pathlib import Path

from bento_control.bag.errors import BagError
from bento_control.bag.record import new_bag_path
from bento_control.cli.args import OneLineParser
from bento_control.graph.plan import ARMS, INPUTS, METHODS, TASKS, PlanError, plan
from bento_control.graph.step import SIMULATED_INPUTS
from bento_control.launch.emulator import EmulatorError, emulated_bus
from bento_control.launch.session import LaunchedSession, LaunchError, status
from bento_control.graph.nodes import LIVE_HOST, LIVE_PORT
from bento_control.launch.transport import Network
from bento_control.live import loopback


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
        memory = "" if s.get("engine") == "inproc" else f", graph {s['graph_rss_mb']:.0f} MB"
        lines.append(f"  speed:           {s['x_realtime']:.1f}x real time "
                     f"({s['wall_s']:.1f} s wall, start-up excluded){memory}")
    if s.get("shm_segments_removed"):
        lines.append(f"  shm cleaned:     {s['shm_segments_removed']} stale Fast DDS files "
                     "(/dev/shm) left by killed nodes")
    lines.append(f"  bag:             {s['bag'] or '(not recorded)'}")
    if s["bag"]:
        lines.append(f"  next:            bento evaluate {s['bag']}")
    return "\n".join(lines)


def parser() -> argparse.ArgumentParser:
    ap = OneLineParser(prog="bento launch", description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", action="append", default=[], metavar="FILE",
                    help="a ROS parameter file applied after config/*.yaml (repeatable)")
    ap.add_argument("--method", default="autonomous-feedback", choices=METHODS)
    ap.add_argument("--input", default="sim_user", choices=INPUTS)
    ap.add_argument("--task", default="experiment2", choices=TASKS,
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
                    help="start only these nodes (recorder, live, learner, predictor, haptic, "
                         "controller, input, arm): one graph over two machines")
    ap.add_argument("--network", action="store_true",
                    help="let the graph reach other hosts (two-machine graphs; docs/network.md); "
                         "by default it listens on 127.0.0.1 only")
    ap.add_argument("--interface", default=None, metavar="IF",
                    help="--network: only this interface (and loopback), e.g. eth1")
    ap.add_argument("--peers", default="", metavar="HOST,...",
                    help="--network: discover only these hosts (unicast; no multicast)")
    ap.add_argument("--no-source-check", action="store_true",
                    help="--network: let nodes the plan does not name publish commands "
                         "(by default such a publisher stops the arm)")
    ap.add_argument("--let-cpus-idle", action="store_true",
                    help="real time: do not hold /dev/cpu_dma_latency at 0 (by default the "
                         "CPUs poll instead of idling deeply while a session runs, as root)")
    ap.add_argument("--engine", default="graph", choices=("graph", "inproc"),
                    help="graph: one process per node (default); inproc: the same roles and "
                         "steps in this process (simulated time, much faster)")
    ap.add_argument("--arm", default="sim", choices=ARMS,
                    help="sim: the PyBullet arm (default); dxl: the Dynamixel driver on a real "
                         "Bento Arm (--port); dxl-emulated: the driver on the servo-bus "
                         "emulator (real time)")
    ap.add_argument("--port", default="", metavar="DEV",
                    help="--arm dxl: the servo bus's USB adapter, e.g. /dev/ttyUSB0")
    ap.add_argument("--baud", type=int, default=0, metavar="B",
                    help="--arm dxl: baud rate (default: config/bento_arm_dxl.yaml, 1000000)")
    ap.add_argument("--live", action="store_true",
                    help="serve the session live to Foxglove (WebSocket, ws://127.0.0.1:8765; "
                         "docs/live.md)")
    ap.add_argument("--live-port", type=int, default=LIVE_PORT, metavar="P",
                    help=f"--live: the WebSocket port (default {LIVE_PORT})")
    ap.add_argument("--live-host", default=LIVE_HOST, metavar="H",
                    help="--live: the address to listen on (default 127.0.0.1, this host only; "
                         "another opens the view to whoever can reach it)")
    ap.add_argument("--json", action="store_true", help="print the summary as one JSON line")
    return ap


def launch(args: argparse.Namespace) -> dict:
    """Plan and run one session from parsed arguments; returns the summary dict."""
    if args.engine == "inproc":
        inproc_choices(args)
    if args.domain_id is not None and not 0 <= args.domain_id <= 232:
        raise PlanError(f"--domain-id must be in 0..232, got {args.domain_id}")
    if args.live:
        live_port_free(args.live_host, args.live_port)
    if not args.network:
        given = [f for f, on in (("--interface", args.interface), ("--peers", args.peers),
                                 ("--no-source-check", args.no_source_check)) if on]
        if given:
            raise PlanError(f"{', '.join(given)}: only with --network")
    label = args.label or args.method
    session_dir = new_bag_path(args.bag_dir, label)
    if args.arm == "dxl-emulated":
        if args.port:
            raise PlanError("--arm dxl-emulated makes its own bus: no --port")
        try:
            with emulated_bus(session_dir.with_name(session_dir.name + ".logs")) as port:
                return run_launch(args, session_dir, port)
        except EmulatorError as err:
            raise PlanError(str(err)) from err
    if args.arm == "dxl" and args.port and not os.path.exists(args.port):
        raise PlanError(f"--port {args.port}: no such device (is the USB adapter plugged in? "
                        "ls /dev/ttyUSB* /dev/serial/by-id/)")
    return run_launch(args, session_dir, args.port)


def live_port_free(host: str, port: int) -> None:
    """PlanError now, not a recorder failing at start, when the live view cannot listen there."""
    if not 0 <= port <= 65535:
        raise PlanError(f"--live-port must be in 0..65535 (0: any free port), got {port}")
    if port == 0:
        return
    import socket
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            s.bind((host, port))
    except OSError as err:
        raise PlanError(f"--live-port {port} on {host}: {err.strerror} (another live view? "
                        "--live-port 0 picks a free port)") from err


def run_launch(args: argparse.Namespace, session_dir: Path, port: str) -> dict:
    """Plan and run the session into ``session_dir`` (the arm's bus on ``port``)."""
    record = not args.no_record
    only = args.nodes.split(",") if args.nodes else None
    from bento_control.graph.config import ConfigError
    from bento_control.roles.declared import check_files
    try:
        check_files(args.config)
    except ConfigError as err:
        raise PlanError(str(err)) from err
    session_plan = plan(
        args.method, args.input, args.sim_time, args.seed, args.duration,
        session_dir if record else None, record, [Path(c) for c in args.config], only,
        checkpoint_dir=session_dir.with_name(session_dir.name + ".logs") / "checkpoints",
        task=args.task, arm=args.arm, port=port, baud=args.baud,
        live=(args.live_host, args.live_port) if args.live else None,
        source_check=args.network and not args.no_source_check)
    if args.live and not args.json:
        where = f"ws://{args.live_host}:{args.live_port}" if args.live_port else \
            f"a free port on {args.live_host} (the recorder's log names it)"
        status(f"live view: {where} (Foxglove: Open connection, Foxglove WebSocket; "
               "layout config/foxglove/bento_layout.json)")
        if not loopback(args.live_host):
            status(f"warning: the live view listens on {args.live_host}: anyone who can reach "
                   "it can watch the session")
    if args.engine == "inproc":
        return run_inproc(session_plan, session_dir if record else None, quiet=args.json)
    network = Network(args.interface, tuple(p for p in args.peers.split(",") if p)) \
        if args.network else None
    session = LaunchedSession(session_plan, session_dir, session_dir if record else None,
                              args.domain_id, network, quiet=args.json,
                              hold_cpu_latency=not args.let_cpus_idle)
    return session.run()


def inproc_choices(args: argparse.Namespace) -> None:
    """PlanError for a choice the in-process engine cannot honour."""
    given = [flag for flag, on in (("--domain-id", args.domain_id is not None),
                                   ("--nodes", bool(args.nodes)), ("--network", args.network),
                                   ("--live", args.live),
                                   (f"--arm {args.arm}", args.arm != "sim"))
             if on]
    if given:
        raise PlanError(f"--engine inproc runs no ROS graph: {', '.join(given)} do not apply")
    if args.input not in SIMULATED_INPUTS or args.sim_time is False:
        raise PlanError("--engine inproc runs simulated inputs (sim_user, emg_synthetic) in "
                        "simulated time; hardware and --real-time need --engine graph")


def run_inproc(session_plan, bag: Path | None, quiet: bool = False) -> dict:
    """One session on the in-process engine; the summary has the launch's keys."""
    from bento_control.engine.engine import EngineError, run_planned

    def progress(t: float, state: dict) -> None:
        if not quiet:
            status(f"t = {t:.1f} / {session_plan.duration_s:g} s, "
                   f"{state.get('manual_switches', 0)} manual / "
                   f"{state.get('autonomous_switches', 0)} automatic switches")
    if not quiet:
        status("in-process engine: session running (Ctrl-C ends it)")
    try:
        return run_planned(session_plan, bag, progress)
    except EngineError as err:
        raise PlanError(str(err)) from err


def end_sessions_on_termination() -> None:
    """SIGTERM and SIGHUP (a closed terminal, `kill`) end a session like Ctrl-C does."""
    for sig in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, _interrupt)


def run_session(argv: list[str]) -> dict:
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
