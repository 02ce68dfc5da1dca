"""CMA-ES over the unit cube (optimizer/cma.py): a known optimum found, maximisation,
non-finite fitness, repeatability and its errors."""

import numpy as np
import pytest

from optimizer.cma import CMAESearch


def _run(seed, optimum, generations=60, dims=5, nan_every=0):
    opt = CMAESearch.new(np.zeros(dims), np.ones(dims), wolves=10, iterations=generations, seed=seed)
    best, best_x = -np.inf, None
    while not opt.done:
        x = opt.ask()
        assert x.shape == (10, dims) and np.all((x >= 0) & (x <= 1))
        np.testing.assert_array_equal(opt.ask(), x)  # the same generation until told
        f = -((x - optimum) ** 2).sum(axis=1)
        if nan_every:
            f[::nan_every] = np.nan
        if np.nanmax(f) > best:
            best, best_x = np.nanmax(f), x[np.nanargmax(f)]
        opt.tell(f)
    return best, best_x


def test_it_finds_a_sphere_optimum_off_centre_and_maximises():
    optimum = np.array([0.3, 0.8, 0.15, 0.6, 0.9])
    best, x = _run(0, optimum)
    assert -best < 1e-6 and np.abs(x - optimum).max() < 1e-3  # maximum 0 at the optimum


def test_nan_fitness_is_told_as_the_worst_and_the_search_still_converges():
    best, x = _run(1, np.full(5, 0.7), nan_every=3)
    assert -best < 1e-5


def test_a_seed_fixes_the_search_and_bad_input_is_named():
    (a, xa), (b, xb) = _run(4, np.full(5, 0.5), generations=5), _run(4, np.full(5, 0.5), generations=5)
    assert a == b and np.array_equal(xa, xb)
    assert _run(4, np.full(5, 0.5), generations=5)[0] != _run(5, np.full(5, 0.5), generations=5)[0]
    with pytest.raises(ValueError, match="unit cube"):
        CMAESearch.new(np.zeros(3), np.full(3, 2.0), 10, 5, 0)
    with pytest.raises(ValueError, match="wolves must be >= 2"):
        CMAESearch(3, 1, 5, 0)
    opt = CMAESearch(3, 4, 1, 0)
    with pytest.raises(ValueError, match="before ask"):
        opt.tell(np.zeros(4))
    opt.ask()
    with pytest.raises(ValueError, match="needs 4 fitness"):
        opt.tell(np.zeros(3))
    opt.tell(np.zeros(4))
    with pytest.raises(ValueError, match="done"):
        opt.ask()
