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

from dataclasses import dataclass, field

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
    _forest: object = field(default=None, repr=False, compare=False)  # built on the first draw

    def predict(self, x: np.ndarray) -> np.ndarray:
        """The predicted mean return at each unit-cube position (rows of `x`)."""
        return self.model.predict(np.atleast_2d(np.asarray(x, dtype=float)))

    def draw(self, x: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
        """`n` surrogate trainings at the position `x`: each a real fitted return from the
        leaf `x` falls in of a tree drawn uniformly."""
        return self.draws(np.asarray(x, dtype=float).reshape(1, -1), n, rng)[0]

    def draws(self, x: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
        """(rows of `x`, n) surrogate trainings: for each position and draw, a tree drawn
        uniformly, the leaf the position falls in, and one of the fitted trainings in that
        leaf drawn uniformly. The leaves are found by :class:`_Forest` (the same as the
        model's ``apply``), for all positions and trees in one pass."""
        if self._forest is None:
            self._forest = _Forest(self.model, self.leaves)
        return self.y[self._forest.members(np.atleast_2d(np.asarray(x, dtype=float)), n, rng)]


class _Forest:
    """A fitted scikit-learn forest's trees stacked into flat arrays, for the leaves of many
    positions at once, and the fitted samples of each leaf in one sorted index.

    A position goes left at a node when its coordinate, as float32, is at most the node's
    threshold: scikit-learn's rule for its trees, so the leaves are the ones
    ``model.apply`` gives."""

    def __init__(self, model, leaves: np.ndarray) -> None:
        trees = [e.tree_ for e in model.estimators_]
        counts = np.array([t.node_count for t in trees])
        self.offsets = np.concatenate([[0], np.cumsum(counts)[:-1]])
        self.feature = np.concatenate([t.feature for t in trees])
        self.threshold = np.concatenate([t.threshold for t in trees])

        def child(side):
            return np.concatenate([np.where(c >= 0, c + o, -1) for c, o in
                                   zip((getattr(t, side) for t in trees), self.offsets)])

        self.left, self.right = child("children_left"), child("children_right")
        self.trees = len(trees)
        keys = (np.asarray(leaves) + self.offsets[None, :]).ravel()  # (sample, tree) -> node
        self.order = np.argsort(keys, kind="stable")
        self.sorted = keys[self.order]

    def nodes(self, x: np.ndarray) -> np.ndarray:
        """(rows, trees): the flat index of the leaf each position reaches in each tree."""
        xs = np.asarray(x, dtype=np.float32).astype(np.float64)
        rows = np.arange(len(xs))[:, None]
        node = np.broadcast_to(self.offsets, (len(xs), self.trees)).copy()
        while True:
            inner = self.left[node] >= 0
            if not inner.any():
                return node
            feature = np.where(inner, self.feature[node], 0)
            left = xs[rows, feature] <= self.threshold[node]
            node = np.where(inner, np.where(left, self.left[node], self.right[node]), node)

    def members(self, x: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
        """(rows, n) indices of fitted samples: per draw a uniform tree, then a uniform
        sample of the leaf the position reaches in it."""
        nodes = self.nodes(x)
        tree = rng.integers(0, self.trees, size=(len(nodes), n))
        node = np.take_along_axis(nodes, tree, axis=1)
        lo = np.searchsorted(self.sorted, node, side="left")
        hi = np.searchsorted(self.sorted, node, side="right")
        pick = lo + np.floor(rng.random(node.shape) * (hi - lo)).astype(int)
        return self.order[pick] // self.trees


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
