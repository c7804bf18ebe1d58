"""GTD(lambda) for several off-policy GVFs that share features and gamma (one trace each).

Paper eqs (1), (4)-(6), with these corrections to the printed equations:

    delta_t = Z_{t+1} + gamma_{t+1} w_t.x_{t+1} - w_t.x_t                 (1, uses gamma_{t+1})
    e_t     = rho_t min(gamma_t lambda e_{t-1} + x_t, 1)                  (4, rho outside the clip)
    w_{t+1} = w_t + alpha (delta_t e_t - gamma_{t+1} (1 - lambda) (e_t.h_t) x_{t+1})   (5)
    h_{t+1} = h_t + beta (delta_t e_t - (h_t.x_t) x_t)                    (6)

* (1): with a state-conditional gamma the bootstrap discounts with gamma_{t+1}.
* (4): the paper prints ``min(rho (gamma lambda e + x), 1)``; the clip belongs to the
  replacing trace, so rho multiplies outside it. Identical to the paper when rho is 0 or 1,
  as it is in autonomous switching.
* (5): the correction term is ``gamma_{t+1} (1 - lambda) (e_t.h_t) x_{t+1}`` (a scalar times
  x_{t+1}), as in Maei's GTD(lambda) / rlpark's ``GTDLambda``.
* (6): h moves toward the expected delta*e with ``- (h_t.x_t) x_t``.

With the paper's lambda = 1 the correction term vanishes, so w does not depend on beta.
gamma_t is the ``gamma_next`` of the previous call (0 before the first). rho is computed
by the question, not here: a scalar or one value per head.
"""
from __future__ import annotations

import math

import numpy as np

from bento_learning import _kernels
from bento_learning._base import SparseLearner, lazy_zeros


class GTDLambda(SparseLearner):
    """``n_heads`` GTD(lambda) learners over shared binary features, one trace per head.

    Args:
        n_features: size of the feature space.
        alpha: primary step size (paper: 0.025).
        beta: step size of the secondary weights h (paper: 0.000025).
        lam: trace decay lambda (paper: 1).
        n_heads: number of GVFs (paper: 5, one per joint).
        trace_threshold: trace entries that fall below this are dropped (0 keeps all).
    """

    def __init__(self, n_features: int, alpha: float, beta: float, lam: float,
                 n_heads: int = 1, trace_threshold: float = 1e-6) -> None:
        super().__init__(n_features, alpha, lam, n_heads, trace_threshold)
        if not (math.isfinite(beta) and beta >= 0):
            raise ValueError(f"GTDLambda: beta must be finite and >= 0, got {beta!r}")
        self.beta = float(beta)
        self._h = lazy_zeros((self.n_features, self.n_heads))
        self._e = lazy_zeros((self.n_heads, self.n_features))
        self._active = lazy_zeros((self.n_heads, self.n_features), dtype=np.int32)
        self._n_active = np.zeros(self.n_heads, dtype=np.int64)

    @property
    def secondary_weights(self) -> np.ndarray:
        """h, shape ``(n_heads, n_features)``."""
        return self._h.T

    @property
    def traces(self) -> np.ndarray:
        """Eligibility traces, shape ``(n_heads, n_features)``."""
        return self._e

    @property
    def n_active(self) -> np.ndarray:
        """Number of non-zero trace entries per head."""
        return self._n_active.copy()

    def update(self, x: np.ndarray, cumulant: float | np.ndarray, gamma_next: float,
               x_next: np.ndarray, rho: float | np.ndarray) -> np.ndarray:
        """Learn from S_t -> S_{t+1}; returns delta_t per head.

        Args:
            x, x_next: active feature indices of S_t and S_{t+1}.
            cumulant: Z_{t+1}, a scalar or one value per head.
            gamma_next: gamma_{t+1} in [0, 1].
            rho: importance-sampling ratio rho_t >= 0, a scalar or one value per head.
        """
        x = self._indices(x, "x")
        x_next = self._indices(x_next, "x_next")
        z = self._per_head(cumulant, "cumulant")
        r = self._per_head(rho, "rho")
        if (r < 0).any():
            raise ValueError(f"GTDLambda: rho must be >= 0, got {r}")
        g = self._gamma(gamma_next)
        delta = np.empty(self.n_heads)
        _kernels.gtd_update(self._w, self._h, self._e, self._active, self._n_active, x, x_next,
                            z, g, self.gamma * self.lam, r, self.alpha, self.beta, self.lam,
                            self.trace_threshold, delta)
        self.gamma = g
        return delta
