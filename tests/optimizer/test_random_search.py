"""Tests of optimizer.random_search: uniform draws over the whole box, the best so far, and
GWO's initial pack as its first iteration."""

import numpy as np

from optimizer.gwo import GWO
from optimizer.random_search import random_search


def test_random_search_basics():
    lo, hi = np.array([-1.0, 10.0]), np.array([1.0, 20.0])
    res = random_search(lambda X: -np.sum(X**2, axis=1), lo, hi, wolves=9,
                        iterations=40, seed=4, maximize=True)
    P = res.history.positions
    assert P.shape == (40, 9, 2) and res.method == "RandomSearch"
    assert np.all(P >= lo) and np.all(P <= hi)
    # fresh uniform samples every iteration, spread over the whole box
    assert len(np.unique(P.reshape(-1, 2), axis=0)) == 360
    u = (P - lo) / (hi - lo)
    assert abs(u.mean() - 0.5) < 0.05 and u.min() < 0.01 and u.max() > 0.99
    np.testing.assert_array_equal(
        res.best_per_iteration, np.maximum.accumulate(res.history.fitness.max(axis=1))
    )
    assert res.best_fitness == res.history.fitness.max()
    # same seed and box: its first iteration is GWO's initial pack
    g = GWO(lo, hi, wolves=9, iterations=40, seed=4)
    np.testing.assert_array_equal(g.ask(), P[0])
