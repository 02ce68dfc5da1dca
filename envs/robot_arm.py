"""RobotArm-v0: the paper's two-link planar arm ("2DRobot") as a continuous-action gymnasium env.

The geometry, reward and rendering follow the public gym-robot-arm `robot-arm-v0`
environment; the continuous action, the gymnasium reset, the optional score limit and the
optional observation scaling are this project's documented adaptations
(docs/REPRODUCTION.md, section "Environments"). The TF twin (envs/tf_twins.py,
`RobotArmTwin`) imports its constants and option checks from this module.

## Description

A planar arm of two links, 100 px each, is fixed at the centre of a 600 x 600 px window.
Joint 1 turns link 1 about the base, joint 2 turns link 2 relative to link 1; both joints
stay in [0, pi/2]. A red target is placed at a reachable point; the blue tip should reach
it. Env coordinates are in pixels with y pointing up (down on screen).

## Action Space

`Box(-1, 1, (2,), float32)`: one command per joint. Joint i moves by `rate * a_i` radians
(`rate` = 0.01 by default, the original's increment); actions outside [-1, 1] are clipped
first. a = +1 / -1 / 0 reproduces the original's discrete increase / decrease / hold.

## Observation Space

`Box(low, high, (4,), float32)`:

| Num | Observation | Min | Max | Unit | with `scale_obs=True` (Min, Max) |
|-----|-------------|-----|-----|------|----------------------------------|
| 0 | target x | -200 | 200 | px | target x / 200: -1, 1 |
| 1 | target y | -200 | 200 | px | target y / 200: -1, 1 |
| 2 | joint angle t1 | 0 | pi/2 | rad | t1 / (pi/2): 0, 1 |
| 3 | joint angle t2 (relative to link 1) | 0 | pi/2 | rad | t2 / (pi/2): 0, 1 |

The bounds of x and y are the arm's reach (2 x 100 px); targets actually lie in x in
[-100, 200], y in [0, 200]. By default the observation is the paper's, unnormalised.
`scale_obs=True` divides it by `OBS_SCALE` = [200, 200, pi/2, pi/2] (computed in float64
as a product with `1 / OBS_SCALE`, then rounded to float32) and the bounds follow; this is
a documented deviation from the paper, not its env.

## Transition Dynamics

`t_i <- clip(t_i + rate * clip(a_i, -1, 1), 0, pi/2)`; the target does not move. Forward
kinematics: tip x = 100 cos t1 + 100 cos(t1 + t2), y = 100 sin t1 + 100 sin(t1 + t2).
Angles, target and distances are float64; only the observation is float32.

## Reward

Per step, with d the new tip-to-target distance and d' the previous one: 0 by default;
-1 if d >= d' (including not moving, e.g. a zero action or both joints pushed against
their limits); +1, overriding -1, if d < `tolerance` (10 px by default).

## Starting State

`reset(seed=...)` draws, from the env's own `np_random`: two angles uniform in
[0, pi/2) whose tip position becomes the target (always reachable), then the two joint
angles uniform in [0, pi/2). The previous distance is set to the initial one. Reset
options `{"target": [x, y], "angles": [t1, t2]}` replace either draw (angles are clipped).

## Episode End

- Termination: when |running score| >= `score_limit` (default 10, the original rule);
  `score_limit=None` never terminates (the paper presets use it).
- Truncation: the run's `time_steps` (gymnasium's TimeLimit, applied by `envs.make_env`;
  500 when made with plain `gym.make`).

## Arguments

`gym.make("RobotArm-v0", render_mode=None, rate=0.01, tolerance=10.0, score_limit=10,
scale_obs=False)`; render modes "human" (pygame window) and "rgb_array" (600 x 600 x 3
frames). `info` holds `distance`, `tip_position`, `target_position` and `score`. These are
the `env_options` of a run config (e.g. `--set env_options.scale_obs=true`).
"""

from __future__ import annotations

import math
import os

import gymnasium as gym
import numpy as np
from gymnasium import spaces

WINDOW = 600
LINK = 100.0
REACH = 2 * LINK
HALF_PI = math.pi / 2.0
# scale_obs=True divides the observation [target_x, target_y, t1, t2] by these.
OBS_SCALE = (REACH, REACH, HALF_PI, HALF_PI)
# The constructor's options (the env_options of a run config) and their defaults.
OPTIONS = {"rate": 0.01, "tolerance": 10.0, "score_limit": 10, "scale_obs": False}

BACKGROUND = (50, 168, 52)
TARGET_COLOUR = (255, 0, 0)
LINK_COLOUR = (255, 255, 255)
JOINT_COLOUR = (0, 0, 0)
TIP_COLOUR = (0, 0, 255)


def check_options(rate=OPTIONS["rate"], tolerance=OPTIONS["tolerance"],
                  score_limit=OPTIONS["score_limit"], scale_obs=OPTIONS["scale_obs"]) -> dict:
    """The env's options, typed, or ValueError naming the bad one (shared with the TF twin)."""
    if not rate > 0:
        raise ValueError(f"rate must be > 0, got {rate}")
    if not tolerance > 0:
        raise ValueError(f"tolerance must be > 0, got {tolerance}")
    if score_limit is not None and not score_limit > 0:
        raise ValueError(f"score_limit must be > 0 or None, got {score_limit}")
    if not isinstance(scale_obs, (bool, np.bool_)):
        raise ValueError(f"scale_obs must be true or false, got {scale_obs!r}")
    return {"rate": float(rate), "tolerance": float(tolerance),
            "score_limit": None if score_limit is None else float(score_limit),
            "scale_obs": bool(scale_obs)}


def obs_factor(scale_obs: bool) -> np.ndarray | None:
    """The float64 factors the observation is multiplied by (1 / OBS_SCALE), or None."""
    return 1.0 / np.array(OBS_SCALE, dtype=np.float64) if scale_obs else None


def observation_bounds(scale_obs: bool) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) of the observation space, float32; scaled as the observations are."""
    low = np.array([-REACH, -REACH, 0.0, 0.0], dtype=np.float64)
    high = np.array([REACH, REACH, HALF_PI, HALF_PI], dtype=np.float64)
    if scale_obs:
        low, high = low * obs_factor(True), high * obs_factor(True)
    return low.astype(np.float32), high.astype(np.float32)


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
    """Two-link arm whose tip must reach a red target (the module docstring is the full
    description: spaces, dynamics, reward, start state, episode end, options)."""

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 50}

    def __init__(self, render_mode: str | None = None, rate: float = OPTIONS["rate"],
                 tolerance: float = OPTIONS["tolerance"],
                 score_limit: float | None = OPTIONS["score_limit"],
                 scale_obs: bool = OPTIONS["scale_obs"]):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}, got {render_mode!r}")
        options = check_options(rate, tolerance, score_limit, scale_obs)
        self.render_mode = render_mode
        self.rate = options["rate"]
        self.tolerance = options["tolerance"]
        self.score_limit = options["score_limit"]
        self.scale_obs = options["scale_obs"]
        self._obs_factor = obs_factor(self.scale_obs)

        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        low, high = observation_bounds(self.scale_obs)
        self.observation_space = spaces.Box(low=low, high=high, dtype=np.float32)
        self.angles = np.zeros(2, dtype=np.float64)
        self.target = np.zeros(2, dtype=np.float64)
        self.prev_distance = 0.0
        self.score = 0.0
        self._screen = None
        self._clock = None

    # -- helpers -----------------------------------------------------------------
    def _obs(self) -> np.ndarray:
        obs = np.array([self.target[0], self.target[1], self.angles[0], self.angles[1]],
                       dtype=np.float64)
        if self._obs_factor is not None:
            obs = obs * self._obs_factor
        return obs.astype(np.float32)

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
