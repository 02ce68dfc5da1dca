"""surrogate.md: per group, the trainings a surrogate learns from and its leave-one-search-out
fidelity on the training return and, where recorded, the evaluation return; and beside it,
under results/surrogate/, each group's inputs (one row per training) and the fit's settings,
so that a fit regenerates byte for byte (`reproduce surrogate fit`)."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np

from reproduce.report.markdown import fmt, md_table
from reproduce.run.manifest import write_text_atomic
from reproduce.studies.surrogate.data import GROUPS, Samples, load_samples
from reproduce.studies.surrogate.fidelity import MIN_WOLVES, leave_one_search_out
from reproduce.studies.surrogate.model import SEED, SETTINGS
from reproduce.studies.surrogate.noise import MIN_SEEDS, SeedSet, seed_sets

TARGETS = (("train", "training return"), ("eval", "evaluation return"))


def inputs_csv(samples: Samples) -> str:
    """One row per training: search, wolf, training, the position's coordinates (repr), the
    returns (repr; empty for a missing evaluation)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["search", "wolf", "training", *samples.names, "train_return", "eval_return"])
    for i in range(len(samples)):
        ev = samples.eval[i]
        w.writerow([samples.search[i], samples.wolf[i], int(samples.training[i]),
                    *(repr(float(v)) for v in samples.x[i]), repr(float(samples.train[i])),
                    repr(float(ev)) if np.isfinite(ev) else ""])
    return buf.getvalue()


def noise_lines(sets: list[SeedSet], maes: list[float]) -> list[str]:
    """The group's seed noise: each config trained with MIN_SEEDS or more seeds (`sets`, as
    noise.seed_sets reads them), the range and standard deviation of its seeds' training
    returns and how many solve, and beside it the surrogate's median leave-one-search-out
    MAE on the training return (`maes`)."""
    if not sets:
        return [f"- seed noise: no config of this group is stored with {MIN_SEEDS} or more seeds", ""]
    rows = [[f"`{s.config}`", str(len(s.train)), f"{fmt(s.train.min(), 2)} to {fmt(s.train.max(), 2)}",
             fmt(float(s.train.std()), 2), f"{s.solves} of {s.evaluated}" if s.evaluated else "not evaluated"]
            for s in sets]
    med_std = float(np.median([s.train.std() for s in sets]))
    mae = fmt(float(np.median(maes)), 2) if maes else "n/a"
    return [f"Seed noise: the configs stored with {MIN_SEEDS} or more training seeds (median "
            f"standard deviation of a config's training return over its seeds {fmt(med_std, 2)}; "
            f"the surrogate's median error on a left-out search's training returns {mae}):", "",
            md_table(["config (results/runs/<env>/...)", "seeds", "training return, min to max",
                      "std over seeds", "seeds that solve"], rows), ""]


DRAWS = 1000  # surrogate trainings per config in the calibration
DRAW_SEED = 0


def _spread(values: np.ndarray) -> str:
    lo, mid, hi = np.percentile(values, [10, 50, 90])
    return f"{fmt(mid, 2)} [{fmt(lo, 2)}, {fmt(hi, 2)}]"


def calibration_lines(sets: list[SeedSet], samples: Samples) -> list[str]:
    """Does a surrogate training vary as a real one does? For each config stored with
    MIN_SEEDS or more seeds: its seeds' training returns against DRAWS draws of the
    surrogate (:meth:`Surrogate.draw`) at the config's position, fitted to the group's
    trainings without the search the config is the best wolf of (a wolf chosen because its
    one training did well would otherwise speak for its config's every seed): median and
    10th-90th percentiles of each, and the Kolmogorov-Smirnov distance."""
    from scipy.stats import ks_2samp

    from optimizer.space import SearchSpace
    from reproduce.studies.surrogate.model import fit

    if not sets:
        return []
    space = SearchSpace.load()
    models: dict = {}
    rng = np.random.default_rng(DRAW_SEED)
    rows = []
    for s in sets:
        left_out = s.origin if s.origin in samples.searches() else None
        if left_out not in models:
            keep = samples.search != left_out
            models[left_out] = fit(samples.x[keep], samples.train[keep], samples.group, "train")
        draws = models[left_out].draw(space.encode(s.values, clip=True), DRAWS, rng)
        rows.append([f"`{s.config}`", str(len(s.train)), f"`{left_out}`" if left_out else "none",
                     _spread(s.train), _spread(draws), fmt(float(ks_2samp(s.train, draws).statistic), 2)])
    return [f"Surrogate trainings against real ones: at each of those configs' positions, {DRAWS} "
            "draws of the surrogate (a random tree's leaf, one real training in it), fitted to the "
            "group's trainings without the search the config is the best wolf of, against the "
            "config's seeds; median [10th, 90th percentile] of the training return, and the "
            "Kolmogorov-Smirnov distance (0: the same distribution, 1: disjoint).", "",
            md_table(["config", "seeds", "search left out", "seeds' training return", "surrogate draws",
                      "KS distance"], rows), ""]


def group_section(samples: Samples, results="results") -> tuple[list[str], dict]:
    """One group's part of surrogate.md, and its left-out searches by target (for the figure)."""
    env_id, scaled = GROUPS[samples.group]
    md = [f"## {samples.group}", "",
          f"{len(samples)} trainings of {len(samples.searches())} searches ({env_id}, "
          f"{'scaled' if scaled else 'its own'} observation); {int(np.isfinite(samples.eval).sum())} "
          "record an evaluation return.", ""]
    maes, found = [], {}
    for target, label in TARGETS:
        held = found[target] = leave_one_search_out(samples, target)
        if target == "train":
            maes = [h.mae for h in held]
        if not held:
            md += [f"- {label}: no search with {MIN_WOLVES} or more trainings that record it", ""]
            continue
        rows = [[f"`{h.search}`", str(h.n), fmt(h.spearman, 2), fmt(h.mae, 2), fmt(h.pair_order, 2)]
                for h in held]
        med = [float(np.median([getattr(h, k) for h in held])) for k in ("spearman", "pair_order")]
        md += [f"Left-out searches, {label} (median Spearman {fmt(med[0], 2)}, median pair order "
               f"{fmt(med[1], 2)}):", "",
               md_table(["search left out", "trainings", "Spearman", "MAE", "pair order"], rows), ""]
    sets = seed_sets(results, samples.group)
    return md + noise_lines(sets, maes) + calibration_lines(sets, samples), found


FIDELITY_PNG = "surrogate_fidelity.png"


def fidelity_figure(helds: dict, fig_dir) -> Path:
    """figures/surrogate_fidelity.png: per group (rows) and return (columns), each left-out
    search's trainings as points, real return against the prediction of the surrogate fitted
    without that search, with the diagonal and the median Spearman."""
    from reproduce.report.plotting import pyplot, save_figure

    plt = pyplot()
    fig, axes = plt.subplots(len(helds), len(TARGETS), figsize=(9, 3.2 * len(helds)), squeeze=False)
    for row, (group, by_target) in enumerate(helds.items()):
        for col, (target, label) in enumerate(TARGETS):
            ax, held = axes[row][col], by_target.get(target) or []
            ax.set_title(f"{group}, {label}", fontsize=9)
            if not held:
                ax.text(0.5, 0.5, "not recorded", ha="center", va="center", transform=ax.transAxes)
                ax.set_axis_off()
                continue
            real = np.concatenate([h.real for h in held])
            pred = np.concatenate([h.pred for h in held])
            ax.scatter(real, pred, s=3, alpha=0.25, color="tab:blue", linewidths=0)
            lo, hi = float(min(real.min(), pred.min())), float(max(real.max(), pred.max()))
            ax.plot([lo, hi], [lo, hi], color="black", linewidth=0.8)
            med = float(np.median([h.spearman for h in held]))
            ax.text(0.03, 0.95, f"median Spearman {med:.2f} over {len(held)} left-out searches",
                    transform=ax.transAxes, va="top", fontsize=8)
            ax.set_xlabel("real return")
            ax.set_ylabel("predicted (search left out)")
    path = Path(fig_dir) / FIDELITY_PNG
    path.parent.mkdir(parents=True, exist_ok=True)
    return save_figure(fig, plt, path, "The surrogate on searches it never saw (leave-one-search-out)")


def write_surrogate(results="results", out_dir=None, groups=None, fig_dir=None) -> Path:
    """surrogate.md into `out_dir` (default RESULTS/tables), each group's inputs and fit
    settings into RESULTS/surrogate/, and the fidelity figure into `fig_dir` (none when
    None); returns surrogate.md's path."""
    import sklearn

    results = Path(results)
    out = Path(out_dir) if out_dir is not None else results / "tables"
    store = results / "surrogate"
    store.mkdir(parents=True, exist_ok=True)
    out.mkdir(parents=True, exist_ok=True)
    md = ["# A surrogate of DDPG's hyperparameter landscape", "",
          "Written by `reproduce surrogate fit` from every stored search's finished wolves "
          "(reproduce/studies/surrogate/data.py: the default space, uncapped searches, one sample "
          "per training). The model: scikit-learn's ExtraTreesRegressor from a wolf's unit-cube "
          f"position to its return ({', '.join(f'{k}={v}' for k, v in SETTINGS.items())}, seed "
          f"{SEED}). Fidelity, leave-one-search-out: a surrogate fitted to a group's other "
          f"searches predicts each search with at least {MIN_WOLVES} trainings; Spearman is the "
          "rank correlation of prediction and real return, MAE the mean absolute error, pair "
          "order the share of pairs of its trainings the prediction orders as the real returns "
          "do (ties half). Seed noise (reproduce/studies/surrogate/noise.py): how much one "
          "config's training return varies with its seed alone, from the configs stored with "
          f"{MIN_SEEDS} or more seeds (a seed solves when at least half of its protocol episodes "
          "succeed), and how the surrogate's own trainings (model.py's draws) compare with them. "
          "The inputs, one row per training, are under `results/surrogate/`.", ""]
    settings = {"model": "sklearn.ensemble.ExtraTreesRegressor", "settings": SETTINGS, "seed": SEED,
                "scikit-learn": sklearn.__version__, "groups": {}}
    helds: dict = {}
    for group in groups or GROUPS:
        samples = load_samples(results, group)
        lines, helds[group] = group_section(samples, results)
        md += lines
        write_text_atomic(store / f"{group}.csv", inputs_csv(samples))
        settings["groups"][group] = {"trainings": len(samples), "searches": samples.searches()}
    write_text_atomic(store / "settings.json", json.dumps(settings, indent=2) + "\n")
    path = out / "surrogate.md"
    write_text_atomic(path, "\n".join(md).rstrip("\n") + "\n")
    if fig_dir is not None:
        fidelity_figure(helds, fig_dir)
    return path
