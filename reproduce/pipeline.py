"""The stored-results pipeline: every training run and search behind a results tree, run
as `python -m reproduce ...` commands (so each manifest records its own command), then
the tables, figures and comparison. Finished runs are kept, so a stopped pipeline
resumes; `--quick` is the same pipeline on a tiny budget, for a scratch directory.

The paper-scale search (results/search/<env>/gwo-paper, 20 x 100 uncapped, 17-18 hours per
env on the 2-core machine) is not one of its stages: it runs with its own command
(docs/REPRODUCTION.md, "The paper-scale search"). Once it has completed in the tree, the
ddpg-gwo stage trains its best wolf (`ddpg-gwo`), as it trains the small-budget search's
(`ddpg-gwo-small`).

The tuner study (reproduce.studies.tuners.plan, made by reproduce.studies.tuners.commands: 18 searches of
20 M env steps, about 43 hours of search sessions) is not a default stage either: `--stages
tuners` runs its searches (resumable) and `--stages tuner-runs` trains each completed
search's best config on the held-out seeds."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from reproduce.config import (
    SEARCHED_CONFIG,
    SEARCHED_PRESETS,
    SMALL_SEARCHES,
    ConfigError,
    figures_dir,
    to_toml,
    validate,
)
from reproduce.results.tree import ENVS, ResultsError, load_search
from reproduce.run.rundir import completed_wall_s, run_completed
from reproduce.search.schema import search_argv
from reproduce.search.searchdir import completed_search
from reproduce.studies.tuners import commands as tuner_commands
from reproduce.studies.tuners import plan as tuner_plan

STAGES = ("runs", "search", "ddpg-gwo", "tuners", "tuner-runs", "evaluate", "artefacts")
DEFAULT_STAGES = ("runs", "search", "ddpg-gwo", "evaluate", "artefacts")  # not the benchmark

PAPER_PRESETS = ("ddpg", "ddpg-gwo-paper")
# A documented deviation, RobotArm-v0 only: the paper presets with scaled observations
# (env option scale_obs; docs/REPRODUCTION.md, "2DRobot: what blocks learning").
SCALED_PRESETS = ("ddpg-scaled", "ddpg-gwo-paper-scaled")
SCALED_ENVS = ("RobotArm-v0",)


@dataclass(frozen=True)
class Plan:
    seeds: tuple[int, ...]
    episodes: int | None        # None: the preset's own (paper length)
    time_steps: int | None
    wolves: int
    iterations: int
    max_episodes: int | None
    max_time_steps: int | None
    search_seed: int = 0


# Training seeds 0-19 for every stored preset: outcomes are
# all-or-nothing, so a preset's verdict rests on 20 seeds. The searches' budget is what one
# session on the 2-core machine allows: 20 wolves x 10 iterations, each wolf capped at 5
# episodes of at most 200 steps (docs/REPRODUCTION.md).
FULL = Plan(seeds=tuple(range(20)), episodes=None, time_steps=None, wolves=20, iterations=10,
            max_episodes=5, max_time_steps=200)
QUICK = Plan(seeds=(0, 1), episodes=4, time_steps=50, wolves=4, iterations=2, max_episodes=2,
             max_time_steps=40)


def _say(log, line: str) -> None:
    """One line to the log in one write, so that the lines of parallel jobs never interleave."""
    log.write(line + "\n")
    log.flush()


def _python() -> list[str]:
    return [sys.executable, "-m", "reproduce"]


def _run(cmd: list[str], label: str, log) -> float:
    start = time.perf_counter()
    _say(log, f"start  {label}")
    done = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if done.returncode != 0:
        tail = (done.stderr.strip().splitlines() or ["(no output)"])[-1]
        raise ConfigError(f"{label} failed (exit {done.returncode}): {tail}")
    _say(log, f"done   {label} in {wall:.0f} s")
    return wall


def train_jobs(root: Path, plan: Plan, presets, config_for=None,
               envs=ENVS) -> list[tuple[list[str], str, Path]]:
    jobs = []
    for env_id in envs:
        for preset in presets:
            for seed in plan.seeds:
                out = root / "runs" / env_id / preset / f"seed{seed}"
                if run_completed(out):
                    continue
                source = (["--config", str(config_for(env_id))] if config_for
                          else ["--preset", preset])
                cmd = [*_python(), "train", "--env", env_id, *source, "--seed", str(seed),
                       "--out", str(out), "--quiet", "--force"]
                if plan.episodes is not None:
                    cmd += ["--episodes", str(plan.episodes)]
                if plan.time_steps is not None:
                    cmd += ["--time-steps", str(plan.time_steps)]
                jobs.append((cmd, f"train {env_id} {preset} seed {seed}", out))
    return jobs


def run_parallel(jobs, workers: int, log, what: str = "training run(s)") -> None:
    total = len(jobs)
    if not total:
        return
    _say(log, f"{total} {what} to do, {workers} at a time")
    with ThreadPoolExecutor(max_workers=workers) as pool:
        for k, _ in enumerate(pool.map(lambda j: _run(j[0], j[1], log), jobs), 1):
            _say(log, f"       {k}/{total} finished")


def search_jobs(root: Path, plan: Plan, workers: int) -> list[tuple[list[str], str]]:
    jobs = []
    for env_id in ENVS:
        for method in ("gwo", "random"):
            out = root / "search" / env_id / SMALL_SEARCHES[method]
            # gym: below ~2,000 env steps per wolf the graph engine's ~4 s compile costs more
            # than it saves (docs/SEARCH.md)
            cmd = [*_python(), "search", *search_argv(
                {"env_id": env_id, "method": method, "engine": "gym", "wolves": plan.wolves,
                 "iterations": plan.iterations, "seed": plan.search_seed,
                 "max_episodes": plan.max_episodes, "max_time_steps": plan.max_time_steps},
                workers=workers, out=out, resume=True, quiet=True)]
            jobs.append((cmd, f"search {env_id} {method}"))
    return jobs


def ddpg_gwo_config(root: Path, env_id: str, plan: Plan, preset: str = "ddpg-gwo") -> Path:
    """The config of a searched preset (config.SEARCHED_PRESETS) of an env, written beside
    its search: the best wolf at its own decoded episode count and episode length, which for
    the uncapped paper-scale search is exactly what it trained with (the small search capped
    them)."""
    search = root / "search" / env_id / SEARCHED_PRESETS[preset]
    try:
        log = load_search(root, env_id, SEARCHED_PRESETS[preset])
        best = log.best_wolf_config() if log is not None else None
    except ResultsError as exc:
        raise ConfigError(f"cannot read the GWO search in {search}: {exc}") from None
    if best is None:
        raise ConfigError(f"{search} holds no finished best wolf with a best.toml")
    row = log.rows[log.best_index()]
    named = log.manifest.get("best") or {}
    if (str(named.get("iteration")), str(named.get("wolf"))) != (row["iteration"], row["wolf"]):
        raise ConfigError(f"{search / 'search.json'} names best wolf iteration {named.get('iteration')}, "
                          f"wolf {named.get('wolf')}, but the best of wolves.csv is iteration "
                          f"{row['iteration']}, wolf {row['wolf']}")
    if plan.episodes is not None:
        best["episodes"] = plan.episodes
    if plan.time_steps is not None:
        best["time_steps"] = plan.time_steps
    cfg = validate(best, str(search / "best.toml"))
    out = search / SEARCHED_CONFIG
    out.write_text(to_toml(cfg, header=(
        f"{preset} for {env_id}: the best wolf of {search} (iteration {row['iteration']}, "
        f"wolf {row['wolf']}, fitness {row['fitness']})\nat its own decoded episode count and "
        "length; written by `python -m reproduce rerun`")))
    return out


def _evaluated(run_dir: Path) -> bool:
    """The run has an eval.csv of the evaluation protocol (eval.json says so) for its
    current actor weights."""
    from reproduce.results.evals import is_stale

    try:
        meta = json.loads((run_dir / "eval.json").read_text())
    except (OSError, json.JSONDecodeError):
        return False
    return (bool(meta.get("is_protocol")) and (run_dir / "eval.csv").is_file()
            and not is_stale(run_dir, meta))


def eval_jobs(root: Path) -> list[tuple[list[str], str, Path]]:
    """`reproduce evaluate` (the protocol) for every completed run of the tree that lacks it."""
    jobs = []
    runs = root / "runs"
    plan_dirs = {plan.directory for plan in tuner_plan.ROUNDS}
    for out in sorted([*runs.glob("*/*/seed*"), *(d for folder in sorted(plan_dirs)
                                                   for d in runs.glob(f"*/{folder}/*/seed*"))]):
        if run_completed(out) and not _evaluated(out):
            label = f"evaluate {out.relative_to(runs)}"
            jobs.append(([*_python(), "evaluate", str(out), "--force", "--quiet"], label, out))
    return jobs


def run_evaluations(jobs, workers: int, log) -> None:
    if not jobs:
        return
    _say(log, f"{len(jobs)} evaluation(s) to do, {workers} at a time")
    with ThreadPoolExecutor(max_workers=workers) as pool:
        list(pool.map(lambda j: _run(j[0], j[1], log), jobs))


def in_order_makespan(costs, workers: int) -> float:
    """Wall time of jobs handed out in list order, each to the worker that frees up first
    (what run_parallel's thread pool does)."""
    import heapq

    free = [0.0] * max(1, min(int(workers), len(costs) or 1))
    for cost in costs:
        heapq.heappush(free, heapq.heappop(free) + cost)
    return max(free)


def estimate(root, plan: Plan = FULL, workers: int = 2) -> list[dict]:
    """What `rerun` of `plan` would take from an empty tree, from the wall times the tree
    `root` records: per stage, its jobs, how many of them have a recorded time, their summed
    wall time, and the stage's wall time on `workers` (training runs handed out in the
    pipeline's order; the small searches one after the other, as their sessions ran). The
    evaluations and artefacts record no wall time, so they are left out."""
    root = Path(root)

    def runs(presets, envs, by_preset_first=False):
        pairs = ([(e, p) for p in presets for e in envs] if by_preset_first
                 else [(e, p) for e in envs for p in presets])
        return [root / "runs" / e / p / f"seed{s}" for e, p in pairs for s in plan.seeds]

    stages = []
    for name, dirs in (("runs", runs(PAPER_PRESETS, ENVS) + runs(SCALED_PRESETS, SCALED_ENVS)),
                       ("ddpg-gwo", runs(tuple(SEARCHED_PRESETS), ENVS, by_preset_first=True))):
        walls = [w for w in map(completed_wall_s, dirs) if w is not None]
        stages.append({"stage": name, "jobs": len(dirs), "timed": len(walls), "sum_s": sum(walls),
                       "wall_s": in_order_makespan(walls, workers)})
    from reproduce.search.searchdir import session_seconds

    searches = []
    for env_id in ENVS:
        for method in ("gwo", "random"):
            try:
                manifest = json.loads((root / "search" / env_id / SMALL_SEARCHES[method] / "search.json").read_text())
            except (OSError, json.JSONDecodeError):
                continue
            if manifest.get("status") == "completed":
                searches.append(sum(session_seconds(x) for x in manifest.get("sessions", [])))
    stages.insert(1, {"stage": "search", "jobs": 2 * len(ENVS), "timed": len(searches),
                      "sum_s": sum(searches), "wall_s": sum(searches)})
    return stages


def estimate_text(root, plan: Plan = FULL, workers: int = 2, stages=DEFAULT_STAGES,
                  quick: bool = False) -> str:
    """What `reproduce rerun --estimate` prints for `stages`: estimate()'s rows of the
    stages among runs, search and ddpg-gwo (from an empty tree), then, with tuners or
    tuner-runs, what the tuner study has left in `root` (tuner_estimate_lines)."""
    shown = [r for r in estimate(root, plan, workers) if r["stage"] in stages]
    lines = []
    if shown:
        lines.append(f"rerun from an empty tree, from the wall times recorded in {root} ({workers} workers):")
    for r in shown:
        if r["stage"] == "search":
            lines.append(f"  {r['stage']:<9} {r['jobs']:>4} small searches ({r['timed']} timed): "
                         f"{r['wall_s'] / 3600:.2f} h, one after the other, as their sessions ran")
            continue
        lines.append(f"  {r['stage']:<9} {r['jobs']:>4} training runs ({r['timed']} timed): "
                     f"{r['sum_s'] / 3600:.2f} h of run wall time, {r['wall_s'] / 3600:.2f} h on "
                     f"{workers} worker{'s' if workers != 1 else ''}")
    if shown:
        total = sum(r["wall_s"] for r in shown)
        missing = sum(r["jobs"] - r["timed"] for r in shown)
        lines.append(f"  total     {total / 3600:.2f} h, not counting the evaluate and artefacts stages "
                     "(eval.json records no wall time)"
                     + (f"; {missing} job(s) have no recorded time and are left out" if missing else ""))
    if "tuners" in stages or "tuner-runs" in stages:
        lines += tuner_estimate_lines(root, workers, [s for s in ("tuners", "tuner-runs") if s in stages],
                                      tuner_plan.QUICK_ROUNDS if quick else tuner_plan.ROUNDS)
    return "\n".join(lines)


def tuner_estimate_lines(root, workers: int, stages, plans) -> list[str]:
    """What the tuner study's `stages` (tuners, tuner-runs) of the rounds `plans` have left in `root`: each round's
    searches and held-out runs done, then each stage's jobs left and their wall time handed
    out in the pipeline's order to `workers` (reproduce.studies.tuners.eta gives each job's
    cost), and the jobs left untimed."""
    from reproduce.search.eta.cost import fmt_duration
    from reproduce.studies.tuners.eta import study_state

    rounds = study_state(root, plans)
    plural = "s" if workers != 1 else ""
    lines = [f"tuner study in {root}, what is left ({workers} worker{plural}, one search or run each):"]
    for r in rounds:
        lines.append(f"  {r.title}: {r.searches_done} of {r.searches} searches completed, "
                     f"{r.runs_done} of {r.runs} held-out runs trained")
    total = 0.0
    for stage, what in (("tuners", "search(es)"), ("tuner-runs", "held-out run(s)")):
        if stage not in stages:
            continue
        jobs = [j for r in rounds for j in r.jobs if j.stage == stage]
        timed = [j.seconds for j in jobs if j.seconds is not None]
        wall = in_order_makespan(timed, workers)
        total += wall
        untimed = len(jobs) - len(timed)
        lines.append(f"  {stage:<10} {len(jobs):>4} {what} left: {fmt_duration(wall)} on {workers} "
                     f"worker{plural}" + (f"; {untimed} untimed and left out" if untimed else ""))
        for j in jobs if stage == "tuners" else []:
            took = "untimed" if j.seconds is None else f"about {fmt_duration(j.seconds)}"
            lines.append(f"    {j.label}: {took} ({j.basis})")
        if stage == "tuner-runs" and jobs:
            bases = {}
            for j in jobs:
                bases[j.basis] = bases.get(j.basis, 0) + 1
            lines.append("    each timed by " + "; ".join(f"{b} ({n})" for b, n in bases.items()))
    lines.append(f"  total      {fmt_duration(total)}, not counting the evaluate stage "
                 "(eval.json records no wall time)")
    return lines


def tuner_search_jobs(root: Path, plan) -> list[tuple[list[str], str]]:
    """The benchmark's searches not yet completed, each with one worker (the pipeline runs
    `--workers` of them at once: no iteration barrier leaves a core idle)."""
    return [(tuner_commands.search_command(s, plan, root, workers=1), f"search {s.env_id} {s.key}")
            for s in tuner_plan.searches(plan) if not s.stored and not tuner_commands.completed(s, root)]


def tuner_run_jobs(root: Path, plan, log) -> list[tuple[list[str], str, Path]]:
    """Held-out training runs of every completed benchmark search's best config."""
    jobs = []
    for s in [*tuner_plan.searches(plan), *tuner_plan.selections(plan)]:
        if not tuner_commands.completed(s, root):
            _say(log, f"skip   held-out runs of {s.env_id} {s.key}: its search has not completed")
            continue
        tuner_commands.best_at_budget(s, plan, root)
        for seed in plan.held_out_seeds:
            out = s.runs_dir(root) / f"seed{seed}"
            if not run_completed(out):
                jobs.append((tuner_commands.held_out_command(s, seed, root),
                             f"train {s.env_id} {s.runs_key if s.select else s.key} seed {seed}", out))
    return jobs


def rerun(root, quick: bool = False, workers: int | None = None, stages=DEFAULT_STAGES,
          log=sys.stdout) -> float:
    """Run the pipeline into `root`; return its wall time in seconds. It holds `root`'s
    writer lock (reproduce.run.lock) throughout: a second rerun into the same tree is
    refused, while the commands it starts lock their own run and search directories."""
    from reproduce.run.lock import WriterLock

    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    with WriterLock(root):
        return _rerun(root, quick, workers, stages, log)


def _rerun(root: Path, quick: bool, workers: int | None, stages, log) -> float:
    plan = QUICK if quick else FULL
    workers = workers or os.cpu_count() or 1
    started = time.perf_counter()
    _say(log, f"rerun into {root}, stages {','.join(stages)} ({'quick' if quick else 'full'} plan: {plan})")
    if "runs" in stages:
        run_parallel(train_jobs(root, plan, PAPER_PRESETS)
                     + train_jobs(root, plan, SCALED_PRESETS, envs=SCALED_ENVS), workers, log)
    if "search" in stages:
        for cmd, label in search_jobs(root, plan, workers):
            _run(cmd, label, log)
    if "ddpg-gwo" in stages:  # each searched preset's runs, once its search has completed
        jobs = []
        for preset, search in SEARCHED_PRESETS.items():
            envs = [e for e in ENVS if completed_search(root, e, search)]
            for env_id in sorted(set(ENVS) - set(envs)):
                _say(log, f"skip   {preset} on {env_id}: no completed {search} search in {root}")
            configs = {env_id: ddpg_gwo_config(root, env_id, plan, preset) for env_id in envs}
            jobs += train_jobs(root, plan, (preset,), config_for=configs.__getitem__, envs=envs)
        run_parallel(jobs, workers, log)
    if "tuners" in stages or "tuner-runs" in stages:
        rounds = tuner_plan.QUICK_ROUNDS if quick else tuner_plan.ROUNDS
    if "tuners" in stages:
        run_parallel([job for plan in rounds for job in tuner_search_jobs(root, plan)], workers,
                     log, what="search(es)")
    if "tuner-runs" in stages:
        run_parallel([job for plan in rounds for job in tuner_run_jobs(root, plan, log)],
                     workers, log)
    if "evaluate" in stages:  # the protocol's eval.csv of every run, behind the verdicts
        run_evaluations(eval_jobs(root), workers, log)
    if "artefacts" in stages:
        fig_dir = figures_dir(root)  # the repo's figures/ for the stored tree, else root's own
        for command in ("table3", "table4", "compare"):
            _run([*_python(), command, "--results", str(root)], command, log)
        _run([*_python(), "figures", "--results", str(root), "--out", str(fig_dir)], "figures", log)
        _run([*_python(), "tuners", "--results", str(root),
              "--if-stored"], "tuners", log)
        _run([*_python(), "importance", "--results", str(root), "--figures", str(fig_dir),
              "--if-stored"], "importance", log)
        arm = root / "runs" / "RobotArm-v0" / "ddpg-gwo-paper" / f"seed{plan.seeds[0]}"
        with tempfile.TemporaryDirectory() as tmp:  # the GIF's 2 episodes are not the protocol's eval.csv
            _run([*_python(), "evaluate", str(arm), "--episodes", "2", "--gif",
                  str(fig_dir / "robotarm.gif"), "--out", str(Path(tmp) / "eval.csv"),
                  "--force", "--quiet"], "robotarm.gif", log)
        scaled = root / "runs" / "RobotArm-v0" / "ddpg-gwo-paper-scaled" / f"seed{plan.seeds[0]}"
        with tempfile.TemporaryDirectory() as tmp:  # the GIF's 2 episodes are not the protocol's eval.csv
            _run([*_python(), "evaluate", str(scaled), "--episodes", "2", "--gif",
                  str(fig_dir / "robotarm_scaled.gif"), "--out", str(Path(tmp) / "eval.csv"),
                  "--force", "--quiet"], "robotarm_scaled.gif", log)
        # 2DRobot: what blocks learning (runs the stored RobotArm-v0 actors: a few minutes)
        _run([*_python(), "diagnose", "--results", str(root),
              "--workers", str(workers)], "diagnosis_robotarm", log)
    wall = time.perf_counter() - started
    _say(log, f"rerun finished in {wall / 60:.1f} min")
    return wall
