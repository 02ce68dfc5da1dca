"""The trainings a surrogate learns from: every finished wolf of every stored search, by
group (an env with one observation), as its position in the unit cube of the search space
and its returns.

* **Groups** (:data:`GROUPS`): MountainCar; 2DRobot with the paper's observation; 2DRobot
  with the scaled observation (``--set env_options.scale_obs=true``).
* **Which searches**: those of the default space (optimizer/space.toml) without caps on a
  wolf's episodes or episode length (``--max-episodes``, ``--max-time-steps``): a capped
  wolf trains another config than its position says. Interrupted searches count with the
  wolves they finished.
* **Which wolves**: finished ones (status ``ok``, a finite training return); a pruned TPE
  wolf trained part of its episodes, and a failed one has no return.
* **One sample per training**: a wolf of a ``--fitness-seeds K`` search is K trainings of
  one position, each with its own returns (wolves.csv's ``train_returns`` and
  ``eval_returns``); every other wolf is one.
* **Position**: the wolf's hyperparameters encoded into the unit cube
  (``SearchSpace.encode``), the coordinates the tuners search.
* ``eval_return`` (10 noiseless episodes of 500 steps after the training) is NaN for a
  search that does not record it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from reproduce.results.tree import ResultsError, cell_number, read_search_dir
from reproduce.search.searchdir import parse_returns, parse_value

SCALED_SET = "env_options.scale_obs=true"
#: group name -> (env id, whether the observation is the scaled one)
GROUPS = {"MountainCarContinuous-v0": ("MountainCarContinuous-v0", False),
          "RobotArm-v0": ("RobotArm-v0", False),
          "RobotArm-v0-scaled": ("RobotArm-v0", True)}


@dataclass
class Samples:
    """One group's trainings: `x` (n, dims) unit-cube positions, `train` and `eval` (n,)
    returns, `search` (n,) each training's search (its folder under results/search/<env>/),
    `wolf` (n,) "iteration:wolf", `training` (n,) its index among the wolf's trainings;
    `spent`: each search's env steps over all its rows (the budget its wolves span)."""

    group: str
    names: list[str]  # the space's dimension names, the columns of x
    x: np.ndarray
    train: np.ndarray
    eval: np.ndarray
    search: np.ndarray
    wolf: np.ndarray
    training: np.ndarray
    spent: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.train)

    def searches(self) -> list[str]:
        return sorted(set(self.search.tolist()))

    def subset(self, mask: np.ndarray) -> Samples:
        return Samples(self.group, self.names, self.x[mask], self.train[mask], self.eval[mask],
                       self.search[mask], self.wolf[mask], self.training[mask], self.spent)


def _search_dirs(results: Path, env_id: str) -> list[Path]:
    root = results / "search" / env_id
    return sorted(p.parent for p in root.rglob("search.json")) if root.is_dir() else []


def load_samples(results, group: str) -> Samples:
    """Every finished training of the group's searches under `results` (see the module's
    rules); ResultsError for an unknown group or a tree without any."""
    from optimizer.space import SearchSpace

    if group not in GROUPS:
        raise ResultsError(f"unknown surrogate group {group!r}; valid: {', '.join(GROUPS)}")
    env_id, scaled = GROUPS[group]
    results = Path(results)
    space = SearchSpace.load()
    default = space.to_dict()
    x, train, evals, search, wolf, training = [], [], [], [], [], []
    spent: dict = {}
    for path in _search_dirs(results, env_id):
        log = read_search_dir(path, env_id)
        s = log.settings
        if (s.get("space") != default or s.get("max_episodes") is not None
                or s.get("max_time_steps") is not None or (SCALED_SET in (s.get("sets") or [])) != scaled):
            continue
        key = path.relative_to(results / "search" / env_id).as_posix()
        spent[key] = log.env_steps or 0
        rows, _ = log.finished(range(len(log.rows)), "train_return" if "train_return" in log.columns else "fitness")
        for i in rows:
            row = log.rows[i]
            point = space.encode({n: parse_value(row[n]) for n in space.names}, clip=True)
            trains = parse_returns(row["train_returns"]) if row.get("train_returns") else [
                cell_number(row.get("train_return", row["fitness"]))]
            ev = (parse_returns(row["eval_returns"]) if row.get("eval_returns")
                  else [cell_number(row.get("eval_return"))])
            for k, (tr, er) in enumerate(zip(trains, ev)):
                if not math.isfinite(tr):
                    continue
                x.append(point)
                train.append(tr)
                evals.append(er)
                search.append(key)
                wolf.append(f"{row['iteration']}:{row['wolf']}")
                training.append(k)
    if not x:
        raise ResultsError(f"no finished wolves of group {group} under {results / 'search' / env_id}")
    return Samples(group, space.dim_names, np.array(x), np.array(train, dtype=float),
                   np.array(evals, dtype=float), np.array(search), np.array(wolf), np.array(training),
                   spent)
