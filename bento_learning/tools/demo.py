"""A short demonstration of both GVF sets learning a scripted switching task (``bento demo``,
:mod:`bento_control.cli.demo`, prints it).

The stream is :mod:`bento_learning.tools.synthetic` (gripper and shoulder alternating, 20 Hz).
At the first still step of every switching span it prints what the learners say there:
the adaptive-switching ranking (the joint predicted to move next) against the joint the
user really moved next, and the autonomous-switching prediction of the span's start-joint
GVF against the threshold. Both should improve within a few repetitions.
"""
from __future__ import annotations

import numpy as np

from bento_learning.tools.bench import GAMMA_TD, paper_learners
from bento_learning.tools.synthetic import ScriptedTask, questions
from bento_sim.joints import JOINTS


def run(seed: int, n_ticks: int, threshold: float) -> list[dict]:
    """Learn over ``n_ticks`` 20 Hz steps of the stream; one record per switching span (at its
    first still step), ``would_switch`` against the autonomous-switch ``threshold``."""
    (c11, c13), td, gtd = paper_learners(seed)
    ticks = list(ScriptedTask(seed).ticks(n_ticks))
    spans: list[dict] = []
    prev = ticks[0]
    x11, x13 = c11.indices(prev.state11), c13.indices(prev.state13)
    for k, tick in enumerate(ticks[1:], start=1):
        n11, n13 = c11.indices(tick.state11), c13.indices(tick.state13)
        z_td, z_gtd, g, rho = questions(prev, tick)
        td.update(x11, z_td, GAMMA_TD, n11)
        gtd.update(x13, z_gtd, g, n13, rho)
        x11, x13 = n11, n13
        if tick.switching and not prev.switching:
            joint_pred = td.predict(x11)
            joint_pred[tick.start_joint] = -np.inf  # the selected joint is not offered first
            spans.append({"t_s": k * 0.05, "from": JOINTS[tick.start_joint],
                          "predicted_next": JOINTS[int(np.argmax(joint_pred))],
                          "switch_prediction": float(gtd.predict(x13)[tick.start_joint])})
        elif prev.switching and not tick.switching and spans:
            spans[-1]["actual_next"] = JOINTS[tick.moving]
        prev = tick
    for span in spans:
        span["would_switch"] = span["switch_prediction"] > threshold
    return [s for s in spans if "actual_next" in s]
