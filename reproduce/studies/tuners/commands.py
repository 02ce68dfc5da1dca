"""The tuner study's commands: the `reproduce search` of each planned search, whether it
has completed, the config of its best wolf at the budget, and the `reproduce train` of each
held-out run (the plan itself is data, in reproduce.studies.tuners.plan; `reproduce rerun
--stages tuners,tuner-runs` runs these commands)."""

from __future__ import annotations

import sys
from pathlib import Path

from reproduce.config import ConfigError, to_toml
from reproduce.results.tree import ResultsError, load_search
from reproduce.search.schema import search_argv
from reproduce.search.searchdir import completed_search, parse_value
from reproduce.search.wolf import wolf_config
from reproduce.studies.tuners.plan import TunerPlan, TunerSearch


def search_command(s: TunerSearch, plan: TunerPlan, root, workers: int = 1) -> list[str]:
    """The `reproduce search` command of one search, resumable (`--resume` on a new
    directory starts it)."""
    if s.stored:
        raise ValueError(f"{s.name} stands for the stored search {s.key}: it is not run")
    iterations = plan.iterations[(s.method, s.env_id)]
    if iterations < 1:
        raise ValueError(f"no --iterations chosen for {s.method} on {s.env_id}")
    settings = {"env_id": s.env_id, "method": s.method, "wolves": plan.wolves,
                "iterations": iterations, "seed": s.seed, "budget_env_steps": plan.budget_env_steps,
                "sets": plan.env_sets(s.env_id), "schedule": s.schedule,
                "fitness": None if s.fitness == "train" else s.fitness,
                "fitness_seeds": None if s.fitness_seeds == 1 else s.fitness_seeds,
                "engine": plan.engine, "max_episodes": plan.max_episodes,
                "max_time_steps": plan.max_time_steps}
    cmd = [sys.executable, "-m", "reproduce", "search",
           *search_argv(settings, workers=workers, out=s.search_dir(root), resume=True, quiet=True)]
    return cmd


def completed(s: TunerSearch, root) -> bool:
    """The search's search.json says `completed`."""
    return completed_search(Path(root), s.env_id, s.key)


def held_out_command(s: TunerSearch, seed: int, root) -> list[str]:
    """`reproduce train` of the search's best config at its budget (BEST_AT_BUDGET, written
    by best_at_budget) with a held-out seed."""
    return [sys.executable, "-m", "reproduce", "train", "--env", s.env_id,
            "--config", str(s.best_config_path(root)), "--seed", str(seed),
            "--out", str(s.runs_dir(root) / f"seed{seed}"), "--quiet", "--force"]



def best_at_budget(s: TunerSearch, plan: TunerPlan, root) -> Path:
    """Write the config of the search's best wolf at exactly the budget (the evaluations, in
    generation order, that fit in `budget_env_steps`; the last iteration may run past it)
    to s.best_config_path (beside the search, or beside the held-out runs of a stored
    one), and return its path. It is the wolf's config as it trained: the
    search's base config (with its `--set`s), its decoded hyperparameters and the caps."""
    out = s.search_dir(root)
    column = s.select or "fitness"
    try:
        log = load_search(root, s.env_id, s.key)
        k = log.best_index_within(plan.budget_env_steps, column) if log is not None else None
    except ResultsError as exc:
        raise ConfigError(f"cannot read the search in {out}: {exc}") from None
    if k is None:
        raise ConfigError(f"{out} holds no finished wolf within {plan.budget_env_steps:,} env steps")
    settings, row = log.manifest["settings"], log.rows[k]
    names = list(settings["space"])
    cfg = wolf_config({n: parse_value(row[n]) for n in names}, log.manifest["base_config"]["values"],
                      settings["max_episodes"], settings["max_time_steps"], source=str(out))
    path = s.best_config_path(root)
    path.parent.mkdir(parents=True, exist_ok=True)
    by = "" if s.select is None else f" by {s.select}"
    value = "" if s.select is None else f", {s.select} {row[s.select]}"
    path.write_text(to_toml(cfg, header=(
        f"the best wolf{by} of {out} within its first {plan.budget_env_steps:,} env steps: iteration "
        f"{row['iteration']}, wolf {row['wolf']}, fitness {row['fitness']}{value}\nwritten by "
        "`python -m reproduce rerun --stages tuner-runs` for the held-out runs")))
    return path
