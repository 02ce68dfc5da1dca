"""What the tuner study has left to do in a results tree, and about how long each piece
takes: the jobs behind `reproduce rerun --estimate --stages tuners,tuner-runs`.

A job's cost, in wall seconds on one worker beside the others (how the pipeline runs them):

- A search (stage `tuners`):
  - completed: none left; it took its sessions' recorded wall time;
  - started: `reproduce status`'s ETA of it with one worker (the cost model fitted to its
    own finished wolves); with no finished wolf yet, as if not started;
  - not started: the mean wall time of the completed searches of its kind in its round
    (its other search seeds); else that of the study's completed searches on its env at
    its budget (a search runs until its budget of env steps is spent, whatever its kind);
    untimed if there are none.
- A held-out run (stage `tuner-runs`):
  - trained: none left;
  - its search completed: the chosen wolf's own training in the search (wolves.csv's
    `wall_s` over its trainings, `--fitness-seeds`);
  - its search not completed: the mean of the round's chosen wolves so far; else that of
    the study's trained held-out runs on its env (their recorded wall time); untimed if
    there are none.

Jobs come in the pipeline's order (every round's searches, seed by seed; then every
round's held-out runs), so the caller can hand them out to its workers as `rerun` does.
Nothing is trained or written.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from reproduce.config import ConfigError
from reproduce.results.tree import ResultsError, load_search
from reproduce.run.rundir import completed_wall_s, run_completed
from reproduce.search.searchdir import session_seconds
from reproduce.search.status import seconds_left
from reproduce.studies.tuners import plan as tuner_plan
from reproduce.studies.tuners.commands import completed


@dataclass(frozen=True)
class Job:
    """One search or held-out run of the tuner study that is not done yet."""

    stage: str             # "tuners" (a search) or "tuner-runs" (a held-out training run)
    label: str             # e.g. "RobotArm-v0 paper-obs-20m/tpe-s1", "... seed 100"
    seconds: float | None  # its expected wall time; None: untimed
    basis: str             # where `seconds` comes from


@dataclass(frozen=True)
class RoundState:
    """How far one round of the tuner study is in a tree."""

    title: str               # its folder and kinds, e.g. "paper-obs-20m/: random, tpe, ..."
    searches: int            # the searches it runs (a stored search it reads is not one)
    searches_done: int
    runs: int                # its held-out runs
    runs_done: int
    jobs: tuple[Job, ...]    # what is left, in the pipeline's order


def _search_seconds(search_dir: Path) -> float:
    """A completed search's recorded wall time: the sum of its sessions'."""
    manifest = json.loads((search_dir / "search.json").read_text())
    return float(sum(session_seconds(s) for s in manifest.get("sessions", [])))


def _chosen_wolf_seconds(s: tuner_plan.TunerSearch, plan: tuner_plan.TunerPlan, root: Path) -> float | None:
    """The wall time of one training of the config a completed search chose at the budget
    (its wolves.csv `wall_s` over its trainings); None where wolves.csv records none."""
    try:
        log = load_search(root, s.env_id, s.key)
        k = log.best_index_within(plan.budget_env_steps, s.select or "fitness") if log else None
    except ResultsError as exc:
        raise ConfigError(f"cannot read the search in {s.search_dir(root)}: {exc}") from None
    if k is None or "wall_s" not in log.rows[k]:
        return None
    try:
        return float(log.rows[k]["wall_s"]) / s.fitness_seeds
    except (TypeError, ValueError):
        return None


def _completed_seconds(root: Path, plan: tuner_plan.TunerPlan) -> dict[tuple[str, str], list[float]]:
    """The recorded wall time of each completed search `plan` runs, by (env, kind)."""
    took: dict[tuple[str, str], list[float]] = {}
    for s in tuner_plan.searches(plan):
        if not s.stored and completed(s, root):
            took.setdefault((s.env_id, s.kind), []).append(_search_seconds(s.search_dir(root)))
    return took


def _trained_run_seconds(root: Path, plan: tuner_plan.TunerPlan) -> dict[str, list[float]]:
    """The recorded wall time (run.json's `wall_s`) of each held-out run of `plan` trained
    in `root`, by env."""
    took: dict[str, list[float]] = {}
    for s in [*tuner_plan.searches(plan), *tuner_plan.selections(plan)]:
        for seed in plan.held_out_seeds:
            wall = completed_wall_s(s.runs_dir(root) / f"seed{seed}")
            if wall is not None:
                took.setdefault(s.env_id, []).append(wall)
    return took


def round_state(root, plan: tuner_plan.TunerPlan, took: dict | None = None,
                alike: dict | None = None, runs_alike: dict | None = None) -> RoundState:
    """What `plan` has done in the tree `root` and what it has left, with each job's cost
    (the module's table); `took`: its _completed_seconds (read here if None); `alike`:
    (env, budget) -> the wall times of the study's completed searches there, for a kind
    none of whose searches on its env has completed; `runs_alike`: env -> the wall times of
    the study's trained held-out runs there, for a round none of whose configs is chosen."""
    root = Path(root)
    runnable = [s for s in tuner_plan.searches(plan) if not s.stored]
    took = _completed_seconds(root, plan) if took is None else took
    jobs = []
    for s in runnable:
        if completed(s, root):
            continue
        label = f"{s.env_id} {s.key}"
        started = (s.search_dir(root) / "search.json").is_file()
        seconds = seconds_left(s.search_dir(root), workers=1) if started else None
        head = "started, no finished wolf to time it by: " if started else ""
        if seconds is not None:
            jobs.append(Job("tuners", label, seconds, "its ETA from its own finished wolves"))
        elif took.get((s.env_id, s.kind)):
            times = took[(s.env_id, s.kind)]
            jobs.append(Job("tuners", label, sum(times) / len(times),
                            head + f"the mean of its kind's {len(times)} completed search(es)"))
        elif (alike or {}).get((s.env_id, plan.budget_env_steps)):
            times = alike[(s.env_id, plan.budget_env_steps)]
            jobs.append(Job("tuners", label, sum(times) / len(times),
                            head + f"no completed search of its kind: the mean of the {len(times)} completed "
                            f"on its env at {plan.budget_env_steps:,} env steps"))
        else:
            jobs.append(Job("tuners", label, None,
                            head + "no completed search of its kind or on its env at its budget"))
    configs = [*tuner_plan.searches(plan), *tuner_plan.selections(plan)]
    chosen = {s.name: _chosen_wolf_seconds(s, plan, root) for s in configs if completed(s, root)}
    known = [v for v in chosen.values() if v is not None]
    runs, runs_done = 0, 0
    for s in configs:
        for seed in plan.held_out_seeds:
            runs += 1
            if run_completed(s.runs_dir(root) / f"seed{seed}"):
                runs_done += 1
                continue
            label = f"{s.env_id} {s.runs_key} seed {seed}"
            if chosen.get(s.name) is not None:
                jobs.append(Job("tuner-runs", label, chosen[s.name], "its config's training in its search"))
            elif known:
                jobs.append(Job("tuner-runs", label, sum(known) / len(known),
                                f"the mean of the round's {len(known)} chosen config(s)"))
            elif (runs_alike or {}).get(s.env_id):
                times = runs_alike[s.env_id]
                jobs.append(Job("tuner-runs", label, sum(times) / len(times),
                                f"no config of the round chosen yet: the mean of the study's {len(times)} "
                                "trained held-out run(s) on its env"))
            else:
                jobs.append(Job("tuner-runs", label, None, "no config of the round chosen yet"))
    title = f"{plan.directory}/ on {', '.join(plan.envs)}: {', '.join(plan.kind_names())}"
    return RoundState(title, len(runnable), len(runnable) - sum(j.stage == "tuners" for j in jobs),
                      runs, runs_done, tuple(jobs))


def study_state(root, plans=tuner_plan.ROUNDS) -> list[RoundState]:
    """round_state of each of `plans` (by default the rounds `reproduce rerun --stages
    tuners,tuner-runs` runs), in that order."""
    root, alike, runs_alike = Path(root), {}, {}
    took = [_completed_seconds(root, plan) for plan in plans]
    for plan, times in zip(plans, took):
        for (env_id, _), seconds in times.items():
            alike.setdefault((env_id, plan.budget_env_steps), []).extend(seconds)
        for env_id, seconds in _trained_run_seconds(root, plan).items():
            runs_alike.setdefault(env_id, []).extend(seconds)
    return [round_state(root, plan, t, alike, runs_alike) for plan, t in zip(plans, took)]
