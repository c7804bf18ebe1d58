"""Shared parts of the sparse learners: weight storage, prediction, argument checks."""
from __future__ import annotations

import math
import mmap

import numpy as np

from bento_learning import _kernels


def lazy_zeros(shape: int | tuple[int, ...], dtype=np.float64) -> np.ndarray:
    """A zero array whose memory becomes resident page by page as entries are written.

    ``np.zeros`` asks for transparent huge pages on large arrays, so one write commits
    2 MB: a learner over 2^20 hashed features that touches a few hundred of them had its
    whole 40 MB weight array resident. Here the array lives in an anonymous mapping with
    huge pages turned off, so it costs 4 KB per touched page (zero pages are shared).
    """
    count = int(np.prod(shape))
    nbytes = max(count * np.dtype(dtype).itemsize, 1)
    buf = mmap.mmap(-1, nbytes, flags=mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS)
    if hasattr(mmap, "MADV_NOHUGEPAGE"):
        try:
            buf.madvise(mmap.MADV_NOHUGEPAGE)
        except OSError:
            pass  # a kernel without THP: pages are 4 KB anyway
    return np.frombuffer(buf, dtype=dtype, count=count).reshape(shape)


class SparseLearner:
    """Weights of ``n_heads`` linear GVFs over ``n_features`` binary features.

    Weights are float64: the dense reference (and the tests) agree to 1e-12, and step sizes
    such as beta = 2.5e-5 give increments (beta * delta * e, often ~1e-7) that float32
    would round away against weights of order 1. The arrays reserve 8 B * heads * features
    (40 MB for 5 heads over 2^20) but are resident only where features were touched
    (:func:`lazy_zeros`).
    """

    def __init__(self, n_features: int, alpha: float, lam: float, n_heads: int,
                 trace_threshold: float) -> None:
        name = type(self).__name__
        if int(n_features) != n_features or not 1 <= n_features < 2**31:
            raise ValueError(f"{name}: n_features must be an integer in [1, 2^31), got "
                             f"{n_features!r}")
        if int(n_heads) != n_heads or n_heads < 1:
            raise ValueError(f"{name}: n_heads must be a positive integer, got {n_heads!r}")
        _check_unit(name, "lam", lam)
        if not (math.isfinite(alpha) and alpha >= 0):
            raise ValueError(f"{name}: alpha must be finite and >= 0, got {alpha!r}")
        if not (math.isfinite(trace_threshold) and trace_threshold >= 0):
            raise ValueError(f"{name}: trace_threshold must be >= 0, got {trace_threshold!r}")
        self.n_features, self.n_heads = int(n_features), int(n_heads)
        self.alpha, self.lam = float(alpha), float(lam)
        self.trace_threshold = float(trace_threshold)
        self.gamma = 0.0  # gamma_t: the gamma_next of the previous update (0 before the first)
        self._w = lazy_zeros((self.n_features, self.n_heads))

    @property
    def weights(self) -> np.ndarray:
        """Weights, shape ``(n_heads, n_features)`` (a view of feature-major storage)."""
        return self._w.T

    def predict(self, x: np.ndarray) -> np.ndarray:
        """Predictions ``w_h . x`` of every head for active feature indices ``x``."""
        out = np.empty(self.n_heads)
        _kernels.predict(self._w, self._indices(x, "x"), out)
        return out

    # -- argument checks (cheap: a few microseconds per update) ---------------------------
    def _indices(self, x: np.ndarray, label: str) -> np.ndarray:
        arr = x if isinstance(x, np.ndarray) else np.asarray(x)
        if arr.dtype.kind not in "iu" or arr.ndim != 1:
            raise ValueError(f"{type(self).__name__}: {label} must be a 1-D integer array of "
                             f"feature indices, got {arr.dtype} with shape {arr.shape}")
        arr = arr.astype(np.int64, copy=False)
        problem = _kernels.check_indices(arr, self.n_features)
        if problem:
            what = (f"indices outside [0, {self.n_features})" if problem == 1
                    else "repeated indices (features are binary)")
            raise ValueError(f"{type(self).__name__}: {label} has {what}: {arr}")
        return arr

    def _per_head(self, value: float | np.ndarray, label: str) -> np.ndarray:
        if isinstance(value, (float, int)):
            arr = np.full(self.n_heads, float(value))
        else:
            arr = np.asarray(value, dtype=np.float64)
            if arr.ndim == 0:
                arr = np.full(self.n_heads, float(arr))
            elif arr.shape != (self.n_heads,):
                raise ValueError(f"{type(self).__name__}: {label} must be a scalar or "
                                 f"{self.n_heads} values, got shape {arr.shape}")
        if _kernels.first_nonfinite(arr) >= 0:
            raise ValueError(f"{type(self).__name__}: {label} must be finite, got {arr}")
        return arr

    def _gamma(self, gamma_next: float) -> float:
        _check_unit(type(self).__name__, "gamma_next", gamma_next)
        return float(gamma_next)


def _check_unit(name: str, label: str, value: float) -> None:
    try:
        ok = 0.0 <= float(value) <= 1.0
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ValueError(f"{name}: {label} must be a number in [0, 1], got {value!r}")
