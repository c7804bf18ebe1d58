"""TD(lambda): hand-computed steps, oracles, argument errors."""
import numpy as np
import pytest

from bento_learning.reference import DenseTD
from bento_learning.td import TDLambda

# Hand-computed with alpha = 0.5, lambda = 0.5 over 4 features (see the comments).
HAND_STEPS = [
    # x, Z, gamma_next, x_next, expected delta, expected w after
    # delta = 1 + .5*0 - 0 = 1; e = [1,0,0,0] (gamma_t = 0 at first); w = .5*e
    ([0], 1.0, 0.5, [1], 1.0, [0.5, 0, 0, 0]),
    # delta = 0 + .5*w0 - w1 = .25; e = .5*.5*[1,0,..] + x = [.25,1]; w += .5*.25*e
    ([1], 0.0, 0.5, [0], 0.25, [0.53125, 0.125, 0, 0]),
    # delta = 1 + 0 - .53125 = .46875; e = min(.25*[.25,1] + [1,0], 1) = [1, .25] (clipped)
    ([0], 1.0, 0.0, [1], 0.46875, [0.765625, 0.18359375, 0, 0]),
    # gamma_t = 0 wipes the trace: e = [0,1,0,0]; delta = 0 + .9*0 - .18359375
    ([1], 0.0, 0.9, [2], -0.18359375, [0.765625, 0.091796875, 0, 0]),
]


@pytest.mark.parametrize("make", [lambda: TDLambda(4, 0.5, 0.5), lambda: DenseTD(4, 0.5, 0.5)],
                         ids=["sparse", "dense-reference"])
def test_hand_computed_steps(make):
    learner = make()
    for x, z, g, xn, delta, w in HAND_STEPS:
        d = learner.update(np.array(x), z, g, np.array(xn))
        assert np.allclose(d, delta, atol=1e-15, rtol=0)
        weights = learner.weights if hasattr(learner, "weights") else learner.w
        np.testing.assert_allclose(np.ravel(weights), w, atol=1e-15, rtol=0)


def test_trace_after_hand_steps_and_gamma_memory():
    td = TDLambda(4, 0.5, 0.5)
    for x, z, g, xn, _, _ in HAND_STEPS[:3]:
        td.update(np.array(x), z, g, np.array(xn))
    np.testing.assert_allclose(td.traces, [1.0, 0.25, 0, 0])
    assert td.gamma == 0.0 and td.n_active == 2


def test_heads_share_trace_but_not_cumulant():
    td = TDLambda(4, 0.5, 0.5, n_heads=3)
    for x, z, g, xn, _, _ in HAND_STEPS:
        d = td.update(np.array(x), [z, 0.0, 2 * z], g, np.array(xn))
    one = TDLambda(4, 0.5, 0.5)
    for x, z, g, xn, _, _ in HAND_STEPS:
        one.update(np.array(x), 2 * z, g, np.array(xn))
    np.testing.assert_allclose(td.weights[2], one.weights[0], atol=1e-15)
    np.testing.assert_array_equal(td.weights[1], 0.0)
    assert d.shape == (3,)


def test_scalar_cumulant_broadcasts():
    a, b = TDLambda(4, 0.5, 0.5, n_heads=2), TDLambda(4, 0.5, 0.5, n_heads=2)
    for x, z, g, xn, _, _ in HAND_STEPS:
        a.update(np.array(x), z, g, np.array(xn))
        b.update(np.array(x), np.array([z, z]), g, np.array(xn))
    np.testing.assert_array_equal(a.weights, b.weights)
    np.testing.assert_array_equal(a.weights[0], a.weights[1])


@pytest.mark.parametrize("gamma", [0.0, 0.5, 0.9])
def test_constant_cumulant_converges_to_c_over_one_minus_gamma(gamma):
    c, rng = 0.7, np.random.default_rng(0)
    td = TDLambda(64, alpha=0.05, lam=0.9, n_heads=2)
    states = [rng.choice(64, 4, replace=False) for _ in range(5)]
    x = states[0]
    for t in range(6000):
        xn = states[int(rng.integers(5))]
        td.update(x, [c, 2 * c], gamma, xn)
        x = xn
    for s in states:
        np.testing.assert_allclose(td.predict(s), [c / (1 - gamma), 2 * c / (1 - gamma)], rtol=0.02)


def test_termination_question_converges_to_end_probability():
    """gamma = 1 inside a sequence, 0 at its end, lambda = 1, Bernoulli(p) end cumulant."""
    p, rng = 0.3, np.random.default_rng(1)
    td = TDLambda(32, alpha=0.004, lam=1.0)
    seq = [np.array([i]) for i in range(5)]
    preds = []
    for episode in range(6000):
        for i in range(5):
            last = i == 4
            z = float(rng.random() < p) if last else 0.0
            td.update(seq[i], z, 0.0 if last else 1.0, seq[(i + 1) % 5])
        if episode >= 3000:
            preds.append([td.predict(s)[0] for s in seq])
    np.testing.assert_allclose(np.mean(preds, axis=0), p, atol=0.03)


@pytest.mark.parametrize("kwargs, match", [
    ({"x": np.array([0.5])}, "integer"),
    ({"x": np.array([[0]])}, "1-D"),
    ({"x": np.array([4])}, "outside"),
    ({"x": np.array([-1])}, "outside"),
    ({"x": np.array([1, 1])}, "repeated"),
    ({"x_next": np.array([9])}, "x_next"),
    ({"cumulant": np.nan}, "finite"),
    ({"cumulant": [1.0, 2.0]}, "scalar or 1"),
    ({"gamma_next": 1.5}, "gamma_next"),
    ({"gamma_next": np.nan}, "gamma_next"),
])
def test_bad_arguments_raise_and_change_nothing(kwargs, match):
    td = TDLambda(4, 0.5, 0.5)
    td.update(np.array([0]), 1.0, 0.5, np.array([1]))
    before = (td.weights.copy(), td.traces.copy(), td.gamma)
    args = {"x": np.array([0]), "cumulant": 1.0, "gamma_next": 0.5, "x_next": np.array([1])}
    with pytest.raises(ValueError, match=match):
        td.update(**(args | kwargs))
    np.testing.assert_array_equal(td.weights, before[0])
    np.testing.assert_array_equal(td.traces, before[1])
    assert td.gamma == before[2]


@pytest.mark.parametrize("kw", [{"n_features": 0}, {"lam": 1.5}, {"alpha": -1.0},
                                {"n_heads": 0}, {"trace_threshold": -1.0}, {"alpha": np.nan}])
def test_bad_construction_raises(kw):
    with pytest.raises(ValueError):
        TDLambda(**({"n_features": 4, "alpha": 0.1, "lam": 0.5} | kw))


def test_trace_threshold_drops_small_entries():
    td = TDLambda(8, 0.1, 0.5, trace_threshold=0.1)
    td.update(np.array([0]), 0.0, 1.0, np.array([1]))  # e0 = 1
    for i in range(1, 4):  # e0 decays by 0.5 per step: .5, .25, .125, then .0625 < .1
        td.update(np.array([i]), 0.0, 1.0, np.array([i + 1]))
        assert td.traces[0] == 0.5 ** i
    td.update(np.array([4]), 0.0, 1.0, np.array([5]))
    assert td.traces[0] == 0.0
    assert set(np.flatnonzero(td.traces)) == {1, 2, 3, 4} and td.n_active == 4  # e1 = .125


def test_an_entry_exactly_at_the_threshold_is_kept():
    td = TDLambda(8, 0.1, 0.5, trace_threshold=0.125)
    td.update(np.array([0]), 0.0, 1.0, np.array([1]))
    for i in range(1, 4):
        td.update(np.array([i]), 0.0, 1.0, np.array([i + 1]))
    assert td.traces[0] == 0.125  # 0.5**3: not below the threshold


@pytest.mark.parametrize("kw", [{"n_features": 2**31}, {"n_features": 2.5}, {"n_heads": 1.5},
                                {"trace_threshold": np.inf}, {"lam": -0.1}])
def test_more_bad_construction_raises(kw):
    with pytest.raises(ValueError):
        TDLambda(**({"n_features": 4, "alpha": 0.1, "lam": 0.5} | kw))


def test_alpha_zero_is_allowed_and_learns_nothing():
    td = TDLambda(4, 0.0, 0.5)
    td.update(np.array([0]), 1.0, 0.9, np.array([1]))
    np.testing.assert_array_equal(td.weights, 0.0)
