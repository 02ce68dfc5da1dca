"""The graph training engine: whole DDPG episodes run inside one XLA-compiled TensorFlow
call, on a TF twin of the environment (envs/tf_twins.py).

It is the algorithm of agents/loop.py (docs/REPRODUCTION.md section 3) in the same order: at every step
the actor acts on the observation, exploration (OU noise, then epsilon-random actions,
then clipping) makes the action, the twin steps, the transition is stored, and once the
memory holds a minibatch one gradient step (critic, actor, soft target update) follows
on a uniform minibatch. The networks, Adam optimisers, `policy` and `update_graph_step`
are those of a DDPGAgent, built with the same seeding as agents.engines.build, so a graph
run and a gym run with the same seed start from the same weights. Keras model calls and
Keras Adam work inside the compiled while_loop; nothing of them is rewritten here.

One call of `run_episodes` runs up to `episodes_per_call` episodes in one graph call.
Inside the call the replay memory is a tensor carried through the loop
(`tf.tensor_scatter_nd_update`, which XLA updates in place) and written back to its
tf.Variable once at the end; a Variable scatter at every step made XLA copy the whole
memory at every step. Per-episode results come back as agents.episode.EpisodeResult, so
the per-episode CSV, progress and Ctrl-C between calls work as with the gym engine.

Randomness: TF stateless (Philox) draws keyed by the run seed, a stream id and a counter
(the number of transitions stored so far, or the episode index for resets), so a run is
a function of its seed alone, whatever the number of episodes per call. The draws are
not those of the gym engine's NumPy generators: the two engines explore differently and
start their episodes in different states (same distributions). Minibatch indices come
from TF's uniform integers, whose bias for a memory of n transitions is below n / 2**32.
Per-episode wall times are the call's wall time shared out by steps.

Process settings (measured on the shared 2-core machine, see reproduce/bench/bench.py): with
TF's intra-op pool at one thread (TF_NUM_INTRAOP_THREADS=1, or
tf.config.threading.set_intra_op_parallelism_threads(1) before TF runs anything) the
engine ran about twice as fast as with TF's default pool, which makes XLA's runtime
spread the loop's hundreds of small kernels per step over threads. The engine does not
change this process-wide setting itself. Each GraphEngine's compiled program (about
40 MB for the ddpg preset) stays in the process after the trainer is deleted (TF 2.21
keeps it), so a long-lived worker that builds many trainers should be recycled.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import tensorflow as tf

from agents.episode import EpisodeResult, TrainingDiverged
from envs.tf_twins import make_twin

F64 = tf.float64
_STREAMS = ("reset", "noise", "explore", "sample")
EVAL_KEY = 0x6576616C  # evaluation resets: key (EVAL_KEY, seed + k), whatever the run's seed


class GraphEngine:
    """DDPG on the TF twin of `env_id`, trained by whole-episode graph calls.

    `cfg` is a validated run config (reproduce.config). It builds the DDPGAgent, seeded as
    agents.engines.build seeds it (agents.seeding); every DDPG setting (batch size, memory size,
    exploration) is then read from that agent. `seed` also keys the engine's stateless
    random streams. It is the `graph` engine of agents.engines (name, agent, compile, train,
    evaluate, save, close).
    """

    name = "graph"

    def __init__(self, env_id: str, cfg: dict, seed: int = 0, episodes_per_call: int = 4):
        from agents.ddpg import DDPGAgent
        from agents.seeding import seed_everything

        if int(episodes_per_call) < 1:
            raise ValueError(f"episodes_per_call must be >= 1, got {episodes_per_call}")
        self.env_id = env_id
        self.cfg = cfg
        self.seed = int(seed)
        self.episodes_per_call = int(episodes_per_call)
        self.twin = twin = make_twin(env_id, cfg["time_steps"], cfg["env_options"])
        seed_everything(self.seed)
        self.agent = agent = DDPGAgent(twin.obs_dim, twin.act_dim, twin.low, twin.high, cfg,
                                       seed=self.seed)

        self.obs_dim, self.act_dim = twin.obs_dim, twin.act_dim
        self.time_steps = twin.time_steps
        self.capacity = agent.memory.capacity
        self.batch_size = agent.batch_size
        # a memory row: obs | action | reward | next_obs | terminated
        o, a = self.obs_dim, self.act_dim
        self._cols = {"obs": (0, o), "action": (o, o + a), "reward": (o + a, o + a + 1),
                      "next_obs": (o + a + 1, 2 * o + a + 1), "terminated": (2 * o + a + 1, 2 * o + a + 2)}
        self.width = 2 * o + a + 2
        self.memory = tf.Variable(tf.zeros([self.capacity, self.width], tf.float32),
                                  trainable=False, name="replay_memory")
        self.count = tf.Variable(tf.constant(0, tf.int64), trainable=False, name="transitions_stored")
        keys = np.random.SeedSequence([self.seed, 0x67726170]).generate_state(len(_STREAMS))
        self._keys = {name: tf.constant(int(k), tf.int64) for name, k in zip(_STREAMS, keys)}
        self.episode = 0  # episodes finished (the next episode's index)
        self._run_fn = tf.function(lambda n, e0: self._run_graph(n, e0, Recorder()), jit_compile=True)
        self._recorded_fns: dict = {}  # recorder class -> its compiled training call
        self._eval_fns: dict = {}  # episode length -> compiled evaluation
        self._update_fn = None

    # -- the algorithm, in graph form --------------------------------------------------------
    def _seed(self, stream: str, counter):
        return tf.stack([self._keys[stream], tf.cast(counter, tf.int64)])

    def _update_rows(self, rows):
        """One DDPGAgent.update_graph_step on memory rows [batch, width]."""
        c = self._cols
        part = {k: rows[:, i:j] for k, (i, j) in c.items()}
        closs, aloss = self.agent.update_graph_step(part["obs"], part["action"], part["reward"],
                                                    part["next_obs"], part["terminated"])
        return tf.cast(closs, F64), tf.cast(aloss, F64)

    def _step(self, c: dict) -> tuple[dict, dict]:
        """One training step, as agents/loop.py: act and explore, step the twin, store the
        transition, then one gradient step on a uniform minibatch once the memory holds
        one. Returns the new carry and the step's values (for a recorder)."""
        c = dict(c)
        count, obs = c["count"], c["obs"]
        mu = self.agent.policy(obs[None, :])[0]
        gauss = tf.random.stateless_normal([self.act_dim], seed=self._seed("noise", count), alg="philox")
        draws = tf.random.stateless_uniform([1 + self.act_dim], seed=self._seed("explore", count), alg="philox")
        action, c["x"] = self.agent.exploration.action_graph(mu, c["x"], gauss, draws[0], draws[1:])
        state, next_obs, reward, terminated, truncated = self.twin.step(c["state"], action)
        row = tf.concat([obs, action, tf.cast(reward, tf.float32)[None], next_obs,
                         tf.cast(terminated, tf.float32)[None]], 0)
        slot = tf.cast(count % self.capacity, tf.int32)
        c["mem"] = tf.tensor_scatter_nd_update(c["mem"], [[slot]], row[None, :])
        count = count + 1
        stored = tf.cast(tf.minimum(count, self.capacity), tf.int32)
        idx = tf.random.stateless_uniform([self.batch_size], seed=self._seed("sample", count), minval=0,
                                          maxval=stored, dtype=tf.int32, alg="philox")
        ready = count >= self.batch_size
        closs, aloss = tf.cond(ready, lambda: self._update_rows(tf.gather(c["mem"], idx)),
                               lambda: (tf.constant(0.0, F64), tf.constant(0.0, F64)))
        c.update(state=state, obs=next_obs, count=count, ret=c["ret"] + reward,
                 steps=c["steps"] + 1, closs=c["closs"] + closs, aloss=c["aloss"] + aloss,
                 updates=c["updates"] + tf.cast(ready, tf.int32), terminated=terminated,
                 done=terminated | truncated)
        record = {"obs": obs, "mu": mu, "action": action, "reward": reward, "next_obs": next_obs,
                  "terminated": terminated, "truncated": truncated,
                  "batch_idx": tf.where(ready, idx, -tf.ones_like(idx))}
        return c, record

    def _run_graph(self, n, e0, recorder):
        """Run episodes e0 .. e0 + n - 1 (n <= episodes_per_call); see run_episodes.
        `recorder` (a Recorder) sees every step and episode start."""
        twin, k_max = self.twin, self.episodes_per_call

        def step(carry):
            c, record = self._step(carry)
            return (recorder.step(c, record),)

        def episode(carry):
            c = dict(carry)
            e = c["e"]
            state = twin.reset(self._seed("reset", e0 + tf.cast(e, tf.int64)))
            inner = {"state": state, "obs": twin.observation(state),
                     "x": tf.zeros([self.act_dim], tf.float32), "mem": c["mem"], "count": c["count"],
                     "ret": tf.constant(0.0, F64), "steps": tf.constant(0), "closs": tf.constant(0.0, F64),
                     "aloss": tf.constant(0.0, F64), "updates": tf.constant(0),
                     "terminated": tf.constant(False), "done": tf.constant(False)}
            c, inner = recorder.episode_start(c, inner, e, state)
            (out,) = tf.while_loop(lambda s: tf.logical_not(s["done"]), step, (inner,),
                                   maximum_iterations=self.time_steps)
            at = [[e]]
            stats = dict(c["stats"])
            for key in ("ret", "steps", "terminated", "closs", "aloss", "updates"):
                stats[key] = tf.tensor_scatter_nd_update(stats[key], at, out[key][None])
            c.update(e=e + 1, mem=out["mem"], count=out["count"], stats=stats)
            return (recorder.episode_end(c, out),)

        stats = {"ret": tf.zeros([k_max], F64), "steps": tf.zeros([k_max], tf.int32),
                 "terminated": tf.zeros([k_max], tf.bool), "closs": tf.zeros([k_max], F64),
                 "aloss": tf.zeros([k_max], F64), "updates": tf.zeros([k_max], tf.int32)}
        carry = recorder.init(self, {"e": tf.constant(0), "mem": self.memory.read_value(),
                                     "count": self.count.read_value(), "stats": stats})
        (out,) = tf.while_loop(lambda c: c["e"] < n, episode, (carry,), maximum_iterations=k_max)
        self.memory.assign(out["mem"])
        self.count.assign(out["count"])
        return recorder.result(out, dict(out["stats"]))

    # -- Python API ---------------------------------------------------------------------------
    def compile(self) -> float:
        """Compile the training graph (a call that runs no episode); returns the seconds taken."""
        start = time.perf_counter()
        self._run_fn(tf.constant(0), tf.constant(self.episode, tf.int64))
        return time.perf_counter() - start

    def _call(self, n: int):
        return self._run_fn(tf.constant(n), tf.constant(self.episode, tf.int64))

    def _results(self, out, n: int, wall: float) -> list[EpisodeResult]:
        s = {k: v.numpy() for k, v in out.items() if k in ("ret", "steps", "terminated", "closs", "aloss", "updates")}
        total_steps = max(int(s["steps"][:n].sum()), 1)
        results = []
        for i in range(n):
            updates = int(s["updates"][i])
            mean_c = float(s["closs"][i]) / updates if updates else math.nan
            mean_a = float(s["aloss"][i]) / updates if updates else math.nan
            episode = self.episode + i
            if updates and not (math.isfinite(mean_c) and math.isfinite(mean_a)):
                self.episode += i
                exc = TrainingDiverged(f"non-finite losses in episode {episode} "
                                       f"(critic {mean_c}, actor {mean_a})")
                exc.results = results
                raise exc
            results.append(EpisodeResult(episode, float(s["ret"][i]), int(s["steps"][i]),
                                         bool(s["terminated"][i]), mean_c, mean_a,
                                         wall * int(s["steps"][i]) / total_steps))
        self.episode += n
        return results

    def run_episodes(self, k: int) -> list[EpisodeResult]:
        """Train `k` more episodes, `episodes_per_call` per graph call; return their results.

        Raises agents.episode.TrainingDiverged on non-finite mean losses; its `results`
        attribute holds the finished episodes of that call before the diverged one.
        """
        results: list[EpisodeResult] = []
        while len(results) < k:
            n = min(k - len(results), self.episodes_per_call)
            start = time.perf_counter()
            out = self._call(n)
            wall = time.perf_counter() - start
            results += self._results(out, n, wall)
        return results

    def train(self, episodes: int, start_episode: int = 0):
        """Yield an EpisodeResult for each episode from `start_episode` to `episodes` - 1
        (the interface of agents.loop.train). On divergence the finished episodes of the
        failing call are yielded first, then TrainingDiverged is raised."""
        self.episode = int(start_episode)
        while self.episode < episodes:
            n = min(episodes - self.episode, self.episodes_per_call)
            try:
                results = self.run_episodes(n)
            except TrainingDiverged as exc:
                yield from exc.results
                raise
            yield from results

    def record_episodes(self, k: int, recorder: type[Recorder]):
        """Train `k` <= episodes_per_call episodes in one call (compiled once per recorder
        class) whose every episode start and step `recorder()` sees; returns (results, the
        call's outputs with what the recorder added)."""
        if not 1 <= k <= self.episodes_per_call:
            raise ValueError(f"record_episodes needs 1 <= k <= {self.episodes_per_call}, got {k}")
        if recorder not in self._recorded_fns:
            self._recorded_fns[recorder] = tf.function(
                lambda n, e0: self._run_graph(n, e0, recorder()), jit_compile=True)
        start = time.perf_counter()
        out = self._recorded_fns[recorder](tf.constant(k), tf.constant(self.episode, tf.int64))
        wall = time.perf_counter() - start
        return self._results(out, k, wall), out

    def update_on_batch(self, s, a, r, s2, term) -> tuple[float, float]:
        """The engine's gradient step (compiled with XLA, as in the loop) on one given
        minibatch; returns (critic_loss, actor_loss). For tests and benchmarks."""
        if self._update_fn is None:
            self._update_fn = tf.function(lambda rows: tf.stack(self._update_rows(rows)), jit_compile=True)
        rows = np.concatenate([np.asarray(x, np.float32).reshape(len(s), -1) for x in (s, a, r, s2, term)], 1)
        out = self._update_fn(tf.constant(rows)).numpy()
        return float(out[0]), float(out[1])

    def memory_arrays(self) -> dict:
        """The replay memory as NumPy arrays in ReplayMemory's layout, plus `count`
        (transitions ever stored); slot i holds transition number i mod capacity."""
        mem = self.memory.numpy()
        out = {k: mem[:, i:j] for k, (i, j) in self._cols.items()}
        out["count"] = int(self.count.numpy())
        return out

    # -- evaluation and saving ------------------------------------------------------------------
    def _eval_graph(self, twin, n, base):
        T = twin.time_steps

        def episode(e, rets, steps, terms):
            state = twin.reset(tf.stack([tf.constant(EVAL_KEY, tf.int64), base + tf.cast(e, tf.int64)]))

            def step(state, obs, ret, t, term, done):
                action = self.agent.policy(obs[None, :])[0]
                state, obs, reward, term, trunc = twin.step(state, action)
                return state, obs, ret + reward, t + 1, term, term | trunc

            out = tf.while_loop(lambda *s: tf.logical_not(s[-1]), step,
                                (state, twin.observation(state), tf.constant(0.0, F64), tf.constant(0),
                                 tf.constant(False), tf.constant(False)), maximum_iterations=T)
            at = [[e]]
            return (e + 1, tf.tensor_scatter_nd_update(rets, at, out[2][None]),
                    tf.tensor_scatter_nd_update(steps, at, out[3][None]),
                    tf.tensor_scatter_nd_update(terms, at, out[4][None]))

        init = (tf.constant(0), tf.zeros([n], F64), tf.zeros([n], tf.int32), tf.zeros([n], tf.bool))
        return tf.while_loop(lambda e, *rest: e < n, episode, init)[1:]

    def evaluate(self, episodes: int, seed: int, time_steps: int | None = None) -> list[dict]:
        """`episodes` noiseless episodes of the current actor on the twin, in one call.
        Episode k starts from the twin's reset drawn with key (EVAL_KEY, seed + k), the
        same for every run, but other start states than gymnasium's reset(seed=seed + k).
        Episodes are `time_steps` long (default: the training's length; another length is
        a twin of its own, compiled once per length). Rows have reproduce.run.evaluate's
        EVAL_COLUMNS."""
        length = self.time_steps if time_steps is None else int(time_steps)
        if length not in self._eval_fns:
            twin = self.twin if length == self.time_steps else make_twin(
                self.env_id, length, self.cfg["env_options"])
            self._eval_fns[length] = tf.function(lambda n, base: self._eval_graph(twin, n, base),
                                                 jit_compile=True)
        out = self._eval_fns[length](int(episodes), tf.constant(int(seed), tf.int64))
        rets, steps, terms = (x.numpy() for x in out)
        return [{"episode": k, "seed": int(seed) + k, "return": float(rets[k]), "steps": int(steps[k]),
                 "terminated": int(terms[k])} for k in range(int(episodes))]

    def save(self, directory) -> None:
        """Write actor.weights.h5 and critic.weights.h5, as DDPGAgent.save."""
        self.agent.save(Path(directory))

    def close(self) -> None:
        """Nothing to release (the compiled program stays in the process; see above)."""


class Recorder:
    """What a training call hands every episode start and step to (`GraphEngine.record_episodes`):
    this base records nothing (the step values it is handed are unused, and XLA drops
    them). A subclass carries what it records through the loops as tensors: `init` adds to
    the call's carry, `episode_start` and `step` update it, `episode_end` takes the
    episode's carry back, `result` adds to the call's outputs."""

    def init(self, trainer, carry: dict) -> dict:
        return carry

    def episode_start(self, c: dict, inner: dict, e, state) -> tuple[dict, dict]:
        return c, inner

    def step(self, c: dict, record: dict) -> dict:
        return c

    def episode_end(self, c: dict, out: dict) -> dict:
        return c

    def result(self, out: dict, result: dict) -> dict:
        return result
