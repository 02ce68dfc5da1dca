"""The bench's thread comparison: the engines with TF's default thread pools against one
intra- and one inter-op thread (the project's default), and NumPy's matmuls with BLAS on
one thread, each in a subprocess (`python -m reproduce.bench.bench --worker` or
`--numpy-only`), since TF and OpenBLAS fix their threads when they load."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

# thread comparison: one config per preset, these engines, TF's default pools vs one thread
THREAD_CONFIGS = (("MountainCarContinuous-v0", "ddpg"), ("MountainCarContinuous-v0", "ddpg-gwo-paper"))
THREAD_ENGINES = ("kerasio", "graph")
THREAD_SETTINGS = (("tf-default", "0", "0"), ("1x1", "1", "1"))  # name, intra, inter (0 = TF's default)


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


def run_worker(args, env_updates: dict, timeout: float) -> dict:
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
    return run_worker(["--numpy-only"], ones, timeout=120)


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
            got[name] = run_worker(args, {"TF_NUM_INTRAOP_THREADS": intra, "TF_NUM_INTEROP_THREADS": inter},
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
