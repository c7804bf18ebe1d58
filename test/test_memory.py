"""The learners' 2^20-feature arrays are resident only where features were touched."""
import subprocess
import sys

import numpy as np

from bento_learning._base import lazy_zeros

SCRIPT = r"""
import os, numpy as np
from bento_learning.gtd import GTDLambda
from bento_learning.td import TDLambda
from bento_learning import _kernels
from bento_control.memory import rss_mb
_kernels.warm_up()  # numba's own ~16 MB are not the learners'
rng = np.random.default_rng(0)
before = rss_mb(os.getpid())
td = TDLambda(2**20, 0.01, 0.9, n_heads=5)
gtd = GTDLambda(2**20, 0.01, 0.001, 0.9, n_heads=5)
for _ in range(30):  # 30 steps over 6 active features each: <= 360 features touched
    x, xn = rng.choice(2**20, 6, replace=False), rng.choice(2**20, 6, replace=False)
    td.update(x, 1.0, 0.9, xn)
    gtd.update(x, 1.0, 0.9, xn, np.ones(5))
assert np.count_nonzero(td.weights) and np.count_nonzero(gtd.weights)
print(rss_mb(os.getpid()) - before)
"""


def test_a_sparse_learner_costs_what_it_touches_not_its_whole_feature_space():
    # reserved, the two learners' arrays are 40 + 8 + 4 + 3 * 40 + 20 = 192 MB; with huge pages
    # a few hundred touched features made all of it resident
    grown = float(subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True,
                                 text=True, check=True).stdout)
    assert grown < 20, f"{grown:.1f} MB resident for <= 360 touched features"


def test_lazy_zeros_is_an_ordinary_writable_zero_array():
    a = lazy_zeros((3, 4))
    assert a.shape == (3, 4) and a.dtype == np.float64 and a.flags.c_contiguous
    assert a.flags.writeable and not a.any()
    a[1, 2] = 5.0
    assert a.sum() == 5.0
    b = lazy_zeros(7, dtype=np.int32)
    assert b.shape == (7,) and b.dtype == np.int32 and not b.any()
