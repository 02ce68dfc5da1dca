"""The settings a search runs with, resolved from its options (reproduce.search.schema):
a new search's defaults, the search space (a file, or the one stored in search.json), the
`--set` overrides of the base config, the check that a resumed search is given no setting
other than its own, and the task each wolf runs (:func:`wolf_task`)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from agents.engines import resolve_engine
from reproduce.config import SCHEMA, ConfigError
from reproduce.search.schema import DEFAULTS, SearchSettings, setting, stored_settings
from reproduce.search.wolf import WolfTask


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
        settings["space_file"] = str(args.space) if args.space else SearchSettings.space_file
        settings["space"] = space.to_dict()
        check_schedule(settings)
        return settings, space
    settings = stored_settings(stored)  # a search from before an option: what it ran with
    given["engine"] = args.engine
    if args.set and list(args.set) != settings["sets"]:
        stored_sets = " ".join(f"--set {t}" for t in settings["sets"]) or "none"
        raise ConfigError(f"--set {' '.join(args.set)} differs from the search being resumed "
                          f"({stored_sets}); leave it out or start a new --out")
    for key, value in given.items():
        if value is not None and value != setting(settings, key):
            raise ConfigError(f"{SearchSettings.flag(key)} {value} differs from the search being "
                              f"resumed ({setting(settings, key)}); leave it out or start a new --out")
    space = _space_from_dict(stored["space"])
    if args.space is not None and _load_space(args.space).to_dict() != stored["space"]:
        raise ConfigError(f"--space {args.space} differs from the space of the search being "
                          "resumed (stored in search.json); leave it out or start a new --out")
    return settings, space


def wolf_task(settings: Mapping[str, Any], config: dict, seed: int, fault: str | None = None,
              pruning: Mapping[str, Any] | None = None) -> WolfTask:
    """The task reproduce.search.wolf.evaluate_wolf runs for one wolf of the search `settings`
    describe (search.json's settings; a search from before an option gets what it ran with),
    with the optimizer's `pruning` (reports and thresholds) where it prunes."""
    return WolfTask(env_id=settings["env_id"], engine=setting(settings, "engine"), config=config,
                    seed=int(seed), fitness=setting(settings, "fitness"),
                    fitness_episodes=setting(settings, "fitness_episodes"),
                    fitness_seeds=int(setting(settings, "fitness_seeds")), fault=fault,
                    **(pruning or {}))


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
