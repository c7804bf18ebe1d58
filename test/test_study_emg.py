"""Per-subject EMG calibration: the rule on known signals, the file, the channel check, the
procedure, and all of it against real pylsl outlets playing a recorded rest/contraction
pattern (bento_control.study.emg_calibration, devices.lsl.LslCapture, cli.study_calibrate)."""
import os
import threading
import time
import uuid
from dataclasses import replace

import numpy as np
import pytest

from bento_control.cli import study_calibrate
from bento_control.core.emg import EmgSettings, calibrate
from bento_control.devices.lsl import LslCapture, StreamLost, pylsl  # LSLAPICFG first
from bento_control.graph.config import node_params
from bento_control.paths import config_file
from bento_control.study.emg_calibration import (CHANNELS, PROMPTS, CalibrationError,
                                                 check_channels, derive, load, run_calibration,
                                                 save)

S = EmgSettings()
RATE, CHUNK = 1000.0, 20
REST_SD, BURST_SD = 0.01, 0.5
PHASE_OF = {text: phase for phase, text in PROMPTS.items()}


def alternating(values, n=1000):
    """(n, 3) samples cycling through the rows of ``values`` (one row per sample)."""
    v = np.asarray(values, dtype=float)
    return np.resize(v, (n, 3)) if v.ndim == 2 else np.tile(v, (n, 1))


def recordings(seed=0, n=1000, burst=BURST_SD):
    rng = np.random.default_rng(seed)
    rest = rng.normal(0, REST_SD, (n, 3))
    con = {}
    for i, c in enumerate(CHANNELS):
        con[c] = rng.normal(0, REST_SD, (n, 3))
        con[c][:, i] = rng.normal(0, burst, n)
    return rest, con


@pytest.fixture(scope="module")
def cal():
    rest, con = recordings()
    return derive(rest, con, S, stream="name=x", date="2025-01-01T00:00:00+00:00", subject="S01")


# -- the rule -------------------------------------------------------------------------------
def test_derive_known_answer_with_a_one_sample_envelope():
    s = EmgSettings(window=0.001)  # one sample: the envelope is |x|
    # rest |x| alternates: flexor/extensor 0.01, 0.03 (mean 0.02, sd 0.01), switch 0, 0.1
    rest = alternating([[0.01, -0.01, 0.0], [-0.03, 0.03, 0.1]])
    con = {c: alternating([[0.01, 0.01, 0.0]]) for c in CHANNELS}
    con["flexor"][500, 0], con["extensor"][7, 1], con["switch"][3, 2] = 0.5, -0.5, 1.0
    cal = derive(rest, con, s)
    assert cal.rest == pytest.approx((0.03, 0.03, 0.1))  # mean + 1 sd
    assert cal.mvc == pytest.approx((0.5, 0.5, 1.0))
    noise = 0.01 / (0.5 - 0.03)
    assert cal.rest_noise == pytest.approx((noise, noise, 0.05 / 0.9))
    assert cal.ratio == pytest.approx((0.5 / 0.03, 0.5 / 0.03, 10.0))
    assert cal.deadband == pytest.approx(4 * noise)
    assert cal.gain == pytest.approx(1 / (0.6 - 4 * noise))
    assert cal.switch_release == pytest.approx(6 * 0.05 / 0.9)  # above the 0.25 floor
    assert cal.switch_threshold == pytest.approx(6 * 0.05 / 0.9 + 0.2)
    assert (cal.rate, cal.window, cal.channel_map) == (1000.0, 0.001, (0, 1, 2))


def test_derive_keeps_its_values_within_bounds():
    s = EmgSettings(window=0.001)
    quiet = derive(alternating([[0.01] * 3, [-0.01] * 3]),  # constant |x|: no envelope noise
                   {c: alternating([[0.5, 0.5, 0.5]]) for c in CHANNELS}, s)
    assert (quiet.deadband, quiet.gain) == (0.02, pytest.approx(1 / 0.58))
    assert (quiet.switch_release, quiet.switch_threshold) == (0.25, 0.5)
    noisy = derive(alternating([[0.0] * 3, [0.2] * 3]),
                   {c: alternating([[1.0] * 3]) for c in CHANNELS}, s)
    assert (noisy.deadband, noisy.gain) == (0.2, 2.5)  # 1 / (0.6 - 0.2)
    assert (noisy.switch_release, noisy.switch_threshold) == (0.4, pytest.approx(0.6))


def test_derive_levels_are_core_calibrates(cal):
    rest, con = recordings()
    own = np.column_stack([con[c][:, i] for i, c in enumerate(CHANNELS)])
    core = calibrate(rest, own, S.window, S.rate)
    assert cal.rest == pytest.approx(core.rest, rel=1e-12)
    assert cal.mvc == pytest.approx(core.mvc, rel=1e-12)
    assert (cal.deadband, cal.switch_release, cal.switch_threshold) == (0.02, 0.25, 0.5)


def test_a_weak_contraction_or_a_flat_rest_is_refused():
    rest, con = recordings()
    con["switch"][:, 2] *= 1.2 * REST_SD / BURST_SD  # barely above rest
    with pytest.raises(CalibrationError, match=r"^switch: contraction 0\.0\d+ barely above rest "
                       r"0\.00\d+ \(ratio 1\.\d+ < 2\): check the electrode and repeat$"):
        derive(rest, con, S)
    rest, con = recordings()
    rest[:, 1] = 0.0
    with pytest.raises(CalibrationError, match="^extensor: rest recording reads flat"):
        derive(rest, con, S)
    with pytest.raises(CalibrationError, match="missing switch"):
        derive(rest, {"flexor": con["flexor"], "extensor": con["extensor"]}, S)
    with pytest.raises(CalibrationError, match=r"flexor: 50 samples, fewer than one envelope"):
        derive(recordings()[0], {**con, "flexor": con["flexor"][:50]}, S)
    with pytest.raises(CalibrationError, match=r"rest: need \(n, 3\) samples"):
        derive(rest[:, :2], con, S)


# -- the file -------------------------------------------------------------------------------
def test_save_load_round_trip_and_the_input_node_reads_it(cal, tmp_path):
    path = save(tmp_path / "S01" / "emg.yaml", cal)
    assert path == tmp_path / "S01" / "emg.yaml" and os.listdir(path.parent) == ["emg.yaml"]
    assert load(path) == cal
    p = node_params([path], "input")
    assert p["emg.calibration.rest"] == list(cal.rest) and p["emg.calibration.mvc"] == list(cal.mvc)
    assert (p["emg.deadband"], p["emg.gain"]) == (cal.deadband, cal.gain)
    assert (p["emg.switch_threshold"], p["emg.switch_release"]) == (0.5, 0.25)
    from bento_control.roles.user_input import PARAMS, InputRole
    assert set(p) <= set(PARAMS)  # nothing rclpy would reject as undeclared
    role = InputRole(node_params([config_file("input"), path], "input"))
    assert role.calibration == cal.calibration and role.settings == cal.settings()
    from rclpy.parameter import parameter_dict_from_yaml_file
    assert set(parameter_dict_from_yaml_file(str(path), target_nodes=["input"])) == set(p)
    assert "S01" in path.read_text().splitlines()[0]


def test_load_names_the_file_and_the_field(cal, tmp_path):
    missing = tmp_path / "nobody" / "emg.yaml"
    with pytest.raises(CalibrationError, match=f"^{missing}: no such calibration file"):
        load(missing)
    path = save(tmp_path / "emg.yaml", cal)
    text = path.read_text()
    path.write_text(text.replace("        mvc:", "        other:"))
    with pytest.raises(CalibrationError,
                       match=f"^{path}: missing input.ros__parameters.emg.calibration.mvc"):
        load(path)
    path.write_text(text.replace("rest: [", "rest: [0.1, "))
    with pytest.raises(CalibrationError, match=f"^{path}: emg.calibration.rest needs 3 values"):
        load(path)
    path.write_text("- not a mapping\n")
    with pytest.raises(CalibrationError, match=f"^{path}: not a mapping"):
        load(path)


# -- the check ------------------------------------------------------------------------------
def test_check_channels_fine_flat_and_saturated(cal):
    rng = np.random.default_rng(5)
    x = rng.normal(0, REST_SD, (1000, 3))
    assert check_channels(x, cal) == []
    q = rng.choice([-0.01, 0.0, 0.01], size=1000, p=[0.15, 0.7, 0.15])  # coarse ADC, quiet
    assert check_channels(np.column_stack([q, x[:, 1], x[:, 2]]), cal) == []
    bad = x.copy()
    bad[:, 0] = 0.0
    bad[:, 1] = np.clip(rng.normal(0, 1.0, 1000), -0.3, 0.3)  # clipping at the rails
    bad[:, 2] = rng.normal(0, 1.0, 1000)  # rest envelope ~0.8 above its MVC ~0.47
    problems = check_channels(bad, cal)
    assert len(problems) == 3
    assert problems[0].startswith("flexor reads flat (sd 0 over 1.0 s")
    assert problems[0].endswith("electrode off or cable loose")
    assert problems[1].startswith("extensor saturated (")
    assert "samples at 0.3 over 1.0 s" in problems[1]
    assert problems[2].startswith("switch saturated (rest envelope 0.")
    assert "above its calibrated MVC" in problems[2]


# -- the procedure --------------------------------------------------------------------------
def test_run_calibration_prompts_each_phase_before_capturing_it():
    rest, con = recordings()
    by_phase = {"rest": rest, **con}
    log = []

    def prompt(text, seconds):
        log.append(("prompt", PHASE_OF[text], seconds))

    def capture(seconds):
        log.append(("capture", log[-1][1], seconds))
        return by_phase[log[-1][1]]
    got = run_calibration(capture, prompt, S, stream="type=EMG", channel_map=(2, 0, 3),
                          subject="S02", date="d")
    assert log == [(what, phase, 5.0 if phase == "rest" else 3.0)
                   for phase in ("rest",) + CHANNELS for what in ("prompt", "capture")]
    assert got == derive(rest, con, S, stream="type=EMG", channel_map=(2, 0, 3), subject="S02",
                         date="d")
    assert PROMPTS["rest"] == "Relax your arm completely"


# -- against real pylsl outlets -------------------------------------------------------------
class Player:
    """A real pylsl outlet playing a recorded pattern at 1 kHz in 20 ms chunks (paced in real
    time): rest noise (sd 0.01) on every channel and, in a contraction phase, a burst (sd
    0.5) on that channel's stream channel; ``flat`` channels read 0. :meth:`phase` returns
    once the new phase's pattern is the one being pushed."""

    def __init__(self, channel_map=(0, 1, 2), n_channels=4, flat=()):
        self.name = f"bento-test-{os.getpid()}-{uuid.uuid4().hex[:8]}"
        rng = np.random.default_rng(1234)
        self.recording = {}
        for phase in ("rest",) + CHANNELS:
            x = rng.normal(0, REST_SD, (2000, n_channels))
            if phase != "rest":
                x[:, channel_map[CHANNELS.index(phase)]] = rng.normal(0, BURST_SD, 2000)
            x[:, list(flat)] = 0.0
            self.recording[phase] = x.astype(np.float32)
        info = pylsl.StreamInfo(self.name, "EMG", n_channels, RATE, "float32", self.name)
        self.outlet = pylsl.StreamOutlet(info, chunk_size=CHUNK)
        self._want, self._playing, self._stop = "rest", None, False
        self._cond = threading.Condition()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        pos, next_t = 0, time.monotonic()
        while True:
            with self._cond:
                if self._stop:
                    return
                if self._playing != self._want:
                    self._playing, pos = self._want, 0
                    self._cond.notify_all()
                rec = self.recording[self._playing]
            self.outlet.push_chunk(rec[pos:pos + CHUNK].tolist())
            pos = (pos + CHUNK) % len(rec)
            next_t += CHUNK / RATE
            delay = next_t - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            elif delay < -0.5:  # far behind (a loaded machine): no burst to catch up
                next_t = time.monotonic()

    def phase(self, name, timeout=20.0):
        with self._cond:
            self._want = name
            assert self._cond.wait_for(lambda: self._playing == name, timeout), name

    def close(self):
        with self._cond:
            self._stop = True
        self.thread.join(10)
        self.outlet = None  # destroyed: no longer discoverable


@pytest.fixture
def player_factory():
    made = []

    def make(**kw):
        made.append(Player(**kw))
        return made[-1]
    yield make
    for p in made:
        p.close()


@pytest.mark.realtime
def test_capture_returns_contiguous_samples_of_the_mapped_channels(player_factory):
    player = player_factory(channel_map=(2, 0, 3))
    with LslCapture(player.name, channel_map=[2, 0, 3], rate=S.rate) as capture:
        x = capture(0.5)
    assert x.shape == (500, 3) and x.dtype == float
    rec = np.tile(player.recording["rest"], (2, 1))
    start = int(np.flatnonzero((rec[:2000, [2, 0, 3]] == x[0]).all(axis=1))[0])
    np.testing.assert_array_equal(x, rec[start:start + 500, [2, 0, 3]])


@pytest.mark.realtime
def test_capture_of_a_missing_or_silent_stream_is_stream_lost():
    with pytest.raises(StreamLost, match="^no LSL stream with name='nobody-streams-this'$"):
        LslCapture("nobody-streams-this", resolve_timeout=0.2).open()
    name = f"bento-test-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    outlet = pylsl.StreamOutlet(pylsl.StreamInfo(name, "EMG", 3, RATE, "float32", name))
    capture = LslCapture(name, stall_after=0.3)
    try:
        with pytest.raises(StreamLost, match=f"no samples from the LSL stream with name='{name}' "
                           r"for 0.3 s \(0 of 1000\)"):
            capture(1.0)
        assert capture.inlet is None
    finally:
        capture.close()
        del outlet


@pytest.mark.realtime
def test_calibration_against_a_real_outlet_playing_rest_and_contractions(player_factory, tmp_path):
    player = player_factory(channel_map=(2, 0, 3))
    capture = LslCapture(player.name, channel_map=[2, 0, 3], rate=S.rate)
    try:
        cal = run_calibration(capture, lambda text, s: player.phase(PHASE_OF[text]), S,
                              rest_s=1.0, contraction_s=1.0, stream=f"name={player.name}",
                              channel_map=[2, 0, 3], subject="S01")
    finally:
        capture.close()
    expected_rest = REST_SD * np.sqrt(2 / np.pi)  # mean |N(0, sd)|, + 1 sd of the envelope
    assert all(expected_rest < r < 1.25 * expected_rest for r in cal.rest), cal.rest
    expected_mvc = BURST_SD * np.sqrt(2 / np.pi)  # and the largest 0.1 s window a bit more
    assert all(expected_mvc < m < 1.35 * expected_mvc for m in cal.mvc), cal.mvc
    assert (cal.deadband, cal.gain) == (0.02, pytest.approx(1 / 0.58))
    assert (cal.switch_threshold, cal.switch_release) == (0.5, 0.25)
    path = save(tmp_path / "S01" / "emg.yaml", cal)
    assert load(path) == cal and load(path).channel_map == (2, 0, 3)


@pytest.mark.realtime
def test_check_before_trial_names_a_flat_channel_on_a_real_outlet(cal, player_factory, tmp_path):
    good = player_factory()
    path = save(tmp_path / "good.yaml", replace(cal, stream=f"name={good.name}"))
    study_calibrate.check_before_trial(path)  # all well: no exception
    flat = player_factory(flat=(0,))
    path = save(tmp_path / "flat.yaml", replace(cal, stream=f"name={flat.name}"))
    with pytest.raises(CalibrationError, match=r"^EMG check failed: flexor reads flat \(sd 0 over "
                       r"1.0 s.*electrode off or cable loose; stop and fix the electrodes$"):
        study_calibrate.check_before_trial(path)
    with pytest.raises(CalibrationError, match="^EMG check failed: no LSL stream with name='gone'"):
        study_calibrate.check_before_trial(path, name="gone", resolve_timeout=0.2)


@pytest.mark.realtime
def test_the_cli_calibrates_a_subject_end_to_end(player_factory, tmp_path, monkeypatch, capsys):
    player = player_factory()
    shown = []

    def announce(text, seconds, wait, countdown):
        shown.append((text, seconds, wait, countdown))
        player.phase(PHASE_OF[text])
    monkeypatch.setattr(study_calibrate, "announce", announce)
    rc = study_calibrate.main(["--subject", "S07", "--yes", "--rest-s", "1", "--contraction-s", "1",
                               "--stream", player.name, "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert rc == 0, out
    assert [s[:3] for s in shown] == [(PROMPTS[p], 1.0, False) for p in ("rest",) + CHANNELS]
    cal = load(tmp_path / "S07" / "emg.yaml")
    assert (cal.subject, cal.stream, cal.channel_map) == ("S07", f"name={player.name}", (0, 1, 2))
    assert all(0.4 < m < 0.55 for m in cal.mvc) and all(r < 0.01 for r in cal.rest)
    assert f"saved: {tmp_path / 'S07' / 'emg.yaml'}" in out and "switch_threshold: 0.5" in out


@pytest.mark.realtime
def test_the_cli_refuses_a_name_and_reports_a_missing_stream(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_:
        study_calibrate.main(["--subject", "Jane Doe"])
    assert exit_.value.code == 2
    assert "never a name" in capsys.readouterr().err
    rc = study_calibrate.main(["--subject", "S01", "--yes", "--stream", "nobody-streams-this",
                               "--resolve-timeout", "0.2", "--out", str(tmp_path)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1
    assert err[-1] == "bento study calibrate: no LSL stream with name='nobody-streams-this'"
    assert not (tmp_path / "S01").exists()
