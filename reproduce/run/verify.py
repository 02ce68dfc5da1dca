"""Re-check a stored run: re-execute its first episodes from its manifest and config and
compare them with the stored rows of episodes.csv."""

from __future__ import annotations

import csv
import tempfile
from pathlib import Path

from reproduce.config import ConfigError
from reproduce.run.evaluate import load_run
from reproduce.run.rundir import EPISODES_CSV

IGNORED = ("wall_s",)  # the only column allowed to differ between two runs


def _rows(path: Path) -> list[dict]:
    if not path.is_file():
        raise ConfigError(f"missing results file: {path}")
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def verify_run(run_dir, episodes: int = 3) -> tuple[bool, str]:
    """(True, summary) if the first `episodes` re-executed rows equal the stored ones, else
    (False, the first difference)."""
    from reproduce.run.train import train_run

    run_dir = Path(run_dir)
    manifest, cfg = load_run(run_dir)
    stored = _rows(run_dir / EPISODES_CSV)
    if episodes < 1:
        raise ConfigError(f"--episodes must be >= 1, got {episodes}")
    n = min(episodes, len(stored))
    if n == 0:
        raise ConfigError(f"{run_dir / 'episodes.csv'} holds no episodes to verify")
    cfg = {**cfg, "episodes": n}
    kwargs = {"engine": manifest.get("engine", "gym")}
    with tempfile.TemporaryDirectory(prefix="verify-") as tmp:
        train_run(manifest["env_id"], cfg, int(manifest["seed"]), Path(tmp) / "run",
                  argv=["verify", str(run_dir)], quiet=True, **kwargs)
        fresh = _rows(Path(tmp) / "run" / EPISODES_CSV)
    for k in range(n):
        for column, value in stored[k].items():
            if column in IGNORED:
                continue
            if fresh[k].get(column) != value:
                return False, (f"episode {k}, column {column}: stored {value}, "
                               f"re-executed {fresh[k].get(column)}")
    return True, f"{n} episodes of {run_dir} re-executed and identical (wall time aside)"
