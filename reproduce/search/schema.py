"""The settings a search runs with, one field per option: the schema every part of a search
reads its options from (flag, default, help text, the value an older search.json implies),
the `reproduce search` arguments it generates, and the command line that runs a search.
A new option is one field here (its flag, default, help and old value), beside the code
that reads it."""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any

from agents.engines import ENGINES
from reproduce import argtypes

#: A wolf's fitness: "train", its training's mean episode return (the paper's), or
#: "eval", the mean return of FITNESS_EPISODES noiseless episodes after its training.
FITNESSES = ("train", "eval")
FITNESS_EPISODES = 10
METHODS = {"gwo": "GWO", "random": "RandomSearch", "tpe": "TPESearch"}  # --method: its class
#: Each --method as tables and figures name it.
METHOD_LABELS = {"gwo": "GWO", "random": "random search", "tpe": "TPE"}
#: GWO's exploration schedules: a = 2 - 2t/T over --iterations T (the paper's), or
#: a = 2 (1 - S/N) over the env-step budget N (S: the env steps of the earlier iterations).
SCHEDULES = ("iterations", "budget")
_ABSENT = object()  # an option every stored search records


def _schedule_before_option(settings: Mapping[str, Any]) -> str | None:
    """What a search from before --schedule ran with: GWO the paper's iteration schedule."""
    return "iterations" if settings.get("method") == "gwo" else None


def _option(default, help: str, *, old=_ABSENT, keep_old: bool = True, type=None, choices=None,
            metavar=None, flag=None):
    """A setting's field: `default` for a new search; `old`, what a stored search whose
    search.json lacks the key ran with (an option added later); `keep_old`: whether a resume
    writes that value into its settings (not where the key decides wolves.csv's columns)."""
    return field(default=default, metadata={
        "help": help, "old": old, "keep_old": keep_old, "type": type, "choices": choices,
        "metavar": metavar, "flag": flag})


@dataclass(frozen=True)
class SearchSettings:
    """The settings a search runs with, one field per `reproduce search` option that
    search.json stores: each field's metadata holds its flag, its help text and the value an
    older search.json that lacks it implies. From it come the options' argparse arguments
    (:func:`add_arguments`), a new search's defaults, the resume check
    (:func:`resolve_settings`), the command line that runs a search (:func:`search_argv`)
    and the value of an option an older search never recorded (:func:`setting`).

    `env_id`, `sets`, `engine` and `space_file` come from --env, --set, --engine and
    --space; search.json keeps the settings as a dict in this field order, followed by the
    space itself (`space`)."""

    wolves: int = _option(20, "pack size (default 20)", type=argtypes.count, metavar="N")
    iterations: int = _option(100, "iterations (default 100)", type=argtypes.count, metavar="N")
    seed: int = _option(0, "search seed (default 0)", type=argtypes.seed, metavar="S")
    method: str = _option(
        "gwo", "gwo (default), random, or tpe (Optuna's multivariate TPE with a median pruner, "
               "a batch of --wolves trials per iteration)", choices=tuple(METHODS))
    max_episodes: int | None = _option(None, "cap on each wolf's training episodes (default: none)",
                                       type=argtypes.count, metavar="N")
    max_time_steps: int | None = _option(
        None, "cap on each wolf's time steps per episode (default: none)", type=argtypes.count,
        metavar="T")
    budget_env_steps: int | None = _option(
        None, "stop before an iteration (batch) once the env steps of the evaluations of all "
              "earlier iterations reach N (default: no such budget)", old=None,
        type=argtypes.count, metavar="N")
    schedule: str | None = _option(
        None, "GWO's exploration factor a: iterations (default, the paper's a = 2 - 2t/T over "
              "--iterations) or budget (a = 2(1 - S/N), S the env steps spent by the earlier "
              "iterations of the --budget-env-steps N; the budget ends the search)",
        old=_schedule_before_option, choices=SCHEDULES)
    fitness: str = _option(
        "train", "what a wolf is scored by: train (default, the paper's: the mean episode return "
                 "of its training) or eval (the mean return of --fitness-episodes noiseless "
                 "episodes of 500 steps after its training, from fixed start seeds that are not "
                 "the protocol's); wolves.csv records both either way", old="train",
        choices=FITNESSES)
    fitness_episodes: int | None = _option(
        FITNESS_EPISODES, f"evaluation episodes per wolf (default {FITNESS_EPISODES})", old=None,
        type=argtypes.count, metavar="E")
    fitness_seeds: int = _option(
        1, "train each wolf K times, with seeds derived from its wolf seed; its fitness, "
           "train_return and eval_return are the means over the K trainings, each training's "
           "returns are kept in wolves.csv, and the budget counts all K trainings' env steps "
           "(default 1; not with --method tpe)", old=1, keep_old=False, type=argtypes.count,
        metavar="K")
    env_id: str = _option(None, "env id, e.g. RobotArm-v0", metavar="ENV_ID", flag="--env")
    sets: tuple[str, ...] = _option(
        (), "fix a config key of every wolf, as in `reproduce train`, e.g. --set "
            "env_options.scale_obs=true (not a key the space searches)", old=[], metavar="KEY=VALUE",
        flag="--set")
    engine: str | None = _option(
        None, "how each wolf trains, as in `reproduce train`: graph (whole episodes per XLA call "
              "on the env's TF twin; the default where a twin exists) or gym (the gymnasium "
              "reference loop)", old="gym", choices=ENGINES)
    space_file: str = _option("optimizer/space.toml", "search space TOML (default: "
                              "optimizer/space.toml)", metavar="FILE", flag="--space")

    @staticmethod
    def flag(name: str) -> str:
        """The option that sets field `name`: --env for env_id, --fitness-seeds for fitness_seeds."""
        return _FIELDS[name].metadata["flag"] or "--" + name.replace("_", "-")


_FIELDS = {f.name: f for f in fields(SearchSettings)}
_DEST = {"env_id": "env", "sets": "set", "space_file": "space"}  # args.env, args.set, args.space
#: A new search's value of every setting the driver fills from the options.
DEFAULTS = {name: f.default for name, f in _FIELDS.items()
            if name not in ("env_id", "sets", "engine", "space_file")}


def setting(settings: Mapping[str, Any], name: str):
    """A stored search's setting `name`, or, where its search.json predates the option, the
    value it ran with."""
    if name in settings:
        return settings[name]
    old = _FIELDS[name].metadata["old"]
    if old is _ABSENT:
        raise KeyError(f"search settings lack {name!r}")
    return _old_value(name, old, settings)


def stored_settings(stored: Mapping[str, Any]) -> dict:
    """A stored search's settings, with each option it predates set to what it ran with;
    except the options whose presence decides wolves.csv's columns (``keep_old`` false), which
    :func:`setting` answers instead."""
    settings = dict(stored)
    for name, f in _FIELDS.items():
        if name not in settings and f.metadata["keep_old"] and f.metadata["old"] is not _ABSENT:
            settings[name] = _old_value(name, f.metadata["old"], settings)
    return settings


def _old_value(name: str, old, settings: Mapping[str, Any]):
    """An option's `old` value for these stored settings (a function of them, where it
    depends on them; a fresh copy of a list)."""
    if callable(old):
        return old(settings)
    return list(old) if isinstance(old, list) else old


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The `search` subcommand's options: one per SearchSettings field (defaults None: a
    resumed search keeps its own), then those of the run itself."""
    for name, f in _FIELDS.items():
        meta = f.metadata
        kwargs = {"help": meta["help"]}
        for key in ("type", "choices", "metavar"):
            if meta[key] is not None:
                kwargs[key] = meta[key]
        if name == "env_id":
            kwargs["required"] = True
        if name == "sets":
            kwargs.update(action="append", default=[])
        p.add_argument(SearchSettings.flag(name), dest=_DEST.get(name, name), **kwargs)
    p.add_argument("--workers", type=argtypes.count, metavar="N",
                   help="parallel evaluations (default: the CPU count; ray with --address: "
                        "the cluster's CPUs)")
    p.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="local process pool (default) or Ray tasks")
    p.add_argument("--address", metavar="ADDR", help="Ray cluster to join, e.g. HOST:6379")
    p.add_argument("--out", metavar="SEARCH_DIR",
                   help="search directory (required, except with --estimate)")
    p.add_argument("--resume", action="store_true", help="continue the search in SEARCH_DIR")
    p.add_argument("--quiet", action="store_true", help="no budget line, progress or summary")
    p.add_argument("--estimate", type=argtypes.count, metavar="K",
                   help="train K fixed sample wolves and print the ETA of the search the other "
                        "flags describe; needs no --out and writes nothing")


def search_argv(settings: Mapping[str, Any], *, workers: int | None = None, out=None,
                resume: bool = False, quiet: bool = False) -> list[str]:
    """The `reproduce search` options that give a search these settings (every key given,
    None left out; `sets` as one --set each), in SearchSettings' field order, then the run's
    own options."""
    unknown = [k for k in settings if k not in _FIELDS]
    if unknown:
        raise ValueError(f"not a search setting: {unknown[0]!r}")
    argv: list[str] = []
    for name in _FIELDS:
        value = settings.get(name)
        if name == "sets":
            for text in value or ():
                argv += ["--set", str(text)]
        elif value is not None:
            argv += [SearchSettings.flag(name), str(value)]
    for flag, value in (("--workers", workers), ("--out", out)):
        if value is not None:
            argv += [flag, str(value)]
    return argv + (["--resume"] if resume else []) + (["--quiet"] if quiet else [])
