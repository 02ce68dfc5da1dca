"""Tests of optimizer.gwo: published benchmarks, the reference leader rule, the a
schedule and the move equations, clipping, maximisation, and GWO against the random-search
baseline. The ask/tell base both share is tested in test_box.py."""

import numpy as np
import pytest

from optimizer.gwo import GWO, budget_exploration_factor, gwo
from optimizer.random_search import random_search

# ---------------------------------------------------------------- benchmarks
# Mirjalili et al. 2014, Table 1 / Table 3 setup: 30 dimensions, 30 wolves,
# 500 iterations, minimisation.


def sphere(X):
    return np.sum(X**2, axis=1)


def ackley(X):
    d = X.shape[1]
    return (
        -20.0 * np.exp(-0.2 * np.sqrt(np.sum(X**2, axis=1) / d))
        - np.exp(np.sum(np.cos(2 * np.pi * X), axis=1) / d)
        + 20.0
        + np.e
    )


def rastrigin(X):
    return np.sum(X**2 - 10.0 * np.cos(2 * np.pi * X), axis=1) + 10.0 * X.shape[1]


def _bench(f, bound, seed):
    lo = np.full(30, -bound)
    return gwo(f, lo, -lo, wolves=30, iterations=500, seed=seed, maximize=False)


def test_sphere_matches_published_mean():
    # published GWO mean on F1: 6.59e-28; the reference leader rule gives ~8e-28 here,
    # a cascading "best three" rule gives ~1e-31 and would fail.
    best = [_bench(sphere, 100.0, s).best_fitness for s in range(10)]
    mean = float(np.mean(best))
    assert 6.59e-29 < mean < 6.59e-27, best


def test_ackley_converges():
    # published GWO mean on F10: 1.06e-13; every one of 3 seeds must be below 1e-10
    for s in range(3):
        assert _bench(ackley, 32.0, s).best_fitness < 1e-10


def test_rastrigin_median_below_5():
    # published GWO mean on F9: 0.31; median over 5 seeds (some seeds stall near 9-20)
    best = [_bench(rastrigin, 5.12, s).best_fitness for s in range(5)]
    assert float(np.median(best)) < 5.0, best


def test_best_per_iteration_is_best_so_far():
    res = gwo(sphere, -10.0, np.full(4, 10.0), wolves=6, iterations=30, seed=3,
              maximize=False)
    assert res.best_per_iteration.shape == (30,)
    assert np.all(np.diff(res.best_per_iteration) <= 0)
    running = np.minimum.accumulate(res.history.fitness.min(axis=1))
    np.testing.assert_array_equal(res.best_per_iteration, running)
    assert res.best_fitness == res.history.fitness.min()
    k = np.unravel_index(np.argmin(res.history.fitness), res.history.fitness.shape)
    np.testing.assert_array_equal(res.best_position, res.history.positions[k])
    assert res.history.positions.shape == (30, 6, 4)
    assert res.evaluations == 180


# ---------------------------------------------------------------- clipping


def test_optimum_on_the_bound_is_found_exactly():
    res = gwo(lambda X: X.sum(axis=1), [0.0, 0.0], [1.0, 1.0], wolves=10,
              iterations=50, seed=0, maximize=True)
    np.testing.assert_array_equal(res.best_position, [1.0, 1.0])
    assert res.best_fitness == 2.0
    res = gwo(lambda X: (X[:, 0] - 2.0) ** 2, -1.0, 1.0, wolves=8, iterations=40,
              seed=1, maximize=False)
    assert res.best_position.tolist() == [1.0]
    assert res.best_fitness == 1.0


def test_every_asked_position_lies_in_the_box():
    lo, hi = np.array([-1.0, 0.0, 5.0]), np.array([1.0, 0.5, 6.0])
    # fitness pulls wolves hard against the corners, so moves overshoot the box
    res = gwo(lambda X: -np.abs(X).sum(axis=1) * 1e6, lo, hi, wolves=7,
              iterations=25, seed=2, maximize=False)
    P = res.history.positions
    assert np.all(P >= lo) and np.all(P <= hi)
    assert np.any(P == hi) or np.any(P == lo)  # clipping actually happened


# ---------------------------------------------------------------- a schedule


def test_a_runs_linearly_from_2_towards_0():
    opt = GWO(0.0, 1.0, wolves=3, iterations=10, seed=0)
    sched = opt.a_schedule
    assert sched[0] == 2.0
    np.testing.assert_allclose(sched, 2.0 - 0.2 * np.arange(10))
    np.testing.assert_allclose(np.diff(sched), -0.2)
    assert sched[-1] == pytest.approx(0.2) and sched[-1] > 0
    seen = []
    while not opt.done:
        seen.append(opt.a)
        opt.ask()
        opt.tell(np.zeros(3))
    np.testing.assert_array_equal(seen, sched)


@pytest.mark.parametrize("given", [None, (1.7, 0.25, 0.0)], ids=["schedule", "a given"])
def test_move_equations_match_hand_computation(given):
    # one step, recomputed from a copy of the random generator with the documented
    # formulas: A = 2a r1 - a, C = 2 r2, D = |C X_L - X|, X' = mean(X_L - A D), with the
    # schedule's a = 2 - 2t/T or the a handed to tell (a budget schedule's)
    opt = GWO(np.full(3, -5.0), np.full(3, 5.0), wolves=4, iterations=8, seed=11,
              maximize=False)
    for t in range(3):
        X = opt.ask()
        rng = np.random.Generator(np.random.PCG64())
        rng.bit_generator.state = opt.state_dict()["rng"]
        a = 2.0 - t * 2.0 / 8 if given is None else given[t]
        opt.tell(np.sum(X**2, axis=1), **({} if given is None else {"a": a}))
        L = np.array([ld.position for ld in opt.leaders])
        r = rng.random((3, 2, 4, 3))
        moves = []
        for k in range(3):
            A = 2 * a * r[k, 0] - a
            C = 2 * r[k, 1]
            moves.append(L[k] - A * np.abs(C * L[k] - X))
        expected = np.clip((moves[0] + moves[1] + moves[2]) / 3, -5.0, 5.0)
        np.testing.assert_array_equal(opt.ask(), expected)


def test_budget_schedule_a_from_the_cost_spent_and_bad_a_is_refused():
    assert budget_exploration_factor(0, 8) == 2.0
    assert budget_exploration_factor(2, 8) == 1.5 and budget_exploration_factor(6, 8) == 0.5
    assert budget_exploration_factor(9, 8) == 0.0
    # with iterations of equal cost, 8 of them in the budget, it is the iteration schedule
    opt = GWO(0.0, 1.0, wolves=3, iterations=8, seed=0)
    np.testing.assert_allclose([budget_exploration_factor(t, 8) for t in range(8)], opt.a_schedule)
    opt.ask()
    for bad in (-0.1, 2.5, float("nan"), "x"):
        with pytest.raises(ValueError, match="a must be a number in"):
            opt.tell(np.zeros(3), a=bad)
    assert opt.iteration == 0  # a refused tell changes nothing
    opt.tell(np.zeros(3), a=0.0)
    assert opt.iteration == 1


# ---------------------------------------------------------------- leader rule


def _tell(opt, values):
    X = opt.ask()
    opt.tell(np.asarray(values, dtype=float))
    return X


def test_new_alpha_does_not_demote_old_alpha():
    # minimise; first pack arrives in decreasing order 3, 2, 1: each wolf becomes the
    # new alpha, and beta/delta stay unset (+inf, position 0). A cascading
    # "best three ever" rule would give beta = 2, delta = 3.
    opt = GWO(np.zeros(2), np.ones(2), wolves=3, iterations=5, seed=0, maximize=False)
    X = _tell(opt, [3.0, 2.0, 1.0])
    alpha, beta, delta = opt.leaders
    assert alpha.fitness == 1.0
    np.testing.assert_array_equal(alpha.position, X[2])
    assert beta.fitness == np.inf and delta.fitness == np.inf
    np.testing.assert_array_equal(beta.position, [0.0, 0.0])
    np.testing.assert_array_equal(delta.position, [0.0, 0.0])


def test_leaders_persist_and_fill_only_strictly_between():
    opt = GWO(np.zeros(2), np.ones(2), wolves=3, iterations=5, seed=0, maximize=False)
    X0 = _tell(opt, [1.0, 2.0, 3.0])  # increasing: alpha 1, beta 2, delta 3
    assert [ld.fitness for ld in opt.leaders] == [1.0, 2.0, 3.0]
    # next pack: 0.5 is a new alpha; the old alpha (1) is NOT pushed to beta
    # (a cascading rule would give beta = 1, delta = 2); 5 (worse than delta) and
    # 0.5 (a tie with alpha) change nothing
    X1 = _tell(opt, [0.5, 5.0, 0.5])
    alpha, beta, delta = opt.leaders
    assert [alpha.fitness, beta.fitness, delta.fitness] == [0.5, 2.0, 3.0]
    np.testing.assert_array_equal(alpha.position, X1[0])
    np.testing.assert_array_equal(beta.position, X0[1])
    np.testing.assert_array_equal(delta.position, X0[2])
    # 2.5 lies between beta and delta -> new delta; 1.5 between alpha and beta ->
    # new beta (the old beta is dropped, not moved to delta); 0.5 ties alpha -> no-op
    X2 = _tell(opt, [2.5, 1.5, 0.5])
    alpha, beta, delta = opt.leaders
    assert [alpha.fitness, beta.fitness, delta.fitness] == [0.5, 1.5, 2.5]
    np.testing.assert_array_equal(alpha.position, X1[0])
    np.testing.assert_array_equal(beta.position, X2[1])
    np.testing.assert_array_equal(delta.position, X2[0])


def test_leader_rule_in_maximise_mode_and_nan_never_leads():
    opt = GWO(0.0, 1.0, wolves=4, iterations=3, seed=0, maximize=True)
    _tell(opt, [np.nan, 1.0, 2.0, 3.0])  # increasing fitness = decreasing score
    alpha, beta, delta = opt.leaders
    assert alpha.fitness == 3.0
    assert beta.fitness == -np.inf and delta.fitness == -np.inf
    # 2 fills beta, then 2.5 replaces it (the old beta is dropped, not moved to
    # delta), then 1 fills delta
    _tell(opt, [2.0, np.nan, 2.5, 1.0])
    assert [ld.fitness for ld in opt.leaders] == [3.0, 2.5, 1.0]


# ---------------------------------------------------------------- maximisation


def test_maximize_finds_the_peak():
    peak = np.array([0.3, -0.6, 0.1])
    res = gwo(lambda X: -np.sum((X - peak) ** 2, axis=1), -np.ones(3), np.ones(3),
              wolves=15, iterations=100, seed=0, maximize=True)
    # an off-centre optimum converges more slowly than sphere's (GWO favours the
    # origin); about 3e-6 here
    np.testing.assert_allclose(res.best_position, peak, atol=1e-2)
    assert -1e-4 < res.best_fitness <= 0.0
    assert np.all(np.diff(res.best_per_iteration) >= 0)


def test_maximize_is_minimize_of_the_negation():
    def f(X):
        return np.cos(3 * X).sum(axis=1) - np.sum(X**2, axis=1)

    up = gwo(f, -2.0, np.full(4, 2.0), wolves=8, iterations=20, seed=5, maximize=True)
    down = gwo(lambda X: -f(X), -2.0, np.full(4, 2.0), wolves=8, iterations=20,
               seed=5, maximize=False)
    assert up.history.positions.tobytes() == down.history.positions.tobytes()
    assert up.best_fitness == -down.best_fitness


# ---------------------------------------------------------------- GWO against random search


def test_gwo_beats_random_search_on_sphere():
    lo = np.full(10, -100.0)
    g = gwo(sphere, lo, -lo, 20, 100, seed=0, maximize=False).best_fitness
    r = random_search(sphere, lo, -lo, 20, 100, seed=0, maximize=False).best_fitness
    assert g < 1e-3 * r


# ---------------------------------------------------------------- a pack smaller than its leaders


def test_one_wolf_is_allowed():
    res = gwo(sphere, -1.0, np.ones(2), wolves=1, iterations=5, seed=0,
              maximize=False)
    assert res.history.fitness.shape == (5, 1)
