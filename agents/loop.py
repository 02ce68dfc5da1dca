"""The DDPG training loop on a gymnasium env: episodes of act, step, store, update."""

from __future__ import annotations

import math
import time

import numpy as np

from agents.episode import EpisodeResult, TrainingDiverged


def run_episode(env, agent, episode: int, seed: int | None = None) -> EpisodeResult:
    """One training episode. Every stored transition is followed by one gradient step
    (once the memory holds a minibatch), which is fused with the next action's actor call."""
    start = time.perf_counter()
    obs, _ = env.reset(seed=seed)
    obs = np.asarray(obs, np.float32)
    agent.begin_episode()
    total, steps, terminated = 0.0, 0, False
    closs, aloss, n_updates = 0.0, 0.0, 0
    pending = False  # a gradient step is owed for the last stored transition
    while True:
        if pending and agent.ready():
            mu, c, a = agent.update_and_act(obs)
            closs, aloss, n_updates = closs + c, aloss + a, n_updates + 1
        else:
            mu = agent.act(obs)
        action = agent.explore(mu)
        next_obs, reward, terminated, truncated, _ = env.step(action)
        next_obs = np.asarray(next_obs, np.float32)
        agent.remember(obs, action, reward, next_obs, terminated)
        pending = True
        total += float(reward)
        steps += 1
        obs = next_obs
        if terminated or truncated:
            break
    if pending and agent.ready():
        c, a = agent.update()
        closs, aloss, n_updates = closs + c, aloss + a, n_updates + 1
    mean_c = closs / n_updates if n_updates else math.nan
    mean_a = aloss / n_updates if n_updates else math.nan
    if n_updates and not (math.isfinite(mean_c) and math.isfinite(mean_a)):
        raise TrainingDiverged(f"non-finite losses in episode {episode} "
                               f"(critic {mean_c}, actor {mean_a})")
    return EpisodeResult(episode, total, steps, bool(terminated), mean_c, mean_a,
                         time.perf_counter() - start)


def train(env, agent, episodes: int, seed: int, start_episode: int = 0):
    """Yield an EpisodeResult for each of `episodes` episodes. The env is seeded once,
    at the first episode; later resets continue its generator."""
    for k in range(start_episode, episodes):
        yield run_episode(env, agent, k, seed=seed if k == start_episode else None)
