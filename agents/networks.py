"""Keras 3 actor and critic networks of the paper's DDPG (docs/REPRODUCTION.md section 3)."""

from __future__ import annotations

import keras


def build_actor(obs_dim: int, act_dim: int, layers, name: str = "actor") -> keras.Model:
    """state -> Dense(ReLU) x len(layers) -> Dense(act_dim, tanh), output in [-1, 1].

    The last layer's kernel starts in RandomUniform(-0.003, 0.003) so that early actions
    are near zero. The agent maps [-1, 1] affinely onto the env's action bounds.
    """
    state = keras.Input(shape=(obs_dim,), name="state")
    x = state
    for i, units in enumerate(layers):
        x = keras.layers.Dense(int(units), activation="relu", name=f"hidden{i}")(x)
    last_init = keras.initializers.RandomUniform(minval=-0.003, maxval=0.003)
    out = keras.layers.Dense(act_dim, activation="tanh", kernel_initializer=last_init, name="action")(x)
    return keras.Model(state, out, name=name)


def build_critic(obs_dim: int, act_dim: int, layers, name: str = "critic") -> keras.Model:
    """concat(state, action) -> Dense(ReLU) x len(layers) -> Dense(1): Q(s, a)."""
    state = keras.Input(shape=(obs_dim,), name="state")
    action = keras.Input(shape=(act_dim,), name="action")
    x = keras.layers.Concatenate(name="state_action")([state, action])
    for i, units in enumerate(layers):
        x = keras.layers.Dense(int(units), activation="relu", name=f"hidden{i}")(x)
    q = keras.layers.Dense(1, name="q")(x)
    return keras.Model([state, action], q, name=name)
