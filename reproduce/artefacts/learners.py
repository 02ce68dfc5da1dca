"""How often and where a search's wolves learn, read at a budget N: the finished wolves
among its evaluations that fit in N, how many of them reach a fitness, and the range each
dimension of the space spans among those that do. Issue 50's part of tuners.md rests on
these (reproduce.artefacts.tuners): on the paper's own 2DRobot, does random search or TPE
find learners where GWO did, and do they sit in GWO's corner of the space?

A wolf counts as finished when its status is `ok` and its fitness finite: a TPE wolf that
the pruner stopped (status `pruned`) trained only part of its episodes, so its fitness so
far is not counted, and neither is a failed one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from reproduce.artefacts.results import SearchLog


@dataclass
class Learners:
    """One search's finished wolves within a budget, as arrays."""

    log: SearchLog
    rows: list[int]          # finished wolves, in (iteration, wolf) order
    fitness: np.ndarray
    pruned: int              # evaluations within the budget left out as pruned

    @property
    def n(self) -> int:
        return len(self.rows)

    def above(self, threshold: float) -> int:
        """How many finished wolves have a fitness above `threshold`."""
        return int(np.sum(self.fitness > threshold))

    def ranges(self, threshold: float) -> tuple[np.ndarray, np.ndarray] | None:
        """(lowest, highest) value of each dimension among the wolves above `threshold`;
        None if none is."""
        chosen = [i for i, f in zip(self.rows, self.fitness) if f > threshold]
        if not chosen:
            return None
        X = self.log.dim_values(chosen)
        return X.min(axis=0), X.max(axis=0)


def finished_within(log: SearchLog, budget: float | None) -> Learners:
    """The search's finished wolves among its evaluations that fit in `budget` env steps
    (all of them for None)."""
    rows = log.rows_within(budget)
    if rows is None:  # a search that does not record env steps: every row
        rows = log.rows_within(None)
    kept, fitness = log.finished(rows)
    return Learners(log, kept, fitness, log.pruned(rows))
