"""Environments: RobotArm-v0 (registered with gymnasium on import) and env construction helpers."""

import gymnasium as gym

from envs.make import PAPER_ENVS, EnvError, check_env_id, check_env_usable, make_env

if "RobotArm-v0" not in gym.envs.registry:
    gym.register(id="RobotArm-v0", entry_point="envs.robot_arm:RobotArmEnv", max_episode_steps=500)

__all__ = ["EnvError", "PAPER_ENVS", "check_env_id", "check_env_usable", "make_env"]
