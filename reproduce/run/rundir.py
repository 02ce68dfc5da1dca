"""The run directory's schema, defined once: its file names and the columns of its CSVs.

A run directory (written by reproduce.run.train, read by evaluate, verify, the rerun
pipeline and the artefacts) holds:

| file | written by | content |
|---|---|---|
| episodes.csv | train | one row per training episode (EPISODE_COLUMNS), flushed per episode |
| config.toml | train | the resolved config, usable with --config |
| run.json | train | the manifest (reproduce.run.manifest) |
| actor.weights.h5, critic.weights.h5 | train | the final Keras weights (agents.WEIGHT_FILES) |
| eval.csv | evaluate | one row per noiseless evaluation episode |
| eval.json | evaluate | what the evaluation was (the protocol or not), its actor's hash |
"""

from __future__ import annotations

import json
from pathlib import Path

from agents import WEIGHT_FILES

EPISODES_CSV = "episodes.csv"
CONFIG_TOML = "config.toml"
RUN_JSON = "run.json"
EVAL_CSV = "eval.csv"
ACTOR_WEIGHTS = WEIGHT_FILES["actor"]
CRITIC_WEIGHTS = WEIGHT_FILES["critic"]

#: episodes.csv, in order. The two losses are means over the episode's gradient steps.
EPISODE_COLUMNS = ("episode", "return", "steps", "terminated", "running_avg_100",
                   "critic_loss", "actor_loss", "wall_s")

#: Every file a run directory may hold; `train --force` removes exactly these.
RUN_FILES = (EPISODES_CSV, CONFIG_TOML, RUN_JSON, RUN_JSON + ".tmp", ACTOR_WEIGHTS,
             CRITIC_WEIGHTS, EVAL_CSV)


def completed_manifest(run_dir) -> dict | None:
    """`run_dir`'s run.json when it says its training completed; None without a readable one
    or before the training completed."""
    try:
        manifest = json.loads((Path(run_dir) / RUN_JSON).read_text())
    except (OSError, json.JSONDecodeError):
        return None
    return manifest if isinstance(manifest, dict) and manifest.get("status") == "completed" else None


def completed_wall_s(run_dir) -> float | None:
    """A completed run's recorded wall time (run.json's `wall_s`), else None."""
    manifest = completed_manifest(run_dir)
    wall = manifest.get("wall_s") if manifest else None
    return float(wall) if wall is not None else None


def run_completed(run_dir) -> bool:
    """Whether `run_dir`'s run.json says its training completed (False without a readable one)."""
    return completed_manifest(run_dir) is not None
