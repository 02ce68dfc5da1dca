"""RobotArm-v0: the paper's two-link planar arm ("2DRobot") as a continuous-action gymnasium env.

The geometry, reward and rendering follow the public gym-robot-arm `robot-arm-v0`
environment; the continuous action, the gymnasium reset and the optional score limit are
this project's documented adaptations (docs/REPRODUCTION.md section 2).
"""

from __future__ import annotations

import math
import os

import gymnasium as gym
import numpy as np
from gymnasium import spaces

WINDOW = 600
LINK = 100.0
HALF_PI = math.pi / 2.0

BACKGROUND = (50, 168, 52)
TARGET_COLOUR = (255, 0, 0)
LINK_COLOUR = (255, 255, 255)
JOINT_COLOUR = (0, 0, 0)
TIP_COLOUR = (0, 0, 255)


def forward_kinematics(t1, t2):
    """Return (elbow, tip) positions in env coordinates (px, y up) for joint angles t1, t2.

    t2 is measured relative to link 1. Works on floats or NumPy arrays.
    """
    elbow_x = LINK * np.cos(t1)
    elbow_y = LINK * np.sin(t1)
    tip_x = elbow_x + LINK * np.cos(t1 + t2)
    tip_y = elbow_y + LINK * np.sin(t1 + t2)
    return (elbow_x, elbow_y), (tip_x, tip_y)


def tip_position(angles) -> np.ndarray:
    """Tip position (x, y) of the arm for the two joint angles."""
    _, tip = forward_kinematics(float(angles[0]), float(angles[1]))
    return np.array(tip, dtype=np.float64)


class RobotArmEnv(gym.Env):
    """Two-link arm whose tip must reach a red target.

    Observation: [target_x, target_y, t1, t2] (px, px, rad, rad), float32, unnormalised.
    Action: Box([-1, 1]^2); joint i moves by ``rate * a_i`` and is clipped to [0, pi/2].
    Reward per step: 0; -1 if the tip did not get closer to the target; +1 (overriding
    -1) when the tip is within ``tolerance`` px of it.
    Termination: when |running score| >= ``score_limit`` (None: never; episodes then end
    only by the TimeLimit of the run).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 50}

    def __init__(self, render_mode: str | None = None, rate: float = 0.01,
                 tolerance: float = 10.0, score_limit: float | None = 10):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}, got {render_mode!r}")
        if not rate > 0:
            raise ValueError(f"rate must be > 0, got {rate}")
        if not tolerance > 0:
            raise ValueError(f"tolerance must be > 0, got {tolerance}")
        if score_limit is not None and not score_limit > 0:
            raise ValueError(f"score_limit must be > 0 or None, got {score_limit}")
        self.render_mode = render_mode
        self.rate = float(rate)
        self.tolerance = float(tolerance)
        self.score_limit = None if score_limit is None else float(score_limit)

        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.observation_space = spaces.Box(
            low=np.array([-2 * LINK, -2 * LINK, 0.0, 0.0], dtype=np.float32),
            high=np.array([2 * LINK, 2 * LINK, HALF_PI, HALF_PI], dtype=np.float32),
            dtype=np.float32,
        )
        self.angles = np.zeros(2, dtype=np.float64)
        self.target = np.zeros(2, dtype=np.float64)
        self.prev_distance = 0.0
        self.score = 0.0
        self._screen = None
        self._clock = None

    # -- helpers -----------------------------------------------------------------
    def _obs(self) -> np.ndarray:
        return np.array([self.target[0], self.target[1], self.angles[0], self.angles[1]],
                        dtype=np.float32)

    def _distance(self) -> float:
        return float(np.linalg.norm(tip_position(self.angles) - self.target))

    def _info(self, distance: float) -> dict:
        return {
            "distance": distance,
            "tip_position": tip_position(self.angles),
            "target_position": self.target.copy(),
            "score": self.score,
        }

    # -- gymnasium API --------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = options or {}
        unknown = set(options) - {"angles", "target"}
        if unknown:
            raise ValueError(f"unknown reset options {sorted(unknown)}; valid: angles, target")
        # Target first, then the joints, both from the env's own generator.
        target_angles = self.np_random.uniform(0.0, HALF_PI, size=2)
        joint_angles = self.np_random.uniform(0.0, HALF_PI, size=2)
        if "target" in options:
            target = np.asarray(options["target"], dtype=np.float64)
            if target.shape != (2,):
                raise ValueError(f"options['target'] must be [x, y], got {options['target']!r}")
            self.target = target
        else:
            self.target = tip_position(target_angles)
        if "angles" in options:
            angles = np.asarray(options["angles"], dtype=np.float64)
            if angles.shape != (2,):
                raise ValueError(f"options['angles'] must be [t1, t2], got {options['angles']!r}")
            self.angles = np.clip(angles, 0.0, HALF_PI)
        else:
            self.angles = joint_angles
        self.score = 0.0
        self.prev_distance = self._distance()
        if self.render_mode == "human":
            self.render()
        return self._obs(), self._info(self.prev_distance)

    def step(self, action):
        a = np.clip(np.asarray(action, dtype=np.float64).reshape(2), -1.0, 1.0)
        self.angles = np.clip(self.angles + self.rate * a, 0.0, HALF_PI)
        distance = self._distance()
        reward = 0.0
        if distance >= self.prev_distance:
            reward = -1.0
        if distance < self.tolerance:
            reward = 1.0
        self.prev_distance = distance
        self.score += reward
        terminated = self.score_limit is not None and abs(self.score) >= self.score_limit
        if self.render_mode == "human":
            self.render()
        return self._obs(), reward, bool(terminated), False, self._info(distance)

    # -- rendering ------------------------------------------------------------------
    def _draw(self, surface):
        import pygame

        def screen(p):
            return (int(round(WINDOW / 2 + p[0])), int(round(WINDOW / 2 - p[1])))

        base = (0.0, 0.0)
        elbow, tip = forward_kinematics(self.angles[0], self.angles[1])
        surface.fill(BACKGROUND)
        pygame.draw.circle(surface, TARGET_COLOUR, screen(self.target), 12)
        pygame.draw.line(surface, LINK_COLOUR, screen(base), screen(elbow), 5)
        pygame.draw.line(surface, LINK_COLOUR, screen(elbow), screen(tip), 5)
        pygame.draw.circle(surface, JOINT_COLOUR, screen(base), 10)
        pygame.draw.circle(surface, JOINT_COLOUR, screen(elbow), 10)
        pygame.draw.circle(surface, TIP_COLOUR, screen(tip), 8)

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        os.environ.setdefault("SDL_AUDIODRIVER", "dummy")  # the arm makes no sound
        import pygame

        if self.render_mode == "human":
            if self._screen is None:
                pygame.init()
                pygame.display.init()
                pygame.display.set_caption("RobotArm-v0")
                self._screen = pygame.display.set_mode((WINDOW, WINDOW))
                self._clock = pygame.time.Clock()
            self._draw(self._screen)
            pygame.event.pump()
            pygame.display.flip()
            self._clock.tick(self.metadata["render_fps"])
            return None
        surface = pygame.Surface((WINDOW, WINDOW))
        self._draw(surface)
        # surfarray is (width, height, 3); images are (height, width, 3).
        return np.transpose(np.array(pygame.surfarray.pixels3d(surface)), (1, 0, 2)).copy()

    def close(self):
        if self._screen is not None:
            import pygame

            pygame.display.quit()
            pygame.quit()
            self._screen = None
            self._clock = None
