"""The ask/tell search over a box that GWO (optimizer/gwo.py) and random search
(optimizer/random_search.py) share: argument checks, the ask/tell/run loop, the history
and result, and an exact JSON save/restore, so that a long search can be stopped and
resumed bit-for-bit.

One iteration t = 0, 1, ..., T-1 (T = ``iterations``):

1. :meth:`BoxSearch.ask` hands out the pack's positions X (wolves x dims), all inside the
   box [lower, upper]; the initial ones are uniform in the box.
2. The caller evaluates every wolf and hands the fitness back with :meth:`BoxSearch.tell`.
   Internally the search minimises a score s = -fitness when ``maximize`` is true,
   s = fitness otherwise.
3. The subclass updates its best-so-far from the scores (``_update``) and, unless this was
   the last iteration, proposes the next positions (``_next_positions``), which are
   clipped to the box.

It knows nothing about DDPG or hyperparameters; ``optimizer.space`` maps the unit cube to
those.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

STATE_VERSION = 1
_BIT_GENERATORS = ("PCG64", "PCG64DXSM", "MT19937", "Philox", "SFC64")


@dataclass
class History:
    """Every evaluated position and fitness, in evaluation order.

    ``positions`` has shape (iterations, wolves, dims) and ``fitness`` shape
    (iterations, wolves); fitness is in the user's sign (not negated).
    """

    positions: np.ndarray
    fitness: np.ndarray


@dataclass
class SearchResult:
    """Outcome of a (possibly partial) search.

    ``best_fitness`` is the best fitness ever evaluated (the maximum when
    ``maximize``) and ``best_position`` where it was found;
    ``best_per_iteration[t]`` is the best-so-far after iteration t.
    """

    best_position: np.ndarray
    best_fitness: float
    best_per_iteration: np.ndarray
    history: History
    maximize: bool
    method: str
    seed: int | None

    @property
    def evaluations(self) -> int:
        """Number of fitness evaluations the search made."""
        return int(self.history.fitness.size)


def _as_count(value: Any, name: str) -> int:
    if isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    try:
        n = operator.index(value)
    except TypeError:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}") from None
    if n < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {n}")
    return int(n)


def _as_seed(seed: Any) -> int | None:
    if seed is None:
        return None
    if isinstance(seed, (bool, np.bool_)):
        raise ValueError(f"seed must be a non-negative integer or None, got {seed!r}")
    try:
        s = operator.index(seed)
    except TypeError:
        raise ValueError(
            f"seed must be a non-negative integer or None, got {seed!r}"
        ) from None
    if s < 0:
        raise ValueError(f"seed must be a non-negative integer or None, got {s}")
    return int(s)


def unit_cube_dims(lower: Any, upper: Any, method: str) -> int:
    """The dimension count of a box that must be the unit cube (`lower` all 0, `upper` all
    1); ValueError naming `method` for any other box."""
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    if lower.shape != upper.shape or np.any(lower != 0.0) or np.any(upper != 1.0):
        raise ValueError(f"{method} searches the unit cube: lower must be all 0 and upper all 1")
    return int(lower.size)


def _as_bounds(lower: Any, upper: Any) -> tuple[np.ndarray, np.ndarray]:
    try:
        lo = np.asarray(lower, dtype=float)
        hi = np.asarray(upper, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(
            "lower and upper must be numbers or 1-D sequences of numbers"
        ) from None
    if lo.ndim > 1 or hi.ndim > 1:
        raise ValueError(
            f"lower and upper must be 1-D, got shapes {lo.shape} and {hi.shape}"
        )
    if lo.ndim == 0 and hi.ndim == 0:
        lo, hi = lo.reshape(1), hi.reshape(1)
    elif lo.ndim == 0:
        lo = np.full(hi.shape, float(lo))
    elif hi.ndim == 0:
        hi = np.full(lo.shape, float(hi))
    if lo.shape != hi.shape:
        raise ValueError(
            f"lower has {lo.size} dimensions but upper has {hi.size}"
        )
    if lo.size == 0:
        raise ValueError("the box needs at least one dimension (lower is empty)")
    if not (np.isfinite(lo).all() and np.isfinite(hi).all()):
        raise ValueError("lower and upper must be finite")
    bad = np.flatnonzero(~(lo < hi))
    if bad.size:
        i = int(bad[0])
        raise ValueError(
            f"lower must be < upper in every dimension; dimension {i} has "
            f"lower={lo[i]!r} >= upper={hi[i]!r}"
        )
    return lo.copy(), hi.copy()


def _nonfinite_to_str(x: Any) -> Any:
    if isinstance(x, list):
        return [_nonfinite_to_str(v) for v in x]
    if math.isfinite(x):
        return x
    if math.isnan(x):
        return "nan"
    return "inf" if x > 0 else "-inf"


def encode_array(values: Any) -> Any:
    """Array -> nested lists of floats; inf/nan become the strings 'inf', '-inf', 'nan'.

    Finite floats go through ``float.__repr__`` in ``json.dumps``, which
    round-trips exactly, so a decoded array is bit-identical (NaN payloads
    aside).
    """
    arr = np.asarray(values, dtype=float)
    out = arr.tolist()
    if np.isfinite(arr).all():
        return out
    return _nonfinite_to_str(out)


def decode_array(obj: Any, shape: tuple[int, ...], what: str) -> np.ndarray:
    try:
        arr = np.array(obj, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"state: {what} is not an array of numbers") from None
    if arr.size == 0 and int(np.prod(shape)) == 0:
        return arr.reshape(shape)
    if arr.shape != shape:
        raise ValueError(f"state: {what} has shape {arr.shape}, expected {shape}")
    return arr


def _rng_from_state(st: Any) -> np.random.Generator:
    if not isinstance(st, dict) or st.get("bit_generator") not in _BIT_GENERATORS:
        raise ValueError("state: 'rng' is not a NumPy bit_generator state")
    bg = getattr(np.random, st["bit_generator"])()
    try:
        bg.state = st
    except (TypeError, ValueError, KeyError) as exc:
        raise ValueError(f"state: bad 'rng' state ({exc})") from None
    return np.random.Generator(bg)


class BoxSearch:
    """Ask/tell bookkeeping common to GWO and RandomSearch; a subclass supplies the
    update of its best-so-far, its next positions and its extra state (the hooks at the end)."""

    _kind = "base"

    def __init__(
        self,
        lower: Any,
        upper: Any,
        wolves: int = 20,
        iterations: int = 100,
        seed: int | None = 0,
        maximize: bool = True,
    ) -> None:
        self.lower, self.upper = _as_bounds(lower, upper)
        self.wolves = _as_count(wolves, "wolves")
        self.iterations = _as_count(iterations, "iterations")
        self.seed = _as_seed(seed)
        if not isinstance(maximize, (bool, np.bool_)):
            raise ValueError(f"maximize must be True or False, got {maximize!r}")
        self.maximize = bool(maximize)
        self._rng = np.random.default_rng(self.seed)
        self._iteration = 0
        self._asked = False
        self._hist_positions: list[np.ndarray] = []
        self._hist_fitness: list[np.ndarray] = []
        self._hist_best: list[float] = []  # best-so-far *score* after each iteration
        self._positions = self._uniform()

    # -- public read-only state ------------------------------------------

    @property
    def dims(self) -> int:
        """Number of dimensions of the box."""
        return int(self.lower.size)

    @property
    def iteration(self) -> int:
        """Index of the current iteration = number of iterations completed."""
        return self._iteration

    @property
    def done(self) -> bool:
        """True once all ``iterations`` have been evaluated."""
        return self._iteration >= self.iterations

    @property
    def best_fitness(self) -> float:
        """Best fitness seen so far (user's sign); -inf/+inf before any."""
        return self._to_fitness(self._best_score())

    @property
    def best_position(self) -> np.ndarray:
        """Position of the best fitness seen so far."""
        return self._best_pos().copy()

    # -- the optimizer interface the search driver uses (TPESearch has the same) ----------

    #: Files the optimizer keeps beside its state in a search directory (none), whether it
    #: prunes wolves while they train (no), and whether ask() changes its state (no: a box
    #: search draws an iteration's positions when it is told the previous one).
    FILES: tuple[str, ...] = ()
    PRUNES = False
    ASK_CHANGES_STATE = False

    @classmethod
    def new(cls, lower, upper, wolves: int, iterations: int, seed: int):
        """A search over the box [lower, upper] that maximises the fitness."""
        return cls(lower, upper, wolves=wolves, iterations=iterations, seed=seed, maximize=True)

    def open(self, directory, create: bool) -> list[str]:
        """Attach the optimizer's files in `directory` (a box search keeps none); returns notes,
        one line each, on anything repaired."""
        return []

    @property
    def batch_drawn(self) -> bool:
        """Whether the current iteration's positions exist: always, for a box search."""
        return not self.done

    def pending_positions(self) -> np.ndarray:
        """The current iteration's positions, without asking (for cost estimates)."""
        return self._positions.copy()

    def pruning(self) -> dict | None:
        """What the current batch's wolves are judged against while they train: None, a box
        search prunes nothing."""
        return None

    def report(self, wolf: int, values: list[float]) -> None:
        """A wolf's intermediate values; a box search has no use for them."""

    # -- ask / tell -------------------------------------------------------

    def ask(self) -> np.ndarray:
        """Positions (wolves x dims, inside the box) to evaluate this iteration.

        Asking again before :meth:`tell` returns the same positions.
        """
        if self.done:
            raise ValueError(
                f"ask() after the search is done ({self.iterations} iterations "
                "completed)"
            )
        self._asked = True
        return self._positions.copy()

    def tell(self, fitness: Any, statuses: list[str] | None = None) -> None:
        """Report one fitness per wolf for the positions from :meth:`ask` (`statuses`, each
        wolf's outcome, is part of the interface; a box search reads the fitness alone).

        Updates the best-so-far (and GWO's leaders), records history and,
        unless this was the last iteration, moves to the next positions.
        A rejected call leaves the search unchanged.
        """
        if self.done:
            raise ValueError(
                f"tell() after the search is done ({self.iterations} iterations "
                "completed)"
            )
        if not self._asked:
            raise ValueError(
                "tell() without a matching ask(): call ask() first "
                "(tell() may only be called once per iteration)"
            )
        f = self._check_fitness(fitness)
        scores = -f if self.maximize else f.copy()
        t = self._iteration
        self._hist_positions.append(self._positions.copy())
        self._hist_fitness.append(f)
        self._update(scores)
        self._hist_best.append(self._best_score())
        if t + 1 < self.iterations:
            moved = self._next_positions(t)
            self._positions = np.clip(moved, self.lower, self.upper)
        self._iteration = t + 1
        self._asked = False

    def run(
        self,
        fitness: Callable[[np.ndarray], Any],
        callback: Callable[[BoxSearch], Any] | None = None,
    ) -> SearchResult:
        """Ask/evaluate/tell until done (also resumes a restored search).

        ``fitness`` takes the whole population (wolves x dims) and returns
        one value per wolf; ``callback(search)`` runs after every tell (e.g.
        to checkpoint ``search.state_dict()``).
        """
        if not callable(fitness):
            raise ValueError(f"fitness must be callable, got {type(fitness).__name__}")
        while not self.done:
            self.tell(fitness(self.ask()))
            if callback is not None:
                callback(self)
        return self.result()

    def result(self) -> SearchResult:
        """The search's outcome so far (complete once :attr:`done`)."""
        n, d = self.wolves, self.dims
        if self._hist_positions:
            pos = np.stack(self._hist_positions)
            fit = np.stack(self._hist_fitness)
        else:
            pos = np.empty((0, n, d))
            fit = np.empty((0, n))
        best = self._to_fitness(np.array(self._hist_best, dtype=float))
        return SearchResult(
            best_position=self.best_position,
            best_fitness=self.best_fitness,
            best_per_iteration=best,
            history=History(positions=pos, fitness=fit),
            maximize=self.maximize,
            method=self._kind,
            seed=self.seed,
        )

    # -- save / restore -----------------------------------------------------

    def state_dict(self) -> dict[str, Any]:
        """Full state as plain JSON data (dicts, lists, floats, ints, str, bool).

        Non-finite floats are stored as the strings 'inf', '-inf', 'nan', so
        ``json.dumps(state, allow_nan=False)`` works. ``from_state`` of it
        continues bit-for-bit like the uninterrupted search.
        """
        res = self.result()
        state: dict[str, Any] = {
            "kind": self._kind,
            "version": STATE_VERSION,
            "lower": encode_array(self.lower),
            "upper": encode_array(self.upper),
            "wolves": self.wolves,
            "iterations": self.iterations,
            "seed": self.seed,
            "maximize": self.maximize,
            "iteration": self._iteration,
            "asked": self._asked,
            "rng": self._rng.bit_generator.state,
            "positions": encode_array(self._positions),
            "history": {
                "positions": encode_array(res.history.positions),
                "fitness": encode_array(res.history.fitness),
                "best_score": encode_array(self._hist_best),
            },
        }
        state.update(self._extra_state())
        return state

    @classmethod
    def from_state(cls, state: dict[str, Any]):
        """Rebuild a search from :meth:`state_dict` output (after a JSON round trip)."""
        if not isinstance(state, dict):
            raise ValueError("state must be a dict produced by state_dict()")
        if state.get("kind") != cls._kind:
            raise ValueError(
                f"state is for {state.get('kind')!r}, not {cls._kind!r}"
            )
        if state.get("version") != STATE_VERSION:
            raise ValueError(
                f"state version {state.get('version')!r} is not supported "
                f"(expected {STATE_VERSION})"
            )
        try:
            obj = cls(
                decode_array(state["lower"], (len(state["lower"]),), "lower"),
                decode_array(state["upper"], (len(state["upper"]),), "upper"),
                wolves=state["wolves"],
                iterations=state["iterations"],
                seed=state["seed"],
                maximize=state["maximize"],
            )
            n, d, k = obj.wolves, obj.dims, state["iteration"]
            if (
                isinstance(k, bool)
                or not isinstance(k, int)
                or not 0 <= k <= obj.iterations
            ):
                raise ValueError(
                    f"state: iteration must be an integer in 0..{obj.iterations}, "
                    f"got {k!r}"
                )
            obj._iteration = k
            obj._asked = bool(state["asked"])
            obj._rng = _rng_from_state(state["rng"])
            obj._positions = decode_array(state["positions"], (n, d), "positions")
            hist = state["history"]
            pos = decode_array(hist["positions"], (k, n, d), "history positions")
            fit = decode_array(hist["fitness"], (k, n), "history fitness")
            obj._hist_positions = [p.copy() for p in pos]
            obj._hist_fitness = [f.copy() for f in fit]
            obj._hist_best = decode_array(hist["best_score"], (k,), "history best").tolist()
            obj._load_extra(state)
        except KeyError as exc:
            raise ValueError(f"state is missing the field {exc.args[0]!r}") from None
        return obj

    # -- helpers ---------------------------------------------------------

    def _uniform(self) -> np.ndarray:
        u = self._rng.random((self.wolves, self.dims))
        return np.clip(self.lower + u * (self.upper - self.lower), self.lower, self.upper)

    def _check_fitness(self, fitness: Any) -> np.ndarray:
        try:
            f = np.array(fitness, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(
                f"fitness must be numbers, one per wolf; got {type(fitness).__name__}"
            ) from None
        if f.shape != (self.wolves,):
            raise ValueError(
                f"fitness must give one value per wolf, shape ({self.wolves},); "
                f"got shape {f.shape}"
            )
        return f

    def _to_fitness(self, score: Any) -> Any:
        if isinstance(score, np.ndarray):
            return -score if self.maximize else score.copy()
        return float(-score if self.maximize else score)

    # subclass hooks
    def _update(self, scores: np.ndarray) -> None:  # pragma: no cover
        raise NotImplementedError

    def _next_positions(self, t: int) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def _best_score(self) -> float:  # pragma: no cover
        raise NotImplementedError

    def _best_pos(self) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def _extra_state(self) -> dict[str, Any]:  # pragma: no cover
        raise NotImplementedError

    def _load_extra(self, state: dict[str, Any]) -> None:  # pragma: no cover
        raise NotImplementedError
