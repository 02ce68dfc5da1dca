"""How well a surrogate predicts trainings it never saw: leave-one-search-out. For each
stored search of a group (with at least :data:`MIN_WOLVES` finished trainings), a surrogate
fitted to the group's other searches predicts that search's trainings, and three numbers
compare prediction p with the real return y over them:

* Spearman's rank correlation of p and y;
* the mean absolute error, mean |p - y|;
* the pair order: of the pairs (i, j) with y_i != y_j, the share that p orders the same way
  (a tie in p counts half), which is what a tuner's choices rest on.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from reproduce.studies.surrogate.data import Samples
from reproduce.studies.surrogate.model import fit

MIN_WOLVES = 20


def pair_order(pred: np.ndarray, real: np.ndarray) -> float:
    """The share of the pairs with different real values that `pred` orders as `real` does
    (ties in `pred` count half); NaN without such a pair."""
    pred, real = np.asarray(pred, dtype=float), np.asarray(real, dtype=float)
    dr = np.sign(real[:, None] - real[None, :])
    dp = np.sign(pred[:, None] - pred[None, :])
    upper = np.triu(np.ones_like(dr, dtype=bool), k=1) & (dr != 0)
    if not upper.any():
        return float("nan")
    agree = (dp == dr)[upper].sum() + 0.5 * (dp == 0)[upper].sum()
    return float(agree / upper.sum())


def spearman(pred: np.ndarray, real: np.ndarray) -> float:
    from scipy.stats import spearmanr

    return float(spearmanr(pred, real).statistic)


@dataclass
class Held:
    """One left-out search: its trainings, and how the others' surrogate predicted them."""

    search: str
    n: int
    spearman: float
    mae: float
    pair_order: float
    pred: np.ndarray = field(default=None, repr=False)  # the predictions, in the samples' order
    real: np.ndarray = field(default=None, repr=False)  # the real returns


def leave_one_search_out(samples: Samples, target: str = "train") -> list[Held]:
    """Each search of `samples` with MIN_WOLVES trainings or more (of a finite `target`),
    predicted by the surrogate of the group's other searches."""
    y_all = samples.train if target == "train" else samples.eval
    out = []
    for search in samples.searches():
        held = (samples.search == search) & np.isfinite(y_all)
        rest = (samples.search != search) & np.isfinite(y_all)
        if held.sum() < MIN_WOLVES or not rest.any():
            continue
        model = fit(samples.x[rest], y_all[rest], samples.group, target)
        pred, real = model.predict(samples.x[held]), y_all[held]
        out.append(Held(search, int(held.sum()), spearman(pred, real),
                        float(np.mean(np.abs(pred - real))), pair_order(pred, real), pred, real))
    return out
