"""The ROS-free whole-session loop with learners: Experiment 1 learns and unlearns."""
import json
import subprocess
import sys

import numpy as np
import pytest

from bento_control.engine.loop import learn_and_unlearn, run


@pytest.fixture(scope="module")
def exp1():
    return run("experiment1", seconds=600.0, seed=0, method="autonomous", feedback=True)


def test_experiment1_learns_where_the_user_always_switches_and_unlearns_where_corrected(exp1):
    assert exp1.user.done and exp1.user.repetitions == [1, 5, 5]
    learned, corrected = learn_and_unlearn(exp1)
    assert learned == 4  # 1 - 0.9^4 = 0.34 > 0.3: the 5th visit is switched automatically
    assert corrected == 3  # (1 - 0.9^5) 0.9^3 = 0.299 < 0.3 after the third correction
    last_phase2 = [s for s in exp1.controller.list.sequences.done if s.start_t > 95.0]
    assert not any(s.auto and s.start_joint == s.end_joint for s in last_phase2)  # stopped


def test_the_vibration_rises_before_every_automatic_switch(exp1):
    tr = exp1.trace
    autos = [i for i, a in enumerate(tr["auto"]) if a]
    assert len(autos) >= 10
    for i in autos:
        assert tr["vibration"][i - 1] > 0.3 and tr["request"][i - 1]


def test_feedback_off_means_no_vibration():
    r = run("experiment1", seconds=60.0, seed=0, method="autonomous", feedback=False)
    assert max(r.trace["vibration"]) == 0.0
    assert np.nanmax(r.trace["prediction"]) > 0.0


def test_bento_session_command(tmp_path):
    png = tmp_path / "p.png"
    out = subprocess.run([sys.executable, "-m", "bento_control.cli.main", "session", "--task",
                          "experiment2", "--method", "adaptive", "--seconds", "20", "--seeds",
                          "1-2", "--json", "--plot", str(png)], capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    rows = [json.loads(line) for line in out.stdout.splitlines()]
    assert [r["seed"] for r in rows] == [1, 2] and all(r["manual_switches"] > 0 for r in rows)
    assert png.stat().st_size > 10_000
