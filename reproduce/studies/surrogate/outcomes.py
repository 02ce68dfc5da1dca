"""What each surrogate search of a scenario ends with, over its search seeds: the config it
chose and how that config does when trained again, by surrogate.

For each arm and search seed s (0 .. n-1, :meth:`Scenario.seeds`), one surrogate search
(search.py), and for each of the scenario's choices drawn from it (best by fitness, or by
evaluation return), the chosen config's **score**: the mean of SCORE_DRAWS surrogate
trainings of its evaluation return (its training return on a group without evaluations,
``score_target``), the stand-in for its held-out runs, and its **P(solve)**: the share of
those draws at or above the tuner study's learner threshold (MountainCar 50, 2DRobot 150).
The draws use the stream ``default_rng([s, 3])``, the same for every choice of seed s.

Everything is a function of the fitted surrogates and the seeds: a rerun gives the same
rows (:func:`outcomes_csv`, stored under results/surrogate/search/).
"""

from __future__ import annotations

import csv
import io
import multiprocessing
import time
from dataclasses import dataclass

import numpy as np

from reproduce.studies.surrogate.scenarios import SEEDS, Scenario
from reproduce.studies.surrogate.search import Task, chosen, run_search
from reproduce.studies.tuners.results import THRESHOLDS

SCORE_DRAWS = 200
_SCORE_STREAM = 3


@dataclass(frozen=True)
class Outcome:
    """One choice of one search seed."""

    choice: str
    seed: int
    evaluations: int  # wolves the search trained
    env_steps: float  # what they spent
    wolf: int         # the chosen wolf's index in (iteration, wolf) order
    fitness: float    # the chosen wolf's fitness in the search (its arm's return)
    score: float      # the chosen config's mean surrogate score
    p_solve: float    # the share of its score draws at or above the threshold
    first_learner: float  # env steps up to and with the search's first wolf whose evaluation
    #                       return (training return without one) reaches the threshold; NaN: none
    learners: int     # its wolves at or above the threshold


def score_target(task: Task) -> str:
    """"eval" where the group records an evaluation return, else "train"."""
    return "eval" if task.surrogates.get("eval") is not None else "train"


def _search_outcomes(scenario: Scenario, task: Task, arm, seed: int) -> list[Outcome]:
    """One search of `arm` with `seed`, and each of the scenario's choices drawn from it."""
    target = score_target(task)
    threshold = THRESHOLDS[scenario.env_id]
    names = [(name, select) for name, (kind, select) in scenario.choices.items() if kind == arm.kind]
    wolves = run_search(arm, task, seed)
    seen = wolves.returns(target)
    above = np.flatnonzero(seen >= threshold)
    first = float(np.cumsum(wolves.env_steps)[above[0]]) if above.size else float("nan")
    picks = [chosen(wolves, arm, select) for _, select in names]
    draws = task.surrogates[target].draws(wolves.x[picks], SCORE_DRAWS, np.random.default_rng([seed, _SCORE_STREAM]))
    fitness = wolves.returns(arm.fitness)
    return [Outcome(name, seed, len(wolves.train), float(wolves.env_steps.sum()), i, float(fitness[i]),
                    float(d.mean()), float((d >= threshold).mean()), first, int(above.size))
            for (name, _), i, d in zip(names, picks, draws)]


_SHARED: tuple = ()  # (scenario, task) for the worker processes, which fork with it


def _job(job) -> list[Outcome]:
    arm, seed = job
    return _search_outcomes(*_SHARED, arm, seed)


def run_scenario(scenario: Scenario, task: Task, seeds: int = SEEDS, methods=None,
                 progress=None, workers: int = 1) -> list[Outcome]:
    """Every choice of the scenario (its arms restricted to `methods` when given) over its
    seeds, in the scenario's choice order then seed order, the searches spread over
    `workers` processes (forked; the rows do not depend on how many). `progress(text)` hears
    one line per arm."""
    global _SHARED
    arms = [a for a in scenario.arms if not methods or a.method in methods]
    jobs = [(arm, seed) for arm in arms for seed in range(scenario.seeds(arm, seeds))]
    left = {arm.kind: scenario.seeds(arm, seeds) for arm in arms}
    out: list[Outcome] = []
    start = time.perf_counter()
    _SHARED = (scenario, task)
    pool = multiprocessing.get_context("fork").Pool(workers) if workers > 1 else None
    try:
        results = pool.imap(_job, jobs) if pool else map(_job, jobs)
        for (arm, _), rows in zip(jobs, results):
            out += rows
            left[arm.kind] -= 1
            if progress and not left[arm.kind]:
                progress(f"  {scenario.name} {arm.kind}: {scenario.seeds(arm, seeds)} searches done "
                         f"at {time.perf_counter() - start:.0f} s")
    finally:
        if pool:
            pool.terminate()
        _SHARED = ()
    order = {name: k for k, name in enumerate(scenario.choices)}
    return sorted(out, key=lambda o: (order[o.choice], o.seed))


COLUMNS = ("choice", "seed", "evaluations", "env_steps", "wolf", "fitness", "score", "p_solve",
           "first_learner", "learners")


def outcomes_csv(outcomes: list[Outcome]) -> str:
    """One row per choice and seed, numbers as repr (exact)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(COLUMNS)
    for o in outcomes:
        w.writerow([repr(v) if isinstance(v, float) else v for v in (getattr(o, c) for c in COLUMNS)])
    return buf.getvalue()


def by_choice(outcomes: list[Outcome]) -> dict[str, list[Outcome]]:
    found: dict[str, list[Outcome]] = {}
    for o in outcomes:
        found.setdefault(o.choice, []).append(o)
    return found
