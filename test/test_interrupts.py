"""Ctrl-C in an in-process session lands between two steps (bento_control.engine.interrupts):
the bag holds every step run, whole, and reads back."""
import signal

import mcap.writer
import pytest

from bento_control.engine.engine import Engine
from bento_control.engine.interrupts import BetweenSteps
from bento_control.evaluation import recording
from bento_control.evaluation.marks import outcome_of
from bento_control.graph.plan import plan
from bento_control.study.trials import EngineTrial


@pytest.fixture(autouse=True)
def python_handles_sigint():
    """SIGINT raises KeyboardInterrupt, as in a terminal (a process started in the background
    by a non-interactive shell inherits SIGINT ignored, and Python then keeps it so)."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def test_signals_are_held_until_delivered_then_handled_as_before():
    got = []
    ours = lambda s, f: got.append(s)  # noqa: E731
    previous = signal.signal(signal.SIGTERM, ours)
    try:
        with pytest.raises(KeyboardInterrupt):  # the one noted last: delivered as the block ends
            with BetweenSteps() as held:
                signal.raise_signal(signal.SIGINT)
                signal.raise_signal(signal.SIGTERM)
                assert got == [] and held.pending == [signal.SIGINT, signal.SIGTERM]
                with pytest.raises(KeyboardInterrupt):  # Python's own SIGINT handler
                    held.deliver()
                held.deliver()
                assert got == [signal.SIGTERM] and held.pending == []
                signal.raise_signal(signal.SIGINT)
        assert signal.getsignal(signal.SIGTERM) is ours
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    finally:
        signal.signal(signal.SIGTERM, previous)


def test_ignored_and_default_dispositions_are_left_alone():
    previous = signal.signal(signal.SIGHUP, signal.SIG_IGN)
    try:
        with BetweenSteps() as held:
            assert signal.getsignal(signal.SIGHUP) is signal.SIG_IGN
            signal.raise_signal(signal.SIGHUP)  # ignored, as before
            assert held.pending == []
    finally:
        signal.signal(signal.SIGHUP, previous)


def ctrl_c_while_a_chunk_is_finished(monkeypatch, nth: int) -> None:
    """SIGINT raised in the middle of the bag writer finishing its ``nth`` chunk (as a
    person's Ctrl-C can land: Python then raises KeyboardInterrupt right there)."""
    compress, calls = mcap.writer.zstandard.compress, [0]

    def compress_and_interrupt(data, *args, **kwargs):
        calls[0] += 1
        if calls[0] == nth:
            signal.raise_signal(signal.SIGINT)
        return compress(data, *args, **kwargs)
    monkeypatch.setattr(mcap.writer.zstandard, "compress", compress_and_interrupt)


@pytest.mark.parametrize("nth", [1, 2])
def test_ctrl_c_inside_a_step_of_an_engine_run_leaves_every_step_in_the_bag(tmp_path, monkeypatch,
                                                                           nth):
    # before: Ctrl-C in the first chunk's write left a bag with no usable joint states, in
    # the second's one with 199 of 375 steps
    ctrl_c_while_a_chunk_is_finished(monkeypatch, nth)
    bag = tmp_path / "bag"
    with Engine(plan("autonomous-feedback", "sim_user", True, 0, 120.0, bag, True)) as engine:
        result = engine.run(bag)
    assert result.interrupted and 0 < result.steps < 2401
    assert len(recording.load(bag).t) == result.steps


def test_ctrl_c_inside_a_step_of_a_study_trial_aborts_it_and_keeps_every_step(tmp_path,
                                                                            monkeypatch):
    ctrl_c_while_a_chunk_is_finished(monkeypatch, 1)
    bag = tmp_path / "trial"
    trial = EngineTrial(plan("autonomous-feedback", "sim_user", True, 0, 120.0, bag, True), bag,
                        {}, paced=False)
    summary = trial.run(lambda t: None)
    assert summary["interrupted"] and trial.outcome == "aborted"
    session = recording.load(bag)
    assert len(session.t) == trial.run_.result.steps > 0
    assert outcome_of(session.launch_events) == "aborted"
