"""Benchmark of one full learning tick of the switching system (not a test).

    bento bench [--ticks N] [--dense-ticks N] [--seed S] [--json]   (bento_control.bench.tick)

One tick: tile-code the 11-input and the 13-input state (6 tiles, 4 tilings, 2^20), update
a 5-head TD(lambda) (lambda 0.99, gamma 0.9, alpha 0.0025) and a 5-head GTD(lambda)
(lambda 1, span-conditional gamma and rho, alpha 0.025, beta 2.5e-5), and predict with
both, over a scripted 20 Hz stream (:mod:`bento_learning.tools.synthetic`). The same ticks are
then run on the first ``--dense-ticks`` with ten straightforward dense single-GVF learners
(:mod:`bento_learning.reference`); their predictions must match within 1e-6 or the bench
exits 1. Times are wall clock (``time.perf_counter_ns``) in microseconds.
"""
from __future__ import annotations

import time

import numpy as np

from bento_learning import _kernels
from bento_learning.gtd import GTDLambda
from bento_learning.reference import DenseGTD, DenseTD
from bento_learning.td import TDLambda
from bento_learning.tiles import TileCoder
from bento_learning.tools.synthetic import HIGH_11, HIGH_13, LOW_11, LOW_13, ScriptedTask, questions

MEMORY = 2**20
HEADS = 5
TD_PARAMS = {"alpha": 0.0025, "lam": 0.99}
GTD_PARAMS = {"alpha": 0.025, "beta": 0.000025, "lam": 1.0}
GAMMA_TD = 0.9
TOLERANCE = 1e-6


def _sparse_tick(coders, td, gtd, prev, tick, x_prev):
    x11, x13 = coders[0].indices(tick.state11), coders[1].indices(tick.state13)
    z_td, z_gtd, g, rho = questions(prev, tick)
    td.update(x_prev[0], z_td, GAMMA_TD, x11)
    gtd.update(x_prev[1], z_gtd, g, x13, rho)
    return (x11, x13), np.concatenate([td.predict(x11), gtd.predict(x13)])


def _dense_tick(coders, tds, gtds, prev, tick, x_prev):
    x11, x13 = coders[0].indices(tick.state11), coders[1].indices(tick.state13)
    z_td, z_gtd, g, rho = questions(prev, tick)
    for j in range(HEADS):
        tds[j].update(x_prev[0], z_td[j], GAMMA_TD, x11)
        gtds[j].update(x_prev[1], z_gtd[j], g, x13, rho[j])
    preds = [m.predict(x11) for m in tds] + [m.predict(x13) for m in gtds]
    return (x11, x13), np.array(preds)


def _run(tick_fn, learners, coders, ticks):
    times, preds = [], []
    prev = ticks[0]
    x_prev = (coders[0].indices(prev.state11), coders[1].indices(prev.state13))
    for tick in ticks[1:]:
        t0 = time.perf_counter_ns()
        x_prev, p = tick_fn(coders, *learners, prev, tick, x_prev)
        times.append(time.perf_counter_ns() - t0)
        preds.append(p)
        prev = tick
    return np.array(times) / 1e3, np.array(preds)


def paper_learners(seed: int = 0):
    """((11-input coder, 13-input coder), 5-head TD(lambda), 5-head GTD(lambda)) with the
    paper's parameters over the synthetic stream's ranges."""
    coders = (TileCoder(LOW_11, HIGH_11, memory=MEMORY, seed=seed),
              TileCoder(LOW_13, HIGH_13, memory=MEMORY, seed=seed + 1))
    return (coders, TDLambda(MEMORY, n_heads=HEADS, **TD_PARAMS),
            GTDLambda(MEMORY, n_heads=HEADS, **GTD_PARAMS))


def run(n_ticks: int = 3600, dense_ticks: int = 50, seed: int = 0) -> dict[str, float]:
    """Run the benchmark; returns the numbers it prints (times in microseconds)."""
    t0 = time.perf_counter()
    _kernels.warm_up()  # start-up: load (or compile) the numba kernels
    startup_s = time.perf_counter() - t0
    coders, td, gtd = paper_learners(seed)
    ticks = list(ScriptedTask(seed).ticks(n_ticks + 1))
    sparse_us, sparse_pred = _run(_sparse_tick, (td, gtd), coders, ticks)
    dense = ([DenseTD(MEMORY, **TD_PARAMS) for _ in range(HEADS)],
             [DenseGTD(MEMORY, **GTD_PARAMS) for _ in range(HEADS)])
    dense_us, dense_pred = _run(_dense_tick, dense, coders, ticks[: dense_ticks + 1])
    max_err = float(np.abs(dense_pred - sparse_pred[:dense_ticks]).max())
    state = [td._w, td._e, td._active, gtd._w, gtd._h, gtd._e, gtd._active]
    return {
        "ticks": n_ticks,
        "tick_us_median": float(np.median(sparse_us)),
        "tick_us_p99": float(np.percentile(sparse_us, 99)),
        "dense_ticks": dense_ticks,
        "dense_tick_us_median": float(np.median(dense_us)),
        "speedup": float(np.median(dense_us) / np.median(sparse_us)),
        "state_mb": sum(a.nbytes for a in state) / 2**20,
        "max_prediction_error": max_err,
        "startup_s": startup_s,
        "active_trace_td": td.n_active,
        "active_trace_gtd_max": int(gtd.n_active.max()),
    }
