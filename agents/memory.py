"""Replay memory: a fixed-capacity ring buffer of transitions with uniform minibatches."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class ReplaySample(NamedTuple):
    """A minibatch of transitions, each field [batch, width] float32."""

    obs: np.ndarray
    action: np.ndarray
    reward: np.ndarray
    next_obs: np.ndarray
    terminated: np.ndarray


class ReplayMemory:
    """Stores (s, a, r, s', terminated) in preallocated float32 arrays.

    When full, the oldest transition is overwritten (index = count mod capacity).
    `sample(batch, rng)` draws indices uniformly with replacement from the stored ones.
    """

    def __init__(self, capacity: int, obs_dim: int, act_dim: int):
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        self.capacity = int(capacity)
        self.obs = np.zeros((capacity, obs_dim), np.float32)
        self.act = np.zeros((capacity, act_dim), np.float32)
        self.rew = np.zeros((capacity, 1), np.float32)
        self.next_obs = np.zeros((capacity, obs_dim), np.float32)
        self.term = np.zeros((capacity, 1), np.float32)
        self.count = 0  # transitions ever stored

    def __len__(self) -> int:
        return min(self.count, self.capacity)

    def store(self, obs, act, rew, next_obs, terminated) -> None:
        i = self.count % self.capacity
        self.obs[i] = obs
        self.act[i] = act
        self.rew[i, 0] = rew
        self.next_obs[i] = next_obs
        self.term[i, 0] = float(terminated)
        self.count += 1

    def sample(self, batch_size: int, rng: np.random.Generator) -> ReplaySample:
        idx = rng.integers(0, len(self), size=batch_size)
        return ReplaySample(self.obs[idx], self.act[idx], self.rew[idx], self.next_obs[idx],
                            self.term[idx])
