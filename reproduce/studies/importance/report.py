"""importance.md and importance.png from the rankings of reproduce.studies.importance.rank:
per env a table of every dimension's PED-ANOVA importance [interval] (rank) under each
sample and fitness, fANOVA beside the uniform samples, where the best 10% of wolves sit in
the top dimensions against Table 4's published values, the findings README and
docs/REPRODUCTION.md quote (through reproduce.report.readme's excerpt markers), and the
figure of the same as bars with their intervals.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from reproduce.report.markdown import md_table
from reproduce.report.plotting import pyplot, save_figure
from reproduce.results.tree import published
from reproduce.studies.importance import rank as imp
from reproduce.studies.importance.rank import (
    BOOTSTRAP_SEED,
    CONFIDENCE,
    FANOVA_SEED,
    MIN_WOLVES,
    TOP_QUANTILE,
    Ranking,
    rank_all,
)


def _column(r: Ranking) -> str:
    return f"{r.sample.name}, {r.fitness} fitness"


def _env(r: Ranking) -> str:
    """The env's name in the paper (published.toml's), e.g. 2DRobot."""
    return published().get(r.sample.env_id, {}).get("name", r.sample.env_id)


def _cell(r: Ranking, i: int) -> str:
    if not r.ranked:
        return "n/a"
    interval = "" if r.low is None else f" [{r.low[i]:.2f}, {r.high[i]:.2f}]"
    return f"{r.point[i]:.2f}{interval} ({r.rank()[i]})"


def _names(r: Ranking, dims: list[int]) -> str:
    return ", ".join(f"{r.wolves.space.dim_names[i]} {r.point[i]:.2f}"
                     + ("" if r.low is None else f" [{r.low[i]:.2f}, {r.high[i]:.2f}]") for i in dims)


def _fmt_value(v: float) -> str:
    return f"{v:.3g}" if abs(v) < 1000 else f"{v:,.0f}"


def published_values(env_id: str, space) -> list[float] | None:
    """Table 4's published DDPG-GWO value of every dimension (the ddpg-gwo-paper preset)."""
    from reproduce.config import load_preset

    try:
        preset = load_preset("ddpg-gwo-paper", env_id)
    except Exception:  # noqa: BLE001  (an env without published values)
        return None
    out = []
    for p in space.params:
        v = preset.get(p.name)
        if v is None:
            return None
        out += [float(x) for x in v] if p.width == 2 else [float(v)]
    return out


def best_region(r: Ranking, i: int) -> tuple[float, float, float]:
    """(median, lower quartile, upper quartile) of dimension i among the ranking's best
    TOP_QUANTILE of wolves, the ones PED-ANOVA sets against the whole sample."""
    k = max(1, math.ceil(TOP_QUANTILE * r.wolves.n))
    best = r.wolves.X[np.argsort(-r.wolves.y, kind="stable")[:k], i]
    q25, q50, q75 = np.percentile(best, [25, 50, 75])
    return float(q50), float(q25), float(q75)


def _where(v: float, low: float, high: float) -> str:
    return "inside" if low <= v <= high else ("below" if v < low else "above")


def region_rows(env_rankings: list[Ranking], k: int = 3) -> tuple[list[str], list[list[str]]]:
    """The table of where the best wolves sit in the top-k dimensions of each uniform
    ranking of one env, beside Table 4's published value."""
    uniform = [r for r in env_rankings if r.ranked and not r.sample.clustered]
    if not uniform:
        return [], []
    space = uniform[0].wolves.space
    dims = sorted({i for r in uniform for i in r.top(k)})
    pub = published_values(uniform[0].sample.env_id, space)
    header = ["hyperparameter", "searched"] + [f"best 10%: {_column(r)}" for r in uniform]
    header += ["Table 4 (paper)"] if pub else []
    bounds = {name: f"{p.low} to {p.high}" + (" (log)" if "log" in p.kind else "")
              for name, p in zip(space.dim_names, space.dim_params)}
    body = []
    for i in dims:
        name = space.dim_names[i]
        row = [name, bounds[name]]
        for r in uniform:
            med, q25, q75 = best_region(r, i)
            row.append(f"{_fmt_value(med)} [{_fmt_value(q25)}, {_fmt_value(q75)}]")
        if pub:
            where = ", ".join(f"{_where(pub[i], *best_region(r, i)[1:])}" for r in uniform)
            row.append(f"{_fmt_value(pub[i])} ({where})")
        body.append(row)
    return header, body


def findings(rankings: list[Ranking], clustered: bool = False) -> list[str]:
    """The bullet lines README and docs/REPRODUCTION.md quote: per uniform ranking (and per
    clustered one too, with `clustered`) what stands out and the top three of both
    evaluators, then whether the envs agree."""
    lines = []
    tops = {}
    for r in rankings:
        if r.sample.clustered and not clustered:
            continue
        head = f"- **{_env(r)}**, {_column(r)} ({r.wolves.count()}):"
        if not r.ranked:
            lines.append(f"{head} not ranked yet (needs {MIN_WOLVES} finished wolves).")
            continue
        out = r.stands_out()
        stand = ("a clustered sample, so no interval and nothing stands out" if r.low is None else
                 f"{_names(r, out)} stand{'s' if len(out) == 1 else ''} out" if out
                 else "no hyperparameter stands out")
        fan = ("" if r.fanova is None else "; fANOVA's top three: " + ", ".join(
            r.wolves.space.dim_names[i] for i in np.argsort(-r.fanova, kind="stable")[:3]))
        lines.append(f"{head} {stand}; PED-ANOVA's top three: {_names(r, r.top())}{fan}.")
        if r.fitness == "train":
            tops.setdefault(r.sample.env_id, []).append((r, set(r.top())))
    if len(tops) > 1:
        (a, ta), = tops["MountainCarContinuous-v0"][:1]
        for b, tb in tops.get("RobotArm-v0", []):
            shared = [a.wolves.space.dim_names[i] for i in sorted(ta & tb)]
            lines.append(f"- **Do the envs agree?** Under the train fitness, PED-ANOVA's top "
                         f"three of MountainCar's {a.sample.name} and of 2DRobot's "
                         f"{b.sample.name} share "
                         + (", ".join(shared) if shared else "no hyperparameter") + ".")
    return lines


def summary_line(rankings: list[Ranking]) -> str:
    """The one bullet README's Results quote: per uniform sample (env and observation) and
    fitness, PED-ANOVA's top three among the random-search wolves, the first with its
    importance [interval], and which of them stand out (a dagger: fewer words than saying it,
    so that the bullet stays within README's 80). A sample's fitnesses share its
    heading, so that the line stays short as samples arrive."""
    groups: dict[str, list[str]] = {}
    for r in rankings:
        if r.sample.clustered or not r.ranked:
            continue
        names, out = r.wolves.space.dim_names, r.stands_out()
        first, *rest = top3 = r.top()
        marked = {i: names[i] + ("†" if i in out else "") for i in top3}
        top = ", ".join([f"{marked[first]} {r.point[first]:.2f} [{r.low[first]:.2f}, {r.high[first]:.2f}]"]
                        + [marked[i] for i in rest])
        obs = r.sample.name.removeprefix("random search").strip(", ")
        heading = ", ".join(x for x in (obs, "" if r.wolves.complete else r.wolves.count()) if x)
        key = f"{_env(r)}{f' ({heading})' if heading else ''}"
        groups.setdefault(key, []).append(f"{r.fitness} fitness: {top}")
    dims = rankings[0].wolves.space.dims
    parts = [f"{key}, " + "; ".join(fits) for key, fits in groups.items()]
    return (f"- **Which hyperparameters matter?** PED-ANOVA's top three for the best "
            f"{TOP_QUANTILE:.0%} of random-search wolves (first's importance [95% CI]; †: CI above the "
            f"even share {1 / dims:.2f}): " + ("; ".join(parts) or "none ranked yet") + ".")


def importance_markdown(results, rankings: list[Ranking], search=None) -> str:
    """importance.md of a results tree's samples; with `search` (a folder), the text that
    `reproduce importance --search DIR` prints for that one search."""
    title = (f"Importances of the search in `{search}`" if search else
             "Which hyperparameters matter? Importances from the stored searches")
    made = (f"Written by `reproduce importance --search {search}`" if search else
            f"Regenerated from `{results}` by `make importance` (`reproduce importance`")
    md = [f"# {title}", "",
          f"{made}, reproduce/studies/importance/rank.py); it trains nothing. Each searched dimension of "
          "`optimizer/space.toml` (a layer pair as two) gets PED-ANOVA's importance (Optuna's "
          f"default evaluator) for reaching the sample's best {TOP_QUANTILE:.0%} of wolves, "
          f"normalised to sum to 1 over the {rankings[0].wolves.space.dims} dimensions (an even "
          f"share is {1 / rankings[0].wolves.space.dims:.2f}), with a {CONFIDENCE:.0%} "
          f"percentile interval from {imp.BOOTSTRAP} bootstrap resamples of the wolves (seed "
          f"{BOOTSTRAP_SEED}), and its rank in brackets. A hyperparameter *stands out* when "
          "its interval lies above the even share. fANOVA (Optuna's, 64 trees, seed "
          f"{FANOVA_SEED}), the share of the fitness's variance, is a second opinion. The "
          "uniform samples are random-search wolves, iid draws of the space; the paper-scale "
          "GWO searches' wolves gather round GWO's leaders, so they are a clustered sample, "
          "shown with PED-ANOVA's point estimate only. Only finished wolves count (pruned and "
          "failed ones are left out), each search read at its budget N.", "", "Samples:", ""]
    for r in rankings:
        if r.ranked:
            k = math.ceil(TOP_QUANTILE * r.wolves.n)
            state = (f" (the best {TOP_QUANTILE:.0%}: the {k} of fitness "
                     f"{np.sort(r.wolves.y)[::-1][k - 1]:.2f} or more)")
        else:
            state = f", not ranked (fewer than {MIN_WOLVES})"
        md.append(f"- {_env(r)}, {_column(r)}: {r.sample.label}, {r.wolves.observation}; "
                  f"{r.wolves.count()}{state}, from {', '.join(r.wolves.searches)}")
    if search is None:
        md += ["", "## Summary", "", summary_line(rankings)]
    md += ["", "## Findings", "", *findings(rankings, clustered=search is not None)]
    for env_id in dict.fromkeys(r.sample.env_id for r in rankings):
        env = [r for r in rankings if r.sample.env_id == env_id]
        space = env[0].wolves.space
        md += ["", f"## {_env(env[0])} (`{env_id}`)", "",
               "PED-ANOVA importance [95% CI] (rank); fANOVA beside each uniform sample:", ""]
        header, cols = ["hyperparameter"], []
        for r in env:
            header.append(f"{_column(r)} ({r.wolves.count()})")
            cols.append(lambda i, r=r: _cell(r, i))
            if r.fanova is not None:
                header.append(f"fANOVA: {_column(r)}")
                cols.append(lambda i, r=r: f"{r.fanova[i]:.2f}")
        md.append(md_table(header, [[name] + [c(i) for c in cols]
                                    for i, name in enumerate(space.dim_names)]).rstrip("\n"))
        rheader, rbody = region_rows(env)
        if rbody:
            md += ["", "Where the best 10% of wolves sit in each uniform sample's top three: "
                   "their median [interquartile range], beside Table 4's published value and "
                   "where that lies against each interquartile range:", "",
                   md_table(rheader, rbody).rstrip("\n")]
    return "\n".join(md) + "\n"


def importance_figure(rankings: list[Ranking], path: Path) -> Path:
    """figures/importance.png: per env, PED-ANOVA's importance of every dimension as bars
    (a bar per sample and fitness, its interval as an error bar), the even share dashed."""
    plt = pyplot()
    envs = list(dict.fromkeys(r.sample.env_id for r in rankings))
    fig, axes = plt.subplots(1, len(envs), figsize=(7 * len(envs), 8.5), squeeze=False)
    for ax, env_id in zip(axes[0], envs):
        env = [r for r in rankings if r.sample.env_id == env_id and r.ranked]
        if not env:
            ax.set_axis_off()
            continue
        names = env[0].wolves.space.dim_names
        y = np.arange(len(names))
        height = 0.8 / len(env)
        for k, r in enumerate(env):
            pos = y - 0.4 + height * (k + 0.5)
            err = None if r.low is None else np.clip(np.vstack([r.point - r.low, r.high - r.point]), 0, None)
            ax.barh(pos, r.point, height=height, xerr=err, capsize=2,
                    label=f"{_column(r)}, {r.wolves.count()}" + ("" if err is not None else " (no interval)"),
                    hatch="//" if r.sample.clustered else None, alpha=0.85)
        ax.axvline(1 / len(names), color="k", ls="--", lw=0.8, label="even share")
        ax.set_yticks(y, names)
        ax.invert_yaxis()
        ax.set_xlabel("PED-ANOVA importance (sum 1), 95% bootstrap interval")
        ax.set_title(_env(env[0]))
        ax.grid(axis="x", alpha=0.3)
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.07), ncol=2)
    return save_figure(fig, plt, path, "Which hyperparameters matter: importance for reaching "
                       f"the best {TOP_QUANTILE:.0%} of wolves")


def write_importance(results, out_dir=None, fig_dir="figures", reps: int | None = None) -> tuple[Path, Path, str]:
    """Rank every stored sample and write importance.md and importance.png; returns their
    paths and the Markdown."""
    rankings = rank_all(results, reps=reps)
    md = importance_markdown(results, rankings)
    out = Path(out_dir) if out_dir else Path(results) / "tables"
    out.mkdir(parents=True, exist_ok=True)
    Path(fig_dir).mkdir(parents=True, exist_ok=True)
    table = out / "importance.md"
    table.write_text(md)
    return table, importance_figure(rankings, Path(fig_dir) / "importance.png"), md
