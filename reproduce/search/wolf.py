"""One wolf of a hyperparameter search: its config, its seed, and its fitness.

This module's one job is evaluating a single wolf, the same way in every backend and
worker process: the decoded hyperparameters are merged into a base config, capped by
the search's budget and validated (:func:`wolf_config`); then :func:`evaluate_wolf`
trains DDPG with the task's engine, built by ``agents.engines.make_engine`` -- the code
of ``reproduce train --engine graph|gym`` -- runs E noiseless evaluation episodes of its
actor on the same engine (:func:`fitness_evaluation`: protocol length, fixed start
seeds of their own), and returns both numbers: ``train_return``, the mean episode
return over the whole training (the paper's fitness, docs/REPRODUCTION.md section 4),
and ``eval_return``, the evaluation's mean return; the search's ``--fitness`` says
which of the two is the fitness. Under ``--fitness-seeds K`` a wolf trains K times with
seeds derived from its wolf seed (:func:`training_seeds`), and its numbers are the means
over the K trainings, each training's returns kept beside them (:func:`evaluate_wolf`).
It also returns the CPU record of the worker, the seconds its set-up took (building
the agent and, for the graph engine, compiling its XLA program) and those of the
evaluation. A TPE wolf also reports its fitness so far every 10% of its episodes (under
``--fitness eval`` an evaluation of the actor then) and stops training when the median
pruner's rule, applied to thresholds the driver computed from earlier batches
(``optimizer.tpe``), prunes it.

A training that raises, or whose losses turn NaN/inf (``TrainingDiverged``), or whose
mean return is not finite, is a failed evaluation: ``status`` is ``"failed: <reason>"``
and ``fitness`` is ``-inf``, the worst value for a maximisation (GWO never picks it as a
leader). Nothing here writes files; the driver (``reproduce.search``) records results.

TensorFlow is imported lazily, so a worker can limit TF's threads (:data:`THREAD_ENV`,
:func:`init_worker`) before TF loads.

Test hook (faults): a task's ``fault`` field, which the driver fills from the
``REPRODUCE_SEARCH_FAULTS`` environment variable (see ``reproduce.search``), makes the
evaluation ``raise`` an exception, ``nan`` (the critic's weights are set to NaN once the
engine is built, so its losses are NaN from the first gradient step and the training
diverges for real, in either engine), ``die`` (the worker process exits at once, every
attempt), or ``die-once:PATH`` (exits the first time, creating PATH; succeeds on the
retry).
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from agents import TF_ENV_DEFAULTS
from optimizer.tpe import pruned_at, report_episodes
from reproduce.config import ConfigError, load_preset, preset_names, validate
from reproduce.run.evaluate import PROTOCOL_TIME_STEPS
from reproduce.search.searchdir import PRUNED_STATUS

#: Environment of every search worker, applied before TensorFlow loads: one thread
#: each for TF's intra- and inter-op pools (and for BLAS/OpenMP), so that parallel
#: workers don't fight over the cores.
THREAD_ENV = {
    **TF_ENV_DEFAULTS,
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "PYGAME_HIDE_SUPPORT_PROMPT": "1",
    "SDL_VIDEODRIVER": "dummy",
    "SDL_AUDIODRIVER": "dummy",
}

BASE_PRESET = "ddpg"
#: The evaluation's episode length: the protocol's, whatever length the wolf trained with.
FITNESS_TIME_STEPS = PROTOCOL_TIME_STEPS
#: The evaluation's first start seed (episode k: FITNESS_SEED + k), for every env; the
#: protocol's seeds start at 1,000,000, 2,000,000 or 3,000,000 and run for 30 episodes.
FITNESS_SEED = 4_000_000
FAULTS = ("raise", "nan", "die", "die-once")
WORST_FITNESS = -math.inf
#: The returns and evaluation cost of a wolf that never trained or whose worker died.
UNEVALUATED = {"train_return": math.nan, "eval_return": math.nan, "eval_env_steps": 0, "eval_s": 0.0}


def init_worker() -> None:
    """Once per worker process: apply THREAD_ENV defaults, load TF with 1+1 threads."""
    for key, value in THREAD_ENV.items():
        os.environ.setdefault(key, value)
    import tensorflow as tf

    import agents  # noqa: F401  (TF environment defaults)

    tf.config.threading.set_intra_op_parallelism_threads(1)
    tf.config.threading.set_inter_op_parallelism_threads(1)
    # a reused worker builds many agents; TF's retracing warning about it is expected
    tf.get_logger().setLevel("ERROR")


def wolf_seed(search_seed: int, iteration: int, wolf: int) -> int:
    """The training seed of wolf ``wolf`` in ``iteration`` (any backend, any worker)."""
    state = np.random.SeedSequence([int(search_seed), int(iteration), int(wolf)])
    return int(state.generate_state(1)[0])


def base_config(env_id: str) -> tuple[dict, str | None]:
    """(raw base config, its source): the env's ``ddpg`` preset when it has one, else {}.

    The base supplies what the search space does not decode -- with the packaged
    space only ``env_options`` (RobotArm-v0's ``score_limit = "none"``) -- while the
    non-searched keys with schema defaults (noise_type, ou_theta, ou_dt) keep them.
    """
    if BASE_PRESET in preset_names():
        try:
            return load_preset(BASE_PRESET, env_id), f"preset {BASE_PRESET!r}"
        except ConfigError:
            pass
    return {}, None


def wolf_config(hparams: Mapping[str, Any], base: Mapping[str, Any],
                max_episodes: int | None = None, max_time_steps: int | None = None,
                source: str = "the search") -> dict:
    """Validated run config: ``base`` updated with ``hparams``, then capped by the budget.

    Raises ConfigError (from ``reproduce.config.validate``) for an unusable config.
    """
    raw = {k: (dict(v) if isinstance(v, dict) else v) for k, v in base.items()}
    for key, value in hparams.items():
        raw[key] = list(value) if isinstance(value, (list, tuple)) else value
    for key, cap in (("episodes", max_episodes), ("time_steps", max_time_steps)):
        if cap is not None and key in raw and isinstance(raw[key], int):
            raw[key] = min(raw[key], int(cap))
        elif cap is not None and key not in raw:
            raw[key] = int(cap)
    return validate(raw, source)


def env_dims(env_id: str, space, base: Mapping[str, Any], caps: tuple = (None, None)) -> tuple[int, int]:
    """(observation size, action size) of `env_id` with the env options the search's wolves
    train with (its space's centre wolf on `base`, under `caps`). ConfigError if that
    config is unusable, envs.make.EnvError if the env is."""
    from envs.make import make_env

    probe = wolf_config(space.decode(np.full(space.dims, 0.5)), base, *caps)
    env = make_env(env_id, 1, env_options=probe["env_options"])
    try:
        return env.observation_space.shape[0], env.action_space.shape[0]
    finally:
        env.close()


def _apply_fault(fault: str | None) -> None:
    if not fault:
        return
    kind, _, arg = fault.partition(":")
    if kind == "die":
        os._exit(70)
    if kind == "die-once" and arg and not os.path.exists(arg):
        with open(arg, "w") as fh:
            fh.write("died once\n")
        os._exit(70)
    if kind == "raise":
        raise RuntimeError("injected fault (REPRODUCE_SEARCH_FAULTS)")


def _poison_critic(engine) -> None:
    """The ``nan`` fault: every critic weight of the engine's agent becomes NaN."""
    for var in engine.agent.critic.weights:
        var.assign(np.full(var.shape, np.nan, dtype=var.dtype))


def training_seeds(seed: int, trainings: int = 1) -> list[int]:
    """The training seeds of a wolf with wolf seed `seed` under ``--fitness-seeds K``:
    training 0 uses the wolf seed itself (so K = 1 is the single training of every search),
    training k >= 1 uses ``SeedSequence([seed, k]).generate_state(1)[0]``."""
    seeds = [int(seed)]
    for k in range(1, int(trainings)):
        seeds.append(int(np.random.SeedSequence([int(seed), k]).generate_state(1)[0]))
    return seeds


@dataclass(frozen=True)
class WolfTask:
    """One wolf's work as a worker runs it (picklable, for local processes and Ray); built
    from a search's settings by reproduce.search.settings.wolf_task, one way for the driver,
    ``--estimate`` and ``verify``.

    ``engine``: "graph" or "gym" (agents.engines.resolve_engine); ``config``: validated, from
    :func:`wolf_config`; ``fitness``: "train" or "eval" (:data:`FITNESSES`);
    ``fitness_episodes``: E, the noiseless episodes of :func:`fitness_evaluation` (None: no
    evaluation, as searches made before ``--fitness``); ``fitness_seeds``: K trainings
    (:func:`training_seeds`); ``fault``: a test hook; for a TPE wolf ``reports`` (how many
    intermediate reports, one every 1/reports of its episodes; Optuna's steps 1..reports)
    and ``thresholds`` (the median pruner's threshold per step,
    ``optimizer.tpe.median_thresholds``; None: never pruned)."""

    env_id: str
    engine: str
    config: dict
    seed: int
    fitness: str = "train"
    fitness_episodes: int | None = None
    fitness_seeds: int = 1
    fault: str | None = None
    reports: int | None = None
    thresholds: list | None = None


def evaluate_wolf(task: WolfTask) -> dict:
    """Train DDPG for one wolf ``task.fitness_seeds`` = K times, with the seeds
    :func:`training_seeds` derives from ``task.seed``, and return the mean of the
    trainings' results (:func:`_mean_of_trainings`) with this worker's CPU record (``cpu``).

    With K = 1 it is :func:`evaluate_training` of the wolf seed, plus ``cpu``. With K > 1 the
    trainings run one after another in this worker, and the first failed one ends the wolf.
    """
    from reproduce.run.manifest import cpu

    seeds = training_seeds(task.seed, task.fitness_seeds)
    if len(seeds) == 1:
        out = evaluate_training(task)
    else:
        results = []
        for seed in seeds:
            results.append(evaluate_training(replace(task, seed=seed)))
            if results[-1]["status"].startswith("failed"):
                break
        out = _mean_of_trainings(results, seeds)
    out["cpu"] = cpu()
    return out


def _mean_of_trainings(results: list[dict], seeds: list[int]) -> dict:
    """One wolf's result from its K trainings' (:func:`evaluate_training`), in seed order:

    * ``fitness``, ``train_return``, ``eval_return``: the means over the K trainings,
      ``sum(values) / K`` in seed order (so a wolf's fitness is the mean of its trainings'
      fitnesses);
    * ``train_returns``, ``eval_returns``: each training's value, in seed order;
    * ``env_steps``, ``eval_env_steps``, ``eval_s``, ``wall_s``, ``setup_s``: sums over the
      trainings run; ``episodes``: the episodes each training completed (the last one's);
    * ``status``: ``ok`` if every training is, else the first failed training's status
      naming it (``failed: training k (seed S): ...``) and fitness -inf; the trainings
      after it were not run.
    """
    k = len(seeds)
    out = {"status": "ok", "episodes": results[-1]["episodes"],
           "train_returns": [r["train_return"] for r in results],
           "eval_returns": [r["eval_return"] for r in results]}
    for key in ("env_steps", "eval_env_steps", "eval_s", "wall_s", "setup_s"):
        out[key] = sum(r[key] for r in results)
    failed = [(j, r) for j, r in enumerate(results) if r["status"].startswith("failed")]
    if failed:
        j, r = failed[0]
        out.update({"status": f"failed: training {j} (seed {seeds[j]}): "
                              f"{r['status'].removeprefix('failed: ')}",
                    "fitness": WORST_FITNESS, "train_return": math.nan, "eval_return": math.nan})
        return out
    for key in ("fitness", "train_return", "eval_return"):
        out[key] = float(sum(r[key] for r in results) / k)
    return out


def evaluate_training(task: WolfTask) -> dict:
    """Train DDPG once for one wolf with ``task.seed`` (its other trainings are not run:
    :func:`evaluate_wolf` runs those), evaluate its actor, and return its fitness and the
    budget used.

    Returns a dict with ``status`` ("ok", "pruned" or "failed: ..."), ``fitness`` (-inf when
    failed; else ``train_return`` or ``eval_return``, by ``fitness``), ``train_return`` (the
    mean episode return of the training, of the episodes trained when pruned),
    ``eval_return`` (the mean return of the E evaluation episodes after the training, or
    where it was pruned; nan without an evaluation), ``eval_env_steps`` and ``eval_s`` (their
    env steps and seconds, compile included; not in ``env_steps`` or the budget),
    ``episodes`` (completed), ``env_steps`` (of the training), ``wall_s`` (everything),
    ``setup_s`` (of that, the time before the first episode: building the engine and
    compiling it) and, with ``reports``, ``reports``: the fitness so far at each step
    reached (the training's mean return so far, or under "eval" an evaluation then).
    """
    import keras

    from agents.engines import make_engine

    started = time.perf_counter()
    cfg, seed, fault = task.config, int(task.seed), task.fault
    reports, thresholds = task.reports, task.thresholds
    fitness_kind, eval_episodes = task.fitness, task.fitness_episodes
    episodes, steps, total, setup_s = 0, 0, 0.0, math.nan
    evals: dict[int, tuple[float, int, float]] = {}  # episodes trained -> (mean, steps, s)
    values: list[float] = []
    pruned = False
    status = "ok"
    engine = None

    def evaluated() -> float:
        """The evaluation of the actor as it is now, after `episodes` episodes (once each)."""
        if episodes not in evals:
            evals[episodes] = fitness_evaluation(engine, eval_episodes)
        return evals[episodes][0]

    try:
        _apply_fault(fault)
        keras.backend.clear_session()  # free the previous wolf's models in this worker
        engine = make_engine(task.engine, task.env_id, cfg, seed)
        if fault == "nan":
            _poison_critic(engine)
        engine.compile()  # as reproduce.run.train_run does before training
        setup_s = time.perf_counter() - started
        if reports is None:
            for result in engine.train(cfg["episodes"]):
                episodes += 1
                steps += result.steps
                total += float(result.ret)
        else:  # a TPE wolf: reports its fitness so far, and stops where it is pruned
            stops = report_episodes(cfg["episodes"], int(reports))
            for result in _train_to_stops(engine, cfg["episodes"], stops):
                episodes += 1
                steps += result.steps
                total += float(result.ret)
                while len(values) < len(stops) and stops[len(values)] == episodes:
                    values.append(evaluated() if fitness_kind == "eval" else total / episodes)
                    if pruned_at(values, thresholds) is not None:
                        break
                if pruned_at(values, thresholds) is not None:
                    pruned = True
                    break
        train_return = total / episodes if episodes else math.nan
        eval_return = evaluated() if eval_episodes is not None and episodes else math.nan
        fitness = eval_return if fitness_kind == "eval" else train_return
        if not math.isfinite(fitness):
            status = f"failed: non-finite mean {'evaluation ' if fitness_kind == 'eval' else ''}return ({fitness})"
        elif pruned:
            status = PRUNED_STATUS
    except Exception as exc:  # recorded as a failed wolf; the search goes on
        status = "failed: " + " ".join(f"{type(exc).__name__}: {exc}".split())
        train_return = total / episodes if episodes else math.nan
        eval_return = math.nan
    finally:
        if engine is not None:
            engine.close()
    if status.startswith("failed"):
        fitness = WORST_FITNESS
    out = {"status": status, "fitness": float(fitness), "train_return": float(train_return),
           "eval_return": float(eval_return),
           "eval_env_steps": sum(e[1] for e in evals.values()),
           "eval_s": sum(e[2] for e in evals.values()), "episodes": episodes,
           "env_steps": steps, "wall_s": time.perf_counter() - started,
           "setup_s": setup_s}
    if reports is not None:
        out["reports"] = values
    return out


def fitness_evaluation(engine, episodes: int) -> tuple[float, int, float]:
    """(mean return, env steps, seconds) of `episodes` noiseless episodes of the engine's
    actor, each FITNESS_TIME_STEPS long (MountainCar still ends at the goal), from the fixed
    start seeds FITNESS_SEED + k: the same for every wolf of every search, and never the
    protocol's (reproduce.run.evaluate). On the graph engine all episodes are one call."""
    start = time.perf_counter()
    rows = engine.evaluate(int(episodes), FITNESS_SEED, FITNESS_TIME_STEPS)
    mean = sum(r["return"] for r in rows) / len(rows)
    return mean, sum(int(r["steps"]) for r in rows), time.perf_counter() - start


def _train_to_stops(engine, episodes: int, stops: list[int]):
    """The engine's episode results, one by one, never training an episode past the next
    stop before the caller has taken the stop's result: the gym engine's generator trains
    lazily, one episode per step; the graph engine trains several episodes per XLA call,
    so it is called once per stretch between stops (its results do not depend on where
    the calls are cut; tests/agents/test_graph_engine.py)."""
    if engine.episodes_per_call == 1:
        yield from engine.train(episodes)
        return
    done = 0
    for stop in sorted(set(stops) | {episodes}):
        if stop > done:
            yield from engine.train(stop, start_episode=done)
            done = stop
