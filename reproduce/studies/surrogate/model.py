"""The surrogate model: a seeded tree ensemble (scikit-learn's ExtraTreesRegressor) from a
wolf's unit-cube position to one of its returns. Tree ensembles are the usual model of
surrogate HPO benchmarks (Eggensperger et al., AAAI 2015): they fit the landscape's steps
and plateaus (a DDPG config learns or it does not) without a kernel to choose. With one
thread and a fixed seed, a fit is a function of its samples alone."""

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

    def predict(self, x: np.ndarray) -> np.ndarray:
        """The predicted mean return at each unit-cube position (rows of `x`)."""
        return self.model.predict(np.atleast_2d(np.asarray(x, dtype=float)))


def fit(x: np.ndarray, y: np.ndarray, group: str = "", target: str = "", seed: int = SEED) -> Surrogate:
    """The surrogate of `y` on positions `x`, from the samples whose `y` is finite;
    ValueError when none is."""
    from sklearn.ensemble import ExtraTreesRegressor

    keep = np.isfinite(y)
    if not keep.any():
        raise ValueError(f"no finite {target or 'return'} to fit")
    model = ExtraTreesRegressor(random_state=seed, **SETTINGS)
    model.fit(np.asarray(x, dtype=float)[keep], np.asarray(y, dtype=float)[keep])
    return Surrogate(group, target, model, int(keep.sum()))
