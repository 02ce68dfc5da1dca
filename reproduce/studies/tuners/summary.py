"""What compare.md says of the tuner study: its section (each round's verdict lines, the
recommendation and the paper-claim paragraph, each once its searches are stored), the rows it
adds to compare.md's summary table, and the note above them. The rounds are read once
(`Rounds.load`); tuners.md (report.py) gives every method and search in full."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from reproduce.studies.tuners.plan import FULL, MC_X3, PAPER_OBS, PAPER_OBS_20M, ROUND2, TunerPlan
from reproduce.studies.tuners.results import any_stored, caveat, load_round, poi_lines, summary_rows
from reproduce.studies.tuners.verdicts import (
    METHODS_20M,
    QUESTION,
    RECOMMENDATION_HEADING,
    fitness_seeds_clause,
    paper_claim_20m,
    paper_claim_lines,
    recommend,
    recommendation,
)

TUNERS_HEADING = "Which tuner? GWO against random search and TPE at equal env steps"


@dataclass
class Rounds:
    """The tuner study's rounds as stored, each read once (load_round):
    the first (FULL), the second (ROUND2; `second` holds its own searches only), the round
    on the paper's own 2DRobot (PAPER_OBS, with its selections), the 20 M round there
    (PAPER_OBS_20M, with its selections) and MountainCar's searches of several trainings per
    wolf (MC_X3; its own searches only)."""

    first: dict
    second: dict
    paper_obs: dict
    paper_obs_20m: dict = field(default_factory=dict)
    mc_x3: dict = field(default_factory=dict)

    @classmethod
    def load(cls, results) -> Rounds:
        return cls(load_round(results, FULL), load_round(results, ROUND2),
                   load_round(results, PAPER_OBS, with_selections=True),
                   load_round(results, PAPER_OBS_20M, with_selections=True), load_round(results, MC_X3))

    @property
    def second_with_first(self) -> dict:
        """The second round with the first's kinds merged in: its comparisons reach back to
        them (the schedule, and train against eval fitness)."""
        return {**self.first, **self.second}

    @property
    def mc_x3_with_earlier(self) -> dict:
        """MountainCar's several-trainings searches with the first two rounds' merged in: they
        are compared with those rounds' random searches."""
        return {**self.first, **self.second, **self.mc_x3}

    def of(self, plan: TunerPlan) -> dict:
        """The stored searches of one of the rounds' plans (FULL, ROUND2, PAPER_OBS,
        PAPER_OBS_20M or MC_X3)."""
        for known, stored in ((FULL, self.first), (ROUND2, self.second), (PAPER_OBS, self.paper_obs),
                              (PAPER_OBS_20M, self.paper_obs_20m), (MC_X3, self.mc_x3)):
            if plan is known:
                return stored
        raise KeyError(f"not one of the rounds' plans: {plan!r}")

    def paper_obs_run(self) -> list:
        """The paper-obs round's searches run for it (random search and TPE; its GWO arm is the
        stored paper-scale search)."""
        return [r for rs in self.paper_obs.values() for r in rs if not r.search.stored]

    @property
    def paper_obs_started(self) -> bool:
        """Whether random search or TPE has a search stored on the paper's own 2DRobot: until
        then the paper-obs round's GWO arm alone is no comparison, and compare.md says nothing of it."""
        return any(r.log is not None for r in self.paper_obs_run())


def tuner_section(pub, rounds: Rounds) -> str:
    """The tuner study's verdicts (reproduce/studies/tuners/results.py), or that none is stored."""
    bench = rounds.first
    if not any_stored(bench):
        return ("No tuner study is stored in this tree (`reproduce rerun --stages "
                "tuners,tuner-runs,evaluate`: tens of hours on 2 cores; `reproduce search ... "
                "--estimate K` measures one search's cost first).\n")
    done = sum(r.completed for rs in bench.values() for r in rs)
    total = sum(len(rs) for rs in bench.values())
    return (f"GWO, random search and TPE with median pruning, each with packs of {FULL.wolves} "
            f"wolves, {FULL.budget_env_steps:,} env steps per search, search seeds "
            f"{', '.join(map(str, FULL.search_seeds))}; each search's best config at the budget "
            f"is retested on held-out seeds {FULL.held_out_seeds[0]}-{FULL.held_out_seeds[-1]}. "
            f"{done} of {total} searches completed. Every method and search: "
            "`tables/tuners.md` (`make tuners`).\n\n"
            + "\n".join(poi_lines(bench, pub, FULL)) + "\n\n" + caveat(FULL) + "\n"
            + round2_section(pub, rounds) + paper_obs_section(pub, rounds) + later_sections(pub, rounds))


def round2_section(pub, rounds: Rounds) -> str:
    """The second round's verdicts (tuners.md's second part), once any of its searches is
    stored; else nothing."""
    second = rounds.second
    if not any_stored(second):
        return ""
    done = sum(r.completed for rs in second.values() for r in rs)
    total = sum(len(rs) for rs in second.values())
    return ("\nSecond round, on " + ", ".join(pub[e]["name"] for e in ROUND2.envs) + ": GWO on the "
            "budget schedule (`--schedule budget`), and GWO, random search and TPE tuned for the "
            "mean return of 10 noiseless episodes after training (`--fitness eval`), with the "
            f"first round's budget, packs and seeds. {done} of {total} searches completed.\n\n"
            + "\n".join(poi_lines(rounds.second_with_first, pub, ROUND2)) + "\n")


def tuner_summary_rows(pub, rounds: Rounds) -> tuple[list, dict]:
    """The summary's (and README's) tuner rows, and per env the round they come from: each
    env's headline comparisons of the latest round whose held-out runs are all evaluated
    (HEADLINE_ROUNDS), else the first round's two (GWO against random search and TPE)."""
    rows = {env: summary_rows(rounds.first, pub, replace(FULL, envs=(env,))) for env in FULL.envs}
    names = {env: (f"the first round ({FULL.budget_env_steps / 1e6:g} M env steps per search, search "
                   f"seeds {', '.join(map(str, FULL.search_seeds))}, the training's fitness)")
             for env in FULL.envs}
    for plan, headline, text in HEADLINE_ROUNDS:  # a headline compares the round's own kinds
        later = rounds.of(plan)
        for env in plan.envs:
            got = summary_rows(later, pub, replace(plan, envs=(env,), comparisons=headline))
            if not any(r[2].startswith("not evaluated") for r in got):
                rows[env], names[env] = got, text
    return [r for env in FULL.envs for r in rows[env]], names


# Each round after the first, oldest first: (plan, the comparisons the summary shows of it,
# what the summary calls it). The second round: each method against the others under the
# evaluation fitness; the paper-obs round: GWO against each on the paper's own 2DRobot; the
# 20 M round there: each method against the others under each fitness.
HEADLINE_ROUNDS = (
    (ROUND2, ROUND2.comparisons[:3],
     f"the second round ({ROUND2.budget_env_steps / 1e6:g} M env steps per search, search seeds "
     f"{', '.join(map(str, ROUND2.search_seeds))}, tuned for evaluation return)"),
    (PAPER_OBS, PAPER_OBS.comparisons[:2],
     f"the round on the paper's observation ({PAPER_OBS.budget_env_steps / 1e6:g} M env "
     f"steps per search, one search seed, {len(PAPER_OBS.held_out_seeds)} held-out seeds)"),
    (PAPER_OBS_20M, PAPER_OBS_20M.comparisons[:6],
     f"the 20 M round on the paper's observation ({PAPER_OBS_20M.budget_env_steps / 1e6:g} M env steps "
     f"per search, search seeds {', '.join(map(str, PAPER_OBS_20M.search_seeds))}, both fitnesses)"))


def recommendation_section(pub, rounds: Rounds) -> str:
    """How to tune DDPG with this code, the sentence that README's Results quotes
    (reproduce/studies/tuners/verdicts.py), once any search of the second round is stored;
    else nothing."""
    if not any_stored(rounds.second):
        return ""
    return f"\n## {RECOMMENDATION_HEADING}\n\n" + "".join(f"- {b}\n" for b in recommendation_bullets(pub, rounds))


def recommendation_bullets(pub, rounds: Rounds) -> list[str]:
    """How to tune DDPG with this code, a bullet per env: MountainCar's from the second round
    (with the first's kinds), then the paper's own 2DRobot's from the 20 M round once its
    verdicts are all known; each followed, once known, by whether several trainings per wolf
    beat one (verdicts.fitness_seeds_clause)."""
    car, arm = ROUND2.envs[0], PAPER_OBS_20M.envs[0]
    x3 = MC_X3.kind_names()[0]
    bullets = [recommendation(rounds.second_with_first, pub, ROUND2)
               + _then(fitness_seeds_clause(rounds.mc_x3_with_earlier, car, x3, "random-eval", "random"))]
    robot = recommend(rounds.paper_obs_20m, arm, METHODS_20M)
    if robot.known:
        said = recommendation(rounds.paper_obs_20m, pub, PAPER_OBS_20M, METHODS_20M, head="")
        bullets.append(said[0].upper() + said[1:]
                       + _then(fitness_seeds_clause(rounds.paper_obs_20m, arm, x3, "random-by-eval", "random")))
    return bullets


def _then(clause: str | None) -> str:
    """A clause as the sentence that follows another; "" for None."""
    return "" if clause is None else f" {clause[0].upper()}{clause[1:]}."


def paper_obs_section(pub, rounds: Rounds) -> str:
    """The paper-obs round's verdicts (tuners.md's part on the paper's own 2DRobot), once random search
    or TPE has a search stored there; else nothing (its GWO arm alone is no comparison)."""
    if not rounds.paper_obs_started:
        return ""
    run = rounds.paper_obs_run()
    env = ", ".join(pub[e]["name"] for e in PAPER_OBS.envs)
    return (f"\nOn the paper's own {env}: random search and TPE at "
            f"{PAPER_OBS.budget_env_steps:,} env steps, batches of {PAPER_OBS.wolves}, against the "
            "stored paper-scale GWO search read at the same budget. "
            f"{sum(r.completed for r in run)} of {len(run)} searches completed.\n\n"
            + "\n".join(poi_lines(rounds.paper_obs, pub, PAPER_OBS)) + "\n")


def later_sections(pub, rounds: Rounds) -> str:
    """The verdicts of the 20 M round on the paper's own 2DRobot and of MountainCar's searches
    of several trainings per wolf, each once any of its searches is stored; else nothing."""
    text = ""
    for plan, bench, what in (
            (PAPER_OBS_20M, rounds.paper_obs_20m,
             f"every tuner under both fitnesses at {PAPER_OBS_20M.budget_env_steps:,} env steps, batches "
             f"of {PAPER_OBS_20M.wolves}, search seeds {', '.join(map(str, PAPER_OBS_20M.search_seeds))}, "
             "and random search with 3 trainings per wolf"),
            (MC_X3, rounds.mc_x3,
             "random search tuned for evaluation return with 3 trainings per wolf, with the first "
             "rounds' budget, packs and seeds")):
        own = [r for rs in bench.values() for r in rs if not r.search.stored]
        if not any(r.log is not None for r in own):
            continue
        merged = rounds.mc_x3_with_earlier if plan is MC_X3 else bench
        env = ", ".join(pub[e]["name"] for e in plan.envs)
        note = " the paper's own" if plan is PAPER_OBS_20M else ""
        configs = [r for rs in bench.values() for r in rs]
        lines = poi_lines(merged, pub, plan)
        verdicts = ("\n".join(lines) if any("no verdict yet" not in line for line in lines) else
                    f"Its {len(plan.comparisons)} verdicts follow once the configs' held-out runs are "
                    f"evaluated ({sum(r.retested for r in configs)} of {len(configs)} configs so far).")
        text += (f"\nOn{note} {env}: {what}. {sum(r.completed for r in own)} of {len(own)} searches "
                 "completed.\n\n" + verdicts + "\n")
    return text


def paper_claim_section(pub, rounds: Rounds) -> str:
    """What the rounds on the paper's own 2DRobot mean for the paper's claim, the paragraph
    README's Results quotes (reproduce/studies/tuners/verdicts.py): the 20 M round's once
    its verdicts are all known (paper_claim_20m), else the 160 M round's, once random search or
    TPE has a search stored there; else nothing."""
    if not rounds.paper_obs_started:
        return ""
    latest = paper_claim_20m(rounds.paper_obs_20m, pub)
    if latest is not None:
        return f"\n## {QUESTION}\n\n- {latest}\n"
    earlier = [(FULL, rounds.first), (ROUND2, rounds.second_with_first)]
    return "\n".join(paper_claim_lines(rounds.paper_obs, pub, PAPER_OBS, earlier)) + "\n"


def summary_rows_note(pub, round_names: dict) -> str:
    """What the summary's `tuners: ...` rows are: the paragraph above compare.md's summary table
    (round_names as tuner_summary_rows gives it)."""
    return (f"Rows `tuners: ...`: the tuner study (section \"{TUNERS_HEADING}\" below): "
               "each method's best configs at the budget of its searches, retrained on held-out "
               "seeds no search used; per env, the headline comparisons of the latest round whose "
               "held-out runs are all evaluated: " + "; ".join(
                   f"{pub[env]['name']}, {text}" for env, text in round_names.items())
               + f". With {len(FULL.search_seeds)} search seeds x {len(FULL.held_out_seeds)} held-out "
               f"seeds, A and B are {len(FULL.search_seeds) * len(FULL.held_out_seeds)} runs each, "
               f"and the verdict adds the search-seed test: of the {len(FULL.search_seeds) ** 2} "
               "pairs (A's config, B's), those that A's config wins on mean held-out return, and "
               "the exact one-sided p; a round of one search seed compares one config each, "
               "without that test.\n\n")


def tuner_sections(pub, rounds: Rounds) -> str:
    """compare.md's part on the tuner study: its section, then the recommendation and the
    paper-claim paragraph where their rounds are stored."""
    return (f"\n## {TUNERS_HEADING}\n\n" + tuner_section(pub, rounds)
            + recommendation_section(pub, rounds) + paper_claim_section(pub, rounds))
