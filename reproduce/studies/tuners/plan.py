"""The tuner study's plan, as data: which searches compare GWO with random search and
TPE, with which settings, and where they and their held-out runs are stored
(docs/REPRODUCTION.md, "Which tuner").

Every method tunes the same space (optimizer/space.toml) for the same env-step budget
(`--budget-env-steps`), with batches (GWO: packs) of the same size, from 3 search seeds;
each search's best config is then trained again with seeds no search used (100-104) and
evaluated with the protocol. This module only describes: `reproduce.studies.tuners.commands` makes the
searches and their held-out runs, `reproduce.studies.tuners.report` reads them.

Layout, under a results root:

    search/<env>/tuners/<method>-s<seed>/            one search (search.json, wolves.csv, ...)
    runs/<env>/tuners/<method>-s<seed>/seed<k>/      its best config, training seed k

PAPER_OBS is a plan of the same shape in a folder of its own, `paper-obs`: random
search and TPE on the paper's own 2DRobot (no scaled observation) at the budget where the
paper-scale GWO search found its learners. Its GWO arm is that stored search read at the
same budget (`stored`: it is never run again), and its best config at the budget is written
beside its held-out runs instead of beside the search.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field, replace
from pathlib import Path

from reproduce.search.schema import METHOD_LABELS
from reproduce.search.schema import METHODS as SEARCH_METHODS

TUNERS_DIR = "tuners"
PAPER_OBS_DIR = "paper-obs"
BEST_AT_BUDGET = "best-at-budget.toml"  # beside each search: the config its held-out runs train
METHODS = tuple(SEARCH_METHODS)
#: What each qualifier of a search kind means: "gwo-budget-eval" is GWO with the budget
#: schedule, tuned for evaluation return; "x<K>" is K training seeds per wolf.
QUALIFIERS = {"budget": ("budget schedule", "budget"), "eval": ("eval fitness", "eval")}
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
    max_episodes: int | None = None   # uncapped in the tuner study
    max_time_steps: int | None = None
    engine: str | None = None         # None: the search's default (graph where a twin exists)
    # (method, GWO schedule or None, fitness) of each search kind; None: every method of
    # `methods` as the first round ran it (the iterations schedule, the training's fitness)
    variants: tuple | None = None
    # the verdicts: (kind, kind it is compared with), on held-out evaluation
    comparisons: tuple = (("gwo", "random"), ("gwo", "tpe"))
    directory: str = TUNERS_DIR  # its folder under search/<env>/ and runs/<env>/
    sets: dict | None = None     # each env's --set options; None: ENV_SETS
    # kind -> the folder under search/<env>/ of a search already stored that stands for
    # that kind at this plan's budget (read there, never run by the plan)
    stored: dict = field(default_factory=dict)
    # (kind, column): a second config from each search of that kind, its best wolf by that
    # wolves.csv column instead of by its fitness (e.g. a train-fitness random search's best
    # by eval_return: random search draws the same wolves whatever it maximises)
    selections: tuple = ()

    def kinds(self) -> tuple:
        """(method, GWO schedule or None, fitness, trainings per wolf) of each search kind."""
        return tuple((*kind, 1)[:4] for kind in
                     (self.variants or tuple((m, None, "train") for m in self.methods)))

    def env_sets(self, env_id: str) -> tuple[str, ...]:
        """The `--set` options every wolf of the plan's searches on `env_id` trains with."""
        return (ENV_SETS if self.sets is None else self.sets)[env_id]

    def kind_names(self) -> list[str]:
        """Each search kind's name (TunerSearch.kind): gwo, gwo-budget-eval, ..."""
        return [kind_name(*kind) for kind in self.kinds()]

    def config_kinds(self) -> list[str]:
        """Each kind of config the plan retests: every search kind, each followed by its
        selections (`selections`: random-by-eval after random)."""
        return [name for kind in self.kind_names() for name in
                (kind, *(f"{kind}-{SELECTED_BY[column]}" for k, column in self.selections if k == kind))]


def kind_name(method: str, schedule: str | None, fitness: str, fitness_seeds: int = 1) -> str:
    """gwo, gwo-budget, gwo-budget-eval, random-eval, random-eval-x3, ...: a method and what
    it ran with (-xK: K trainings per wolf, --fitness-seeds K)."""
    return (method + ("-budget" if schedule == "budget" else "") + ("-eval" if fitness == "eval" else "")
            + (f"-x{fitness_seeds}" if fitness_seeds > 1 else ""))


#: A selection's suffix by the wolves.csv column it selects by.
SELECTED_BY = {"eval_return": "by-eval"}


_BOUND = 1000  # random / TPE: the budget stops them long before (about 10-20 batches)
FULL = TunerPlan(
    envs=tuple(ENV_SETS), methods=METHODS, search_seeds=(0, 1, 2),
    held_out_seeds=tuple(range(100, 105)), budget_env_steps=20_000_000, wolves=10,
    # `reproduce search --env E --method gwo --wolves 10 --iterations 100 --budget-env-steps
    # 20000000 [--set env_options.scale_obs=true] --workers 1 --estimate 4` (docs/REPRODUCTION.md)
    iterations={("gwo", "MountainCarContinuous-v0"): 13, ("gwo", "RobotArm-v0"): 13,
                **{(m, e): _BOUND for m in ("random", "tpe") for e in ENV_SETS}})
# The second round, on MountainCar only: GWO on the budget schedule (a = 2(1 -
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
# The paper-obs round: on the paper's own 2DRobot, random search and TPE at N = 160 M env steps (where
# the paper-scale GWO search, 20 wolves a pack, had found its learners), one search seed,
# 20 wolves a batch, uncapped, the paper's fitness; the GWO arm is that search read at N.
# Each best config at N is retrained with 20 held-out seeds, none used by a search.
PAPER_OBS = TunerPlan(
    envs=("RobotArm-v0",), methods=METHODS, search_seeds=(0,),
    held_out_seeds=tuple(range(100, 120)), budget_env_steps=160_000_000, wolves=20,
    iterations={(m, "RobotArm-v0"): _BOUND for m in ("random", "tpe")},
    directory=PAPER_OBS_DIR, sets={"RobotArm-v0": ()}, stored={"gwo": "gwo-paper"})
QUICK2 = TunerPlan(
    envs=("MountainCarContinuous-v0",), methods=METHODS, search_seeds=(0,), held_out_seeds=(100,),
    budget_env_steps=300, wolves=3, iterations={(m, "MountainCarContinuous-v0"): 20 for m in METHODS},
    max_episodes=2, max_time_steps=40, engine="gym", variants=ROUND2.variants,
    comparisons=ROUND2.comparisons)
# Its scratch version stands the small GWO search (`rerun --quick`'s search stage) for GWO.
QUICK_PAPER_OBS = TunerPlan(
    envs=("RobotArm-v0",), methods=METHODS, search_seeds=(0,), held_out_seeds=(100,),
    budget_env_steps=300, wolves=3, iterations={(m, "RobotArm-v0"): 20 for m in ("random", "tpe")},
    max_episodes=2, max_time_steps=40, engine="gym", directory=PAPER_OBS_DIR,
    sets={"RobotArm-v0": ()}, stored={"gwo": "gwo-small"})
# The 160 M round's random and TPE searches also give their best wolf by evaluation return
# (the noiseless 500-step evaluation every wolf of theirs records) a held-out retest.
# GWO's config is compared with them too.
PAPER_OBS = replace(PAPER_OBS, selections=(("random", "eval_return"), ("tpe", "eval_return")),
                    comparisons=(*PAPER_OBS.comparisons, ("gwo", "random-by-eval"), ("gwo", "tpe-by-eval")))
QUICK_PAPER_OBS = replace(QUICK_PAPER_OBS, selections=PAPER_OBS.selections)
PAPER_OBS_20M_DIR = "paper-obs-20m"
# The paper's own 2DRobot at N = 20 M env steps, 3 search seeds, 10 wolves, uncapped: random
# search (one search per seed, selected by its fitness and by eval_return), TPE and GWO on the
# budget schedule under both fitnesses, and random search with eval fitness over 3 trainings
# per wolf (--fitness-seeds 3). Each config is retrained with 10 held-out seeds.
_PAPER_OBS_20M_KINDS = (("random", None, "train"), ("tpe", None, "train"), ("tpe", None, "eval"),
                        ("gwo", "budget", "train"), ("gwo", "budget", "eval"),
                        ("random", None, "eval", 3))
PAPER_OBS_20M = TunerPlan(
    envs=("RobotArm-v0",), methods=METHODS, search_seeds=(0, 1, 2),
    held_out_seeds=tuple(range(100, 110)), budget_env_steps=20_000_000, wolves=10,
    iterations={(m, "RobotArm-v0"): _BOUND for m in METHODS}, variants=_PAPER_OBS_20M_KINDS,
    directory=PAPER_OBS_20M_DIR, sets={"RobotArm-v0": ()}, selections=(("random", "eval_return"),),
    # under each fitness, each method against the others (random search's config under the eval
    # fitness: its best wolf by evaluation return); each method's eval fitness against its
    # training's; 3 trainings per wolf against random search's one, by either return
    comparisons=(("gwo-budget", "random"), ("gwo-budget", "tpe"), ("tpe", "random"),
                 ("gwo-budget-eval", "random-by-eval"), ("gwo-budget-eval", "tpe-eval"),
                 ("tpe-eval", "random-by-eval"), ("gwo-budget-eval", "gwo-budget"), ("tpe-eval", "tpe"),
                 ("random-by-eval", "random"), ("random-eval-x3", "random-by-eval"),
                 ("random-eval-x3", "random")))
QUICK_PAPER_OBS_20M = replace(
    PAPER_OBS_20M, search_seeds=(0,), held_out_seeds=(100,), budget_env_steps=300, wolves=3,
    iterations={(m, "RobotArm-v0"): 20 for m in METHODS}, max_episodes=2, max_time_steps=40,
    engine="gym")
# MountainCar: random search with eval fitness over 3 trainings per wolf, beside the first two
# rounds (same space, pack, budget, search and held-out seeds), in their folder.
MC_X3 = TunerPlan(
    envs=("MountainCarContinuous-v0",), methods=("random",), search_seeds=(0, 1, 2),
    held_out_seeds=tuple(range(100, 105)), budget_env_steps=20_000_000, wolves=10,
    iterations={("random", "MountainCarContinuous-v0"): _BOUND}, variants=(("random", None, "eval", 3),),
    # against one training per wolf, by either fitness (the first two rounds' random searches)
    comparisons=(("random-eval-x3", "random-eval"), ("random-eval-x3", "random")))
QUICK_MC_X3 = replace(MC_X3, search_seeds=(0,), held_out_seeds=(100,), budget_env_steps=300,
                      wolves=3, iterations={("random", "MountainCarContinuous-v0"): 20},
                      max_episodes=2, max_time_steps=40, engine="gym")
#: The tuner study's rounds, full and quick: what `reproduce rerun --stages tuners` runs.
ROUNDS = (FULL, ROUND2, PAPER_OBS, PAPER_OBS_20M, MC_X3)
QUICK_ROUNDS = (QUICK, QUICK2, QUICK_PAPER_OBS, QUICK_PAPER_OBS_20M, QUICK_MC_X3)


@dataclass(frozen=True)
class TunerSearch:
    """One search of the tuner study."""

    env_id: str
    method: str
    seed: int
    schedule: str | None = None  # GWO's --schedule (None: the default, iterations)
    fitness: str = "train"       # --fitness
    directory: str = TUNERS_DIR  # its plan's folder
    stored: str | None = None    # a search already stored that stands for it (never run)
    fitness_seeds: int = 1       # --fitness-seeds
    select: str | None = None    # the wolves.csv column its config is the best of (None: fitness)

    @property
    def kind(self) -> str:
        name = kind_name(self.method, self.schedule, self.fitness, self.fitness_seeds)
        return name if self.select is None else f"{name}-{SELECTED_BY[self.select]}"

    @property
    def name(self) -> str:
        return f"{self.kind}-s{self.seed}"

    @property
    def key(self) -> str:
        """Its folder under search/<env>/ (what `reproduce.results.tree.load_search` reads)."""
        return self.stored or f"{self.directory}/{self.name}"

    @property
    def runs_key(self) -> str:
        """Its held-out runs' folder under runs/<env>/ (what `load_runs` reads)."""
        return f"{self.directory}/{self.name}"

    def search_dir(self, root) -> Path:
        return Path(root) / "search" / self.env_id / self.key

    def runs_dir(self, root) -> Path:
        return Path(root) / "runs" / self.env_id / self.runs_key

    def best_config_path(self, root) -> Path:
        """Where its best config at the budget (BEST_AT_BUDGET) goes: beside the search it
        ran, or beside the held-out runs of a stored search (which is left as it is)."""
        return (self.runs_dir(root) if self.stored else self.search_dir(root)) / BEST_AT_BUDGET


def searches(plan: TunerPlan = FULL) -> list[TunerSearch]:
    """The plan's searches, seed by seed (every kind and env of search seed 0, then of 1,
    ...), so that a tuner study stopped early holds whole search seeds."""
    return [TunerSearch(env_id, method, seed, schedule, fitness, plan.directory,
                        plan.stored.get(kind_name(method, schedule, fitness, k)), k)
            for seed in plan.search_seeds for env_id in plan.envs
            for method, schedule, fitness, k in plan.kinds()]


def selections(plan: TunerPlan) -> list[TunerSearch]:
    """The plan's second configs (TunerPlan.selections): for each search of a selected kind,
    a TunerSearch that reads the same search (`stored`, never run) and whose config is its
    best wolf by the selection's column (`select`), with held-out runs of its own."""
    out = []
    for s in searches(plan):
        for kind, column in plan.selections:
            if s.kind == kind:
                out.append(replace(s, stored=s.key, select=column))
    return out


#: How tables name a selection (TunerPlan.selections): in full, and in short.
SELECTION_TITLES = {"by-eval": ("best by evaluation return", "by eval")}


def _split_kind(kind: str) -> tuple[str, list[str], str | None]:
    """(method, qualifiers, selection suffix or None) of a kind such as random-eval-x3 or
    random-by-eval."""
    suffix = next((s for s in SELECTION_TITLES if kind.endswith("-" + s)), None)
    method, *quals = (kind[:-len(suffix) - 1] if suffix else kind).split("-")
    if method not in METHOD_LABELS or any(q not in QUALIFIERS and not re.fullmatch(r"x\d+", q) for q in quals):
        raise ValueError(f"not a search kind: {kind!r}")
    return method, quals, suffix


def _qualifier(q: str, short: bool) -> str:
    if q in QUALIFIERS:
        return QUALIFIERS[q][short]
    return f"{q[1:]} training seeds" if not short else q


def kind_title(kind: str) -> str:
    """A kind of config as tables and figures name it: "GWO (budget schedule, eval fitness)",
    "TPE (median pruning)" (every TPE search prunes by the median), "random search (best by
    evaluation return)"."""
    method, quals, suffix = _split_kind(kind)
    parts = ((["median pruning"] if method == "tpe" else []) + [_qualifier(q, False) for q in quals]
             + ([SELECTION_TITLES[suffix][0]] if suffix else []))
    return METHOD_LABELS[method] + (f" ({', '.join(parts)})" if parts else "")


def kind_label(kind: str) -> str:
    """A kind of config in short, with its fitness always named: "GWO (budget, eval)", "TPE
    (train)", "random search (train, by eval)"."""
    method, quals, suffix = _split_kind(kind)
    parts = ([_qualifier(q, True) for q in quals if q != "eval"] + ["eval" if "eval" in quals else "train"]
             + ([SELECTION_TITLES[suffix][1]] if suffix else []))
    return f"{METHOD_LABELS[method]} ({', '.join(parts)})"
