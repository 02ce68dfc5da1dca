"""The surrogate model: a seeded tree ensemble (scikit-learn's ExtraTreesRegressor) from a
wolf's unit-cube position to one of its returns. Tree ensembles are the usual model of
surrogate HPO benchmarks (Eggensperger et al., AAAI 2015): they fit the landscape's steps
and plateaus (a DDPG config learns or it does not) without a kernel to choose. With one
thread and a fixed seed, a fit is a function of its samples alone.

A surrogate "training" (:meth:`Surrogate.draw`) draws a return as a real one would, from
the conditional distribution the forest holds (Meinshausen's quantile regression forests,
JMLR 2006): a tree chosen at random, the leaf the position falls in, and one of the real
trainings in that leaf. Near a config that learns on some seeds and fails on others, the
leaves hold both kinds, so a draw is a learner or a failure, not a mean with small noise."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: The ensemble's settings (one thread: the fit is the same on every machine's thread count).
SETTINGS = {"n_estimators": 200, "min_samples_leaf": 3, "max_features": 1.0, "n_jobs": 1}
SEED = 0


@dataclass
class Surrogate:
    """A fitted model of one return (`target`: "train" or "eval") of one group."""

    group: str
    target: str
    model: object
    samples: int
    y: np.ndarray | None = None       # the fitted returns
    leaves: np.ndarray | None = None  # (samples, trees): each fitted training's leaf per tree

    def predict(self, x: np.ndarray) -> np.ndarray:
        """The predicted mean return at each unit-cube position (rows of `x`)."""
        return self.model.predict(np.atleast_2d(np.asarray(x, dtype=float)))

    def draw(self, x: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
        """`n` surrogate trainings at the position `x`: each a real fitted return from the
        leaf `x` falls in of a tree drawn uniformly."""
        at = self.model.apply(np.asarray(x, dtype=float).reshape(1, -1))[0]
        trees = rng.integers(0, len(at), size=n)
        out = np.empty(n)
        for k, tree in enumerate(trees):
            members = np.flatnonzero(self.leaves[:, tree] == at[tree])
            out[k] = self.y[members[rng.integers(0, len(members))]]
        return out


def fit(x: np.ndarray, y: np.ndarray, group: str = "", target: str = "", seed: int = SEED) -> Surrogate:
    """The surrogate of `y` on positions `x`, from the samples whose `y` is finite;
    ValueError when none is."""
    from sklearn.ensemble import ExtraTreesRegressor

    keep = np.isfinite(y)
    if not keep.any():
        raise ValueError(f"no finite {target or 'return'} to fit")
    model = ExtraTreesRegressor(random_state=seed, **SETTINGS)  # no bootstrap: every tree
    xs, ys = np.asarray(x, dtype=float)[keep], np.asarray(y, dtype=float)[keep]  # holds all
    model.fit(xs, ys)
    return Surrogate(group, target, model, int(keep.sum()), ys, model.apply(xs))
