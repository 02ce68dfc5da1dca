"""One DDPG training run: seeding, env + agent construction, and the run directory
(episodes.csv appended per episode, config.toml, run.json manifest, final weights)."""

from __future__ import annotations

import csv
import sys
import time
from collections import deque
from pathlib import Path

from agents.engines import make_engine, resolve_engine
from reproduce.config import ConfigError, to_toml
from reproduce.run.manifest import base_manifest, now, write_json_atomic
from reproduce.run.rundir import CONFIG_TOML, EPISODE_COLUMNS, EPISODES_CSV, RUN_FILES, RUN_JSON


class RunFailed(RuntimeError):
    """Training stopped with an error (e.g. diverging losses); the run dir says so."""


def prepare_run_dir(out: Path, force: bool) -> None:
    """Create `out`, refusing a non-empty one unless `force` (then only our run files go)."""
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out} exists and is not a directory")
    if out.exists() and any(out.iterdir()):
        if not force:
            raise ConfigError(f"run directory {out} is not empty; pass --force to replace the run in it")
        for name in RUN_FILES:
            (out / name).unlink(missing_ok=True)
    out.mkdir(parents=True, exist_ok=True)


def format_row(result, running_avg: float) -> list:
    return [result.episode, repr(float(result.ret)), result.steps, int(result.terminated),
            repr(float(running_avg)), repr(float(result.critic_loss)),
            repr(float(result.actor_loss)), f"{result.wall_s:.4f}"]


class Progress:
    """Episode progress: a tqdm bar on a terminal, a periodic log line otherwise, or nothing."""

    def __init__(self, total: int, desc: str, quiet: bool):
        self.total, self.quiet = total, quiet
        self.tty = sys.stderr.isatty()
        self.bar = None
        self.every = max(1, total // 20)
        if not quiet and self.tty:
            from tqdm import tqdm

            self.bar = tqdm(total=total, desc=desc, unit="ep", dynamic_ncols=True, file=sys.stderr)

    def update(self, done: int, ret: float, avg: float, sps: float) -> None:
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix_str(f"return {ret:.2f} avg100 {avg:.2f} {sps:.0f} steps/s")
        elif not self.quiet and (done % self.every == 0 or done == self.total):
            print(f"episode {done}/{self.total}  return {ret:.2f}  avg100 {avg:.2f}  "
                  f"{sps:.0f} steps/s", file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def train_run(env_id: str, cfg: dict, seed: int, out, argv=(), preset: str | None = None,
              config_file: str | None = None, force: bool = False, quiet: bool = False,
              engine: str | None = None) -> dict:
    """Train DDPG per `cfg` into run directory `out` with `engine` (see resolve_engine);
    return the final manifest.

    episodes.csv gets one flushed row per finished episode. Ctrl-C stops the run with
    status "interrupted" (the finished episodes and the current weights are kept) and
    re-raises KeyboardInterrupt. A training error marks the run failed and raises RunFailed.
    """
    engine = resolve_engine(env_id, engine)
    out = Path(out)
    prepare_run_dir(out, force)
    manifest = base_manifest(list(argv))
    manifest.update({"env_id": env_id, "preset": preset, "config_file": config_file,
                     "seed": int(seed), "engine": engine, "episodes_planned": cfg["episodes"],
                     "episodes_done": 0, "total_steps": 0, "status": "running"})
    (out / CONFIG_TOML).write_text(to_toml(cfg, header=f"resolved config of this run ({env_id}, "
                                                         f"seed {seed}); usable with --config"))
    write_json_atomic(out / RUN_JSON, manifest)
    runner = make_engine(engine, env_id, cfg, seed)
    manifest["compile_s"] = round(runner.compile(), 3)
    started = time.perf_counter()
    window: deque = deque(maxlen=100)
    total_return = 0.0
    progress = Progress(cfg["episodes"], f"{env_id} seed {seed}", quiet)
    status = "running"
    try:
        with open(out / EPISODES_CSV, "w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(EPISODE_COLUMNS)
            fh.flush()
            for result in runner.train(cfg["episodes"]):
                window.append(result.ret)
                avg = sum(window) / len(window)
                writer.writerow(format_row(result, avg))
                fh.flush()
                total_return += result.ret
                manifest["episodes_done"] += 1
                manifest["total_steps"] += result.steps
                progress.update(manifest["episodes_done"], result.ret, avg,
                                result.steps / max(result.wall_s, 1e-9))
        status = "completed"
    except KeyboardInterrupt:
        status = "interrupted"
        raise
    except Exception as exc:  # recorded in the manifest, then reported by the caller
        status = f"failed: {type(exc).__name__}: {exc}"
        raise RunFailed(status[len("failed: "):]) from exc
    finally:
        progress.close()
        if status != "running":
            if not status.startswith("failed"):
                runner.save(out)
            wall = time.perf_counter() - started
            done = manifest["episodes_done"]
            manifest.update({
                "status": status, "end_time": now(), "wall_s": round(wall, 3),
                "steps_per_s": round(manifest["total_steps"] / wall, 1) if wall > 0 else None,
                "mean_return": total_return / done if done else None,
                "final_running_avg_100": (sum(window) / len(window)) if window else None,
            })
            write_json_atomic(out / RUN_JSON, manifest)
        runner.close()
    return manifest
