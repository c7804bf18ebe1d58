"""The learners' state vectors and their tile coders (paper II.C and II.D)."""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from bento_learning.tiles import TileCoder
from bento_sim.joints import EFFORT_RANGE, JOINTS, POSITION_HIGH, POSITION_LOW, VELOCITY_LIMIT

#: Input ranges (rad, rad/s, N) are the arm's: positions, velocities, gripper effort.
__all__ = ["JOINTS", "POSITION_LOW", "POSITION_HIGH", "VELOCITY_LIMIT", "EFFORT_RANGE",
           "NAMES_11", "NAMES_13", "ranges", "coder", "state_vector"]
NAMES_11 = tuple(f"{j}_position" for j in JOINTS) + tuple(f"{j}_velocity" for j in JOINTS) + \
    ("gripper_effort",)
NAMES_13 = NAMES_11 + ("flexor_envelope", "extensor_envelope")


def ranges(with_envelopes: bool, position_low: Sequence[float] = POSITION_LOW,
           position_high: Sequence[float] = POSITION_HIGH,
           velocity_limit: Sequence[float] = VELOCITY_LIMIT,
           effort_range: Sequence[float] = EFFORT_RANGE) -> tuple[list[float], list[float]]:
    """(low, high) of the 11-input state, or the 13-input state with the two envelopes (0..1)."""
    low = list(position_low) + [-v for v in velocity_limit] + [effort_range[0]]
    high = list(position_high) + list(velocity_limit) + [effort_range[1]]
    if with_envelopes:
        low, high = low + [0.0, 0.0], high + [1.0, 1.0]
    return low, high


def coder(with_envelopes: bool, n_tiles: int = 6, n_tilings: int = 4, memory: int = 2**20,
          seed: int = 0, **range_kw) -> TileCoder:
    """The tile coder of the 11- or 13-input state."""
    low, high = ranges(with_envelopes, **range_kw)
    return TileCoder(low, high, n_tiles, n_tilings, memory, seed,
                     names=NAMES_13 if with_envelopes else NAMES_11)


def state_vector(position, velocity, effort, envelopes=None) -> np.ndarray:
    """positions (5), velocities (5), gripper effort, [two envelopes] as one float array."""
    parts = [np.asarray(position, float), np.asarray(velocity, float),
             np.asarray(effort, float)[-1:]]
    if envelopes is not None:
        parts.append(np.asarray(envelopes, float))
    return np.concatenate(parts)
