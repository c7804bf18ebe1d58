"""Random transition streams shared by the learner tests."""
import numpy as np


def random_stream(seed: int, n_steps: int, n_features: int, n_heads: int, k: int = 4):
    """Yield (x, z, gamma_next, x_next, rho) with changing gamma and rho in {0, 1, 2}."""
    rng = np.random.default_rng(seed)
    x = rng.choice(n_features, k, replace=False)
    for _ in range(n_steps):
        x_next = rng.choice(n_features, int(rng.integers(1, k + 1)), replace=False)
        z = rng.random(n_heads)
        gamma = float(rng.choice([0.0, 0.5, 0.9, 1.0]))
        rho = rng.choice([0.0, 1.0, 1.0, 2.0], n_heads)
        yield x, z, gamma, x_next, rho
        x = x_next
