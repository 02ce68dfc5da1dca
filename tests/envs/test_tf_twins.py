"""Tests of envs.tf_twins: each TF twin, run as the graph engine runs it (XLA), gives the
gymnasium env's observations, rewards, termination and truncation for the same start
states and actions (random, saturated, out of range, closed-loop controllers and a Keras
actor), over thousands of steps; reset sampling; option handling."""

import math

import numpy as np
import pytest
import tensorflow as tf

import envs
from agents.networks import build_actor
from envs.robot_arm import OBS_SCALE
from envs.tf_twins import (
    TWIN_ENV_IDS,
    TWINS,
    MountainCarTwin,
    RobotArmTwin,
    TwinError,
    has_twin,
    make_twin,
)

MC, ARM = "MountainCarContinuous-v0", "RobotArm-v0"
OBS_ATOL = 1e-6   # float32 tolerance on observations of magnitude <= 200 is ~1e-5; MC is ~1
REW_ATOL = 1e-7


def twin_rollout(twin, state, policy, max_steps, jit=True):
    """Run the twin from `state` until termination, truncation or `max_steps` inside one
    tf.function; `policy(t, obs)` gives the float32 action. Returns NumPy arrays."""
    obs_dim, act_dim = twin.obs_dim, twin.act_dim

    @tf.function(jit_compile=jit)
    def run(state):
        def body(t, state, o, acts, obs, rew, term, trunc, done):
            a = tf.reshape(tf.cast(policy(t, o), tf.float32), [act_dim])
            state, o2, r, te, tr = twin.step(state, a)
            i = [[t]]
            return (t + 1, state, o2,
                    tf.tensor_scatter_nd_update(acts, i, a[None]),
                    tf.tensor_scatter_nd_update(obs, i, o2[None]),
                    tf.tensor_scatter_nd_update(rew, i, r[None]),
                    tf.tensor_scatter_nd_update(term, i, te[None]),
                    tf.tensor_scatter_nd_update(trunc, i, tr[None]),
                    te | tr)

        init = (tf.constant(0), state, twin.observation(state),
                tf.zeros([max_steps, act_dim]), tf.zeros([max_steps, obs_dim]),
                tf.zeros([max_steps], tf.float64), tf.zeros([max_steps], tf.bool),
                tf.zeros([max_steps], tf.bool), tf.constant(False))
        out = tf.while_loop(lambda t, *rest: (t < max_steps) & tf.logical_not(rest[-1]), body, init)
        return out[0], out[3], out[4], out[5], out[6], out[7]

    n, acts, obs, rew, term, trunc = (x.numpy() for x in run(state))
    n = int(n)
    return {"actions": acts[:n], "obs": obs[:n], "reward": rew[:n], "terminated": term[:n],
            "truncated": trunc[:n]}


def gym_replay(env, actions):
    out = {"obs": [], "reward": [], "terminated": [], "truncated": []}
    for a in actions:
        obs, r, te, tr, _ = env.step(np.asarray(a, np.float32))
        out["obs"].append(obs)
        out["reward"].append(r)
        out["terminated"].append(te)
        out["truncated"].append(tr)
        if te or tr:
            break
    return {k: np.asarray(v) for k, v in out.items()}


def compare_episodes(env_id, time_steps, policies, seeds, env_options=None, jit=True):
    """For each seed and policy: reset the gym env, start the twin in the same state,
    run the twin, replay its actions in gym, compare. Returns (total steps, terminations,
    exact observation matches)."""
    env = envs.make_env(env_id, time_steps, env_options=env_options)
    twin = make_twin(env_id, time_steps, env_options)
    steps = terminations = exact = 0
    try:
        for seed in seeds:
            for policy in policies:
                obs0, _ = env.reset(seed=seed)
                state = twin.state_from_env(env)
                np.testing.assert_array_equal(twin.observation(state).numpy(), obs0)
                tw = twin_rollout(twin, state, policy, time_steps, jit=jit)
                gy = gym_replay(env, tw["actions"])
                n = len(gy["reward"])
                assert len(tw["reward"]) == n, f"episode lengths differ (seed {seed})"
                np.testing.assert_allclose(tw["obs"], gy["obs"], rtol=0, atol=OBS_ATOL)
                np.testing.assert_allclose(tw["reward"], gy["reward"], rtol=0, atol=REW_ATOL)
                np.testing.assert_array_equal(tw["terminated"], gy["terminated"])
                np.testing.assert_array_equal(tw["truncated"], gy["truncated"])
                assert bool(gy["terminated"][-1] or gy["truncated"][-1])
                steps += n
                terminations += int(gy["terminated"][-1])
                exact += int(np.sum(np.all(tw["obs"] == gy["obs"], axis=1)))
    finally:
        env.close()
    return steps, terminations, exact


def table_policy(actions):
    table = tf.constant(np.asarray(actions, np.float32))
    return lambda t, o: table[tf.minimum(t, table.shape[0] - 1)]


def actor_policy(obs_dim, act_dim, seed, scale):
    """A Keras actor with random weights, its layers scaled so that actions span [-1, 1]."""
    tf.keras.utils.set_random_seed(seed)
    actor = build_actor(obs_dim, act_dim, [16, 16])
    actor.set_weights([w * scale for w in actor.get_weights()])
    return lambda t, o: actor(o[None], training=False)[0]


# ------------------------------------------------------------------ spaces, options
@pytest.mark.parametrize("env_id, options", [(MC, None), (ARM, None), (ARM, {"scale_obs": True})])
def test_twin_spaces_match_env(env_id, options):
    env = envs.make_env(env_id, 50, env_options=options)
    twin = make_twin(env_id, 50, options)
    assert (twin.obs_dim,) == env.observation_space.shape
    assert (twin.act_dim,) == env.action_space.shape
    np.testing.assert_array_equal(twin.low, env.action_space.low)
    np.testing.assert_array_equal(twin.high, env.action_space.high)
    env.close()


def test_make_twin_errors():
    assert has_twin(MC) and has_twin(ARM) and not has_twin("Pendulum-v1")
    assert sorted(TWIN_ENV_IDS) == sorted(TWINS)  # envs.make's TF-free names are the twins'
    with pytest.raises(TwinError, match="no TF twin"):
        make_twin("Pendulum-v1", 10)
    with pytest.raises(TwinError, match="does not model"):
        make_twin(ARM, 10, {"colour": "red"})
    with pytest.raises(TwinError):
        make_twin(MC, 0)
    twin = make_twin(ARM, 10, {"score_limit": None, "rate": 0.02})
    assert twin.score_limit is None and twin.rate == 0.02 and twin.scale_obs is False
    # the env's own option checks, shared with the twin
    for bad in ({"rate": 0}, {"tolerance": -1}, {"score_limit": 0}, {"scale_obs": "yes"}):
        with pytest.raises(TwinError, match=next(iter(bad))):
            make_twin(ARM, 10, bad)
        with pytest.raises(envs.EnvError, match=next(iter(bad))):
            envs.make_env(ARM, 10, env_options=bad)
    with pytest.raises(TwinError, match="does not model"):
        make_twin(MC, 10, {"scale_obs": True})


def test_twin_shares_the_env_modules_constants():
    from envs import robot_arm

    assert RobotArmTwin.LINK is robot_arm.LINK and RobotArmTwin.HALF_PI is robot_arm.HALF_PI


# ------------------------------------------------------------------ MountainCar
def mc_policies(rng):
    rand = rng.uniform(-1, 1, size=(500, 1))
    sat = np.where(rng.random((500, 1)) < 0.5, -1.0, 1.0)
    blocks = np.repeat(np.where(np.arange(10) % 2 == 0, -1.0, 1.0), 50)[:, None]
    return [
        table_policy(rand),
        table_policy(sat),
        table_policy(blocks),
        # bang-bang on the velocity's sign: reaches the goal (termination, +100)
        lambda t, o: tf.where(o[1] >= 0.0, 1.0, -1.0)[None],
        actor_policy(2, 1, seed=int(rng.integers(1 << 30)), scale=3.0),
    ]


def test_mountain_car_twin_matches_gymnasium():
    rng = np.random.default_rng(11)
    steps, terminations, exact = compare_episodes(MC, 500, mc_policies(rng), seeds=[1, 2, 3])
    assert steps >= 4000
    assert terminations >= 3  # the bang-bang controller reaches the goal from every start
    # Bit-identical for actions in [-1, 1] (see envs/tf_twins.py), not just within tolerance.
    assert exact == steps


def test_mountain_car_twin_out_of_range_actions_and_time_limit():
    """Actions outside [-1, 1] (gymnasium clips the force but charges the raw action),
    a short time limit (truncation), and the non-XLA graph."""
    rng = np.random.default_rng(5)
    wide = table_policy(rng.uniform(-2.5, 2.5, size=(200, 1)))
    steps, _, _ = compare_episodes(MC, 200, [wide], seeds=[7, 8, 9, 10, 11])
    assert steps == 1000
    steps, _, _ = compare_episodes(MC, 120, [wide, lambda t, o: tf.where(o[1] >= 0.0, 1.0, -1.0)[None]],
                                   seeds=[3, 4], jit=False)
    assert steps >= 300


def test_mountain_car_goal_velocity_option():
    rng = np.random.default_rng(2)
    steps, terminations, _ = compare_episodes(
        MC, 300, [lambda t, o: tf.where(o[1] >= 0.0, 1.0, -1.0)[None], table_policy(rng.uniform(-1, 1, (300, 1)))],
        seeds=[4, 5], env_options={"goal_velocity": 0.02})
    assert steps >= 600


# ------------------------------------------------------------------ RobotArm
def reach_policy(twin, gain=0.05):
    """Jacobian-transpose controller towards the target: gets within 10 px (+1 rewards),
    then jitters around it and against the joint limits (ties)."""
    scale = tf.constant(OBS_SCALE if twin.scale_obs else (1.0,) * 4, tf.float64)

    def policy(t, o):
        o = tf.cast(o, tf.float64) * scale  # back to px and rad under scale_obs
        angles = o[2:]
        target = o[:2]
        t1, t12 = angles[0], angles[0] + angles[1]
        err = target - twin.tip(angles)
        jac = tf.stack([[-100 * tf.sin(t1) - 100 * tf.sin(t12), -100 * tf.sin(t12)],
                        [100 * tf.cos(t1) + 100 * tf.cos(t12), 100 * tf.cos(t12)]])
        a = gain * tf.linalg.matvec(jac, err, transpose_a=True)
        return tf.cast(tf.clip_by_value(a, -1.0, 1.0), tf.float32)
    return policy


def arm_policies(rng, twin):
    rand = rng.uniform(-1, 1, size=(500, 2))
    sat = np.where(rng.random((500, 2)) < 0.5, -1.0, 1.0)
    # long pushes against the joint limits, and holds (zero actions): exact distance ties
    limits = np.repeat(np.array([[1, 1], [-1, -1], [0, 0], [1, -1], [0.5, 0]]), 100, axis=0)
    held = rand * (rng.random((500, 1)) < 0.7)
    return [table_policy(rand), table_policy(sat), table_policy(limits), table_policy(held),
            reach_policy(twin), actor_policy(4, 2, seed=int(rng.integers(1 << 30)), scale=2.0)]


@pytest.mark.parametrize("scale_obs", [False, True])
def test_robot_arm_twin_matches_gymnasium_fixed_length(scale_obs):
    """The paper's observation and the scale_obs deviation: the same observations (bit for
    bit in >= 99% of steps), rewards and episode ends as gymnasium."""
    rng = np.random.default_rng(3)
    opts = {"score_limit": None, "scale_obs": scale_obs}
    twin = make_twin(ARM, 500, opts)
    assert twin.scale_obs is scale_obs
    steps, terminations, exact = compare_episodes(ARM, 500, arm_policies(rng, twin), seeds=[1, 2], env_options=opts)
    assert steps == 6000 and terminations == 0
    assert exact >= 0.99 * steps


def test_robot_arm_scaled_observation_is_the_unscaled_one_divided():
    """scale_obs divides [target_x, target_y, t1, t2] by [200, 200, pi/2, pi/2], in the
    twin as in the env, and the env's observation space follows."""
    plain = make_twin(ARM, 10)
    scaled = make_twin(ARM, 10, {"scale_obs": True})
    env = envs.make_env(ARM, 10, env_options={"scale_obs": True})
    np.testing.assert_array_equal(env.observation_space.low, [-1, -1, 0, 0])
    np.testing.assert_array_equal(env.observation_space.high, [1, 1, 1, 1])
    for seed in range(20):
        obs, _ = env.reset(seed=seed)
        state = scaled.state_from_env(env)
        np.testing.assert_array_equal(scaled.observation(state).numpy(), obs)
        expected = plain.observation(state).numpy().astype(np.float64) / np.array(OBS_SCALE)
        np.testing.assert_allclose(obs, expected, rtol=1e-6, atol=0)
        assert env.observation_space.contains(obs)
    env.close()


def test_robot_arm_twin_rewards_cover_every_rule():
    """The comparison above exercises -1 (farther, and exact ties), 0 (closer) and +1."""
    rng = np.random.default_rng(3)
    opts = {"score_limit": None}
    twin = make_twin(ARM, 500, opts)
    env = envs.make_env(ARM, 500, env_options=opts)
    seen = set()
    ties = 0
    for policy in arm_policies(rng, twin):
        env.reset(seed=1)
        tw = twin_rollout(twin, twin.state_from_env(env), policy, 500)
        seen |= set(np.unique(tw["reward"]).tolist())
        ties += int(np.sum(np.all(tw["actions"] == 0, axis=1)))
    env.close()
    assert seen == {-1.0, 0.0, 1.0}
    assert ties > 100


def test_robot_arm_twin_score_limit_termination():
    rng = np.random.default_rng(4)
    twin = make_twin(ARM, 300)
    policies = [table_policy(rng.uniform(-1, 1, (300, 2))), reach_policy(twin),
                table_policy(np.zeros((300, 2)))]
    steps, terminations, _ = compare_episodes(ARM, 300, policies, seeds=[5, 6, 7])
    assert terminations >= 6  # random and held actions reach -10; the controller reaches +10
    compare_episodes(ARM, 300, policies[:2], seeds=[8], env_options={"score_limit": 3, "rate": 0.03,
                                                                     "tolerance": 15.0}, jit=False)


# ------------------------------------------------------------------ reset sampling
def test_mountain_car_reset_distribution_and_determinism():
    twin = MountainCarTwin(100)
    reset = tf.function(lambda k: twin.reset(k), jit_compile=True)
    pos = np.array([reset(tf.constant([9, i], tf.int64))["pos"].numpy() for i in range(300)])
    assert pos.min() >= -0.6 and pos.max() < -0.4 and pos.std() > 0.04
    s = reset(tf.constant([9, 3], tf.int64))
    again = tf.function(lambda k: twin.reset(k), jit_compile=True)(tf.constant([9, 3], tf.int64))
    assert s["pos"].numpy() == again["pos"].numpy() and s["vel"].numpy() == 0.0
    assert bool(s["fresh"]) and int(s["t"]) == 0
    assert reset(tf.constant([10, 3], tf.int64))["pos"].numpy() != s["pos"].numpy()


def test_robot_arm_reset_distribution():
    twin = RobotArmTwin(100)
    reset = tf.function(lambda k: twin.reset(k), jit_compile=True)
    states = [reset(tf.constant([1, i], tf.int64)) for i in range(300)]
    angles = np.array([s["angles"].numpy() for s in states])
    target = np.array([s["target"].numpy() for s in states])
    assert angles.min() >= 0 and angles.max() < math.pi / 2
    assert np.all(np.linalg.norm(target, axis=1) <= 200 + 1e-9)
    assert target[:, 0].min() >= -100 - 1e-9 and target[:, 1].min() >= -1e-9
    assert target[:, 0].std() > 20 and target[:, 1].std() > 20
    # the previous distance starts at the initial distance, the score at 0
    s = states[0]
    from envs.robot_arm import tip_position
    d = np.linalg.norm(tip_position(s["angles"].numpy()) - s["target"].numpy())
    assert abs(float(s["prev"]) - d) < 1e-9 and float(s["score"]) == 0.0
