"""Evaluate a finished run: its saved actor, without exploration noise, into eval.csv.

By default this is the evaluation protocol behind every verdict
between agents: `PROTOCOL_EPISODES` noiseless episodes on the gym engine, each
`PROTOCOL_TIME_STEPS` steps long whatever length the run trained with (MountainCar still
ends at the goal), from episode seeds that are fixed per env, so that every run of an env
meets the same start states. eval.json beside eval.csv records which protocol was used."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import sys
from pathlib import Path

from reproduce.config import ConfigError, load_config_file, validate

EVAL_COLUMNS = ("episode", "seed", "return", "steps", "terminated", "success",
                "within_tolerance_frac")
PROTOCOL_NAME = "protocol-2026-12-14"
PROTOCOL_EPISODES = 30
PROTOCOL_TIME_STEPS = 500
PROTOCOL_ENGINE = "gym"
# First episode seed of the protocol, per env (episode k uses base + k). Fixed per env, not
# per run, and far from the training seeds (0..4: a run's first reset is seeded with it).
PROTOCOL_BASE_SEEDS = {"RobotArm-v0": 1_000_000, "MountainCarContinuous-v0": 2_000_000}
DEFAULT_BASE_SEED = 3_000_000  # any other env id
EVAL_COMMAND = "python -m reproduce evaluate RUN_DIR"


def protocol_base_seed(env_id: str) -> int:
    return PROTOCOL_BASE_SEEDS.get(env_id, DEFAULT_BASE_SEED)


def weights_sha256(path) -> str:
    """SHA-256 of the actor's weights file: eval.json records it, so that an eval.csv left
    behind by a run that was trained again (`train --force`) is seen to be stale."""
    import hashlib

    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _rows_csv(rows: list[dict]) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=EVAL_COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


def check_finished(run_dir, manifest: dict) -> None:
    """Refuse (ConfigError) a run whose run.json does not say it finished: `running` (it was
    killed, or its last writes failed) or `failed`; an interrupted run kept its weights."""
    status = " ".join(str(manifest.get("status")).split())
    if status == "running":
        raise ConfigError(f"{run_dir} did not finish: its run.json still says running (the "
                          "training was killed, or its last writes failed); train it again")
    if status.startswith("failed"):
        raise ConfigError(f"{run_dir} did not finish: its run.json says {status}")


def load_actor_weights(model, path) -> None:
    """`model`'s weights from the Keras weights file `path`; a damaged or unreadable file is a
    ConfigError naming it (h5py's errors are tracebacks otherwise)."""
    try:
        model.load_weights(path)
    except (OSError, ValueError, KeyError, RuntimeError) as exc:
        first = " ".join(str(exc).split())[:160]
        raise ConfigError(f"{path}: cannot read the weights, the file is damaged or incomplete "
                          f"({first})") from None


def load_run(run_dir) -> tuple[dict, dict]:
    """(manifest, config) of a run directory, with one-line errors for what is missing."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise ConfigError(f"run directory not found: {run_dir}")
    manifest_path = run_dir / "run.json"
    if not manifest_path.is_file():
        raise ConfigError(f"{run_dir} is not a run directory: it has no run.json")
    try:
        manifest = json.loads(manifest_path.read_text())
    except json.JSONDecodeError as exc:
        raise ConfigError(f"malformed manifest {manifest_path}: {exc}") from None
    cfg = validate(load_config_file(run_dir / "config.toml"), str(run_dir / "config.toml"))
    return manifest, cfg


def save_gif(frames, path, fps: int = 25) -> None:
    """Write RGB frames (H x W x 3 uint8) as an animated GIF with Pillow."""
    from PIL import Image

    images = [Image.fromarray(f).convert("P", palette=Image.Palette.ADAPTIVE, colors=32)
              for f in frames]
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / fps),
                   loop=0, optimize=True)


def _evaluate_graph(manifest: dict, cfg: dict, weights: Path, episodes: int, base: int) -> list[dict]:
    """Noiseless episodes on the env's TF twin, all in one compiled call."""
    from agents.engines import resolve_engine
    from agents.graph_engine import GraphEngine

    resolve_engine(manifest["env_id"], "graph")  # a one-line error where there is no twin
    trainer = GraphEngine(manifest["env_id"], cfg, base)
    load_actor_weights(trainer.agent.actor, weights)
    rows = trainer.evaluate(episodes, seed=base)
    for r in rows:  # the twin reports no tip distance; MountainCar's goal is its termination
        r["success"] = r["terminated"] if manifest["env_id"] == "MountainCarContinuous-v0" else ""
        r["within_tolerance_frac"] = ""
    return rows


class _Success:
    """Per-episode success and the fraction of steps within tolerance, from the env itself.

    RobotArm-v0 (any env with a `tolerance` and an info `distance`): success is the tip
    within the env's tolerance at the episode's last step; within_tolerance_frac is the
    share of steps that end within it. MountainCarContinuous-v0: success is reaching the
    goal (termination); within_tolerance_frac is not defined (the episode ends at the goal)
    and left empty. Other envs: success is termination, the fraction is empty."""

    def __init__(self, env):
        self.tolerance = getattr(env.unwrapped, "tolerance", None)
        self.inside = 0
        self.last = False

    def step(self, info: dict) -> None:
        if self.tolerance is not None and "distance" in info:
            self.last = float(info["distance"]) < float(self.tolerance)
            self.inside += int(self.last)

    def row(self, steps: int, terminated: bool) -> dict:
        if self.tolerance is None:
            return {"success": int(terminated), "within_tolerance_frac": ""}
        return {"success": int(self.last),
                "within_tolerance_frac": repr(self.inside / steps) if steps else ""}


def evaluate_run(run_dir, episodes: int | None = None, render: bool = False,
                 seed: int | None = None, force: bool = False, quiet: bool = False, gif=None,
                 gif_every: int = 2, engine: str = PROTOCOL_ENGINE,
                 time_steps: int | None = None, out=None) -> list[dict]:
    """Run noiseless episodes of the run's actor; write eval.csv and eval.json; return the rows.

    With no overrides this is the protocol: PROTOCOL_EPISODES episodes of
    PROTOCOL_TIME_STEPS steps from the env's fixed seeds (protocol_base_seed). `episodes`,
    `seed` (the first episode's seed), `time_steps` and `engine` override it, and eval.json
    then says the evaluation is not the protocol. `engine` "gym" (gymnasium's seeded resets)
    or "graph" (the TF twin: other start states for the same seeds, no rendering).
    `render` shows a window; `gif` writes the episodes (every `gif_every`-th frame) to a GIF.
    `out` is the CSV's path (default RUN_DIR/eval.csv); the JSON goes beside it. A run that
    did not finish (check_finished) is refused; writing into the run directory takes its
    writer lock."""
    from reproduce.run.lock import WriterLock

    run_dir = Path(run_dir)
    manifest, cfg = load_run(run_dir)
    check_finished(run_dir, manifest)
    env_id = manifest["env_id"]
    weights = run_dir / "actor.weights.h5"
    if not weights.is_file():
        raise ConfigError(f"{run_dir} has no actor.weights.h5 (status: {manifest.get('status')})")
    out = run_dir / "eval.csv" if out is None else Path(out)
    meta_path = out.with_suffix(".json")
    if out.exists() and not force:
        raise ConfigError(f"{out} exists; write elsewhere with --out PATH (a stored result stays "
                          "as it is), or pass --force to replace it")
    # writing into the run directory: one writer at a time (reproduce.run.lock)
    into_run = out.parent.resolve() == run_dir.resolve()
    with WriterLock(run_dir) if into_run else contextlib.nullcontext():
        return _evaluate(run_dir, manifest, cfg, env_id, weights, out, meta_path, episodes,
                         render, seed, force, quiet, gif, gif_every, engine, time_steps)


def _evaluate(run_dir, manifest, cfg, env_id, weights, out, meta_path, episodes, render, seed,
              force, quiet, gif, gif_every, engine, time_steps) -> list[dict]:
    from reproduce.run.manifest import git_info, now, versions, write_json_atomic, write_text_atomic

    episodes = PROTOCOL_EPISODES if episodes is None else int(episodes)
    if episodes < 1:
        raise ConfigError(f"--episodes must be >= 1, got {episodes}")
    length = PROTOCOL_TIME_STEPS if time_steps is None else int(time_steps)
    if length < 1:
        raise ConfigError(f"--time-steps must be >= 1, got {length}")
    base = protocol_base_seed(env_id) if seed is None else int(seed)
    if gif is not None and Path(gif).exists() and not force:
        raise ConfigError(f"{gif} exists; pass --force to replace it")
    trained_length = cfg["time_steps"]
    cfg = {**cfg, "time_steps": length}  # the common length; the run's env_options stay
    is_protocol = (episodes == PROTOCOL_EPISODES and length == PROTOCOL_TIME_STEPS
                   and base == protocol_base_seed(env_id) and engine == PROTOCOL_ENGINE)
    meta = {"protocol": PROTOCOL_NAME if is_protocol else "custom", "is_protocol": is_protocol,
            "env_id": env_id, "episodes": episodes, "time_steps": length, "first_seed": base,
            "engine": engine, "env_options": cfg.get("env_options") or {},
            "noise": "none (deterministic actor)", "run_seed": manifest.get("seed"),
            "trained_time_steps": trained_length, "actor_sha256": weights_sha256(weights),
            "start_time": now(), "git": git_info(),
            "versions": versions()}
    if engine == "graph":
        if render or gif is not None:
            raise ConfigError("--render and --gif need --engine gym (the twin draws nothing)")
        rows = _evaluate_graph(manifest, cfg, weights, episodes, base)
    else:
        rows, frames = _evaluate_gym(env_id, cfg, weights, episodes, base, render, gif,
                                     gif_every, quiet)
        if gif is not None:
            save_gif(frames, gif)
    meta["mean_return"] = sum(r["return"] for r in rows) / len(rows)
    succ = [int(r["success"]) for r in rows if r["success"] != ""]
    meta["success_rate"] = sum(succ) / len(succ) if succ else math.nan
    out.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out, _rows_csv(rows))
    write_json_atomic(meta_path, meta)
    return rows


def _evaluate_gym(env_id, cfg, weights, episodes, base, render, gif, gif_every,
                  quiet) -> tuple[list[dict], list]:
    """Noiseless episodes on the gymnasium env; episode k is reset with seed base + k."""
    from agents.engines import build

    mode = "rgb_array" if gif is not None else ("human" if render else None)
    env, agent = build(env_id, cfg, base, render_mode=mode)
    load_actor_weights(agent.actor, weights)
    rows, frames = [], []
    try:
        for k in range(episodes):
            obs, _ = env.reset(seed=base + k)
            tracker = _Success(env)
            total, steps, terminated, truncated = 0.0, 0, False, False
            while not (terminated or truncated):
                if gif is not None and steps % gif_every == 0:
                    frames.append(env.render())
                obs, reward, terminated, truncated, info = env.step(agent.act(obs))
                tracker.step(info)
                total += float(reward)
                steps += 1
            rows.append({"episode": k, "seed": base + k, "return": total, "steps": steps,
                         "terminated": int(terminated), **tracker.row(steps, terminated)})
            if not quiet:
                print(f"eval episode {k}: return {total:.2f} in {steps} steps", file=sys.stderr)
    finally:
        env.close()
    return rows, frames
