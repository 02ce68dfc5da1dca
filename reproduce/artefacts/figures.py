"""Figures 4-8 of the paper, and the GWO-against-random convergence plot, from a results tree."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from reproduce.artefacts.results import ENVS, ResultsError, load_all_runs, load_search, published

# figure number -> (env, preset) as in the paper: DDPG and DDPG-GWO on each env
PAPER_FIGURES = {
    4: ("RobotArm-v0", "ddpg"),
    5: ("RobotArm-v0", "ddpg-gwo-paper"),
    6: ("MountainCarContinuous-v0", "ddpg"),
    7: ("MountainCarContinuous-v0", "ddpg-gwo-paper"),
}
COLOURS = {"ddpg": "tab:blue", "ddpg-gwo-paper": "tab:orange", "ddpg-gwo": "tab:green"}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _stack(arrays) -> np.ndarray:
    """Seeds x episodes, cut to the shortest seed (interrupted runs may be shorter)."""
    n = min(len(a) for a in arrays)
    return np.stack([a[:n] for a in arrays])


def draw_runs(ax, runs, colour, raw: bool = True) -> None:
    """Median over seeds of the running average with its IQR band; seed 0's raw rewards faintly."""
    returns, avg = _stack(runs.returns), _stack(runs.running_avg)
    x = np.arange(1, returns.shape[1] + 1)
    n = len(runs.seeds)
    if raw:
        ax.plot(x, returns[0], color=colour, alpha=0.25, lw=0.6,
                label=f"episode reward (seed {runs.seeds[0]})")
    ax.plot(x, np.median(avg, axis=0), color=colour, lw=2,
            label=f"{runs.label}: running avg 100, median of {n} seed{'s' if n > 1 else ''}")
    if n > 1:
        ax.fill_between(x, np.percentile(avg, 25, axis=0), np.percentile(avg, 75, axis=0),
                        color=colour, alpha=0.25, lw=0, label="interquartile range over seeds")


def figures(results, out_dir) -> list[Path]:
    """Write fig4.png .. fig8.png (and gwo_convergence.png when searches are stored)."""
    plt = _pyplot()
    runs = load_all_runs(results)
    pub = published()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for number, key in PAPER_FIGURES.items():
        if key not in runs:
            raise ResultsError(f"figure {number} needs runs/{key[0]}/{key[1]}/ in {results}")
        rs = runs[key]
        fig, ax = plt.subplots(figsize=(8, 4.5))
        draw_runs(ax, rs, COLOURS[key[1]])
        ax.set(title=f"Figure {number}: {rs.label} on {pub[key[0]]['name']}",
               xlabel="episode", ylabel="reward")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="best")
        fig.tight_layout()
        written.append(out_dir / f"fig{number}.png")
        fig.savefig(written[-1], dpi=110)
        plt.close(fig)

    fig, axes = plt.subplots(1, 2, figsize=(13, 4.5))
    for ax, env_id in zip(axes, ENVS):
        for preset in ("ddpg", "ddpg-gwo-paper", "ddpg-gwo"):
            if (env_id, preset) in runs:
                draw_runs(ax, runs[(env_id, preset)], COLOURS[preset], raw=False)
        ax.set(title=pub[env_id]["name"], xlabel="episode", ylabel="running average reward (100)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="best")
    fig.suptitle("Figure 8: DDPG against DDPG-GWO")
    fig.tight_layout()
    written.append(out_dir / "fig8.png")
    fig.savefig(written[-1], dpi=110)
    plt.close(fig)

    searches = {(e, m): load_search(results, e, m) for e in ENVS for m in ("gwo", "random")}
    if any(searches.values()):
        fig, axes = plt.subplots(1, 2, figsize=(13, 4.5))
        for ax, env_id in zip(axes, ENVS):
            for method, colour in (("gwo", "tab:red"), ("random", "tab:gray")):
                log = searches[(env_id, method)]
                if log is not None:
                    best = log.best_per_iteration()
                    ax.plot(np.arange(1, len(best) + 1), best, marker="o", color=colour,
                            label=f"{'GWO' if method == 'gwo' else 'random search'}")
            ax.set(title=pub[env_id]["name"], xlabel="iteration", ylabel="best fitness so far")
            ax.grid(alpha=0.3)
            if ax.lines:
                ax.legend(fontsize=8)
            else:
                ax.text(0.5, 0.5, "no stored search", ha="center", transform=ax.transAxes)
        fig.suptitle("Search convergence: GWO against random search at equal budget")
        fig.tight_layout()
        written.append(out_dir / "gwo_convergence.png")
        fig.savefig(written[-1], dpi=110)
        plt.close(fig)
    return written
