"""The DDPG training loop on a gymnasium env: episodes of act, step, store, update; and
noiseless evaluation episodes of its actor."""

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


def evaluate(envs: list, agent, first_seed: int) -> list[dict]:
    """One noiseless episode of the agent's actor (mu(s), no exploration) on each env of
    `envs`, env k reset with seed first_seed + k; the episodes step in lockstep, the actor
    acting on all running ones in one call per step. Rows: episode, seed, return, steps,
    terminated. Nothing of the agent changes (no transition is stored, no update runs)."""
    obs, rows = [], []
    for k, env in enumerate(envs):
        obs.append(np.asarray(env.reset(seed=int(first_seed) + k)[0], np.float32))
        rows.append({"episode": k, "seed": int(first_seed) + k, "return": 0.0, "steps": 0,
                     "terminated": 0})
    running = list(range(len(envs)))
    while running:
        actions = agent.act_batch(np.stack([obs[k] for k in running]))
        still = []
        for k, action in zip(running, actions):
            step_obs, reward, terminated, truncated, _ = envs[k].step(action)
            obs[k] = np.asarray(step_obs, np.float32)
            rows[k]["return"] += float(reward)
            rows[k]["steps"] += 1
            rows[k]["terminated"] = int(terminated)
            if not (terminated or truncated):
                still.append(k)
        running = still
    return rows
