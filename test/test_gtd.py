"""GTD(lambda): hand-computed steps, oracles against TD, off-policy chain, errors."""
import numpy as np
import pytest

from bento_learning.gtd import GTDLambda
from bento_learning.reference import DenseGTD
from bento_learning.td import TDLambda

from .streams import random_stream

# Hand-computed with alpha = 0.5, beta = 0.25, lambda = 0.5 over 3 features.
HAND_STEPS = [
    # x, Z, gamma_next, x_next, rho, delta, w after, h after
    # delta = 1; e = [1,0,0]; e.h = 0 -> w = .5*e; h = .25*e
    ([0], 1.0, 1.0, [1], 1.0, 1.0, [0.5, 0, 0], [0.25, 0, 0]),
    # delta = 0; e = 2*min(1*.5*[1,0,0] + [0,1,0], 1) = [1,2,0] (rho outside the clip);
    # e.h_t = .25 -> w -= .5*.5*(1-.5)*.25*x_next = .03125 at feature 2; h.x = 0
    ([1], 0.0, 0.5, [2], 2.0, 0.0, [0.5, 0, -0.03125], [0.25, 0, 0]),
    # delta = 1 + 0 - .5 = .5; e = min(.5*.5*[1,2,0] + [1,0,0], 1) = [1,.5,0]; gamma_next = 0
    # w += .5*.5*e; h += .25*(.5*e - (h.x = .25)*[1,0,0]) = [.3125, .0625, 0]
    ([0], 1.0, 0.0, [1], 1.0, 0.5, [0.75, 0.125, -0.03125], [0.3125, 0.0625, 0]),
    # rho = 0: e = 0, w unchanged; delta = 0 + 1*(-.03125) - .125; h1 -= .25*(h.x = .0625)
    ([1], 0.0, 1.0, [2], 0.0, -0.15625, [0.75, 0.125, -0.03125], [0.3125, 0.046875, 0]),
]


@pytest.mark.parametrize("make", [lambda: GTDLambda(3, 0.5, 0.25, 0.5),
                                  lambda: DenseGTD(3, 0.5, 0.25, 0.5)],
                         ids=["sparse", "dense-reference"])
def test_hand_computed_steps(make):
    learner = make()
    for x, z, g, xn, rho, delta, w, h in HAND_STEPS:
        d = learner.update(np.array(x), z, g, np.array(xn), rho)
        assert np.allclose(d, delta, atol=1e-15, rtol=0)
        sparse = isinstance(learner, GTDLambda)
        np.testing.assert_allclose(np.ravel(learner.weights if sparse else learner.w), w,
                                   atol=1e-15, rtol=0)
        np.testing.assert_allclose(np.ravel(learner.secondary_weights if sparse else learner.h),
                                   h, atol=1e-15, rtol=0)


def test_rho_zero_clears_the_trace():
    g = GTDLambda(3, 0.5, 0.25, 0.5)
    for x, z, gm, xn, rho, *_ in HAND_STEPS:
        g.update(np.array(x), z, gm, np.array(xn), rho)
    np.testing.assert_array_equal(g.traces, 0.0)
    assert g.n_active.tolist() == [0]


def test_per_head_rho_gives_per_head_traces():
    g = GTDLambda(4, 0.1, 0.0, 1.0, n_heads=2)
    g.update(np.array([0]), 0.0, 1.0, np.array([1]), [1.0, 0.0])
    g.update(np.array([1]), 1.0, 0.0, np.array([2]), [1.0, 1.0])
    np.testing.assert_array_equal(g.traces[0, :2], [1.0, 1.0])
    np.testing.assert_array_equal(g.traces[1, :2], [0.0, 1.0])
    assert g.weights[0, 0] > 0 and g.weights[1, 0] == 0.0  # only head 0 credits feature 0


def test_rho_one_beta_zero_equals_td_step_by_step():
    td = TDLambda(50, 0.1, 0.8, n_heads=3, trace_threshold=0.0)
    gtd = GTDLambda(50, 0.1, 0.0, 0.8, n_heads=3, trace_threshold=0.0)
    for x, z, g, xn, _ in random_stream(5, 500, 50, 3):
        np.testing.assert_allclose(gtd.update(x, z, g, xn, 1.0), td.update(x, z, g, xn),
                                   atol=1e-12, rtol=0)
        np.testing.assert_allclose(gtd.weights, td.weights, atol=1e-12, rtol=0)


def test_lambda_one_weights_do_not_depend_on_beta():
    runs = []
    for beta in (0.0, 0.1, 1.0):
        gtd = GTDLambda(40, 0.05, beta, 1.0, n_heads=2)
        for x, z, g, xn, rho in random_stream(6, 400, 40, 2):
            gtd.update(x, z, g, xn, rho)
        runs.append(gtd)
    np.testing.assert_array_equal(runs[0].weights, runs[1].weights)
    np.testing.assert_array_equal(runs[0].weights, runs[2].weights)
    assert not np.array_equal(runs[1].secondary_weights, runs[2].secondary_weights)


def test_beta_matters_when_lambda_below_one():
    runs = []
    for beta in (0.0, 0.5):
        gtd = GTDLambda(40, 0.05, beta, 0.5)
        for x, z, g, xn, rho in random_stream(6, 400, 40, 1):
            gtd.update(x, z, g, xn, rho[:1])
        runs.append(gtd.weights.copy())
    assert not np.array_equal(runs[0], runs[1])


def test_off_policy_chain_learns_the_target_policy_value():
    """s0 -> s1 -> end. Target: 'stay' at s0, 'finish' at s1 (Z=1). The behaviour leaves s0
    with prob .5 and, at s1, finishes (Z=1) with prob .3 or aborts (Z=0) with prob .7.
    rho = 1 on the target's transitions, 0 otherwise. v_pi = (1, 1); v_mu = (.15, .3)."""
    rng = np.random.default_rng(2)
    s0, s1, end = np.array([0]), np.array([1]), np.array([2])
    gtd = GTDLambda(3, alpha=0.02, beta=0.001, lam=0.5)
    td = TDLambda(3, alpha=0.02, lam=0.5)  # on-policy: learns the behaviour's value
    for _ in range(4000):
        stay = rng.random() < 0.5
        gtd.update(s0, 0.0, 1.0 if stay else 0.0, s1 if stay else end, 1.0 if stay else 0.0)
        td.update(s0, 0.0, 1.0 if stay else 0.0, s1 if stay else end)
        if stay:
            finish = rng.random() < 0.3
            gtd.update(s1, float(finish), 0.0, end, 1.0 if finish else 0.0)
            td.update(s1, float(finish), 0.0, end)
    np.testing.assert_allclose([gtd.predict(s0)[0], gtd.predict(s1)[0]], [1.0, 1.0], atol=0.05)
    np.testing.assert_allclose([td.predict(s0)[0], td.predict(s1)[0]], [0.15, 0.3], atol=0.1)


def test_termination_question_with_rho_converges_to_end_probability():
    p, rng = 0.6, np.random.default_rng(3)
    gtd = GTDLambda(16, alpha=0.004, beta=0.0, lam=1.0)
    seq = [np.array([i]) for i in range(4)]
    preds = []
    for episode in range(6000):
        for i in range(4):
            last = i == 3
            z = float(rng.random() < p) if last else 0.0
            gtd.update(seq[i], z, 0.0 if last else 1.0, seq[(i + 1) % 4], 1.0)
        if episode >= 3000:
            preds.append([gtd.predict(s)[0] for s in seq])
    np.testing.assert_allclose(np.mean(preds, axis=0), p, atol=0.03)


@pytest.mark.parametrize("kwargs, match", [
    ({"rho": -1.0}, "rho"),
    ({"rho": [1.0, 1.0, 1.0]}, "rho"),
    ({"rho": np.inf}, "rho"),
    ({"x": np.array([3])}, "outside"),
])
def test_bad_arguments_raise(kwargs, match):
    gtd = GTDLambda(3, 0.1, 0.1, 0.5, n_heads=2)
    args = {"x": np.array([0]), "cumulant": 1.0, "gamma_next": 0.5, "x_next": np.array([1]),
            "rho": 1.0}
    with pytest.raises(ValueError, match=match):
        gtd.update(**(args | kwargs))
    np.testing.assert_array_equal(gtd.weights, 0.0)


def test_bad_beta_raises():
    with pytest.raises(ValueError, match="beta"):
        GTDLambda(3, 0.1, -0.1, 0.5)


def test_threshold_applies_after_rho():
    g = GTDLambda(4, 0.1, 0.0, 0.5, trace_threshold=0.6)
    g.update(np.array([0]), 0.0, 1.0, np.array([1]), 1.0)
    g.update(np.array([1]), 0.0, 1.0, np.array([2]), 2.0)  # e0 = 2 * min(.5 * 1, 1) = 1 >= .6
    assert g.traces[0, 0] == 1.0 and g.traces[0, 1] == 2.0 and g.n_active.tolist() == [2]


def test_rho_below_the_threshold_clears_the_trace():
    g = GTDLambda(4, 0.1, 0.0, 0.5, trace_threshold=0.1)
    g.update(np.array([0]), 0.0, 1.0, np.array([1]), 1.0)
    g.update(np.array([1]), 0.0, 1.0, np.array([2]), 0.05)  # every entry would end <= .05
    np.testing.assert_array_equal(g.traces, 0.0)
    assert g.n_active.tolist() == [0]


@pytest.mark.parametrize("beta", [np.nan, np.inf])
def test_non_finite_beta_raises(beta):
    with pytest.raises(ValueError, match="beta"):
        GTDLambda(3, 0.1, beta, 0.5)
