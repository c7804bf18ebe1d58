"""Per-subject EMG calibration (ROS-free): levels, thresholds and gains, the file, the check.

Raw samples are (n, 3) arrays of the (flexor, extensor, switch) channels in the amplifier's
units; envelopes (:class:`bento_control.core.emg.Envelope`) are in the same units; levels
normalised by the calibration are 0 at rest and 1 at maximum voluntary contraction (MVC).

* :func:`derive`: rest and MVC envelope levels from recordings, thresholds and gain by a
  fixed rule, checked (a contraction barely above rest is refused).
* :func:`save` / :func:`load`: ``DIR/<subject>/emg.yaml``, a ROS parameter file of the
  ``input`` node (``bento launch --config FILE``) with the rest in a comment line.
* :func:`check_channels`: a session's first second at rest: flat or saturated channels.
* :func:`run_calibration`: the procedure (rest, flexor, extensor, switch), on any capture.
"""
from __future__ import annotations

import datetime
import json
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import yaml

from bento_control.core.emg import Calibration, EmgSettings, Envelope
from bento_control.graph.config import ConfigError, node_params

CHANNELS = ("flexor", "extensor", "switch")
#: rest level = mean + REST_MARGIN sd of the rest envelope (as core.emg.calibrate)
REST_MARGIN = 1.0
#: a channel's MVC must be at least this many times its rest level
MIN_RATIO = 2.0
#: deadband = DEADBAND_SD x the larger normalised rest-envelope sd of the motion channels ...
DEADBAND_SD = 4.0
DEADBAND_RANGE = (0.02, 0.2)  # ... within these (normalised)
#: gain: full speed at this fraction of MVC (beyond the deadband) ...
FULL_SPEED_AT = 0.6
GAIN_RANGE = (1.0, 5.0)  # ... within these
#: switch release: this fraction of the switch channel's range, or SWITCH_NOISE_SD
#: normalised rest-envelope sd if that is higher, within SWITCH_RELEASE_RANGE ...
SWITCH_RELEASE_AT = 0.25
SWITCH_NOISE_SD = 6.0
SWITCH_RELEASE_RANGE = (0.1, 0.4)
#: ... threshold: this fraction, and at least SWITCH_HYSTERESIS above the release, at most 0.8
SWITCH_THRESHOLD_AT = 0.5
SWITCH_HYSTERESIS = 0.2
SWITCH_THRESHOLD_MAX = 0.8
#: flat: sd below FLAT_REL x the calibrated rest level (or exactly constant)
FLAT_REL = 0.02
#: saturated: at least CLIP_FRACTION of the samples at the same extreme value (more often
#: than any value in between: a rail, not coarse quantisation), or the rest envelope at or
#: above the calibrated MVC level
CLIP_FRACTION = 0.05
MARKER = "# bento-emg: "  # the comment line holding what is not a ROS parameter


class CalibrationError(ValueError):
    """A calibration that cannot be made, read or trusted (one line, naming channel or file)."""


@dataclass(frozen=True)
class SubjectEmg:
    """One subject's EMG calibration: envelope levels (amplifier units), normalised levels."""

    rest: tuple[float, float, float]
    mvc: tuple[float, float, float]
    deadband: float
    gain: float
    switch_threshold: float
    switch_release: float
    rate: float = 1000.0                       # Hz, of the recordings
    window: float = 0.1                        # s, envelope window the levels are for
    channel_map: tuple[int, int, int] = (0, 1, 2)
    stream: str = ""                           # the LSL query, e.g. "name=emg" or "type=EMG"
    date: str = ""                             # ISO 8601
    subject: str = ""
    rest_noise: tuple[float, ...] = field(default=())  # sd of the normalised rest envelope
    ratio: tuple[float, ...] = field(default=())       # mvc / rest per channel

    @property
    def calibration(self) -> Calibration:
        return Calibration(tuple(self.rest), tuple(self.mvc))

    def settings(self, base: EmgSettings = EmgSettings()) -> EmgSettings:
        """``base`` with this subject's rate, window, deadband, gain and switch levels."""
        return replace(base, rate=self.rate, window=self.window, deadband=self.deadband,
                       gain=self.gain, switch_threshold=self.switch_threshold,
                       switch_release=self.switch_release)


def _raw(samples: np.ndarray, what: str, settings: EmgSettings) -> np.ndarray:
    x = np.asarray(samples, dtype=float)
    n_win = max(1, round(settings.window * settings.rate))
    if x.ndim != 2 or x.shape[1] != 3:
        raise CalibrationError(f"{what}: need (n, 3) samples (flexor, extensor, switch), "
                               f"got shape {x.shape}")
    if len(x) < n_win:
        raise CalibrationError(f"{what}: {len(x)} samples, fewer than one envelope window "
                               f"({n_win} = {settings.window:g} s at {settings.rate:g} Hz)")
    return x


def envelopes(raw: np.ndarray, settings: EmgSettings) -> np.ndarray:
    """The envelope after each sample of ``raw`` (n, c), from the first full window on."""
    env = Envelope(raw.shape[1], settings.window, settings.rate)
    return np.array([env.update(row[None, :]).copy() for row in raw])[env.n - 1:]


def _clip(x: float, bounds: tuple[float, float]) -> float:
    return float(min(max(x, bounds[0]), bounds[1]))


def derive(rest: np.ndarray, contractions: Mapping[str, np.ndarray], settings: EmgSettings,
           stream: str = "", channel_map: Sequence[int] = (0, 1, 2), date: str | None = None,
           subject: str = "") -> SubjectEmg:
    """A subject's calibration from raw (n, 3) recordings at rest and of each maximal effort.

    ``contractions`` maps "flexor", "extensor" and "switch" to the recording of that
    channel's muscle contracted maximally. The rule:

    * rest level_i = mean + 1 sd of channel i's rest envelope (as ``core.emg.calibrate``);
      MVC_i = the largest envelope of channel i during its own contraction.
      CalibrationError if a rest channel is constant or MVC_i < 2 x rest level_i.
    * noise_i = sd of channel i's rest envelope / (MVC_i - rest_i) (normalised).
    * deadband = 4 x max(noise_flexor, noise_extensor), within [0.02, 0.2].
    * gain = 1 / (0.6 - deadband), within [1, 5]: 60 % of MVC is full speed.
    * switch_release = max(0.25, 6 x noise_switch), within [0.1, 0.4];
      switch_threshold = max(0.5, release + 0.2), at most 0.8.
    """
    x_rest = _raw(rest, "rest", settings)
    missing = [c for c in CHANNELS if c not in contractions]
    if missing:
        raise CalibrationError(f"contractions: missing {', '.join(missing)}")
    for i, name in enumerate(CHANNELS):
        if np.ptp(x_rest[:, i]) == 0.0:
            raise CalibrationError(f"{name}: rest recording reads flat (constant "
                                   f"{x_rest[0, i]:g}): electrode off or cable loose")
    rest_env = envelopes(x_rest, settings)
    level = rest_env.mean(axis=0) + REST_MARGIN * rest_env.std(axis=0)
    mvc = np.array([envelopes(_raw(contractions[name], name, settings), settings)[:, i].max()
                    for i, name in enumerate(CHANNELS)])
    ratio = mvc / level
    weak = [f"{name}: contraction {mvc[i]:.3g} barely above rest {level[i]:.3g} (ratio "
            f"{ratio[i]:.2g} < {MIN_RATIO:g})" for i, name in enumerate(CHANNELS)
            if not ratio[i] >= MIN_RATIO]
    if weak:
        raise CalibrationError("; ".join(weak) + ": check the electrode and repeat")
    noise = rest_env.std(axis=0) / (mvc - level)
    deadband = _clip(DEADBAND_SD * max(noise[0], noise[1]), DEADBAND_RANGE)
    gain = _clip(1.0 / (FULL_SPEED_AT - deadband), GAIN_RANGE)
    release = _clip(max(SWITCH_RELEASE_AT, SWITCH_NOISE_SD * noise[2]), SWITCH_RELEASE_RANGE)
    threshold = min(max(SWITCH_THRESHOLD_AT, release + SWITCH_HYSTERESIS), SWITCH_THRESHOLD_MAX)
    if date is None:
        date = datetime.datetime.now().astimezone().isoformat(timespec="seconds")
    return SubjectEmg(
        rest=tuple(float(v) for v in level), mvc=tuple(float(v) for v in mvc),
        deadband=deadband, gain=gain, switch_threshold=float(threshold),
        switch_release=release, rate=float(settings.rate), window=float(settings.window),
        channel_map=tuple(int(c) for c in channel_map), stream=stream, date=date,
        subject=subject, rest_noise=tuple(float(v) for v in noise),
        ratio=tuple(float(v) for v in ratio))


# -- the file -----------------------------------------------------------------------------
def _params(cal: SubjectEmg) -> dict:
    return {"input": {"ros__parameters": {
        "emg": {"rate": float(cal.rate), "window": float(cal.window),
                "deadband": float(cal.deadband), "gain": float(cal.gain),
                "switch_threshold": float(cal.switch_threshold),
                "switch_release": float(cal.switch_release),
                "calibration": {"rest": [float(v) for v in cal.rest],
                                "mvc": [float(v) for v in cal.mvc]}},
        "lsl": {"channel_map": [int(c) for c in cal.channel_map], **_stream(cal.stream)}}}}


def _stream(stream: str) -> dict:
    """The stream calibrated on (``name=X`` or ``type=T``) as the input node's ``lsl.*``, so
    the subject's trials read the same stream."""
    kind, _, value = stream.partition("=")
    if kind == "name" and value:
        return {"name": value}
    if kind == "type" and value:
        return {"name": "", "type": value}
    return {}


def save(path: str | Path, cal: SubjectEmg) -> Path:
    """Write ``cal`` to ``path`` (parents made; atomically), a parameter file of the input
    node; date, stream, subject and quality go in comment lines. Returns the path."""
    path = Path(path)
    meta = {"subject": cal.subject, "date": cal.date, "stream": cal.stream,
            "rest_noise": list(cal.rest_noise), "ratio": list(cal.ratio)}
    lines = [f"# EMG calibration of subject {cal.subject or '?'} ({cal.date}), stream "
             f"{cal.stream or '?'}: bento launch --config {path.name}",
             "# channels: flexor, extensor, switch; rest and mvc are envelope levels "
             "(amplifier units)"]
    lines += [f"# {name}: rest {cal.rest[i]:.4g}, mvc {cal.mvc[i]:.4g}"
              + (f", mvc/rest {cal.ratio[i]:.3g}, rest noise {cal.rest_noise[i]:.3g}"
                 if len(cal.ratio) == 3 and len(cal.rest_noise) == 3 else "")
              for i, name in enumerate(CHANNELS)]
    text = "\n".join(lines) + "\n" + MARKER + json.dumps(meta) + "\n"
    text += yaml.safe_dump(_params(cal), sort_keys=False, default_flow_style=None)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def _floats(path: Path, params: Mapping, key: str, n: int | None = None) -> tuple[float, ...]:
    if key not in params:
        raise CalibrationError(f"{path}: missing input.ros__parameters.{key}")
    value = params[key]
    seq = value if isinstance(value, list) else [value]
    try:
        out = tuple(float(v) for v in seq)
    except (TypeError, ValueError):
        raise CalibrationError(f"{path}: {key} is not numeric: {value!r}") from None
    if n is not None and (not isinstance(value, list) or len(out) != n):
        raise CalibrationError(f"{path}: {key} needs {n} values (flexor, extensor, switch), "
                               f"got {value!r}")
    return out


def load(path: str | Path) -> SubjectEmg:
    """Read a file :func:`save` wrote; CalibrationError "<path>: ..." when it cannot."""
    path = Path(path)
    if not path.is_file():
        raise CalibrationError(f"{path}: no such calibration file (run bento study calibrate)")
    try:
        p = node_params([path], "input")
        text = path.read_text()
    except (ConfigError, OSError) as err:
        raise CalibrationError(str(err)) from err
    meta: dict = {}
    for line in text.splitlines():
        if line.startswith(MARKER):
            try:
                meta = json.loads(line[len(MARKER):])
            except ValueError:
                raise CalibrationError(f"{path}: unreadable {MARKER.strip()} line") from None
    rest = _floats(path, p, "emg.calibration.rest", 3)
    mvc = _floats(path, p, "emg.calibration.mvc", 3)
    bad = [n for n, r, m in zip(CHANNELS, rest, mvc) if not m > r]
    if bad:
        raise CalibrationError(f"{path}: mvc not above rest for {', '.join(bad)}")
    one = {k: _floats(path, p, f"emg.{k}")[0] for k in
           ("deadband", "gain", "switch_threshold", "switch_release", "rate", "window")}
    cmap = p.get("lsl.channel_map", [0, 1, 2])
    if not (isinstance(cmap, list) and len(cmap) == 3 and all(isinstance(c, int) for c in cmap)):
        raise CalibrationError(f"{path}: lsl.channel_map needs 3 channel indices, got {cmap!r}")
    return SubjectEmg(rest=rest, mvc=mvc, **one, channel_map=tuple(cmap),
                      stream=str(meta.get("stream", "")), date=str(meta.get("date", "")),
                      subject=str(meta.get("subject", "")),
                      rest_noise=tuple(float(v) for v in meta.get("rest_noise", ())),
                      ratio=tuple(float(v) for v in meta.get("ratio", ())))


# -- the check at the start of a session -------------------------------------------------
def _rail(x: np.ndarray) -> tuple[float, float] | None:
    """(value, fraction) of an extreme value held by >= CLIP_FRACTION of ``x`` and more
    often than any value in between; None if there is none."""
    lo, hi = float(x.min()), float(x.max())
    tol = 1e-9 * max(1.0, abs(lo), abs(hi))
    at = {v: np.abs(x - v) <= tol for v in (hi, lo)}
    inner = x[~(at[hi] | at[lo])]
    most = np.unique(inner, return_counts=True)[1].max() if inner.size else 0
    for v, mask in at.items():
        if mask.mean() >= CLIP_FRACTION and mask.sum() > most:
            return v, float(mask.mean())
    return None


def check_channels(samples: np.ndarray, cal: SubjectEmg,
                   settings: EmgSettings | None = None) -> list[str]:
    """Problems of raw (n, 3) samples taken at rest against ``cal``: one line per channel
    that reads flat or saturated (thresholds: FLAT_REL, CLIP_FRACTION); [] when all is well."""
    settings = settings or cal.settings()
    x = _raw(samples, "EMG check", settings)
    seconds = len(x) / settings.rate
    env = envelopes(x, settings).mean(axis=0)
    problems = []
    for i, name in enumerate(CHANNELS):
        col = x[:, i]
        sd = float(col.std())
        if np.ptp(col) == 0.0 or sd < FLAT_REL * cal.rest[i]:
            problems.append(f"{name} reads flat (sd {sd:.3g} over {seconds:.1f} s, calibrated "
                            f"rest {cal.rest[i]:.3g}): electrode off or cable loose")
        elif (rail := _rail(col)) is not None:
            problems.append(f"{name} saturated ({100 * rail[1]:.0f} % of samples at "
                            f"{rail[0]:.4g} over {seconds:.1f} s): amplifier clipping, check "
                            "the gain and the electrode contact")
        elif env[i] >= cal.mvc[i]:
            problems.append(f"{name} saturated (rest envelope {env[i]:.3g} at or above its "
                            f"calibrated MVC {cal.mvc[i]:.3g}): check the electrode contact "
                            "and the cable")
    return problems


def check_failed(problems: Sequence[str]) -> CalibrationError:
    """The one-line error for :func:`check_channels`'s problems."""
    return CalibrationError(f"EMG check failed: {'; '.join(problems)}; stop and fix the electrodes")


# -- the procedure -------------------------------------------------------------------------
PROMPTS = {
    "rest": "Relax your arm completely",
    "flexor": "Contract the flexor (close the hand, bend the wrist) as hard as you can",
    "extensor": "Contract the extensor (open the hand, lift the wrist) as hard as you can",
    "switch": "Contract the switch muscle as hard as you can",
}


def run_calibration(capture: Callable[[float], np.ndarray],
                    prompt: Callable[[str, float], None], settings: EmgSettings,
                    rest_s: float = 5.0, contraction_s: float = 3.0, stream: str = "",
                    channel_map: Sequence[int] = (0, 1, 2), subject: str = "",
                    date: str | None = None) -> SubjectEmg:
    """Rest, then each channel's maximal contraction: ``prompt(text, seconds)`` tells the
    subject, then ``capture(seconds)`` returns that phase's raw (n, 3) samples; derived."""
    if not (rest_s > 0 and contraction_s > 0):
        raise CalibrationError(f"phases need > 0 s, got rest {rest_s} s, "
                               f"contraction {contraction_s} s")
    recorded = {}
    for phase, text in PROMPTS.items():
        seconds = rest_s if phase == "rest" else contraction_s
        prompt(text, seconds)
        recorded[phase] = capture(seconds)
    rest = recorded.pop("rest")
    return derive(rest, recorded, settings, stream=stream, channel_map=channel_map, date=date,
                  subject=subject)
