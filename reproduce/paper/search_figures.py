"""Figures of the stored searches: the small-budget GWO-against-random comparison, and the
paper-scale GWO search's convergence and fitness against each searched hyperparameter.

* ``search_small_gwo_vs_random.png``: best fitness so far of the small-budget GWO search and
  the random search run with the same evaluations and seed (config.SMALL_SEARCHES), against
  the env steps spent (evaluations in (iteration, wolf) order), with the equal-env-steps
  budget marked; against the iteration where wolves.csv does not record env steps.
* ``gwo_convergence.png``: the paper-scale search (config.PAPER_SEARCH), every iteration:
  each evaluated wolf's fitness as a point, the best fitness so far and the pack's median
  per iteration. A failed wolf (fitness -inf) is not a point; the title counts them.
* ``gwo_hyperparameters.png``: the same search's fitness against each searched coordinate
  (one small panel per dimension of the space, log axes for log kinds), each wolf a point
  coloured by its iteration, the final leaders (GWO's alpha, beta and delta in state.json,
  decoded; "leaders so far" while it runs) marked.

An unfinished search is drawn as far as it has gone, and every title says so.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from reproduce.config import PAPER_SEARCH, SMALL_SEARCHES
from reproduce.report.plotting import save_figure
from reproduce.results.tree import ENVS, ResultsError, SearchLog, load_search

LEADERS = ("alpha", "beta", "delta")
LEADER_STYLE = {"alpha": ("*", 220), "beta": ("D", 70), "delta": ("s", 60)}


def _shape(settings: dict) -> str:
    """"20 wolves x 100 iterations, uncapped" (or with its caps), from a search's settings."""
    caps = [f"{name} <= {settings[key]}" for key, name in (("max_episodes", "episodes"),
                                                          ("max_time_steps", "steps per episode"))
            if settings.get(key) is not None]
    return (f"{settings.get('wolves', '?')} wolves x {settings.get('iterations', '?')} iterations, "
            + (f"each wolf capped at {', '.join(caps)}" if caps else "uncapped"))


def _status(log: SearchLog) -> str:
    failed = int(np.sum(~np.isfinite(log.fitness)))
    text = log.progress()
    return text + (f", {failed} failed (not drawn)" if failed else "")


def small_search_figure(results, out_dir: Path, plt, names: dict) -> Path | None:
    """search_small_gwo_vs_random.png; None when neither env has a small-budget search."""
    searches = {(e, m): load_search(results, e, SMALL_SEARCHES[m]) for e in ENVS
                for m in ("gwo", "random")}
    if not any(searches.values()):
        return None
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.5))
    for ax, env_id in zip(axes, ENVS):
        pair = {m: searches[(env_id, m)] for m in ("gwo", "random")}
        pair = {m: log for m, log in pair.items() if log is not None and len(log.fitness)}
        spent = {m: log.spending() for m, log in pair.items()}
        by_steps = bool(pair) and None not in spent.values()
        for method, colour in (("gwo", "tab:red"), ("random", "tab:gray")):
            if method not in pair:
                continue
            label = f"{'GWO' if method == 'gwo' else 'random search'} ({SMALL_SEARCHES[method]})"
            if by_steps:
                steps, best = spent[method]
                ax.step(np.concatenate([[0], steps]), np.concatenate([[best[0]], best]),
                        where="post", color=colour, label=label)
            else:
                best = pair[method].best_per_iteration()
                ax.plot(np.arange(1, len(best) + 1), best, marker="o", color=colour, label=label)
        if by_steps and len(pair) == 2:
            budget = min(steps[-1] for steps, _ in spent.values())
            ax.axvline(budget, color="k", ls=":", lw=1, label=f"equal env steps ({budget:,.0f})")
        ax.set(title=names[env_id], xlabel="env steps spent" if by_steps else "iteration",
               ylabel="best fitness so far")
        ax.grid(alpha=0.3)
        if ax.lines:
            ax.legend(fontsize=8)
        else:
            ax.text(0.5, 0.5, "no stored search", ha="center", transform=ax.transAxes)
    budget = next((log.settings for log in searches.values() if log is not None), {})
    return save_figure(fig, plt, out_dir / "search_small_gwo_vs_random.png",
                       "Small-budget searches: GWO against random search, one search seed\n"
                       f"({_shape(budget)})")


def per_iteration(log: SearchLog) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(iterations, best fitness so far, median fitness of the iteration's evaluated wolves);
    failed wolves (-inf) count for neither. An iteration without a finite value gets nan."""
    its = np.unique(log.iterations)
    best = log.best_per_iteration()
    best[~np.isfinite(best)] = np.nan  # -inf until a wolf has finished
    median = []
    for i in its:
        f = log.fitness[log.iterations == i]
        f = f[np.isfinite(f)]
        median.append(float(np.median(f)) if f.size else np.nan)
    return its, best, np.array(median)


def convergence_figure(results, out_dir: Path, plt, names: dict) -> Path | None:
    """gwo_convergence.png; None when no env has a paper-scale search."""
    logs = {e: load_search(results, e, PAPER_SEARCH) for e in ENVS}
    if not any(logs.values()):
        return None
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.8))
    for ax, env_id in zip(axes, ENVS):
        log = logs[env_id]
        ax.set(xlabel="iteration", ylabel="fitness (mean training reward per episode)")
        ax.grid(alpha=0.3)
        if log is None or not len(log.fitness):
            ax.set_title(names[env_id])
            ax.text(0.5, 0.5, "no evaluations stored" if log else "no stored search",
                    ha="center", transform=ax.transAxes)
            continue
        ok = np.isfinite(log.fitness)
        ax.scatter(log.iterations[ok], log.fitness[ok], s=9, color="tab:gray", alpha=0.55,
                   lw=0, label="each wolf", gid="wolves")
        its, best, median = per_iteration(log)
        ax.plot(its, median, color="tab:blue", lw=1.4, label="median of the pack", gid="median")
        ax.step(its, best, where="post", color="tab:red", lw=2, label="best so far", gid="best")
        planned = log.settings.get("iterations")
        if planned:
            ax.set_xlim(-0.5, planned - 0.5)
        ax.set_title(f"{names[env_id]} ({_status(log)})", fontsize=10)
        ax.legend(fontsize=8, loc="lower right")
    settings = next(log.settings for log in logs.values() if log is not None)
    return save_figure(fig, plt, out_dir / "gwo_convergence.png",
                       f"Paper-scale GWO search ({PAPER_SEARCH}: {_shape(settings)}, one search seed)")


def _space(log: SearchLog):
    from optimizer.space import SearchSpace

    raw = log.settings.get("space")
    if not isinstance(raw, dict):
        raise ResultsError(f"{log.path / 'search.json'} records no search space")
    return SearchSpace.from_dict(raw, str(log.path / "search.json"))


def dimension_values(log: SearchLog, space) -> np.ndarray:
    """Evaluated wolves x dimensions: each wolf's decoded value of every coordinate (an
    int-pair gives its two ints), read from wolves.csv."""
    from reproduce.search.searchdir import parse_value

    table = [_per_dimension(space, {n: parse_value(row[n]) for n in space.names}) for row in log.rows]
    return np.array(table, float).reshape(len(log.rows), space.dims)


def _per_dimension(space, values: dict) -> list:
    """Decoded hyperparameters as one value per dimension (an int-pair gives two)."""
    flat = []
    for name in space.names:
        v = values[name]
        flat += list(v) if isinstance(v, list) else [v]
    return flat


def final_leaders(log: SearchLog, space) -> dict[str, tuple[np.ndarray, float]]:
    """GWO's alpha, beta and delta in state.json: (decoded values per dimension, fitness)."""
    try:
        state = json.loads((log.path / "state.json").read_text())
    except (OSError, json.JSONDecodeError):
        return {}
    sign = -1.0 if state.get("maximize", True) else 1.0  # scores are minimised internally
    leaders = {}
    for name, score, position in zip(LEADERS, state.get("leader_scores", []),
                                     state.get("leader_positions", [])):
        if score is None or not np.isfinite(float(score)):
            continue
        decoded = _per_dimension(space, space.decode(np.asarray(position, float)))
        leaders[name] = (np.array(decoded, float), sign * float(score))
    return leaders


def hyperparameter_figure(results, out_dir: Path, plt, names: dict) -> Path | None:
    """gwo_hyperparameters.png: one row of panels per env with a paper-scale search."""
    logs = [(e, load_search(results, e, PAPER_SEARCH)) for e in ENVS]
    logs = [(e, log) for e, log in logs if log is not None and len(log.fitness)]
    if not logs:
        return None
    spaces = [_space(log) for _, log in logs]
    dims = max(s.dims for s in spaces)
    cols = 7
    rows_per_env = -(-dims // cols)
    fig, axes = plt.subplots(rows_per_env * len(logs), cols, squeeze=False, layout="constrained",
                             figsize=(2.2 * cols + 1, 2.1 * rows_per_env * len(logs) + 0.6))
    for k, ((env_id, log), space) in enumerate(zip(logs, spaces)):
        values = dimension_values(log, space)
        ok = np.isfinite(log.fitness)
        leaders = final_leaders(log, space)
        kinds = [p.kind for p in space.params for _ in range(p.width)]
        block = axes[k * rows_per_env:(k + 1) * rows_per_env].ravel()
        for d, ax in enumerate(block):
            if d >= space.dims:
                ax.axis("off")
                continue
            points = ax.scatter(values[ok, d], log.fitness[ok], c=log.iterations[ok], s=6,
                                cmap="viridis", lw=0, alpha=0.7, gid=f"{env_id}:{space.dim_names[d]}")
            for name, (where, fitness) in leaders.items():
                marker, size = LEADER_STYLE[name]
                ax.scatter([where[d]], [fitness], marker=marker, s=size, facecolor="none",
                           edgecolor="tab:red", lw=1.3, label=name if d == 0 else None)
            if kinds[d] in ("log", "log-int"):
                ax.set_xscale("log")
            ax.set_title(space.dim_names[d], fontsize=8)
            ax.tick_params(labelsize=6)
            if d % cols == 0:
                ax.set_ylabel(f"{names[env_id]}\nfitness", fontsize=7)
        if leaders:
            block[0].legend(fontsize=6, loc="lower left", title_fontsize=6,
                            title="final leaders" if log.completed else "leaders so far")
        fig.colorbar(points, ax=list(block), shrink=0.9, pad=0.01).set_label("iteration", fontsize=7)
    status = "; ".join(f"{names[e]}: {_status(log)}" for e, log in logs)
    return save_figure(fig, plt, out_dir / "gwo_hyperparameters.png",
                       f"Paper-scale GWO search ({PAPER_SEARCH}): fitness against each searched "
                       f"hyperparameter ({status})", dpi=100, title_size=10)
