"""Exploration, written once: Ornstein-Uhlenbeck noise (the keras.io DDPG recursion), then
epsilon-random actions, then clipping to the action bounds (docs/REPRODUCTION.md
section 3). The NumPy version drives the gym engine (DDPGAgent.explore); the TF version
beside it, the same three steps on given random draws, runs inside the graph engine's
compiled loop. Both read their settings from one `Exploration`.
"""

from __future__ import annotations

import math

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


class Exploration:
    """The exploration settings of one agent, and the exploratory action in both engines.

    `epsilon`: probability of a uniform random action ("explorations" of Tables 1 and 4);
    `sigma`, `theta`, `dt`: the OU process (mean 0); `low`, `high`: the action bounds.
    """

    def __init__(self, act_dim: int, low, high, epsilon: float, sigma: float,
                 theta: float, dt: float):
        self.act_dim = int(act_dim)
        self.low = np.asarray(low, np.float32).reshape(self.act_dim)
        self.high = np.asarray(high, np.float32).reshape(self.act_dim)
        self.epsilon = float(epsilon)
        self.sigma, self.theta, self.dt = float(sigma), float(theta), float(dt)

    def noise(self, rng: np.random.Generator) -> OUNoise:
        """The NumPy OU process of these settings, drawing from `rng`."""
        return OUNoise(self.act_dim, self.sigma, self.theta, self.dt, rng=rng)

    def action(self, mu: np.ndarray, noise: OUNoise, rng: np.random.Generator) -> np.ndarray:
        """NumPy: mu + OU noise (which advances every step); with probability epsilon a
        uniform random action instead; clipped to the bounds; float32."""
        action = mu + noise.sample()
        if rng.random() < self.epsilon:
            action = rng.uniform(self.low, self.high)
        return np.clip(action, self.low, self.high).astype(np.float32)

    def action_graph(self, mu, x, gauss, u, uniform):
        """TF, inside a compiled loop: the same steps from mu(s) and the OU state x, given
        the step's draws gauss ~ N(0, 1) [act_dim], u ~ U[0, 1), uniform ~ U[0, 1)
        [act_dim]. Returns (action, new x)."""
        import tensorflow as tf

        low, high = tf.constant(self.low), tf.constant(self.high)
        x = x + self.theta * (0.0 - x) * self.dt + self.sigma * math.sqrt(self.dt) * gauss
        action = tf.where(u < self.epsilon, low + (high - low) * uniform, mu + x)
        return tf.clip_by_value(action, low, high), x
