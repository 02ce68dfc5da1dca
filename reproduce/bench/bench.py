"""`reproduce bench`: env steps/s of three DDPG training paths, measured side by side in
one process run on both paper envs with the `ddpg` and `ddpg-gwo-paper` presets:
(a) the keras.io example's loop structure (agents/kerasio_loop.py, the baseline), (b) the
gym engine and (c) the graph engine (agents.engines.make_engine). Also the graph engine's
gradient step as GFLOP/s against NumPy float32 matmuls of the same run, and the engines
with TF's default thread pools against one intra- and one inter-op thread (in
subprocesses: TF fixes its pools when it starts). Writes bench.json and bench.md.

Method. For each env and preset the three paths are built, warmed up (tracing, XLA
compilation and the first episode or steps, timed and reported apart), then timed in
`repeats` interleaved rounds (a, b, c, a, b, c, ...) of about `seconds` each, so that a
change of machine load hits all three alike. A round of (a) is a time box of steps (its
episodes run on across rounds), of (b) whole episodes until the time box is full, of (c)
a number of whole graph calls sized from the warm-up call. Reported: the median and the
min-max of the rounds' steps/s, and the ratio of each median to (a)'s (with the min-max
of the per-round ratios). The numbers are only as quiet as the machine.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from envs.make import PAPER_ENVS as ENVS  # the one list of the paper's envs

PRESETS = ("ddpg", "ddpg-gwo-paper")
ENGINES = ("kerasio", "gym", "graph")
ENGINE_LABELS = {"kerasio": "keras.io-style loop", "gym": "gym engine", "graph": "graph engine"}
# thread comparison: one config per preset, these engines, TF's default pools vs one thread
THREAD_CONFIGS = (("MountainCarContinuous-v0", "ddpg"), ("MountainCarContinuous-v0", "ddpg-gwo-paper"))
THREAD_ENGINES = ("kerasio", "graph")
THREAD_SETTINGS = (("tf-default", "0", "0"), ("1x1", "1", "1"))  # name, intra, inter (0 = TF's default)
DEFAULTS = {"seconds": 3.0, "kerasio_warmup_steps": 100, "breakdown": "full",
            "thread_configs": THREAD_CONFIGS, "thread_engines": THREAD_ENGINES, "search_mix": True}
QUICK = {"seconds": 1.0, "kerasio_warmup_steps": 50, "breakdown": "flops",
         "thread_configs": THREAD_CONFIGS[:1], "thread_engines": ("graph",), "search_mix": False}
SEED = 0


# -------------------------------------------------------------------- arithmetic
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


def summary(rates) -> dict:
    """Median, min and max of a list of rates (rounded for the report)."""
    return {"median": round(statistics.median(rates), 1), "min": round(min(rates), 1),
            "max": round(max(rates), 1)}


# -------------------------------------------------------------------- the three paths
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
        self.trainer = self.engine.trainer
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
    return n / _timed(lambda: loop(rows).numpy())


def _no_update_steps_per_s(env_id: str, cfg: dict, seed: int, steps_per_call: int, rate: float,
                           seconds: float) -> float:
    """Steps/s of the graph engine's loop with the gradient step replaced by nothing:
    act, env, store, sample only."""
    import tensorflow as tf

    from agents.graph_engine import GraphTrainer

    bare = GraphTrainer(env_id, cfg, seed=seed)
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


# -------------------------------------------------------------------- machine, threads
def os_threads() -> int | None:
    """Threads of this process now (Linux), which shows the thread pools TF started."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Threads:"):
                return int(line.split()[1])
    except OSError:
        pass
    return None


def thread_env() -> dict:
    return {k: os.environ.get(k) for k in ("TF_NUM_INTRAOP_THREADS", "TF_NUM_INTEROP_THREADS",
                                           "TF_ENABLE_ONEDNN_OPTS", "OPENBLAS_NUM_THREADS",
                                           "OMP_NUM_THREADS")}


def machine_info() -> dict:
    from reproduce.run.manifest import git_info, machine, versions

    info = machine()
    info.update({"cpu_model": info["cpu"]["model"], "cpu_count": os.cpu_count(),
                 "cpus_usable": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
                 "versions": versions(), "git": git_info(), "thread_env": thread_env(),
                 "loadavg_start": [round(x, 2) for x in os.getloadavg()]})
    return info


def _subprocess(args, env_updates: dict, timeout: float) -> dict:
    """Run `python -m reproduce.bench.bench ARGS --json FILE` with env changes; return its JSON
    or {"error": ...}."""
    from reproduce.run.manifest import REPO_ROOT

    env = dict(os.environ)
    env.update(env_updates)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(REPO_ROOT), env.get("PYTHONPATH")) if p)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "out.json"
        try:
            done = subprocess.run([sys.executable, "-m", "reproduce.bench.bench", *args, "--json", str(path)],
                                  cwd=REPO_ROOT, env=env, capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired:
            return {"error": f"timed out after {timeout:.0f} s"}
        if done.returncode != 0 or not path.exists():
            tail = (done.stderr or done.stdout).strip().splitlines()[-3:]
            return {"error": f"exit {done.returncode}: " + " / ".join(tail)}
        return json.loads(path.read_text())


def numpy_one_thread_gflops() -> dict:
    """NumPy float32 matmul GFLOP/s with BLAS at one thread (a subprocess, since OpenBLAS
    fixes its threads at load), the fair comparison for a TF update on one thread."""
    ones = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    return _subprocess(["--numpy-only"], ones, timeout=120)


def thread_comparison(configs=THREAD_CONFIGS, engines=THREAD_ENGINES, seconds: float = 3.0,
                      repeats: int = 3, sets=(), log=None) -> list[dict]:
    """Each config and engine with each of THREAD_SETTINGS, one subprocess per config and
    setting; returns one row per config and engine with the steps/s under each setting
    and the ratio of one thread's median to the default's."""
    rows = []
    for env_id, preset in configs:
        got = {}
        for name, intra, inter in THREAD_SETTINGS:
            if log:
                log(f"threads {name} (intra {intra}, inter {inter}): {env_id} {preset}")
            args = ["--worker", "--env", env_id, "--preset", preset, "--seconds", str(seconds),
                    "--repeats", str(repeats)] + [x for e in engines for x in ("--engine", e)] \
                + [x for kv in sets for x in ("--set", kv)]
            got[name] = _subprocess(args, {"TF_NUM_INTRAOP_THREADS": intra, "TF_NUM_INTEROP_THREADS": inter},
                                    timeout=600)
            if log and "error" in got[name]:
                log(f"  failed: {got[name]['error']}")
        for engine in engines:
            row = {"env_id": env_id, "preset": preset, "engine": engine, "settings": {}}
            for name, intra, inter in THREAD_SETTINGS:
                w = got[name]
                if "error" in w:
                    row["settings"][name] = {"error": w["error"]}
                    continue
                e = w["config"]["engines"][engine]
                row["settings"][name] = {"intra": intra, "inter": inter, "os_threads": w["os_threads"],
                                         "env_seen": {k: w["thread_env"][k] for k in
                                                      ("TF_NUM_INTRAOP_THREADS", "TF_NUM_INTEROP_THREADS")},
                                         "steps_per_s": e["steps_per_s"], "median": e["median"],
                                         "min": e["min"], "max": e["max"], "compile_s": e["compile_s"]}
            s = row["settings"]
            if all("median" in s.get(n, {}) for n, _, _ in THREAD_SETTINGS):
                row["ratio_1x1_to_default"] = round(s["1x1"]["median"] / s["tf-default"]["median"], 2)
            rows.append(row)
            if log and "ratio_1x1_to_default" in row:
                log(f"  {engine}: default {s['tf-default']['median']:.0f}, 1x1 {s['1x1']['median']:.0f} "
                    f"steps/s ({row['ratio_1x1_to_default']}x)")
    return rows


# -------------------------------------------------------------------- the whole run
def run_bench(envs=ENVS, presets=PRESETS, engines=ENGINES, seconds: float = 3.0, repeats: int = 3,
              breakdown: str = "full", threads: bool = True, kerasio_warmup_steps: int = 100,
              thread_configs=THREAD_CONFIGS, thread_engines=THREAD_ENGINES, sets=(), log=None,
              search_mix: bool = False) -> dict:
    """Everything `reproduce bench` reports, as a dict (see the module docstring).
    `breakdown`: "full" (update GFLOP/s and the loop without updates), "flops" (the
    first only) or "none"; `threads`: run the thread comparison (`thread_configs` x
    `thread_engines`); `sets`: config overrides for every run (for tests; the report
    records them)."""
    import tensorflow as tf

    import agents  # noqa: F401  (TF environment defaults)
    from reproduce.run.manifest import now

    tf.get_logger().setLevel("ERROR")
    started = time.perf_counter()
    result = {"date": now(), "machine": machine_info(), "seconds": seconds, "repeats": repeats,
              "engines": list(engines), "engine_labels": {e: ENGINE_LABELS[e] for e in engines},
              "kerasio_warmup_steps": kerasio_warmup_steps, "seed": SEED, "sets": list(sets),
              "breakdown": breakdown, "runs": []}
    result["machine"]["os_threads_at_start"] = os_threads()
    result["numpy_matmul_gflop_s"] = round(numpy_matmul_gflops(), 1)
    result["numpy_layer_gflop_s"] = round(numpy_layer_gflops(), 1)
    for env_id in envs:
        for preset in presets:
            if log:
                log(f"{env_id} {preset}")
            run = measure_config(env_id, preset, engines, seconds, repeats,
                                 kerasio_warmup_steps=kerasio_warmup_steps, sets=sets, log=log)
            graph = run.pop("_graph")
            if graph is not None and breakdown != "none":
                run["graph_breakdown"] = graph_breakdown(graph, seconds, bare=breakdown == "full")
                if log:
                    b = run["graph_breakdown"]
                    log(f"  graph update: {b['update_gflop_s']} GFLOP/s ({b['updates_per_s']:.0f} steps/s)")
            if graph is not None:
                graph.close()
            result["runs"].append(run)
    result["machine"]["os_threads_main"] = os_threads()
    if threads:
        one = numpy_one_thread_gflops()
        result["numpy_one_thread"] = one
        result["thread_settings"] = [{"name": n, "intra": a, "inter": b} for n, a, b in THREAD_SETTINGS]
        result["threads"] = thread_comparison(thread_configs, thread_engines, seconds, repeats,
                                              sets=sets, log=log)
    result["machine"]["loadavg_end"] = [round(x, 2) for x in os.getloadavg()]
    if search_mix:  # last: its worker processes get the cores to themselves
        from reproduce.bench.searchmix import search_mix as measure_mix

        result["search_mix"] = [row for env_id in envs for row in measure_mix(env_id, log=log)]
    result["bench_wall_s"] = round(time.perf_counter() - started, 1)
    return result


def _fmt(x, digits=0) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


def format_table(result: dict) -> str:
    """The result as markdown: steps/s per env, preset and engine; the graph engine's
    update breakdown; the thread comparison; the machine."""
    m = result["machine"]
    lines = []
    if result.get("quick"):
        lines += ["**Quick run (`--quick`): short rounds, rough numbers.**", ""]
    lines += [f"Env steps/s, median (min-max) of {result['repeats']} interleaved rounds of about "
              f"{result['seconds']:g} s each, warm-up excluded; ratio = median / the keras.io-style loop's "
              "median (min-max of the per-round ratios).", "",
              "| env | preset | engine | steps/s | min-max | x keras.io-style | compile s | warm-up s (steps) |",
              "|---|---|---|---|---|---|---|---|"]
    for run in result["runs"]:
        for name, e in run["engines"].items():
            ratio = ("1 (baseline)" if name == "kerasio" else
                     f"{e['ratio_to_kerasio']:.2f} ({e['ratio_min']:.2f}-{e['ratio_max']:.2f})"
                     if "ratio_to_kerasio" in e else "-")
            lines.append(f"| {run['env_id']} | {run['preset']} | {ENGINE_LABELS[name]} | {e['median']:.0f} | "
                         f"{e['min']:.0f}-{e['max']:.0f} | {ratio} | {e['compile_s']:.1f} | "
                         f"{e['warmup_s']:.1f} ({e['warmup_steps']}) |")
    breakdowns = [r for r in result["runs"] if "graph_breakdown" in r]
    if breakdowns:
        ref = result["numpy_matmul_gflop_s"]
        one = result.get("numpy_one_thread", {}).get("numpy_matmul_gflop_s")
        one_layer = result.get("numpy_one_thread", {}).get("numpy_layer_gflop_s")
        lines += ["", "Graph engine's gradient step alone (XLA, in a compiled loop, on TF's threads as above), "
                  "against NumPy float32 matmuls of the same run, all BLAS threads / one thread: "
                  f"{ref} / {_fmt(one, 1)} GFLOP/s at 1024^3, {result['numpy_layer_gflop_s']} / "
                  f"{_fmt(one_layer, 1)} GFLOP/s at [160, 64] @ [64, 128].", "",
                  "| env | preset | networks (actor / critic), batch | MFLOP per step | steps/s | GFLOP/s | "
                  "% of NumPy 1024^3 (all threads / one) | loop steps/s without updates |",
                  "|---|---|---|---|---|---|---|---|"]
        for r in breakdowns:
            b = r["graph_breakdown"]
            pct_one = f"{100 * b['update_gflop_s'] / one:.0f}%" if one else "-"
            lines.append(f"| {r['env_id']} | {r['preset']} | {r['actor_layers']} / {r['critic_layers']}, "
                         f"{r['batch_size']} | {b['update_mflop']} | {b['updates_per_s']:.0f} | "
                         f"{b['update_gflop_s']} | {100 * b['update_gflop_s'] / ref:.0f}% / {pct_one} | "
                         f"{_fmt(b.get('no_update_steps_per_s'))} |")
    if result.get("threads"):
        lines += ["", "TF thread pools (one subprocess per setting; `tf-default`: TF_NUM_INTRAOP_THREADS = "
                  "TF_NUM_INTEROP_THREADS = 0, TF's own choice; `1x1`: one intra- and one inter-op thread, "
                  "the project's default). Steps/s median (min-max); OS threads of the process at the end.", "",
                  "| env | preset | engine | TF default pools | 1 intra / 1 inter | 1x1 / default |",
                  "|---|---|---|---|---|---|"]
        for row in result["threads"]:
            cells = []
            for name, _, _ in THREAD_SETTINGS:
                s = row["settings"][name]
                cells.append(f"failed: {s['error']}" if "error" in s else
                             f"{s['median']:.0f} ({s['min']:.0f}-{s['max']:.0f}), {s['os_threads']} threads")
            lines.append(f"| {row['env_id']} | {row['preset']} | {ENGINE_LABELS[row['engine']]} | "
                         f"{cells[0]} | {cells[1]} | {_fmt(row.get('ratio_1x1_to_default'), 2)} |")
    v = m["versions"]
    git = m["git"]
    env = m["thread_env"]
    if result.get("search_mix"):
        from reproduce.bench.searchmix import SEARCH_MIX_WOLVES, format_rows

        lines += ["", f"Search mix: {SEARCH_MIX_WOLVES} uncapped sample wolves per env (the `search "
                  "--estimate` sample) trained by 2 local workers, handed out in sample order as "
                  "before and costliest first as `reproduce search` does now; the ETA is the cost "
                  "model's, fitted to each run.", "", format_rows(result["search_mix"])]
    lines += ["", f"Machine: {m['cpu_model']}, {m['cpu_count']} CPUs ({m.get('cpus_usable')} usable), "
              f"{m['platform']}; load average {m['loadavg_start']} at start, {m.get('loadavg_end')} at end. "
              f"Python {v.get('python')}, TensorFlow {v.get('tensorflow-cpu') or v.get('tensorflow')}, "
              f"Keras {v.get('keras')}, NumPy {v.get('numpy')}, gymnasium {v.get('gymnasium')}. "
              f"Main process: TF_NUM_INTRAOP_THREADS={env['TF_NUM_INTRAOP_THREADS']}, "
              f"TF_NUM_INTEROP_THREADS={env['TF_NUM_INTEROP_THREADS']}, "
              f"TF_ENABLE_ONEDNN_OPTS={env['TF_ENABLE_ONEDNN_OPTS']}. "
              f"Commit {(git.get('commit') or 'unknown')[:12]}{' (uncommitted changes)' if git.get('dirty') else ''}, "
              f"{result['date']}; the bench took {result.get('bench_wall_s', 0):.0f} s."]
    return "\n".join(lines)


def write_outputs(result: dict, out) -> tuple[Path, Path]:
    """Write bench.json and bench.md into `out` (replacing earlier ones); return their paths."""
    from reproduce.run.manifest import write_json_atomic

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    json_path, md_path = out / "bench.json", out / "bench.md"
    write_json_atomic(json_path, result)
    md_path.write_text("# Training speed (`python -m reproduce bench`)\n\n" + format_table(result) + "\n")
    return json_path, md_path


def _log(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def bench_command(args, argv) -> int:
    """`python -m reproduce bench`: run, print the table, write bench.json and bench.md."""
    from reproduce.config import ConfigError
    from reproduce.run.manifest import command_line

    if getattr(args, "search_mix_only", False):
        return search_mix_command(args, argv)
    settings = dict(QUICK if args.quick else DEFAULTS)
    if args.seconds is not None:
        if not args.seconds > 0:
            raise ConfigError(f"--seconds must be > 0, got {args.seconds}")
        settings["seconds"] = args.seconds
    if args.repeats < 1:
        raise ConfigError(f"--repeats must be >= 1, got {args.repeats}")
    result = run_bench(seconds=settings["seconds"], repeats=args.repeats, breakdown=settings["breakdown"],
                       kerasio_warmup_steps=settings["kerasio_warmup_steps"],
                       thread_configs=settings["thread_configs"], thread_engines=settings["thread_engines"],
                       log=_log, search_mix=settings["search_mix"])
    result["quick"] = bool(args.quick)
    result["command"] = command_line(list(argv))
    print(format_table(result))
    json_path, md_path = write_outputs(result, args.out)
    print(f"\nwrote {json_path} and {md_path} (replacing any earlier ones)")
    failed = [r for r in result.get("threads", []) for s in r["settings"].values() if "error" in s]
    return 1 if failed or "error" in result.get("numpy_one_thread", {}) else 0


def search_mix_command(args, argv) -> int:
    """`reproduce bench --search-mix-only`: the search-mix rows and the NumPy peak of the
    same run, into search_mix.json and search_mix.md."""
    from reproduce.bench.searchmix import SEARCH_MIX_WOLVES, format_rows, search_mix
    from reproduce.run.manifest import base_manifest, write_json_atomic

    result = {**base_manifest(list(argv)), "machine": machine_info(),
              "numpy_matmul_gflop_s": round(numpy_matmul_gflops(), 1)}
    result["search_mix"] = [row for env_id in ENVS for row in search_mix(env_id, log=_log)]
    table = format_rows(result["search_mix"], result["numpy_matmul_gflop_s"])
    print(table)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "search_mix.json", result)
    (out / "search_mix.md").write_text(
        f"# Search mix (`reproduce bench --search-mix-only`)\n\n{SEARCH_MIX_WOLVES} uncapped sample "
        "wolves per env, 2 local workers, handed out in sample order (before) and costliest first "
        f"(now).\n\n{table}\n")
    print(f"\nwrote {out / 'search_mix.json'} and {out / 'search_mix.md'}")
    return 0


def main(argv=None) -> int:
    """`python -m reproduce.bench.bench`: the bench for chosen envs, presets and engines (also
    the worker of the thread comparison: `--worker` runs one config, no extras)."""
    parser = argparse.ArgumentParser(prog="python -m reproduce.bench.bench", description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", action="append", choices=ENVS, help="env id (repeatable; default both)")
    parser.add_argument("--preset", action="append", choices=PRESETS, help="preset (repeatable; default both)")
    parser.add_argument("--engine", action="append", choices=ENGINES, help="engine (repeatable; default all)")
    parser.add_argument("--seconds", type=float, default=DEFAULTS["seconds"], help="seconds per round")
    parser.add_argument("--repeats", type=int, default=3, help="timed rounds (default 3)")
    parser.add_argument("--breakdown", choices=("full", "flops", "none"), default="full")
    parser.add_argument("--no-threads", action="store_true", help="leave out the thread comparison")
    parser.add_argument("--worker", action="store_true", help="one config, no breakdown or threads (JSON only)")
    parser.add_argument("--numpy-only", action="store_true", help="only the NumPy matmul figures (JSON only)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="config override for every run (as in `train --set`)")
    parser.add_argument("--json", help="write the result to this JSON file")
    args = parser.parse_args(argv)
    if args.numpy_only:
        result = {"numpy_matmul_gflop_s": round(numpy_matmul_gflops(), 1),
                  "numpy_layer_gflop_s": round(numpy_layer_gflops(), 1), "thread_env": thread_env()}
    elif args.worker:
        import tensorflow as tf

        import agents  # noqa: F401

        tf.get_logger().setLevel("ERROR")
        run = measure_config(args.env[0], args.preset[0], tuple(args.engine or ENGINES), args.seconds,
                             args.repeats, sets=args.set)
        graph = run.pop("_graph")
        result = {"config": run, "os_threads": os_threads(), "thread_env": thread_env()}
        if graph is not None:
            graph.close()
    else:
        result = run_bench(tuple(args.env or ENVS), tuple(args.preset or PRESETS), tuple(args.engine or ENGINES),
                           args.seconds, args.repeats, breakdown=args.breakdown, threads=not args.no_threads,
                           sets=args.set, log=_log)
        print(format_table(result))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(result, fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
