"""DDPG pieces against hand-computed values, and learning on a small task."""

import math
import os

import gymnasium as gym
import keras
import numpy as np
import pytest
import tensorflow as tf

from agents.ddpg import DDPGAgent, critic_targets, soft_update
from agents.episode import TrainingDiverged
from agents.loop import train
from agents.memory import ReplayMemory
from agents.networks import build_actor, build_critic
from agents.noise import OUNoise
from reproduce.config import validate

BASE = dict(episodes=1, time_steps=20, exploration=0.0, critic_lr=1e-3, actor_lr=1e-3,
            gamma=0.9, memory_size=1000, tau=0.05, critic_layers=[16, 16],
            actor_layers=[16, 16], batch_size=8, noise_std=0.2)


def cfg(**kw):
    return validate({**BASE, **kw})


class FixedNormals:
    """A stand-in generator that returns given N(0, 1) draws, to check the recursion."""

    def __init__(self, values):
        self.values = list(values)

    def standard_normal(self, size):
        return np.array([self.values.pop(0) for _ in range(size)])


def test_ou_noise_recursion_hand_computed():
    noise = OUNoise(1, sigma=0.3, theta=0.15, dt=0.01, rng=FixedNormals([1.0, -2.0, 0.5]))
    # x1 = 0 + 0.15 (0 - 0) 0.01 + 0.3 * 0.1 * 1.0 = 0.03
    assert noise.sample()[0] == pytest.approx(0.03)
    # x2 = 0.03 + 0.15 (0 - 0.03) 0.01 + 0.3 * 0.1 * (-2) = 0.03 - 0.000045 - 0.06
    assert noise.sample()[0] == pytest.approx(-0.030045)
    noise.reset()
    # after reset the process restarts at mu = 0: x = 0.3 * 0.1 * 0.5
    assert noise.sample()[0] == pytest.approx(0.015)


def test_ou_noise_stationary_spread():
    # Var of the stationary OU process: sigma^2 / (2 theta) (dt small): sigma 0.3 -> std ~0.548
    noise = OUNoise(1, sigma=0.3, theta=0.15, dt=0.01, rng=np.random.default_rng(0))
    xs = np.array([noise.sample()[0] for _ in range(200_000)])
    assert xs[100_000:].std() == pytest.approx(0.3 / math.sqrt(0.3), rel=0.15)


def test_soft_update_with_half_tau_averages():
    a = [tf.Variable([1.0, 2.0]), tf.Variable([[4.0]])]
    b = [tf.Variable([3.0, -2.0]), tf.Variable([[0.0]])]
    soft_update(a, b, 0.5)
    np.testing.assert_allclose(a[0].numpy(), [2.0, 0.0])
    np.testing.assert_allclose(a[1].numpy(), [[2.0]])
    soft_update(a, b, 0.1)  # 0.1 * 3 + 0.9 * 2 = 2.1
    np.testing.assert_allclose(a[0].numpy(), [2.1, -0.2], rtol=1e-6)


def test_critic_target_masks_termination_only():
    r = tf.constant([[1.0], [1.0], [-0.5]])
    term = tf.constant([[0.0], [1.0], [0.0]])
    next_q = tf.constant([[10.0], [10.0], [2.0]])
    np.testing.assert_allclose(critic_targets(r, term, next_q, 0.9).numpy(),
                               [[10.0], [1.0], [1.3]], rtol=1e-6)


def test_agent_update_uses_termination_mask_not_truncation():
    """A transition stored as truncated (terminated=False) bootstraps; a terminated one doesn't."""
    s, a, s2, r = (tf.constant([[v]]) for v in (0.5, 0.2, 0.1, 1.0))
    for term in (1.0, 0.0):
        keras.utils.set_random_seed(0)  # the same initial weights for both cases
        agent = DDPGAgent(1, 1, [-1], [1], cfg(batch_size=1), seed=0)
        next_q = float(agent.target_critic([s2, agent.policy(s2)])[0, 0])
        q0 = float(agent.critic([s, a])[0, 0])
        y = 1.0 + 0.9 * (1.0 - term) * next_q
        closs, _ = agent.update_graph_step(s, a, r, s2, tf.constant([[term]]))
        assert float(closs) == pytest.approx((y - q0) ** 2, rel=1e-5)
        assert abs(next_q) > 1e-3  # so the two cases really differ


def test_replay_memory_wraps_at_capacity():
    mem = ReplayMemory(3, obs_dim=1, act_dim=1)
    for k in range(5):
        mem.store([k], [k], k, [k + 1], k == 4)
    assert len(mem) == 3 and mem.count == 5
    # slots: 0 <- transition 3, 1 <- transition 4, 2 <- transition 2
    np.testing.assert_array_equal(mem.obs[:, 0], [3, 4, 2])
    np.testing.assert_array_equal(mem.term[:, 0], [0, 1, 0])
    s, a, r, s2, t = mem.sample(200, np.random.default_rng(0))
    assert set(s[:, 0]) == {2, 3, 4}
    np.testing.assert_array_equal(s2, s + 1)


def test_networks_shapes_and_last_layer_init():
    keras.utils.set_random_seed(1)
    actor = build_actor(4, 2, [16, 32])
    critic = build_critic(4, 2, [8, 8])
    assert [layer.units for layer in actor.layers if hasattr(layer, "units")] == [16, 32, 2]
    assert np.abs(actor.get_layer("action").kernel.numpy()).max() <= 0.003
    out = actor(np.ones((5, 4), np.float32)).numpy()
    assert out.shape == (5, 2) and np.all(np.abs(out) <= 1)
    assert critic([np.ones((5, 4)), np.ones((5, 2))]).shape == (5, 1)
    assert critic.get_layer("hidden0").kernel.shape == (6, 8)  # concat(state, action)


def test_actions_are_scaled_to_bounds_and_exploration_clipped():
    keras.utils.set_random_seed(0)
    agent = DDPGAgent(2, 2, [0, -4], [2, 4], cfg(exploration=1.0, noise_std=5.0), seed=0)
    mu = agent.act(np.zeros(2, np.float32))
    np.testing.assert_allclose(mu, [1, 0], atol=0.05)  # mid of the box, as the actor starts near 0
    acts = np.array([agent.explore(mu) for _ in range(500)])
    assert acts[:, 0].min() >= 0 and acts[:, 0].max() <= 2
    assert acts[:, 1].min() >= -4 and acts[:, 1].max() <= 4
    assert acts[:, 1].std() > 1.5  # epsilon = 1: uniform over [-4, 4] (std 2.31)


class PointMass(gym.Env):
    """1-D point on [-1, 1] that must reach 0: x += 0.1 a; reward -|x|; 20 steps."""

    def __init__(self):
        self.observation_space = gym.spaces.Box(-1, 1, (1,), np.float32)
        self.action_space = gym.spaces.Box(-1, 1, (1,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x = float(self.np_random.choice([-1, 1]) * self.np_random.uniform(0.5, 1.0))
        self.t = 0
        return np.array([self.x], np.float32), {}

    def step(self, action):
        self.x = float(np.clip(self.x + 0.1 * float(np.clip(action[0], -1, 1)), -1, 1))
        self.t += 1
        return np.array([self.x], np.float32), -abs(self.x), False, self.t >= 20, {}


def greedy_return(agent, starts):
    total = 0.0
    for x0 in starts:
        x = x0
        for _ in range(20):
            x = float(np.clip(x + 0.1 * agent.act(np.array([x], np.float32))[0], -1, 1))
            total += -abs(x)
    return total / len(starts)


def test_ddpg_learns_point_mass():
    keras.utils.set_random_seed(0)
    tf.config.experimental.enable_op_determinism()
    env = PointMass()
    agent = DDPGAgent(1, 1, [-1], [1], cfg(batch_size=32, noise_std=0.3), seed=0)
    starts = [-0.9, -0.6, 0.6, 0.9]
    before = greedy_return(agent, starts)  # actions ~0: the point stays put, about -15
    results = list(train(env, agent, 60, seed=0))
    after = greedy_return(agent, starts)
    # The best policy moves at full speed to 0: about -3.0 for these starts.
    assert before < -14
    assert after > -5, (before, after)
    assert np.mean([r.ret for r in results[-5:]]) > np.mean([r.ret for r in results[:5]]) + 5
    assert all(np.isfinite(r.critic_loss) for r in results[1:])


def test_diverging_losses_raise():
    keras.utils.set_random_seed(0)
    env = PointMass()
    agent = DDPGAgent(1, 1, [-1], [1], cfg(critic_lr=1.0, actor_lr=1.0, batch_size=8), seed=0)
    # Poison the memory with a huge reward: the critic's loss overflows to inf/nan.
    for _ in range(8):
        agent.remember([0.0], [0.0], 3e38, [0.0], False)
    with pytest.raises(TrainingDiverged, match="non-finite losses"):
        list(train(env, agent, 3, seed=0))


def test_xla_cache_pruning_deletes_the_oldest_programs_and_nothing_else(tmp_path):
    from agents import prune_xla_cache

    # four 100-byte programs, written at t = 1..4 s, and a file that is not TF's
    for t in (3, 1, 4, 2):
        p = tmp_path / f"xla_compile_cache__{t}__XLA_CPU_JIT.pb"
        p.write_bytes(b"x" * 100)
        os.utime(p, (t, t))
    (tmp_path / "notes.txt").write_bytes(b"y" * 1000)
    os.utime(tmp_path / "notes.txt", (0, 0))
    assert prune_xla_cache(str(tmp_path), 400) == []  # 400 bytes fit a 400-byte limit
    assert prune_xla_cache(str(tmp_path), 250) == ["xla_compile_cache__1__XLA_CPU_JIT.pb",
                                                   "xla_compile_cache__2__XLA_CPU_JIT.pb"]
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "notes.txt", "xla_compile_cache__3__XLA_CPU_JIT.pb", "xla_compile_cache__4__XLA_CPU_JIT.pb"]
    assert prune_xla_cache(str(tmp_path / "missing"), 0) == []


@pytest.mark.parametrize("setting, expected", [("", 512 * 2**20), ("1.5", 3 * 2**19), ("0", 0),
                                               ("inf", None), ("-1", ValueError), ("lots", ValueError)])
def test_xla_cache_limit_reads_its_variable(setting, expected, monkeypatch):
    from agents import XLA_CACHE_MB_VAR, xla_cache_limit_bytes

    monkeypatch.setenv(XLA_CACHE_MB_VAR, setting)
    if expected is ValueError:
        with pytest.raises(ValueError, match=f"{XLA_CACHE_MB_VAR}='{setting}' is not a number of MB >= 0"):
            xla_cache_limit_bytes()
    else:
        assert xla_cache_limit_bytes() == expected


def test_a_malformed_cache_limit_is_one_warning_line_at_import(tmp_path):
    import subprocess
    import sys

    from agents import XLA_CACHE_MB_VAR, XLA_CACHE_VAR

    env = {**os.environ, XLA_CACHE_VAR: str(tmp_path), XLA_CACHE_MB_VAR: "lots"}
    env.pop("TF_XLA_FLAGS", None)
    done = subprocess.run([sys.executable, "-c", "import agents"], env=env, capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 0
    assert done.stderr.splitlines() == [
        f"warning: {XLA_CACHE_MB_VAR}='lots' is not a number of MB >= 0; the XLA cache is not pruned"]
