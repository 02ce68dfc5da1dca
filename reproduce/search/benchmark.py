"""The tuner benchmark's plan: which searches compare GWO with random search and TPE, with
which settings, where they and their held-out runs are stored, and the commands that make
them (SPEC section 7, 2026-12-18; docs/REPRODUCTION.md, "Which tuner").

Every method tunes the same space (optimizer/space.toml) for the same env-step budget
(`--budget-env-steps`), with batches (GWO: packs) of the same size, from 3 search seeds;
each search's best config is then trained again with seeds no search used (100-104) and
evaluated with the protocol. This module only plans: the searching is `reproduce search`'s,
the training `reproduce train`'s, the reading `reproduce.artefacts.tuners`'s.

Layout, under a results root:

    search/<env>/tuners/<method>-s<seed>/            one search (search.json, wolves.csv, ...)
    runs/<env>/tuners/<method>-s<seed>/seed<k>/      its best config, training seed k
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

TUNERS_DIR = "tuners"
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


_BOUND = 1000  # random / TPE: the budget stops them long before (about 10-20 batches)
FULL = TunerPlan(
    envs=tuple(ENV_SETS), methods=METHODS, search_seeds=(0, 1, 2),
    held_out_seeds=tuple(range(100, 105)), budget_env_steps=20_000_000, wolves=10,
    # `reproduce search --env E --method gwo --wolves 10 --iterations 100 --budget-env-steps
    # 20000000 [--set env_options.scale_obs=true] --workers 1 --estimate 4` (docs/REPRODUCTION.md)
    iterations={("gwo", "MountainCarContinuous-v0"): 13, ("gwo", "RobotArm-v0"): 13,
                **{(m, e): _BOUND for m in ("random", "tpe") for e in ENV_SETS}})
# A scratch-directory version: the same searches on a tiny budget (tests, `rerun --quick`).
QUICK = TunerPlan(
    envs=tuple(ENV_SETS), methods=METHODS, search_seeds=(0,), held_out_seeds=(100,),
    budget_env_steps=300, wolves=3,
    iterations={**{("gwo", e): 3 for e in ENV_SETS},
                **{(m, e): 20 for m in ("random", "tpe") for e in ENV_SETS}},
    max_episodes=2, max_time_steps=40, engine="gym")


@dataclass(frozen=True)
class TunerSearch:
    """One search of the benchmark."""

    env_id: str
    method: str
    seed: int

    @property
    def name(self) -> str:
        return f"{self.method}-s{self.seed}"

    @property
    def key(self) -> str:
        """Its folder under search/<env>/ (what `reproduce.artefacts.results.load_search` reads)."""
        return f"{TUNERS_DIR}/{self.name}"

    def search_dir(self, root) -> Path:
        return Path(root) / "search" / self.env_id / TUNERS_DIR / self.name

    def runs_dir(self, root) -> Path:
        return Path(root) / "runs" / self.env_id / TUNERS_DIR / self.name


def searches(plan: TunerPlan = FULL) -> list[TunerSearch]:
    """The plan's searches, seed by seed (every method and env of search seed 0, then of 1,
    ...), so that a benchmark stopped early holds whole search seeds."""
    return [TunerSearch(env_id, method, seed) for seed in plan.search_seeds
            for env_id in plan.envs for method in plan.methods]


def search_command(s: TunerSearch, plan: TunerPlan, root, workers: int = 1) -> list[str]:
    """The `reproduce search` command of one search, resumable (`--resume` on a new
    directory starts it)."""
    iterations = plan.iterations[(s.method, s.env_id)]
    if iterations < 1:
        raise ValueError(f"no --iterations chosen for {s.method} on {s.env_id}")
    cmd = [sys.executable, "-m", "reproduce", "search", "--env", s.env_id, "--method", s.method,
           "--wolves", str(plan.wolves), "--iterations", str(iterations), "--seed", str(s.seed),
           "--budget-env-steps", str(plan.budget_env_steps), "--workers", str(workers),
           "--out", str(s.search_dir(root)), "--resume", "--quiet"]
    for option in ENV_SETS[s.env_id]:
        cmd += ["--set", option]
    if plan.engine is not None:
        cmd += ["--engine", plan.engine]
    for flag, value in (("--max-episodes", plan.max_episodes),
                        ("--max-time-steps", plan.max_time_steps)):
        if value is not None:
            cmd += [flag, str(value)]
    return cmd


def completed(s: TunerSearch, root) -> bool:
    """The search's search.json says `completed`."""
    from reproduce.rerun import completed_search

    return completed_search(Path(root), s.env_id, s.key)


def held_out_command(s: TunerSearch, seed: int, root) -> list[str]:
    """`reproduce train` of the search's best config at its budget (BEST_AT_BUDGET, written
    by best_at_budget) with a held-out seed."""
    return [sys.executable, "-m", "reproduce", "train", "--env", s.env_id,
            "--config", str(s.search_dir(root) / BEST_AT_BUDGET), "--seed", str(seed),
            "--out", str(s.runs_dir(root) / f"seed{seed}"), "--quiet", "--force"]


BEST_AT_BUDGET = "best-at-budget.toml"  # beside each search: the config its held-out runs train


def best_at_budget(s: TunerSearch, plan: TunerPlan, root) -> Path:
    """Write the config of the search's best wolf at exactly the budget (the evaluations, in
    generation order, that fit in `budget_env_steps`; the last iteration may run past it)
    beside the search, and return its path. It is the wolf's config as it trained: the
    search's base config (with its `--set`s), its decoded hyperparameters and the caps."""
    from reproduce.artefacts.results import ResultsError, load_search
    from reproduce.config import ConfigError, to_toml
    from reproduce.search.cost import parse_value
    from reproduce.search.wolf import wolf_config

    out = s.search_dir(root)
    try:
        log = load_search(root, s.env_id, s.key)
        k = log.best_index_within(plan.budget_env_steps) if log is not None else None
    except ResultsError as exc:
        raise ConfigError(f"cannot read the search in {out}: {exc}") from None
    if k is None:
        raise ConfigError(f"{out} holds no finished wolf within {plan.budget_env_steps:,} env steps")
    settings, row = log.manifest["settings"], log.rows[k]
    names = list(settings["space"])
    cfg = wolf_config({n: parse_value(row[n]) for n in names}, log.manifest["base_config"]["values"],
                      settings["max_episodes"], settings["max_time_steps"], source=str(out))
    path = out / BEST_AT_BUDGET
    path.write_text(to_toml(cfg, header=(
        f"the best wolf of {out} within its first {plan.budget_env_steps:,} env steps: iteration "
        f"{row['iteration']}, wolf {row['wolf']}, fitness {row['fitness']}\nwritten by "
        "`python -m reproduce rerun --stages tuner-runs` for the held-out runs")))
    return path
