"""The search directory's schema, defined once: its file names, wolves.csv's columns, and
reading what a search has stored (written by reproduce.search.driver, read by it on
resume and by `reproduce verify` and `reproduce status`).

| file | content |
|---|---|
| wolves.csv | one row per wolf (wolf_columns), appended and fsynced as each finishes |
| state.json | the optimizer's state (RNG included), after every completed iteration |
| best.toml | the best wolf so far as a config for `reproduce train --config` |
| search.json | the manifest: settings, the budget, progress, one entry per session |
| optuna.journal | a TPE search's Optuna study (optimizer.tpe) |
"""

from __future__ import annotations

import csv
import io
import json
import math
import sys
from datetime import datetime
from pathlib import Path

from optimizer.gwo import GWO
from optimizer.random_search import RandomSearch
from optimizer.tpe import TPESearch
from reproduce.config import ConfigError

WOLVES_CSV, STATE_JSON, BEST_TOML, SEARCH_JSON = ("wolves.csv", "state.json", "best.toml",
                                                  "search.json")
#: A TPE search's Optuna study (a JournalStorage file, appended and fsynced per write).
#: What an evaluation used and scored, after its hyperparameters, in wolves.csv.
USED_COLUMNS = ("episodes_used", "time_steps_used", "env_steps", "fitness", "status", "wall_s")
#: Both fitnesses of every wolf, whatever the search's --fitness, and what the evaluation
#: cost (its env steps are not counted in env_steps or the budget; its seconds, compile
#: included, are in wall_s): in the wolves.csv of every search made since --fitness.
FITNESS_COLUMNS = ("train_return", "eval_return", "eval_env_steps", "eval_s")
# The status of a row whose wolf was never trained (its config is invalid), followed by the error.
INVALID_CONFIG_STATUS = "failed: ConfigError"
# The status of a TPE wolf that the median pruner stopped (reproduce.search.wolf); its
# fitness is its running mean return when it stopped, and it is never the best wolf.
PRUNED_STATUS = "pruned"
# The status a resumed search gives an earlier session record still marked running: that
# session was killed before it could write its end (and its last evaluation count).
KILLED_STATUS = "stopped without a word (killed?)"


def unfinished_sessions(sessions: list) -> list[int]:
    """The indexes of the session records whose evaluation count may miss rows they wrote:
    one still `running` (its count is as of its last completed iteration) or marked killed
    (its count stopped there for good). Such a session owns the rows beyond the counts."""
    return [k for k, s in enumerate(sessions) if s.get("status") in ("running", KILLED_STATUS)]


def was_trained(row: dict) -> bool:
    """Whether a wolves.csv row is an evaluation (a config error's row gets no training and
    is not counted in a session's `evaluations_run`)."""
    return not row["status"].startswith(INVALID_CONFIG_STATUS)


def is_failed(row: dict) -> bool:
    """Whether a wolves.csv row is a failed evaluation (a pruned TPE wolf is not one)."""
    return row["status"].startswith("failed")


#: Under --fitness-seeds K > 1: each training's train_return and eval_return, in training
#: order, as RETURNS_SEPARATOR-joined floats (train_return and eval_return are their means).
TRAINING_COLUMNS = ("train_returns", "eval_returns")
RETURNS_SEPARATOR = ";"
#: The CPU record (reproduce.run.manifest.cpu, compact JSON) of the worker that trained
#: the wolf; empty where no worker reported one (a config error, a worker that died).
CPU_COLUMN = "cpu"


def wolf_columns(space, settings: dict | None = None) -> list[str]:
    """wolves.csv's header for a search over `space` with `settings`: FITNESS_COLUMNS unless
    the search is from before --fitness (its settings have no fitness_episodes); then, for a
    search made since --fitness-seeds (its settings have fitness_seeds), TRAINING_COLUMNS
    where it is above 1 and CPU_COLUMN."""
    settings = settings or {}
    both = settings.get("fitness_episodes") is not None
    columns = ["iteration", "wolf", "seed", *space.names, *USED_COLUMNS,
               *(FITNESS_COLUMNS if both else ())]
    if "fitness_seeds" in settings:
        if int(settings["fitness_seeds"]) > 1:
            columns += TRAINING_COLUMNS
        columns.append(CPU_COLUMN)
    return columns


def fmt_returns(values) -> str:
    """Each training's return as wolves.csv's TRAINING_COLUMNS store them: reprs joined."""
    return RETURNS_SEPARATOR.join(repr(float(v)) for v in values)


def parse_returns(text: str) -> list[float]:
    """The inverse of fmt_returns; ValueError for a malformed cell."""
    return [float(v) for v in text.split(RETURNS_SEPARATOR)] if text else []


def fmt_cpu(record: dict | None) -> str:
    """A CPU record as wolves.csv's CPU_COLUMN stores it ('' for none)."""
    return json.dumps(record, sort_keys=True, separators=(",", ":")) if record else ""


def parse_cpu(text: str | None) -> dict | None:
    """The inverse of fmt_cpu (None for an empty or malformed cell)."""
    if not text:
        return None
    try:
        record = json.loads(text)
    except json.JSONDecodeError:
        return None
    return record if isinstance(record, dict) else None


def fmt_value(value) -> str:
    """A hyperparameter as wolves.csv stores it: layer pairs "64,128", floats by repr."""
    if isinstance(value, (list, tuple)):
        return ",".join(str(int(v)) for v in value)
    if isinstance(value, float):
        return repr(value)
    return str(value)


def parse_value(text: str):
    """A hyperparameter as wolves.csv writes it ("64,128", "224", "0.001") back to a value: the
    inverse of `fmt_value`, so parse_value(fmt_value(v)) == v for every value of the space."""
    if "," in text:
        return [int(v) for v in text.split(",")]
    try:
        return int(text)
    except ValueError:
        return float(text)


def row_line(columns: list[str], row: dict) -> str:
    """One CSV line of `row` in the order of `columns`."""
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow([fmt_value(row[c]) for c in columns])
    return buf.getvalue()


def read_rows(path: Path, columns: list[str]) -> tuple[dict, int | None]:
    """({(iteration, wolf): row} of wolves.csv, where to cut an unfinished last line or None).

    A line without its newline was being written when the search was killed; it is not
    read (the caller drops it with :func:`drop_unfinished_line` once resuming is safe).
    """
    data = path.read_bytes()
    cut = None
    if data and not data.endswith(b"\n"):
        cut = data.rfind(b"\n") + 1
        data = data[:cut]
    reader = csv.DictReader(io.StringIO(data.decode("utf-8")))
    if reader.fieldnames != columns:
        raise ConfigError(f"{path} does not have this search's columns; cannot resume")
    rows: dict = {}
    for n, raw in enumerate(reader, start=2):
        try:
            row = dict(raw)
            row["iteration"], row["wolf"] = int(raw["iteration"]), int(raw["wolf"])
            row["seed"] = int(raw["seed"])
            row["fitness"] = float(raw["fitness"])
            row["wall_s"] = float(raw["wall_s"])
            for key in ("episodes_used", "time_steps_used", "env_steps", "eval_env_steps"):
                if key in raw:
                    row[key] = int(raw[key])
            for key in ("train_return", "eval_return", "eval_s"):
                if key in raw:
                    row[key] = float(raw[key])
            for key in TRAINING_COLUMNS:
                if key in raw:
                    parse_returns(raw[key])  # kept as written, checked here
        except (TypeError, ValueError):
            raise ConfigError(f"{path} line {n} is malformed; cannot resume") from None
        key = (row["iteration"], row["wolf"])
        if key in rows:
            raise ConfigError(f"{path} has two rows for iteration {key[0]}, wolf {key[1]} (two "
                              "processes resumed it at once?); `reproduce search ... --resume` "
                              "removes copies that are identical")
        rows[key] = row
    return rows, cut


#: The columns two runs of one wolf may differ in (its seconds), even on one machine.
TIMING_COLUMNS = ("wall_s", "eval_s")


def drop_identical_duplicates(path: Path) -> int:
    """Remove from wolves.csv every later copy of a wolf's row that equals its first copy in
    every column but TIMING_COLUMNS (the footprint of two processes that resumed the same
    search at once: both trained the same wolves, with the same seeds); return how many
    went. The first copies, their order and an unfinished last line are kept byte for byte
    (the file is replaced atomically). Copies that disagree are a ConfigError naming both
    lines: which one is right cannot be told, so nothing is changed."""
    from reproduce.run.manifest import write_text_atomic

    data = path.read_bytes().decode("utf-8")
    lines = data.splitlines(keepends=True)
    if not lines:
        return 0
    header = next(csv.reader([lines[0]]))
    keep, seen, dropped = [lines[0]], {}, 0
    for n, line in enumerate(lines[1:], start=2):
        if not line.endswith("\n"):  # being written when the search was stopped: read_rows' case
            keep.append(line)
            continue
        fields = next(csv.reader([line]), [])
        row = dict(zip(header, fields))
        key = (row.get("iteration"), row.get("wolf"))
        if key not in seen:
            seen[key] = (n, row)
            keep.append(line)
            continue
        first_n, first = seen[key]
        if any(first.get(c) != row.get(c) for c in header if c not in TIMING_COLUMNS):
            raise ConfigError(f"{path} has two different rows for iteration {key[0]}, wolf {key[1]} "
                              f"(lines {first_n} and {n}); cannot tell which is right, so nothing "
                              "was changed")
        dropped += 1
    if dropped:
        write_text_atomic(path, "".join(keep))
    return dropped


def drop_unfinished_line(path: Path, cut: int) -> None:
    with open(path, "r+b") as fh:
        fh.truncate(cut)
    print(f"note: dropped the unfinished last line of {path} (written when the search was "
          "stopped); that evaluation is redone", file=sys.stderr)


def best_row(rows: dict):
    """The best finished row: highest finite fitness, the first one in (iteration, wolf) order."""
    best = None
    for key in sorted(rows):
        row = rows[key]
        if row["status"] == "ok" and math.isfinite(row["fitness"]):
            if best is None or row["fitness"] > best["fitness"]:
                best = row
    return best




#: Each --method's optimizer. All three have the interface the driver uses (optimizer.box.BoxSearch:
#: new, open, ask, pruning, report, tell, state_dict, from_state).
OPTIMIZERS = {"gwo": GWO, "random": RandomSearch, "tpe": TPESearch}


def optimizer_class(method: str | None):
    """The optimizer class of a stored search's --method; random search's for a method this
    code does not know (its from_state refuses a state of another kind)."""
    return OPTIMIZERS.get(method, RandomSearch)


def load_optimizer(out: Path, settings: dict, space):
    """The optimizer restored from state.json, checked against search.json's settings (without
    the files it keeps beside its state: the driver opens them to continue the search)."""
    cls = optimizer_class(settings["method"])
    try:
        state = json.loads((out / STATE_JSON).read_text())
        opt = cls.from_state(state)
    except (json.JSONDecodeError, ValueError) as exc:
        raise ConfigError(f"{out / STATE_JSON}: cannot restore the optimizer ("
                          f"{' '.join(str(exc).split())})") from None
    if (opt.wolves, opt.iterations, opt.seed, opt.dims) != (
            settings["wolves"], settings["iterations"], settings["seed"], space.dims):
        raise ConfigError(f"{out / STATE_JSON} does not belong to the search in search.json")
    return opt


def check_rows(rows: dict, opt, space, path: Path) -> None:
    """Rows of completed iterations must match the optimizer's history; none may be ahead."""
    hist = opt.result().history
    missing = [(it, w) for it in range(opt.iteration) for w in range(opt.wolves)
               if (it, w) not in rows]
    if missing:
        raise ConfigError(f"{path} lacks the row of iteration {missing[0][0]}, wolf "
                          f"{missing[0][1]}, which {STATE_JSON} counts as done; cannot resume")
    for (it, w), row in rows.items():
        if it > opt.iteration or w >= opt.wolves:
            raise ConfigError(f"{path} has a row for iteration {it}, wolf {w}, beyond the "
                              f"optimizer state (iteration {opt.iteration}); cannot resume")
        if it < opt.iteration:
            same = (row["fitness"] == hist.fitness[it, w]
                    or (math.isnan(row["fitness"]) and math.isnan(hist.fitness[it, w])))
            decoded = space.decode(hist.positions[it, w])
            if not same or any(fmt_value(decoded[n]) != row[n] for n in space.names):
                raise ConfigError(f"{path} and {STATE_JSON} disagree about iteration {it}, wolf "
                                  f"{w}; cannot resume")


def session_seconds(session: dict) -> float:
    """One search session's wall time from its start_time and end_time; 0 if either is
    missing or malformed (a session killed before it recorded an end)."""
    try:
        start = datetime.fromisoformat(session["start_time"])
        end = datetime.fromisoformat(session["end_time"])
    except (KeyError, TypeError, ValueError):
        return 0.0
    return max((end - start).total_seconds(), 0.0)


def completed_search(root: Path, env_id: str, name: str) -> bool:
    """The search results/search/<env_id>/<name> under `root` has a search.json that says
    `completed` (a missing or unreadable one: not completed)."""
    try:
        manifest = json.loads((root / "search" / env_id / name / "search.json").read_text())
    except (OSError, json.JSONDecodeError):
        return False
    return manifest.get("status") == "completed"
