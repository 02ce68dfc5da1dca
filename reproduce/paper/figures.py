"""Figures 4-8 of the paper, the evaluation profiles and the scale_obs figure from a results
tree, and the search figures of reproduce/paper/search_figures.py."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from reproduce.report.plotting import pyplot, save_figure
from reproduce.results.tree import ENVS, ResultsError, load_all_runs, published

# figure number -> (env, preset) as in the paper: DDPG and DDPG-GWO on each env
PAPER_FIGURES = {
    4: ("RobotArm-v0", "ddpg"),
    5: ("RobotArm-v0", "ddpg-gwo-paper"),
    6: ("MountainCarContinuous-v0", "ddpg"),
    7: ("MountainCarContinuous-v0", "ddpg-gwo-paper"),
}
COLOURS = {"ddpg": "tab:blue", "ddpg-gwo-paper": "tab:orange", "ddpg-gwo": "tab:green",
           "ddpg-gwo-small": "tab:olive",
           "ddpg-scaled": "tab:purple", "ddpg-gwo-paper-scaled": "tab:brown"}


def _stack(arrays) -> np.ndarray:
    """Seeds x episodes, cut to the shortest seed (interrupted runs may be shorter)."""
    n = min(len(a) for a in arrays)
    return np.stack([a[:n] for a in arrays])


def draw_runs(ax, runs, colour, raw: bool = True, seed_labels: bool = True) -> list:
    """Every seed's 100-episode running average as a thin line (gid "seed<k>"), their median
    bold (gid "median"); with `raw`, the episode rewards' range over seeds as a faint band.
    The y-range covers every curve. Returns the seed lines."""
    returns, avg = _stack(runs.returns), _stack(runs.running_avg)
    x = np.arange(1, returns.shape[1] + 1)
    n = len(runs.seeds)
    if raw:
        ax.fill_between(x, returns.min(axis=0), returns.max(axis=0), color=colour, alpha=0.12,
                        lw=0, label=f"episode reward, range over {n} seed{'s' if n > 1 else ''}")
    lines = []
    for k, (seed, curve) in enumerate(zip(runs.seeds, avg)):
        (line,) = ax.plot(x, curve, color=colour, lw=0.8, alpha=0.7, gid=f"seed{seed}",
                          label=f"{runs.label}: running avg 100, each seed" if k == 0 else None)
        lines.append(line)
    ax.plot(x, np.median(avg, axis=0), color=colour, lw=2.4, gid="median",
            label=f"{runs.label}: median of {n} seed{'s' if n > 1 else ''}")
    ax.relim()
    ax.autoscale_view()  # every curve inside the y-range (nothing set by hand clips one)
    if seed_labels:
        low, high = ax.get_ylim()
        for k in labelled_seeds(avg[:, -1], 0.035 * (high - low)):
            ax.annotate(f"s{runs.seeds[k]}", (x[-1], avg[k, -1]), xytext=(3, 0), textcoords="offset points",
                        fontsize=7, color=colour, va="center")
    return lines


def labelled_seeds(values, gap: float) -> list[int]:
    """Indices of the line ends to label: the extremes first (farthest from the median),
    each kept only where no kept label lies within `gap`, so labels never overlap; the
    per-seed tables name every seed."""
    values = np.asarray(values, dtype=float)
    kept: list[int] = []
    for i in np.argsort(-np.abs(values - np.median(values)), kind="stable"):
        if all(abs(values[i] - values[j]) >= gap for j in kept):
            kept.append(int(i))
    return sorted(kept)


def draw_profiles(ax, env_id: str, runs: dict) -> int:
    """Performance profiles (fraction of seeds whose mean evaluation return exceeds tau, with
    a 95% bootstrap band) of every preset of `env_id` evaluated under the protocol."""
    from reproduce.results.evals import load_evals
    from reproduce.results.stats import performance_profile

    sets = [load_evals(rs) for (e, _), rs in runs.items() if e == env_id]
    done = [ev for ev in sets if ev.complete]
    if not done:
        ax.text(0.5, 0.5, "not evaluated\n(python -m reproduce evaluate RUN_DIR)", ha="center",
                va="center", transform=ax.transAxes)
        return 0
    scores = np.concatenate([ev.scores() for ev in done])
    pad = 0.05 * max(float(np.ptp(scores)), 1e-6)
    taus = np.linspace(scores.min() - pad, scores.max() + pad, 400)
    for ev in done:
        colour = COLOURS.get(ev.runs.preset, None)
        point, low, high = performance_profile(ev.scores(), taus)
        (line,) = ax.step(taus, point, where="post", color=colour, lw=2,
                          label=f"{ev.runs.label} ({len(ev.runs.seeds)} seeds)")
        ax.fill_between(taus, low, high, step="post", color=line.get_color(), alpha=0.15, lw=0)
    for ev in sets:
        if not ev.complete:
            ax.plot([], [], " ", label=f"{ev.runs.label}: not evaluated")
    ax.set_ylim(-0.02, 1.02)
    return len(done)


def figures(results, out_dir) -> list[Path]:
    """Write fig4.png .. fig8.png, eval_profiles.png, fig_scaled.png (with scaled runs), the
    search figures of the stored searches (search_figures.py) and, with a stored tuner
    study, tuners.png and, from the wolves that record both fitnesses,
    fitness_proxy.png (tuners.py)."""
    plt = pyplot()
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

    fig, axes = plt.subplots(1, 2, figsize=(13, 5.8))
    for ax, env_id in zip(axes, ENVS):
        for preset in ("ddpg", "ddpg-gwo-paper", "ddpg-gwo", "ddpg-gwo-small"):
            if (env_id, preset) in runs:
                draw_runs(ax, runs[(env_id, preset)], COLOURS[preset], raw=False,
                          seed_labels=False)
        ax.set(title=pub[env_id]["name"], xlabel="episode", ylabel="running average reward (100)")
        ax.grid(alpha=0.3)
    # one legend below both panels, so that no seed's curve is hidden behind it
    entries = {}
    for ax in axes:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            entries.setdefault(label, handle)
    fig.legend(list(entries.values()), list(entries.keys()), loc="lower center", ncol=3,
               fontsize=8, frameon=False)
    fig.suptitle("Figure 8: DDPG against DDPG-GWO")
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    written.append(out_dir / "fig8.png")
    fig.savefig(written[-1], dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(1, 2, figsize=(13, 5.6))
    for ax, env_id in zip(axes, ENVS):
        draw_profiles(ax, env_id, runs)
        ax.set(title=pub[env_id]["name"], xlabel="mean evaluation return of a seed (tau)",
               ylabel="fraction of seeds with score > tau")
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:  # below the panel: it hides no profile
            ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.15), ncol=2,
                      frameon=False)
    fig.suptitle("Performance profiles of the evaluation returns (protocol: 30 noiseless "
                 "500-step episodes per seed), 95% bootstrap bands")
    fig.tight_layout()
    written.append(out_dir / "eval_profiles.png")
    fig.savefig(written[-1], dpi=110)
    plt.close(fig)


    from reproduce.paper.search_figures import (
        convergence_figure,
        hyperparameter_figure,
        small_search_figure,
    )
    from reproduce.studies.tuners.report import (
        fitness_proxy_figure,
        paper_obs_20m_figure,
        paper_obs_figure,
        tuners_figure,
    )

    names = {e: pub[e]["name"] for e in ENVS}
    for make in (small_search_figure, convergence_figure, hyperparameter_figure, tuners_figure,
                 fitness_proxy_figure, paper_obs_figure, paper_obs_20m_figure):
        path = make(results, out_dir, plt, names)
        if path is not None:
            written.append(path)
    scaled = scaled_figure(runs, out_dir, plt)
    if scaled is not None:
        written.append(scaled)
    return written


# The scale_obs deviation beside Figures 4-5: each paper preset against its scaled twin.
SCALED_PAIRS = (("ddpg", "ddpg-scaled"), ("ddpg-gwo-paper", "ddpg-gwo-paper-scaled"))
SCALED_ENV = "RobotArm-v0"


def scaled_figure(runs: dict, out_dir: Path, plt) -> Path | None:
    """fig_scaled.png: on RobotArm-v0, each paper preset (the paper's observation) against
    the same preset with scale_obs (a documented deviation); every seed's 100-episode
    running average as a thin line, the median over seeds bold. None without scaled runs."""
    from reproduce.results.tree import ALGORITHMS

    pairs = [p for p in SCALED_PAIRS if (SCALED_ENV, p[1]) in runs]
    if not pairs:
        return None
    fig, axes = plt.subplots(1, len(pairs), figsize=(6.5 * len(pairs), 4.8), squeeze=False)
    for ax, pair in zip(axes[0], pairs):
        for preset, colour in zip(pair, ("tab:gray", "tab:purple")):
            if (SCALED_ENV, preset) not in runs:
                continue
            rs = runs[(SCALED_ENV, preset)]
            avg = _stack(rs.running_avg)
            x = np.arange(1, avg.shape[1] + 1)
            for k, curve in enumerate(avg):
                ax.plot(x, curve, color=colour, lw=0.7, alpha=0.6,
                        label=f"{rs.label}: each seed" if k == 0 else None)
            n = len(rs.seeds)
            ax.plot(x, np.median(avg, axis=0), color=colour, lw=2.4,
                    label=f"{rs.label}: median of {n} seed{'s' if n > 1 else ''}")
        ax.set(title=f"2DRobot, {ALGORITHMS[pair[0]][0]}: paper's observation vs scaled",
               xlabel="episode", ylabel="running average reward (100)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=1)
    return save_figure(fig, plt, out_dir / "fig_scaled.png",
                       "Scaled observations (scale_obs, a DEVIATION from the paper) against the "
                       "paper's observation, RobotArm-v0")
