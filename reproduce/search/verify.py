"""`reproduce verify SEARCH_DIR --wolf ITERATION:WOLF|random`: re-check a stored search by
re-training one of its wolves, with the seed, config and engine that search recorded, and
comparing its fitness (and env steps) with its row of wolves.csv: exactly where the session
that trained the wolf recorded this CPU type, else within float32 rounding (FLOAT32_RTOL),
which a short wolf meets on another CPU and a long one does not (the rounding differences
grow through training). `random` draws among the wolves made on this CPU type where the
search recorded any, since only those can be re-trained identically here."""

from __future__ import annotations

import json
import random
from pathlib import Path

from reproduce.config import ConfigError
from reproduce.run.manifest import cpu, describe_cpu
from reproduce.run.verify import FLOAT32_RTOL, cpu_context, relative_difference
from reproduce.search.searchdir import PRUNED_STATUS, unfinished_sessions, was_trained


def wolf_cpus(manifest: dict, rows: dict) -> dict:
    """{(iteration, wolf): the CPU record of the session that trained it, or None}.

    wolves.csv is append-only and each session record counts the evaluations it ran
    (`evaluations_run`), so its rows fall to the sessions in order. A config error's row
    is not an evaluation; it belongs to the session that asked its iteration, the one
    current when the row is met. None where a session recorded no CPU (those before the
    record) or ran on Ray (its record is the driver's CPU, not the workers').
    A session's count lags its rows while it runs (it writes the count at each completed
    iteration), and stays short if it is killed hard (a resumed search keeps the rows of
    the killed session's unfinished iteration). So the one session whose record is not
    final (`running`, or marked killed by the session that resumed it) owns the rows beyond
    the counts. Where the counts still miss rows (two such sessions), no wolf's CPU is
    known, unless every session recorded the same CPU on the local backend."""
    sessions = manifest.get("sessions") or []
    counts = [int(s.get("evaluations_run", 0)) for s in sessions]
    evaluated = {k for k, r in rows.items() if was_trained(r)}
    unfinished = unfinished_sessions(sessions)
    if len(unfinished) == 1 and sum(counts) < len(evaluated):
        counts[unfinished[0]] += len(evaluated) - sum(counts)
    made = [(s.get("machine") or {}).get("cpu") if s.get("backend") == "local" else None
            for s in sessions]
    if sum(counts) != len(evaluated):
        same = made[0] if made and made[0] is not None and made.count(made[0]) == len(made) else None
        return dict.fromkeys(rows, same)
    out, k, left = {}, -1, 0
    for key in rows:
        while left == 0 and k + 1 < len(sessions):
            k += 1
            left = counts[k]
        out[key] = made[k] if k >= 0 else None
        if key in evaluated:
            left -= 1
    return out


def _pick(rows: dict, which: str, path: Path, made: dict, here: dict) -> tuple[tuple[int, int], str]:
    """(the wolf to re-train, how it was drawn: '' unless `random`)."""
    if which == "random":
        keys = sorted(k for k, r in rows.items() if r["status"] == "ok")
        if not keys:
            raise ConfigError(f"{path} has no successful evaluation to verify")
        local = [k for k in keys if made.get(k) == here]
        if local:
            return random.SystemRandom().choice(local), (
                f"drawn from the {len(local):,} of {len(keys):,} evaluated wolves trained on this "
                f"CPU type, {describe_cpu(here)}")
        return random.SystemRandom().choice(keys), (
            f"drawn from all {len(keys):,} evaluated wolves: the search recorded none trained on "
            f"this CPU type, {describe_cpu(here)}")
    try:
        it, w = (int(v) for v in which.split(":"))
    except ValueError:
        raise ConfigError(f"--wolf must be ITERATION:WOLF (e.g. 3:7) or random, got {which!r}") from None
    if (it, w) not in rows:
        raise ConfigError(f"{path} has no row for iteration {it}, wolf {w}")
    return (it, w), ""


def verify_wolf(search_dir, which: str = "random", log=None,
                exact: bool = False) -> tuple[bool, str]:
    """(True, summary) if the re-trained wolf's fitness and env steps equal its stored row
    (or, where the session that trained it did not record this CPU type and without `exact`,
    its fitness is within FLOAT32_RTOL), else (False, the difference); a drawn wolf's summary
    says what it was drawn from. `log` (a file, e.g. sys.stderr) gets one line naming the
    wolf and its size before the re-training starts: a paper-scale wolf takes minutes."""
    from optimizer.space import SearchSpace
    from reproduce.search.schema import setting
    from reproduce.search.searchdir import (
        CPU_COLUMN,
        SEARCH_JSON,
        WOLVES_CSV,
        parse_cpu,
        parse_value,
        read_rows,
        wolf_columns,
    )
    from reproduce.search.settings import wolf_task
    from reproduce.search.wolf import evaluate_wolf, wolf_config, wolf_seed

    out = Path(search_dir)
    if not (out / SEARCH_JSON).is_file() or not (out / WOLVES_CSV).is_file():
        raise ConfigError(f"{out} is not a search directory: it needs {SEARCH_JSON} and {WOLVES_CSV}")
    try:
        manifest = json.loads((out / SEARCH_JSON).read_text())
        settings, base = manifest["settings"], manifest["base_config"]["values"]
        space = SearchSpace.from_dict(settings["space"], source=str(out / SEARCH_JSON))
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
        raise ConfigError(f"{out / SEARCH_JSON} is not a search manifest ({exc})") from None
    rows, _ = read_rows(out / WOLVES_CSV, wolf_columns(space, settings))
    made, here = wolf_cpus(manifest, rows), cpu()
    for key, row in rows.items():  # a row's own record, where the search wrote one, wins
        made[key] = parse_cpu(row.get(CPU_COLUMN)) or made[key]
    (it, w), drawn = _pick(rows, which, out / WOLVES_CSV, made, here)
    row = rows[(it, w)]
    where = f"iteration {it}, wolf {w} of {out}"
    tail = f"; the wolf was {drawn}" if drawn else ""
    if row["seed"] != wolf_seed(settings["seed"], it, w):
        return False, f"{where}: seed {row['seed']} is not the search's seed for it{tail}"
    cfg = wolf_config({n: parse_value(row[n]) for n in space.names}, base,
                      settings["max_episodes"], settings["max_time_steps"])
    if row["status"] == PRUNED_STATUS:  # a pruned TPE wolf: the episodes it trained before
        cfg["episodes"] = row["episodes_used"]  # it stopped give its fitness so far
    engine = setting(settings, "engine")
    if log is not None:
        how = f" ({drawn})" if drawn else ""
        k = int(setting(settings, "fitness_seeds"))
        print(f"re-training {where}{how}: {f'{k} trainings of ' if k > 1 else ''}"
              f"{row['episodes_used']} episodes, {row['env_steps']:,} env "
              f"steps on the {engine} engine (it took {row['wall_s']:.0f} s in the search) ...",
              file=log, flush=True)
    res = evaluate_wolf(wolf_task(settings, cfg, row["seed"]))
    ok, message = _judge(row, res, where, engine, [made[(it, w)]] if made[(it, w)] else [],
                         here, exact)
    return ok, message + tail


def _judge(row: dict, res: dict, where: str, engine: str, recorded: list, here: dict,
           exact: bool) -> tuple[bool, str]:
    """Compare a re-trained wolf `res` with its stored `row` (its fitness, and where the row
    records them its train_return and eval_return too); `recorded` is [the CPU record of
    its session] or [] where unknown."""
    for key in ("train_return", "eval_return"):  # both numbers of a search since --fitness
        if key in row and relative_difference(repr(row[key]), repr(float(res[key]))) != 0.0:
            row, res = {**row, "fitness": row[key]}, {**res, "fitness": res[key]}
            where = f"{where} ({key})"
            break
    stored, fresh = row["fitness"], float(res["fitness"])
    same_cpu, cpus = cpu_context(recorded, here)
    grown = ("" if same_cpu or exact else "; on another CPU type float32 rounding differences "
             "grow through a long training")
    if res["env_steps"] != row["env_steps"]:
        return False, (f"{where}: env steps stored {row['env_steps']}, re-trained "
                       f"{res['env_steps']}{grown} ({cpus})")
    rel = relative_difference(repr(stored), repr(fresh))  # 0 for equal numbers or two nans
    if rel == 0.0:
        return True, (f"{where} re-trained with seed {row['seed']} on the {engine} engine: "
                      f"fitness {fresh!r} and {res['env_steps']:,} env steps, identical to "
                      f"wolves.csv")
    diff = f"{where}: fitness stored {stored!r}, re-trained {fresh!r} ({res['status']})"
    if same_cpu or exact or rel > FLOAT32_RTOL:
        beyond = "" if same_cpu or exact else (
            f", {rel:.2g} relative, beyond float32 rounding ({FLOAT32_RTOL:g})")
        return False, f"{diff}{beyond}{grown} ({cpus})"
    return True, (f"{where} re-trained with seed {row['seed']} on the {engine} engine: fitness "
                  f"{fresh!r} against {stored!r} stored, within float32 rounding, not identical "
                  f"({rel:.1e} relative, tolerance {FLOAT32_RTOL:g}), and {res['env_steps']:,} "
                  f"env steps, identical: {cpus}; only that CPU type re-trains it identically "
                  f"(--exact demands it)")
