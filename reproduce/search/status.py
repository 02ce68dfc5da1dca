"""`reproduce status SEARCH_DIR`: what a stored search has done and what it has left, read
from its files alone, while it runs or after it stopped. It trains and writes nothing.

It prints the search's settings, evaluations done (and failed) out of the total, iterations
done, env steps, the best wolf so far (the driver's rule: highest finite fitness, the first
in (iteration, wolf) order), its sessions (each start and resume, with its wall time,
evaluations and, where it recorded one, its CPU; a running one's are those recorded at its
last completed iteration), a note if the stopped sessions' evaluations do not add up to
wolves.csv's rows, and the ETA of the rest: the cost model of reproduce/search/eta/cost.py
fitted to the finished wolves, the current iteration's unfinished wolves (from
state.json) scheduled costliest first, then the iterations not yet asked at the measured
cost of the last completed ones, as the running search computes it.
"""

from __future__ import annotations

import json
from pathlib import Path

from reproduce.config import ConfigError
from reproduce.run.manifest import widest_simd
from reproduce.search.schema import setting
from reproduce.search.searchdir import session_seconds, unfinished_sessions, was_trained


def read_search(search_dir):
    """(manifest, settings, space, base config values, rows, optimizer) of the search in
    `search_dir`, read from its files; ConfigError naming the problem if it is not one."""
    from optimizer.space import SearchSpace
    from reproduce.search.searchdir import SEARCH_JSON, WOLVES_CSV, load_optimizer, read_rows, wolf_columns

    out = Path(search_dir)
    try:
        manifest = json.loads((out / SEARCH_JSON).read_text())
        settings = dict(manifest["settings"])
        settings.setdefault("engine", "gym")  # searches from before --engine trained with gym
        space = SearchSpace.from_dict(settings["space"], str(out / SEARCH_JSON))
        base = manifest["base_config"]["values"]
    except FileNotFoundError:
        raise ConfigError(f"not a search directory: {out} has no {SEARCH_JSON}") from None
    except (OSError, json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
        raise ConfigError(f"malformed {out / SEARCH_JSON}: {exc}") from None
    try:
        rows, _ = read_rows(out / WOLVES_CSV, wolf_columns(space, settings))
        opt = load_optimizer(out, settings, space)
    except OSError as exc:
        raise ConfigError(f"incomplete search directory {out}: {exc.strerror}: {exc.filename}") from None
    return manifest, settings, space, base, rows, opt


def _cpu(session: dict) -> str:
    """', on MODEL (WIDEST SIMD)' for a session that recorded its CPU (exact re-training of
    its wolves needs that CPU type), else ''."""
    record = (session.get("machine") or {}).get("cpu")
    return f", on {record.get('model')} ({widest_simd(record)})" if record else ""


def _unrecorded_work(sessions: list, rows: dict) -> list[str]:
    """A line when the sessions' evaluations do not add up to wolves.csv's trained rows (a
    wolf whose config is invalid gets a row without a training, and is not counted). Only
    once no session is running: a running one's count is as of its last completed iteration.
    More evaluations than rows means some were trained again after wolves.csv lost them."""
    if not sessions or any(s.get("status") == "running" for s in sessions):
        return []
    trained = sum(1 for r in rows.values() if was_trained(r))
    ran = sum(int(s.get("evaluations_run", 0)) for s in sessions)
    if ran > trained:
        return [f"  note: the sessions ran {ran} evaluations for the {trained} trained rows of "
                f"wolves.csv: {ran - trained} were trained again after they were lost from it"]
    if ran < trained:
        killed = unfinished_sessions(sessions)  # none is running here, so these were killed
        whose = (f"session {killed[0] + 1}'s, killed before it recorded them (its count stops at its "
                 "last completed iteration)" if len(killed) == 1 else "not recorded by any session")
        return [f"  note: the sessions ran {ran} evaluations, but wolves.csv has {trained} trained "
                f"rows: {trained - ran} are {whose}"]
    return []


def search_status(search_dir, workers: int | None = None) -> list[str]:
    """The status lines of the search in `search_dir`; ConfigError if it is not one."""
    from reproduce.search.budget import budget_spent, exploration_factor, search_done
    from reproduce.search.eta.cost import fmt_duration
    from reproduce.search.searchdir import SEARCH_JSON, best_row, is_failed

    out = Path(search_dir)
    manifest, settings, space, base, rows, opt = read_search(out)
    caps = (settings["max_episodes"], settings["max_time_steps"])
    total = settings["wolves"] * settings["iterations"]
    failed = sum(1 for r in rows.values() if is_failed(r))
    pruned = sum(1 for r in rows.values() if r["status"] == "pruned")
    steps = sum(r["env_steps"] for r in rows.values())
    sessions = manifest.get("sessions", [])
    if workers is None:
        workers = int(sessions[-1].get("workers", 1)) if sessions else 1
    cap_text = ", ".join(f"{k} {v}" for k, v in zip(("max episodes", "max time steps"), caps)
                         if v is not None) or "uncapped"
    lines = [f"{out}: {manifest.get('status', '?')} (status in {SEARCH_JSON})",
             f"  {settings['env_id']}, {settings['method']}, {settings['wolves']} wolves x "
             f"{settings['iterations']} iterations, {cap_text}, seed {settings['seed']}, "
             f"{settings['engine']} engine",
             f"  evaluations: {len(rows)} of {total} ({100 * len(rows) / total:.1f}%), {failed} "
             f"failed" + (f", {pruned} pruned" if pruned else "")
             + f"; iterations done: {opt.iteration} of {settings['iterations']}",
             f"  env steps: {steps:,}"]
    limit = settings.get("budget_env_steps")
    if limit is not None:  # --budget-env-steps (searches from before it have none)
        spent = budget_spent(rows, opt.iteration)
        lines.append(f"  env-step budget: {limit:,} (--budget-env-steps); the iterations done "
                     f"spent {spent:,}: " + ("reached, no iteration starts" if spent >= limit
                                             else f"{limit - spent:,} left"))
    if settings.get("method") == "gwo":  # GWO's a (searches from before --schedule: iterations)
        schedule = setting(settings, "schedule")
        k = opt.iteration - 1  # the last evaluated pack: the move after iteration k - 1 made it
        last = (f"iteration {k}'s pack came from a move with a = "
                f"{exploration_factor(opt, settings, rows, k - 1):.3f}"
                if k >= 1 else "no pack has been moved yet")
        lines.append(f"  schedule: {schedule} (a = " + ("2(1 - S/N)" if schedule == "budget" else "2 - 2t/T")
                     + f"); {last}")
    episodes_e = settings.get("fitness_episodes")
    lines.append(f"  fitness: {setting(settings, 'fitness')} (" + (
        "the mean return of the wolf's training" if setting(settings, "fitness") == "train"
        else f"the mean return of {episodes_e} noiseless evaluation episodes") + "); " + (
        "searches from before --fitness record no evaluation" if episodes_e is None else
        f"wolves.csv records train_return and eval_return ({episodes_e} episodes) of every wolf"))
    if int(setting(settings, "fitness_seeds")) > 1:
        lines.append(f"  trainings per wolf: {settings['fitness_seeds']} (--fitness-seeds); its "
                     "numbers are their means, env steps their sum")
    if settings.get("sets"):
        lines.append("  fixed: " + " ".join(f"--set {t}" for t in settings["sets"]))
    done = search_done(opt, settings, rows)
    best = best_row(rows)
    lines.append(f"  best{'' if done else ' so far'}: " + (
        f"fitness {best['fitness']:.3f} (iteration {best['iteration']}, wolf {best['wolf']}, "
        f"seed {best['seed']})" if best else "no finished wolf yet"))
    lines.append(f"  sessions: {len(sessions)}, {fmt_duration(sum(map(session_seconds, sessions)))} "
                 "of wall time in all")
    for n, session in enumerate(sessions, start=1):  # the first start, then every resume
        started = str(session.get("start_time", "?"))[:19].replace("T", " ")
        lines.append(f"    {n}. {'started' if n == 1 else 'resumed'} {started} UTC, "
                     f"{fmt_duration(session_seconds(session))}, {session.get('evaluations_run', '?')} "
                     f"evaluation(s), {session.get('status', '?')}"
                     + (" (as of its last completed iteration)" if session.get("status") == "running" else "")
                     + _cpu(session))
    lines.extend(_unrecorded_work(sessions, rows))
    if done:
        return lines
    seconds, evaluations, stop, model = _eta(settings, space, base, rows, opt, workers)
    how = ""
    if stop is not None:
        expected, per = stop
        how = (f" (the budget is expected to stop it after {opt.iteration + expected + 1} of the "
               f"{settings['iterations']} iterations, at about {per:,.0f} env steps an iteration)")
    lines.append(f"  ETA: about {fmt_duration(seconds)} for the {evaluations} "
                 f"evaluations left{how} with {workers} worker(s), from {model}")
    return lines


def _eta(settings, space, base, rows, opt, workers: int):
    """(seconds, evaluations left, (iterations expected, env steps an iteration) where the
    budget ends the search before --iterations else None, the cost model's description) of
    a search not done: the cost model fitted to its finished wolves, the current
    iteration's unfinished wolves scheduled costliest first, then the iterations it is
    expected to ask, as the running search computes it."""
    from reproduce.search.driver import WORKER_MAX_TASKS, pending_work
    from reproduce.search.eta.cost import SearchEta
    from reproduce.search.wolf import env_dims

    caps = (settings["max_episodes"], settings["max_time_steps"])
    dims = env_dims(settings["env_id"], space, base, caps)
    eta = SearchEta(space, base, caps, *dims, settings["engine"], workers, settings["wolves"],
                    WORKER_MAX_TASKS, setting(settings, "fitness_seeds"))
    for row in rows.values():
        eta.add_row(row)
    pending = pending_work(eta, opt, space, rows)
    left = settings["iterations"] - opt.iteration - 1
    stop, limit = None, settings.get("budget_env_steps")
    if limit is not None:  # the budget, not --iterations, is expected to end the search
        expected, per = eta.budget_iterations(limit, opt.iteration, pending, left)
        if expected < left:
            stop = (expected, per)
        left = expected
    return (eta.remaining(pending, left, fresh=True), len(pending) + left * settings["wolves"],
            stop, eta.describe())


def seconds_left(search_dir, workers: int = 1) -> float | None:
    """The ETA `reproduce status` prints for the search in `search_dir` with `workers`, in
    seconds; 0.0 for a search that is done, None where none can be given (no finished wolf
    to fit the cost model to). ConfigError if it is not a search directory."""
    from reproduce.search.budget import search_done

    _, settings, space, base, rows, opt = read_search(search_dir)
    if search_done(opt, settings, rows):
        return 0.0
    if not any(r["status"] == "ok" for r in rows.values()):
        return None
    return _eta(settings, space, base, rows, opt, workers)[0]
