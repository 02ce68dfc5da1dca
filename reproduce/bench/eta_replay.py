"""How good a search's ETA was: replay it at earlier iterations of a stored search and set
it beside the wall time those iterations then took.

    python -m reproduce.bench.eta_replay SEARCH_DIR [--every 5] [--horizon 10] [--workers N]

At each start iteration k (every `--every` iterations), the ETA of the next `--horizon`
iterations is computed as the search would have computed it after iteration k - 1, from
the wolves of iterations 0 .. k - 1 only (reproduce/search/eta/cost.py, `SearchEta`):

* ``from recent``: what the search prints, the mean of the last completed iterations'
  measured wolves (`RECENT_PACKS`), rescheduled on the workers;
* ``from the space``: packs drawn from the space, costed by the model fitted to the same
  wolves (what every ETA used before any iteration completes).

``measured`` is the wall time search.json's ``iterations`` list records for those
iterations. An iteration split across two sessions records only its resumed part, so for
it the table uses its wolves' measured wall times scheduled on the workers instead, and
marks it with ``*``. It reads the search's files and trains nothing.
"""

from __future__ import annotations

import argparse
import sys

from reproduce.config import ConfigError


def replay(search_dir, every: int = 5, horizon: int = 10, workers: int | None = None) -> list[dict]:
    """One dict per start iteration: start, iterations, the two ETAs and the measured wall
    time in seconds, and whether a split iteration's wall was rescheduled."""
    from reproduce.search.driver import WORKER_MAX_TASKS
    from reproduce.search.eta.cost import FUTURE_PACKS, SearchEta, schedule
    from reproduce.search.status import read_search
    from reproduce.search.wolf import env_dims

    manifest, settings, space, base, rows, opt = read_search(search_dir)
    if every < 1 or horizon < 1:
        raise ConfigError("--every and --horizon must be integers >= 1")
    wolves = settings["wolves"]
    sessions = manifest.get("sessions", [])
    workers = workers or (int(sessions[-1].get("workers", 1)) if sessions else 1)
    caps = (settings["max_episodes"], settings["max_time_steps"])
    dims = env_dims(settings["env_id"], space, base, caps)
    recorded = {int(d["iteration"]): d for d in manifest.get("iterations", [])}
    by_iteration: dict[int, list[dict]] = {}
    for (t, _), row in sorted(rows.items()):
        by_iteration.setdefault(t, []).append(row)
    complete = [t for t in range(opt.iteration) if len(by_iteration.get(t, [])) == wolves]

    def measured(t: int) -> tuple[float, bool]:
        entry = recorded.get(t)
        if entry is not None and int(entry["evaluations"]) == wolves:
            return float(entry["wall_s"]), False
        return schedule([[float(r["wall_s"]) for r in by_iteration[t]]], workers).wall_s, True

    out = []
    eta = SearchEta(space, base, caps, *dims, settings["engine"], workers, wolves, WORKER_MAX_TASKS)
    known = 0  # eta holds the wolves of iterations 0 .. known - 1
    for k in range(every, opt.iteration, every):
        ahead = [t for t in range(k, min(k + horizon, opt.iteration)) if t in complete]
        if len(ahead) < min(horizon, opt.iteration - k):
            continue
        for t in range(known, k):
            for row in by_iteration.get(t, []):
                eta.add_row(row)
        known = k
        walls = [measured(t) for t in ahead]
        out.append({"start": k, "iterations": len(ahead),
                    "recent_s": len(ahead) * eta.iteration_s(),
                    "space_s": len(ahead) * eta.future_schedule().wall_s / FUTURE_PACKS,
                    "measured_s": sum(w for w, _ in walls),
                    "rescheduled": any(split for _, split in walls)})
    return out


def _error(eta_s: float, measured_s: float) -> str:
    return f"{100 * (eta_s / measured_s - 1):+.0f}%" if measured_s > 0 else "?"


def table(results: list[dict]) -> str:
    """The replay as a Markdown table, minutes and the ETAs' error against the measured."""
    lines = ["| iterations | ETA from recent (min) | error | ETA from the space (min) | error | measured (min) |",
             "|---|---|---|---|---|---|"]
    for r in results:
        span = f"{r['start']}-{r['start'] + r['iterations'] - 1}"
        lines.append(f"| {span} | {r['recent_s'] / 60:.0f} | {_error(r['recent_s'], r['measured_s'])} | "
                     f"{r['space_s'] / 60:.0f} | {_error(r['space_s'], r['measured_s'])} | "
                     f"{r['measured_s'] / 60:.0f}{' *' if r['rescheduled'] else ''} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m reproduce.bench.eta_replay", description=__doc__.split("\n\n")[0])
    parser.add_argument("search_dir", metavar="SEARCH_DIR")
    parser.add_argument("--every", type=int, default=5, metavar="K", help="a replay every K iterations (default 5)")
    parser.add_argument("--horizon", type=int, default=10, metavar="H", help="iterations ahead (default 10)")
    parser.add_argument("--workers", type=int, default=None, metavar="N",
                        help="workers (default: those of the search's last session)")
    args = parser.parse_args(argv)
    try:
        results = replay(args.search_dir, args.every, args.horizon, args.workers)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if not results:
        print(f"error: {args.search_dir}: no {args.horizon} completed iterations after iteration "
              f"{args.every} to replay", file=sys.stderr)
        return 2
    print(table(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
