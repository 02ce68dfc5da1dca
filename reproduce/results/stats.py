"""Aggregate statistics over runs, after Agarwal et al. (2021, "Deep RL at the edge of the
statistical precipice") and their `rliable` library, in NumPy and SciPy.

`rliable` (1.2.0) resolves against the pinned stack without changing a pin, but does not
import with it: its dependency `arch` (7.2.0) calls pandas' `deprecate_kwarg` with the
pandas 2 signature and fails under the pinned pandas 3.1.2 (TypeError at `import
rliable.library`). The four functions below follow rliable's definitions instead:

- `iqm`: the interquartile mean, scipy's trim_mean with 25% cut at each end (rliable's
  `aggregate_iqm`);
- `stratified_bootstrap_ci`: a percentile bootstrap that resamples runs with replacement
  within each task (column) separately (rliable's `StratifiedBootstrap`);
- `probability_of_improvement`: P(X > Y) + P(X = Y) / 2 for a run of X against a run of Y,
  averaged over tasks (rliable's `probability_of_improvement`, the Mann-Whitney U
  statistic divided by n m), with a bootstrap CI that resamples X's and Y's runs
  independently;
- `performance_profile`: the fraction of runs whose score exceeds tau, for each tau, with
  pointwise bootstrap bands (rliable's `create_performance_profile`).

`exact_rank_test` is the Mann-Whitney U test in its exact permutation form, for the few
units (search seeds) where a bootstrap over runs would overstate what is known: U counts
the pairs (x, y) with x > y (ties half), and p is the share of all C(n + m, n) ways of
splitting the pooled values into groups of n and m whose U is at least the observed one.

`poi_verdict` reads a P(improvement) and its CI as the verdict every comparison here
gives (yes when the CI lies above 0.5, no when below, unclear otherwise), and `poi_text`
writes it as "0.72 [0.54, 0.88]".

`wilson_interval` is the Wilson score interval of a count of successes (here: seeds that
solve an env, out of the stored seeds), the interval for a binomial share that stays
inside [0, 1] and is not degenerate at 0 or n, as small counts need.

Scores are arrays of shape (runs,) or (runs, tasks); here a task is one env, a run one
seed, and its score the mean evaluation return of that seed."""

from __future__ import annotations

import math

import numpy as np

REPS = 5000  # bootstrap resamples
SEED = 0     # fixed, so the tables are the same on every regeneration


def _matrix(scores) -> np.ndarray:
    a = np.asarray(scores, dtype=float)
    return a[:, None] if a.ndim == 1 else a


def iqm(scores, axis=None) -> float | np.ndarray:
    """Interquartile mean over all entries (axis None) or along `axis`."""
    from scipy.stats import trim_mean

    a = np.asarray(scores, dtype=float)
    if axis is None:
        return float(trim_mean(a.ravel(), 0.25))
    return trim_mean(a, 0.25, axis=axis)


def _resample(a: np.ndarray, rng, reps: int) -> np.ndarray:
    """reps x runs x tasks: runs drawn with replacement within each task."""
    n, tasks = a.shape
    idx = rng.integers(0, n, size=(reps, n, tasks))
    return np.take_along_axis(np.broadcast_to(a, (reps, n, tasks)), idx, axis=1)


def stratified_bootstrap_ci(scores, statistic=None, confidence: float = 0.95, reps: int = REPS,
                            seed: int = SEED) -> tuple[float, float]:
    """Percentile CI of `statistic` (default IQM over runs x tasks) of a runs x tasks score
    matrix; nan with fewer than 2 runs."""
    a = _matrix(scores)
    if a.shape[0] < 2:
        return float("nan"), float("nan")
    samples = _resample(a, np.random.default_rng(seed), reps).reshape(reps, -1)
    if statistic is None:
        values = iqm(samples, axis=1)
    else:
        values = np.array([statistic(s) for s in samples])
    alpha = (1 - confidence) / 2
    low, high = np.quantile(values, [alpha, 1 - alpha])
    return float(low), float(high)


def _poi(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """P(X > Y) + P(X = Y)/2 per task; x, y: (..., runs, tasks)."""
    gt = (x[..., :, None, :] > y[..., None, :, :]).mean(axis=(-3, -2))
    eq = (x[..., :, None, :] == y[..., None, :, :]).mean(axis=(-3, -2))
    return gt + 0.5 * eq


def probability_of_improvement(x, y, confidence: float = 0.95, reps: int = REPS,
                               seed: int = SEED) -> tuple[float, float, float]:
    """(P(X > Y), CI low, CI high): the chance that a run of X scores higher than a run of Y
    (ties count half), averaged over tasks; nan CI with fewer than 2 runs on either side."""
    a, b = _matrix(x), _matrix(y)
    point = float(_poi(a, b).mean())
    if a.shape[0] < 2 or b.shape[0] < 2:
        return point, float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    values = _poi(_resample(a, rng, reps), _resample(b, rng, reps)).mean(axis=-1)
    alpha = (1 - confidence) / 2
    low, high = np.quantile(values, [alpha, 1 - alpha])
    return point, float(low), float(high)


def poi_verdict(poi: tuple[float, float, float]) -> str:
    """'yes' if the CI of P(improvement) lies wholly above 0.5, 'no' if wholly below."""
    _, low, high = poi
    if math.isnan(low) or math.isnan(high):
        return "unclear (needs 2+ seeds each)"
    if low > 0.5:
        return "yes"
    if high < 0.5:
        return "no"
    return "unclear (the CI of P(improvement) contains 0.5)"


def poi_text(poi) -> str:
    """P(improvement) and its 95% CI: "0.72 [0.54, 0.88]"."""
    return f"{poi[0]:.2f} [{poi[1]:.2f}, {poi[2]:.2f}]"


def exact_rank_test(x, y) -> tuple[float, int, float]:
    """(U, n m, one-sided p) for "X scores higher than Y": U the pairs with x > y (ties
    count half), p the share of the C(n + m, n) splits of the pooled values into n and m
    whose U is >= the observed U (exact; the labels are exchangeable when X and Y are the
    same). For 3 against 3, 20 splits: U = 9 of 9 has p = 1/20."""
    from itertools import combinations

    a, b = np.asarray(x, dtype=float).ravel(), np.asarray(y, dtype=float).ravel()
    if not len(a) or not len(b):
        raise ValueError("exact_rank_test needs at least one value on each side")

    def u(p, q):
        return float((p[:, None] > q[None, :]).sum() + 0.5 * (p[:, None] == q[None, :]).sum())

    pooled, n = np.concatenate([a, b]), len(a)
    observed = u(a, b)
    splits = at_least = 0
    for pick in combinations(range(len(pooled)), n):
        mask = np.zeros(len(pooled), dtype=bool)
        mask[list(pick)] = True
        splits += 1
        at_least += u(pooled[mask], pooled[~mask]) >= observed - 1e-12
    return observed, len(a) * len(b), at_least / splits


def wilson_interval(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of the share k / n: the p for which |k/n - p| <= z sqrt(p(1-p)/n),
    z the normal quantile of the confidence; (nan, nan) for n = 0."""
    from scipy.stats import norm

    if not 0 <= k <= n:
        raise ValueError(f"a count of {k} out of {n}")
    if n == 0:
        return float("nan"), float("nan")
    z = float(norm.ppf(1 - (1 - confidence) / 2))
    p, z2 = k / n, z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z * np.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    return float(max(0.0, centre - half)), float(min(1.0, centre + half))


def interval_text(k: int, n: int, digits: int = 0) -> str:
    """"[11%, 52%]": the 95% Wilson interval of k of n (n > 0), its percentages to `digits`
    decimals."""
    low, high = wilson_interval(k, n)
    return f"[{100 * low:.{digits}f}%, {100 * high:.{digits}f}%]"


def share_text(k: int, n: int, digits: int = 0, interval: bool = True) -> str:
    """"4 of 15 [11%, 52%]": a count k of n with its 95% Wilson interval, the percentages to
    `digits` decimals ("4 of 15" without the interval); "n/a" when n is 0 (nothing to count)."""
    if n == 0:
        return "n/a"
    return f"{k} of {n} {interval_text(k, n, digits)}" if interval else f"{k} of {n}"


def performance_profile(scores, taus, confidence: float = 0.95, reps: int = REPS,
                        seed: int = SEED) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(fraction of runs with score > tau, band low, band high) for each tau; the band is a
    pointwise percentile bootstrap over runs (stratified by task)."""
    a = _matrix(scores)
    taus = np.asarray(taus, dtype=float)
    point = (a.ravel()[:, None] > taus[None, :]).mean(axis=0)
    if a.shape[0] < 2:
        return point, point.copy(), point.copy()
    samples = _resample(a, np.random.default_rng(seed), reps).reshape(reps, -1)
    fractions = (samples[:, :, None] > taus[None, None, :]).mean(axis=1)
    alpha = (1 - confidence) / 2
    low, high = np.quantile(fractions, [alpha, 1 - alpha], axis=0)
    return point, low, high
