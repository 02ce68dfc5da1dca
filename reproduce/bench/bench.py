"""`reproduce bench`: env steps/s of three DDPG training paths, measured side by side in
one process run on both paper envs with the `ddpg` and `ddpg-gwo-paper` presets:
(a) the keras.io example's loop structure (reproduce/bench/kerasio_loop.py, the baseline),
(b) the gym engine and (c) the graph engine (agents.engines.make_engine), measured by
reproduce/bench/paths.py. Also the graph engine's gradient step as GFLOP/s against NumPy
float32 matmuls of the same run (flops.py), and the engines with TF's default thread pools
against one intra- and one inter-op thread (threads.py, in subprocesses: TF fixes its pools
when it starts). Writes bench.json and bench.md (report.py). This module is the command
and the whole run.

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
import os
import sys
import time
from pathlib import Path

from envs.make import PAPER_ENVS as ENVS  # the one list of the paper's envs
from reproduce.bench.flops import numpy_layer_gflops, numpy_matmul_gflops
from reproduce.bench.paths import ENGINE_LABELS, ENGINES, SEED, graph_breakdown, measure_config
from reproduce.bench.report import format_table, write_outputs
from reproduce.bench.threads import (
    THREAD_CONFIGS,
    THREAD_ENGINES,
    THREAD_SETTINGS,
    numpy_one_thread_gflops,
    os_threads,
    thread_comparison,
    thread_env,
)

PRESETS = ("ddpg", "ddpg-gwo-paper")
DEFAULTS = {"seconds": 3.0, "kerasio_warmup_steps": 100, "breakdown": "full",
            "thread_configs": THREAD_CONFIGS, "thread_engines": THREAD_ENGINES, "search_mix": True}
QUICK = {"seconds": 1.0, "kerasio_warmup_steps": 50, "breakdown": "flops",
         "thread_configs": THREAD_CONFIGS[:1], "thread_engines": ("graph",), "search_mix": False}


# -------------------------------------------------------------------- the machine
def machine_info() -> dict:
    from reproduce.run.manifest import git_info, machine, versions

    info = machine()
    info.update({"cpu_model": info["cpu"]["model"], "cpu_count": os.cpu_count(),
                 "cpus_usable": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
                 "versions": versions(), "git": git_info(), "thread_env": thread_env(),
                 "loadavg_start": [round(x, 2) for x in os.getloadavg()]})
    return info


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
