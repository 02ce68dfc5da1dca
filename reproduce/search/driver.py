"""`python -m reproduce search`: a GWO (random, or TPE) hyperparameter search into a search directory.

This module's one job is driving a search: with the settings of
``reproduce.search.settings`` (the options, checked against a resumed search's own) and
the budget of ``reproduce.search.budget``, it asks the optimizer (``optimizer.gwo``,
``optimizer.random_search``; for ``--method tpe`` ``optimizer.tpe``, a batch of Optuna trials,
with the median pruner's thresholds from earlier batches that each wolf applies to its own
reports) for a pack of positions, decodes them (``optimizer.space``), has a
backend (``reproduce.search.backends``) evaluate each wolf with ``reproduce.search.wolf.evaluate_wolf``
on the search's engine (``--engine graph|gym``, resolved per env as for ``reproduce
train``) and records everything in SEARCH_DIR (its schema and readers:
``reproduce.search.searchdir``):

* ``wolves.csv``  -- one row per evaluation, appended (and fsynced) as each finishes:
  iteration, wolf, seed, every decoded hyperparameter (layer pairs as "64,128"), the
  budget used (episodes_used, time_steps_used, env_steps), fitness, status, wall_s;
* ``state.json``  -- the optimizer's state (RNG included), written atomically at the
  start and after every completed iteration;
* ``best.toml``   -- the best wolf so far as a config for ``reproduce train --config``;
* ``search.json`` -- the manifest: settings (the engine included), the budget stated
  plainly, progress and one entry per session (start or resume).

``--budget-env-steps N`` ends the search before the first iteration whose predecessors
spent N env steps (``reproduce.search.budget.budget_reached``); ``--set KEY=VALUE`` fixes
config keys of the base config (``reproduce.search.settings.apply_sets``), stored with it in
search.json.

``--resume`` rebuilds the optimizer from state.json and reuses every row of
wolves.csv, so a search killed at any moment redoes only the evaluations it had not
finished, and ends with the same rows, fitness values and best.toml as an
uninterrupted one. Wolf seeds come from (search seed, iteration, wolf), so results do
not depend on the backend, the worker count, the order evaluations finish in, or the
worker processes being recycled (every :data:`WORKER_MAX_TASKS` wolves, to bound the
memory each GraphEngine's compiled program leaves behind in its process).

Test hook: ``REPRODUCE_SEARCH_FAULTS="ITER:WOLF=KIND,..."`` (KIND one of raise, nan,
die, die-once) injects faults into those wolves; see ``reproduce.search.wolf``.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import sys
import time
from pathlib import Path

import numpy as np

from reproduce.config import ConfigError, to_toml
from reproduce.run.lock import WriterLock
from reproduce.run.manifest import (
    REPO_ROOT,
    base_manifest,
    command_line,
    git_info,
    machine,
    now,
    write_json_atomic,
    write_text_atomic,
)
from reproduce.search.backends import make_backend, ray_working_dir_excludes
from reproduce.search.budget import budget, budget_reached, budget_spent, exploration_factor, search_done
from reproduce.search.eta.cost import SearchEta, fmt_duration, lpt_order
from reproduce.search.schema import METHOD_LABELS, setting
from reproduce.search.searchdir import (
    BEST_TOML,
    CPU_COLUMN,
    INVALID_CONFIG_STATUS,
    KILLED_STATUS,
    OPTIMIZERS,
    PRUNED_STATUS,
    SEARCH_JSON,
    STATE_JSON,
    TRAINING_COLUMNS,
    WOLVES_CSV,
    best_row,
    check_rows,
    drop_identical_duplicates,
    drop_unfinished_line,
    fmt_cpu,
    fmt_returns,
    fmt_value,
    is_failed,
    load_optimizer,
    optimizer_class,
    read_rows,
    row_line,
    wolf_columns,
)
from reproduce.search.settings import apply_sets, resolve_settings, wolf_task
from reproduce.search.wolf import (
    FAULTS,
    FITNESS_SEED,
    FITNESS_TIME_STEPS,
    THREAD_ENV,
    UNEVALUATED,
    WORST_FITNESS,
    base_config,
    env_dims,
    evaluate_wolf,
    wolf_config,
    wolf_seed,
)

FAULTS_VAR = "REPRODUCE_SEARCH_FAULTS"

#: Wolves a worker process trains before it is replaced by a fresh one: TensorFlow keeps
#: each GraphEngine's compiled program (about 45 MB measured) in its process until it exits.
WORKER_MAX_TASKS = 25


def parse_faults(text: str | None, out: Path) -> dict:
    """{(iteration, wolf): fault} from the test hook's ``ITER:WOLF=KIND,...``."""
    faults: dict = {}
    for item in (text or "").replace(" ", "").split(","):
        if not item:
            continue
        try:
            where, kind = item.split("=")
            it, w = (int(v) for v in where.split(":"))
        except ValueError:
            raise ConfigError(f"{FAULTS_VAR}: {item!r} must look like ITER:WOLF=KIND") from None
        if kind not in FAULTS:
            raise ConfigError(f"{FAULTS_VAR}: unknown fault {kind!r}; one of {', '.join(FAULTS)}")
        if kind == "die-once":
            kind = f"die-once:{(out / f'.fault-died-{it}-{w}').resolve()}"
        faults[(it, w)] = kind
    return faults


class _Progress:
    """tqdm bar on a terminal, one line per finished evaluation otherwise, or nothing.
    Under --budget-env-steps the evaluations' total is the expected one, marked "~"."""

    def __init__(self, total: int, done: int, quiet: bool, approx: bool = False) -> None:
        self.quiet, self.total, self.bar = quiet, total, None
        self.mark = "~" if approx else ""
        if not quiet and sys.stderr.isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=done, desc="search", unit="wolf",
                            file=sys.stderr, dynamic_ncols=True,
                            bar_format="{desc}: {n_fmt}/" + self.mark + "{total_fmt} wolves |{bar}| "
                                       "[{elapsed}{postfix}]")

    def update(self, iteration: int, iterations: int, done: int, row: dict, best: float,
               eta: float, utilisation: float, total: int | None = None) -> None:
        best_s = f"{best:.3f}" if math.isfinite(best) else "none"
        util_s = f"{utilisation:.0%}" if math.isfinite(utilisation) else "?"
        if total is not None:
            self.total = total
        if self.bar is not None:
            self.bar.total = self.total
            self.bar.update(1)
            self.bar.set_postfix_str(f"iteration {iteration + 1}/{iterations}, best {best_s}, "
                                     f"workers busy {util_s}, ETA {fmt_duration(eta)}")
        elif not self.quiet:
            fit = row["fitness"]
            print(f"search: iteration {iteration + 1}/{iterations}, {done}/{self.mark}{self.total} "
                  f"evaluations, wolf {row['wolf']} fitness {fit:.3f} ({row['status']}, "
                  f"{row['wall_s']:.1f} s), best {best_s}, workers busy {util_s}, "
                  f"ETA {fmt_duration(eta)}",
                  file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


# ------------------------------------------------------------------ the command


def _prepare(out: Path, resume: bool) -> dict | None:
    """Check SEARCH_DIR; return the stored manifest when resuming one, else None."""
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out} exists and is not a directory")
    if not out.exists() or not any(out.iterdir()):
        return None
    if not resume:
        raise ConfigError(f"search directory {out} is not empty; pass --resume to continue the "
                          "search in it, or choose another --out")
    for name in (SEARCH_JSON, STATE_JSON, WOLVES_CSV):
        if not (out / name).is_file():
            raise ConfigError(f"{out} is not a resumable search directory: it has no {name}")
    try:
        manifest = json.loads((out / SEARCH_JSON).read_text())
        manifest["settings"]["space"], manifest["base_config"]["values"]
    except (json.JSONDecodeError, KeyError, TypeError):
        raise ConfigError(f"{out / SEARCH_JSON} is not a search manifest; cannot resume") from None
    method = manifest["settings"].get("method")
    for name in optimizer_class(method).FILES:
        if not (out / name).is_file():
            raise ConfigError(f"{out} is not a resumable {METHOD_LABELS.get(method, method)} search directory: "
                              f"it has no {name}")
    return manifest


def search_backend(name: str, workers: int | None, address: str | None = None, excluded=(),
                   extra_env: dict | None = None):
    """The backend a search evaluates its wolves on: `name` ("local" or "ray") with the
    worker environment (one thread each, THREAD_ENV, plus `extra_env`), the worker
    initialiser and recycling every WORKER_MAX_TASKS wolves; `excluded`: paths kept out of
    Ray's working_dir."""
    worker_env = {**THREAD_ENV, **(extra_env or {})}
    if not address:
        paths = [str(REPO_ROOT)] + os.environ.get("PYTHONPATH", "").split(os.pathsep)
        worker_env["PYTHONPATH"] = os.pathsep.join(dict.fromkeys(p for p in paths if p))
    return make_backend(name, workers, address, worker_env,
                        initializer="reproduce.search.wolf:init_worker", working_dir=REPO_ROOT,
                        excludes=ray_working_dir_excludes(REPO_ROOT, list(excluded)),
                        max_tasks_per_worker=WORKER_MAX_TASKS)


def run_search(args, argv) -> int:
    """Run or resume the search described by the parsed arguments; return the exit status."""
    from envs.make import check_env_id

    check_env_id(args.env)
    if args.out is None and not args.estimate:
        raise ConfigError("the following arguments are required: --out SEARCH_DIR")
    out = Path(args.out) if args.out is not None else None  # --estimate needs none
    # one writer per search directory, held until the command ends (--estimate writes none)
    lock = WriterLock(out) if out is not None else None
    try:
        return _run_search(args, argv, out, lock)
    finally:
        if lock is not None:
            lock.release()


def _run_search(args, argv, out: Path | None, lock: WriterLock | None) -> int:
    if out is not None and out.is_dir() and not args.estimate:  # before anything of it is read
        lock.acquire()
    stored = _prepare(out, args.resume) if out is not None else None
    settings, space = resolve_settings(args, stored["settings"] if stored else None)
    env_id = settings["env_id"]
    if stored is None:
        base, base_source = base_config(env_id)
        base, base_source = apply_sets(base, base_source, settings["sets"], space)
        if args.resume and not args.quiet:
            print(f"note: nothing to resume in {out}; starting a new search", file=sys.stderr)
    else:  # the base the search started with, even if the preset changed since
        base, base_source = stored["base_config"]["values"], stored["base_config"]["source"]
    caps = (settings["max_episodes"], settings["max_time_steps"])
    try:  # the space and base config must make valid configs (e.g. no missing keys)
        dims = env_dims(env_id, space, base, caps)  # EnvError -> exit 2
    except ConfigError as exc:
        raise ConfigError(f"the search space and the base config ({base_source or 'none'}) do "
                          f"not make a valid config: {exc}") from None
    faults = parse_faults(os.environ.get(FAULTS_VAR), out) if out is not None else {}
    plan = budget(settings, space, base)

    try:
        backend = search_backend(args.backend, args.workers, args.address,
                                 [out] if out is not None else [])
    except ValueError as exc:
        raise ConfigError(str(exc)) from None

    try:
        if args.estimate:
            from reproduce.search.eta.estimate import run_estimate

            return run_estimate(args.estimate, settings, space, base, backend, dims,
                                WORKER_MAX_TASKS, args.quiet)
        return _drive(args, argv, out, stored, settings, space, base, base_source, faults, plan,
                      backend, dims, lock)
    finally:
        backend.close()


def fitness_text(settings: dict) -> str:
    """What the search's fitness is, in words (search.json, best.toml)."""
    k = int(setting(settings, "fitness_seeds"))
    if settings.get("fitness") == "eval":
        text = (f"mean return of {settings['fitness_episodes']} noiseless episodes of "
                f"{FITNESS_TIME_STEPS} steps after the wolf's DDPG training, from start seeds "
                f"{FITNESS_SEED} + k")
    else:
        text = "mean episode return over the wolf's whole DDPG training"
    if k > 1:
        text += (f", averaged over {k} trainings of the wolf (seeds: its wolf seed, then "
                 "SeedSequence([wolf seed, k]) for k >= 1)")
    return text + "; a failed wolf gets -inf"


def _open(out, stored, settings, space, base, base_source, plan, argv, lock):
    """(manifest, optimizer, rows, cut) of a new search (its files created) or of the
    stored one being resumed (checked against its optimizer state); a new search's
    directory is created and locked first, and must still be empty then."""
    columns = wolf_columns(space, settings)
    if stored is not None:
        manifest = stored
        manifest["settings"] = settings  # as stored, with the engine of an older search
        for old in manifest.get("sessions", []):
            if old.get("status") in ("starting", "running"):
                old["status"] = KILLED_STATUS
        opt = load_optimizer(out, settings, space)
        dropped = drop_identical_duplicates(out / WOLVES_CSV)
        if dropped:
            print(f"note: removed {dropped} repeated row(s) from {out / WOLVES_CSV}, each identical "
                  "to the wolf's first row but for its timings (two processes had resumed the "
                  "search at once)", file=sys.stderr)
        rows, cut = read_rows(out / WOLVES_CSV, columns)
        check_rows(rows, opt, space, out / WOLVES_CSV)
        _open_files(opt, out, create=False)
        return manifest, opt, rows, cut
    out.mkdir(parents=True, exist_ok=True)
    lock.acquire()
    if any(out.iterdir()):
        raise ConfigError(f"search directory {out} was filled by another process while this "
                          "search started; choose another --out")
    try:
        opt = OPTIMIZERS[settings["method"]].new(space.lower, space.upper, settings["wolves"],
                                                 settings["iterations"], settings["seed"])
        _open_files(opt, out, create=True)
        manifest = base_manifest(list(argv))
        manifest.update({"kind": "search", "status": "starting", "settings": settings,
                         "base_config": {"source": base_source, "values": base},
                         "budget": plan,
                         "fitness": fitness_text(settings), "sessions": [], "iterations": []})
        write_json_atomic(out / SEARCH_JSON, manifest)
        write_json_atomic(out / STATE_JSON, opt.state_dict())
        with open(out / WOLVES_CSV, "w") as fh:
            fh.write(row_line(columns, {c: c for c in columns}))
            fh.flush()
            os.fsync(fh.fileno())
    except OSError:  # a full disk before the search began: leave the directory empty again,
        for name in (SEARCH_JSON, STATE_JSON, WOLVES_CSV, *OPTIMIZERS[settings["method"]].FILES):  # so that the same
            with contextlib.suppress(OSError):  # command (or --resume) starts it afresh
                (out / name).unlink()
        raise
    return manifest, opt, {}, None


def _open_files(opt, out: Path, create: bool) -> None:
    """Attach the files the optimizer keeps in the search directory (TPE: its Optuna study);
    notes on stderr."""
    try:
        notes = opt.open(out, create=create)
    except ValueError as exc:
        raise ConfigError(f"cannot open the optimizer's files in {out}: {' '.join(str(exc).split())}") from None
    for note in notes:
        print(note, file=sys.stderr)


def peek(opt) -> np.ndarray:
    """The current iteration's positions, without asking a TPE study for new trials (a
    batch not yet asked is estimated from uniform draws): for ETAs."""
    return opt.pending_positions()


def _check_unfinished_iteration(out, opt, space, rows, settings) -> None:
    """Rows of the iteration in progress must be this search's wolves."""
    if search_done(opt, settings, rows):
        return
    if not opt.batch_drawn:  # a batch not yet asked (TPE) has no rows
        if any(it == opt.iteration for it, _ in rows):
            raise ConfigError(f"{out / WOLVES_CSV} has rows of iteration {opt.iteration}, which "
                              f"{STATE_JSON} has not asked yet; cannot resume")
        return
    for w, hp in enumerate(space.decode_population(opt.ask())):
        row = rows.get((opt.iteration, w))
        if row is not None and any(fmt_value(hp[n]) != row[n] for n in space.names):
            raise ConfigError(f"{out / WOLVES_CSV}: the row of iteration {opt.iteration}, "
                              f"wolf {w} is not this search's wolf; cannot resume")


class _Iteration:
    """One iteration's wolves: the reused rows, the config errors, and the tasks to run,
    costliest first (so the last wolves before the barrier are the short ones)."""

    def __init__(self, t, decoded, rows, settings, base, caps, faults, eta,
                 pruning: dict | None = None) -> None:
        self.t, self.settings = t, settings
        self.fitness = np.full(settings["wolves"], np.nan)
        self.invalid: list[dict] = []
        tasks, meta, work = [], [], []
        for w, hp in enumerate(decoded):
            if (t, w) in rows:  # finished before a kill: reused, not redone
                self.fitness[w] = rows[(t, w)]["fitness"]
                continue
            seed = wolf_seed(settings["seed"], t, w)
            row = {"iteration": t, "wolf": w, "seed": seed, **hp}
            try:
                cfg = wolf_config(hp, base, *caps)
            except ConfigError as exc:
                row.update({"episodes_used": 0, "time_steps_used": 0, "env_steps": 0,
                            "fitness": WORST_FITNESS, "status": f"{INVALID_CONFIG_STATUS}: {exc}",
                            "wall_s": 0.0, **UNEVALUATED, **_training_cells(settings, None)})
                self.fitness[w] = WORST_FITNESS
                self.invalid.append(row)
                continue
            tasks.append(wolf_task(settings, cfg, seed, faults.get((t, w)), pruning))
            meta.append(row)
            work.append(eta.work(hp))
        order = lpt_order([eta.cost(x) for x in work])
        self.tasks = [tasks[i] for i in order]
        self.meta = [meta[i] for i in order]
        self.work = [work[i] for i in order]
        self.pending = set(range(len(self.tasks)))
        self.busy_s = 0.0

    def record(self, i, outcome) -> dict:
        """The row of task i from its outcome (a crash becomes a failed row)."""
        row, cfg = self.meta[i], self.tasks[i].config
        if outcome.ok:
            res = outcome.value
        else:
            res = {"status": f"failed: {outcome.error}", "fitness": WORST_FITNESS,
                   "episodes": 0, "env_steps": 0, "wall_s": math.nan, **UNEVALUATED}
        row.update({"episodes_used": res["episodes"], "time_steps_used": cfg["time_steps"],
                    "env_steps": res["env_steps"], "fitness": float(res["fitness"]),
                    "status": res["status"], "wall_s": round(res["wall_s"], 4),
                    "train_return": float(res["train_return"]),
                    "eval_return": float(res["eval_return"]),
                    "eval_env_steps": int(res["eval_env_steps"]),
                    "eval_s": round(res["eval_s"], 4), **_training_cells(self.settings, res)})
        self.fitness[row["wolf"]] = row["fitness"]
        self.pending.discard(i)
        if math.isfinite(res["wall_s"]):
            self.busy_s += res["wall_s"]
        return res


def _training_cells(settings: dict, res: dict | None) -> dict:
    """A row's cells of the columns searches made since --fitness-seeds add
    (searchdir.TRAINING_COLUMNS where K > 1, CPU_COLUMN): from the wolf's result `res`, or
    empty for a wolf with no result (a config error, a worker that died)."""
    if "fitness_seeds" not in settings:
        return {}
    res = res or {}
    cells = {CPU_COLUMN: fmt_cpu(res.get("cpu"))}
    if int(settings["fitness_seeds"]) > 1:
        for key in TRAINING_COLUMNS:
            cells[key] = fmt_returns(res.get(key, []))
    return cells


def _utilisation(t, busy_s, wall_s, workers, evaluations) -> dict:
    return {"iteration": t, "evaluations": evaluations, "wall_s": round(wall_s, 3),
            "busy_worker_s": round(busy_s, 3), "workers": workers,
            "utilisation": round(busy_s / (workers * wall_s), 4) if wall_s > 0 else None}


def _drive(args, argv, out, stored, settings, space, base, base_source, faults, plan,
           backend, dims, lock) -> int:
    """The search loop proper, on a checked SEARCH_DIR and a started backend."""
    quiet = args.quiet
    caps = (settings["max_episodes"], settings["max_time_steps"])
    columns = wolf_columns(space, settings)
    env_id = settings["env_id"]
    manifest, opt, rows, cut = _open(out, stored, settings, space, base, base_source, plan, argv,
                                     lock)
    _check_unfinished_iteration(out, opt, space, rows, settings)
    manifest.setdefault("iterations", [])
    session = {"start_time": now(), "command": command_line(list(argv)), "git": git_info(),
               "machine": machine(), **backend.describe(), "evaluations_run": 0,
               "status": "running"}
    total = settings["wolves"] * settings["iterations"]
    concurrency = min(backend.concurrency, settings["wolves"])
    eta = SearchEta(space, base, caps, *dims, settings["engine"], concurrency, settings["wolves"],
                    WORKER_MAX_TASKS, setting(settings, "fitness_seeds"))
    for row in rows.values():
        eta.add_row(row)

    def update_manifest(status: str) -> None:
        _update_manifest(out, manifest, session, opt, rows, status)

    if cut is not None:
        drop_unfinished_line(out / WOLVES_CSV, cut)
    manifest["sessions"].append(session)
    update_manifest("running")
    pending, later = _outlook(eta, opt, space, settings, rows)
    if not quiet:
        _announce(out, plan, rows, total, eta, opt, settings, concurrency, backend.name, pending, later)

    budgeted = settings.get("budget_env_steps") is not None
    progress = _Progress(len(rows) + len(pending) + later * settings["wolves"] if budgeted else total,
                         len(rows), quiet, approx=budgeted)
    status = "running"
    try:
        with _sigterm_interrupts(), open(out / WOLVES_CSV, "a") as fh:
            while not search_done(opt, settings, rows):
                positions = opt.ask()
                if opt.ASK_CHANGES_STATE:  # the batch's trials now exist: record them first
                    write_json_atomic(out / STATE_JSON, opt.state_dict())
                pruning = opt.pruning()
                it = _Iteration(opt.iteration, space.decode_population(positions), rows,
                                settings, base, caps, faults, eta, pruning)
                for row in it.invalid:
                    _append(fh, columns, row, rows, space.names)
                    eta.record(it.t, 0.0)
                started = time.perf_counter()
                for i, outcome in backend.map_unordered(evaluate_wolf, it.tasks):
                    res = it.record(i, outcome)
                    row = it.meta[i]
                    if res.get("reports"):  # to its trial, before its row is final
                        opt.report(row["wolf"], res["reports"])
                    _append(fh, columns, row, rows, space.names)
                    session["evaluations_run"] += 1
                    eta.add(it.work[i], row["env_steps"], row["wall_s"], res.get("setup_s"), it.t)
                    best = best_row(rows)
                    elapsed = time.perf_counter() - started
                    util = it.busy_s / (concurrency * elapsed) if elapsed > 0 else math.nan
                    pending = [it.work[j] for j in sorted(it.pending)]
                    later = _iterations_left(eta, settings, it.t, pending)
                    progress.update(it.t, settings["iterations"], len(rows), row,
                                    best["fitness"] if best else -math.inf,
                                    eta.remaining(pending, later), util,
                                    len(rows) + len(pending) + later * settings["wolves"])
                if it.tasks:
                    manifest["iterations"].append(_utilisation(
                        it.t, it.busy_s, time.perf_counter() - started, concurrency, len(it.tasks)))
                statuses = [rows[(it.t, w)]["status"] for w in range(opt.wolves)]
                if settings.get("schedule") == "budget":  # GWO's a from the budget spent
                    opt.tell(it.fitness, statuses, a=exploration_factor(opt, settings, rows, it.t))
                else:
                    opt.tell(it.fitness, statuses)
                write_json_atomic(out / STATE_JSON, opt.state_dict())
                _write_best(out, rows, opt, space, base, caps, env_id, settings)
                update_manifest("running")
        status = "completed"
    except KeyboardInterrupt:
        status = "interrupted"
    finally:
        progress.close()
        update_manifest(status if status != "running" else "failed")
    return _finish(status, rows, total, out, env_id, quiet)


def _iterations_left(eta, settings, t: int, pending) -> int:
    """The iterations expected to start after iteration `t`: the rest of --iterations, or
    fewer where --budget-env-steps is expected to stop the search first."""
    left = max(settings["iterations"] - t - 1, 0)
    limit = settings.get("budget_env_steps")
    return left if limit is None else eta.budget_iterations(limit, t, pending, left)[0]


def _outlook(eta, opt, space, settings, rows) -> tuple[list, int]:
    """(work of the current iteration's wolves not yet in `rows`, iterations expected to
    start after it); nothing once the search is done."""
    if search_done(opt, settings, rows):
        return [], 0
    pending = pending_work(eta, opt, space, rows)
    return pending, _iterations_left(eta, settings, opt.iteration, pending)


def pending_work(eta, opt, space, rows) -> list:
    """The planned work (eta.work) of the current iteration's wolves not yet in `rows`."""
    return [eta.work(hp) for w, hp in enumerate(space.decode_population(peek(opt)))
            if (opt.iteration, w) not in rows]


def _announce(out, plan, rows, total, eta, opt, settings, concurrency, backend_name,
              pending, later) -> None:
    """The budget line and the first ETA (for the current iteration's `pending` wolves and
    the `later` iterations, from _outlook), on stderr."""
    seconds = eta.remaining(pending, later, fresh=True)
    by_budget = ""
    if settings.get("budget_env_steps") is not None and later < settings["iterations"] - opt.iteration - 1:
        by_budget = (f" (the budget is expected to stop it after {opt.iteration + later + 1} "
                     f"of the {settings['iterations']} iterations)")
    print(f"search budget: {plan['text']}", file=sys.stderr)
    if rows:
        print(f"resuming: {len(rows)} of {total} evaluations are already in "
              f"{out / WOLVES_CSV}", file=sys.stderr)
    print(f"ETA: about {fmt_duration(seconds)} for {len(pending) + later * settings['wolves']} "
          f"evaluation(s){by_budget} with "
          f"{concurrency} {backend_name} worker(s) and the {settings['engine']} engine, from "
          f"{eta.describe()}", file=sys.stderr, flush=True)


def _finish(status, rows, total, out, env_id, quiet) -> int:
    """The closing message and the exit status."""
    if status == "interrupted":
        print(f"interrupted: {len(rows)} of {total} evaluations are in {out / WOLVES_CSV}; "
              f"continue with the same command and --resume", file=sys.stderr)
        return 130
    best = best_row(rows)
    if best is None:
        print(f"error: every evaluation failed; see {out / WOLVES_CSV}", file=sys.stderr)
        return 1
    if not quiet:
        failed = sum(1 for r in rows.values() if is_failed(r))
        pruned = sum(1 for r in rows.values() if r["status"] == PRUNED_STATUS)
        print(f"{env_id}: {len(rows)} evaluations ({failed} failed"
              + (f", {pruned} pruned" if pruned else "") + "), best fitness "
              f"{best['fitness']:.3f} (iteration {best['iteration']}, wolf {best['wolf']}, "
              f"seed {best['seed']}) -> {out / BEST_TOML}")
    return 0


def _update_manifest(out, manifest, session, opt, rows, status: str) -> None:
    """search.json with the progress so far and the session's status, written atomically."""
    best = best_row(rows)
    manifest.update({
        "status": status, "iterations_done": opt.iteration,
        "evaluations_done": len(rows),
        "evaluations_failed": sum(1 for r in rows.values() if is_failed(r)),
        "env_steps_done": sum(r["env_steps"] for r in rows.values()),
        "best": None if best is None else {
            "iteration": best["iteration"], "wolf": best["wolf"], "seed": best["seed"],
            "fitness": best["fitness"], "config": BEST_TOML}})
    settings = manifest["settings"]
    if settings.get("method") == "gwo":  # entry t: the a that moved iteration t's pack on
        manifest["exploration_factors"] = [exploration_factor(opt, settings, rows, t)
                                           for t in range(min(opt.iteration, opt.iterations - 1))]
    if opt.PRUNES:
        manifest["evaluations_pruned"] = sum(1 for r in rows.values()
                                             if r["status"] == PRUNED_STATUS)
    if settings.get("budget_env_steps") is not None:
        manifest["budget_env_steps"] = {
            "limit": settings["budget_env_steps"],
            "spent_before_current_iteration": budget_spent(rows, opt.iteration),
            "reached": budget_reached(settings, rows, opt.iteration)}
    session.update({"status": status, "end_time": now()})
    write_json_atomic(out / SEARCH_JSON, manifest)


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


@contextlib.contextmanager
def _sigterm_interrupts():
    """SIGTERM stops the search as Ctrl-C does (status interrupted, exit 130, resumable)."""
    try:
        previous = signal.signal(signal.SIGTERM, _raise_interrupt)
    except ValueError:  # not the main thread: leave the handler alone
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _append(fh, columns, row, rows, names) -> None:
    """Write one finished evaluation to wolves.csv (flushed, fsynced) and remember it;
    first check that wolves.csv is still the file the search opened (_check_same_file)."""
    _check_same_file(fh)
    fh.write(row_line(columns, row))
    fh.flush()
    os.fsync(fh.fileno())
    stored = dict(row)
    for name in names:  # hyperparameters kept as written, like rows read back on resume
        stored[name] = fmt_value(row[name])
    rows[(row["iteration"], row["wolf"])] = stored


def _check_same_file(fh) -> None:
    """Stop the search if its wolves.csv was replaced or removed while it ran. A `git stash`,
    `git checkout` or an editor's save writes a new file at the path, and the rows appended to
    the old, open one would be lost unseen. The row in hand is not written; a resume trains
    again the wolves that the file at the path lacks."""
    try:
        same = os.path.samestat(os.fstat(fh.fileno()), os.stat(fh.name))
    except FileNotFoundError:
        same = False
    if not same:
        raise ConfigError(f"{fh.name} was replaced or removed while the search ran (git stash or "
                          "checkout?); stopped so that no evaluation is written where it is lost; "
                          "resume with --resume to train again the wolves that file lacks")


def _write_best(out, rows, opt, space, base, caps, env_id, settings) -> None:
    """best.toml: the best finished wolf's config as it trained (atomically replaced)."""
    best = best_row(rows)
    if best is None:
        return
    position = opt.result().history.positions[best["iteration"], best["wolf"]]
    decoded = space.decode(position)
    cfg = wolf_config(decoded, base, *caps)
    header = (f"best wolf of this {settings['method']} search on {env_id}: iteration "
              f"{best['iteration']}, wolf {best['wolf']}, seed {best['seed']}\n"
              f"fitness {best['fitness']!r} = {fitness_text(settings)}\n"
              f"decoded episodes {decoded.get('episodes')}, time_steps "
              f"{decoded.get('time_steps')}; search caps --max-episodes {caps[0]}, "
              f"--max-time-steps {caps[1]} (the values below are the ones it trained with)\n"
              f"reproduce: python -m reproduce train --env {env_id} --engine "
              f"{setting(settings, 'engine')} --config {BEST_TOML} --seed {best['seed']} "
              "--out RUN_DIR")
    write_text_atomic(out / BEST_TOML, to_toml(cfg, header=header))
