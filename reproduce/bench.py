"""Speed measurement of the graph training engine (agents/graph_engine.py): env steps/s
on both paper envs with the `ddpg` and `ddpg-gwo-paper` presets, compile time apart,
plus a breakdown of where a step's time goes (the gradient step alone, as GFLOP/s
against a NumPy float32 matmul of the same run, and the loop without gradient steps).

`run_bench()` returns the figures as a dict; `python -m reproduce.bench` prints them.
The numbers are only as quiet as the machine: on a shared machine, repeat and compare
medians from one process run.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time

ENVS = ("MountainCarContinuous-v0", "RobotArm-v0")
PRESETS = ("ddpg", "ddpg-gwo-paper")


def dense_macs(sizes) -> int:
    """Multiply-accumulates per sample of a stack of Dense layers with these widths."""
    return sum(a * b for a, b in zip(sizes[:-1], sizes[1:]))


def update_flops(obs_dim: int, act_dim: int, cfg: dict) -> int:
    """Matmul FLOPs of one DDPG gradient step (elementwise work, Adam and the soft
    update not counted): target actor and target critic forward; critic forward and
    backward (weight and input gradients); actor forward, critic forward, critic
    backward to the action, actor backward."""
    fa = dense_macs([obs_dim, *cfg["actor_layers"], act_dim])
    fc = dense_macs([obs_dim + act_dim, *cfg["critic_layers"], 1])
    return 2 * cfg["batch_size"] * (4 * fa + 6 * fc)


def numpy_matmul_gflops(n: int = 1024, repeats: int = 5) -> float:
    """Best-of GFLOP/s of an n x n float32 matmul in NumPy (BLAS, all its threads)."""
    import numpy as np

    a = np.random.default_rng(0).standard_normal((n, n)).astype(np.float32)
    b = a.T.copy()
    a @ b
    best = min(_timed(lambda: a @ b) for _ in range(repeats))
    return 2 * n ** 3 / best / 1e9


def numpy_layer_gflops(batch: int = 160, fan_in: int = 64, fan_out: int = 128, calls: int = 2000) -> float:
    """GFLOP/s of NumPy float32 matmuls of one Dense layer's shape ([batch, fan_in] @
    [fan_in, fan_out]), the size the ddpg-gwo-paper networks multiply."""
    import numpy as np

    rng = np.random.default_rng(0)
    x = rng.standard_normal((batch, fan_in)).astype(np.float32)
    w = rng.standard_normal((fan_in, fan_out)).astype(np.float32)

    def run():
        for _ in range(calls):
            x @ w
    run()
    best = min(_timed(run) for _ in range(3))
    return 2 * batch * fan_in * fan_out * calls / best / 1e9


def _timed(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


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
    return n / _timed(lambda: loop(rows).numpy())


def bench_one(env_id: str, preset: str, seconds: float = 2.0, repeats: int = 3,
              episodes_per_call: int = 4, seed: int = 0, breakdown: bool = True) -> dict:
    """Steps/s of the graph engine for one env and preset: compile, one warm-up call
    (it also fills the memory past a minibatch), then `repeats` timed repetitions of
    about `seconds` each."""
    import tensorflow as tf

    from agents.graph_engine import GraphTrainer
    from reproduce.config import resolve

    cfg = resolve(env_id, preset=preset)
    trainer = GraphTrainer(env_id, cfg, seed=seed, episodes_per_call=episodes_per_call)
    compile_s = trainer.compile()
    start = time.perf_counter()
    warm = trainer.run_episodes(episodes_per_call)
    warm_rate = sum(r.steps for r in warm) / (time.perf_counter() - start)
    calls = max(1, round(seconds * warm_rate / sum(r.steps for r in warm)))
    rates = []
    for _ in range(repeats):
        start = time.perf_counter()
        steps = sum(r.steps for r in trainer.run_episodes(calls * episodes_per_call))
        rates.append(steps / (time.perf_counter() - start))
    out = {"env_id": env_id, "preset": preset, "compile_s": round(compile_s, 2),
           "steps_per_s": [round(r, 1) for r in rates], "median": round(statistics.median(rates), 1),
           "min": round(min(rates), 1), "max": round(max(rates), 1),
           "actor_layers": cfg["actor_layers"], "critic_layers": cfg["critic_layers"],
           "batch_size": cfg["batch_size"], "memory_size": cfg["memory_size"],
           "steps_per_repeat": calls * episodes_per_call * cfg["time_steps"]}
    if breakdown:
        flops = update_flops(trainer.obs_dim, trainer.act_dim, cfg)
        ups = _updates_per_s(trainer, n=max(200, int(seconds * statistics.median(rates))))
        # the same loop with the gradient step replaced by nothing: act, env, store, sample
        bare = GraphTrainer(env_id, cfg, seed=seed, episodes_per_call=episodes_per_call)
        zero = tf.constant(0.0, tf.float64)
        bare._update_rows = lambda rows: (zero + tf.cast(rows[0, 0], tf.float64) * 0, zero)
        bare.compile()
        bare.run_episodes(episodes_per_call)
        start = time.perf_counter()
        steps = sum(r.steps for r in bare.run_episodes(calls * episodes_per_call))
        out.update({"update_mflop": round(flops / 1e6, 3), "updates_per_s": round(ups, 1),
                    "update_gflop_s": round(flops * ups / 1e9, 2),
                    "no_update_steps_per_s": round(steps / (time.perf_counter() - start), 1)})
    return out


def run_bench(envs=ENVS, presets=PRESETS, seconds: float = 2.0, repeats: int = 3,
              episodes_per_call: int = 4, breakdown: bool = True) -> dict:
    """Measure every env x preset; return {"machine": ..., "numpy_matmul_gflop_s": ..., "runs": [...]}."""
    import agents  # noqa: F401  (TF environment defaults)
    import tensorflow as tf

    runs = [bench_one(e, p, seconds, repeats, episodes_per_call, breakdown=breakdown)
            for e in envs for p in presets]
    return {
        "machine": {"platform": platform.platform(), "processor": platform.processor() or platform.machine(),
                    "cpus": os.cpu_count(), "python": platform.python_version(), "tensorflow": tf.__version__,
                    "intra_op_threads": tf.config.threading.get_intra_op_parallelism_threads(),
                    "inter_op_threads": tf.config.threading.get_inter_op_parallelism_threads()},
        "numpy_matmul_gflop_s": round(numpy_matmul_gflops(), 1),
        "numpy_layer_gflop_s": round(numpy_layer_gflops(), 1),
        "episodes_per_call": episodes_per_call, "repeats": repeats,
        "runs": runs,
    }


def format_table(result: dict) -> str:
    lines = ["| env | preset | steps/s median (min-max) | compile s | update GFLOP/s | steps/s without updates |",
             "|---|---|---|---|---|---|"]
    for r in result["runs"]:
        extra = (f"{r['update_gflop_s']} ({r['update_mflop']} MFLOP x {r['updates_per_s']:.0f}/s) | "
                 f"{r['no_update_steps_per_s']:.0f}") if "update_gflop_s" in r else "- | -"
        lines.append(f"| {r['env_id']} | {r['preset']} | {r['median']:.0f} ({r['min']:.0f}-{r['max']:.0f}) | "
                     f"{r['compile_s']} | {extra} |")
    lines.append(f"\nNumPy float32 matmul: {result['numpy_matmul_gflop_s']} GFLOP/s at 1024^3, "
                 f"{result['numpy_layer_gflop_s']} GFLOP/s at [160, 64] @ [64, 128]; "
                 f"{result['repeats']} repetitions, {result['episodes_per_call']} episodes per graph call; "
                 f"TF threads intra {result['machine']['intra_op_threads']} "
                 f"inter {result['machine']['inter_op_threads']} (0 = TF's default).")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m reproduce.bench", description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", action="append", choices=ENVS, help="env id (repeatable; default both)")
    parser.add_argument("--preset", action="append", choices=PRESETS, help="preset (repeatable; default both)")
    parser.add_argument("--seconds", type=float, default=2.0, help="seconds per repetition (default 2)")
    parser.add_argument("--repeats", type=int, default=3, help="timed repetitions (default 3)")
    parser.add_argument("--episodes-per-call", type=int, default=4, help="episodes per graph call (default 4)")
    parser.add_argument("--threads", type=int, nargs=2, metavar=("INTRA", "INTER"),
                        help="TF intra-/inter-op threads (default: TF's)")
    parser.add_argument("--no-breakdown", action="store_true", help="only the steps/s")
    parser.add_argument("--json", help="also write the result to this JSON file")
    args = parser.parse_args(argv)
    import agents  # noqa: F401
    import tensorflow as tf

    if args.threads:
        tf.config.threading.set_intra_op_parallelism_threads(args.threads[0])
        tf.config.threading.set_inter_op_parallelism_threads(args.threads[1])
    tf.get_logger().setLevel("ERROR")
    result = run_bench(tuple(args.env or ENVS), tuple(args.preset or PRESETS), args.seconds, args.repeats,
                       args.episodes_per_call, breakdown=not args.no_breakdown)
    print(format_table(result))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(result, fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
