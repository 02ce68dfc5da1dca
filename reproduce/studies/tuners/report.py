"""Which tuner finds a DDPG config that generalises, for the fewest env steps? The tuner
tuner study's artefacts (reproduce.studies.tuners.plan: GWO, random search and TPE, 3 search
seeds each, at an equal env-step budget N; each search's best config at N retrained on
held-out seeds), written from what reproduce.studies.tuners.results reads and compares:

* ``results/tables/tuners.md``: per env and method, the best fitness at N, the held-out
  evaluation (IQM with its CI over 3 search seeds x 5 held-out seeds, and the seeds that
  solve), the evaluations and pruned wolves within N and the env steps to a first wolf of
  fitness >= THRESHOLDS; then every search and every held-out run; then the verdicts;
* ``figures/tuners.png``: best fitness so far against env steps, a line per search seed,
  a colour per method (drawn by `reproduce figures`);
* the verdict lines that compare.md quotes (results.poi_lines);
* once any search of the second round (plan.ROUND2: GWO on the budget schedule,
  and the `--fitness eval` kinds, on MountainCar) is stored: its part of tuners.md (its
  searches, verdicts, GWO's a at its last pack, the Spearman of the two fitnesses, the
  random-search check, and the sentence on how to tune DDPG with this code that README
  quotes from compare.md, reproduce.studies.tuners.verdicts), its panel of tuners.png,
  and ``figures/fitness_proxy.png`` (reproduce.studies.tuners.fitness_proxy);
* the paper-obs part (plan.PAPER_OBS: random search and TPE on the paper's own
  2DRobot at 160 M env steps, against the stored paper-scale GWO search read at the same
  budget): its searches, how many wolves learn and where the learners sit
  (reproduce.studies.tuners.results), each arm's best config at N beside GWO's learners'
  span, its verdicts, the paragraph on what they mean for the
  paper's claim (reproduce.studies.tuners.verdicts), and ``figures/tuners_paper_obs.png``
  (each arm's best fitness so far against env steps, and every held-out seed of each arm's
  best config at its mean evaluation return, filled where the seed solves); its random
  search's and TPE's best wolves by evaluation return are configs of their own
  (plan.TunerPlan.selections, `random-by-eval`), compared with GWO's;
* the 20 M round on the paper's own 2DRobot (plan.PAPER_OBS_20M: every tuner under both
  fitnesses, 3 search seeds): each search with its learners by evaluation return, each config
  on its held-out seeds, its verdicts, the 160 M round's configs beside them, and
  ``figures/tuners_paper_obs_20m.png`` (each search's best evaluation return so far against
  env steps, and every held-out seed of each config);
* MountainCar's searches with 3 trainings per wolf (plan.MC_X3), against the first two
  rounds' random searches.

Every search is read at exactly N env steps: its evaluations in generation order
((iteration, wolf)) that fit in N, as compare.md reads the small searches. A search that
has not completed, or a held-out run without its protocol evaluation, is marked as such.

    python -m reproduce.studies.tuners.report [--results results] [--out DIR] [--if-stored]
                                                      (make tuners; DIR/tuners.md)
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from reproduce.report.markdown import and_list, md_table
from reproduce.report.plotting import save_figure
from reproduce.results.stats import iqm, share_text, stratified_bootstrap_ci
from reproduce.results.tree import ResultsError, SearchLog, published
from reproduce.studies.tuners.fitness_proxy import (
    both_returns,
    evaluation_share,
    proxy_figure,
    same_draws,
    spearman,
)
from reproduce.studies.tuners.plan import FULL, MC_X3, PAPER_OBS, PAPER_OBS_20M, ROUND2, TunerPlan, kind_title
from reproduce.studies.tuners.results import (
    COLOURS,
    METHOD_NAMES,
    THRESHOLDS,
    TunerResult,
    any_stored,
    caveat,
    env_note,
    eval_steps_to,
    finished_within,
    held_out_scores,
    load_round,
    per_seed,
    poi_lines,
    solve_counts,
    steps_text,
)
from reproduce.studies.tuners.verdicts import (
    CLAIM_HEAD,
    METHODS_20M,
    RECOMMENDATION_HEADING,
    paper_claim_20m,
    paper_claim_lines,
    recommendation,
)


def method_row(env_id: str, method: str, results_: list[TunerResult], plan: TunerPlan) -> list[str]:
    n = plan.budget_env_steps
    bests = [r.best_at(n) for r in results_]
    scores, missing = held_out_scores(results_)
    expected = len(results_) * len(plan.held_out_seeds)
    if len(scores) == expected and expected:
        lo, hi = stratified_bootstrap_ci(scores)
        held = f"{iqm(scores):.2f} [{lo:.2f}, {hi:.2f}]" if expected > 1 else f"{iqm(scores):.2f}"
        solves = share_text(*solve_counts(results_))
    else:
        held = f"**not evaluated** ({len(scores)} of {expected} runs)"
        solves = "n/a"
    states = {r.state(n) for r in results_}
    done = "completed" if states == {"completed"} else "; ".join(
        f"s{r.search.seed}: {r.state(n)}" for r in results_ if r.state(n) != "completed")
    return [METHOD_NAMES[method], done, per_seed([b[0] for b in bests]), held, solves,
            " / ".join(f"{b[1]} ({r.pruned_within(n)})" for b, r in zip(bests, results_)),
            " / ".join(steps_text(r.steps_to(THRESHOLDS[env_id], n)) if np.isfinite(b[0]) else "n/a"
                       for b, r in zip(bests, results_))]


def tuners_markdown(results, plan: TunerPlan = FULL, bench: dict | None = None,
                    round2: TunerPlan = ROUND2, paper_obs: TunerPlan = PAPER_OBS,
                    paper_obs_20m: TunerPlan = PAPER_OBS_20M, mc_x3: TunerPlan = MC_X3) -> str:
    """tuners.md; `bench`: the round as load_round read it (read here if None); the
    `round2` plan's part follows once any of its searches is stored, then the `paper_obs`
    plan's once any of its arms is (its GWO arm is a search stored before it), then the
    `paper_obs_20m` plan's and the `mc_x3` plan's, each once any of its searches is."""
    pub = published()
    bench = load_round(results, plan) if bench is None else bench
    n = plan.budget_env_steps
    md = ["# Which tuner? GWO against random search and TPE at equal env steps", "",
          f"Generated by `python -m reproduce.studies.tuners.report` (`make tuners`) from "
          f"`{Path(results) / 'search'}/<env>/tuners/` and `{Path(results) / 'runs'}/<env>/tuners/`. "
          f"Each method tunes the space of `optimizer/space.toml` with packs (batches) of "
          f"{plan.wolves} wolves for N = {n:,} env steps (`--budget-env-steps`), uncapped, from "
          f"search seeds {', '.join(map(str, plan.search_seeds))}; every search is read at exactly "
          "N env steps (its evaluations in (iteration, wolf) order that fit in N). Each "
          "search's best wolf at N is trained again with held-out seeds "
          f"{plan.held_out_seeds[0]}-{plan.held_out_seeds[-1]} (no search used them) and evaluated "
          "with the protocol (30 noiseless episodes of 500 steps from fixed start states); a "
          "seed solves when at least half of its episodes succeed. Thresholds for \"env steps "
          "to fitness\": " + ", ".join(f"{pub[e]['name']} {THRESHOLDS[e]:g}" for e in plan.envs)
          + " (about half the paper-scale GWO search's best fitness). Per-seed values are "
          "s" + " / s".join(map(str, plan.search_seeds)) + "; returns and fitnesses to 2 "
          "decimals (a MountainCar policy that barely moves scores a few hundredths below 0)."]
    md += env_sections(bench, plan, pub, "##")
    md += ["", "## Verdicts", ""] + poi_lines(bench, pub, plan) + ["", caveat(plan), ""]
    second = load_round(results, round2)
    if any_stored(second):
        md += round2_markdown({**bench, **second}, pub, round2)
    third = load_round(results, paper_obs, with_selections=True)
    if any_stored(third):
        md += paper_obs_markdown(third, pub, paper_obs, [(plan, bench), (round2, {**bench, **second})])
    fourth = load_round(results, paper_obs_20m, with_selections=True)
    if any_stored(fourth):
        md += paper_obs_20m_markdown(fourth, pub, paper_obs_20m, (paper_obs, third))
    fifth = load_round(results, mc_x3)
    if any_stored(fifth):
        md += mc_x3_markdown({**bench, **second, **fifth}, pub, mc_x3)
    return "\n".join(md)


def paper_obs_20m_markdown(bench: dict, pub: dict, plan: TunerPlan = PAPER_OBS_20M,
                           reference: tuple | None = None) -> list[str]:
    """The 20 M round on the paper's own 2DRobot: search by search (searches_table), each
    config on its held-out seeds (env_sections), the verdicts, and beside them the 160 M
    round's configs (`reference`: (plan, bench with its selections), reference_rows)."""
    n = plan.budget_env_steps
    kinds = ", ".join(f"`{k}`" for k in plan.kind_names())
    md = ["", "# The paper's own 2DRobot at 20 M env steps: every tuner and fitness over search seeds", "",
          f"Every tuner on {', '.join(plan.envs)} with the paper's observation (no `--set`), N = {n:,} env "
          f"steps, batches of {plan.wolves} wolves, uncapped, search seeds "
          f"{', '.join(map(str, plan.search_seeds))}, under `search/<env>/{plan.directory}/`: {kinds}. "
          "`-x3` trains each wolf 3 times (`--fitness-seeds 3`; its returns are the means of the 3). "
          "Random search's best wolf by evaluation return (`random-by-eval`) is a second config of each "
          "of its searches: random search draws the same wolves whatever it maximises, so it stands for "
          "random search under the eval fitness; its \"best fitness at N\" is that evaluation return. "
          f"Each config is trained again with held-out seeds {plan.held_out_seeds[0]}-"
          f"{plan.held_out_seeds[-1]} (no search used them) into `runs/<env>/{plan.directory}/` and "
          "evaluated with the protocol."]
    md += round_body(bench, plan, pub, "the paper's own 2DRobot at 20 M env steps")
    if reference is not None:
        md += reference_rows(*reference, pub)
    configs = [r for rs in bench.values() for r in rs]
    searched = [r for r in configs if not r.search.stored]
    claim = paper_claim_20m(bench, pub, plan) or (
        CLAIM_HEAD + f"Not known yet from this round: {sum(r.completed for r in searched)} of {len(searched)} "
        f"searches completed, {sum(r.retested for r in configs)} of {len(configs)} configs retested on held-out seeds.")
    md += ["", "## What the round answers", "", "- " + claim,
           "- " + recommendation(bench, pub, plan, METHODS_20M)]
    return md + [""]


def searches_table(bench: dict, plan: TunerPlan, env_id: str, pub: dict) -> list[str]:
    """One env's searches of the plan, a row each: its state, its finished wolves within N,
    its best fitness, the env steps to its first wolf whose evaluation return is above the
    env's threshold, and how many are (k of n, Wilson interval); "n/a" in the last three
    while a search has no finished wolf within N."""
    n, threshold, rows = plan.budget_env_steps, THRESHOLDS[env_id], []
    for kind in plan.kind_names():
        for r in bench.get((env_id, kind), []):
            if r.log is None:
                rows.append([f"`{r.search.name}`", kind_title(kind), "not run"] + ["n/a"] * 4)
                continue
            got = finished_within(r.log, n)
            best, _ = r.best_at(n)
            above = got.eval_above(threshold)
            rows.append([f"`{r.search.name}`", kind_title(kind), r.state(n), f"{got.n} ({got.pruned})",
                         f"{best:.2f}" if got.n else "n/a",
                         steps_text(eval_steps_to(r.log, threshold, n)) if got.n else "n/a",
                         "not recorded" if above is None else share_text(above, got.n, digits=1)])
    return ["", f"## {pub[env_id]['name']}{env_note(plan, env_id)}: the searches", "",
            md_table(["search", "method", "state", "finished wolves within N (pruned)",
                      "best fitness within N", f"env steps to the first evaluation return above {threshold:g}",
                      f"wolves with evaluation return above {threshold:g} (k of n) [95% CI]"], rows).rstrip("\n")]


def reference_rows(plan: TunerPlan, bench: dict, pub: dict) -> list[str]:
    """The 160 M round's configs (one search seed each, its selections included) as reference
    rows: held-out evaluation IQM, solves, and the search's wolves by evaluation return."""
    n, rows = plan.budget_env_steps, []
    for env_id in plan.envs:
        threshold = THRESHOLDS[env_id]
        for kind in plan.config_kinds():
            for r in bench.get((env_id, kind), []):
                scores, _ = held_out_scores([r])
                held = (f"{iqm(scores):.2f}" if r.retested else "**not evaluated**")
                solves = share_text(*solve_counts([r])) if r.retested else "n/a"
                got = finished_within(r.log, n) if r.log is not None else None
                above = got.eval_above(threshold) if got is not None else None
                rows.append([kind_title(kind), f"`{r.search.key}`", held, solves,
                             "not recorded" if above is None else share_text(above, got.n, digits=1)])
    if not rows:
        return []
    return ["", f"## Beside it: the {n / 1e6:g} M round's configs (one search seed each)", "",
            f"Its verdicts are in its own part above; its held-out seeds are {plan.held_out_seeds[0]}-"
            f"{plan.held_out_seeds[-1]}. The stored paper-scale GWO search does not record the "
            "evaluation return.", "",
            md_table(["config", "search", "held-out evaluation IQM", "held-out solves (k of n) [95% CI]",
                      f"wolves within N with evaluation return above {THRESHOLDS[plan.envs[0]]:g} (k of n) [95% CI]"],
                     rows).rstrip("\n")]


def mc_x3_markdown(bench: dict, pub: dict, plan: TunerPlan = MC_X3) -> list[str]:
    """The MountainCar searches with several trainings per wolf: search by search, each config
    on its held-out seeds, and the verdicts against the first two rounds' random searches
    (`bench`: this plan's searches with theirs merged in)."""
    k = plan.kinds()[0][3]
    md = ["", f"# MountainCar: {k} trainings per wolf", "",
          f"Random search tuned for evaluation return with each wolf trained {k} times (`--fitness-seeds "
          f"{k}`; its fitness is the mean of the {k} evaluation returns), with the first rounds' space, "
          f"packs of {plan.wolves}, N = {plan.budget_env_steps:,} env steps (the {k} trainings all "
          f"count), search seeds {', '.join(map(str, plan.search_seeds))} and held-out seeds "
          f"{plan.held_out_seeds[0]}-{plan.held_out_seeds[-1]}; compared with the random searches "
          "of one training per wolf under either fitness."]
    return md + round_body(bench, plan, pub, f"{k} trainings per wolf") + [""]


def round_body(bench: dict, plan: TunerPlan, pub: dict, what: str) -> list[str]:
    """A round's searches (searches_table), each config on its held-out seeds (env_sections)
    and its verdicts, headed "Verdicts (`what`)", with what its search seeds can say."""
    md = [line for env_id in plan.envs for line in searches_table(bench, plan, env_id, pub)]
    md += env_sections(bench, plan, pub, "##", ": each config on its held-out seeds")
    return md + ["", f"## Verdicts ({what})", ""] + poi_lines(bench, pub, plan) + ["", caveat(plan)]


def env_sections(bench: dict, plan: TunerPlan, pub: dict, level: str, heading: str = "") -> list[str]:
    """Per env of the plan: the table of its kinds of config (its search kinds and their
    selections), then every search and its held-out runs (headings at `level`, the env's
    name followed by `heading`)."""
    n = plan.budget_env_steps
    md: list[str] = []
    header = ["method", "searches", "best fitness at N", "held-out evaluation IQM [95% CI]",
              "held-out solves (k of n) [95% CI]", "evaluations within N (pruned)",
              "env steps to fitness >= threshold"]
    for env_id in plan.envs:
        md += ["", f"{level} {pub[env_id]['name']}{env_note(plan, env_id)}{heading}", ""]
        md.append(md_table(header, [method_row(env_id, m, bench.get((env_id, m), []), plan)
                                    for m in plan.config_kinds() if (env_id, m) in bench]))
        rows = []
        for m in plan.config_kinds():
            for r in bench.get((env_id, m), []):
                best, _ = r.best_at(n)
                k = r.log.best_index_within(n, r.column) if r.log is not None else None
                where = "-" if k is None else f"{r.log.rows[k]['iteration']}:{r.log.rows[k]['wolf']}"
                if r.held_out is None:
                    held = "not trained"
                else:
                    solved = set(r.held_out.solved_seeds())
                    held = ", ".join(
                        f"s{seed}: " + ("not evaluated" if not np.isfinite(v) else
                                        (f"**{v:.2f}**" if seed in solved else f"{v:.2f}"))
                        for seed, v in zip(r.held_out.runs.seeds, r.held_out.scores()))
                total = r.log.env_steps if r.log is not None else None
                rows.append([f"`{r.search.key}`" + (f" by {r.column}" if r.search.select else ""), r.state(n),
                             "-" if total is None else f"{total:,}", f"{best:.2f}" if np.isfinite(best) else "n/a",
                             where, held])
        md += ["", "Every search and its held-out runs (evaluation return per held-out seed; "
               "bold: the seed solves):", ""]
        md.append(md_table(["search", "state", "env steps (all)", "best fitness at N",
                            "best wolf at N (iteration:wolf)", "held-out evaluation per seed"], rows))
    return md


def last_move_a(log: SearchLog) -> tuple[int, float] | None:
    """(k, a): a GWO search's last evaluated pack, iteration k, and the exploration factor
    of the move that made it (the move after iteration k - 1): 2 - 2(k - 1)/T under the
    iterations schedule, 2(1 - S/N) under the budget schedule (S: the env steps of
    iterations 0 .. k - 2); None before a pack was moved or without rows."""
    from optimizer.gwo import budget_exploration_factor

    settings = log.settings if log is not None else {}
    if settings.get("method") != "gwo" or not len(log.rows):
        return None
    k = int(max(log.iterations))
    if k < 1:
        return None
    if settings.get("schedule") == "budget":
        spent = sum(float(r["env_steps"] or 0) for r in log.rows if int(r["iteration"]) < k - 1)
        return k, budget_exploration_factor(spent, settings["budget_env_steps"])
    return k, 2.0 - (k - 1) * 2.0 / settings["iterations"]


def round2_markdown(bench: dict, pub: dict, plan: TunerPlan = ROUND2) -> list[str]:
    """The second round's part of tuners.md: its searches, GWO's last a in both rounds, how
    well the paper's fitness ranks wolves by evaluation (Spearman), the random-search check
    (the same wolves under either fitness), the second round's verdicts and the sentence
    they give on how to tune."""
    md = ["", "# Second round: GWO on the budget schedule, and every method tuned for evaluation "
          "return", "", f"The same space, packs of {plan.wolves}, N = {plan.budget_env_steps:,} env "
          f"steps, search seeds and held-out seeds as the first round, on "
          + ", ".join(pub[e]["name"] for e in plan.envs) + ". `gwo-budget` runs GWO's exploration "
          "factor a = 2(1 - S/N) over the env steps S spent (`--schedule budget`), the budget "
          "ending the search; the `-eval` kinds score a wolf by the mean return of 10 noiseless "
          "episodes of 500 steps after its training (`--fitness eval`; start seeds 4,000,000 + k, "
          "not the protocol's), so their \"best fitness\" is that return. Every wolf of these "
          "searches records both returns."]
    md += env_sections(bench, plan, pub, "##")
    for env_id in plan.envs:
        name = pub[env_id]["name"]
        md += ["", f"## {name}: GWO's exploration factor at its last evaluated pack", ""]
        for kind in ("gwo", *[k for k in plan.kind_names() if k.startswith("gwo")]):
            for r in bench.get((env_id, kind), []):
                got = last_move_a(r.log) if r.log is not None else None
                moved = ("no pack moved yet" if got is None else
                         f"iteration {got[0]}'s pack, moved with a = {got[1]:.2f}")
                md.append(f"- `{r.search.key}` ({r.search.schedule or 'iterations'} schedule): {moved}"
                          + ("" if r.completed else f" ({r.state(plan.budget_env_steps)})"))
        points = proxy_points(bench, env_id, plan)
        x = np.concatenate([v[0] for v in points.values()]) if points else np.zeros(0)
        y = np.concatenate([v[1] for v in points.values()]) if points else np.zeros(0)
        md += ["", f"## {name}: the paper's fitness as a proxy for evaluation", "",
               f"Spearman rank correlation between `train_return` and `eval_return` over the "
               f"{len(x)} distinct finished wolves that record both (a wolf two searches share, "
               "such as a first pack, counted once: " + ", ".join(
                   f"{METHOD_NAMES[k]}: {len(v[0])}" for k, v in points.items()) + "): "
               + (f"{spearman(x, y):.2f}" if len(x) >= 3 else "n/a (fewer than 3 wolves)")
               + " (`figures/fitness_proxy.png`). Searches still running are included as far as "
                 "they have gone."]
        wolves, share, most = evaluation_share(r.log for k in plan.kind_names()
                                               for r in bench.get((env_id, k), []))
        if wolves:
            md += ["", f"The evaluation (10 episodes, compile included) took {100 * share:.1f}% of "
                   f"the wall time of the {wolves} finished wolves of these searches, at most "
                   f"{100 * most:.1f}% of one wolf's."]
        md += ["", f"## {name}: random search draws the same wolves under either fitness", ""]
        for r in bench.get((env_id, "random-eval"), []):
            first = next((t for t in bench.get((env_id, "random"), []) if t.search.seed == r.search.seed), None)
            check = same_draws(r.log, first.log if first is not None else None)
            md.append(f"- `{r.search.key}`'s `train_return` against `tuners/random-s{r.search.seed}`'s "
                      f"fitness: {check.text()}")
    md += ["", "## Verdicts (second round)", ""] + poi_lines(bench, pub, plan) + ["", caveat(plan), ""]
    md += [f"## {RECOMMENDATION_HEADING}", "", "- " + recommendation(bench, pub, plan), ""]
    return md


def paper_obs_markdown(bench: dict, pub: dict, plan: TunerPlan = PAPER_OBS, earlier=()) -> list[str]:
    """The paper-obs part of tuners.md: random search and TPE on the paper's own 2DRobot at the
    budget where the stored GWO search found its learners, that search read at the same
    budget: the searches, how many wolves learn (Wilson intervals), where the learners sit
    in the space, the held-out verdicts, and what they mean for the paper's claim beside the
    tuner study's rounds in `earlier` ((plan, bench) pairs; paper_claim)."""
    n, stored = plan.budget_env_steps, ", ".join(f"`{k}`" for k in plan.stored.values())
    md = ["", "# The paper's own 2DRobot: random search and TPE at the budget where GWO found "
          "its learners", "", f"Random search and TPE on {', '.join(plan.envs)} with the "
          f"paper's observation (no `--set`), N = {n:,} env steps, batches of {plan.wolves} "
          f"wolves, search seed {', '.join(map(str, plan.search_seeds))}, uncapped, the paper's "
          f"fitness (the training's mean return), under `search/<env>/{plan.directory}/`. The GWO "
          f"arm is the stored paper-scale search {stored} read at the same N (its evaluations "
          "in (iteration, wolf) order that fit in N); it is not run again. Each arm's best "
          f"config at N is trained again with held-out seeds {plan.held_out_seeds[0]}-"
          f"{plan.held_out_seeds[-1]} (no search used them) into `runs/<env>/{plan.directory}/`."]
    md += env_sections(bench, plan, pub, "##")
    for env_id in plan.envs:
        name, threshold = pub[env_id]["name"] + env_note(plan, env_id), THRESHOLDS[env_id]
        rows, found = [], {}
        for kind in plan.kind_names():
            for r in bench.get((env_id, kind), []):
                if r.log is None:
                    rows.append([METHOD_NAMES[kind], "not run", "n/a", "n/a"])
                    continue
                got = finished_within(r.log, n)
                found[kind] = got
                evals = got.eval_above(threshold)
                rows.append([METHOD_NAMES[kind], f"{got.n} ({got.pruned})",
                             *(share_text(got.above(t), got.n, digits=1) for t in (0.0, threshold)),
                             "not recorded" if evals is None else
                             share_text(evals, got.n, digits=1)])
        md += ["", f"## {name}: how many wolves learn within N", "",
               md_table(["method", "finished wolves within N (pruned)", "fitness above 0 (k of n) [95% CI]",
                         f"fitness above {threshold:g} (k of n) [95% CI]",
                         f"evaluation return above {threshold:g} (k of n) [95% CI]"], rows).rstrip("\n"),
               "", _eval_return_note(found)]
        md += ["", f"## {name}: where the learners sit (fitness above {threshold:g})", ""]
        spans = {k: got.ranges(threshold) for k, got in found.items()}
        spans = {k: v for k, v in spans.items() if v is not None}
        if not found:
            md.append("No arm has a wolf within N yet.")
            continue
        space = next(iter(found.values())).log.search_space()
        texts = [(lambda v: f"{int(v)}") if p.kind in ("int", "log-int", "int-pair") else (lambda v: f"{v:.4g}")
                 for p in space.dim_params]
        if spans:
            header = ["hyperparameter", "searched"] + [
                f"{METHOD_NAMES[k]} ({found[k].above(threshold)} learners)" for k in spans]
            body = [[dim, f"{text(p.low)} to {text(p.high)}"]
                    + [f"{text(lo[i])} to {text(hi[i])}" for lo, hi in spans.values()]
                    for i, (dim, p, text) in enumerate(zip(space.dim_names, space.dim_params, texts))]
            md.append(md_table(header, body).rstrip("\n"))
        else:
            md.append("No arm has a wolf above the threshold within N yet.")
        md += best_configs_section(bench, plan, env_id, name, found, spans.get("gwo"), space.dim_names, texts)
    md += ["", "## Verdicts (the paper's own 2DRobot)", ""] + poi_lines(bench, pub, plan)
    md += ["", "One search seed per arm. Random search's wolves are iid draws of the space, so its "
           "count above a threshold, with its Wilson interval, bounds the share of uniform draws "
           "that learn; GWO's and TPE's wolves are not independent, so theirs describe one search "
           "each. The held-out verdicts compare one config per arm over "
           f"{len(plan.held_out_seeds)} seeds each: they say which config is better, not how "
           "each method does over search seeds."]
    return md + paper_claim_lines(bench, pub, plan, earlier) + [""]


def _eval_return_note(found: dict) -> str:
    """What the learner table's two returns measure, with the evaluation's episodes as the
    searches that record it ran them."""
    from reproduce.run.evaluate import PROTOCOL_TIME_STEPS

    episodes = sorted({got.log.settings.get("fitness_episodes") for got in found.values()
                       if got.eval_return is not None} - {None})
    count = " or ".join(map(str, episodes)) or "the"
    unrecorded = [METHOD_NAMES[k] for k, got in found.items() if got.eval_return is None]
    return ("Fitness is the training's mean return, on the scale of each wolf's own episode length "
            f"(2DRobot's reward is at most +1 a step); the evaluation return is the mean of {count} "
            f"noiseless episodes of {PROTOCOL_TIME_STEPS} steps after the training, on one scale "
            "for every wolf, which the searches made since `--fitness` existed record"
            + (f" (not the stored {and_list(unrecorded)} search{'es' if len(unrecorded) > 1 else ''})"
               if unrecorded else "") + ".")


def best_configs_section(bench: dict, plan: TunerPlan, env_id: str, name: str, found: dict,
                         gwo_span, dims, texts) -> list[str]:
    """Each arm's best config at N (the one its held-out runs train), per dimension of the
    space, with its held-out solves, and how many of its dimensions lie inside the span of
    GWO's learners (`gwo_span`, Learners.ranges; None: GWO has none): whether a config that
    learns needs GWO's corner. `dims` and `texts`: the space's dimension names and a
    formatter for each."""
    n, values, header = plan.budget_env_steps, [], ["hyperparameter"]
    for kind, got in found.items():
        k = got.log.best_index_within(n)
        if k is None:
            continue
        values.append((kind, got.log.dim_values([k])[0]))
        results_ = bench.get((env_id, kind), [])
        solved, runs = solve_counts(results_)
        so_far = "" if got.log.completed else " so far, search not completed"
        header.append(f"{METHOD_NAMES[kind]} (fitness {got.log.fitness[k]:.2f}{so_far}; "
                      + (f"solves {solved} of {runs} held-out)" if runs else "held-out runs not evaluated)"))
    if not values:
        return []
    body = [[dim] + [texts[i](v[i]) for _, v in values] for i, dim in enumerate(dims)]
    md = ["", f"## {name}: each arm's best config at N", "", md_table(header, body).rstrip("\n")]
    if gwo_span is not None:
        lo, hi = gwo_span
        inside = [f"{METHOD_NAMES[kind]} {int(np.sum((v >= lo) & (v <= hi)))} of {len(dims)}"
                  for kind, v in values]
        md += ["", "Dimensions inside the span of GWO's learners (the table above): " + ", ".join(inside) + "."]
    return md


def proxy_points(bench: dict, env_id: str, plan: TunerPlan = ROUND2) -> dict:
    """{kind: (train_return, eval_return)} of the distinct finished wolves of the plan's
    searches on `env_id` that record both, each wolf once (with the first kind that trained
    it, in the plan's order); kinds without any left out."""
    seen: set = set()
    points = {}
    for kind in plan.kind_names():
        pairs = []
        for r in bench.get((env_id, kind), []):
            for key, pair in both_returns(r.log).items():
                if key not in seen:
                    seen.add(key)
                    pairs.append(pair)
        if pairs:
            arr = np.array(pairs, dtype=float)
            points[kind] = (arr[:, 0], arr[:, 1])
    return points


def fitness_proxy_figure(results, out_dir: Path, plt, names: dict, plan: TunerPlan = ROUND2) -> Path | None:
    """fitness_proxy.png: eval_return against train_return of every wolf that records both;
    None when no such wolf is stored."""
    bench = load_round(results, plan)
    points = {names[e]: proxy_points(bench, e, plan) for e in plan.envs}
    points = {e: p for e, p in points.items() if p}
    if not points:
        return None
    fig = proxy_figure(points, plt, METHOD_NAMES, COLOURS)
    return save_figure(fig, plt, Path(out_dir) / "fitness_proxy.png",
                       "The paper's fitness against the evaluation's, one point per wolf",
                       title_size=10)


def write_tuners(results, out_dir=None, plan: TunerPlan = FULL, bench: dict | None = None) -> Path:
    bench = load_round(results, plan) if bench is None else bench
    if not any_stored(bench):
        raise ResultsError(f"no tuner study search under {Path(results) / 'search'}/<env>/tuners/ "
                           "(run: reproduce rerun --stages tuners)")
    out_dir = Path(out_dir) if out_dir is not None else Path(results) / "tables"
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / "tuners.md"
    path.write_text(tuners_markdown(results, plan, bench))
    return path


def tuners_figure(results, out_dir: Path, plt, names: dict, plan: TunerPlan = FULL,
                  round2: TunerPlan = ROUND2) -> Path | None:
    """tuners.png: a panel per env of `plan`, then, once any of its searches is stored, a
    panel per env of the `round2` plan; None when no tuner-study search is stored."""
    bench = load_round(results, plan)
    if not any_stored(bench):
        return None
    second = load_round(results, round2)
    panels = [(env_id, plan, bench, "") for env_id in plan.envs]
    if any_stored(second):
        panels += [(env_id, round2, second, ", second round") for env_id in round2.envs]
    n = plan.budget_env_steps
    fig, axes = plt.subplots(1, len(panels), figsize=(6.5 * len(panels), 4.6), squeeze=False)
    for ax, (env_id, p, found, note) in zip(axes[0], panels):
        _draw_panel(ax, found, env_id, p)
        ax.set(title=names[env_id] + env_note(p, env_id) + note)
    return save_figure(fig, plt, Path(out_dir) / "tuners.png",
                       f"Tuners at equal env steps: best fitness so far, one line per search seed "
                       f"(dashed: the budget, {n:,} env steps; dotted: the threshold)")


def paper_obs_figure(results, out_dir: Path, plt, names: dict, plan: TunerPlan = PAPER_OBS) -> Path | None:
    """tuners_paper_obs.png: the paper-obs round's arms on the paper's own 2DRobot, best fitness so far
    against env steps (GWO: the stored search, up to N); None when no arm is stored."""
    bench = load_round(results, plan, with_selections=True)
    if not any_stored(bench):
        return None
    fig, axes = plt.subplots(len(plan.envs), 2, figsize=(15, 5.6 * len(plan.envs)), squeeze=False)
    for (ax, ax_held), env_id in zip(axes, plan.envs):
        _draw_panel(ax, bench, env_id, plan)
        ax.set(title=f"{names[env_id]}{env_note(plan, env_id)}: best fitness so far, one search per method")
        draw_held_out(ax_held, bench, env_id, plan)
        ax_held.set_title("Each best config at N on held-out seeds: mean return of its protocol evaluation",
                          fontsize=10)
    return save_figure(fig, plt, Path(out_dir) / "tuners_paper_obs.png",
                       f"GWO, random search and TPE on the paper's own observation (dashed: N = "
                       f"{plan.budget_env_steps / 1e6:g} M env steps; dotted: the fitness threshold; "
                       "filled: the seed solves, hollow: it does not)",
                       title_size=10)


def paper_obs_20m_figure(results, out_dir: Path, plt, names: dict, plan: TunerPlan = PAPER_OBS_20M) -> Path | None:
    """tuners_paper_obs_20m.png: the 20 M round on the paper's own 2DRobot, each search's best
    evaluation return so far against env steps (a line per search seed, a colour per kind),
    and every held-out seed of each config; None when none of its searches is stored."""
    bench = load_round(results, plan, with_selections=True)
    if not any_stored(bench):
        return None
    fig, axes = plt.subplots(len(plan.envs), 2, figsize=(15, 6.4 * len(plan.envs)), squeeze=False)
    for (ax, ax_held), env_id in zip(axes, plan.envs):
        _draw_panel(ax, bench, env_id, plan, column="eval_return")
        ax.set(title=f"{names[env_id]}{env_note(plan, env_id)}: best evaluation return so far")
        draw_held_out(ax_held, bench, env_id, plan)
        ax_held.set_title("Each config on held-out seeds: mean return of its protocol evaluation", fontsize=10)
    return save_figure(fig, plt, Path(out_dir) / "tuners_paper_obs_20m.png",
                       f"Every tuner and fitness on the paper's own observation, a line per search seed, "
                       f"{len(plan.search_seeds)} each (dashed: N = {plan.budget_env_steps / 1e6:g} M env steps; "
                       "dotted: the threshold; filled: the seed solves, hollow: it does not)", title_size=10)


def held_out_points(bench: dict, env_id: str, plan: TunerPlan) -> dict:
    """Per kind of config whose held-out runs are all evaluated: (held-out seeds, mean
    evaluation return per seed, whether each seed solves), over its searches in order."""
    points = {}
    for kind in plan.config_kinds():
        done = [r for r in bench.get((env_id, kind), []) if r.retested]
        if not done:
            continue
        seeds, solves = [], []
        for r in done:
            solved = set(r.held_out.solved_seeds())
            seeds += r.held_out.runs.seeds
            solves += [s in solved for s in r.held_out.runs.seeds]
        points[kind] = (np.array(seeds), np.concatenate([r.held_out.scores() for r in done]), np.array(solves))
    return points


def draw_held_out(ax, bench: dict, env_id: str, plan: TunerPlan) -> None:
    """Every held-out seed of each kind's config: its mean evaluation return against the seed,
    a colour per kind, filled where the seed solves; a kind not yet retested says so."""
    points = held_out_points(bench, env_id, plan)
    offsets = np.linspace(-0.3, 0.3, max(len(plan.config_kinds()), 1))
    for off, kind in zip(offsets, plan.config_kinds()):
        if kind not in points:
            if bench.get((env_id, kind)):
                ax.plot([], [], " ", label=f"{METHOD_NAMES[kind]}: held-out runs not evaluated")
            continue
        seeds, scores, solves = points[kind]
        ax.scatter(seeds + off, scores, s=28, edgecolors=COLOURS[kind], linewidths=1.2,
                   facecolors=[COLOURS[kind] if ok else "none" for ok in solves])
        ax.scatter([], [], s=28, color=COLOURS[kind],  # the legend's marker, filled whatever seed comes first
                   label=f"{METHOD_NAMES[kind]}: solves {int(solves.sum())} of {len(solves)}")
    ax.set(xlabel="held-out seed", ylabel="mean evaluation return")
    ax.set_xlim(plan.held_out_seeds[0] - 0.5, plan.held_out_seeds[-1] + 0.5)
    ax.xaxis.get_major_locator().set_params(integer=True)
    ax.grid(alpha=0.3)
    if not points:
        ax.set_yticks([])
        ax.text(0.5, 0.5, "no config's held-out runs are evaluated yet", transform=ax.transAxes, ha="center")
    labels = len(ax.get_legend_handles_labels()[0])
    if labels > 3:  # under the panel, two columns
        ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.15), ncol=2)
    elif labels:  # below the points, which fill the panel's width
        low, high = ax.get_ylim()
        ax.set_ylim(low - 0.3 * (high - low), high)
        ax.legend(fontsize=8, loc="lower center", ncol=labels)


def _draw_panel(ax, bench: dict, env_id: str, plan: TunerPlan, column: str = "fitness") -> None:
    """One env's best fitness (or best `column`: eval_return) so far against env steps, a line
    per search, a colour per kind."""
    n = plan.budget_env_steps
    for m in plan.kind_names():
        for j, r in enumerate(bench.get((env_id, m), [])):
            spent = r.log.spending(column) if r.log is not None else None
            if spent is None or not len(spent[0]):
                continue
            ok = np.isfinite(spent[1])
            ax.step(spent[0][ok] / 1e6, spent[1][ok], where="post", color=COLOURS[m], lw=1.1,
                    alpha=0.85, label=METHOD_NAMES[m] if j == 0 else None)
            end = spent[0][ok][-1] / 1e6 if ok.any() else None
            if end is not None:
                unfinished = f" ({r.log.manifest.get('status') or 'running'})"
                ax.annotate(f"s{r.search.seed}" + ("" if r.completed else unfinished),
                            (end, spent[1][ok][-1]), fontsize=7, color=COLOURS[m],
                            xytext=(2, 0), textcoords="offset points")
    if not ax.lines:
        ax.text(0.5, 0.5, "no search stored yet", transform=ax.transAxes, ha="center")
    ax.set_xlim(0, n / 1e6 * 1.08)
    ax.axvline(n / 1e6, color="k", lw=0.8, ls="--")
    ax.axhline(THRESHOLDS[env_id], color="k", lw=0.5, ls=":")
    ax.set(xlabel="env steps spent (millions)",
           ylabel="best fitness so far" if column == "fitness" else "best evaluation return so far")
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8, loc="best")  # where it hides the fewest lines


def main(argv=None) -> int:
    from reproduce.studies.tuners.options import add_arguments as add_tuners_arguments

    parser = argparse.ArgumentParser(prog="python -m reproduce.studies.tuners.report",
                                     description=__doc__.split("\n\n")[0])
    add_tuners_arguments(parser)
    return run(parser.parse_args(argv))


def run(args) -> int:
    """`reproduce tuners`: write tuners.md, then refresh the `--readme` files' excerpts of it
    (every file is checked before any is written); 0, or 2 with one line."""
    from reproduce.config import ConfigError
    from reproduce.report.readme import refresh_all

    try:
        bench = load_round(args.results)
        if args.if_stored and not any_stored(bench):
            print(f"no tuner study in {args.results}: tuners.md not written")
            return 0
        path = write_tuners(args.results, args.out, bench=bench)
        print(f"wrote {path}")
        for doc, changed in refresh_all(args.readme or [], path.read_text(), source=path.name):
            print(f"{'refreshed' if changed else 'unchanged'}: {doc}'s excerpts of {path}")
    except (ResultsError, ConfigError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
