"""TensorFlow twins of the paper's two environments: the same reset sampling, step, reward,
termination and truncation as the gymnasium envs, written as pure TF functions of a state
so that a whole episode can run inside one compiled graph (agents/graph_engine.py).

The gymnasium envs stay the definition; a twin that drifts from them is a bug
(tests/test_tf_twins.py drives both with the same start states and actions).

A twin's state is a dict of tensors. `reset(key)` draws a start state with TF's
*stateless* RNG from a seed tensor of shape [2]: the distribution is the env's, but the
draws are not those of gymnasium's `np_random`, so a graph run starts its episodes in
other states than a gym run with the same seed. The numbers drawn also depend on whether
the function is XLA-compiled (XLA turns Philox bits into floats differently from TF's own
kernels); the graph engine always compiles, so a seed gives the same start states run
after run. The dynamics from a given state are the env's. `step(state, action)` takes a
float32 action (the action space's dtype, which is
what the training loops pass) and returns (state, obs, reward, terminated, truncated):
obs float32, reward float64 (gymnasium returns a Python float), the flags bool.
Truncation is gymnasium's TimeLimit: the `time_steps`-th step of an episode truncates.

Precision, per env:

MountainCarContinuous-v0. Gymnasium computes in a float32/float64 mix under NumPy 2's
scalar promotion rules (NEP 50): reset stores the start state as float64, so the first
step of an episode runs in float64; it stores float32 from then on, so later steps run
in float32, except that math.cos and math.pow run in float64 on the float32 values and
that Python-float constants (0.07, 0.45, ...) are rounded to float32 before float32
arithmetic and comparisons. The twin keeps the state in float64 and rounds to float32
exactly where NumPy does (computing a float32 +, -, * in float64 and rounding gives the
float32 result, as 53 >= 2*24 + 2), so its steps are bit-identical to gymnasium's for
actions in [-1, 1]. Under XLA one difference is possible: XLA's CPU compiler fuses
a*b + c into one fused multiply-add, which can change the last bit of float64 values
that feed no float32 rounding (the +100 goal reward, and the first step of an episode
with an action outside [-1, 1]); that is 1e-14 relative, far inside float32 tolerance.

RobotArm-v0. The env runs in float64 (angles, target, distances); so does the twin.
The reward compares the new tip-to-target distance with the previous one, so an exact
tie (the joints did not move: a zero action, or both joints pushed against their
limits) must give -1 as in the env. NumPy computes the same distance from the same
angles, so its ties are exact; the twin's distance may differ from NumPy's in the last
bits (np.linalg.norm goes through BLAS, which may use a fused multiply-add, as XLA
does), so the twin does not rely on its own arithmetic for ties: unchanged angles give
-1 by rule, and otherwise distances are compared. Once the joints move, the distance
changes by far more than those last bits (a joint step of 0.01 |a| rad moves the tip by
up to 2 |a| px), so a comparison could only come out differently for a move below
about 1e-12 px, i.e. |a| below about 1e-12 without being 0, or for a distance within
about 1e-13 px of the 10 px tolerance. Angles are float64 as in the env, so they do not
drift over an episode (a float32 twin would accumulate 1e-7 rad per step and break ties).
With `scale_obs` both multiply the float64 observation by the same float64 factors
(1 / OBS_SCALE of envs/robot_arm.py) before rounding it to float32, so the scaled
observations are the env's too.
"""

from __future__ import annotations

import numpy as np
import tensorflow as tf

from envs import robot_arm
from envs.make import TWIN_ENV_IDS, has_twin  # noqa: F401  (TF-free names of the twins below)

F64 = tf.float64


def _f32(x):
    """Round float64 values to the nearest float32 (ties to even), kept as float64: NumPy's
    float32 storage and arithmetic.

    Written with integer operations on the bits, not as a float32 cast and back: XLA
    removes such a cast pair (it allows excess precision), which would skip the rounding.
    Outside float32's normal range (|x| < 2**-126, inf, nan) the cast is used.
    """
    bits = tf.bitcast(x, tf.int64)
    lsb = tf.bitwise.bitwise_and(tf.bitwise.right_shift(bits, 29), 1)
    bits = tf.bitwise.bitwise_and(bits + (0x0FFFFFFF + lsb), ~0x1FFFFFFF)
    rounded = tf.bitcast(bits, F64)
    plain = tf.cast(tf.cast(x, tf.float32), F64)
    return tf.where((tf.abs(x) >= 2.0 ** -126) & (tf.abs(x) <= 3.4e38), rounded, plain)


def _as64(x):
    """x as a float64 tensor (Python floats and NumPy float64 without a float32 detour)."""
    return tf.cast(tf.convert_to_tensor(x, dtype_hint=F64), F64)


def _c(value: float):
    """A float64 constant."""
    return tf.constant(value, F64)


def _r32(value: float):
    """A Python float rounded to float32, as a float64 constant (NEP 50: Python scalars
    meet float32 values as float32)."""
    return _c(float(np.float32(value)))


class TwinError(ValueError):
    """An env id without a twin, or an env option the twin does not model."""


class MountainCarTwin:
    """MountainCarContinuous-v0 (gymnasium 1.x) in TensorFlow.

    State: pos, vel (float64 values; float32-representable after the first step), fresh
    (True until the first step: gymnasium's reset state is float64), t (steps taken).
    """

    env_id = "MountainCarContinuous-v0"
    obs_dim = 2
    act_dim = 1
    MIN_POSITION, MAX_POSITION = -1.2, 0.6
    MAX_SPEED = 0.07
    GOAL_POSITION = 0.45
    POWER = 0.0015
    RESET_LOW, RESET_HIGH = -0.6, -0.4

    def __init__(self, time_steps: int, goal_velocity: float = 0.0):
        if int(time_steps) < 1:
            raise TwinError(f"time_steps must be >= 1, got {time_steps}")
        self.time_steps = int(time_steps)
        self.goal_velocity = float(goal_velocity)
        self.low = np.array([-1.0], np.float32)
        self.high = np.array([1.0], np.float32)

    # -- state ---------------------------------------------------------------------------
    def reset(self, key):
        """Start state: position uniform in [-0.6, -0.4), velocity 0 (stateless RNG, key [2])."""
        pos = tf.random.stateless_uniform([], seed=key, minval=self.RESET_LOW,
                                          maxval=self.RESET_HIGH, dtype=F64, alg="philox")
        return self.make_state(pos, 0.0)

    def make_state(self, pos, vel, fresh=True, t=0):
        return {"pos": _as64(pos), "vel": _as64(vel),
                "fresh": tf.convert_to_tensor(fresh, tf.bool), "t": tf.convert_to_tensor(t, tf.int32)}

    def state_from_env(self, env, t: int = 0):
        """The twin state of a gymnasium env (after reset: float64 state, fresh)."""
        s = env.unwrapped.state
        return self.make_state(float(s[0]), float(s[1]), fresh=s.dtype == np.float64, t=t)

    def to_env(self, state, env) -> None:
        """Put a gymnasium env (just reset) into the twin's state, e.g. to replay a graph
        episode in gymnasium."""
        dtype = np.float64 if bool(state["fresh"]) else np.float32
        env.unwrapped.state = np.array([float(state["pos"]), float(state["vel"])], dtype)

    def observation(self, state):
        return tf.cast(tf.stack([state["pos"], state["vel"]]), tf.float32)

    # -- dynamics ---------------------------------------------------------------------------
    def step(self, state, action):
        """One step of gymnasium's ContinuousMountainCar.step, rounding where NumPy rounds."""
        a = tf.cast(tf.reshape(tf.cast(action, tf.float32), [-1])[0], F64)
        p, v, fresh = state["pos"], state["vel"], state["fresh"]
        # 3 * position: float64 on the first step, float32 later; math.cos is float64.
        c = 0.0025 * tf.cos(tf.where(fresh, 3.0 * p, _f32(3.0 * p)))
        # min(max(a, -1.0), 1.0) keeps the float32 action when it is inside the bounds and
        # gives a Python float (+-1.0) when it is outside.
        outside = (a > 1.0) | (a < -1.0)
        inside_d = _f32(_f32(a * _r32(self.POWER)) - _f32(c))  # float32 force*power - c
        outside_d = tf.where(a > 0.0, _c(self.POWER), _c(-self.POWER)) - c  # Python floats
        d = tf.where(outside, outside_d, inside_d)
        v = tf.where(fresh, v + d, _f32(v + _f32(d)))
        vmax = tf.where(fresh, _c(self.MAX_SPEED), _r32(self.MAX_SPEED))
        v_hi, v_lo = v > vmax, v < -vmax
        v = tf.where(v_hi, _c(self.MAX_SPEED), tf.where(v_lo, _c(-self.MAX_SPEED), v))
        p = tf.where(fresh, p + v, _f32(p + _f32(v)))
        pmax = tf.where(fresh, _c(self.MAX_POSITION), _r32(self.MAX_POSITION))
        pmin = tf.where(fresh, _c(self.MIN_POSITION), _r32(self.MIN_POSITION))
        p_hi, p_lo = p > pmax, p < pmin
        p = tf.where(p_hi, _c(self.MAX_POSITION), tf.where(p_lo, _c(self.MIN_POSITION), p))
        at_min = p_lo | (p == pmin)
        stopped = at_min & (v < 0.0)
        v = tf.where(stopped, _c(0.0), v)
        # position >= 0.45 and velocity >= goal_velocity: float32 comparisons after the
        # first step, unless the value was replaced by a Python number (a clip).
        goal_p = tf.where(fresh, _c(self.GOAL_POSITION), _r32(self.GOAL_POSITION))
        v_python = fresh | v_hi | v_lo | stopped
        goal_v = tf.where(v_python, _c(self.goal_velocity), _r32(self.goal_velocity))
        terminated = (p >= goal_p) & (v >= goal_v)
        reward = tf.where(terminated, _c(100.0), _c(0.0)) - (a * a) * 0.1
        t = state["t"] + 1
        new_state = {"pos": _f32(p), "vel": _f32(v), "fresh": tf.zeros_like(fresh), "t": t}
        return new_state, self.observation(new_state), reward, terminated, t >= self.time_steps


class RobotArmTwin:
    """RobotArm-v0 (envs/robot_arm.py) in TensorFlow, float64 like the env; its constants,
    options and option checks are the env module's own (imported, not copied).

    State: angles [2], target [2], prev (previous distance), score, t (steps taken).
    """

    env_id = "RobotArm-v0"
    obs_dim = 4
    act_dim = 2
    LINK = robot_arm.LINK
    HALF_PI = robot_arm.HALF_PI

    def __init__(self, time_steps: int, rate: float = robot_arm.OPTIONS["rate"],
                 tolerance: float = robot_arm.OPTIONS["tolerance"],
                 score_limit: float | None = robot_arm.OPTIONS["score_limit"],
                 scale_obs: bool = robot_arm.OPTIONS["scale_obs"]):
        if int(time_steps) < 1:
            raise TwinError(f"time_steps must be >= 1, got {time_steps}")
        try:
            options = robot_arm.check_options(rate, tolerance, score_limit, scale_obs)
        except ValueError as exc:
            raise TwinError(str(exc)) from None
        self.time_steps = int(time_steps)
        self.rate = options["rate"]
        self.tolerance = options["tolerance"]
        self.score_limit = options["score_limit"]
        self.scale_obs = options["scale_obs"]
        self._obs_factor = robot_arm.obs_factor(self.scale_obs)
        self.low = np.array([-1.0, -1.0], np.float32)
        self.high = np.array([1.0, 1.0], np.float32)

    def tip(self, angles):
        """Tip position (x, y) for joint angles [t1, t2] (forward_kinematics of the env)."""
        t1, t2 = angles[0], angles[1]
        x = self.LINK * tf.cos(t1) + self.LINK * tf.cos(t1 + t2)
        y = self.LINK * tf.sin(t1) + self.LINK * tf.sin(t1 + t2)
        return tf.stack([x, y])

    def distance(self, angles, target):
        d = self.tip(angles) - target
        return tf.sqrt(d[0] * d[0] + d[1] * d[1])

    # -- state ---------------------------------------------------------------------------
    def reset(self, key):
        """Target at the tip of two uniform angles in [0, pi/2), then uniform joint angles."""
        u = tf.random.stateless_uniform([2, 2], seed=key, minval=0.0, maxval=self.HALF_PI, dtype=F64, alg="philox")
        return self.make_state(u[1], self.tip(u[0]))

    def make_state(self, angles, target, score=0.0, t=0, prev=None):
        angles = tf.reshape(_as64(angles), [2])
        target = tf.reshape(_as64(target), [2])
        prev = self.distance(angles, target) if prev is None else _as64(prev)
        return {"angles": angles, "target": target, "prev": prev,
                "score": _as64(score), "t": tf.convert_to_tensor(t, tf.int32)}

    def state_from_env(self, env, t: int = 0):
        """The twin state of a gymnasium RobotArm-v0 (its angles, target, score, previous distance)."""
        u = env.unwrapped
        return self.make_state(u.angles, u.target, score=u.score, t=t, prev=u.prev_distance)

    def to_env(self, state, env) -> None:
        """Put a gymnasium RobotArm-v0 (just reset) into the twin's state."""
        u = env.unwrapped
        u.angles = np.array(state["angles"], np.float64)
        u.target = np.array(state["target"], np.float64)
        u.prev_distance = float(state["prev"])
        u.score = float(state["score"])

    def observation(self, state):
        """[target_x, target_y, t1, t2] as float32; with scale_obs, first multiplied in
        float64 by 1 / OBS_SCALE, as the env does."""
        obs = tf.concat([state["target"], state["angles"]], 0)
        if self._obs_factor is not None:
            obs = obs * tf.constant(self._obs_factor, F64)
        return tf.cast(obs, tf.float32)

    # -- dynamics ---------------------------------------------------------------------------
    def step(self, state, action):
        a = tf.clip_by_value(tf.cast(tf.reshape(tf.cast(action, tf.float32), [2]), F64), -1.0, 1.0)
        old = state["angles"]
        angles = tf.clip_by_value(old + self.rate * a, 0.0, self.HALF_PI)
        distance = self.distance(angles, state["target"])
        unchanged = tf.reduce_all(tf.equal(angles, old))  # the env's exact ties, by rule
        reward = tf.where(unchanged | (distance >= state["prev"]), _c(-1.0), _c(0.0))
        reward = tf.where(distance < self.tolerance, _c(1.0), reward)
        score = state["score"] + reward
        if self.score_limit is None:
            terminated = tf.constant(False)
        else:
            terminated = tf.abs(score) >= self.score_limit
        t = state["t"] + 1
        new_state = {"angles": angles, "target": state["target"], "prev": distance,
                     "score": score, "t": t}
        return new_state, self.observation(new_state), reward, terminated, t >= self.time_steps


TWINS = {MountainCarTwin.env_id: MountainCarTwin, RobotArmTwin.env_id: RobotArmTwin}


def make_twin(env_id: str, time_steps: int, env_options: dict | None = None):
    """The twin of `env_id` for episodes of `time_steps` steps; `env_options` are the
    env's constructor options (as in envs.make_env). Raises TwinError when there is none."""
    if env_id not in TWINS:
        raise TwinError(f"no TF twin for {env_id!r} (twins exist for {', '.join(TWIN_ENV_IDS)}); "
                        "use the gym engine")
    options = dict(env_options or {})
    options.pop("render_mode", None)
    try:
        return TWINS[env_id](time_steps, **options)
    except TypeError as exc:
        raise TwinError(f"the {env_id} twin does not model env options {options}: {exc}") from None
