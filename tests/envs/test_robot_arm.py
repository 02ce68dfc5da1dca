"""RobotArm-v0: kinematics, targets, reward rules, termination, clipping, rendering, API."""

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import envs  # noqa: F401  (registers RobotArm-v0)
from envs.robot_arm import RobotArmEnv, forward_kinematics, tip_position

HALF_PI = math.pi / 2


def test_forward_kinematics_hand_computed():
    np.testing.assert_allclose(tip_position([0, 0]), [200, 0], atol=1e-9)
    np.testing.assert_allclose(tip_position([HALF_PI, 0]), [0, 200], atol=1e-9)
    np.testing.assert_allclose(tip_position([0, HALF_PI]), [100, 100], atol=1e-9)
    np.testing.assert_allclose(tip_position([HALF_PI, HALF_PI]), [-100, 100], atol=1e-9)
    # 30 and 60 degrees: elbow (100 cos 30, 100 sin 30), tip adds (100 cos 90, 100 sin 90)
    (ex, ey), (tx, ty) = forward_kinematics(math.radians(30), math.radians(60))
    assert (ex, ey) == pytest.approx((86.60254037844386, 50.0))
    assert (tx, ty) == pytest.approx((86.60254037844386, 150.0))


def test_targets_lie_in_the_reachable_region():
    env = RobotArmEnv()
    for seed in range(300):
        obs, info = env.reset(seed=seed)
        x, y = info["target_position"]
        r = math.hypot(x, y)
        # |tip| = 200 cos(t2 / 2) with t2 in [0, pi/2]: r in [100 sqrt 2, 200]
        assert 100 * math.sqrt(2) - 1e-9 <= r <= 200 + 1e-9
        t2 = 2 * math.acos(min(1.0, r / 200))
        t1 = math.atan2(y, x) - t2 / 2  # the first joint angle that reaches it
        assert -1e-7 <= t1 <= HALF_PI + 1e-7 and y >= -1e-9
        assert -100 - 1e-9 <= x <= 200 + 1e-9
        np.testing.assert_allclose(obs[:2], [x, y], rtol=1e-6)
        assert 0 <= obs[2] <= HALF_PI and 0 <= obs[3] <= HALF_PI


def _env_at(angles, target, **kwargs):
    env = RobotArmEnv(**kwargs)
    env.reset(seed=0, options={"angles": angles, "target": target})
    return env


def test_reward_minus_one_when_not_closer():
    env = _env_at([0, 0], [0, 200])  # tip at (200, 0), target straight up
    _, r, *_ = env.step([-1, 0])  # t1 cannot go below 0: no movement, distance equal
    assert r == -1
    _, r, _, _, info = env.step([0, 0])  # holding still: not closer
    assert r == -1
    assert info["distance"] == pytest.approx(math.hypot(200, 200))


def test_reward_zero_when_closer():
    env = _env_at([0, 0], [0, 200])
    obs, r, terminated, truncated, info = env.step([1, 0])  # t1 += 0.01 turns the tip towards the target
    assert r == 0
    assert obs[2] == pytest.approx(0.01)
    assert info["distance"] < math.hypot(200, 200)
    np.testing.assert_allclose(info["tip_position"], tip_position([0.01, 0]))
    np.testing.assert_allclose(info["target_position"], [0, 200])


def test_reward_plus_one_inside_tolerance():
    target = tip_position([0.5, 0.5])
    env = _env_at([0.5, 0.5], target)
    _, r, _, _, info = env.step([0, 0])  # not closer (equal) but inside 10 px: +1 overrides -1
    assert info["distance"] < 10 and r == 1
    env = _env_at([0.5, 0.5], tip_position([0.5 + 0.04, 0.5]))  # ~8 px away, moving away
    _, r, _, _, info = env.step([-1, 0])
    assert 8 < info["distance"] < 10 and r == 1


def test_terminates_at_score_limit_and_not_without():
    env = _env_at([0, 0], [0, 200], score_limit=10)
    flags = [env.step([0, 0])[2] for _ in range(10)]
    assert flags == [False] * 9 + [True]
    assert env.score == -10
    env = _env_at([0.5, 0.5], tip_position([0.5, 0.5]), score_limit=10)
    flags = [env.step([0, 0])[2] for _ in range(10)]
    assert flags == [False] * 9 + [True] and env.score == 10
    env = _env_at([0, 0], [0, 200], score_limit=None)
    assert not any(env.step([0, 0])[2] for _ in range(500))
    assert env.score == -500


def test_joint_clipping_at_bounds():
    env = _env_at([0.005, HALF_PI - 0.005], [0, 200])
    obs, *_ = env.step([-1, 1])
    assert obs[2] == 0.0 and obs[3] == np.float32(HALF_PI)
    obs, *_ = env.step([-1, 1])
    assert obs[2] == 0.0 and obs[3] == np.float32(HALF_PI)
    env = RobotArmEnv(rate=0.5)
    env.reset(seed=1, options={"angles": [1.5, 0.1], "target": [0, 200]})
    obs, *_ = env.step([5, -5])  # actions are clipped to [-1, 1] first: +0.5 then clipped
    assert obs[2] == np.float32(HALF_PI) and obs[3] == 0.0


def test_reset_is_seeded_and_draws_new_angles():
    env = RobotArmEnv()
    a, _ = env.reset(seed=3)
    b, _ = env.reset(seed=3)
    c, _ = env.reset()
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    assert env.prev_distance == pytest.approx(np.linalg.norm(tip_position(c[2:]) - c[:2]), rel=1e-5)


def test_bad_reset_options_raise():
    env = RobotArmEnv()
    with pytest.raises(ValueError, match="unknown reset options"):
        env.reset(options={"angle": [0, 0]})
    with pytest.raises(ValueError, match="target"):
        env.reset(options={"target": [1, 2, 3]})


def test_check_env_passes():
    check_env(gym.make("RobotArm-v0").unwrapped)
    check_env(gym.make("RobotArm-v0", render_mode="rgb_array").unwrapped)


def test_rgb_array_frame_shows_the_scene():
    env = gym.make("RobotArm-v0", render_mode="rgb_array", max_episode_steps=20)
    env.reset(seed=0, options={"angles": [0, 0], "target": [-50, 150]})
    for _ in range(5):
        env.step(env.action_space.sample())
    frame = env.render()
    assert frame.shape == (600, 600, 3) and frame.dtype == np.uint8
    assert tuple(frame[300 - 150, 300 - 50]) == (255, 0, 0)  # target centre, y up on screen
    assert tuple(frame[5, 5]) == (50, 168, 52)  # background
    tip = tip_position(env.unwrapped.angles)
    assert tuple(frame[int(round(300 - tip[1])), int(round(300 + tip[0]))]) == (0, 0, 255)
    assert tuple(frame[300, 300]) == (0, 0, 0)  # base joint
    env.close()


def test_human_render_headless_and_close_releases_pygame():
    import pygame

    env = RobotArmEnv(render_mode="human")
    env.reset(seed=0)
    env.step([1, 1])
    assert pygame.display.get_init()
    env.close()
    assert not pygame.display.get_init()


def test_make_env_applies_time_limit_and_options():
    env = envs.make_env("RobotArm-v0", 7, env_options={"score_limit": None})
    env.reset(seed=0)
    steps, done = 0, False
    while not done:
        _, _, term, trunc, _ = env.step([0, 0])
        steps += 1
        done = term or trunc
    assert steps == 7 and trunc and not term
    mc = envs.make_env("MountainCarContinuous-v0", 13)
    mc.reset(seed=0)
    for _ in range(13):
        _, _, term, trunc, _ = mc.step([0.0])
    assert trunc and not term


@pytest.mark.parametrize("env_id, message", [
    ("CartPole-v1", "Discrete action space"),
    ("NoSuchEnv-v0", "unknown env id 'NoSuchEnv-v0'"),
    ("MountainCarContinous-v0", "did you mean MountainCarContinuous-v0"),
])
def test_make_env_rejects_unusable_ids(env_id, message):
    with pytest.raises(envs.EnvError, match=message):
        envs.make_env(env_id, 10)


def test_scale_obs_divides_the_observation_and_its_bounds():
    """scale_obs (a documented deviation, default off) divides [x, y, t1, t2] by
    [200, 200, pi/2, pi/2]; dynamics and rewards are unchanged."""
    from envs.robot_arm import OBS_SCALE

    plain, scaled = RobotArmEnv(score_limit=None), RobotArmEnv(score_limit=None, scale_obs=True)
    assert not plain.scale_obs and scaled.scale_obs
    np.testing.assert_array_equal(plain.observation_space.high, np.float32([200, 200, HALF_PI, HALF_PI]))
    np.testing.assert_array_equal(scaled.observation_space.low, [-1, -1, 0, 0])
    np.testing.assert_array_equal(scaled.observation_space.high, [1, 1, 1, 1])
    a, _ = plain.reset(seed=4)
    b, _ = scaled.reset(seed=4)
    np.testing.assert_allclose(b, a / np.float32(OBS_SCALE), rtol=1e-6)
    rng = np.random.default_rng(0)
    for _ in range(200):
        action = rng.uniform(-1, 1, 2)
        oa, ra, *_ = plain.step(action)
        ob, rb, *_ = scaled.step(action)
        assert ra == rb and scaled.observation_space.contains(ob)
        np.testing.assert_allclose(ob, oa / np.float32(OBS_SCALE), rtol=1e-6)
    check_env(gym.make("RobotArm-v0", scale_obs=True).unwrapped)


def test_bad_options_raise():
    for bad in ({"rate": 0}, {"tolerance": 0}, {"score_limit": -1}, {"scale_obs": 1}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            RobotArmEnv(**bad)


def test_scale_obs_is_refused_on_an_env_without_it():
    with pytest.raises(envs.EnvError, match="MountainCarContinuous-v0 has no env option 'scale_obs'"):
        envs.make_env("MountainCarContinuous-v0", 10, env_options={"scale_obs": True})
