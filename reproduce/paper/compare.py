"""Compare a results tree (the stored one or a user's rerun) with the paper's published
reward ranges, DDPG-GWO with DDPG, and GWO with random search.

The paper's quantity, the training episode reward, is kept as published. The verdict
between agents rests on the evaluation protocol (`reproduce
evaluate`): every run of an env is evaluated without noise from the same start states, at
the same episode length, so a preset that trains on shorter episodes cannot look better
for that reason alone."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from reproduce.config import PAPER_SEARCH, SEARCHED_PRESETS, SMALL_SEARCHES
from reproduce.paper.tables import iqm
from reproduce.report.markdown import fmt, md_table
from reproduce.results.evals import EVAL_COMMAND, load_evals, per_seed_section, per_step_final_means
from reproduce.results.stats import poi_text, poi_verdict, probability_of_improvement, stratified_bootstrap_ci
from reproduce.results.tree import (
    ALGORITHMS,
    ENVS,
    ResultsError,
    config_differences,
    load_all_runs,
    load_search,
    published,
)
from reproduce.studies.tuners.results import any_stored
from reproduce.studies.tuners.summary import Rounds, summary_rows_note, tuner_sections, tuner_summary_rows

# (challenger, baseline) pairs of presets that the verdict section compares, where stored
VERDICT_PAIRS = (("ddpg-gwo-paper", "ddpg"), ("ddpg-gwo", "ddpg"), ("ddpg-gwo", "ddpg-gwo-paper"),
                 ("ddpg-gwo-small", "ddpg"), ("ddpg-gwo-paper-scaled", "ddpg-scaled"))
SEARCH_HEADING = "Did GWO beat random search? (the small-budget searches)"
PROTOCOL_TEXT = ("evaluation return under the protocol (30 noiseless episodes of 500 steps "
                 "per seed, from start states fixed per env)")


def verdict(better: tuple[float, float], worse: tuple[float, float]) -> str:
    """'yes' if the first CI lies wholly above the second, 'no' if wholly below, else 'unclear'."""
    if any(math.isnan(v) for v in (*better, *worse)):
        return "unclear (needs 2+ seeds)"
    if better[0] > worse[1]:
        return "yes"
    if better[1] < worse[0]:
        return "no"
    return "unclear (CIs overlap)"


def _ci_text(values, digits: int = 2) -> str:
    low, high = stratified_bootstrap_ci(values)
    return f"{fmt(iqm(values), digits)} [{fmt(low, digits)}, {fmt(high, digits)}]"


def paper_search_lines(results, pub, runs: dict) -> list[str]:
    """Progress and best wolf so far of each env's paper-scale search, from its files;
    `runs` is the tree's load_all_runs, for the best wolf's retrained seeds."""
    lines = []
    for env_id in ENVS:
        log = load_search(results, env_id, PAPER_SEARCH)
        if log is None:
            lines.append(f"- {pub[env_id]['name']}: not stored yet")
            continue
        steps = log.env_steps
        k = log.best_index()
        if k is not None:
            row = log.rows[k]
            best_text = (f"best fitness{'' if log.completed else ' so far'} {log.fitness[k]:.3f} "
                         f"(iteration {row['iteration']}, wolf {row['wolf']})")
        else:
            best_text = "no finished wolf yet"
        step_text = f", {steps:,} env steps" if steps is not None else ""
        n = len(log.sessions)
        time_text = (f", {log.wall_seconds / 3600:.1f} h of wall time in {n} session"
                     f"{'s' if n != 1 else ''} ({n - 1} resume{'s' if n != 2 else ''})" if n else "")
        lines.append(f"- {pub[env_id]['name']}: {log.progress()}{step_text}{time_text}; {best_text}"
                     f"{_retrained_text(runs.get((env_id, 'ddpg-gwo')), log) if k is not None else ''}")
    return lines


def _retrained_text(runs, log) -> str:
    """How the best wolf's fitness holds up when it is trained again with other seeds: the
    `ddpg-gwo` runs' mean return over their whole training, the search's fitness. The best
    of 2,000 evaluations is partly the luck of its seed, so this is expected to be lower.
    Says whether each run's config.toml is the best wolf's config, as the search stores it."""
    if runs is None:
        return ""
    fitness = np.array([r.mean() for r in runs.returns])
    seeds = ", ".join(f"s{s}: {f:.3f}" for s, f in zip(runs.seeds, fitness))
    check = _config_check(runs, log)
    return (f"; trained again as `ddpg-gwo` with {len(runs.seeds)} other seeds ({check}), the "
            f"same fitness (mean return over the whole training) is {seeds} (IQM {_ci_text(fitness, 3)})")


def _config_check(runs, log) -> str:
    """Whether each run's config.toml is the best wolf's config as the search stores it
    (SearchLog.best_wolf_config), naming the seeds and keys that differ."""
    try:
        expected = log.best_wolf_config()
        if expected is None:
            return "their config not checked: the search has no best wolf with a best.toml"
        differ = {s: config_differences(d, expected) for s, d in zip(runs.seeds, runs.dirs)}
    except ResultsError as exc:
        return f"their config not checked: {exc}"
    differ = {s: keys for s, keys in differ.items() if keys}
    if not differ:
        return "each run's config.toml is the best wolf's config"
    return "NOT the best wolf's config: " + ", ".join(f"s{s} differs in {', '.join(keys)}"
                                                      for s, keys in differ.items())


def _search_cost_text(pub, env_id: str, log) -> str:
    """What one env's search spent to find its best wolf: "128,055 env steps in 200
    evaluations on 2DRobot"."""
    where = pub[env_id]["name"]
    if log is None:
        return f"an unstored number of env steps on {where}"
    steps = log.env_steps
    spent = "unrecorded env steps" if steps is None else f"{steps:,} env steps"
    return f"{spent} in {len(log.fitness)} evaluations on {where}"


def searched_preset_notes(results, runs, pub) -> list[str]:
    """One caveat per searched preset that has runs: its seeds are training seeds of the one
    config that one search (one search seed) found, not repeats of the search; and finding
    that config cost the search env steps that the verdicts' per-seed budgets leave out."""
    notes = []
    for preset, name in SEARCHED_PRESETS.items():
        envs = [e for e in ENVS if (e, preset) in runs]
        if not envs:
            continue
        logs = [load_search(results, e, name) for e in envs]
        seeds = sorted({str(log.settings.get("seed", "?")) if log else "?" for log in logs})
        n = sorted({len(runs[(e, preset)].seeds) for e in envs})
        costs = " and ".join(_search_cost_text(pub, e, log) for e, log in zip(envs, logs))
        notes.append(f"{ALGORITHMS[preset][0]} (`{preset}`) is the best wolf of one `{name}` search "
                     f"per env (search seed {', '.join(seeds)}). Its {' or '.join(map(str, n))} seeds "
                     "train that one config again, so its verdicts rest on one search seed: they "
                     "say how good the config it found is, not how often the search finds one. "
                     f"Finding it took the search {costs}, which the verdicts' training env "
                     "steps per seed leave out.")
    return notes


def _winner(g: float, r: float) -> str:
    return "GWO" if g > r else ("random search" if r > g else "neither")


def search_lines(results, pub) -> list[str]:
    """GWO against random search, the small-budget pair: at equal evaluations (the whole of
    each search) and at equal env steps (the first evaluations of each, in (iteration, wolf)
    order, that fit in the smaller of the two searches' env steps)."""
    lines = []
    for env_id in ENVS:
        gwo, rnd = (load_search(results, env_id, SMALL_SEARCHES[m]) for m in ("gwo", "random"))
        if gwo is None or rnd is None or not (len(gwo.fitness) and len(rnd.fitness)):
            lines.append(f"- {pub[env_id]['name']}: no stored small-budget GWO and random search pair")
            continue
        g, r = gwo.best_per_iteration()[-1], rnd.best_per_iteration()[-1]
        seeds = sorted({(s.manifest.get("settings") or {}).get("seed", "?") for s in (gwo, rnd)},
                       key=str)
        steps = [s.env_steps for s in (gwo, rnd)]
        if len(seeds) == 1:
            who, caveat = f"one search seed (seed {seeds[0]})", "; with one search seed this is not a general answer"
        else:
            who, caveat = f"{len(seeds)} search seeds", ""
        text = (f"- {pub[env_id]['name']}: {who}: at equal evaluations, {_winner(g, r)} found the "
                f"better wolf (best fitness GWO {g:.3f} vs random {r:.3f}; {len(gwo.fitness)} vs "
                f"{len(rnd.fitness)} evaluations, ")
        if None in steps:
            text += "env steps not recorded); at equal env steps: no answer, env steps not recorded"
        else:
            budget = min(steps)
            (ge, gn), (re, rn) = gwo.best_within(budget), rnd.best_within(budget)
            text += (f"{steps[0]:,} vs {steps[1]:,} env steps); at equal env steps (the first "
                     f"{budget:,} of each), {_winner(ge, re)} found the better wolf (best fitness "
                     f"GWO {ge:.3f} in {gn} evaluations vs random {re:.3f} in {rn})")
        lines.append(text + caveat)
    return lines


PRESET_KEY = ("`ddpg`: Table 1's DDPG; `ddpg-gwo-paper`: Table 4's published DDPG-GWO values; "
              "`ddpg-gwo`: the best wolf of our paper-scale GWO search (20 x 100, one search "
              "seed); `ddpg-gwo-small`: the best wolf of our small-budget GWO search (its verdicts "
              "are in the verdict lines below, not in the summary); "
              "`-scaled`: the same with 2DRobot's observation scaled (`scale_obs`, a deviation "
              "from the paper).")


def _solves_cell(ev) -> str:
    return ev.solves_text() if ev.complete else "**not evaluated**"


def verdict_rows(evals: dict, pub) -> list[dict]:
    """One dict per (env, challenger, baseline) of VERDICT_PAIRS whose both presets are
    stored: the verdict on evaluation return, P(improvement) with its CI, both presets'
    seeds that solve and their training env steps per seed; `poi` None when not evaluated."""
    rows = []
    for env_id in ENVS:
        for challenger, baseline in VERDICT_PAIRS:
            a, b = evals.get((env_id, challenger)), evals.get((env_id, baseline))
            if a is None or b is None:
                continue
            row = {"env": pub[env_id]["name"], "a": a, "b": b, "poi": None,
                   "missing": a.status() or b.status()}
            if a.complete and b.complete:
                row["poi"] = probability_of_improvement(a.scores(), b.scores())
            rows.append(row)
    return rows


def _verdict_line(row) -> str:
    a, b = row["a"], row["b"]
    head = f"- {row['env']}, {a.runs.label} over {b.runs.label}, on evaluation return: "
    if row["poi"] is None:
        return head + f"no verdict, {row['missing']}"
    poi = row["poi"]
    return (head + f"{poi_verdict(poi)}; P(improvement) {poi_text(poi)}; "
            f"evaluation return IQM {_ci_text(a.scores())} vs {_ci_text(b.scores())}; solves "
            f"{a.solves_text(interval=False)} ({a.which_solve_text()}) vs "
            f"{b.solves_text(interval=False)} ({b.which_solve_text()}); trained on "
            f"{a.runs.env_steps_text()} vs {b.runs.env_steps_text()} env steps per seed")


# Presets whose verdicts compare.md gives in its verdict lines but not in the one-screen
# summary (README's): the small-budget search, where nothing learns.
SUMMARY_LEAVES_OUT = ("ddpg-gwo-small",)
#: The headline (README's table): per env, these (A, B) verdicts of the summary, in order.
HEADLINE_HEADING = "Headline"
HEADLINE_PAIRS = (("ddpg-gwo-paper", "ddpg"), ("ddpg-gwo", "ddpg"))


def summary_table(rows, tuner_rows=()) -> str:
    """The one-screen summary: a row per verdict, its answer, P(improvement) and both
    presets' seeds that solve; presets by name (PRESET_KEY says what each is); then the
    tuner study's rows (reproduce.studies.tuners.results.summary_rows), already in these columns."""
    body = []
    for row in rows:
        a, b, poi = row["a"], row["b"], row["poi"]
        answer = "not evaluated" if poi is None else poi_verdict(poi).split(" (")[0]
        body.append([row["env"], f"`{a.runs.preset}` over `{b.runs.preset}`", answer,
                     "n/a" if poi is None else poi_text(poi),
                     _solves_cell(a), _solves_cell(b),
                     f"{a.runs.env_steps_text()} vs {b.runs.env_steps_text()}"])
    # each env's tuner rows after its preset rows
    body += [list(t) for t in tuner_rows]
    envs = list(dict.fromkeys(r[0] for r in body))
    body = [r for env in envs for r in body if r[0] == env]
    return md_table(["env", "comparison (A over B)", "verdict", "P(improvement) [95% CI]",
                     "A solves (k of n) [95% CI]", "B solves (k of n) [95% CI]",
                     "training env steps per seed (A vs B)"], body)


CLAIMS_HEADING = "Claims checked"


def _range_claim(pub, env_id: str, runs, preset: str, how: str) -> list[str] | None:
    """One reward-range claim (Table 3): is the preset's final-100 IQM inside the published
    range? With the share of its training episodes inside."""
    rs = runs.get((env_id, preset))
    if rs is None:
        return None
    p = pub[env_id][ALGORITHMS[preset][1]]
    lo, hi = p["reward_range"]
    finals = rs.final_means()
    centre = iqm(finals)
    where = "inside" if lo <= centre <= hi else ("below" if centre < lo else "above")
    returns = np.concatenate(rs.returns)
    inside = 100 * float(np.mean((returns >= lo) & (returns <= hi)))
    answer = "reproduced" if where == "inside" else f"not reproduced ({where} the range)"
    return [f"{pub[env_id]['name']}: {p['algorithm']}'s training reward lies in {lo} to {hi} ({how})",
            answer, f"final-100 IQM {_ci_text(finals)} over {len(rs.seeds)} seeds; {inside:.0f}% of "
            "training episodes inside the range", "`results/tables/table3.md`"]


def _beats_claim(env_name: str, row, claim: str) -> list[str]:
    a, b, poi = row["a"], row["b"], row["poi"]
    if poi is None:
        return [f"{env_name}: {claim}", "not evaluated", row["missing"], "`results/tables/compare.md`"]
    return [f"{env_name}: {claim}", poi_verdict(poi).split(" (")[0],
            f"P(improvement) {poi_text(poi)} on evaluation return; solves "
            f"{a.solves_text(interval=False)} vs {b.solves_text(interval=False)}", "`results/tables/compare.md`"]


def claims_table(results, runs: dict, rows: list[dict], pub) -> str:
    """The paper's claims, each with this rerun's answer and the number it rests on: the
    published reward ranges (Table 3) of the paper's own presets, 'DDPG-GWO beats DDPG' with
    Table 4's values, and 'tuning with GWO beats DDPG' with our paper-scale search's best
    wolf (one search seed; what that search cost beside it)."""
    body = []
    by_pair = {(r["a"].runs.env_id, r["a"].runs.preset, r["b"].runs.preset): r for r in rows}
    for env_id in ENVS:
        name = pub[env_id]["name"]
        for preset, how in (("ddpg", "Table 1's values"), ("ddpg-gwo-paper", "Table 4's values"),
                            ("ddpg-gwo-paper-scaled", "Table 4's values, scaled observation: a deviation")):
            line = _range_claim(pub, env_id, runs, preset, how)
            if line:
                body.append(line)
        row = by_pair.get((env_id, "ddpg-gwo-paper", "ddpg"))
        if row:
            body.append(_beats_claim(name, row, "DDPG-GWO beats DDPG (Table 4's values against Table 1's)"))
        row = by_pair.get((env_id, "ddpg-gwo", "ddpg"))
        if row:
            log = load_search(results, env_id, PAPER_SEARCH)
            claim = _beats_claim(name, row, "tuning DDPG with GWO beats Table 1's DDPG (our paper-scale "
                                 "search's best wolf, one search seed)")
            if log is not None and log.env_steps is not None:
                claim[2] += f"; the search took {log.env_steps:,} env steps"
            body.append(claim)
    return md_table(["claim (paper)", "this rerun", "evidence", "file"], body)


def compare(results, out_path=None) -> str:
    """The comparison as Markdown; written to `out_path` if given."""
    runs = load_all_runs(results)
    pub = published()
    body, evals = [], {}
    for (env_id, preset), rs in runs.items():
        p = pub[env_id][ALGORITHMS[preset][1]]
        lo, hi = p["reward_range"]
        returns = np.concatenate(rs.returns)
        inside = float(np.mean((returns >= lo) & (returns <= hi)))
        text = p.get("text_reward_range")
        inside_text = (f"{100 * np.mean((returns >= text[0]) & (returns <= text[1])):.0f}% "
                       f"of {text[0]} to {text[1]}" if text else "")
        ev = load_evals(rs)
        evals[(env_id, preset)] = ev
        if ev.complete:
            eval_cell = _ci_text(ev.scores())
            rate = ev.success_rate()
            success_cell = "n/a" if math.isnan(rate) else f"{100 * rate:.0f}%"
        else:
            eval_cell, success_cell = f"**{ev.status()}**", "**not evaluated**"
        body.append([pub[env_id]["name"], rs.label, f"{lo} to {hi}",
                     f"{fmt(returns.min())} to {fmt(returns.max())}",
                     f"{100 * inside:.0f}%" + (f" ({inside_text})" if inside_text else ""),
                     _ci_text(rs.final_means()), _ci_text(per_step_final_means(rs), 3),
                     eval_cell, success_cell, _solves_cell(ev), rs.env_steps_text(),
                     str(len(rs.seeds))])
    rows = verdict_rows(evals, pub)
    md = ("# Rerun against the published results\n\n"
          f"Results tree: `{results}`. Every verdict rests on the {PROTOCOL_TEXT}, written by "
          f"`{EVAL_COMMAND}`. A seed *solves* when at least half of its 30 protocol episodes "
          "succeed (MountainCar: the goal is reached; 2DRobot: the tip is within tolerance, "
          "10 px, at the last step); k of n counts the seeds that solve, with the 95% Wilson "
          "interval of that share.\n\n")
    md += "## Summary\n\n"
    md += ("A over B: P(improvement) is the probability that a seed of A scores a higher "
           "mean evaluation return than a seed of B (ties count half), with its 95% bootstrap "
           "CI; the verdict is yes when that CI lies above 0.5, no when it lies below, and "
           f"unclear otherwise. {PRESET_KEY}\n\n")
    rounds = Rounds.load(results)
    tuner_rows, round_names = tuner_summary_rows(pub, rounds) if any_stored(rounds.first) else ([], {})
    if tuner_rows:
        md += summary_rows_note(pub, round_names)
    summary = [r for r in rows if r["a"].runs.preset not in SUMMARY_LEAVES_OUT]
    if summary or tuner_rows:
        md += summary_table(summary, tuner_rows)
    else:
        md += ("- only verdicts the summary leaves out (`" + "`, `".join(SUMMARY_LEAVES_OUT)
               + "`): see the verdict lines below\n" if rows else "- not enough stored runs to compare\n")
    headline = [r for pair in HEADLINE_PAIRS for r in rows
                if (r["a"].runs.preset, r["b"].runs.preset) == pair]
    if headline:
        md += (f"\n## {HEADLINE_HEADING}\n\nThe summary's rows that answer the paper's claim on "
               "each env: Table 4's published values, and the best wolf of this project's own "
               "paper-scale GWO search, against Table 1's DDPG.\n\n" + summary_table(headline))
    md += f"\n## {CLAIMS_HEADING}\n\n"
    md += ("A reward-range claim is reproduced when the final-100 IQM (over seeds, of each "
           "seed's mean training return over its last 100 episodes) lies inside the published "
           "range (Table 3); a 'beats' claim takes the verdict on evaluation return "
           "above.\n\n")
    md += claims_table(results, runs, rows, pub)
    md += "\n## Every preset\n\n"
    md += ("Published ranges are the paper's Table 3 (for 2DRobot the abstract's ranges are "
           "given in brackets); the training columns are the paper's quantity, the training "
           "episode reward. Final-100 is each seed's mean return over its last 100 training "
           "episodes; per-step is the same with each episode's return divided by its steps, "
           "so presets that train on episodes of different length compare. A seed's "
           "evaluation score is its mean evaluation return; evaluation success is the share "
           "of all its seeds' protocol episodes that succeed. IQM is the interquartile mean "
           "over seeds, with a 95% stratified percentile-bootstrap CI "
           "(reproduce/results/stats.py: rliable's definitions in NumPy and SciPy, because "
           "rliable 1.2.0 does not import with the pinned pandas). Training env steps per "
           "seed: what each seed's training took. The presets train different episode counts "
           "and lengths, so their training budgets differ; the verdicts compare the trained "
           "policies under the protocol, not equal training budgets, and give both "
           "budgets.\n\n")
    md += md_table(["env", "algorithm", "published reward", "rerun reward (min to max)",
                    "episodes inside published range", "final-100 IQM [95% CI]",
                    "final-100 per-step IQM [95% CI]", "evaluation return IQM [95% CI]",
                    "evaluation success", "solves (k of n) [95% CI]",
                    "training env steps per seed", "seeds"], body)
    md += "\n## Every seed\n\n"
    md += ("Each cell is `final-100 mean / evaluation mean` of one training seed; the "
           "evaluation is in bold where the seed solves.\n")
    md += per_seed_section(evals, pub)
    md += "\n## Does DDPG-GWO beat DDPG in this rerun?\n\n"
    md += (f"Metric: {PROTOCOL_TEXT}. P(improvement) is the probability that a seed of the "
           "first algorithm scores higher than a seed of the second (ties count half), with "
           "its 95% bootstrap CI; the answer is yes when that CI lies above 0.5, no when it "
           "lies below, and unclear otherwise.\n\n")
    md += "".join(f"{text}\n\n" for text in searched_preset_notes(results, runs, pub))
    md += "\n".join([_verdict_line(r) for r in rows] or ["- not enough stored runs to compare"]) + "\n"
    md += f"\n## The paper-scale GWO search (`{PAPER_SEARCH}`)\n\n"
    md += "\n".join(paper_search_lines(results, pub, runs)) + "\n"
    md += f"\n## {SEARCH_HEADING}\n\n"
    md += (f"These are the small-budget searches (`{SMALL_SEARCHES['gwo']}`, "
           f"`{SMALL_SEARCHES['random']}`; their budgets are listed under Table 4). Each wolf's "
           "episode count and length are searched values, so the same number of evaluations "
           "does not spend the same env steps. Two budgets are compared: equal evaluations "
           "(wolves x iterations, the whole of each search) and equal env steps (the smaller "
           "search's total; of the larger one, the evaluations that fit in it, counted in "
           "(iteration, wolf) order, the order the search generates them).\n\n")
    md += "\n".join(search_lines(results, pub)) + "\n"
    md += tuner_sections(pub, rounds)
    if out_path is not None:
        Path(out_path).parent.mkdir(parents=True, exist_ok=True)
        Path(out_path).write_text(md)
    return md
