"""`reproduce search ... --estimate K`: what the search the other flags describe would
cost on this machine, from K sample wolves trained for real, before committing hours to it.

The sample is fixed: K points of a Latin hypercube of the search space drawn from a fixed
seed (the same K always gives the same wolves), each capped by the search's budget and
trained by the search's own backend, workers and engine, costliest first. Their wall
times fit the cost model of reproduce.search.eta.cost (set-up, per-step overhead, FLOP rate),
and the search is then scheduled wolf by wolf across the workers, iteration barrier
included. Nothing is written into SEARCH_DIR.
"""

from __future__ import annotations

import math
import sys
import time

from reproduce.config import ConfigError
from reproduce.search.eta.cost import FUTURE_PACKS, SearchEta, lpt_order, sample_space
from reproduce.search.schema import setting
from reproduce.search.settings import wolf_task
from reproduce.search.wolf import evaluate_wolf, wolf_config, wolf_seed

ESTIMATE_SEED = 0x65737469    # the sample's Latin hypercube
ESTIMATE_ITERATION = 1_000_000  # sample wolf k trains with wolf_seed(search seed, this, k)


def sample_wolves(space, k: int) -> list[dict]:
    """The K decoded sample wolves of the estimate (always the same for the same K)."""
    return sample_space(space, k, ESTIMATE_SEED)


def _fmt(seconds: float) -> str:
    from reproduce.search.eta.cost import fmt_duration

    return fmt_duration(seconds)


def prepare(k: int, settings: dict, space, base: dict, dims: tuple[int, int], workers: int,
            max_tasks: int | None):
    """(SearchEta of the search `settings` describes, the K sample wolves' tasks, their
    (planned steps, FLOPs per step)), in sample order."""
    caps = (settings["max_episodes"], settings["max_time_steps"])
    eta = SearchEta(space, base, caps, *dims, settings["engine"], workers, settings["wolves"],
                    max_tasks, setting(settings, "fitness_seeds"))
    tasks, works = [], []
    for j, hp in enumerate(sample_wolves(space, k)):
        try:
            cfg = wolf_config(hp, base, *caps)
        except ConfigError:
            continue
        # the search's evaluation and --fitness-seeds trainings too, so that their cost is
        # in the sample's wall times
        tasks.append(wolf_task(settings, cfg, wolf_seed(settings["seed"], ESTIMATE_ITERATION, j)))
        works.append(eta.work(hp))
    if not tasks:
        raise ConfigError("no sample wolf makes a valid config with this space and base config")
    return eta, tasks, works


def train_sample(eta, tasks, works, backend, order: str = "lpt", log=None) -> dict:
    """Train the sample wolves on `backend`, costliest first (`order` "lpt", as the search
    does) or in sample order ("arrival", as searches did before); add each finished wolf
    to `eta`. Returns the totals."""
    idx = lpt_order([eta.cost(w) for w in works]) if order == "lpt" else list(range(len(tasks)))
    tasks, works = [tasks[i] for i in idx], [works[i] for i in idx]
    started = time.perf_counter()
    done = {"wolves": len(tasks), "failed": 0, "env_steps": 0, "train_s": 0.0, "flop": 0.0,
            "busy_s": 0.0, "setup_s": []}
    for n, (i, outcome) in enumerate(backend.map_unordered(evaluate_wolf, tasks), start=1):
        res = outcome.value if outcome.ok else None
        if res is None or res["status"] != "ok":
            done["failed"] += 1
            continue
        setup = res["setup_s"] if math.isfinite(res["setup_s"]) else 0.0
        eta.add(works[i], res["env_steps"], res["wall_s"], setup)
        done["env_steps"] += res["env_steps"]
        done["train_s"] += res["wall_s"] - setup
        done["busy_s"] += res["wall_s"]
        done["flop"] += res["env_steps"] * works[i][1]
        done["setup_s"].append(setup)
        if log:
            log(f"estimate: {n}/{len(tasks)} wolves, {res['env_steps']:,} env steps in "
                f"{res['wall_s']:.1f} s ({setup:.1f} s set-up)")
    done["wall_s"] = time.perf_counter() - started
    return done


def paper_eta(eta, settings: dict) -> tuple[float, float]:
    """(wall seconds, worker utilisation) of the whole search `settings` describes, from
    the fitted model and packs drawn from the space."""
    return eta.remaining([], settings["iterations"], fresh=True), eta.future_schedule().utilisation


def run_estimate(k: int, settings: dict, space, base: dict, backend, dims: tuple[int, int],
                 max_tasks: int | None, quiet: bool = False) -> int:
    """Train the K sample wolves, print the measured rates and the search's ETA; 0 if at
    least one wolf trained, else 1."""
    workers = min(backend.concurrency, settings["wolves"])
    eta, tasks, works = prepare(k, settings, space, base, dims, workers, max_tasks)

    def log(message):
        if not quiet:
            print(message, file=sys.stderr, flush=True)

    log(f"estimate: training {len(tasks)} sample wolves with {workers} {backend.name} "
        f"worker(s) and the {settings['engine']} engine")
    done = train_sample(eta, tasks, works, backend, "lpt", log)
    if not eta.samples:
        print("error: every sample wolf failed; no estimate", file=sys.stderr)
        return 1
    model = eta.model
    limit = settings.get("budget_env_steps")
    needed = eta.iterations_to_budget(limit) if limit is not None else None
    runs = settings if needed is None else {**settings,
                                            "iterations": min(settings["iterations"], needed)}
    n = runs["wolves"] * runs["iterations"]
    seconds, busy = paper_eta(eta, runs)
    caps_s = ", ".join(f"--{key.replace('_', '-')} {settings[key]}"
                       for key in ("max_episodes", "max_time_steps") if settings[key] is not None)
    print(f"measured: {len(eta.samples)} sample wolves ({done['failed']} failed) trained "
          f"{done['env_steps']:,} env steps in {_fmt(done['wall_s'])} wall: "
          f"{done['env_steps'] / done['train_s']:,.0f} env steps/s and "
          f"{done['flop'] / done['train_s'] / 1e9:.1f} GFLOP/s per worker while training, "
          f"{model.setup_s:.1f} s set-up per wolf")
    print(f"model: {model.describe()}")
    if needed is not None:
        per = eta.env_steps_per_iteration()
        print(f"budget: about {per:,.0f} env steps per iteration ({settings['wolves']} wolves "
              f"drawn from the space, {model.steps_ratio:.0%} of their planned steps trained as "
              f"measured), so the first {needed} iterations are expected to reach "
              f"--budget-env-steps {limit:,}"
              + ("; --iterations " + str(settings["iterations"]) + " ends the search before that"
                 if settings["iterations"] < needed else
                 f"; GWO's --schedule iterations (a from 2 to 0 over --iterations) ends with the "
                 f"budget for --iterations {needed}, and --schedule budget (a from 2 to 0 over the "
                 f"budget) runs about {needed} iterations with any --iterations >= {needed}"))
    print(f"ETA: {_fmt(seconds)} for {n} evaluations ({runs['wolves']} wolves x "
          f"{runs['iterations']} iterations, {caps_s or 'uncapped'}) with {workers} "
          f"{backend.name} worker(s) and the {settings['engine']} engine; workers busy "
          f"{busy:.0%} across the iteration barrier (wolves drawn from the space, "
          f"{FUTURE_PACKS} packs)")
    return 0
