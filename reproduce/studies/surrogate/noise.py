"""How much one training's return varies with its seed alone: every stored config trained
with several seeds (the presets' 20 seeds, the tuner study's held-out retrainings), per
surrogate group, as the spread over its seeds of the quantities a wolf records.

* ``train``: a seed's training return, the mean of its training episodes' returns (what a
  wolf's ``train_return`` is);
* ``eval``: the mean return of its protocol evaluation (30 noiseless episodes of 500 steps
  from the protocol's start seeds), the stand-in for a wolf's ``eval_return`` (10 episodes
  from other start seeds), where the run was evaluated under the protocol;
* ``solves``: how many of its seeds solve under the protocol.

A config is a folder of run directories (``results/runs/<env>/<preset>/seed<k>`` or
``.../tuners/<search>/seed<k>``) that share one config.toml but for the seed. The spread is
what a surrogate "training" must add to the surrogate's mean; outcomes here are
all-or-nothing, so it is reported as the range and the share that solve, not as a standard
deviation alone.
"""

from __future__ import annotations

import csv
import json
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from reproduce.results.evals import read_eval
from reproduce.run.rundir import CONFIG_TOML, EPISODES_CSV, RUN_JSON
from reproduce.studies.surrogate.data import GROUPS

MIN_SEEDS = 5


@dataclass
class SeedSet:
    """One config's seeds: `train` and `eval` (per seed; eval NaN where not evaluated under
    the protocol) and how many solve (of those evaluated)."""

    config: str  # its folder under results/runs/<env>/
    values: dict  # its config (config.toml of its first seed)
    origin: str | None  # the search (its folder under results/search/<env>/) it is the best wolf of
    train: np.ndarray
    eval: np.ndarray
    solves: int
    evaluated: int


def _train_return(run: Path) -> float:
    with open(run / EPISODES_CSV, newline="") as fh:
        returns = [float(r["return"]) for r in csv.DictReader(fh)]
    return float(np.mean(returns)) if returns else float("nan")


def origin_search(run: Path, env_id: str) -> str | None:
    """The stored search whose wolf the run's config is (its folder under
    results/search/<env>/), from the config file the run was trained with: one inside that
    search's folder, or one whose first line names it (the held-out runs' config, written
    beside them); None for a preset of its own."""
    try:
        config_file = json.loads((run / RUN_JSON).read_text()).get("config_file")
    except (OSError, ValueError):
        return None
    if not config_file:
        return None
    pattern = re.compile(rf"search/{re.escape(env_id)}/(\S+?)/?(?:\s|$)")
    found = pattern.search(Path(config_file).parent.as_posix() + " ")
    if found is None:
        path = Path(config_file)  # as the run named it, or beside the runs of this tree
        path = path if path.is_file() else run.parent / path.name
        try:
            found = pattern.search(path.read_text().split("\n", 1)[0] + " ")
        except OSError:
            return None
    return found.group(1) if found else None


def _config_key(cfg: dict) -> str:
    return repr(sorted((k, v) for k, v in cfg.items() if k != "seed"))


def seed_sets(results, group: str) -> list[SeedSet]:
    """The group's configs with MIN_SEEDS or more seeds, in folder order."""
    env_id, scaled = GROUPS[group]
    root = Path(results) / "runs" / env_id
    folders: dict[Path, list[Path]] = {}
    for cfg_path in sorted(root.rglob(CONFIG_TOML)) if root.is_dir() else []:
        if (cfg_path.parent / EPISODES_CSV).is_file():
            folders.setdefault(cfg_path.parent.parent, []).append(cfg_path.parent)
    out = []
    for folder, runs in folders.items():
        cfgs = [tomllib.loads((r / CONFIG_TOML).read_text()) for r in runs]
        if len({_config_key(c) for c in cfgs}) != 1 or len(runs) < MIN_SEEDS:
            continue  # not one config over its seeds
        if bool((cfgs[0].get("env_options") or {}).get("scale_obs", False)) != scaled:
            continue
        evals = [read_eval(r) for r in runs]
        protocol = [e if e is not None and e.is_protocol else None for e in evals]
        out.append(SeedSet(folder.relative_to(root).as_posix(), cfgs[0], origin_search(runs[0], env_id),
                           np.array([_train_return(r) for r in runs]),
                           np.array([float(np.mean(e.returns)) if e else np.nan for e in protocol]),
                           sum(1 for e in protocol if e and e.solves),
                           sum(1 for e in protocol if e)))
    return out
