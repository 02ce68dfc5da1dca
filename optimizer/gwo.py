"""The Grey Wolf Optimizer (Mirjalili, Mirjalili and Lewis 2014; the paper's Eqs. 7-13),
steppable (ask/tell, optimizer/box.py), following the reference MATLAB code ``GWO.m``.

Per iteration t = 0, 1, ..., T-1 (T = ``iterations``), after the pack's positions X
(wolves x dims) have been evaluated (scores s to minimise, s = -fitness when
maximising):

1. Leaders, by the reference rule. Wolves are scanned in order and alpha, beta, delta are
   updated with three independent tests (leader scores start at +inf, positions at zeros,
   and persist across iterations)::

       if s < alpha:                              alpha = s
       if s > alpha and s < beta:                 beta = s
       if s > alpha and s > beta and s < delta:   delta = s

   A new alpha does *not* demote the old alpha to beta; this is the rule the published
   benchmark table was produced with (docs/REPRODUCTION.md). A NaN score never leads.

2. The exploration factor, Eq. 13 (the reference's ``a=2-l*((2)/Max_iter)``, l from 0)::

       a = 2 - t * 2 / T

   It falls linearly from 2 at t = 0 towards 0, reaching 2/T at the last iteration
   (:meth:`GWO.exploration_factor`, :attr:`GWO.a_schedule`). Run against a budget
   instead of an iteration count, the same fall is counted in cost spent:
   ``a = 2 (1 - S / N)``, with S what the iterations before t cost out of the budget N
   (:func:`budget_exploration_factor`, handed to :meth:`GWO.tell` as ``a``).

3. The coefficients, Eqs. 9-10, drawn afresh per leader L, wolf and dimension, with
   r1, r2 ~ U(0, 1)::

       A_L = 2 a r1 - a,    C_L = 2 r2

4. The moves towards each leader, Eqs. 12 and 11 (Eqs. 7-8 with the leader as the prey)::

       D_alpha = |C_1 X_alpha - X|,    x_1 = X_alpha - A_1 D_alpha
       D_beta  = |C_2 X_beta  - X|,    x_2 = X_beta  - A_2 D_beta
       D_delta = |C_3 X_delta - X|,    x_3 = X_delta - A_3 D_delta

5. The new position is their mean, clipped to the box::

       X(t + 1) = clip((x_1 + x_2 + x_3) / 3, lower, upper)

   The reference clips at the top of its loop, before evaluation; clipping right after
   the move gives the same evaluated positions and makes every position handed out by
   ``ask`` lie in the box.

After the last evaluation the pack is not moved again (the reference's final move is
never evaluated, so nothing observable changes). The paper's Eqs. 14-17 (an omega term)
are not a consistent algorithm and are not implemented (docs/REPRODUCTION.md).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from optimizer.box import BoxSearch, SearchResult, decode_array, encode_array

__all__ = ["GWO", "Leader", "budget_exploration_factor", "gwo"]


@dataclass(frozen=True)
class Leader:
    """One pack leader: its position and its fitness (in the user's sign)."""

    position: np.ndarray
    fitness: float


class GWO(BoxSearch):
    """Steppable Grey Wolf Optimizer (reference ``GWO.m`` leader rule).

    ``lower``/``upper``: the box (scalars broadcast); ``wolves``: pack size
    (>= 1; with fewer than 3 the missing leaders stay at +inf / position 0,
    as in the reference); ``iterations``: T; ``seed``: for
    ``np.random.default_rng``; ``maximize``: maximise fitness (else minimise).

    The exploration factor is ``a = 2 - t * 2 / T`` for iteration t = 0..T-1,
    linear from 2 towards 0 (the module docstring gives the whole update).
    """

    _kind = "GWO"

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
        # rows: alpha, beta, delta; scores are minimised internally
        self._leader_scores = np.full(3, np.inf)
        self._leader_positions = np.zeros((3, self.dims))
        self._a_given: float | None = None  # tell(..., a=): this iteration's move only

    def exploration_factor(self, iteration: int | None = None) -> float:
        """``a`` at ``iteration`` (default: the current one): 2 - iteration*2/iterations."""
        t = self._iteration if iteration is None else int(iteration)
        return 2.0 - t * (2.0 / self.iterations)

    @property
    def a(self) -> float:
        """The exploration factor used to move the pack after this iteration."""
        return self.exploration_factor()

    @property
    def a_schedule(self) -> np.ndarray:
        """``a`` for every iteration 0..T-1 (2, 2-2/T, ..., 2/T)."""
        return np.array([self.exploration_factor(t) for t in range(self.iterations)])

    @property
    def leaders(self) -> tuple[Leader, Leader, Leader]:
        """(alpha, beta, delta), fitness in the user's sign (+-inf if unset)."""
        return tuple(
            Leader(self._leader_positions[k].copy(), self._to_fitness(self._leader_scores[k]))
            for k in range(3)
        )

    def _update(self, scores: np.ndarray) -> None:
        sa, sb, sd = (float(v) for v in self._leader_scores)
        lp = self._leader_positions
        X = self._positions
        for i, s in enumerate(scores.tolist()):
            # the three independent ifs of the reference code, in its order
            if s < sa:
                sa = s
                lp[0] = X[i]
            if s > sa and s < sb:
                sb = s
                lp[1] = X[i]
            if s > sa and s > sb and s < sd:
                sd = s
                lp[2] = X[i]
        self._leader_scores[:] = (sa, sb, sd)

    def tell(self, fitness: Any, statuses: list[str] | None = None, a: float | None = None) -> None:
        """Report one fitness per wolf (see BoxSearch.tell). ``a``: the exploration factor
        of the move that follows, in [0, 2], instead of the iteration schedule's
        2 - 2t/T (a budget schedule: :func:`budget_exploration_factor`)."""
        if a is not None:
            try:
                a = float(a)
            except (TypeError, ValueError):
                raise ValueError(f"a must be a number in [0, 2], got {a!r}") from None
            if not 0.0 <= a <= 2.0:
                raise ValueError(f"a must be a number in [0, 2], got {a!r}")
        self._a_given = a
        try:
            super().tell(fitness, statuses)
        finally:
            self._a_given = None

    def _next_positions(self, t: int) -> np.ndarray:
        a = self.exploration_factor(t) if self._a_given is None else self._a_given
        n, d = self.wolves, self.dims
        r = self._rng.random((3, 2, n, d))  # leader x (r1, r2) x wolf x dim
        A = 2.0 * a * r[:, 0] - a
        C = 2.0 * r[:, 1]
        L = self._leader_positions[:, None, :]
        X = self._positions[None, :, :]
        moves = L - A * np.abs(C * L - X)
        return (moves[0] + moves[1] + moves[2]) / 3.0

    def _best_score(self) -> float:
        return float(self._leader_scores[0])

    def _best_pos(self) -> np.ndarray:
        return self._leader_positions[0]

    def _extra_state(self) -> dict[str, Any]:
        return {
            "leader_scores": encode_array(self._leader_scores),
            "leader_positions": encode_array(self._leader_positions),
        }

    def _load_extra(self, state: dict[str, Any]) -> None:
        self._leader_scores = decode_array(state["leader_scores"], (3,), "leader_scores")
        self._leader_positions = decode_array(
            state["leader_positions"], (3, self.dims), "leader_positions"
        )


def budget_exploration_factor(spent: float, budget: float) -> float:
    """Eq. 13 against a budget: a = 2 (1 - spent / budget), where ``spent`` is what the
    iterations before this one cost (env steps, say) out of ``budget`` (> 0). It is 2
    before anything is spent and falls linearly to 0 as the budget runs out (0 past it)."""
    spent, budget = float(spent), float(budget)
    if not (math.isfinite(budget) and budget > 0):
        raise ValueError(f"budget must be a finite number > 0, got {budget!r}")
    if not (math.isfinite(spent) and spent >= 0):
        raise ValueError(f"spent must be a finite number >= 0, got {spent!r}")
    return 2.0 * max(0.0, 1.0 - spent / budget)


def gwo(
    fitness: Callable[[np.ndarray], Any],
    lower: Any,
    upper: Any,
    wolves: int = 20,
    iterations: int = 100,
    seed: int | None = 0,
    maximize: bool = True,
    *,
    callback: Callable[[GWO], Any] | None = None,
) -> SearchResult:
    """Run a whole Grey Wolf search; ``fitness`` maps (wolves x dims) -> (wolves,).

    Built on :class:`GWO` (ask/tell); ``callback(search)`` runs after each
    iteration. Defaults follow the paper's Table 2 (20 wolves, 100 iterations).
    """
    return GWO(lower, upper, wolves, iterations, seed, maximize).run(fitness, callback)
