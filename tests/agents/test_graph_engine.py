"""Tests of agents.graph_engine: the graph engine's update step is DDPGAgent's; a traced
graph run replays step by step in the gym loop's order (same actions, observations,
rewards, stored transitions, update timing, minibatches and resulting weights); the
replay memory wraps; episode statistics; determinism across calls; divergence; saving
and evaluation; and that it learns MountainCar."""

import math

import numpy as np
import pytest
import tensorflow as tf
from graphtrace import trace_episodes

from agents.ddpg import DDPGAgent
from agents.engines import build
from agents.episode import TrainingDiverged
from agents.graph_engine import GraphEngine
from envs.tf_twins import TwinError
from reproduce.config import resolve

MC, ARM = "MountainCarContinuous-v0", "RobotArm-v0"


def config(env_id=MC, preset="ddpg", **sets):
    return resolve(env_id, preset=preset, sets=[f"{k}={v}" for k, v in sets.items()])


def all_weights(agent):
    return [w for m in (agent.actor, agent.critic, agent.target_actor, agent.target_critic)
            for w in m.get_weights()]


def copy_weights(src, dst):
    for a, b in ((src.actor, dst.actor), (src.critic, dst.critic),
                 (src.target_actor, dst.target_actor), (src.target_critic, dst.target_critic)):
        b.set_weights(a.get_weights())


# ------------------------------------------------------------------ one update step
@pytest.mark.parametrize("preset", ["ddpg", "ddpg-gwo-paper"])
def test_update_step_is_ddpg_agents(preset):
    """Same weights + same minibatch -> same losses and new weights (critic, actor, both
    targets, after Adam), in three consecutive steps."""
    cfg = config(preset=preset)
    trainer = GraphEngine(MC, cfg, seed=3)
    tf.keras.utils.set_random_seed(99)  # different initial weights, then overwritten
    ref = DDPGAgent(2, 1, [-1.0], [1.0], cfg, seed=99)
    copy_weights(trainer.agent, ref)
    before = all_weights(ref)
    rng = np.random.default_rng(0)
    b = cfg["batch_size"]
    for _ in range(3):
        batch = (rng.uniform(-1, 1, (b, 2)).astype(np.float32), rng.uniform(-1, 1, (b, 1)).astype(np.float32),
                 rng.normal(0, 10, (b, 1)).astype(np.float32), rng.uniform(-1, 1, (b, 2)).astype(np.float32),
                 (rng.random((b, 1)) < 0.2).astype(np.float32))
        c_ref, a_ref = (float(x) for x in ref._update_fn(*batch).numpy())
        c_g, a_g = trainer.update_on_batch(*batch)
        assert c_g == pytest.approx(c_ref, rel=1e-5, abs=1e-7)
        assert a_g == pytest.approx(a_ref, rel=1e-5, abs=1e-7)
    for w_ref, w_g, w0 in zip(all_weights(ref), all_weights(trainer.agent), before):
        assert not np.array_equal(w_ref, w0)  # every variable moved
        np.testing.assert_allclose(w_g, w_ref, rtol=1e-5, atol=1e-6)
    assert int(trainer.agent.actor_opt.iterations.numpy()) == 3


def test_explore_is_ddpg_agents():
    """OU noise advancing every step, epsilon-random actions and clipping, for given draws."""
    cfg = config(ARM, exploration=0.3, noise_std=0.8)
    trainer = GraphEngine(ARM, cfg, seed=0)
    agent = trainer.agent
    rng = np.random.default_rng(1)
    gauss = rng.standard_normal((40, 2))
    u = rng.random(40)
    unif = rng.random((40, 2))

    class Draws:  # stands in for the agent's NumPy generators
        i = 0

        def standard_normal(self, size):
            return gauss[self.i]

        def random(self):
            return u[self.i]

        def uniform(self, low, high):
            return low + (high - low) * unif[self.i]

    draws = Draws()
    agent.noise.rng = agent.explore_rng = draws
    agent.begin_episode()
    x = tf.zeros([2])
    explore = tf.function(agent.exploration.action_graph, jit_compile=True)
    for i in range(40):
        draws.i = i
        mu = rng.uniform(-1.2, 1.2, 2).astype(np.float32)
        want = agent.explore(mu)
        got, x = explore(tf.constant(mu), x, tf.constant(gauss[i], tf.float32), tf.constant(u[i], tf.float32),
                         tf.constant(unif[i], tf.float32))
        np.testing.assert_allclose(got.numpy(), want, atol=1e-6)
        np.testing.assert_allclose(x.numpy(), agent.noise.x, atol=1e-6)
    assert np.sum(u < 0.3) > 5


# ------------------------------------------------------------------ the whole loop, replayed
def replay_in_gym(env_id, cfg, seed, episodes):
    """Trace `episodes` graph episodes, then replay them with the gym engine's env and
    agent (agents.engines.build): the traced actions, and the traced minibatch indices."""
    trainer = GraphEngine(env_id, cfg, seed=seed, episodes_per_call=episodes)
    env, ref = build(env_id, cfg, seed)
    for w_g, w_ref in zip(all_weights(trainer.agent), all_weights(ref)):
        np.testing.assert_array_equal(w_g, w_ref)  # same seeding as the gym engine
    results, trace, starts = trace_episodes(trainer, episodes)
    row, closs = 0, []
    try:
        for k, res in enumerate(results):
            env.reset(seed=k)
            trainer.twin.to_env(starts[k], env)
            obs = np.asarray(trainer.twin.observation(starts[k]).numpy())
            total, c_sum, n_upd = 0.0, 0.0, 0
            for t in range(res.steps):
                np.testing.assert_allclose(trace["obs"][row], obs, atol=1e-6)
                np.testing.assert_allclose(trace["mu"][row], ref.act(obs), atol=2e-5)
                action = trace["action"][row]
                assert np.all(action >= -1) and np.all(action <= 1)
                next_obs, reward, terminated, truncated, _ = env.step(action)
                np.testing.assert_allclose(trace["next_obs"][row], next_obs, atol=1e-6)
                assert trace["reward"][row] == pytest.approx(reward, abs=1e-9)
                assert trace["terminated"][row] == terminated and trace["truncated"][row] == truncated
                assert (terminated or truncated) == (t == res.steps - 1)
                ref.remember(obs, action, reward, next_obs, terminated)
                idx = trace["batch_idx"][row]
                if ref.ready():
                    assert np.all(idx >= 0) and np.all(idx < len(ref.memory))
                    m = ref.memory
                    out = ref._update_fn(m.obs[idx], m.act[idx], m.rew[idx], m.next_obs[idx], m.term[idx]).numpy()
                    c_sum, n_upd = c_sum + float(out[0]), n_upd + 1
                else:
                    assert np.all(idx == -1)
                total += reward
                obs = np.asarray(next_obs, np.float32)
                row += 1
            assert res.ret == pytest.approx(total, abs=1e-6)
            assert res.terminated == terminated
            if n_upd:
                closs.append((res.critic_loss, c_sum / n_upd))
            else:
                assert math.isnan(res.critic_loss) and math.isnan(res.actor_loss)
    finally:
        env.close()
    assert row == len(trace["obs"])
    return trainer, ref, closs


def test_graph_run_replays_as_the_gym_loop():
    """MountainCar, epsilon and OU noise on, a memory of 100 that wraps, batch 16: the
    graph run is the gym loop's algorithm in its order, to float32 tolerance."""
    cfg = config(MC, time_steps=70, memory_size=100, batch_size=16, exploration=0.3, noise_std=0.6)
    trainer, ref, closs = replay_in_gym(MC, cfg, seed=4, episodes=3)
    mem = trainer.memory_arrays()
    assert mem["count"] == ref.memory.count == 210
    for key, ref_arr in (("obs", ref.memory.obs), ("action", ref.memory.act), ("reward", ref.memory.rew),
                         ("next_obs", ref.memory.next_obs), ("terminated", ref.memory.term)):
        np.testing.assert_allclose(mem[key], ref_arr, atol=1e-6)
    for w_g, w_ref in zip(all_weights(trainer.agent), all_weights(ref)):
        np.testing.assert_allclose(w_g, w_ref, atol=1e-4)
    assert len(closs) == 3
    for got, want in closs:
        assert got == pytest.approx(want, rel=1e-3)


def test_graph_run_replays_as_the_gym_loop_robot_arm():
    """RobotArm with the score limit: episodes end early on termination (-10 or +10)."""
    cfg = config(ARM, time_steps=60, memory_size=64, batch_size=8, exploration=0.2)
    cfg["env_options"] = {}  # the env's default score_limit = 10
    trainer, ref, _ = replay_in_gym(ARM, cfg, seed=2, episodes=4)
    assert trainer.memory_arrays()["count"] == ref.memory.count
    for w_g, w_ref in zip(all_weights(trainer.agent), all_weights(ref)):
        np.testing.assert_allclose(w_g, w_ref, atol=1e-4)


# ------------------------------------------------------------------ memory, statistics
def test_replay_memory_wraps():
    cfg = config(MC, time_steps=40, memory_size=50, batch_size=10)
    trainer = GraphEngine(MC, cfg, seed=1, episodes_per_call=3)
    _, trace, _ = trace_episodes(trainer, 3)  # 120 transitions into 50 slots
    mem = trainer.memory_arrays()
    assert mem["count"] == 120 and mem["obs"].shape == (50, 2)
    for i in range(70, 120):  # the last 50 transitions, at slot i mod 50
        slot = i % 50
        np.testing.assert_array_equal(mem["obs"][slot], trace["obs"][i])
        np.testing.assert_array_equal(mem["action"][slot], trace["action"][i])
        np.testing.assert_array_equal(mem["next_obs"][slot], trace["next_obs"][i])
        assert mem["reward"][slot, 0] == np.float32(trace["reward"][i])
    # minibatches: none before 10 transitions, then indices below the number stored
    idx = trace["batch_idx"]
    assert np.all(idx[:9] == -1) and np.all(idx[9:] >= 0)
    for t in range(9, 120):
        assert idx[t].max() < min(t + 1, 50)
    assert len(np.unique(idx[60:])) == 50  # every slot is sampled once the memory is full
    # the memory persists between calls: transitions 120..159 go to slots 20..49, 0..9
    trainer.run_episodes(1)
    after = trainer.memory_arrays()
    assert after["count"] == 160
    np.testing.assert_array_equal(after["obs"][10:20], mem["obs"][10:20])
    changed = np.any(after["obs"] != mem["obs"], axis=1)
    assert changed[20:50].all() and changed[:10].all()


def test_episode_statistics():
    cfg = config(ARM, time_steps=50, memory_size=500, batch_size=40, exploration=0.5)
    cfg["env_options"] = {"score_limit": 10}
    trainer = GraphEngine(ARM, cfg, seed=5, episodes_per_call=6)
    results, trace, _ = trace_episodes(trainer, 6)
    assert [r.episode for r in results] == list(range(6))
    ends = np.cumsum([r.steps for r in results])
    assert ends[-1] == len(trace["reward"])
    start = 0
    for r, end in zip(results, ends):
        assert 1 <= r.steps <= 50
        assert r.ret == pytest.approx(trace["reward"][start:end].sum())
        assert r.terminated == bool(trace["terminated"][end - 1])
        assert r.terminated or (r.steps == 50 and trace["truncated"][end - 1])
        assert r.terminated == (abs(r.ret) >= 10)
        assert not trace["terminated"][start:end - 1].any() and not trace["truncated"][start:end - 1].any()
        assert r.wall_s > 0
        start = end
    assert any(r.terminated for r in results) and any(not r.terminated for r in results)
    # losses: nan while the memory holds fewer than batch_size transitions
    assert ends[-1] >= 40
    first_update = int(np.argmax(trace["batch_idx"][:, 0] >= 0))
    assert first_update == 39
    for r, end in zip(results, ends):
        assert math.isnan(r.critic_loss) == (end <= 39)
        assert math.isnan(r.actor_loss) == (end <= 39)


# ------------------------------------------------------------------ determinism, calls, errors
def test_results_do_not_depend_on_episodes_per_call():
    cfg = config(MC, time_steps=80, memory_size=300, batch_size=16, exploration=0.1)
    one = GraphEngine(MC, cfg, seed=8, episodes_per_call=1)
    four = GraphEngine(MC, cfg, seed=8, episodes_per_call=4)
    a = one.run_episodes(2) + one.run_episodes(3)
    b = list(four.train(5))  # train() is the generator interface of agents.loop.train
    assert [(r.episode, r.ret, r.steps, r.critic_loss) for r in a] == \
           [(r.episode, r.ret, r.steps, r.critic_loss) for r in b]
    assert [r.episode for r in b] == [0, 1, 2, 3, 4]
    for w1, w4 in zip(all_weights(one.agent), all_weights(four.agent)):
        np.testing.assert_array_equal(w1, w4)
    other = GraphEngine(MC, cfg, seed=9, episodes_per_call=4).run_episodes(2)
    assert [r.ret for r in other] != [r.ret for r in b[:2]]


def test_divergence_raises_after_the_finished_episodes():
    cfg = config(MC, time_steps=30, memory_size=300, batch_size=40)
    trainer = GraphEngine(MC, cfg, seed=0, episodes_per_call=3)
    w = trainer.agent.critic.get_weights()
    trainer.agent.critic.set_weights([np.full_like(x, np.nan) for x in w])
    seen = []
    with pytest.raises(TrainingDiverged, match="episode 1"):
        for r in trainer.train(3):
            seen.append(r)
    assert [r.episode for r in seen] == [0]  # episode 0 ran no update (memory < batch)
    assert math.isnan(seen[0].critic_loss)


def test_errors():
    with pytest.raises(TwinError, match="no TF twin"):
        GraphEngine("Pendulum-v1", config(MC), seed=0)
    with pytest.raises(ValueError):
        GraphEngine(MC, config(MC), seed=0, episodes_per_call=0)
    trainer = GraphEngine(MC, config(MC, time_steps=20), seed=0, episodes_per_call=2)
    with pytest.raises(ValueError, match="1 <= k <= 2"):
        trace_episodes(trainer, 3)


def test_save_and_evaluate(tmp_path):
    cfg = config(ARM, time_steps=40)
    trainer = GraphEngine(ARM, cfg, seed=0, episodes_per_call=2)
    assert trainer.compile() > 0 and trainer.episode == 0
    trainer.run_episodes(2)
    trainer.save(tmp_path)
    assert (tmp_path / "actor.weights.h5").is_file() and (tmp_path / "critic.weights.h5").is_file()
    _, agent = build(ARM, cfg, 1)
    agent.actor.load_weights(tmp_path / "actor.weights.h5")
    for a, b in zip(agent.actor.get_weights(), trainer.agent.actor.get_weights()):
        np.testing.assert_array_equal(a, b)
    rows = trainer.evaluate(3, seed=50)
    assert [set(r) for r in rows] == [{"episode", "seed", "return", "steps", "terminated"}] * 3
    assert [r["seed"] for r in rows] == [50, 51, 52]
    assert all(r["steps"] == 40 for r in rows)  # ddpg preset: no score limit
    assert rows == trainer.evaluate(3, seed=50)  # noiseless and keyed by the seed
    assert [r["return"] for r in rows] != [r["return"] for r in trainer.evaluate(3, seed=60)]
    # evaluation starts do not depend on the run's seed
    other = GraphEngine(ARM, cfg, seed=7)
    other.agent.actor.set_weights(trainer.agent.actor.get_weights())
    assert other.evaluate(3, seed=50) == rows


# ------------------------------------------------------------------ learning
@pytest.mark.parametrize("seed", [0, 1])
def test_learns_mountain_car(seed):
    """The Table 1 (ddpg) preset with a faster, stronger OU noise (ou_dt 0.1, sigma 0.5)
    so that exploration reaches the goal: within 80 episodes the noiseless actor, checked
    after every 8, reaches the goal from every start (+100, minus the action cost). With
    the presets' own noise the car did not reach the goal once in 218-300 episodes here
    (the paper's noise is too slow and weak for MountainCar's exploration), so there would
    be nothing to learn from on a short budget; the noise changes only the exploration, not
    what is tested. DDPG's actor does not improve monotonically: on seeds 0-9 it first
    reached the goal from all 5 starts after 16-48 episodes and 6 of them lost it again for
    a while before episode 96, and which seeds do depends on the CPU's float32 rounding
    (seed 0 at episode 80 learned on one CPU type and not on another), so the test asks for
    a learned snapshot within the budget, not for the last one."""
    cfg = config(MC, "ddpg", ou_dt=0.1, noise_std=0.5)
    trainer = GraphEngine(MC, cfg, seed=seed, episodes_per_call=8)
    untrained = [r["return"] for r in trainer.evaluate(5, seed=100)]
    assert max(untrained) < 1.0  # an actor that does not reach the goal scores <= 0
    results, snapshots = [], []
    for _ in range(10):
        results += trainer.run_episodes(8)
        snapshots.append(trainer.evaluate(5, seed=100))
    assert len(results) == 80 and sum(r.terminated for r in results[-20:]) >= 15
    learned = [k for k, rows in enumerate(snapshots)
               if all(r["terminated"] for r in rows) and np.mean([r["return"] for r in rows]) > 80]
    assert learned, [round(float(np.mean([r["return"] for r in rows])), 1) for rows in snapshots]
