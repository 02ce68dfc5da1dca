"""The two training engines behind one interface, and how a run picks and builds one.

* ``gym``: the reference loop (agents/loop.py) on the gymnasium env; any Box-action env.
* ``graph``: whole episodes per XLA call on the env's TF twin (agents/graph_engine.py).

Both implement :class:`Engine`. Callers (training runs, search wolves, benchmarks,
evaluation) build engines here (:func:`make_engine`) and never reach into an engine's
internals.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Protocol

ENGINES = ("graph", "gym")


class Engine(Protocol):
    """What a training run, a search wolf and the evaluation use of an engine."""

    name: str
    agent: object  # its agents.ddpg.DDPGAgent
    #: Episodes trained per call: 1 for the gym engine, whose train() generator trains each
    #: episode as it is taken; more for the graph engine, whose train(episodes,
    #: start_episode) trains them in calls of this many (cut a training there to stop it).
    episodes_per_call: int

    def compile(self) -> float:
        """Build what the first episode needs; returns the seconds of set-up it took."""

    def train(self, episodes: int) -> Iterator:
        """Yield an agents.episode.EpisodeResult for each training episode, in order."""

    def evaluate(self, episodes: int, seed: int, time_steps: int | None = None) -> list[dict]:
        """Noiseless episodes of the current actor, rows with ``return`` and ``steps``
        (``time_steps`` long, default the training's); the training is not disturbed."""

    def save(self, directory) -> None:
        """Write the actor's and the critic's weights into `directory`."""

    def close(self) -> None:
        """Release the envs it holds."""


class EngineError(ValueError):
    """An engine that does not exist, or cannot run this env (no TF twin)."""


def resolve_engine(env_id: str, engine: str | None) -> str:
    """The engine a run uses: `graph` by default where a TF twin of the env exists, else
    `gym`; `graph` for an env without a twin is an EngineError."""
    from envs.make import TWIN_ENV_IDS, has_twin  # no TensorFlow: a search's driver uses this

    if engine is None:
        return "graph" if has_twin(env_id) else "gym"
    if engine not in ENGINES:
        raise EngineError(f"unknown engine {engine!r}; valid engines: {', '.join(ENGINES)}")
    if engine == "graph" and not has_twin(env_id):
        raise EngineError(f"--engine graph needs a TF twin of the env; {env_id} has none "
                          f"(twins: {', '.join(TWIN_ENV_IDS)}); use --engine gym")
    return engine


def build(env_id: str, cfg: dict, seed: int, render_mode: str | None = None):
    """Seeded gymnasium env and DDPG agent for a validated config."""
    import envs
    from agents.ddpg import DDPGAgent
    from agents.seeding import seed_everything

    env = envs.make_env(env_id, cfg["time_steps"], render_mode=render_mode,
                        env_options=cfg["env_options"])
    env.action_space.seed(int(seed))
    seed_everything(seed)
    agent = DDPGAgent(env.observation_space.shape[0], env.action_space.shape[0],
                      env.action_space.low, env.action_space.high, cfg, seed=seed)
    return env, agent


class GymEngine:
    """The reference engine: agents.loop on the gymnasium env (any Box-action env id)."""

    name = "gym"
    episodes_per_call = 1  # its train() generator trains one episode per result taken

    def __init__(self, env_id: str, cfg: dict, seed: int):
        self.env, self.agent = build(env_id, cfg, seed)
        self.env_id, self.cfg, self.seed = env_id, cfg, seed
        self._eval_envs: dict = {}  # episode length -> the evaluation's own envs

    def compile(self) -> float:
        return 0.0

    def train(self, episodes: int):
        from agents.loop import train

        return train(self.env, self.agent, episodes, self.seed)

    def evaluate(self, episodes: int, seed: int, time_steps: int | None = None) -> list[dict]:
        """Noiseless episodes, one on each of `episodes` envs of their own (`time_steps`
        long, default the training's), env k reset with seed + k, stepped in lockstep
        (agents.loop.evaluate)."""
        import envs
        from agents.loop import evaluate

        length = self.cfg["time_steps"] if time_steps is None else int(time_steps)
        pool = self._eval_envs.setdefault(length, [])
        while len(pool) < int(episodes):
            pool.append(envs.make_env(self.env_id, length, env_options=self.cfg["env_options"]))
        return evaluate(pool[:int(episodes)], self.agent, seed)

    def save(self, directory) -> None:
        self.agent.save(directory)

    def close(self) -> None:
        self.env.close()
        for pool in self._eval_envs.values():
            for env in pool:
                env.close()


def make_engine(name: str, env_id: str, cfg: dict, seed: int) -> Engine:
    """A built engine `name` ("graph" or "gym") for a validated config and seed."""
    if name not in ENGINES:
        raise EngineError(f"unknown engine {name!r}; valid engines: {', '.join(ENGINES)}")
    if name == "graph":
        from agents.graph_engine import GraphEngine

        return GraphEngine(env_id, cfg, seed)
    return GymEngine(env_id, cfg, seed)
