"""Build a run's environment: any registered gymnasium id with a Box action space, with the
run's `time_steps` as its TimeLimit."""

from __future__ import annotations

import difflib
import inspect

import gymnasium as gym
from gymnasium import spaces

PAPER_ENVS = ("RobotArm-v0", "MountainCarContinuous-v0")
#: The envs with a TF twin (envs/tf_twins.py, which the graph engine runs), named here so
#: that choosing an engine loads no TensorFlow: a search's driver process never needs it.
#: tests/test_tf_twins.py checks the names against the twins.
TWIN_ENV_IDS = ("MountainCarContinuous-v0", "RobotArm-v0")


def has_twin(env_id: str) -> bool:
    """Whether `env_id` has a TF twin (the graph engine can run it)."""
    return env_id in TWIN_ENV_IDS


class EnvError(ValueError):
    """An env id that cannot be used for DDPG (unknown, or not a Box action space)."""


def check_env_id(env_id: str) -> None:
    """Raise EnvError with a one-line message if `env_id` is not a registered gymnasium id."""
    import envs  # noqa: F401  (registers RobotArm-v0)

    if env_id in gym.envs.registry:
        return
    close = difflib.get_close_matches(env_id, list(gym.envs.registry), n=3, cutoff=0.6)
    hint = f" (did you mean {', '.join(close)}?)" if close else ""
    raise EnvError(
        f"unknown env id {env_id!r}{hint}; the paper's envs are {', '.join(PAPER_ENVS)}, "
        "and any registered gymnasium id with a Box action space works"
    )


def _option_names(env_id: str) -> tuple[str, ...] | None:
    """The keyword options of the env's constructor, or None if it takes any (**kwargs)."""
    try:
        creator = gym.envs.registration.load_env_creator(gym.spec(env_id).entry_point)
        params = inspect.signature(creator).parameters.values()
    except (gym.error.Error, ImportError, AttributeError, TypeError, ValueError):
        return None
    if any(p.kind is p.VAR_KEYWORD for p in params):
        return None
    return tuple(p.name for p in params if p.name != "render_mode"
                 and p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY))


def unknown_options(env_id: str, env_options: dict) -> list[str]:
    """The keys of `env_options` that `env_id`'s constructor does not take (e.g. scale_obs,
    which only RobotArm-v0 has)."""
    names = _option_names(env_id)
    return [] if names is None else [k for k in env_options if k not in names]


def _valid_options(env_id: str) -> str:
    names = _option_names(env_id)
    return f"its options are {', '.join(names)}" if names else "it takes no options"


def check_env_usable(env_id: str, env_options: dict | None = None) -> None:
    """Raise EnvError unless `env_id` can be made and has Box actions and observations."""
    make_env(env_id, 1, env_options=env_options).close()


def make_env(env_id: str, time_steps: int, render_mode: str | None = None,
             env_options: dict | None = None) -> gym.Env:
    """Make `env_id` with episodes capped at `time_steps` steps (gymnasium TimeLimit).

    `env_options` are passed to the env's constructor (for RobotArm-v0: rate, tolerance,
    score_limit, scale_obs; see envs/robot_arm.py). An option the env does not have, or a
    bad value, is an EnvError.
    """
    check_env_id(env_id)
    if int(time_steps) < 1:
        raise EnvError(f"time_steps must be >= 1, got {time_steps}")
    try:
        env = gym.make(env_id, max_episode_steps=int(time_steps), render_mode=render_mode,
                       **(env_options or {}))
    except TypeError as exc:
        unknown = unknown_options(env_id, env_options or {})
        if unknown:
            raise EnvError(f"{env_id} has no env option {', '.join(map(repr, unknown))} "
                           f"(env_options {env_options}); {_valid_options(env_id)}") from None
        raise EnvError(f"cannot make {env_id} with options {env_options or {}}: {exc}") from None
    except ValueError as exc:
        raise EnvError(f"cannot make {env_id} with options {env_options or {}}: {exc}") from None
    except (gym.error.Error, ImportError) as exc:
        raise EnvError(f"cannot make {env_id}: {exc}") from None
    if not isinstance(env.action_space, spaces.Box):
        kind = type(env.action_space).__name__
        env.close()
        raise EnvError(f"{env_id} has a {kind} action space; DDPG needs a Box (continuous) action space")
    if not isinstance(env.observation_space, spaces.Box) or len(env.observation_space.shape) != 1:
        env.close()
        raise EnvError(f"{env_id} needs a flat Box observation space for this DDPG")
    return env
