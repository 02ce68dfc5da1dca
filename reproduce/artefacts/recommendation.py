"""How to tune DDPG with this code: one sentence, built from the tuner benchmark's second
round (issue 49, item 6) and nothing else.

The second round (benchmark_plan.ROUND2) tunes MountainCar for evaluation return with GWO on
the budget schedule, random search and TPE, and runs each method again under the paper's
training-return fitness. Its held-out comparisons (tuner_results.comparison) decide both
halves of the sentence. One kind beats another when both of its tests say so: P(improvement)
of held-out evaluation return, its 95% CI above 0.5, and the exact rank test over the search
seeds' configs at p <= 0.05 (all 3 configs of one above all 3 of the other).

* the method: one that beats both others under the evaluation fitness is named, with the
  search flags that run it; otherwise the sentence says which beat which, or that none did;
* the fitness: for each method, whether `--fitness eval` beat the paper's training return
  (or the other way), or neither.

Every number in the sentence is the held-out runs that solve, k of n. Until every search of
the comparisons has its evaluated held-out runs, the sentence says what is missing instead.
"""

from __future__ import annotations

from reproduce.artefacts.stats import poi_verdict
from reproduce.artefacts.tuner_results import comparison
from reproduce.benchmark_plan import ROUND2, TunerPlan

# the kinds compared under the evaluation fitness, each with its training-fitness twin
EVAL_KINDS = ("gwo-budget-eval", "random-eval", "tpe-eval")
TRAIN_TWIN = {"gwo-budget-eval": "gwo-budget", "random-eval": "random", "tpe-eval": "tpe"}
SHORT = {"gwo-budget-eval": "GWO (budget)", "random-eval": "random search",
         "tpe-eval": "TPE"}
FLAGS = {"gwo-budget-eval": "--method gwo --schedule budget", "random-eval": "--method random",
         "tpe-eval": "--method tpe"}
SEARCH_SEED_P = 0.05 + 1e-9  # 1/20: the smallest exact p of 3 configs against 3
HEADING = "How to tune DDPG with this code"
HEAD = f"**{HEADING}:** "


def _outcome(bench: dict, env_id: str, a: str, b: str):
    """(who is better, a's solves, b's solves) of kind a against kind b: a, b or None (level);
    None for the whole when a held-out run is missing. Better means both tests agree: the
    run-level P(improvement) (its CI clear of 0.5) and the search-seed rank test at p <=
    SEARCH_SEED_P (with 3 search seeds: every config of one above every config of the other),
    since the 15 runs of a method are 3 configs, not 15 draws of the method."""
    c = comparison(bench, env_id, a, b)
    if c["missing"]:
        return None
    verdict = poi_verdict(c["poi"])
    better = (a if verdict == "yes" and c["rank"][2] <= SEARCH_SEED_P else
              b if verdict == "no" and c["rank_other"][2] <= SEARCH_SEED_P else None)
    return better, c["solves"][0], c["solves"][1]


def _solves(k_n) -> str:
    return f"{k_n[0]} of {k_n[1]}"


def recommendation(bench: dict, pub: dict, plan: TunerPlan = ROUND2) -> str:
    """The sentence for the plan's first env (MountainCar in ROUND2), from `bench`
    (tuner_results.load_benchmark of the plan, with the first round's kinds merged in) and
    the envs' names in `pub` (results.published)."""
    env_id = plan.envs[0]
    pairs = [(a, b) for i, a in enumerate(EVAL_KINDS) for b in EVAL_KINDS[i + 1:]]
    twins = [(k, TRAIN_TWIN[k]) for k in EVAL_KINDS]
    outcomes = {pair: _outcome(bench, env_id, *pair) for pair in pairs + twins}
    if any(o is None for o in outcomes.values()):
        kinds = {k for pair in pairs + twins for k in pair}
        results = [r for k in sorted(kinds) for r in bench.get((env_id, k), [])]
        done = sum(r.held_out is not None and r.held_out.complete for r in results)
        return (HEAD + f"not known yet: the second round's verdicts need every search's "
                f"evaluated held-out runs ({done} of {len(results)} searches retested).")
    solves = {}
    for (a, b), (_, sa, sb) in outcomes.items():
        solves.setdefault(a, sa), solves.setdefault(b, sb)
    beaten = {k: set() for k in EVAL_KINDS}  # kind -> the kinds it beat
    for a, b in pairs:
        better = outcomes[(a, b)][0]
        if better is not None:
            beaten[better].add(b if better == a else a)
    where = (f"on {pub[env_id]['name']} at {plan.budget_env_steps / 1e6:g} M env steps of search, "
             "by P(improvement) and the search-seed test, ")
    groups = {"eval": [], "train": [], None: []}  # which fitness won, per method
    for k in EVAL_KINDS:
        won = outcomes[(k, TRAIN_TWIN[k])][0]
        groups["eval" if won == k else "train" if won is not None else None].append(k)
    winner = [k for k in EVAL_KINDS if len(beaten[k]) == len(EVAL_KINDS) - 1]
    if winner:
        k = winner[0]
        flags = FLAGS[k] + (" --fitness eval" if k in groups["eval"] else "")
        method = f"tune with {SHORT[k]} (`reproduce search {flags}`)"
    else:
        wins = [f"{SHORT[k]} beat {SHORT[o]}" for k in EVAL_KINDS for o in EVAL_KINDS if o in beaten[k]]
        method = ("no tuner beat both others under eval fitness ("
                  + ("; ".join(wins) if wins else "none beat another") + ")")
    if len(groups["eval"]) == len(EVAL_KINDS):
        fitness = "eval fitness beat train fitness for every method"
    elif len(groups[None]) == len(EVAL_KINDS):
        fitness = "neither fitness beat the other for any method"
    else:
        fitness = ", ".join(text + " and ".join(SHORT[k] for k in kinds) for text, kinds in (
            ("eval fitness beat train fitness for ", groups["eval"]),
            ("train beat eval for ", groups["train"]),
            ("neither won for ", groups[None])) if kinds)
    ns = {n for k in EVAL_KINDS for _, n in (solves[k], solves[TRAIN_TWIN[k]])}
    if len(ns) == 1:
        numbers = f"of {ns.pop()}, eval vs train fitness: " + ", ".join(
            f"{SHORT[k]} {solves[k][0]} vs {solves[TRAIN_TWIN[k]][0]}" for k in EVAL_KINDS)
    else:
        numbers = "eval vs train fitness: " + ", ".join(
            f"{SHORT[k]} {_solves(solves[k])} vs {_solves(solves[TRAIN_TWIN[k]])}" for k in EVAL_KINDS)
    return HEAD + where + method + "; " + fitness + f" (held-out solves {numbers})."
