"""Test helper: the graph engine's training call with every step recorded."""

import tensorflow as tf

from agents.graph_engine import F64, Recorder


class Trace(Recorder):
    """Every step's values in row order, and each episode's start state, carried through
    the loops as tensors."""

    def init(self, trainer, carry: dict) -> dict:
        rows_max = trainer.episodes_per_call * trainer.time_steps
        o, a, batch = trainer.obs_dim, trainer.act_dim, trainer.batch_size
        carry["row"] = tf.constant(0)
        carry["trace"] = {
            "obs": tf.zeros([rows_max, o]), "mu": tf.zeros([rows_max, a]), "action": tf.zeros([rows_max, a]),
            "reward": tf.zeros([rows_max], F64), "next_obs": tf.zeros([rows_max, o]),
            "terminated": tf.zeros([rows_max], tf.bool), "truncated": tf.zeros([rows_max], tf.bool),
            "batch_idx": tf.zeros([rows_max, batch], tf.int32)}
        proto = trainer.twin.reset(trainer._seed("reset", 0))
        carry["starts"] = {k: tf.zeros([trainer.episodes_per_call] + v.shape.as_list(), v.dtype)
                           for k, v in proto.items()}
        return carry

    def episode_start(self, c, inner, e, state):
        c = dict(c)
        starts = dict(c["starts"])
        for key, value in state.items():
            starts[key] = tf.tensor_scatter_nd_update(starts[key], [[e]], value[None])
        c["starts"] = starts
        inner = dict(inner, trace=c["trace"], row=c["row"])
        return c, inner

    def step(self, c, record):
        at = [[c["row"]]]
        c["trace"] = {key: tf.tensor_scatter_nd_update(buf, at, record[key][None])
                      for key, buf in c["trace"].items()}
        c["row"] = c["row"] + 1
        return c

    def episode_end(self, c, out):
        c["trace"], c["row"] = out["trace"], out["row"]
        return c

    def result(self, out, result):
        result.update(trace=out["trace"], rows=out["row"], starts=out["starts"])
        return result


def trace_episodes(engine, k: int):
    """Train `k` <= episodes_per_call episodes of `engine` (a GraphEngine) in one call,
    recording every step (obs, mu, action, reward, next_obs, terminated, truncated and the
    minibatch indices, -1 where no update ran) and each episode's start state. Returns
    (results, trace dict of NumPy arrays, list of start states)."""
    results, out = engine.record_episodes(k, Trace)
    rows = int(out["rows"])
    trace = {key: v.numpy()[:rows] for key, v in out["trace"].items()}
    starts = [{key: v[i] for key, v in out["starts"].items()} for i in range(k)]
    return results, trace, starts
