"""Adaptive switching (paper II.C): five GVFs predict which joint will move next.

Online, from each joint-state sample S_k (positions, velocities, gripper effort):

* x(S_k): the 11 inputs, normalised by the configured ranges, tile-coded (6 tiles,
  4 tilings, hashed to 2^20);
* cumulant of GVF j for the transition S_{k-1} -> S_k: Z_k[j] = 1 if |velocity_j| at S_k
  exceeds ``move_threshold[j]``, else 0 ("joint j is moving");
* gamma = 0.9 (constant), lambda = 0.99, alpha = 0.0025, on one shared TD(lambda) trace;
* output: the predictions w_j . x(S_k) and the joints ranked by them, descending (ties in
  static order).

A sample with a NaN/inf value is skipped (counted): it is not learned from, and the next
transition starts afresh from the next good sample.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from bento_learning import state as st
from bento_learning.td import TDLambda
from bento_sim.joints import MOVE_THRESHOLD


@dataclass
class AdaptiveOutput:
    predictions: np.ndarray  #: per joint, in joint order
    ranking: list[str]  #: all joints, descending prediction
    skipped: bool = False  #: this sample was not usable (non-finite)


class AdaptiveSwitching:
    """The switching-list learner: a shared-trace 5-head TD(lambda) over the 11-input state."""

    def __init__(self, alpha: float = 0.0025, lam: float = 0.99, gamma: float = 0.9,
                 move_threshold: Sequence[float] = MOVE_THRESHOLD,
                 trace_threshold: float = 1e-6, tiles: dict | None = None) -> None:
        self.coder = st.coder(False, **(tiles or {}))
        self.td = TDLambda(self.coder.memory, alpha, lam, n_heads=len(st.JOINTS),
                           trace_threshold=trace_threshold)
        self.gamma = float(gamma)
        self.move_threshold = np.asarray(move_threshold, float)
        self.joints = st.JOINTS
        self._x_prev: np.ndarray | None = None
        self.skipped = 0
        self.touched: set[int] = set()  #: features ever active (all non-zero weights are here)
        self.steps = 0

    def step(self, position, velocity, effort) -> AdaptiveOutput:
        """Learn from the transition into this sample and predict from it."""
        v = st.state_vector(position, velocity, effort)
        if not np.isfinite(v).all():
            self.skipped += 1
            self._x_prev = None
            self.td.gamma = 0.0  # the next update decays the old trace to 0: start afresh
            return AdaptiveOutput(np.full(len(self.joints), np.nan), list(self.joints), True)
        x = self.coder.indices(v)
        self.touched.update(x.tolist())
        if self._x_prev is not None:
            z = (np.abs(np.asarray(velocity, float)) > self.move_threshold).astype(float)
            self.td.update(self._x_prev, z, self.gamma, x)
        self._x_prev = x
        self.steps += 1
        p = self.td.predict(x)
        return AdaptiveOutput(p, rank(self.joints, p))


def rank(joints: Sequence[str], scores: np.ndarray) -> list[str]:
    """Joints by score, descending; ties keep the given order."""
    return [joints[i] for i in sorted(range(len(joints)), key=lambda i: (-scores[i], i))]
