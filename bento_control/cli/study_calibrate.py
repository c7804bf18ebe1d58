"""``bento study calibrate``: a subject's EMG calibration over LSL, and the check before a trial.

    bento study calibrate --subject ID [--out DIR] [--stream NAME] [--type EMG]
                          [--channel-map 0,1,2] [--rest-s 5] [--contraction-s 3]
                          [--countdown 3] [--resolve-timeout 5] [--yes]

Tells the subject what to do (rest, then a maximal contraction of the flexor, the extensor
and the switch muscle), each phase after Enter (not with ``--yes``) and a countdown,
records it from the LSL stream (:class:`bento_control.devices.lsl.LslCapture`), derives
the levels, thresholds and gain (:mod:`bento_control.study.emg_calibration`) and saves them
to ``DIR/<subject>/emg.yaml``, a parameter file for ``bento launch --config``. Processing
settings (``emg.rate``, ``emg.window``) and the stream defaults (``lsl.*``) come from
``config/input.yaml``. :func:`check_before_trial` checks the channels at the start of a
session against that file.
"""
from __future__ import annotations

import sys
import time
from dataclasses import fields
from pathlib import Path

from bento_control.cli.args import OneLineParser
from bento_control.core.emg import EmgSettings
from bento_control.graph.config import ConfigError, node_params
from bento_control.paths import config_file
from bento_control.study.emg_calibration import (CHANNELS, CalibrationError, SubjectEmg,
                                                 check_channels, check_failed, load,
                                                 run_calibration, save)
from bento_control.study.subject import SubjectError, check_code

PROG = "bento study calibrate"


def input_params() -> dict:
    """The input node's parameters from ``config/input.yaml`` (flattened)."""
    return node_params([config_file("input")], "input")


def emg_settings(params: dict) -> EmgSettings:
    """EmgSettings from ``emg.*`` parameters (defaults for what is not given)."""
    given = {f.name: params[f"emg.{f.name}"] for f in fields(EmgSettings)
             if f"emg.{f.name}" in params}
    return EmgSettings(**given)


def stream_query(name: str, stream_type: str) -> str:
    """The text saved as ``stream``: ``name=NAME`` or ``type=TYPE``."""
    return f"name={name}" if name else f"type={stream_type}"


def parse_stream(text: str) -> tuple[str, str]:
    """``name=X`` -> (X, "EMG"); ``type=Y`` -> ("", Y); anything else: ("", "EMG")."""
    key, _, value = text.partition("=")
    return (value, "EMG") if key == "name" and value else ("", value if key == "type" and value
                                                           else "EMG")


def check_before_trial(emg_yaml: Path, seconds: float = 1.0, name: str | None = None,
                       stream_type: str | None = None, resolve_timeout: float = 5.0) -> None:
    """Record ``seconds`` s at rest from the subject's stream (the one saved in ``emg_yaml``
    unless ``name``/``stream_type`` say otherwise) and check every channel against the
    calibration; CalibrationError (one line, every problem, or the stream missing) if any."""
    from bento_control.devices.lsl import LslCapture, StreamLost
    cal = load(emg_yaml)
    if name is None and stream_type is None:
        name, stream_type = parse_stream(cal.stream)
    capture = LslCapture(name or "", stream_type or "EMG", cal.channel_map, cal.rate,
                         resolve_timeout)
    try:
        samples = capture(seconds)
    except StreamLost as err:
        raise CalibrationError(f"EMG check failed: {err}; is the amplifier streaming?") from err
    finally:
        capture.close()
    problems = check_channels(samples, cal)
    if problems:
        raise check_failed(problems)


def announce(text: str, seconds: float, wait: bool, countdown: int) -> None:
    """Print the instruction; wait for Enter (``wait``); count down ``countdown`` s."""
    print(f"\n{text} ({seconds:g} s).", flush=True)
    if wait:
        input("  Press Enter when ready ... ")
    for k in range(countdown, 0, -1):
        print(f"  {k} ...", flush=True)
        time.sleep(1.0)
    print("  now", flush=True)


def report(cal: SubjectEmg, path: Path) -> str:
    """The result as lines: levels per channel, the derived values, the file."""
    lines = [f"{'channel':9} {'rest':>9} {'mvc':>9} {'mvc/rest':>9} {'noise':>7}"]
    for i, name in enumerate(CHANNELS):
        lines.append(f"{name:9} {cal.rest[i]:9.4g} {cal.mvc[i]:9.4g} {cal.ratio[i]:9.3g} "
                     f"{cal.rest_noise[i]:7.3g}")
    lines += [f"deadband: {cal.deadband:.3g}", f"gain: {cal.gain:.3g}",
              f"switch_threshold: {cal.switch_threshold:.3g}",
              f"switch_release: {cal.switch_release:.3g}", f"saved: {path}"]
    return "\n".join(lines)


def channel_map(text: str) -> list[int]:
    try:
        out = [int(v) for v in text.split(",")]
    except ValueError:
        out = []
    if len(out) != 3 or min(out) < 0:
        raise ValueError(text)
    return out


def positive(text: str) -> float:
    value = float(text)
    if not value > 0:
        raise ValueError(text)
    return value


def main(argv: list[str] | None = None) -> int:
    try:
        params = input_params()
        settings = emg_settings(params)
    except (ConfigError, OSError) as err:
        print(f"{PROG}: {err}", file=sys.stderr)
        return 1
    parser = OneLineParser(prog=PROG, description=__doc__.split("\n\n")[0])
    parser.add_argument("--subject", required=True, help="subject code, e.g. S01 (not a name)")
    parser.add_argument("--out", type=Path, default=Path("studies"),
                        help="study directory: writes OUT/<subject>/emg.yaml (default studies)")
    parser.add_argument("--stream", default=str(params.get("lsl.name", "")),
                        help="LSL stream name (default lsl.name; empty: by --type)")
    parser.add_argument("--type", default=str(params.get("lsl.type", "EMG")),
                        help="LSL stream type when no name is given (default lsl.type)")
    parser.add_argument("--channel-map", type=channel_map,
                        default=list(params.get("lsl.channel_map", [0, 1, 2])),
                        help="stream channels of flexor, extensor, switch (default 0,1,2)")
    parser.add_argument("--rest-s", type=positive, default=5.0, help="s of rest (default 5)")
    parser.add_argument("--contraction-s", type=positive, default=3.0,
                        help="s of each maximal contraction (default 3)")
    parser.add_argument("--countdown", type=int, choices=range(0, 11), default=3, metavar="S",
                        help="s counted down before each phase (default 3)")
    parser.add_argument("--resolve-timeout", type=positive, default=5.0,
                        help="s to look for the stream (default 5)")
    parser.add_argument("--yes", action="store_true", help="do not wait for Enter")
    a = parser.parse_args(argv)
    try:
        check_code(a.subject)
    except SubjectError as err:
        parser.error(str(err))
    from bento_control.devices.lsl import LslCapture, StreamLost
    capture = LslCapture(a.stream, a.type, a.channel_map, settings.rate, a.resolve_timeout)
    try:
        capture.open()
        print(f"Calibrating {a.subject} on the LSL stream with {capture.query} "
              f"({capture.rate:g} Hz, channels {a.channel_map}).", flush=True)
        cal = run_calibration(capture, lambda text, s: announce(text, s, not a.yes, a.countdown),
                              settings, a.rest_s, a.contraction_s,
                              stream=stream_query(a.stream, a.type),
                              channel_map=a.channel_map, subject=a.subject)
        path = save(a.out / a.subject / "emg.yaml", cal)
    except (CalibrationError, StreamLost, OSError) as err:
        print(f"{PROG}: {err}", file=sys.stderr)
        return 1
    except EOFError:
        print(f"{PROG}: no input to wait for Enter on (use --yes); nothing saved", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted; nothing saved", file=sys.stderr)
        return 130
    finally:
        capture.close()
    print("\n" + report(cal, path))
    return 0


if __name__ == "__main__":
    sys.exit(main())
