"""The bench's search-mix rows: the aggregate training speed of a search on this machine,
and the ETA of the paper-scale search (20 wolves x 100 iterations, uncapped).

A fixed sample of uncapped wolves (the `--estimate` sample: a Latin hypercube of the
search space, the same for the same count) trains on a local pool of workers twice, side
by side in one run: handed out in sample order, one after another as workers free up
(how searches ran before wolves were scheduled, "arrival order"), and costliest first, as
`reproduce search` does now ("costliest first"). Each row gives the env steps of all the
wolves over the wall time from the first hand-out to the last result, the workers'
utilisation (busy worker-seconds over workers x wall), the mean set-up per wolf (each
order starts with an empty XLA compilation cache, so every wolf compiles), the GFLOP/s
per worker while training, and the paper-scale ETA from the cost model fitted to that run.
"""

from __future__ import annotations

import shutil
import tempfile

SEARCH_MIX_WOLVES = 8
SEARCH_MIX_WORKERS = 2
ORDERS = {"arrival": "arrival order (before)", "lpt": "costliest first (now)"}


def search_mix(env_id: str, wolves: int = SEARCH_MIX_WOLVES, workers: int = SEARCH_MIX_WORKERS,
               orders=tuple(ORDERS), log=None, caps: tuple = (None, None)) -> list[dict]:
    """One row per hand-out order for `wolves` sample wolves (uncapped unless `caps`, the
    search's (max_episodes, max_time_steps), say otherwise: for tests) on `workers` workers."""
    from optimizer.space import SearchSpace
    from reproduce.search.driver import WORKER_MAX_TASKS, search_backend
    from reproduce.search.eta.estimate import paper_eta, prepare, train_sample
    from reproduce.search.schema import DEFAULTS
    from reproduce.search.wolf import base_config, env_dims

    space = SearchSpace.load()
    base = base_config(env_id)[0]
    dims = env_dims(env_id, space, base, caps)
    settings = {**DEFAULTS, "env_id": env_id, "engine": "graph", "max_episodes": caps[0],
                "max_time_steps": caps[1]}
    rows = []
    for order in orders:
        eta, tasks, works = prepare(wolves, settings, space, base, dims, workers, WORKER_MAX_TASKS)
        cold = tempfile.mkdtemp(prefix="searchmix-xla-")  # each order compiles every wolf
        backend = search_backend("local", workers, extra_env={
            "TF_XLA_FLAGS": f"--tf_xla_persistent_cache_directory={cold}"})
        try:
            if log:
                log(f"search mix: {env_id}, {len(tasks)} uncapped wolves, {ORDERS[order]}")
            done = train_sample(eta, tasks, works, backend, order, log)
        finally:
            backend.close()
            shutil.rmtree(cold, ignore_errors=True)
        seconds, busy = paper_eta(eta, settings)
        train_s = max(done["train_s"], 1e-9)
        rows.append({
            "env_id": env_id, "order": order, "label": ORDERS[order], "wolves": done["wolves"],
            "failed": done["failed"], "workers": workers, "env_steps": done["env_steps"],
            "wall_s": round(done["wall_s"], 2),
            "env_steps_per_s": round(done["env_steps"] / done["wall_s"], 1),
            "utilisation": round(done["busy_s"] / (workers * done["wall_s"]), 4),
            "setup_s_mean": round(sum(done["setup_s"]) / max(len(done["setup_s"]), 1), 2),
            "gflop_s_per_worker": round(done["flop"] / train_s / 1e9, 2),
            "paper_eta_s": round(seconds, 1), "paper_eta_utilisation": round(busy, 4),
            "model": eta.model.describe()})
    return rows


def format_rows(rows: list[dict], numpy_peak: float | None = None) -> str:
    """The search-mix table (Markdown)."""
    from reproduce.search.eta.cost import fmt_duration

    head = ("| env | hand-out | wolves | workers | env steps | wall | env steps/s (all workers) | "
            "workers busy | set-up per wolf | GFLOP/s per worker | ETA, 20 x 100 uncapped |")
    lines = [head, "|" + "---|" * 11]
    for r in rows:
        lines.append(f"| {r['env_id']} | {r['label']} | {r['wolves']} | {r['workers']} | "
                     f"{r['env_steps']:,} | {r['wall_s']:.0f} s | {r['env_steps_per_s']:,.0f} | "
                     f"{r['utilisation']:.0%} | {r['setup_s_mean']:.1f} s | "
                     f"{r['gflop_s_per_worker']:.1f} | {fmt_duration(r['paper_eta_s'])} |")
    if numpy_peak:
        lines.append("")
        lines.append(f"NumPy float32 matmul peak in the same run: {numpy_peak:.1f} GFLOP/s.")
    return "\n".join(lines)
