"""Uniform random search over a box: the baseline tuner, with GWO's interface (ask/tell,
optimizer/box.py). Every iteration draws ``wolves`` new points uniformly in the box, so
with the same seed and box its first iteration evaluates exactly GWO's initial pack."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from optimizer.box import BoxSearch, SearchResult, decode_array, encode_array

__all__ = ["RandomSearch", "random_search"]


class RandomSearch(BoxSearch):
    """Baseline: every iteration samples ``wolves`` points uniformly in the box.

    Same interface as :class:`GWO`. With the same seed and box, its first
    iteration evaluates exactly GWO's initial pack. Tracks the best so far
    (the first of equal bests wins; NaN never counts).
    """

    _kind = "RandomSearch"

    def __init__(
        self,
        lower: Any,
        upper: Any,
        wolves: int = 20,
        iterations: int = 100,
        seed: int | None = 0,
        maximize: bool = True,
    ) -> None:
        super().__init__(lower, upper, wolves, iterations, seed, maximize)
        self._score = math.inf
        self._pos = np.zeros(self.dims)

    def _update(self, scores: np.ndarray) -> None:
        s = np.where(np.isnan(scores), np.inf, scores)
        i = int(np.argmin(s))
        if s[i] < self._score:
            self._score = float(s[i])
            self._pos = self._positions[i].copy()

    def _next_positions(self, t: int) -> np.ndarray:
        return self._uniform()

    def _best_score(self) -> float:
        return self._score

    def _best_pos(self) -> np.ndarray:
        return self._pos

    def _extra_state(self) -> dict[str, Any]:
        return {"best_score": encode_array(self._score), "best_position": encode_array(self._pos)}

    def _load_extra(self, state: dict[str, Any]) -> None:
        self._score = float(decode_array(state["best_score"], (), "best_score"))
        self._pos = decode_array(state["best_position"], (self.dims,), "best_position")


def random_search(
    fitness: Callable[[np.ndarray], Any],
    lower: Any,
    upper: Any,
    wolves: int = 20,
    iterations: int = 100,
    seed: int | None = 0,
    maximize: bool = True,
    *,
    callback: Callable[[RandomSearch], Any] | None = None,
) -> SearchResult:
    """Run the uniform random-search baseline with the same budget as :func:`gwo`."""
    return RandomSearch(lower, upper, wolves, iterations, seed, maximize).run(
        fitness, callback
    )
