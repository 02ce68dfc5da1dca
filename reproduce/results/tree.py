"""Read a results tree (stored run directories and searches) into arrays, with a one-line
error naming the file for anything missing or malformed."""

from __future__ import annotations

import csv
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from envs.make import PAPER_ENVS
from reproduce.config import ConfigError, validate
from reproduce.search.searchdir import PRUNED_STATUS, session_seconds

ENVS = PAPER_ENVS  # the paper's envs, defined once in envs/make.py
# preset -> (label, key of the published numbers it is compared with)
ALGORITHMS = {
    "ddpg": ("DDPG", "ddpg"),
    "ddpg-gwo-paper": ("DDPG-GWO (paper's values)", "ddpg-gwo"),
    # the best wolf of our paper-scale search, and of the small-budget one
    "ddpg-gwo": ("DDPG-GWO (our paper-scale search)", "ddpg-gwo"),
    "ddpg-gwo-small": ("DDPG-GWO (our small-budget search)", "ddpg-gwo"),
    # a documented deviation (RobotArm-v0's scale_obs), never the paper's result
    "ddpg-scaled": ("DDPG, scaled obs (deviation)", "ddpg"),
    "ddpg-gwo-paper-scaled": ("DDPG-GWO (paper's values), scaled obs (deviation)", "ddpg-gwo"),
}
EPISODE_COLUMNS = ("episode", "return", "steps", "running_avg_100")
PUBLISHED_FILE = Path(__file__).with_name("published.toml")


class ResultsError(ValueError):
    """A results file that is missing or cannot be read."""


def published() -> dict:
    with open(PUBLISHED_FILE, "rb") as fh:
        return tomllib.load(fh)


def read_episodes(path) -> dict[str, np.ndarray]:
    """Columns of an episodes.csv as float arrays; checks the header, numbers and order."""
    path = Path(path)
    if not path.is_file():
        raise ResultsError(f"missing results file: {path}")
    try:
        with open(path, newline="") as fh:
            reader = csv.DictReader(fh)
            missing = [c for c in EPISODE_COLUMNS if c not in (reader.fieldnames or [])]
            if missing:
                raise ResultsError(f"malformed {path}: no column {missing[0]!r}")
            rows = list(reader)
        cols = {c: np.array([float(r[c]) for r in rows]) for c in reader.fieldnames}
    except (ValueError, TypeError, csv.Error, KeyError) as exc:
        if isinstance(exc, ResultsError):
            raise
        raise ResultsError(f"malformed {path}: {exc}") from None
    if not rows:
        raise ResultsError(f"malformed {path}: no episodes")
    if not np.array_equal(cols["episode"], np.arange(len(rows))):
        raise ResultsError(f"malformed {path}: episodes are not numbered 0..{len(rows) - 1}")
    if not np.all(np.isfinite(cols["return"])):
        raise ResultsError(f"malformed {path}: a return is not a finite number")
    return cols


@dataclass
class RunSet:
    """The stored runs of one env and preset: one array per seed."""

    env_id: str
    preset: str
    seeds: list[int] = field(default_factory=list)
    returns: list[np.ndarray] = field(default_factory=list)
    running_avg: list[np.ndarray] = field(default_factory=list)
    steps: list[np.ndarray] = field(default_factory=list)
    dirs: list[Path] = field(default_factory=list)

    @property
    def label(self) -> str:
        return ALGORITHMS.get(self.preset, (self.preset, None))[0]

    def env_steps(self) -> np.ndarray:
        """Per seed, the env steps its training took (the sum of its episodes' steps)."""
        return np.array([int(s.sum()) for s in self.steps])

    def env_steps_text(self) -> str:
        """The training env steps per seed: "500,000", or "460,923 to 500,000" when the
        seeds differ (an episode that ends early, at MountainCar's goal, is shorter)."""
        steps = self.env_steps()
        lo, hi = int(steps.min()), int(steps.max())
        return f"{lo:,}" if lo == hi else f"{lo:,} to {hi:,}"

    def final_means(self, last: int = 100) -> np.ndarray:
        """Per seed, the mean return of its last `last` episodes."""
        return np.array([r[-last:].mean() for r in self.returns])


def load_runs(root, env_id: str, preset: str) -> RunSet | None:
    """Runs under root/runs/<env>/<preset>/seed<k>/; None if that folder does not exist."""
    base = Path(root) / "runs" / env_id / preset
    if not base.is_dir():
        return None
    runs = RunSet(env_id, preset)
    seed_dirs = sorted((d for d in base.iterdir() if d.is_dir() and d.name.startswith("seed")),
                       key=lambda d: int(d.name[4:]) if d.name[4:].isdigit() else math.inf)
    for d in seed_dirs:
        if not d.name[4:].isdigit():
            raise ResultsError(f"unexpected folder {d}: run folders are named seed<k>")
        cols = read_episodes(d / "episodes.csv")
        runs.seeds.append(int(d.name[4:]))
        runs.returns.append(cols["return"])
        runs.running_avg.append(cols["running_avg_100"])
        runs.steps.append(cols["steps"])
        runs.dirs.append(d)
    if not runs.seeds:
        raise ResultsError(f"{base} holds no seed<k> run folders")
    return runs


def load_all_runs(root) -> dict[tuple[str, str], RunSet]:
    """Every (env, preset) of ENVS x ALGORITHMS that the tree holds."""
    found = {}
    for env_id in ENVS:
        for preset in ALGORITHMS:
            runs = load_runs(root, env_id, preset)
            if runs is not None:
                found[(env_id, preset)] = runs
    if not found:
        raise ResultsError(f"no stored runs under {Path(root) / 'runs'} "
                           "(expected runs/<env>/<preset>/seed<k>/episodes.csv)")
    return found


def cell_number(text) -> float:
    """A wolves.csv cell as a number: NaN for an empty cell (a wolf not evaluated) or any
    other text that is not one."""
    try:
        return float(text)
    except (TypeError, ValueError):
        return float("nan")


@dataclass
class SearchLog:
    """One stored search: its manifest and the fitness of every evaluation."""

    env_id: str
    name: str  # its folder, e.g. config.PAPER_SEARCH or a value of config.SMALL_SEARCHES
    path: Path
    manifest: dict
    iterations: np.ndarray
    fitness: np.ndarray
    rows: list[dict] = field(default_factory=list)  # wolves.csv as read (strings)
    columns: tuple[str, ...] = ()                    # wolves.csv's header

    @property
    def settings(self) -> dict:
        return self.manifest.get("settings") or {}

    @property
    def completed(self) -> bool:
        return self.manifest.get("status") == "completed"

    def progress(self) -> str:
        """"completed", or "in progress: k of n evaluations", from the files."""
        if self.completed:
            return "completed"
        total = self.settings.get("wolves", 0) * self.settings.get("iterations", 0)
        return f"in progress: {len(self.fitness)} of {total or '?'} evaluations"

    @property
    def sessions(self) -> list[dict]:
        """search.json's session records: the first start and every resume."""
        return list(self.manifest.get("sessions") or [])

    @property
    def wall_seconds(self) -> float:
        """Wall time of all sessions together (each from its start to its last recorded end)."""
        return sum(map(session_seconds, self.sessions))

    @property
    def env_steps(self) -> int | None:
        """Total env steps of the evaluations (wolves.csv's env_steps), None if not recorded."""
        steps = self._row_steps()
        return None if steps is None else int(steps.sum())

    def _row_steps(self) -> np.ndarray | None:
        """Each row's env steps (wolves.csv's env_steps, blank as 0); None if not recorded."""
        if "env_steps" not in self.columns:
            return None
        try:
            return np.array([float(r["env_steps"] or 0) for r in self.rows])
        except ValueError:
            return None

    def candidate_fitness(self) -> np.ndarray:
        """Each row's fitness as a candidate for the best wolf: -inf for a failed wolf (no
        finite fitness) and for a pruned TPE wolf (status `pruned`: its fitness so far
        covers only part of its training, so it can never be the best)."""
        pruned = np.array([r.get("status") == PRUNED_STATUS for r in self.rows], dtype=bool)
        ok = np.isfinite(self.fitness) & ~pruned if len(self.rows) else np.isfinite(self.fitness)
        return np.where(ok, self.fitness, -np.inf)

    def _generation_order(self, rows) -> list[int]:
        """`rows` (indices) in (iteration, wolf) order: the order the search generates them."""
        return sorted(rows, key=lambda i: (self.iterations[i], int(self.rows[i]["wolf"])))

    def spending(self, column: str = "fitness") -> tuple[np.ndarray, np.ndarray] | None:
        """(env steps spent, best fitness so far) after each evaluation, the evaluations taken
        in (iteration, wolf) order: the order the search generates them, whichever worker
        finished first. None when wolves.csv does not record env steps (or `column`).
        `column`: another number of every finished wolf instead of the fitness
        (eval_return), counted for wolves of status `ok` with a finite value."""
        steps = self._row_steps()
        if steps is None or (column != "fitness" and column not in self.columns):
            return None
        order = self._generation_order(range(len(self.rows)))
        if column == "fitness":
            values = self.candidate_fitness()
        else:
            values = np.array([cell_number(r.get(column)) if r.get("status") == "ok" else np.nan
                               for r in self.rows], dtype=float)
            values = np.where(np.isfinite(values), values, -np.inf)
        return np.cumsum(steps[order]), np.maximum.accumulate(values[order])

    def best_within(self, env_steps: float) -> tuple[float, int] | None:
        """(best fitness, number of evaluations) of the evaluations, in (iteration, wolf)
        order, that fit in the first `env_steps` env steps; None without recorded env steps."""
        spent = self.spending()
        if spent is None:
            return None
        n = int(np.searchsorted(spent[0], env_steps, side="right"))
        return (float(spent[1][n - 1]) if n else -math.inf), n

    def rows_within(self, env_steps: float | None) -> list[int] | None:
        """The rows of the evaluations, in (iteration, wolf) order, that fit in the first
        `env_steps` env steps (all rows for None); None without recorded env steps."""
        order = self._generation_order(range(len(self.rows)))
        if env_steps is None:
            return order
        steps = self._row_steps()
        if steps is None:
            return None
        return order[:int(np.searchsorted(np.cumsum(steps[order]), env_steps, side="right"))]

    def finished(self, rows, column: str = "fitness") -> tuple[list[int], np.ndarray]:
        """Of `rows` (indices, in their order), those whose wolf finished (status `ok` and
        a finite `column`), and their values of `column`: a TPE wolf the pruner stopped
        trained only part of its episodes, and a failed one has no fitness, so neither
        counts. A value that is not a number is a ResultsError naming the file and wolf."""
        kept, values = [], []
        for i in rows:
            row = self.rows[i]
            try:
                value = float(row[column])
            except (KeyError, TypeError, ValueError):
                raise ResultsError(f"malformed {self.path / 'wolves.csv'}: wolf "
                                   f"{row.get('iteration')}:{row.get('wolf')}: {column} = "
                                   f"{row.get(column)!r}") from None
            if row.get("status") == "ok" and math.isfinite(value):
                kept.append(i)
                values.append(value)
        return kept, np.array(values, dtype=float)

    def pruned(self, rows) -> int:
        """How many of `rows` (indices) are TPE wolves the pruner stopped (status `pruned`)."""
        return sum(self.rows[i].get("status") == PRUNED_STATUS for i in rows)

    def best_index_within(self, env_steps: float, column: str = "fitness") -> int | None:
        """The row of the best wolf among the evaluations, in (iteration, wolf) order, that
        fit in the first `env_steps` env steps (as best_within reads them; the first of
        equals); None if none of them finished, or without recorded env steps. `column`:
        what "best" is, the fitness or another number of every finished wolf (eval_return:
        status `ok` and a finite value, as :meth:`finished` reads them)."""
        rows = self.rows_within(env_steps)
        if rows is None:
            return None
        if column != "fitness":
            kept, values = self.finished(rows, column)
            return kept[int(np.argmax(values))] if kept else None
        fitness = self.candidate_fitness()
        ok = [i for i in rows if np.isfinite(fitness[i])]
        return max(ok, key=lambda i: fitness[i]) if ok else None

    def search_space(self):
        """The search space the search recorded (search.json's settings.space)."""
        from optimizer.space import SearchSpace

        space = self.settings.get("space")
        if not space:
            raise ResultsError(f"malformed {self.path / 'search.json'}: no settings.space")
        try:
            return SearchSpace.from_dict(space, source=str(self.path / "search.json"))
        except ValueError as exc:
            raise ResultsError(str(exc)) from None

    def dim_values(self, rows, space=None) -> np.ndarray:
        """(len(rows), dims): each row's hyperparameters as searched, one column per
        dimension of the space (an int-pair as two), in the space's dimension order."""
        space = space or self.search_space()
        out = np.empty((len(rows), space.dims))
        for j, i in enumerate(rows):
            row, values = self.rows[i], []
            try:
                for p in space.params:
                    text = row[p.name]
                    parts = [int(v) for v in text.split(",")] if p.width == 2 else [float(text)]
                    if len(parts) != p.width:
                        raise ValueError(f"{p.name} = {text!r}")
                    values += parts
            except (KeyError, ValueError, TypeError, AttributeError) as exc:
                raise ResultsError(f"malformed {self.path / 'wolves.csv'}: wolf "
                                   f"{row.get('iteration')}:{row.get('wolf')}: {exc}") from None
            out[j] = values
        return out

    def best_index(self) -> int | None:
        """The row of the best finished wolf, as the search driver picks it: the highest
        finite fitness of a wolf not pruned, the first in (iteration, wolf) order; None
        before any finished."""
        ok = np.flatnonzero(np.isfinite(self.candidate_fitness()))
        if not ok.size:
            return None
        return int(max(self._generation_order(ok), key=lambda i: self.fitness[i]))  # first of equals

    def best_per_iteration(self) -> np.ndarray:
        """Best fitness found so far after each iteration."""
        its = np.unique(self.iterations)
        fitness = self.candidate_fitness()
        return np.array([np.max(fitness[self.iterations <= i]) for i in its])

    def best_config(self) -> dict | None:
        path = self.path / "best.toml"
        if not path.is_file():
            return None
        try:
            with open(path, "rb") as fh:
                return tomllib.load(fh)
        except tomllib.TOMLDecodeError as exc:
            raise ResultsError(f"malformed {path}: {exc}") from None

    def best_wolf_config(self) -> dict | None:
        """The best wolf's config at its own decoded episode count and episode length: what
        its searched preset (config.SEARCHED_PRESETS) trains. For an uncapped search that is
        best.toml, exactly as the wolf trained; a capped search trained it shorter. None
        before any wolf has finished or without a best.toml."""
        k, cfg = self.best_index(), self.best_config()
        if k is None or cfg is None:
            return None
        row = self.rows[k]
        try:
            return {**cfg, "episodes": int(row["episodes"]), "time_steps": int(row["time_steps"])}
        except (KeyError, ValueError, TypeError) as exc:
            raise ResultsError(f"malformed {self.path / 'wolves.csv'}: {exc}") from None


def config_differences(run_dir, expected: dict) -> list[str]:
    """The keys where run_dir/config.toml, the config the run trained, differs from
    `expected`, both checked and filled with defaults by config.validate; [] if equal."""
    path = Path(run_dir) / "config.toml"
    try:
        with open(path, "rb") as fh:
            trained = validate(tomllib.load(fh), str(path))
        wanted = validate(dict(expected))
    except (OSError, tomllib.TOMLDecodeError, ConfigError) as exc:
        raise ResultsError(f"cannot read the config of {run_dir}: {exc}") from None
    return [k for k in wanted if trained.get(k) != wanted[k]]


def load_search(root, env_id: str, name: str) -> SearchLog | None:
    """The search under root/search/<env>/<name>/; None if it does not exist."""
    path = Path(root) / "search" / env_id / name
    if not path.is_dir():
        return None
    return read_search_dir(path, env_id, name)


def read_search_dir(path, env_id: str | None = None, name: str | None = None) -> SearchLog:
    """The search in the folder `path` (wherever it lies); its env from search.json when
    `env_id` is None, its name the folder's when `name` is."""
    path = Path(path)
    wolves = path / "wolves.csv"
    if not wolves.is_file():
        raise ResultsError(f"missing results file: {wolves}")
    try:
        with open(wolves, newline="") as fh:
            reader = csv.DictReader(fh)
            rows = list(reader)
            columns = tuple(reader.fieldnames or ())
        iterations = np.array([int(r["iteration"]) for r in rows])
        fitness = np.array([float(r["fitness"]) for r in rows])
    except (ValueError, KeyError, TypeError, csv.Error) as exc:
        raise ResultsError(f"malformed {wolves}: {exc}") from None
    manifest_path = path / "search.json"
    try:
        manifest = json.loads(manifest_path.read_text()) if manifest_path.is_file() else {}
    except json.JSONDecodeError as exc:
        raise ResultsError(f"malformed {manifest_path}: {exc}") from None
    if not rows and manifest.get("status") in (None, "completed"):  # a running one may have none yet
        raise ResultsError(f"malformed {wolves}: no evaluations")
    env_id = env_id or (manifest.get("settings") or {}).get("env_id") or "?"
    return SearchLog(env_id, name or path.name, path, manifest, iterations, fitness, rows, columns)
