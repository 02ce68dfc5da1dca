"""CMA-ES over the unit cube as an ask/tell batch search (the `cmaes` package's ``CMA``): the
black-box reference the surrogate study runs beside the project's tuners. It is not a
``reproduce search`` method, and it keeps no state on disk.

Settings, as Optuna's ``CmaEsSampler`` starts them: the mean at the cube's centre, step size
sigma0 = 1/6 of the range, one generation of ``wolves`` candidates per batch (the pack), the
bounds [0, 1] in every coordinate. It maximises: each candidate is told as -fitness, a
non-finite fitness as the worst value told so far (or 0 before any)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from optimizer.box import unit_cube_dims

SIGMA0 = 1.0 / 6.0


class CMAESearch:
    """``iterations`` generations of ``wolves`` candidates in ``[0, 1]^dims``: ``ask()`` the
    current generation (the same positions until told), ``tell(fitness)`` it."""

    def __init__(self, dims: int, wolves: int, iterations: int, seed: int) -> None:
        from cmaes import CMA

        for name, value, least in (("dims", dims, 1), ("wolves", wolves, 2), ("iterations", iterations, 1)):
            if int(value) < least:
                raise ValueError(f"{name} must be >= {least}, got {value}")
        self.dims, self.wolves, self.iterations = int(dims), int(wolves), int(iterations)
        self._cma = CMA(mean=np.full(self.dims, 0.5), sigma=SIGMA0, seed=int(seed),
                        bounds=np.tile([0.0, 1.0], (self.dims, 1)), population_size=self.wolves)
        self._iteration = 0
        self._batch: np.ndarray | None = None
        self._worst = 0.0

    @classmethod
    def new(cls, lower, upper, wolves: int, iterations: int, seed: int) -> CMAESearch:
        """A search of the unit cube (`lower` all 0, `upper` all 1) that maximises the fitness."""
        return cls(unit_cube_dims(lower, upper, "CMA-ES"), wolves, iterations, seed)

    @property
    def iteration(self) -> int:
        return self._iteration

    @property
    def done(self) -> bool:
        return self._iteration >= self.iterations

    def ask(self) -> np.ndarray:
        """The current generation's positions (wolves x dims)."""
        if self.done:
            raise ValueError("the search is done: every generation has been told")
        if self._batch is None:
            self._batch = np.array([self._cma.ask() for _ in range(self.wolves)])
        return self._batch.copy()

    def tell(self, fitness: Any, statuses: list[str] | None = None) -> None:
        """Tell the current generation's fitness (to maximise), in ask order."""
        if self._batch is None:
            raise ValueError("tell() before ask()")
        values = [float(f) for f in np.asarray(fitness, dtype=float).reshape(-1)]
        if len(values) != self.wolves:
            raise ValueError(f"tell() needs {self.wolves} fitness values, got {len(values)}")
        finite = [-v for v in values if math.isfinite(v)]
        self._worst = max([self._worst, *finite])
        self._cma.tell([(x, -v if math.isfinite(v) else self._worst) for x, v in zip(self._batch, values)])
        self._batch = None
        self._iteration += 1
