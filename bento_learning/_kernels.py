"""Compiled (numba) inner loops of the sparse learners and the tile coder.

Everything here works on plain numpy arrays and is called only by :mod:`bento_learning.td`,
:mod:`bento_learning.gtd` and :mod:`bento_learning.tiles`, which validate arguments first.

Storage convention: weights are stored feature-major, ``w[feature, head]``, so the heads of
one feature are adjacent in memory; the public ``weights`` views are ``w.T``. A trace is a
dense vector ``e[feature]`` plus an *active list* ``active[:n]`` of exactly the features
whose trace is non-zero (the invariant every kernel keeps), so only those are touched.
"""
import numpy as np
from numba import njit

_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)


@njit(cache=True, inline="always")
def _mix64(z):
    """splitmix64 finaliser: a bijective, well-mixing map of uint64 (stable everywhere)."""
    z = (z ^ (z >> _S30)) * _MIX1
    z = (z ^ (z >> _S27)) * _MIX2
    return z ^ (z >> _S31)


@njit(cache=True)
def tile_indices(values, low, high, offsets, n_tiles, memory):
    """Sorted unique hashed tile indices of one input vector (one tile per tiling).

    ``offsets[k, d]`` is tiling k's displacement along input d, in tile widths, in [0, 1).
    """
    n_tilings, n_inputs = offsets.shape
    out = np.empty(n_tilings, dtype=np.int64)
    mem = np.uint64(memory)
    for k in range(n_tilings):
        h = _mix64(np.uint64(k) + _GOLDEN)
        for d in range(n_inputs):
            u = (values[d] - low[d]) / (high[d] - low[d])
            if u < 0.0:
                u = 0.0
            elif u > 1.0:
                u = 1.0
            c = np.uint64(np.int64(np.floor(u * n_tiles + offsets[k, d])))
            h = _mix64(h ^ ((c + np.uint64(1)) * _GOLDEN + np.uint64(d)))
        out[k] = np.int64(h % mem)
    out.sort()
    n = 1
    for k in range(1, n_tilings):
        if out[k] != out[n - 1]:
            out[n] = out[k]
            n += 1
    return out[:n].copy()


@njit(cache=True)
def predict(w, x, out):
    """out[h] = sum over active features x of w[x, h]."""
    for h in range(w.shape[1]):
        s = 0.0
        for i in x:
            s += w[i, h]
        out[h] = s


@njit(cache=True)
def trace_update(e, active, n, x, decay, rho, threshold):
    """Replacing trace e <- rho * min(decay * e + x, 1) over the active set; returns new n.

    Entries that end below ``threshold`` (or at exactly 0) are set to 0 and leave the list.
    Every entry ends at most ``rho``, so ``rho < threshold`` clears the whole trace.
    """
    if rho == 0.0 or rho < threshold:
        for k in range(n):
            e[active[k]] = 0.0
        return 0
    k = 0
    while k < n:
        i = active[k]
        v = decay * e[i]
        if v > 1.0:
            v = 1.0
        v = rho * v
        if v == 0.0 or v < threshold:
            e[i] = 0.0
            n -= 1
            active[k] = active[n]
        else:
            e[i] = v
            k += 1
    for i in x:
        if e[i] == 0.0:
            active[n] = i
            n += 1
        e[i] = rho  # rho * min(decay * e + 1, 1) with e >= 0
    return n


@njit(cache=True)
def td_update(w, e, active, n_active, x, x_next, z, gamma_next, decay, alpha, threshold, delta):
    """One TD(lambda) transition for all heads sharing one trace; fills ``delta``."""
    n_heads = w.shape[1]
    for h in range(n_heads):
        v = 0.0
        for i in x:
            v += w[i, h]
        v_next = 0.0
        for i in x_next:
            v_next += w[i, h]
        delta[h] = z[h] + gamma_next * v_next - v
    n = trace_update(e, active, n_active[0], x, decay, 1.0, threshold)
    n_active[0] = n
    for k in range(n):
        i = active[k]
        ei = alpha * e[i]
        for h in range(n_heads):
            w[i, h] += ei * delta[h]


@njit(cache=True)
def gtd_update(w, hv, e, active, n_active, x, x_next, z, gamma_next, decay, rho,
               alpha, beta, lam, threshold, delta):
    """One GTD(lambda) transition, one trace per head; fills ``delta``.

    w and hv are ``[feature, head]``; e and active are ``[head, feature]``.
    """
    for j in range(w.shape[1]):
        v = 0.0
        hx = 0.0
        for i in x:
            v += w[i, j]
            hx += hv[i, j]
        v_next = 0.0
        for i in x_next:
            v_next += w[i, j]
        d = z[j] + gamma_next * v_next - v
        delta[j] = d
        ej = e[j]
        aj = active[j]
        n = trace_update(ej, aj, n_active[j], x, decay, rho[j], threshold)
        n_active[j] = n
        eh = 0.0
        for k in range(n):
            i = aj[k]
            eh += ej[i] * hv[i, j]  # uses h_t: h is updated below
        for k in range(n):
            i = aj[k]
            w[i, j] += alpha * d * ej[i]
            hv[i, j] += beta * d * ej[i]
        correction = alpha * gamma_next * (1.0 - lam) * eh
        for i in x_next:
            w[i, j] -= correction
        for i in x:
            hv[i, j] -= beta * hx


@njit(cache=True)
def first_nonfinite(values):
    """Index of the first NaN/inf entry of a 1-D float array, or -1."""
    for d in range(values.size):
        if not np.isfinite(values[d]):
            return d
    return -1


@njit(cache=True)
def check_indices(x, n_features):
    """0 if x are distinct indices in [0, n_features); 1 if one is out of range; 2 if repeated."""
    for a in range(x.size):
        if x[a] < 0 or x[a] >= n_features:
            return 1
        for b in range(a):
            if x[a] == x[b]:
                return 2
    return 0


def warm_up() -> None:
    """Load (or compile, the first time after a checkout: a few seconds) every kernel now,
    so that a node's first control step is not the one that pays for it."""
    w, e = np.zeros((4, 1)), np.zeros(4)
    x, xn = np.array([0], dtype=np.int64), np.array([1], dtype=np.int64)
    active, n = np.zeros(4, dtype=np.int32), np.zeros(1, dtype=np.int64)
    out = np.zeros(1)
    predict(w, x, out)
    td_update(w, e, active, n, x, xn, out, 0.5, 0.5, 0.1, 0.0, out.copy())
    gtd_update(w, w.copy(), e[None, :].copy(), active[None, :].copy(), n.copy(), x, xn, out,
               0.5, 0.5, np.ones(1), 0.1, 0.1, 0.5, 0.0, out.copy())
    check_indices(x, 4)
    first_nonfinite(out)
    tile_indices(np.zeros(1), np.zeros(1), np.ones(1), np.zeros((1, 1)), 2, 8)
