"""The three DDPG training paths the bench measures side by side, and how one config is
measured: (a) the keras.io-style loop (reproduce/bench/kerasio_loop.py), (b) the gym engine
and (c) the graph engine, warmed up, then timed in interleaved rounds (the method is in
reproduce/bench/bench.py's docstring); and the graph engine's gradient step alone, as
GFLOP/s, with its loop's steps/s without updates."""

from __future__ import annotations

import math
import statistics
import time

from reproduce.bench.flops import timed, update_flops

ENGINES = ("kerasio", "gym", "graph")
ENGINE_LABELS = {"kerasio": "keras.io-style loop", "gym": "gym engine", "graph": "graph engine"}
SEED = 0


def summary(rates) -> dict:
    """Median, min and max of a list of rates (rounded for the report)."""
    return {"median": round(statistics.median(rates), 1), "min": round(min(rates), 1),
            "max": round(max(rates), 1)}


class KerasIOPath:
    """(a): reproduce.bench.kerasio_loop.KerasIOLoop; a round is a time box of steps."""

    name = "kerasio"

    def __init__(self, env_id, cfg, seed, warmup_steps):
        from reproduce.bench.kerasio_loop import KerasIOLoop

        self.loop = KerasIOLoop(env_id, cfg, seed)
        self.warmup_steps = int(warmup_steps)

    def warm_up(self) -> dict:
        r = self.loop.run_steps(self.warmup_steps)
        return {"compile_s": 0.0, "warmup_s": r["wall_s"], "warmup_steps": r["steps"]}

    def round(self, seconds: float) -> dict:
        r = self.loop.run_steps(10 ** 9, seconds=seconds)
        return {"steps": r["steps"], "wall_s": r["wall_s"], "losses": [(r["critic_loss"], r["actor_loss"])]}

    def close(self):
        self.loop.close()


class GymPath:
    """(b): the gym engine; a round is whole episodes until `seconds` have passed. Its
    warm-up runs episodes until one of them made gradient steps (so that every compiled
    function has been traced)."""

    name = "gym"

    def __init__(self, env_id, cfg, seed, **_):
        from agents.engines import make_engine

        self.engine = make_engine("gym", env_id, cfg, seed)

    def warm_up(self) -> dict:
        compile_s = self.engine.compile()
        wall, steps = 0.0, 0
        for r in self.engine.train(10 ** 9):
            wall, steps = wall + r.wall_s, steps + r.steps
            if not math.isnan(r.critic_loss):
                break
        return {"compile_s": compile_s, "warmup_s": wall, "warmup_steps": steps}

    def round(self, seconds: float) -> dict:
        start = time.perf_counter()
        steps, losses = 0, []
        for r in self.engine.train(10 ** 9):
            steps += r.steps
            losses.append((r.critic_loss, r.actor_loss))
            if time.perf_counter() - start >= seconds:
                break
        return {"steps": steps, "wall_s": time.perf_counter() - start, "losses": losses}

    def close(self):
        self.engine.close()


class GraphPath:
    """(c): the graph engine; a round is whole graph calls, as many as the warm-up call's
    rate says fill `seconds`."""

    name = "graph"

    def __init__(self, env_id, cfg, seed, **_):
        from agents.engines import make_engine

        self.engine = make_engine("graph", env_id, cfg, seed)
        self.trainer = self.engine  # the GraphEngine itself: run_episodes for timing
        self.episodes = self.trainer.episodes_per_call

    def warm_up(self) -> dict:
        compile_s = self.engine.compile()
        start = time.perf_counter()
        steps = sum(r.steps for r in self.trainer.run_episodes(self.trainer.episodes_per_call))
        wall = time.perf_counter() - start
        self.rate = steps / wall
        self.steps_per_call = steps
        return {"compile_s": compile_s, "warmup_s": wall, "warmup_steps": steps}

    def round(self, seconds: float) -> dict:
        calls = max(1, round(seconds * self.rate / self.steps_per_call))
        start = time.perf_counter()
        results = self.trainer.run_episodes(calls * self.trainer.episodes_per_call)
        return {"steps": sum(r.steps for r in results), "wall_s": time.perf_counter() - start,
                "losses": [(r.critic_loss, r.actor_loss) for r in results]}

    def close(self):
        self.engine.close()


PATHS = {"kerasio": KerasIOPath, "gym": GymPath, "graph": GraphPath}


def _mean_losses(losses) -> dict:
    finite = [(c, a) for c, a in losses if not (math.isnan(c) or math.isnan(a))]
    if not finite:
        return {"critic_loss": math.nan, "actor_loss": math.nan}
    return {"critic_loss": sum(c for c, _ in finite) / len(finite),
            "actor_loss": sum(a for _, a in finite) / len(finite)}


def measure_config(env_id: str, preset: str, engines=ENGINES, seconds: float = 3.0, repeats: int = 3,
                   seed: int = SEED, kerasio_warmup_steps: int = 100, sets=(), log=None) -> dict:
    """Build, warm up and time `engines` on one env and preset (with `--set` style
    overrides `sets`, for tests) in interleaved rounds; return the config's sizes and,
    per engine, warm-up, rounds, summary and ratios to the keras.io-style loop (where it
    was measured). The graph path stays open in `result["_graph"]` for the breakdown
    (the caller closes it)."""
    from reproduce.config import resolve

    cfg = resolve(env_id, preset=preset, sets=list(sets))
    paths, out, build = {}, {}, {}
    # all builds before any warm-up: each build seeds Keras/TF (keras.utils.set_random_seed),
    # which makes the functions traced before it trace again at their next call
    for name in engines:
        start = time.perf_counter()
        paths[name] = PATHS[name](env_id, cfg, seed, warmup_steps=kerasio_warmup_steps)
        build[name] = time.perf_counter() - start
    for name, path in paths.items():
        warm = path.warm_up()
        build_s = build[name]
        out[name] = {"build_s": round(build_s, 2), "compile_s": round(warm["compile_s"], 2),
                     "warmup_s": round(warm["warmup_s"], 2), "warmup_steps": warm["warmup_steps"],
                     "rounds": [], "_losses": []}
        if log:
            log(f"  {name}: built {build_s:.1f} s, compile {warm['compile_s']:.1f} s, "
                f"warm-up {warm['warmup_s']:.1f} s ({warm['warmup_steps']} steps)")
    for _ in range(repeats):
        for name, path in paths.items():
            r = path.round(seconds)
            out[name]["rounds"].append({"steps": r["steps"], "wall_s": round(r["wall_s"], 4),
                                        "steps_per_s": round(r["steps"] / r["wall_s"], 1)})
            out[name]["_losses"] += r["losses"]
    base = out.get("kerasio")
    for name, e in out.items():
        rates = [r["steps"] / r["wall_s"] for r in e["rounds"]]
        e["steps_per_s"] = [round(x, 1) for x in rates]
        e.update(summary(rates))
        e.update(_mean_losses(e.pop("_losses")))
        if base is not None:
            base_rates = [r["steps"] / r["wall_s"] for r in base["rounds"]]
            paired = [x / b for x, b in zip(rates, base_rates)]
            e["ratio_to_kerasio"] = round(statistics.median(rates) / statistics.median(base_rates), 2)
            e["ratio_min"], e["ratio_max"] = round(min(paired), 2), round(max(paired), 2)
        if log:
            log(f"  {name}: {e['median']:.0f} steps/s ({e['min']:.0f}-{e['max']:.0f})"
                + (f", {e['ratio_to_kerasio']}x keras.io" if base is not None else ""))
    for name, path in paths.items():
        if name != "graph":
            path.close()
    return {"env_id": env_id, "preset": preset, "actor_layers": cfg["actor_layers"],
            "critic_layers": cfg["critic_layers"], "batch_size": cfg["batch_size"],
            "memory_size": cfg["memory_size"], "time_steps": cfg["time_steps"],
            "engines": out, "_graph": paths.get("graph")}


# -------------------------------------------------------------------- graph engine breakdown
def _updates_per_s(trainer, n: int) -> float:
    """Gradient steps per second of the engine's update, n of them in one compiled loop
    on a minibatch of the trainer's memory (a few rows repeated before it holds one)."""
    import tensorflow as tf

    batch = trainer.batch_size

    @tf.function(jit_compile=True)
    def loop(rows):
        def body(i, acc):
            c, _ = trainer._update_rows(rows)
            return i + 1, acc + c
        return tf.while_loop(lambda i, acc: i < n, body, (tf.constant(0), tf.constant(0.0, tf.float64)))[1]

    rows = tf.gather(trainer.memory, tf.range(batch) % max(1, min(trainer.memory_arrays()["count"],
                                                                   trainer.capacity)))
    loop(rows)  # compile
    return n / timed(lambda: loop(rows).numpy())


def _no_update_steps_per_s(env_id: str, cfg: dict, seed: int, steps_per_call: int, rate: float,
                           seconds: float) -> float:
    """Steps/s of the graph engine's loop with the gradient step replaced by nothing:
    act, env, store, sample only."""
    import tensorflow as tf

    from agents.graph_engine import GraphEngine

    bare = GraphEngine(env_id, cfg, seed=seed)
    zero = tf.constant(0.0, tf.float64)
    bare._update_rows = lambda rows: (zero + tf.cast(rows[0, 0], tf.float64) * 0, zero)
    bare.compile()
    bare.run_episodes(bare.episodes_per_call)
    calls = max(1, round(seconds * rate / steps_per_call))
    start = time.perf_counter()
    steps = sum(r.steps for r in bare.run_episodes(calls * bare.episodes_per_call))
    return steps / (time.perf_counter() - start)


def graph_breakdown(graph: GraphPath, seconds: float, bare: bool) -> dict:
    """The graph engine's gradient step alone (MFLOP per step, steps/s, GFLOP/s) and,
    with `bare`, the loop's steps/s without gradient steps (a second, fresh trainer)."""
    trainer = graph.trainer
    cfg = trainer.cfg
    flops = update_flops(trainer.obs_dim, trainer.act_dim, cfg)
    ups = _updates_per_s(trainer, n=max(200, int(seconds * graph.rate)))
    out = {"update_mflop": round(flops / 1e6, 3), "updates_per_s": round(ups, 1),
           "update_gflop_s": round(flops * ups / 1e9, 2)}
    if bare:
        out["no_update_steps_per_s"] = round(
            _no_update_steps_per_s(trainer.env_id, cfg, trainer.seed, graph.steps_per_call, graph.rate,
                                   seconds), 1)
    return out
