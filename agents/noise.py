"""Ornstein-Uhlenbeck exploration noise (the keras.io DDPG recursion), in NumPy."""

from __future__ import annotations

import numpy as np


class OUNoise:
    """x_{t+1} = x_t + theta (mu - x_t) dt + sigma sqrt(dt) N(0, 1), starting at x_0 = mu.

    `sample()` advances the process one step and returns the new x. `reset()` returns it
    to its start (called at each episode start).
    """

    def __init__(self, size: int, sigma: float, theta: float = 0.15, dt: float = 0.01,
                 mu: float = 0.0, rng: np.random.Generator | None = None):
        self.size = int(size)
        self.sigma = float(sigma)
        self.theta = float(theta)
        self.dt = float(dt)
        self.mu = np.full(self.size, float(mu))
        self.rng = rng if rng is not None else np.random.default_rng()
        self.x = self.mu.copy()

    def reset(self) -> None:
        self.x = self.mu.copy()

    def sample(self) -> np.ndarray:
        gauss = self.rng.standard_normal(self.size)
        self.x = (self.x + self.theta * (self.mu - self.x) * self.dt
                  + self.sigma * np.sqrt(self.dt) * gauss)
        return self.x.copy()
