"""Evaluate a finished run: its saved actor, without exploration noise, into eval.csv."""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

from reproduce.config import ConfigError, load_config_file, validate

EVAL_COLUMNS = ("episode", "seed", "return", "steps", "terminated")
EVAL_SEED_OFFSET = 10_000  # evaluation episodes use seeds the training never reset with


def _write_eval(path: Path, rows: list[dict]) -> None:
    with open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=EVAL_COLUMNS)
        writer.writeheader()
        writer.writerows(rows)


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
    from agents.graph_engine import GraphTrainer

    resolve_engine(manifest["env_id"], "graph")  # a one-line error where there is no twin
    trainer = GraphTrainer(manifest["env_id"], cfg, base)
    trainer.agent.actor.load_weights(weights)
    return trainer.evaluate(episodes, seed=base)


def evaluate_run(run_dir, episodes: int = 10, render: bool = False, seed: int | None = None,
                 force: bool = False, quiet: bool = False, gif=None,
                 gif_every: int = 2, engine: str = "gym") -> list[dict]:
    """Run `episodes` noiseless episodes of the run's actor; write eval.csv; return its rows.

    `engine` "gym" (the default: gymnasium's seeded resets, the envs' definition) or
    "graph" (the TF twin: other start states for the same seeds, no rendering).
    `render` shows a window; `gif` writes the episodes (every `gif_every`-th frame) to a GIF."""
    from agents.engines import build

    run_dir = Path(run_dir)
    manifest, cfg = load_run(run_dir)
    weights = run_dir / "actor.weights.h5"
    if not weights.is_file():
        raise ConfigError(f"{run_dir} has no actor.weights.h5 (status: {manifest.get('status')})")
    out = run_dir / "eval.csv"
    if out.exists() and not force:
        raise ConfigError(f"{out} exists; pass --force to replace it")
    if episodes < 1:
        raise ConfigError(f"--episodes must be >= 1, got {episodes}")
    base = int(manifest.get("seed", 0)) + EVAL_SEED_OFFSET if seed is None else int(seed)
    if gif is not None and Path(gif).exists() and not force:
        raise ConfigError(f"{gif} exists; pass --force to replace it")
    if engine == "graph":
        if render or gif is not None:
            raise ConfigError("--render and --gif need --engine gym (the twin draws nothing)")
        rows = _evaluate_graph(manifest, cfg, weights, episodes, base)
        _write_eval(out, rows)
        return rows
    mode = "rgb_array" if gif is not None else ("human" if render else None)
    env, agent = build(manifest["env_id"], cfg, base, render_mode=mode)
    agent.actor.load_weights(weights)
    rows, frames = [], []
    try:
        for k in range(episodes):
            obs, _ = env.reset(seed=base + k)
            total, steps, terminated, truncated = 0.0, 0, False, False
            while not (terminated or truncated):
                if gif is not None and steps % gif_every == 0:
                    frames.append(env.render())
                obs, reward, terminated, truncated, _ = env.step(agent.act(obs))
                total += float(reward)
                steps += 1
            rows.append({"episode": k, "seed": base + k, "return": total, "steps": steps,
                         "terminated": int(terminated)})
            if not quiet:
                print(f"eval episode {k}: return {total:.2f} in {steps} steps", file=sys.stderr)
    finally:
        env.close()
    _write_eval(out, rows)
    if gif is not None:
        save_gif(frames, gif)
    return rows
