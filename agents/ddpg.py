"""The DDPG agent: networks, target networks, Adam optimisers, the compiled update step,
exploration (OU noise + epsilon) and the replay memory (docs/REPRODUCTION.md section 3).

Each environment step costs one TensorFlow call: `update_and_act` runs the gradient step
owed for the last stored transition (critic, actor, soft target update) and then the
actor on the new observation, inside one `tf.function`.
"""

from __future__ import annotations

import keras
import numpy as np
import tensorflow as tf

from agents import WEIGHT_FILES
from agents.memory import ReplayMemory
from agents.networks import build_actor, build_critic
from agents.noise import Exploration


def critic_targets(reward, terminated, next_q, gamma):
    """y = r + gamma (1 - terminated) Q'(s', mu'(s')). Truncation is not termination."""
    return reward + gamma * (1.0 - terminated) * next_q


def soft_update(target_vars, source_vars, tau):
    """theta' <- tau theta + (1 - tau) theta' for each pair of variables."""
    for t, s in zip(target_vars, source_vars):
        t.assign(tau * s + (1.0 - tau) * t)


class DDPGAgent:
    """DDPG for a Box action space with bounds `low`, `high` (arrays of act_dim).

    `cfg` is a validated run config (reproduce.config): it supplies layer sizes, learning
    rates, gamma, tau, memory size, batch size, epsilon and the OU noise parameters.
    `seed` seeds the agent's NumPy generators (noise, epsilon, minibatch sampling); the
    caller seeds Keras/TF before construction for the initial weights.
    """

    def __init__(self, obs_dim: int, act_dim: int, low, high, cfg: dict, seed: int = 0):
        self.obs_dim, self.act_dim = int(obs_dim), int(act_dim)
        self.low = np.asarray(low, np.float32).reshape(act_dim)
        self.high = np.asarray(high, np.float32).reshape(act_dim)
        if not (np.all(np.isfinite(self.low)) and np.all(np.isfinite(self.high))):
            raise ValueError("DDPG needs finite action bounds")
        self.gamma = float(cfg["gamma"])
        self.tau = float(cfg["tau"])
        self.batch_size = int(cfg["batch_size"])
        self.exploration = Exploration(act_dim, self.low, self.high, cfg["exploration"],
                                       cfg["noise_std"], cfg["ou_theta"], cfg["ou_dt"])

        noise_seq, explore_seq, sample_seq = np.random.SeedSequence(seed).spawn(3)
        self.noise = self.exploration.noise(np.random.default_rng(noise_seq))
        self.explore_rng = np.random.default_rng(explore_seq)
        self.sample_rng = np.random.default_rng(sample_seq)
        self.memory = ReplayMemory(cfg["memory_size"], obs_dim, act_dim)

        self.actor = build_actor(obs_dim, act_dim, cfg["actor_layers"])
        self.critic = build_critic(obs_dim, act_dim, cfg["critic_layers"])
        self.target_actor = build_actor(obs_dim, act_dim, cfg["actor_layers"], name="target_actor")
        self.target_critic = build_critic(obs_dim, act_dim, cfg["critic_layers"], name="target_critic")
        self.target_actor.set_weights(self.actor.get_weights())
        self.target_critic.set_weights(self.critic.get_weights())
        self.actor_opt = keras.optimizers.Adam(learning_rate=cfg["actor_lr"])
        self.critic_opt = keras.optimizers.Adam(learning_rate=cfg["critic_lr"])
        self.actor_opt.build(self.actor.trainable_variables)
        self.critic_opt.build(self.critic.trainable_variables)

        self._mid = tf.constant((self.high + self.low) / 2.0)
        self._half = tf.constant((self.high - self.low) / 2.0)
        self._update_fn = tf.function(self._update_graph)
        self._act_fn = tf.function(self._act_graph)
        self._act_batch_fn = tf.function(
            self.policy, input_signature=[tf.TensorSpec([None, self.obs_dim], tf.float32)])
        self._update_and_act_fn = tf.function(self._update_and_act_graph)

    # -- graph pieces (also usable inside a larger tf.function) -----------------------
    def policy(self, obs):
        """mu(s) in env units for a batch of observations."""
        return self._mid + self._half * self.actor(obs, training=False)

    def update_graph_step(self, s, a, r, s2, term):
        """One DDPG gradient step on a minibatch (s, a, r, s', terminated), top to bottom:

            y      = r + gamma (1 - terminated) Q'(s', mu'(s'))     targets, no gradient
            L_Q    = mean (y - Q(s, a))^2                           Adam step on the critic
            L_mu   = -mean Q(s, mu(s))   (with the updated critic)  Adam step on the actor
            theta' <- tau theta + (1 - tau) theta'                 both target networks

        Returns (L_Q, L_mu)."""
        next_a = self._mid + self._half * self.target_actor(s2, training=False)
        y = critic_targets(r, term, self.target_critic([s2, next_a], training=False), self.gamma)
        with tf.GradientTape() as tape:
            q = self.critic([s, a], training=True)
            critic_loss = tf.reduce_mean(tf.square(y - q))
        critic_vars = self.critic.trainable_variables
        self.critic_opt.apply_gradients(zip(tape.gradient(critic_loss, critic_vars), critic_vars))
        with tf.GradientTape() as tape:
            actor_loss = -tf.reduce_mean(self.critic([s, self.policy(s)], training=False))
        actor_vars = self.actor.trainable_variables
        self.actor_opt.apply_gradients(zip(tape.gradient(actor_loss, actor_vars), actor_vars))
        soft_update(self.target_critic.trainable_variables, critic_vars, self.tau)
        soft_update(self.target_actor.trainable_variables, actor_vars, self.tau)
        return critic_loss, actor_loss

    def _update_graph(self, s, a, r, s2, term):
        critic_loss, actor_loss = self.update_graph_step(s, a, r, s2, term)
        return tf.stack([critic_loss, actor_loss])

    def _act_graph(self, obs):
        return self.policy(obs[None, :])[0]

    def _update_and_act_graph(self, s, a, r, s2, term, obs):
        critic_loss, actor_loss = self.update_graph_step(s, a, r, s2, term)
        action = self.policy(obs[None, :])[0]
        return tf.concat([action, tf.stack([critic_loss, actor_loss])], axis=0)

    # -- NumPy-side API used by the training loop --------------------------------------
    def ready(self) -> bool:
        """True once the memory holds a minibatch: from then on, one update per env step."""
        return len(self.memory) >= self.batch_size

    def act(self, obs) -> np.ndarray:
        """Deterministic action mu(s) (no noise)."""
        return self._act_fn(tf.constant(obs, tf.float32)).numpy()

    def act_batch(self, obs) -> np.ndarray:
        """Deterministic actions mu(s) of a batch of observations [n, obs_dim], in one call."""
        return self._act_batch_fn(tf.constant(obs, tf.float32)).numpy()

    def update(self) -> tuple[float, float]:
        """One gradient step on a fresh minibatch; returns (critic_loss, actor_loss)."""
        out = self._update_fn(*self.memory.sample(self.batch_size, self.sample_rng)).numpy()
        return float(out[0]), float(out[1])

    def update_and_act(self, obs) -> tuple[np.ndarray, float, float]:
        """`update()` then `act(obs)` with the updated actor, in one TF call."""
        batch = self.memory.sample(self.batch_size, self.sample_rng)
        out = self._update_and_act_fn(*batch, tf.constant(obs, tf.float32)).numpy()
        return out[:self.act_dim], float(out[-2]), float(out[-1])

    def begin_episode(self) -> None:
        self.noise.reset()

    def explore(self, mu: np.ndarray) -> np.ndarray:
        """Exploratory action (agents.noise.Exploration.action): mu + OU noise; with
        probability epsilon a uniform random action instead; clipped to the bounds."""
        return self.exploration.action(mu, self.noise, self.explore_rng)

    def remember(self, obs, action, reward, next_obs, terminated) -> None:
        self.memory.store(obs, action, reward, next_obs, terminated)

    def save(self, directory) -> None:
        """Write the actor's and the critic's weights (WEIGHT_FILES) into `directory`."""
        from pathlib import Path

        directory = Path(directory)
        self.actor.save_weights(directory / WEIGHT_FILES["actor"])
        self.critic.save_weights(directory / WEIGHT_FILES["critic"])
