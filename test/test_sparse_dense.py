"""Sparse learners equal the dense reference (trace_threshold = 0) on random streams."""
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from bento_learning.gtd import GTDLambda
from bento_learning.reference import DenseGTD, DenseTD
from bento_learning.td import TDLambda

from .streams import random_stream

params = st.fixed_dictionaries({
    "seed": st.integers(0, 2**32 - 1),
    "n_features": st.integers(4, 64),
    "n_heads": st.integers(1, 4),
    "lam": st.sampled_from([0.0, 0.5, 0.9, 0.99, 1.0]),
    "alpha": st.floats(0.001, 0.3),
    "beta": st.floats(0.0, 0.2),
    "steps": st.integers(1, 120),
})


@given(params)
@settings(max_examples=60, deadline=None)
def test_td_sparse_equals_dense(p):
    sparse = TDLambda(p["n_features"], p["alpha"], p["lam"], p["n_heads"], trace_threshold=0.0)
    dense = [DenseTD(p["n_features"], p["alpha"], p["lam"]) for _ in range(p["n_heads"])]
    for x, z, g, xn, _ in random_stream(p["seed"], p["steps"], p["n_features"], p["n_heads"]):
        d = sparse.update(x, z, g, xn)
        d_ref = [m.update(x, z[j], g, xn) for j, m in enumerate(dense)]
        np.testing.assert_allclose(d, d_ref, atol=1e-12, rtol=0)
        np.testing.assert_allclose(sparse.predict(xn), [m.predict(xn) for m in dense],
                                   atol=1e-12, rtol=0)
    np.testing.assert_allclose(sparse.weights, [m.w for m in dense], atol=1e-12, rtol=0)
    np.testing.assert_allclose(sparse.traces, dense[0].e, atol=1e-12, rtol=0)
    assert sparse.n_active == np.count_nonzero(dense[0].e)


@given(params)
@settings(max_examples=60, deadline=None)
def test_gtd_sparse_equals_dense(p):
    sparse = GTDLambda(p["n_features"], p["alpha"], p["beta"], p["lam"], p["n_heads"],
                       trace_threshold=0.0)
    dense = [DenseGTD(p["n_features"], p["alpha"], p["beta"], p["lam"])
             for _ in range(p["n_heads"])]
    for x, z, g, xn, rho in random_stream(p["seed"], p["steps"], p["n_features"], p["n_heads"]):
        d = sparse.update(x, z, g, xn, rho)
        d_ref = [m.update(x, z[j], g, xn, rho[j]) for j, m in enumerate(dense)]
        np.testing.assert_allclose(d, d_ref, atol=1e-12, rtol=0)
    np.testing.assert_allclose(sparse.weights, [m.w for m in dense], atol=1e-12, rtol=0)
    np.testing.assert_allclose(sparse.secondary_weights, [m.h for m in dense], atol=1e-12, rtol=0)
    np.testing.assert_allclose(sparse.traces, [m.e for m in dense], atol=1e-12, rtol=0)
    assert sparse.n_active.tolist() == [np.count_nonzero(m.e) for m in dense]


def test_default_threshold_stays_close_to_dense():
    """With the default 1e-6 threshold the error is bounded by the dropped mass."""
    sparse = TDLambda(200, 0.1, 0.99, n_heads=2)
    dense = [DenseTD(200, 0.1, 0.99) for _ in range(2)]
    for x, z, _, xn, _ in random_stream(9, 2000, 200, 2):
        sparse.update(x, z, 0.9, xn)
        for j, m in enumerate(dense):
            m.update(x, z[j], 0.9, xn)
    np.testing.assert_allclose(sparse.weights, [m.w for m in dense], atol=1e-6, rtol=0)
    assert sparse.n_active < np.count_nonzero(dense[0].e)
