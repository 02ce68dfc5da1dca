"""The tuner study's verdicts in prose, each built from stored searches and held-out runs and
nothing else.

**How to tune DDPG with this code** (`recommendation`): one sentence from the tuner study's second round.

The second round (plan.ROUND2) tunes MountainCar for evaluation return with GWO on
the budget schedule, random search and TPE, and each method also ran under the paper's
training-return fitness (GWO on the budget schedule in the second round, random search and
TPE in the first). Those six kinds are compared pairwise on their held-out runs
(results.better_kind). One kind beats another when both tests say so: P(improvement)
of held-out evaluation return, its 95% CI above 0.5, and the exact rank test over the search
seeds' configs at p <= 0.05 (all 3 configs of one above all 3 of the other's), because a
kind's 15 held-out runs are 3 configs, not 15 draws of the method.

* The method: the kinds that no other kind beat are the unbeaten. When they are all of one
  method (and something was beaten), the sentence names it with the search flags that run
  it, and with the fitness it was unbeaten under (`--fitness eval` only when the
  training-fitness kind of that method was beaten). Otherwise it names the unbeaten kinds,
  or says that nothing beat anything.
* The fitness: for each method, whether its eval kind beat its train kind, the other way,
  or neither.

Every number in the sentence is held-out runs that solve, k of n. Until every one of the 18
searches has its evaluated held-out runs, the sentence says how many have instead.

The same sentence for the paper's own 2DRobot comes from the 20 M round (plan.PAPER_OBS_20M,
METHODS_20M: random search's eval-fitness kind is its best wolf by evaluation return), and
compare.md adds it as a second bullet once its six kinds are all retested. Each env's bullet
then says, once known, whether 3 trainings per wolf (`--fitness-seeds 3`, random-eval-x3)
beat one training under the eval fitness and under the training's (`fitness_seeds_clause`,
both tests).

**Is GWO why DDPG learns the paper's own 2DRobot?** (`paper_claim`): the paper-obs round's answer
in one paragraph, built from its arms (plan.PAPER_OBS: random search and TPE at N = 160 M
env steps, the stored paper-scale GWO search read at the same N) and the tuner study's verdicts, and
nothing else. tuners.md and compare.md carry it; README's Results quotes compare.md's.

* Learners: each arm's finished wolves within N above the env's threshold (fitness 150),
  k of n (reproduce.studies.tuners.results). Random search's draws are iid, so its count, with
  its Wilson interval, bounds the share of uniform draws that learn.
* Held-out: each arm's best config at N retrained with the held-out seeds (solves, k of
  20), and GWO's against each other arm by P(improvement) of held-out evaluation return.
  One search seed per arm, so there is no search-seed test here: the verdict says which
  config is better.
* The answer: "yes" when neither other arm found a learner and GWO's config beats both of
  theirs (P(improvement)'s 95% CI above 0.5); "no" when another arm found learners and
  GWO's config does not beat both; "in part" otherwise (only GWO found learners but its
  config is not the better one on held-out seeds, or another arm found learners and GWO's
  config is still the better one). The paragraph gives P(improvement)'s point values; the
  verdict lines beside it give their intervals. It stays within README's 80 words a bullet.
* Beside the tuner study: in how many of the tuner study's evaluated comparisons of GWO against
  random search or TPE GWO's configs won (results.better_kind: both tests), and in
  how many they lost.

Until both searches have completed and all three configs have evaluated held-out runs,
the paragraph says how far they are instead.

**The 20 M round's answer** (`paper_claim_20m`) replaces that paragraph once every search of
the round has completed and every config of its six kinds has evaluated held-out runs. It
counts learners by evaluation return, the one scale every wolf of the round records: each
method's finished wolves within N above 150, over its searches, random search's with its
Wilson interval. It gives each kind's held-out solves, and answers "yes" when GWO (budget
schedule) beats random search and TPE under both fitnesses (4 of 4 comparisons of GWO_20M by
both tests: P(improvement) and the search-seed rank test), "no" when it beats them in none,
"in part" otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import combinations

from reproduce.report.markdown import and_list
from reproduce.results.stats import interval_text, poi_verdict
from reproduce.search.schema import METHOD_LABELS
from reproduce.studies.tuners.plan import PAPER_OBS, PAPER_OBS_20M, ROUND2, TunerPlan, kind_label
from reproduce.studies.tuners.results import (
    THRESHOLDS,
    better_kind,
    comparison,
    env_note,
    finished_within,
    solve_counts,
)

# each method's kind under the evaluation fitness and under the training's; on the paper's own
# 2DRobot at 20 M random search's eval-fitness config is its best wolf by evaluation return
METHODS = {"GWO (budget)": ("gwo-budget-eval", "gwo-budget"), "random search": ("random-eval", "random"),
           "TPE": ("tpe-eval", "tpe")}
METHODS_20M = {**METHODS, "random search": ("random-by-eval", "random")}
FLAGS = {"GWO (budget)": "--method gwo --schedule budget", "random search": "--method random",
         "TPE": "--method tpe"}
KINDS = tuple(k for pair in METHODS.values() for k in pair)
RECOMMENDATION_HEADING = "How to tune DDPG with this code"
RECOMMENDATION_HEAD = f"**{RECOMMENDATION_HEADING}:** "


@dataclass
class Recommendation:
    """The verdicts the recommendation rests on, on one env: `known` once every kind's
    searches have evaluated held-out runs (`retested`: searches retested, of all); the kinds no
    other kind beat (`unbeaten`, in KINDS order) and those beaten; the one method to use
    (`method`, a METHODS name, when the unbeaten kinds are all of one method and something
    was beaten) with the fitness it was unbeaten under (`fitness`: "either", "eval" or
    "train"); per method, which of its two fitnesses beat the other (`fitness_won`: "eval",
    "train" or None); and each kind's held-out runs that solve (`solves`, k and n)."""

    known: bool
    retested: tuple[int, int]
    unbeaten: list[str] = field(default_factory=list)
    beaten: set = field(default_factory=set)
    method: str | None = None
    fitness: str | None = None
    fitness_won: dict = field(default_factory=dict)
    solves: dict = field(default_factory=dict)


def recommend(bench: dict, env_id: str, methods: dict = METHODS) -> Recommendation:
    """The verdicts between the six kinds of `methods` (each method's eval kind and train
    kind: METHODS, or METHODS_20M on the paper's own 2DRobot) on `env_id` (better_kind, both
    tests), from `bench` (results.load_round of the second round, with the first round's
    kinds merged in; or of the 20 M round, with its selections)."""
    kinds = tuple(k for pair in methods.values() for k in pair)
    outcomes = {pair: better_kind(bench, env_id, *pair) for pair in combinations(kinds, 2)}
    results = [r for k in kinds for r in bench.get((env_id, k), [])]
    retested = (sum(r.retested for r in results), len(results))
    if any(o is None for o in outcomes.values()):
        return Recommendation(known=False, retested=retested)
    beaten = {b if better == a else a for (a, b), better in outcomes.items() if better}
    unbeaten = [k for k in kinds if k not in beaten]
    named = [m for m, pair in methods.items() if any(k in unbeaten for k in pair)]
    method = fitness = None
    if beaten and len(named) == 1:
        method = named[0]
        eval_kind, train_kind = methods[method]
        fitness = ("either" if train_kind in unbeaten and eval_kind in unbeaten else
                   "eval" if eval_kind in unbeaten else "train")
    won = {}
    for m, (eval_kind, train_kind) in methods.items():
        w = outcomes[(eval_kind, train_kind)]
        won[m] = "eval" if w == eval_kind else "train" if w else None
    return Recommendation(True, retested, unbeaten, beaten, method, fitness, won,
                          {k: solve_counts(bench[(env_id, k)]) for k in kinds})


def recommendation(bench: dict, pub: dict, plan: TunerPlan = ROUND2, methods: dict = METHODS,
                   head: str = RECOMMENDATION_HEAD) -> str:
    """The sentence for the plan's first env (MountainCar in ROUND2; the paper's own 2DRobot
    in PAPER_OBS_20M, with METHODS_20M), from `bench` (results.load_round of the plan, with
    the first round's kinds merged in, or its selections) and the envs' names in `pub`
    (results.published): :func:`recommend`'s verdicts in words, after `head`."""
    env_id = plan.envs[0]
    r = recommend(bench, env_id, methods)
    if not r.known:
        return (head + f"not known yet on {pub[env_id]['name']}{env_note(plan, env_id)}: its verdicts need "
                f"every search's evaluated held-out runs ({r.retested[0]} of the {r.retested[1]} configs it compares "
                "retested).")
    if not r.beaten:
        method = "no tuner or fitness beat another"
    elif r.method is not None:
        fitness = {"either": "either fitness", "eval": "the eval fitness",
                   "train": "the training's fitness"}[r.fitness]
        flags = FLAGS[r.method] + (" --fitness eval" if r.fitness == "eval" else "")
        method = f"tune with {r.method} and {fitness} (`reproduce search {flags}`)"
    elif r.unbeaten:
        method = f"no tuner stood out: unbeaten were {and_list(kind_label(k) for k in r.unbeaten)}"
    else:
        method = "no tuner stood out: each kind was beaten by another"
    groups = {w: [m for m in methods if r.fitness_won[m] == w] for w in ("eval", "train", None)}
    if len(groups["eval"]) == len(methods):
        fitness_part = "eval fitness beat train fitness for every method"
    elif len(groups[None]) == len(methods):
        fitness_part = "neither fitness beat the other for any method"
    else:
        fitness_part = ", ".join(text + and_list(ms) for text, ms in (
            ("eval fitness beat train fitness for ", groups["eval"]), ("train beat eval for ", groups["train"]),
            ("neither won for ", groups[None])) if ms)
    ns = set(n for _, n in r.solves.values())  # held-out runs per kind: 15 in ROUND2

    def of(k) -> str:
        return str(r.solves[k][0]) if len(ns) == 1 else f"{r.solves[k][0]} of {r.solves[k][1]}"

    numbers = (f"of {min(ns)}, " if len(ns) == 1 else "") + "eval vs train fitness: " + ", ".join(
        f"{m} {of(e)} vs {of(t)}" for m, (e, t) in methods.items())
    where = (f"on {pub[env_id]['name']}{env_note(plan, env_id)} at {plan.budget_env_steps / 1e6:g} M env "
             "steps of search, by P(improvement) and the search-seed test, ")
    return head + where + method + "; " + fitness_part + f" (held-out solves {numbers})."


def fitness_seeds_clause(bench: dict, env_id: str, several: str, one_eval: str, one_train: str) -> str | None:
    """Whether training each wolf several times (kind `several`, e.g. random-eval-x3) beat one
    training per wolf under the eval fitness (`one_eval`) and under the training's
    (`one_train`), by both tests (better_kind), with the three kinds' held-out solves; None
    while a held-out run is missing."""
    outcomes = {other: better_kind(bench, env_id, several, other) for other in (one_eval, one_train)}
    if any(o is None for o in outcomes.values()):
        return None
    k = several.rsplit("-x", 1)[1]
    won = [f"{'eval' if other == one_eval else 'train'} fitness" for other, o in outcomes.items() if o == several]
    lost = [f"{'eval' if other == one_eval else 'train'} fitness" for other, o in outcomes.items() if o == other]
    verdict = (f"beat one under {and_list(won)}" if won else "beat one under neither fitness")
    if lost:
        verdict += f", lost to one under {and_list(lost)}"
    solves = {kind: solve_counts(bench[(env_id, kind)]) for kind in (several, one_eval, one_train)}
    return (f"{k} trainings per wolf (`--fitness-seeds {k}`, eval fitness) {verdict} (held-out solves "
            + ", ".join(f"{a} of {b}" for a, b in solves.values()) + f": {k} trainings, one by eval, one by train)")


QUESTION = "Is GWO why DDPG learns the paper's own 2DRobot?"
CLAIM_HEAD = f"**{QUESTION}** "
OTHERS = ("random", "tpe")
SHORT = METHOD_LABELS


def _method(kind: str) -> str:
    return kind.split("-")[0]


def earlier_rounds_clause(earlier, pub: dict) -> str:
    """How GWO fared against random search and TPE in the tuner study's rounds: `earlier` is
    (plan, bench) pairs, bench as results.load_round gives it; every comparison of
    a GWO kind against another method's kind counts, once its held-out runs are evaluated;
    "" when the rounds have none."""
    won = lost = evaluated = waiting = 0
    envs, budgets = [], set()
    for plan, bench in earlier:
        for env_id in plan.envs:
            for mine, other in plan.comparisons:
                if _method(mine) != "gwo" or _method(other) == "gwo":
                    continue
                note = env_note(plan, env_id).strip(" ()").replace(" observation", "")
                name = f"{note} {pub[env_id]['name']}" if note else pub[env_id]["name"]
                if name not in envs:
                    envs.append(name)
                budgets.add(plan.budget_env_steps)
                outcome = better_kind(bench, env_id, mine, other)
                if outcome is None:
                    waiting += 1
                    continue
                evaluated += 1
                won, lost = won + (outcome == mine), lost + (outcome == other)
    if not envs:
        return ""
    where = ", ".join(envs) + "; " + " and ".join(f"{b / 1e6:g} M" for b in sorted(budgets)) + " env steps"
    text = f"Tuner study ({where}): GWO beat random search or TPE in {won} of {evaluated} comparisons"
    if lost:
        text += f", lost {lost}"
    if waiting:
        text += f" ({waiting} more await held-out runs)"
    return text + "."


def paper_claim(bench: dict, pub: dict, plan: TunerPlan = PAPER_OBS, earlier=()) -> str:
    """The paragraph for the plan's env from `bench` (results.load_round of the
    plan), the env names in `pub` (results.published) and the tuner study's rounds
    (`earlier`, as earlier_rounds_clause takes them)."""
    env_id = plan.envs[0]
    arms = {kind: bench.get((env_id, kind), []) for kind in ("gwo", *OTHERS)}
    searched = [r for kind in OTHERS for r in arms[kind]]
    every = [r for rs in arms.values() for r in rs]
    if not all(r.completed for r in searched) or not all(r.retested for r in every):
        return (CLAIM_HEAD + f"Not known yet: {sum(r.completed for r in searched)} of {len(searched)} "
                f"searches completed, {sum(r.retested for r in every)} of {len(every)} best configs "
                "retested on held-out seeds.")
    threshold, n_env = THRESHOLDS[env_id], plan.budget_env_steps
    found = {kind: finished_within(rs[0].log, n_env) for kind, rs in arms.items()}
    learners = {kind: got.above(threshold) for kind, got in found.items()}
    solves = {kind: solve_counts(rs) for kind, rs in arms.items()}
    poi = {other: comparison(bench, env_id, "gwo", other)["poi"] for other in OTHERS}
    gwo_better = [o for o in OTHERS if poi_verdict(poi[o]) == "yes"]
    others_learn = [o for o in OTHERS if learners[o]]
    if not others_learn:
        answer = "Yes" if len(gwo_better) == len(OTHERS) else "In part"
    else:
        answer = "In part" if len(gwo_better) == len(OTHERS) else "No, searching at all is"
    order = (*OTHERS, "gwo")
    counts = ", ".join((f"{SHORT[k]} found {learners[k]} of {found[k].n} wolves above fitness {threshold:g} "
                        + interval_text(learners[k], found[k].n, 1)) if k == "random" else
                       f"{SHORT[k]} {learners[k]} of {found[k].n}" for k in order)
    n_held = {n for _, n in solves.values()}
    held = ("their best configs solve " + and_list(str(solves[k][0]) for k in order)
            + (f" of {min(n_held)} held-out seeds" if len(n_held) == 1 else " of their held-out seeds"))
    beats = ("GWO's beats both" if len(gwo_better) == len(OTHERS) else
             f"GWO's beats only {SHORT[gwo_better[0]]}'s" if gwo_better else "GWO's beats neither")
    pois = " and ".join(f"{poi[o][0]:.2f}" for o in OTHERS)
    return (CLAIM_HEAD + f"{answer}: within {n_env / 1e6:g} M env steps, {counts}; {held}; {beats} "
            f"(P(improvement) {pois}). " + earlier_rounds_clause(earlier, pub)).rstrip()


#: GWO's comparisons with the other tuners in the 20 M round, under each fitness.
GWO_20M = (("gwo-budget", "random"), ("gwo-budget", "tpe"), ("gwo-budget-eval", "random-by-eval"),
           ("gwo-budget-eval", "tpe-eval"))


def paper_claim_20m(bench: dict, pub: dict, plan: TunerPlan = PAPER_OBS_20M) -> str | None:
    """The paragraph from the 20 M round (`bench`: results.load_round of the plan with its
    selections), None until every search has completed and every config of METHODS_20M's
    kinds has evaluated held-out runs. Learners are counted by evaluation return, the one
    scale every wolf of the round records: each method's finished wolves within N above the
    env's threshold, over its searches (random search's one search per seed, with its Wilson
    interval: its draws are iid). The answer: "yes" when GWO's kind beats the other method's
    in all 4 comparisons of GWO_20M (better_kind: both tests), "no" when in none, "in part"
    otherwise."""
    env_id = plan.envs[0]
    kinds = [k for pair in METHODS_20M.values() for k in pair]
    configs = [r for k in kinds for r in bench.get((env_id, k), [])]
    if not configs or not all(r.completed and r.retested for r in configs):
        return None
    threshold, n_env = THRESHOLDS[env_id], plan.budget_env_steps
    outcomes = [better_kind(bench, env_id, *pair) for pair in GWO_20M]
    won = sum(o == pair[0] for o, pair in zip(outcomes, GWO_20M))
    lost = sum(o == pair[1] for o, pair in zip(outcomes, GWO_20M))
    answer = "Yes" if won == len(GWO_20M) else "No" if not won else "In part"
    learners = {}
    for name, (eval_kind, train_kind) in METHODS_20M.items():
        searched = {r.search.key: r.log for k in (eval_kind, train_kind) for r in bench[(env_id, k)]}
        got = [finished_within(log, n_env) for log in searched.values()]
        learners[name] = (sum(g.eval_above(threshold) or 0 for g in got), sum(g.n for g in got))
    order = ("random search", "TPE", "GWO (budget)")
    counts = ", ".join((f"{name} drew {learners[name][0]} of {learners[name][1]} wolves with evaluation "
                        f"return above {threshold:g} " + interval_text(*learners[name], 1))
                       if name == "random search" else f"{name} {learners[name][0]} of {learners[name][1]}"
                       for name in order)
    held = "; ".join(f"{name} {solve_counts(bench[(env_id, METHODS_20M[name][0])])[0]} / "
                     f"{solve_counts(bench[(env_id, METHODS_20M[name][1])])[0]}" for name in order)
    per = {solve_counts(bench[(env_id, kind)])[1] for kind in kinds}
    of = f" of {min(per)}" if len(per) == 1 else ""
    return (CLAIM_HEAD + f"{answer}: within {n_env / 1e6:g} M env steps over {len(plan.search_seeds)} "
            f"search seeds, {counts}; held-out solves{of}, eval / train fitness: {held}; GWO beat the "
            f"other tuners in {won} of {len(GWO_20M)} comparisons (both tests)" + (f", lost {lost}" if lost else "")
            + ".")


def paper_claim_lines(bench: dict, pub: dict, plan: TunerPlan = PAPER_OBS, earlier=()) -> list[str]:
    """The paragraph as a markdown section under QUESTION (for tuners.md and compare.md)."""
    return ["", f"## {QUESTION}", "", "- " + paper_claim(bench, pub, plan, earlier)]
