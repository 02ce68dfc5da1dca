"""The real comparisons the surrogate searches stand in for: each round of the tuner study
(reproduce/studies/tuners/plan.py) as a :class:`Scenario`, with the round's budget in env
steps, pack, search kinds (method, schedule, fitness, trainings per wolf), selection rules
and comparisons, and a CMA-ES arm under each fitness the round tunes for.

* ``mountaincar-20m``: MountainCar's three rounds at 20 M env steps (the first: GWO on the
  iterations schedule, random search, TPE; the second: GWO on the budget schedule, every
  method under eval fitness; random search under eval fitness over 3 trainings per wolf).
* ``robot-scaled-20m``: 2DRobot with the scaled observation at 20 M (the first round). Its
  searches record no evaluation return, so its configs are scored by training return.
* ``robot-paper-160m``: the paper's own 2DRobot at 160 M, 20 wolves a pack: the paper-scale
  GWO search (its --wolves and --iterations, read at 160 M), random search and TPE, and the
  random and TPE searches' best wolves by evaluation return.
* ``robot-paper-20m``: the paper's own 2DRobot at 20 M, the six kinds of that round and
  random search's best wolf by evaluation return.

The two paper-2DRobot scenarios also run their GWO arm and random search (the control) with
the cube reflected, all of it and a random half of its coordinates (search.py).
"""

from __future__ import annotations

from dataclasses import dataclass

from reproduce.results.tree import load_search
from reproduce.search.schema import DEFAULTS
from reproduce.studies.surrogate.search import BOUND, Arm
from reproduce.studies.tuners.plan import FULL, MC_X3, PAPER_OBS, PAPER_OBS_20M, ROUND2, SELECTED_BY, TunerPlan

MC, ROBOT = "MountainCarContinuous-v0", "RobotArm-v0"
BY_EVAL = "-" + SELECTED_BY["eval_return"]  # a selection's suffix: random-by-eval


#: Search seeds per arm; TPE at a budget above SLOW_BUDGET gets TPE_SEEDS (its sampler's time
#: per trial grows with the trials: its 30 searches at 160 M take longer than every other arm's
#: 100 searches together)
SEEDS, TPE_SEEDS, SLOW_BUDGET = 100, 30, 50_000_000


@dataclass(frozen=True)
class Scenario:
    """One budget and pack on one surrogate group: its arms (reflected ones included), the
    configs chosen from them (`choices`: name -> (arm kind, "eval" for the best by evaluation
    return, or None for the best by fitness)), the comparisons (choice, choice) and the
    tuner study's rounds (TunerPlan) whose held-out runs give the real verdicts."""

    name: str
    title: str
    group: str
    env_id: str
    budget: int
    wolves: int
    arms: tuple
    choices: dict
    comparisons: tuple
    plans: tuple

    def seeds(self, arm: Arm, seeds: int = SEEDS) -> int:
        """The search seeds (0 .. n-1) the arm runs with."""
        return min(seeds, TPE_SEEDS) if arm.method == "tpe" and self.budget > SLOW_BUDGET else seeds


def _reflect(arms: list[Arm], kinds: tuple) -> list[Arm]:
    """The arms, then those of `kinds` with the cube reflected, all of it and a random half."""
    return arms + [Arm(a.method, a.fitness, a.schedule, a.fitness_seeds, a.iterations, r)
                   for a in arms if a.kind in kinds for r in ("all", "random")]


def _arms(plan: TunerPlan, env_id: str, stored_iterations: dict) -> list[Arm]:
    out = []
    for method, schedule, fitness, k in plan.kinds():
        iterations = plan.iterations.get((method, env_id)) or stored_iterations[method]
        out.append(Arm(method, fitness, schedule, k, iterations if schedule != "budget" else BOUND))
    return out


def _with_cmaes(arms: list[Arm]) -> tuple:
    fitnesses = sorted({a.fitness for a in arms}, key=("train", "eval").index)
    return tuple(arms + [Arm("cmaes", f) for f in fitnesses])


def _choices(arms, selected: tuple = ()) -> dict:
    out = {a.kind: (a.kind, None) for a in arms}
    out.update({kind + BY_EVAL: (kind, "eval") for kind in selected})
    return out


def _stored_iterations(results, plan: TunerPlan, env_id: str) -> dict:
    """method -> --iterations of the stored searches a plan reads instead of running (where
    one is not under `results`, `reproduce search`'s default, the paper's 100)."""
    out = {}
    for kind, folder in plan.stored.items():
        log = load_search(results, env_id, folder)
        out[kind] = int(log.settings["iterations"]) if log is not None else int(DEFAULTS["iterations"])
    return out


def scenarios(results) -> list[Scenario]:
    """The four scenarios (see the module), from the tuner study's plans and, for a round
    that reads a stored search, that search's settings under `results`."""
    mc = [*_arms(FULL, MC, {}), *_arms(ROUND2, MC, {}), *_arms(MC_X3, MC, {})]
    robot_scaled = _arms(FULL, ROBOT, {})
    paper = _arms(PAPER_OBS, ROBOT, _stored_iterations(results, PAPER_OBS, ROBOT))
    paper20 = _arms(PAPER_OBS_20M, ROBOT, {})
    mc_cmp = (*FULL.comparisons, *ROUND2.comparisons, *MC_X3.comparisons, ("cmaes", "gwo"),
              ("cmaes-eval", "gwo-budget-eval"))
    paper_cmp = (*PAPER_OBS.comparisons, ("cmaes", "gwo"))
    paper20_cmp = (*PAPER_OBS_20M.comparisons, ("cmaes", "gwo-budget"), ("cmaes-eval", "gwo-budget-eval"))
    mc = _with_cmaes(mc)
    robot_scaled = _with_cmaes(robot_scaled)
    paper = _reflect(list(_with_cmaes(paper)), ("gwo", "random"))
    paper20 = _reflect(list(_with_cmaes(paper20)), ("gwo-budget", "random"))
    paper_cmp += (("gwo", "gwo-reflected"), ("gwo", "gwo-reflected-random"),
                  ("random", "random-reflected"), ("random", "random-reflected-random"))
    paper20_cmp += (("gwo-budget", "gwo-budget-reflected"), ("gwo-budget", "gwo-budget-reflected-random"),
                    ("random", "random-reflected"), ("random", "random-reflected-random"))
    return [
        Scenario("mountaincar-20m", "MountainCar at 20 M env steps, 10 wolves a pack", MC, MC,
                 FULL.budget_env_steps, FULL.wolves, mc, _choices(mc), mc_cmp, (FULL, ROUND2, MC_X3)),
        Scenario("robot-scaled-20m", "2DRobot (scaled observation) at 20 M env steps, 10 wolves a pack",
                 "RobotArm-v0-scaled", ROBOT, FULL.budget_env_steps, FULL.wolves, robot_scaled,
                 _choices(robot_scaled), (*FULL.comparisons, ("cmaes", "gwo")), (FULL,)),
        Scenario("robot-paper-160m", "2DRobot (paper's observation) at 160 M env steps, 20 wolves a pack",
                 ROBOT, ROBOT, PAPER_OBS.budget_env_steps, PAPER_OBS.wolves, tuple(paper),
                 _choices(paper, ("random", "tpe")), paper_cmp, (PAPER_OBS,)),
        Scenario("robot-paper-20m", "2DRobot (paper's observation) at 20 M env steps, 10 wolves a pack",
                 ROBOT, ROBOT, PAPER_OBS_20M.budget_env_steps, PAPER_OBS_20M.wolves, tuple(paper20),
                 _choices(paper20, ("random",)), paper20_cmp, (PAPER_OBS_20M,)),
    ]
