"""surrogate-search.md: the tuners on the surrogate, over many search seeds, beside the real
verdicts they stand in for (`reproduce surrogate search`).

Per scenario (scenarios.py): what each choice's config scores over the search seeds
(outcomes.py), every comparison's P(improvement) over search seeds of the chosen config's
score (95% bootstrap interval) beside the real one on held-out evaluation return
(reproduce/studies/tuners/results.py's ``comparison``), and whether they point the same way;
the disagreements named; the reflection test (GWO, and random search as its control). It
opens with the answer to "is GWO's win on the paper's 2DRobot the search or the box?" (a
one-sentence summary, README's excerpt, and in full) and the count of real verdicts the
surrogate agrees with. Each scenario's rows are stored under
results/surrogate/search/<scenario>.csv.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from reproduce.report.markdown import fmt, md_table
from reproduce.results.stats import poi_text, poi_verdict, probability_of_improvement, stratified_bootstrap_ci
from reproduce.results.tree import ResultsError
from reproduce.run.manifest import write_text_atomic
from reproduce.studies.surrogate.outcomes import SCORE_DRAWS, by_choice, outcomes_csv, run_scenario, score_target
from reproduce.studies.surrogate.scenarios import SEEDS, TPE_SEEDS, Scenario, scenarios
from reproduce.studies.surrogate.search import Task
from reproduce.studies.tuners.results import THRESHOLDS, comparison, config_means, load_round

SEARCH_MD = "surrogate-search.md"
SEARCH_DIR = "search"  # under results/surrogate/


def _spread(values) -> str:
    lo, mid, hi = np.percentile(np.asarray(values, dtype=float), [10, 50, 90])
    return f"{fmt(mid, 1)} [{fmt(lo, 1)}, {fmt(hi, 1)}]"


def _mean_ci(values) -> str:
    v = np.asarray(values, dtype=float)
    lo, hi = stratified_bootstrap_ci(v, statistic=np.mean)
    return f"{v.mean():.2f} [{lo:.2f}, {hi:.2f}]"


def real_bench(results, scenario: Scenario) -> dict:
    """The stored searches and held-out runs of the scenario's real rounds."""
    bench: dict = {}
    for plan in scenario.plans:
        bench.update(load_round(results, plan, with_selections=True))
    return bench


def _real_cell(bench: dict, scenario: Scenario, kind: str) -> str:
    rs = bench.get((scenario.env_id, kind))
    if not rs:
        return "not a real search"
    done = [r for r in rs if r.retested]
    if len(done) < len(rs):
        return f"{len(done)} of {len(rs)} search seeds retested"
    return " / ".join(f"{m:.1f}" for m in config_means(done))


def outcome_rows(scenario: Scenario, found: dict, bench: dict, threshold: float) -> list[list[str]]:
    rows = []
    for name in scenario.choices:
        got = found.get(name)
        if not got:
            continue
        rows.append([f"`{name}`", str(len(got)), fmt(float(np.median([o.evaluations for o in got])), 0),
                     _spread([o.score for o in got]), _mean_ci([o.p_solve for o in got]),
                     f"{sum(o.p_solve >= 0.5 for o in got)} of {len(got)}",
                     f"{sum(o.learners > 0 for o in got)} of {len(got)}", _real_cell(bench, scenario, name)])
    return rows


def _direction(point: float) -> int:
    return 0 if point == 0.5 else (1 if point > 0.5 else -1)


def _decided(poi) -> bool:
    return poi_verdict(poi) in ("yes", "no")


def agreement(real, surrogate) -> str:
    """Whether two P(improvement)s (point, low, high) agree: "yes" when they point the same
    way, "**no**" when they point opposite ways and at least one is decided (its interval
    clear of 0.5), "neither decides" otherwise."""
    if _direction(real[0]) == _direction(surrogate[0]):
        return "yes"
    return "**no**" if _decided(real) or _decided(surrogate) else "neither decides"


def comparison_rows(scenario: Scenario, found: dict, bench: dict, counts: dict | None = None) -> tuple[list, list[str]]:
    """The comparisons' rows and the disagreements (agreement "**no**"), named; `counts`
    (when given) gains each real comparison's agreement."""
    rows, disagree = [], []
    for a, b in scenario.comparisons:
        if a not in found or b not in found:
            continue
        poi = probability_of_improvement([o.score for o in found[a]], [o.score for o in found[b]])
        real = comparison(bench, scenario.env_id, a, b)
        if (scenario.env_id, a) not in bench or (scenario.env_id, b) not in bench:
            real_text, same = "surrogate only", ""
        elif real["missing"]:
            real_text, same = "no real verdict yet (held-out runs missing)", ""
        else:
            rp = real["poi"]
            real_text = f"{poi_text(rp)}: {poi_verdict(rp).split(' (')[0]}"
            same = agreement(rp, poi)
            if counts is not None:
                counts[same] = counts.get(same, 0) + 1
            if same == "**no**":
                disagree.append(f"`{a}` against `{b}`: real P(improvement) {poi_text(rp)}, "
                                f"surrogate {poi_text(poi)}")
        rows.append([f"`{a}` against `{b}`", f"{poi_text(poi)}: {poi_verdict(poi).split(' (')[0]}",
                     real_text, same])
    return rows, disagree


def reflection_lines(scenario: Scenario, found: dict) -> list[str]:
    """Each reflected arm's chosen-config scores against its unreflected arm's: the change
    in the mean P(solve) and score, P(improvement), and the two-sample KS test's p."""
    from scipy.stats import ks_2samp

    rows = []
    for kind in [a.kind for a in scenario.arms if a.reflect is None]:
        for suffix, label in (("-reflected", "every coordinate"), ("-reflected-random", "a random half")):
            if kind in found and kind + suffix in found:
                x = [o.score for o in found[kind]]
                y = [o.score for o in found[kind + suffix]]
                poi = probability_of_improvement(x, y)
                rows.append([f"`{kind}`", label, _mean_ci([o.p_solve for o in found[kind]]),
                             _mean_ci([o.p_solve for o in found[kind + suffix]]), poi_text(poi),
                             f"{ks_2samp(x, y).pvalue:.3f}"])
    if not rows:
        return []
    return ["Reflection: the same searches with the optimizer's cube read as 1 - u in the "
            "coordinates named (the decoder unchanged). Random search draws uniformly, so its "
            "distribution must not move (the control); a move of GWO's measures how much of its "
            "result comes from where the space's bounds sit.", "",
            md_table(["arm", "reflected", "P(solve), unreflected", "P(solve), reflected",
                      "P(unreflected > reflected)", "KS p"], rows), ""]


def scenario_section(scenario: Scenario, outcomes: list, bench: dict, target: str,
                     counts: dict | None = None) -> tuple[list[str], list[str]]:
    """The scenario's part of surrogate-search.md, and its disagreements with the real verdicts
    (`bench`: its real rounds, real_bench); `target`: the return its configs are scored by
    ("eval" or "train")."""
    found = by_choice(outcomes)
    threshold = THRESHOLDS[scenario.env_id]
    target = "evaluation return" if target == "eval" else "training return"
    md = [f"## {scenario.title}", "",
          f"Surrogate group {scenario.group}; each config scored by its surrogate {target} "
          f"({SCORE_DRAWS} draws); solves: a draw at or above {threshold:g}.", "",
          md_table(["choice", "search seeds", "wolves trained (median)",
                    f"chosen config's {target}, median [10th, 90th] over search seeds",
                    "P(solve), mean over search seeds [95% CI]", "searches whose config solves in half its draws",
                    "searches that drew a learner", "real: each search seed's config, mean held-out return"],
                   outcome_rows(scenario, found, bench, threshold)), ""]
    rows, disagree = comparison_rows(scenario, found, bench, counts)
    md += ["Comparisons: P(improvement) that the first choice's config scores higher than the "
           "second's, over search seeds (surrogate), and over held-out runs (real); yes/no when "
           "its 95% interval is clear of 0.5. They agree when they point the same way, and "
           "disagree when they point opposite ways and either one is decided.", "",
           md_table(["comparison", "surrogate P(improvement)", "real P(improvement)", "agree"], rows), ""]
    md += reflection_lines(scenario, found)
    return md, [f"{scenario.title}: {d}" for d in disagree]


SUMMARY_HEADING = "## Summary"
BOX_HEADING = "## The search or the box?"
AGREEMENT_HEADING = "## Agreement with the real verdicts"
BOX_QUESTION = "Is GWO's win on the paper's 2DRobot the search or the box?"


def _p_solve(found: dict, name: str) -> float:
    return float(np.mean([o.p_solve for o in found[name]]))


def box_lines(drawn: list) -> tuple[list[str], list[str]]:
    """The answer to BOX_QUESTION from the paper-2DRobot scenarios run (`drawn` as
    search_figure takes it), in one sentence (the summary) and in full: GWO's mean P(solve)
    unreflected and under both reflections, P(unreflected > reflected), random search's as
    the control, and GWO against random search on the surrogate beside the real verdict."""
    parts, moved, control_moved, versus, short = [], [], [], "", ""
    for scenario, outcomes, bench, _ in drawn:
        found = by_choice(outcomes)
        gwo = next((a.kind for a in scenario.arms if a.method == "gwo" and a.reflect is None
                    and a.fitness == "train" and a.kind + "-reflected" in found), None)
        if gwo is None or "random-reflected" not in found or "random" not in found:
            continue
        pois = {}
        for kind in (gwo, "random"):
            for suffix in ("-reflected", "-reflected-random"):
                pois[kind + suffix] = probability_of_improvement([o.score for o in found[kind]],
                                                                 [o.score for o in found[kind + suffix]])
        moved += [k for k in pois if k.startswith(gwo) and poi_verdict(pois[k]) in ("yes", "no")]
        control_moved += [k for k in pois if k.startswith("random") and poi_verdict(pois[k]) in ("yes", "no")]
        budget = scenario.title.split(" at ")[1].split(",")[0]
        p = {k: f"{_p_solve(found, k):.2f}" for k in (gwo, gwo + "-reflected", gwo + "-reflected-random", "random",
                                                      "random-reflected", "random-reflected-random")}
        parts.append(f"at {budget} ({METHOD_TEXT.get(gwo, gwo)}, {len(found[gwo])} search seeds) its config "
                     f"solves a mean {p[gwo]} of its surrogate trainings, {p[gwo + '-reflected']} with every "
                     f"coordinate reflected and {p[gwo + '-reflected-random']} with a random half (P(unreflected > "
                     f"reflected) {poi_text(pois[gwo + '-reflected'])} and "
                     f"{poi_text(pois[gwo + '-reflected-random'])}); random search's, the control, "
                     f"{p['random']}, {p['random-reflected']} and {p['random-reflected-random']}")
        if not short:
            short = (f"over {len(found[gwo])} search seeds at {budget}, reflecting GWO's cube takes its config's "
                     f"mean P(solve) from {p[gwo]} to {p[gwo + '-reflected']} (random search, the control: "
                     f"{p['random']} to {p['random-reflected']})")
        if not versus and (gwo, "random") in scenario.comparisons:
            poi = probability_of_improvement([o.score for o in found[gwo]], [o.score for o in found["random"]])
            real = comparison(bench, scenario.env_id, gwo, "random")
            versus = (f" On the surrogate GWO's config beats random search's at {budget} by P(improvement) "
                      f"{poi_text(poi)}: {poi_verdict(poi).split(' (')[0]}"
                      + ("" if real["missing"] else f" (the real round: {poi_text(real['poi'])})") + ".")
    if not parts:
        return [], []
    answer = "In part the box" if moved else "The search, as far as a surrogate of every stored training can tell"
    verdict = ("reflecting GWO's cube moves its outcome (" + ", ".join(f"`{k}`" for k in moved) + ")"
               if moved else "reflecting GWO's cube does not move its outcome beyond the noise of its search seeds")
    control = ("" if not control_moved else " The control moved too (" + ", ".join(f"`{k}`" for k in control_moved)
               + "): read the reflection with care.")
    caveat = ("The surrogate knows GWO's corner of the space poorly (it draws mostly failures at the real GWO "
              "configs that solve most held-out seeds; surrogate.md), so it underrates every config there, "
              "reflected or not.")
    summary = [f"- **{BOX_QUESTION}** {answer}: {short}, though the surrogate underrates the corner of the "
               "space where GWO's real configs sit (`results/tables/surrogate-search.md`).", ""]
    detail = [f"- **{BOX_QUESTION}** {answer}: {verdict}; " + "; ".join(parts) + "." + control + versus
              + " " + caveat, ""]
    return summary, detail


METHOD_TEXT = {"gwo": "GWO", "gwo-budget": "GWO on the budget schedule"}


def agreement_lines(counts: dict, disagreements: list[str]) -> list[str]:
    """How many real verdicts the surrogate's point the same way as, by agreement."""
    n = sum(counts.values())
    if not n:
        return ["- No real comparison has its held-out runs stored yet.", ""]
    return [f"- Of the {n} real comparisons with every held-out run stored, the surrogate's verdict "
            f"points the same way in {counts.get('yes', 0)}, the other way with one side decided in "
            f"{counts.get('**no**', 0)}"
            + (" (" + "; ".join(disagreements) + ")" if disagreements else "")
            + f", and the other way with neither decided in {counts.get('neither decides', 0)}.", ""]


SEARCH_PNG = "surrogate_search.png"


def search_figure(drawn: list, fig_dir) -> Path:
    """figures/surrogate_search.png: per scenario (`drawn`: (scenario, outcomes, bench, target)
    each), each choice's chosen-config score over its search seeds as a box and its points,
    and, where the real round ran it, each real search seed's config (mean held-out
    evaluation return) as a red diamond."""
    from reproduce.report.plotting import pyplot, save_figure

    plt = pyplot()
    fig, axes = plt.subplots(len(drawn), 1, figsize=(11, 3.6 * len(drawn)), squeeze=False)
    for ax, (scenario, outcomes, bench, target) in zip(axes[:, 0], drawn):
        found = by_choice(outcomes)
        names = [n for n in scenario.choices if n in found]
        values = [[o.score for o in found[n]] for n in names]
        ax.boxplot(values, positions=range(len(names)), widths=0.5, showfliers=False)
        label = "a real search seed's config (held-out mean)"
        for k, v in enumerate(values):
            offsets = (np.arange(len(v)) / max(len(v) - 1, 1) - 0.5) * 0.35
            ax.scatter(k + offsets, v, s=5, alpha=0.5, color="tab:blue", linewidths=0)
            real = bench.get((scenario.env_id, names[k])) or []
            means = config_means([r for r in real if r.retested])
            if means and target == "eval":
                ax.scatter([k] * len(means), means, marker="D", s=22, color="tab:red", zorder=3, label=label)
                label = None
        ax.set_xticks(range(len(names)), names, rotation=30, ha="right", fontsize=8)
        ax.set_ylabel(f"chosen config's {'evaluation' if target == 'eval' else 'training'} return")
        ax.set_title(scenario.title, fontsize=9)
        if ax.get_legend_handles_labels()[1]:
            ax.legend(fontsize=8, loc="lower right")
    path = Path(fig_dir) / SEARCH_PNG
    path.parent.mkdir(parents=True, exist_ok=True)
    return save_figure(fig, plt, path, "Tuners on the surrogate: the chosen config over search seeds")


def check_budget(task_budget: int, spent: dict, group: str) -> None:
    """ResultsError when the budget is beyond every stored search of the group: the tuners'
    paths past it lead where no real search went."""
    most = max(spent.values(), default=0)
    if task_budget > most:
        raise ResultsError(f"--budget-env-steps {task_budget:,} is larger than the data supports: "
                           f"the most any stored search of group {group} spent is {most:,} env steps")


def write_search(results="results", out_dir=None, names=None, methods=None, seeds: int = SEEDS,
                 budget: int | None = None, progress=None, fig_dir=None, workers: int = 1) -> Path:
    """Run the scenarios (all, or `names`), write each one's rows under
    RESULTS/surrogate/search/, surrogate-search.md into `out_dir` (default RESULTS/tables) and
    the figure into `fig_dir` (none when None), the searches over `workers` processes;
    returns the table's path. ResultsError for an
    unknown scenario, a group without wolves or a budget beyond the data."""
    from optimizer.space import SearchSpace
    from reproduce.studies.surrogate.data import load_samples
    from reproduce.studies.surrogate.model import fit

    results = Path(results)
    known = scenarios(results)
    unknown = sorted(set(names or ()) - {s.name for s in known})
    if unknown:
        raise ResultsError(f"unknown surrogate scenario {unknown[0]!r}; valid: {', '.join(s.name for s in known)}")
    chosen = [s for s in known if not names or s.name in names]
    space = SearchSpace.load()
    md = ["# Tuners on the surrogate, over many search seeds", "",
          "Written by `reproduce surrogate search`: each round of the tuner study (its env-step "
          "budget, pack, search kinds and selection rules), rerun on the surrogate of "
          "`reproduce surrogate fit` (reproduce/studies/surrogate/search.py), with search seeds "
          f"0 to {seeds - 1} per arm ({TPE_SEEDS} for TPE above 50 M env steps), and CMA-ES beside "
          "them as the black-box reference. A surrogate training draws its returns from the real "
          "trainings of a forest leaf; TPE runs without pruning (the surrogate has no learning "
          "curves). How far to trust each group: its leave-one-search-out fidelity, in "
          "surrogate.md. The rows are under `results/surrogate/search/`.", ""]
    disagreements: list[str] = []
    drawn: list = []
    counts: dict = {}
    store = results / "surrogate" / SEARCH_DIR
    samples: dict = {}  # group -> its trainings
    fits: dict = {}     # group -> its surrogates by return
    for scenario in chosen:
        task_budget = budget if budget is not None else scenario.budget
        if scenario.group not in samples:
            samples[scenario.group] = load_samples(results, scenario.group)
        group = samples[scenario.group]
        check_budget(task_budget, group.spent, scenario.group)
        if scenario.group not in fits:
            fits[scenario.group] = {"train": fit(group.x, group.train, scenario.group, "train")}
            if np.isfinite(group.eval).any():
                fits[scenario.group]["eval"] = fit(group.x, group.eval, scenario.group, "eval")
        surrogates = fits[scenario.group]
        task = Task(space, surrogates, task_budget, scenario.wolves)
        if budget is not None:
            scenario = _with_budget(scenario, budget)
        if progress:
            progress(f"{scenario.name}: {len(scenario.arms)} arms on {scenario.group}, "
                     f"{task_budget:,} env steps, score: {score_target(task)} return")
        outcomes = run_scenario(scenario, task, seeds, methods, progress, workers)
        store.mkdir(parents=True, exist_ok=True)
        write_text_atomic(store / f"{scenario.name}.csv", outcomes_csv(outcomes))
        bench = real_bench(results, scenario)
        lines, bad = scenario_section(scenario, outcomes, bench, score_target(task), counts)
        md += lines
        disagreements += bad
        drawn.append((scenario, outcomes, bench, score_target(task)))
    summary, detail = box_lines(drawn)
    not_run = ["- Not run: no paper-2DRobot scenario with its reflections was chosen.", ""]
    md = (md[:4] + [SUMMARY_HEADING, ""] + (summary or not_run) + [BOX_HEADING, ""] + (detail or not_run)
          + [AGREEMENT_HEADING, ""] + agreement_lines(counts, disagreements) + md[4:])
    out = Path(out_dir) if out_dir is not None else results / "tables"
    out.mkdir(parents=True, exist_ok=True)
    path = out / SEARCH_MD
    write_text_atomic(path, "\n".join(md).rstrip("\n") + "\n")
    if fig_dir is not None:
        search_figure(drawn, fig_dir)
    return path


def _with_budget(scenario: Scenario, budget: int) -> Scenario:
    from dataclasses import replace

    return replace(scenario, budget=budget, title=f"{scenario.title.split(' at ')[0]} at {budget:,} env steps "
                                                  f"(--budget-env-steps), {scenario.wolves} wolves a pack")
