"""The `reproduce search` command's options and the settings a search runs with: its
defaults, the search space (a file, or the one stored in search.json), the `--set`
overrides of the base config, and the check that a resumed search is given no setting
other than its own."""

from __future__ import annotations

import argparse
from typing import Any

from agents.engines import ENGINES, resolve_engine
from reproduce import argtypes
from reproduce.config import SCHEMA, ConfigError
from reproduce.search.wolf import FITNESS_EPISODES, FITNESSES

METHODS = {"gwo": "GWO", "random": "RandomSearch", "tpe": "TPESearch"}  # --method: its class
#: Each --method as tables and figures name it.
METHOD_LABELS = {"gwo": "GWO", "random": "random search", "tpe": "TPE"}
DEFAULTS = {"wolves": 20, "iterations": 100, "seed": 0, "method": "gwo",
            "max_episodes": None, "max_time_steps": None, "budget_env_steps": None,
            "schedule": None, "fitness": "train", "fitness_episodes": FITNESS_EPISODES,
            "fitness_seeds": 1}
#: What a stored search made before an option was added ran with, where its search.json
#: lacks the option (compared with a resume's flags; not written into its settings, since
#: wolves.csv's columns follow what search.json holds).
OLD_DEFAULTS = {"fitness_seeds": 1}
#: GWO's exploration schedules: a = 2 - 2t/T over --iterations T (the paper's), or
#: a = 2 (1 - S/N) over the env-step budget N (S: the env steps of the earlier iterations).
SCHEDULES = ("iterations", "budget")


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The `search` subcommand's options (defaults None: a resumed search keeps its own)."""
    p.add_argument("--env", required=True, metavar="ENV_ID", help="env id, e.g. RobotArm-v0")
    p.add_argument("--space", metavar="FILE", help="search space TOML (default: optimizer/space.toml)")
    p.add_argument("--wolves", type=argtypes.count, metavar="N", help="pack size (default 20)")
    p.add_argument("--iterations", type=argtypes.count, metavar="N", help="iterations (default 100)")
    p.add_argument("--max-episodes", type=argtypes.count, metavar="N",
                   help="cap on each wolf's training episodes (default: none)")
    p.add_argument("--max-time-steps", type=argtypes.count, metavar="T",
                   help="cap on each wolf's time steps per episode (default: none)")
    p.add_argument("--seed", type=argtypes.seed, metavar="S", help="search seed (default 0)")
    p.add_argument("--workers", type=argtypes.count, metavar="N",
                   help="parallel evaluations (default: the CPU count; ray with --address: "
                        "the cluster's CPUs)")
    p.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="local process pool (default) or Ray tasks")
    p.add_argument("--address", metavar="ADDR", help="Ray cluster to join, e.g. HOST:6379")
    p.add_argument("--method", choices=tuple(METHODS),
                   help="gwo (default), random, or tpe (Optuna's multivariate TPE with a median "
                        "pruner, a batch of --wolves trials per iteration)")
    p.add_argument("--budget-env-steps", type=argtypes.count, metavar="N",
                   help="stop before an iteration (batch) once the env steps of the evaluations "
                        "of all earlier iterations reach N (default: no such budget)")
    p.add_argument("--schedule", choices=SCHEDULES,
                   help="GWO's exploration factor a: iterations (default, the paper's a = 2 - 2t/T "
                        "over --iterations) or budget (a = 2(1 - S/N), S the env steps spent by the "
                        "earlier iterations of the --budget-env-steps N; the budget ends the search)")
    p.add_argument("--fitness", choices=FITNESSES,
                   help="what a wolf is scored by: train (default, the paper's: the mean episode "
                        "return of its training) or eval (the mean return of --fitness-episodes "
                        "noiseless episodes of 500 steps after its training, from fixed start "
                        "seeds that are not the protocol's); wolves.csv records both either way")
    p.add_argument("--fitness-episodes", type=argtypes.count, metavar="E",
                   help=f"evaluation episodes per wolf (default {FITNESS_EPISODES})")
    p.add_argument("--fitness-seeds", type=argtypes.count, metavar="K",
                   help="train each wolf K times, with seeds derived from its wolf seed; its "
                        "fitness, train_return and eval_return are the means over the K "
                        "trainings, each training's returns are kept in wolves.csv, and the "
                        "budget counts all K trainings' env steps (default 1; not with --method tpe)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="fix a config key of every wolf, as in `reproduce train`, e.g. --set "
                        "env_options.scale_obs=true (not a key the space searches)")
    p.add_argument("--engine", choices=ENGINES,
                   help="how each wolf trains, as in `reproduce train`: graph (whole episodes "
                        "per XLA call on the env's TF twin; the default where a twin exists) "
                        "or gym (the gymnasium reference loop)")
    p.add_argument("--out", metavar="SEARCH_DIR",
                   help="search directory (required, except with --estimate)")
    p.add_argument("--resume", action="store_true", help="continue the search in SEARCH_DIR")
    p.add_argument("--quiet", action="store_true", help="no budget line, progress or summary")
    p.add_argument("--estimate", type=argtypes.count, metavar="K",
                   help="train K fixed sample wolves and print the ETA of the search the other "
                        "flags describe; needs no --out and writes nothing")


def _load_space(path):
    from optimizer.space import SearchSpace

    try:
        space = SearchSpace.load(path)
    except ValueError as exc:
        raise ConfigError(" ".join(str(exc).split())) from None
    unknown = [n for n in space.names if n not in SCHEMA]
    if unknown:
        raise ConfigError(f"{space.source}: {unknown[0]!r} is not a config key; a search space "
                          f"may only name {', '.join(SCHEMA)}")
    return space


def _space_from_dict(data: dict):
    from optimizer.space import SearchSpace

    try:
        return SearchSpace.from_dict(data, source="search.json")
    except ValueError as exc:
        raise ConfigError(" ".join(str(exc).split())) from None


def resolve_settings(args, stored: dict | None) -> tuple[dict, Any]:
    """The search's settings and space: from the arguments, or (resume) the stored ones."""
    given = {k: getattr(args, k) for k in DEFAULTS}
    given["env_id"] = args.env
    if stored is None:
        settings = {k: (DEFAULTS[k] if v is None else v) for k, v in given.items()
                    if k != "env_id"}
        settings["env_id"] = args.env
        settings["sets"] = list(args.set)
        settings["engine"] = resolve_engine(args.env, args.engine)
        space = _load_space(args.space)
        settings["space_file"] = str(args.space) if args.space else "optimizer/space.toml"
        settings["space"] = space.to_dict()
        check_schedule(settings)
        return settings, space
    settings = dict(stored)
    settings.setdefault("engine", "gym")  # searches from before --engine trained with gym
    settings.setdefault("budget_env_steps", None)  # searches from before --budget-env-steps
    settings.setdefault("sets", [])  # and before --set
    settings.setdefault("schedule", "iterations" if settings.get("method") == "gwo" else None)
    settings.setdefault("fitness", "train")  # searches from before --fitness: the paper's,
    settings.setdefault("fitness_episodes", None)  # and no evaluation of their wolves
    given["engine"] = args.engine
    if args.set and list(args.set) != settings["sets"]:
        stored_sets = " ".join(f"--set {t}" for t in settings["sets"]) or "none"
        raise ConfigError(f"--set {' '.join(args.set)} differs from the search being resumed "
                          f"({stored_sets}); leave it out or start a new --out")
    for key, value in given.items():
        if value is not None and value != settings.get(key, OLD_DEFAULTS.get(key)):
            flag = "--env" if key == "env_id" else "--" + key.replace("_", "-")
            raise ConfigError(f"{flag} {value} differs from the search being resumed "
                              f"({settings.get(key, OLD_DEFAULTS.get(key))}); leave it out or "
                              "start a new --out")
    space = _space_from_dict(stored["space"])
    if args.space is not None and _load_space(args.space).to_dict() != stored["space"]:
        raise ConfigError(f"--space {args.space} differs from the space of the search being "
                          "resumed (stored in search.json); leave it out or start a new --out")
    return settings, space


def check_schedule(settings: dict) -> None:
    """Fill in a new search's schedule (GWO: "iterations" unless given; other methods have
    none) and refuse a schedule, or a --fitness-seeds, that cannot run (ConfigError)."""
    if settings["method"] == "tpe" and settings["fitness_seeds"] > 1:
        raise ConfigError("--fitness-seeds above 1 is not supported with --method tpe: its median "
                          "pruner stops one training by its reports; use gwo or random")
    if settings["method"] != "gwo":
        if settings["schedule"] is not None:
            raise ConfigError(f"--schedule is GWO's (its exploration factor a); --method "
                              f"{settings['method']} has no schedule, leave it out")
        return
    settings["schedule"] = settings["schedule"] or "iterations"
    if settings["schedule"] == "budget" and settings["budget_env_steps"] is None:
        raise ConfigError("--schedule budget needs --budget-env-steps N: its a = 2(1 - S/N) "
                          "falls with the env steps S spent out of N")


def apply_sets(base: dict, source: str | None, sets: list[str], space) -> tuple[dict, str | None]:
    """(the base config with every ``--set KEY=VALUE`` applied, its source described).
    A key the space searches is refused: the wolves' decoded values would override it."""
    from reproduce.config import ENV_OPTIONS, parse_override

    if not sets:
        return base, source
    raw = {k: (dict(v) if isinstance(v, dict) else v) for k, v in base.items()}
    for text in sets:
        key, value = parse_override(text)
        if key in space.names:
            raise ConfigError(f"--set {text}: {key} is searched (it is in the search space); "
                              "fix it by removing it from a copy of the space (--space)")
        if key.startswith(ENV_OPTIONS + "."):
            raw.setdefault(ENV_OPTIONS, {})[key.split(".", 1)[1]] = value
        else:
            raw[key] = value
    described = " ".join(f"--set {t}" for t in sets)
    return raw, f"{source} with {described}" if source else described
