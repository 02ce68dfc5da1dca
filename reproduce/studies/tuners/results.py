"""One tuner plan's stored searches and held-out runs (reproduce.studies.tuners.plan), read at
the plan's budget, and what compares them: each search as a TunerResult (its state, best
fitness and env steps to a threshold within the budget, its held-out runs' evaluations),
the comparison of two search kinds on held-out evaluation return (P(improvement), IQMs,
solves, and the exact rank test over search seeds), and the verdict lines and summary rows
that tuners.md, compare.md and README quote. The names and colours of the search kinds and
the thresholds live here too. reproduce.studies.tuners.report writes the tables and figures.

Learners (`finished_within`): how often and where a search's wolves learn, read at a budget N: the finished wolves
among its evaluations that fit in N, how many of them reach a fitness, and the range each
dimension of the space spans among those that do. The paper-obs part of tuners.md rests on
these (reproduce.studies.tuners.report): on the paper's own 2DRobot, does random search or TPE
find learners where GWO did, and do they sit in GWO's corner of the space?

A wolf counts as finished when its status is `ok` and its fitness finite: a TPE wolf that
the pruner stopped (status `pruned`) trained only part of its episodes, so its fitness so
far is not counted, and neither is a failed one.

The fitness is the training's mean return, whose scale grows with the wolf's own episode
length (2DRobot's reward is at most +1 a step), so a threshold on it favours long episodes.
Most searches also record `eval_return`, the mean return of 10 noiseless episodes of 500
steps after the training, the same for every wolf; a threshold on it counts learners on one
scale (`eval_above`; None for a search that does not record it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from reproduce.results.evals import EvalSet, load_evals
from reproduce.results.stats import (
    exact_rank_test,
    iqm,
    poi_text,
    poi_verdict,
    probability_of_improvement,
    share_text,
)
from reproduce.results.tree import SearchLog, cell_number, load_runs, load_search
from reproduce.studies.tuners.plan import FULL, TunerPlan, TunerSearch, kind_title, searches, selections

# The fitness a wolf must reach to count as "found": about half the best fitness of the
# paper-scale GWO search on the env (MountainCar 91.6; 2DRobot 299.4 with the paper's
# observation), i.e. a wolf whose training learned for most of its episodes. Stated before
# the tuner study ran.
THRESHOLDS = {"MountainCarContinuous-v0": 50.0, "RobotArm-v0": 150.0}
#: Each kind of config (plan.TunerSearch.kind) by name, and its colour in the figures.
COLOURS = {"gwo": "tab:red", "random": "tab:grey", "tpe": "tab:blue", "gwo-budget": "tab:orange",
           "gwo-budget-eval": "tab:purple", "random-eval": "black", "tpe-eval": "tab:cyan",
           "random-by-eval": "tab:brown", "tpe-by-eval": "tab:olive", "random-eval-x3": "tab:green"}
METHOD_NAMES = {kind: kind_title(kind) for kind in COLOURS}


def env_note(plan: TunerPlan, env_id: str) -> str:
    """2DRobot's observation in a heading, " (scaled observation)" or " (paper's
    observation)", from the plan's --set options; "" for another env."""
    if env_id != "RobotArm-v0":
        return ""
    scaled = "env_options.scale_obs=true" in plan.env_sets(env_id)
    return " (scaled observation)" if scaled else " (paper's observation)"


@dataclass
class TunerResult:
    """One search of the tuner study, read at the budget, and its held-out runs."""

    search: TunerSearch
    log: SearchLog | None          # None: not started
    held_out: EvalSet | None       # None: no held-out runs stored

    @property
    def completed(self) -> bool:
        return self.log is not None and self.log.completed

    @property
    def retested(self) -> bool:
        """Its held-out runs are stored and all evaluated under the protocol."""
        return self.held_out is not None and self.held_out.complete

    def state(self, budget: int) -> str:
        """"completed", or what is missing, with its env steps so far."""
        if self.log is None:
            return "not run"
        spent = self.log.env_steps or 0
        if self.completed:
            return "completed" if spent >= budget else (
                f"completed below the budget: {spent:,} env steps (its --iterations ran out)")
        status = self.log.manifest.get("status") or "running"  # interrupted: stopped, resumable
        return f"{status}: {spent:,} of {budget:,} env steps"

    @property
    def column(self) -> str:
        """The wolves.csv column its config is the best of: its search's fitness, or a
        selection's (TunerSearch.select: eval_return)."""
        return self.search.select or "fitness"

    def best_at(self, budget: int) -> tuple[float, int]:
        """(best value of `column`, evaluations) within the first `budget` env steps."""
        got = self.log.best_within(budget) if self.log is not None else None
        if got is None or self.column == "fitness":
            return got if got is not None else (float("nan"), 0)
        k = self.log.best_index_within(budget, self.column)
        return (float("nan") if k is None else cell_number(self.log.rows[k][self.column])), got[1]

    def pruned_within(self, budget: int) -> int:
        """How many of the evaluations within the budget the pruner stopped."""
        rows = self.log.rows_within(budget) if self.log is not None else None
        return self.log.pruned(rows) if rows is not None else 0

    def steps_to(self, threshold: float, budget: int) -> float | None:
        """Env steps spent when a wolf first reached `threshold` of `column` within the budget
        (above it, for the evaluation return: eval_steps_to); None if none did."""
        if self.log is not None and self.column == "eval_return":
            return eval_steps_to(self.log, threshold, budget)
        spent = self.log.spending() if self.log is not None else None
        if spent is None:
            return None
        hit = np.flatnonzero((spent[1] >= threshold) & (spent[0] <= budget))
        return float(spent[0][hit[0]]) if hit.size else None


def load_round(results, plan: TunerPlan = FULL, with_selections: bool = False
               ) -> dict[tuple[str, str], list[TunerResult]]:
    """(env, kind) -> the plan's searches in seed order, as stored (missing ones as None);
    a search's kind is its method and what it ran with (TunerSearch.kind: gwo, random and
    tpe in the first round). `with_selections`: the plan's second configs too
    (plan.selections: kinds such as random-by-eval)."""
    found: dict[tuple[str, str], list[TunerResult]] = {}
    for s in searches(plan) + (selections(plan) if with_selections else []):
        log = load_search(results, s.env_id, s.key)
        runs = load_runs(results, s.env_id, s.runs_key)
        held = load_evals(runs) if runs is not None else None
        found.setdefault((s.env_id, s.kind), []).append(TunerResult(s, log, held))
    return found


def any_stored(bench: dict) -> bool:
    return any(r.log is not None for rs in bench.values() for r in rs)


def held_out_scores(results_: list[TunerResult]) -> tuple[np.ndarray, list[str]]:
    """The per-run evaluation scores of the method's held-out runs that are evaluated under
    the protocol, and what is missing (named)."""
    scores, missing = [], []
    for r in results_:
        if r.held_out is None:
            missing.append(f"{r.search.name}: no held-out runs")
        elif not r.held_out.complete:
            missing.append(f"{r.search.name}: {r.held_out.status()}")
        else:
            scores.extend(r.held_out.scores())
    return np.array(scores, dtype=float), missing


def config_means(results_: list[TunerResult]) -> list[float]:
    """Each search's score as a tuner: the mean held-out evaluation return of its best
    config at N over the held-out seeds (call only when held_out_scores misses nothing)."""
    return [float(np.mean(r.held_out.scores())) for r in results_]


def solve_counts(results_: list[TunerResult]) -> tuple[int, int]:
    """(held-out runs that solve, held-out runs) of the searches whose runs are all evaluated."""
    k = sum(len(r.held_out.solved_seeds()) for r in results_ if r.retested)
    n = sum(len(r.held_out.evals) for r in results_ if r.retested)
    return k, n


def per_seed(values, digits: int = 2) -> str:
    return " / ".join("n/a" if v is None or not np.isfinite(v) else f"{v:.{digits}f}" for v in values)


def steps_text(v) -> str:
    return "not reached" if v is None else f"{v / 1e6:.1f} M"


def comparison(bench: dict, env_id: str, mine: str, other: str) -> dict:
    """Kind `mine` against `other` on one env, on the held-out evaluations: "missing" (the searches
    without evaluated held-out runs, named; empty when the verdict can be given), and when
    nothing is missing the run-level P(improvement) ("poi"), both IQMs, both methods' held-out
    runs that solve, and the search-seed level: each config's mean held-out return
    ("means") and the exact rank test over them, both ways ("rank": U, pairs and one-sided p
    for `mine` ahead; "rank_other": the same for `other` ahead)."""
    gwo_results, their_results = bench.get((env_id, mine), []), bench.get((env_id, other), [])
    gwo, gwo_missing = held_out_scores(gwo_results)
    theirs, their_missing = held_out_scores(their_results)
    missing = gwo_missing + their_missing
    if missing or not len(gwo) or not len(theirs):
        return {"missing": missing or ["nothing stored"]}
    mine, their_means = config_means(gwo_results), config_means(their_results)
    return {"missing": [], "poi": probability_of_improvement(gwo, theirs),
            "iqm": (iqm(gwo), iqm(theirs)), "solves": (solve_counts(gwo_results), solve_counts(their_results)),
            "means": (mine, their_means), "rank": exact_rank_test(mine, their_means),
            "rank_other": exact_rank_test(their_means, mine)}


#: The smallest exact one-sided p of 3 configs against 3 (1/20): the search-seed test's bar.
SEARCH_SEED_P = 0.05 + 1e-9


def better_kind(bench: dict, env_id: str, a: str, b: str) -> str | None:
    """The kind of a and b that beats the other on held-out evaluation return, "" when
    neither does, None while a held-out run is missing. One beats the other only when both
    tests agree: P(improvement)'s 95% CI clear of 0.5, and the exact rank test over the
    search seeds' configs at p <= SEARCH_SEED_P (a kind's held-out runs are its configs
    times the held-out seeds, not independent draws of the method)."""
    c = comparison(bench, env_id, a, b)
    if c["missing"]:
        return None
    verdict = poi_verdict(c["poi"])
    return (a if verdict == "yes" and c["rank"][2] <= SEARCH_SEED_P else
            b if verdict == "no" and c["rank_other"][2] <= SEARCH_SEED_P else "")


def poi_lines(bench: dict, pub: dict, plan: TunerPlan = FULL) -> list[str]:
    """The plan's comparisons per env (first round: "GWO against random" and "GWO against
    TPE"), on the held-out evaluations."""
    lines = []
    for env_id in plan.envs:
        name = pub[env_id]["name"] + env_note(plan, env_id)
        for mine, other in plan.comparisons:
            head = (f"- {name}, {METHOD_NAMES[mine]} against {METHOD_NAMES[other]}, on held-out "
                    "evaluation return: ")
            c = comparison(bench, env_id, mine, other)
            if c["missing"]:
                lines.append(head + "no verdict yet (" + missing_text(c["missing"]) + ")")
                continue
            poi, ((kg, ng), (ko, no)), (u, pairs, p) = c["poi"], c["solves"], c["rank"]
            line = (head + f"{poi_verdict(poi)}; P(improvement) {poi_text(poi)}; "
                    f"IQM {c['iqm'][0]:.2f} vs {c['iqm'][1]:.2f}; solves {kg} of {ng} "
                    f"vs {ko} of {no} held-out runs")
            if len(plan.search_seeds) > 1:  # one config each: no search-seed level to test
                line += (f". By search seed (each config's mean held-out return): "
                         f"{per_seed(c['means'][0])} vs {per_seed(c['means'][1])}; "
                         f"{METHOD_NAMES[mine]}'s config ahead in {u:g} of {pairs} pairs, exact "
                         f"one-sided p = {p:.2f} "
                         f"({METHOD_NAMES[other]} ahead, the other way: p = {c['rank_other'][2]:.2f})")
            lines.append(line)
    return lines


def missing_text(missing: list[str]) -> str:
    """held_out_scores' "search: reason" entries, the searches grouped by reason."""
    by_reason: dict[str, list[str]] = {}
    for entry in missing:
        name, _, reason = entry.partition(": ")
        by_reason.setdefault(reason or name, []).append(name if reason else "")
    return "; ".join(f"{reason}: {', '.join(n for n in names if n)}" if any(names) else reason
                     for reason, names in by_reason.items())


def summary_rows(bench: dict, pub: dict, plan: TunerPlan = FULL) -> list[list[str]]:
    """compare.md's (and README's) summary rows for the tuner study, in its columns: env,
    comparison, verdict (on the held-out runs, with the search-seed rank test), P(improvement),
    both methods' held-out runs that solve, and the budget; "not evaluated" until both
    methods' searches all have evaluated held-out runs."""
    rows = []
    for env_id in plan.envs:
        for mine, other in plan.comparisons:
            note = env_note(plan, env_id).strip(" ()")
            what = f"tuners: {METHOD_NAMES[mine]} over {METHOD_NAMES[other]}" + (f", {note}" if note else "")
            budget = f"search: {plan.budget_env_steps:,} each"
            c = comparison(bench, env_id, mine, other)
            if c["missing"]:
                done = sum(r.retested for m in (mine, other) for r in bench.get((env_id, m), []))
                total = sum(len(bench.get((env_id, m), [])) for m in (mine, other))
                rows.append([pub[env_id]["name"], what, f"not evaluated ({done} of {total} searches retested)",
                             "n/a", "n/a", "n/a", budget])
                continue
            poi, (u, pairs, p) = c["poi"], c["rank"]
            seeds = (f"search seeds: {u:g} of {pairs} pairs, p = {p:.2f}; the other way "
                     f"{c['rank_other'][2]:.2f}" if len(plan.search_seeds) > 1 else "one config each")
            rows.append([pub[env_id]["name"], what, f"{poi_verdict(poi).split(' (')[0]} ({seeds})",
                         poi_text(poi), share_text(*c["solves"][0]),
                         share_text(*c["solves"][1]), budget])
    return rows


def caveat(plan: TunerPlan = FULL) -> str:
    """What 3 search seeds can and cannot say."""
    k = len(plan.search_seeds)
    from math import comb

    return (f"The held-out runs of a method are {k} configs x {len(plan.held_out_seeds)} seeds: "
            f"the {k * len(plan.held_out_seeds)} runs are not independent draws of the method, so "
            "the P(improvement) interval, which resamples runs, is too narrow for the question "
            f"\"is this method the better tuner\". At the level of search seeds, {k} against {k}: "
            f"if both methods were equally good, one method's {k} configs would all rank above the "
            f"other's by chance with probability 1/{comb(2 * k, k)}, so {k} search seeds can show "
            "a large, consistent difference and cannot show a small one. The verdicts' \"by search "
            "seed\" part is that test (Mann-Whitney U over the configs' mean held-out returns, "
            "its exact permutation p).")


@dataclass
class Learners:
    """One search's finished wolves within a budget, as arrays."""

    log: SearchLog
    rows: list[int]          # finished wolves, in (iteration, wolf) order
    fitness: np.ndarray
    pruned: int              # evaluations within the budget left out as pruned
    eval_return: np.ndarray | None = None  # per finished wolf (nan: not evaluated); None: not recorded

    @property
    def n(self) -> int:
        return len(self.rows)

    def above(self, threshold: float) -> int:
        """How many finished wolves have a fitness above `threshold`."""
        return int(np.sum(self.fitness > threshold))

    def eval_above(self, threshold: float) -> int | None:
        """How many finished wolves have an evaluation return above `threshold`; None when
        the search does not record it."""
        return None if self.eval_return is None else int(np.sum(self.eval_return > threshold))

    def ranges(self, threshold: float) -> tuple[np.ndarray, np.ndarray] | None:
        """(lowest, highest) value of each dimension among the wolves above `threshold`;
        None if none is."""
        chosen = [i for i, f in zip(self.rows, self.fitness) if f > threshold]
        if not chosen:
            return None
        X = self.log.dim_values(chosen)
        return X.min(axis=0), X.max(axis=0)


def eval_steps_to(log: SearchLog, threshold: float, budget: float | None) -> float | None:
    """Env steps spent, in (iteration, wolf) order, up to and with the search's first
    finished wolf within `budget` whose evaluation return is above `threshold`; None when
    none is, or the search records no evaluation return or env steps."""
    spent = log.spending("eval_return")
    if spent is None:
        return None
    within = spent[0] <= budget if budget is not None else np.ones(len(spent[0]), dtype=bool)
    hit = np.flatnonzero((spent[1] > threshold) & within)
    return float(spent[0][hit[0]]) if hit.size else None


def finished_within(log: SearchLog, budget: float | None) -> Learners:
    """The search's finished wolves among its evaluations that fit in `budget` env steps
    (all of them for None)."""
    rows = log.rows_within(budget)
    if rows is None:  # a search that does not record env steps: every row
        rows = log.rows_within(None)
    kept, fitness = log.finished(rows)
    evals = None
    if "eval_return" in log.columns:
        evals = np.array([cell_number(log.rows[i].get("eval_return")) for i in kept], dtype=float)
    return Learners(log, kept, fitness, log.pruned(rows), evals)

