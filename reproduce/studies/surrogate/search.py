"""A tuner search on the surrogate: the project's own optimizers (GWO, random search, TPE;
CMA-ES as the black-box reference), asked and told as ``reproduce search`` asks and tells
them, with each wolf's training replaced by surrogate draws.

One search (:func:`run_search`), for an :class:`Arm` (method, fitness, schedule, trainings
per wolf, cube reflection) on a :class:`Task` (the space, the group's surrogates, the budget,
the pack), with a search seed:

* each iteration, the optimizer's pack of positions u is reflected where the arm says
  (coordinate i read as 1 - u_i: ``all`` of them, or a ``random`` half drawn from the seed;
  the decoder is unchanged), decoded to configs (``SearchSpace.decode``) and encoded back, the
  canonical position the surrogate was fitted on;
* a wolf's K trainings (``--fitness-seeds K``) are K draws of each surrogate
  (:meth:`Surrogate.draws`: a training return, and an evaluation return where the group
  records one); its returns are their means, its fitness the mean of the arm's one;
* its env steps are K x episodes x time_steps of its config: what a training takes on
  2DRobot, and an upper bound on MountainCar, whose episodes end at the goal (its uncapped
  tuner searches spent 96-100% of it);
* the budget ends the search as ``--budget-env-steps`` does (before the first iteration
  whose predecessors spent N; ``reproduce.search.budget``), and GWO's exploration factor
  follows the arm's schedule through the same function the driver calls;
* TPE runs without pruning: the surrogate has no learning curves to prune on, so its TPE
  trains every trial to the end (fewer trials within N than the real, pruned one).

The search's config is its best wolf by fitness (the first in (iteration, wolf) order on a
tie), or by evaluation return for a selection that asks for it. Surrogate draws use their
own random stream, seeded from the search seed, apart from the optimizer's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from reproduce.search.budget import budget_reached, exploration_factor

METHODS = ("gwo", "random", "tpe", "cmaes")
REFLECTIONS = (None, "all", "random")
#: iterations for a method its budget always ends first (random search, TPE, CMA-ES)
BOUND = 1000
_DRAW_STREAM = 1  # the surrogate trainings' random stream: default_rng([seed, 1])
_REFLECT_STREAM = 2  # a random reflection's coordinates: default_rng([seed, 2])


@dataclass(frozen=True)
class Arm:
    """One kind of surrogate search."""

    method: str                 # METHODS
    fitness: str = "train"      # "train" or "eval"
    schedule: str | None = None  # GWO's "budget" schedule; None: the paper's iterations schedule
    fitness_seeds: int = 1      # trainings per wolf
    iterations: int = BOUND     # GWO's T under the iterations schedule; a bound otherwise
    reflect: str | None = None  # REFLECTIONS

    def __post_init__(self):
        if self.method not in METHODS:
            raise ValueError(f"unknown surrogate search method {self.method!r}; valid: {', '.join(METHODS)}")
        if self.reflect not in REFLECTIONS:
            raise ValueError(f"unknown reflection {self.reflect!r}; valid: all, random")

    @property
    def kind(self) -> str:
        """gwo, gwo-budget-eval, random-eval-x3, cmaes, gwo-reflected, gwo-reflected-random, ..."""
        name = (self.method + ("-budget" if self.schedule == "budget" else "")
                + ("-eval" if self.fitness == "eval" else "")
                + (f"-x{self.fitness_seeds}" if self.fitness_seeds > 1 else ""))
        return name + {None: "", "all": "-reflected", "random": "-reflected-random"}[self.reflect]


@dataclass(frozen=True)
class Task:
    """What every search of a comparison shares: the space, the surrogates by return
    ("train", and "eval" where the group records it), the budget N in env steps and the
    pack (wolves per iteration)."""

    space: object
    surrogates: dict
    budget: int
    wolves: int


@dataclass
class Wolves:
    """One surrogate search's wolves, in (iteration, wolf) order: each one's canonical
    position (n, dims), returns (means over its trainings), env steps and iteration."""

    x: np.ndarray
    train: np.ndarray
    eval: np.ndarray
    env_steps: np.ndarray
    iteration: np.ndarray

    def returns(self, target: str) -> np.ndarray:
        """The wolves' training returns ("train") or evaluation returns ("eval")."""
        return self.train if target == "train" else self.eval

    def best(self, by: np.ndarray) -> int:
        """The index of the first wolf with the highest finite `by`."""
        values = np.where(np.isfinite(by), by, -np.inf)
        return int(np.argmax(values))


def make_optimizer(arm: Arm, dims: int, wolves: int, seed: int):
    """The arm's optimizer, new, over the unit cube (TPE's study in memory)."""
    lower, upper = np.zeros(dims), np.ones(dims)
    if arm.method == "cmaes":
        from optimizer.cma import CMAESearch

        return CMAESearch.new(lower, upper, wolves, arm.iterations, seed)
    from reproduce.search.searchdir import optimizer_class

    opt = optimizer_class(arm.method).new(lower, upper, wolves, arm.iterations, seed)
    if arm.method == "tpe":
        opt.open(None, create=True)
    return opt


def reflection(arm: Arm, dims: int, seed: int) -> np.ndarray:
    """Which coordinates the arm reads as 1 - u (bool, dims)."""
    if arm.reflect == "all":
        return np.ones(dims, dtype=bool)
    if arm.reflect == "random":
        return np.random.default_rng([seed, _REFLECT_STREAM]).integers(0, 2, size=dims).astype(bool)
    return np.zeros(dims, dtype=bool)


def _pack(task: Task, arm: Arm, u: np.ndarray, flip: np.ndarray, rng) -> tuple:
    configs = task.space.decode_population(np.where(flip, 1.0 - u, u))
    x = np.array([task.space.encode(c, clip=True) for c in configs])
    k = arm.fitness_seeds
    steps = np.array([k * c["episodes"] * c["time_steps"] for c in configs], dtype=float)
    train = task.surrogates["train"].draws(x, k, rng).mean(axis=1)
    ev = task.surrogates.get("eval")
    evals = ev.draws(x, k, rng).mean(axis=1) if ev is not None else np.full(len(x), np.nan)
    return x, train, evals, steps


def run_search(arm: Arm, task: Task, seed: int) -> Wolves:
    """One surrogate search of `arm` on `task` with search seed `seed` (see the module)."""
    if arm.fitness == "eval" and task.surrogates.get("eval") is None:
        raise ValueError("an eval-fitness search needs an evaluation-return surrogate")
    dims = task.space.dims
    opt = make_optimizer(arm, dims, task.wolves, seed)
    flip = reflection(arm, dims, seed)
    rng = np.random.default_rng([seed, _DRAW_STREAM])
    settings = {"schedule": arm.schedule, "budget_env_steps": task.budget}
    rows: dict = {}
    out: list[tuple] = []
    while not opt.done and not budget_reached(settings, rows, opt.iteration):
        t = opt.iteration
        x, train, evals, steps = _pack(task, arm, opt.ask(), flip, rng)
        for w, s in enumerate(steps):
            rows[(t, w)] = {"env_steps": s}
        fitness = train if arm.fitness == "train" else evals
        statuses = ["ok"] * len(fitness)
        if arm.method == "gwo":
            opt.tell(fitness, statuses, a=exploration_factor(opt, settings, rows, t))
        else:
            opt.tell(fitness, statuses)
        out.append((x, train, evals, steps, np.full(len(steps), t)))
    return Wolves(*(np.concatenate(parts) for parts in zip(*out)))


def chosen(wolves: Wolves, arm: Arm, select: str | None = None) -> int:
    """The index of the search's config: its best wolf by the arm's fitness, or by
    evaluation return (`select` "eval")."""
    return wolves.best(wolves.returns("eval" if select == "eval" else arm.fitness))
