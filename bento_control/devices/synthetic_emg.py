"""EMG-like signals synthesised from the simulated user's intent (ROS-free).

Each channel is zero-mean Gaussian noise whose standard deviation follows the muscle's
activation, as surface EMG roughly does: flexor for positive proportional intent, extensor
for negative, and a contraction of the switch muscle (``press_s`` long) for each press.
Activations are chosen so that, after the standard processing with the same calibration,
the proportional output equals the intent (deadband and gain undone).
"""
from __future__ import annotations

import math

import numpy as np

from bento_control.core.emg import Calibration, EmgSettings

_MEAN_ABS = math.sqrt(2.0 / math.pi)  # E|N(0, 1)|


class SyntheticEmg:
    """Seeded generator of (flexor, extensor, switch) samples at ``settings.rate``."""

    def __init__(self, calibration: Calibration, settings: EmgSettings = EmgSettings(),
                 seed: int = 0, press_s: float = 0.15, press_level: float = 0.9) -> None:
        self.cal, self.s = calibration, settings
        self.rng = np.random.default_rng(seed)
        self.press_s, self.press_level = press_s, press_level
        self._press_left = 0.0

    def _sd(self, channel: int, activation: float) -> float:
        rest, mvc = self.cal.rest[channel], self.cal.mvc[channel]
        return (rest + activation * (mvc - rest)) / _MEAN_ABS

    def samples(self, proportional: float, press: bool, dt: float) -> np.ndarray:
        """``dt`` s of samples for this intent, shape (round(dt * rate), 3)."""
        n = max(1, round(dt * self.s.rate))
        p = max(-1.0, min(1.0, proportional)) if math.isfinite(proportional) else 0.0
        a = 0.0 if p == 0.0 else min(1.0, abs(p) / self.s.gain + self.s.deadband)
        flex, ext = (a, 0.0) if p > 0 else (0.0, a)
        if press:
            self._press_left = self.press_s
        switch = np.zeros(n)
        k = min(n, round(self._press_left * self.s.rate))
        switch[:k] = self.press_level
        self._press_left = max(0.0, self._press_left - dt)
        sd = np.column_stack([np.full(n, self._sd(0, flex)), np.full(n, self._sd(1, ext)),
                              np.array([self._sd(2, v) for v in switch])])
        return self.rng.normal(0.0, 1.0, (n, 3)) * sd
