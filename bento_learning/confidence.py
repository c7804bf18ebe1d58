"""Confidence in a GVF's predictions: UDE, the unexpected demon error (Sherstan et al.).

UDE = |EMA of delta| / (std of delta + eps), with the mean and the standard deviation
tracked by exponential moving averages at rate ``beta`` (per step). Large when the TD errors
are consistently of one sign compared with their spread: the GVF is being surprised, so its
predictions are less to be trusted.
"""
from __future__ import annotations

import numpy as np


class UDE:
    """Per-head UDE of a stream of TD errors."""

    def __init__(self, n_heads: int, beta: float = 0.01, eps: float = 1e-3) -> None:
        if not 0.0 < beta <= 1.0:
            raise ValueError(f"UDE: beta must be in (0, 1], got {beta}")
        self.beta, self.eps = beta, eps
        self.mean = np.zeros(n_heads)
        self.mean_sq = np.zeros(n_heads)

    def update(self, delta: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
        """Fold in one step's deltas (only heads where ``mask``); returns the UDE per head."""
        d = np.asarray(delta, float)
        m = np.ones(d.shape, bool) if mask is None else np.asarray(mask, bool)
        self.mean[m] += self.beta * (d[m] - self.mean[m])
        self.mean_sq[m] += self.beta * (d[m] ** 2 - self.mean_sq[m])
        return self.value

    @property
    def value(self) -> np.ndarray:
        std = np.sqrt(np.maximum(self.mean_sq - self.mean ** 2, 0.0))
        return np.abs(self.mean) / (std + self.eps)
