"""The tuner benchmark's plan, as data: which searches compare GWO with random search and
TPE, with which settings, and where they and their held-out runs are stored (SPEC section
7, 2026-12-18; docs/REPRODUCTION.md, "Which tuner").

Every method tunes the same space (optimizer/space.toml) for the same env-step budget
(`--budget-env-steps`), with batches (GWO: packs) of the same size, from 3 search seeds;
each search's best config is then trained again with seeds no search used (100-104) and
evaluated with the protocol. This module only describes: `reproduce.benchmark` makes the
searches and their held-out runs, `reproduce.artefacts.tuners` reads them.

Layout, under a results root:

    search/<env>/tuners/<method>-s<seed>/            one search (search.json, wolves.csv, ...)
    runs/<env>/tuners/<method>-s<seed>/seed<k>/      its best config, training seed k
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

TUNERS_DIR = "tuners"
BEST_AT_BUDGET = "best-at-budget.toml"  # beside each search: the config its held-out runs train
METHODS = ("gwo", "random", "tpe")
# The envs and the options every wolf of their searches trains with: 2DRobot with the
# scaled observation, the deviation under which it learns (with the paper's observation
# nothing learns at this budget; docs/REPRODUCTION.md, "2DRobot: what blocks learning").
ENV_SETS = {"MountainCarContinuous-v0": (), "RobotArm-v0": ("env_options.scale_obs=true",)}


@dataclass(frozen=True)
class TunerPlan:
    envs: tuple[str, ...]
    methods: tuple[str, ...]
    search_seeds: tuple[int, ...]
    held_out_seeds: tuple[int, ...]
    budget_env_steps: int
    wolves: int
    # --iterations per (method, env). GWO's schedule (a from 2 to 0) runs over it, so it is
    # the count at which `reproduce search --estimate` expects the budget to be reached;
    # random search and TPE get a bound their budget always reaches first.
    iterations: dict
    max_episodes: int | None = None   # uncapped in the benchmark
    max_time_steps: int | None = None
    engine: str | None = None         # None: the search's default (graph where a twin exists)
    # (method, GWO schedule or None, fitness) of each search kind; None: every method of
    # `methods` as the first round ran it (the iterations schedule, the training's fitness)
    variants: tuple | None = None
    # the verdicts: (kind, kind it is compared with), on held-out evaluation
    comparisons: tuple = (("gwo", "random"), ("gwo", "tpe"))

    def kinds(self) -> tuple:
        return self.variants or tuple((m, None, "train") for m in self.methods)

    def kind_names(self) -> list[str]:
        """Each search kind's name (TunerSearch.kind): gwo, gwo-budget-eval, ..."""
        return [kind_name(*kind) for kind in self.kinds()]


def kind_name(method: str, schedule: str | None, fitness: str) -> str:
    """gwo, gwo-budget, gwo-budget-eval, random-eval, ...: a method and what it ran with."""
    return method + ("-budget" if schedule == "budget" else "") + ("-eval" if fitness == "eval" else "")


_BOUND = 1000  # random / TPE: the budget stops them long before (about 10-20 batches)
FULL = TunerPlan(
    envs=tuple(ENV_SETS), methods=METHODS, search_seeds=(0, 1, 2),
    held_out_seeds=tuple(range(100, 105)), budget_env_steps=20_000_000, wolves=10,
    # `reproduce search --env E --method gwo --wolves 10 --iterations 100 --budget-env-steps
    # 20000000 [--set env_options.scale_obs=true] --workers 1 --estimate 4` (docs/REPRODUCTION.md)
    iterations={("gwo", "MountainCarContinuous-v0"): 13, ("gwo", "RobotArm-v0"): 13,
                **{(m, e): _BOUND for m in ("random", "tpe") for e in ENV_SETS}})
# The second round, on MountainCar only (issue 49): GWO on the budget schedule (a = 2(1 -
# S/N), ended by the budget, so its --iterations is only a bound), and every method tuned
# for the evaluation's return (--fitness eval) instead of the training's. Same space, pack,
# budget, seeds and held-out seeds as the first round.
ROUND2 = TunerPlan(
    envs=("MountainCarContinuous-v0",), methods=METHODS, search_seeds=(0, 1, 2),
    held_out_seeds=tuple(range(100, 105)), budget_env_steps=20_000_000, wolves=10,
    iterations={(m, "MountainCarContinuous-v0"): _BOUND for m in METHODS},
    variants=(("gwo", "budget", "train"), ("gwo", "budget", "eval"), ("random", None, "eval"),
              ("tpe", None, "eval")),
    # under eval fitness, each method against the others; the schedule (budget against the
    # first round's iterations, train fitness); the fitness (eval against train, per method)
    comparisons=(("gwo-budget-eval", "random-eval"), ("gwo-budget-eval", "tpe-eval"),
                 ("tpe-eval", "random-eval"), ("gwo-budget", "gwo"),
                 ("gwo-budget-eval", "gwo-budget"), ("random-eval", "random"), ("tpe-eval", "tpe")))
# A scratch-directory version: the same searches on a tiny budget (tests, `rerun --quick`).
QUICK = TunerPlan(
    envs=tuple(ENV_SETS), methods=METHODS, search_seeds=(0,), held_out_seeds=(100,),
    budget_env_steps=300, wolves=3,
    iterations={**{("gwo", e): 3 for e in ENV_SETS},
                **{(m, e): 20 for m in ("random", "tpe") for e in ENV_SETS}},
    max_episodes=2, max_time_steps=40, engine="gym")
QUICK2 = TunerPlan(
    envs=("MountainCarContinuous-v0",), methods=METHODS, search_seeds=(0,), held_out_seeds=(100,),
    budget_env_steps=300, wolves=3, iterations={(m, "MountainCarContinuous-v0"): 20 for m in METHODS},
    max_episodes=2, max_time_steps=40, engine="gym", variants=ROUND2.variants,
    comparisons=ROUND2.comparisons)
#: The benchmark's rounds, full and quick: what `reproduce rerun --stages tuners` runs.
ROUNDS, QUICK_ROUNDS = (FULL, ROUND2), (QUICK, QUICK2)


@dataclass(frozen=True)
class TunerSearch:
    """One search of the benchmark."""

    env_id: str
    method: str
    seed: int
    schedule: str | None = None  # GWO's --schedule (None: the default, iterations)
    fitness: str = "train"       # --fitness

    @property
    def kind(self) -> str:
        return kind_name(self.method, self.schedule, self.fitness)

    @property
    def name(self) -> str:
        return f"{self.kind}-s{self.seed}"

    @property
    def key(self) -> str:
        """Its folder under search/<env>/ (what `reproduce.artefacts.results.load_search` reads)."""
        return f"{TUNERS_DIR}/{self.name}"

    def search_dir(self, root) -> Path:
        return Path(root) / "search" / self.env_id / TUNERS_DIR / self.name

    def runs_dir(self, root) -> Path:
        return Path(root) / "runs" / self.env_id / TUNERS_DIR / self.name


def searches(plan: TunerPlan = FULL) -> list[TunerSearch]:
    """The plan's searches, seed by seed (every kind and env of search seed 0, then of 1,
    ...), so that a benchmark stopped early holds whole search seeds."""
    return [TunerSearch(env_id, method, seed, schedule, fitness) for seed in plan.search_seeds
            for env_id in plan.envs for method, schedule, fitness in plan.kinds()]
