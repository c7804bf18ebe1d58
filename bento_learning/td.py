"""TD(lambda) with replacing traces for several GVFs that share features, gamma and lambda.

Paper eqs (1)-(3), for one transition S_t -> S_{t+1}:

    delta_t = Z_{t+1} + gamma_{t+1} w_t.x(S_{t+1}) - w_t.x(S_t)        (1)
    e_t     = min(gamma_t lambda e_{t-1} + x(S_t), 1)                   (2)
    w_{t+1} = w_t + alpha delta_t e_t                                   (3)

The paper's gamma is a constant; written with time indices as above, a state-conditional
gamma is also right: delta discounts with gamma_{t+1} (the ``gamma_next`` of this call)
and the trace decays with gamma_t (the ``gamma_next`` of the previous call, 0 before the
first). The heads differ only in their cumulant, so they share one trace.
"""
from __future__ import annotations

import numpy as np

from bento_learning import _kernels
from bento_learning._base import SparseLearner, lazy_zeros


class TDLambda(SparseLearner):
    """``n_heads`` TD(lambda) learners over shared binary features and one shared trace.

    Args:
        n_features: size of the feature space (e.g. the tile coder's ``memory``).
        alpha: step size (the paper uses 0.0025 for adaptive switching).
        lam: trace decay lambda (paper: 0.99).
        n_heads: number of GVFs (paper: 5, one per joint).
        trace_threshold: trace entries that fall below this are dropped (0 keeps all).
    """

    def __init__(self, n_features: int, alpha: float, lam: float, n_heads: int = 1,
                 trace_threshold: float = 1e-6) -> None:
        super().__init__(n_features, alpha, lam, n_heads, trace_threshold)
        self._e = lazy_zeros(self.n_features)
        self._active = lazy_zeros(self.n_features, dtype=np.int32)
        self._n_active = np.zeros(1, dtype=np.int64)

    @property
    def traces(self) -> np.ndarray:
        """The shared eligibility trace, shape ``(n_features,)``."""
        return self._e

    @property
    def n_active(self) -> int:
        """Number of features whose trace is non-zero."""
        return int(self._n_active[0])

    def update(self, x: np.ndarray, cumulant: float | np.ndarray, gamma_next: float,
               x_next: np.ndarray) -> np.ndarray:
        """Learn from S_t -> S_{t+1}; returns delta_t per head.

        Args:
            x, x_next: active feature indices of S_t and S_{t+1}.
            cumulant: Z_{t+1}, a scalar (all heads) or one value per head.
            gamma_next: gamma_{t+1} in [0, 1].
        """
        x = self._indices(x, "x")
        x_next = self._indices(x_next, "x_next")
        z = self._per_head(cumulant, "cumulant")
        g = self._gamma(gamma_next)
        delta = np.empty(self.n_heads)
        _kernels.td_update(self._w, self._e, self._active, self._n_active, x, x_next, z, g,
                           self.gamma * self.lam, self.alpha, self.trace_threshold, delta)
        self.gamma = g
        return delta
