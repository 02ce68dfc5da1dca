"""Tuner searches on the surrogate: the forest's leaves and draws, the search loop against the
driver's rules (the real random search's wolves, the budget's stop), repeatability, the
reflection control on a landscape of known optimum, and the command's errors."""

import csv
import json
import shutil

import numpy as np
import pytest
from testroot import DATA, ROOT

from optimizer.space import SearchSpace
from reproduce.cli import main
from reproduce.search.searchdir import parse_value
from reproduce.studies.surrogate.model import _Forest, fit
from reproduce.studies.surrogate.search import Arm, Task, chosen, run_search

SPACE = SearchSpace.load()


def _corner_task(budget=20_000_000, wolves=10):
    """A landscape in the space's cube whose learners sit near the lower corner: returns
    near 300 within distance ~0.5 of u = 0.1 in every coordinate, near -100 elsewhere, and
    seed noise of 20; the evaluation return is the same landscape."""
    rng = np.random.default_rng(0)
    x = np.vstack([rng.uniform(size=(1500, SPACE.dims)), rng.uniform(0, 0.35, size=(500, SPACE.dims))])
    y = 400 * np.exp(-((x - 0.1) ** 2).sum(axis=1) / 0.5) - 100 + rng.normal(scale=20, size=len(x))
    model = fit(x, y, "corner", "train")
    return Task(SPACE, {"train": model, "eval": model}, budget, wolves), x, y


@pytest.fixture(scope="module")
def corner():
    return _corner_task()


def test_the_forest_finds_the_leaves_apply_does_and_draws_only_from_them(corner):
    task, x, y = corner
    model = task.surrogates["train"]
    forest = _Forest(model.model, model.leaves)
    q = np.random.default_rng(1).uniform(size=(50, SPACE.dims))
    leaves = model.model.apply(q)
    np.testing.assert_array_equal(forest.nodes(q) - forest.offsets, leaves)
    members = forest.members(q, 40, np.random.default_rng(2))
    for row in range(len(q)):  # every drawn training shares a leaf with the position in some tree
        assert all((model.leaves[m] == leaves[row]).any() for m in members[row])
    # a position inside the learners' region draws learners, one far from it failures
    inside, outside = np.full(SPACE.dims, 0.1), np.full(SPACE.dims, 0.9)
    draws = model.draws(np.vstack([inside, outside]), 200, np.random.default_rng(3))
    assert draws[0].mean() > 150 and draws[1].mean() < -50


def test_random_search_on_the_surrogate_draws_the_real_searchs_wolves(corner):
    """The stored random search (seed 11, 3 wolves a pack): the surrogate's random search with
    the same seed and pack trains the same configs, iteration by iteration."""
    task, _, _ = corner
    with open(DATA / "interrupted" / "random" / "wolves.csv", newline="") as fh:
        stored = list(csv.DictReader(fh))
    settings = json.loads((DATA / "interrupted" / "random" / "search.json").read_text())["settings"]
    wolves = run_search(Arm("random"), Task(SPACE, task.surrogates, 10**9, settings["wolves"]), settings["seed"])
    for k, row in enumerate(stored):
        config = {n: parse_value(row[n]) for n in SPACE.names}
        np.testing.assert_array_equal(wolves.x[k], SPACE.encode(config, clip=True))
        assert wolves.env_steps[k] == config["episodes"] * config["time_steps"]


def test_the_budget_ends_a_search_before_the_first_iteration_whose_predecessors_spent_it(corner):
    task, _, _ = corner
    for arm in (Arm("gwo", schedule="budget"), Arm("random"), Arm("cmaes"), Arm("random", fitness_seeds=3)):
        w = run_search(arm, Task(SPACE, task.surrogates, 5_000_000, 10), 4)
        per_iteration = np.bincount(w.iteration, weights=w.env_steps)
        assert per_iteration[:-1].sum() < 5_000_000 <= per_iteration.sum()
        assert np.all(np.bincount(w.iteration) == 10)
    three = run_search(Arm("random", fitness_seeds=3), Task(SPACE, task.surrogates, 5_000_000, 10), 4)
    one = run_search(Arm("random"), Task(SPACE, task.surrogates, 5_000_000, 10), 4)
    np.testing.assert_array_equal(three.env_steps[:10], 3 * one.env_steps[:10])  # K trainings each


def test_a_fixed_seed_search_gives_the_same_wolves_twice_and_another_seed_others(corner):
    task, _, _ = corner
    small = Task(SPACE, task.surrogates, 4_000_000, 10)
    for arm in (Arm("gwo", iterations=13), Arm("gwo", "eval", "budget"), Arm("tpe"), Arm("cmaes"),
                Arm("random", reflect="random")):
        a, b, c = run_search(arm, small, 7), run_search(arm, small, 7), run_search(arm, small, 8)
        for field in ("x", "train", "eval", "env_steps"):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
        assert not np.array_equal(a.x[:10], c.x[:10])
        assert chosen(a, arm) == chosen(b, arm)


def test_reflection_moves_gwo_on_a_lower_corner_landscape_and_leaves_random_search_alone(corner):
    """Over 40 search seeds: random search's chosen configs score the same with the cube
    reflected (two-sample KS p > 0.05; P(improvement) near 0.5), the control; GWO's drop when
    the optimum it finds near the lower corner is moved to the upper one."""
    from scipy.stats import ks_2samp

    from reproduce.results.stats import probability_of_improvement

    task, _, _ = corner
    model = task.surrogates["train"]

    def scores(arm):
        out = []
        for seed in range(40):
            w = run_search(arm, task, seed)
            out.append(model.predict(w.x[chosen(w, arm)])[0])
        return np.array(out)

    rnd, rnd_flip = scores(Arm("random")), scores(Arm("random", reflect="all"))
    assert ks_2samp(rnd, rnd_flip).pvalue > 0.05
    assert 0.3 < probability_of_improvement(rnd, rnd_flip)[0] < 0.7
    gwo, gwo_flip = scores(Arm("gwo", iterations=13)), scores(Arm("gwo", iterations=13, reflect="all"))
    poi = probability_of_improvement(gwo, gwo_flip)
    assert poi[1] > 0.5, poi  # GWO's unreflected configs score higher, the interval clear of 0.5


def test_an_arm_names_an_unknown_method_or_reflection():
    with pytest.raises(ValueError, match="unknown surrogate search method 'bayes'"):
        Arm("bayes")
    with pytest.raises(ValueError, match="unknown reflection 'half'"):
        Arm("gwo", reflect="half")


def _tree(tmp_path):
    root = tmp_path / "results"
    dest = root / "search" / "MountainCarContinuous-v0" / "tuners" / "uncapped"
    shutil.copytree(DATA / "interrupted" / "random", dest)
    manifest = json.loads((dest / "search.json").read_text())
    manifest["settings"].update(max_episodes=None, max_time_steps=None)
    (dest / "search.json").write_text(json.dumps(manifest))
    return root


def test_the_command_writes_the_same_rows_twice_whatever_the_workers_and_names_bad_input_in_one_line(tmp_path, capsys):
    root = _tree(tmp_path)
    args = ["surrogate", "search", "--results", str(root), "--scenario", "mountaincar-20m", "--seeds", "2"]
    assert main(args) == 2  # the round's 20 M is far beyond the stored search's few hundred steps
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--budget-env-steps 20,000,000 is larger than the data supports" in err[0]
    assert not (root / "surrogate").exists() and not (root / "tables").exists()
    for bad, text in ((["--scenario", "nope"], "unknown surrogate scenario 'nope'"),
                      (["--method", "bayes"], "invalid choice: 'bayes'"),
                      (["--group", "RobotArm-v0"], "`surrogate search` takes --scenario")):
        assert main(["surrogate", "search", "--results", str(root), *bad]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and text in err[0], err
    assert main(["surrogate", "search", "--results", str(root), "--scenario", "robot-scaled-20m",
                 "--budget-env-steps", "100"]) == 2
    assert "no finished wolves of group RobotArm-v0-scaled" in capsys.readouterr().err
    spent = sum(int(r["env_steps"]) for r in csv.DictReader(open(root / "search" / "MountainCarContinuous-v0"
                                                                 / "tuners" / "uncapped" / "wolves.csv")))
    ok = args + ["--budget-env-steps", str(spent), "--method", "random", "--method", "gwo"]
    assert main(ok + ["--workers", "1"]) == 0
    rows = (root / "surrogate" / "search" / "mountaincar-20m.csv").read_text()
    md = (root / "tables" / "surrogate-search.md").read_text()
    assert (root / "figures" / "surrogate_search.png").is_file()
    assert main(ok) == 0  # again, over 2 worker processes: the same rows and table
    assert (root / "surrogate" / "search" / "mountaincar-20m.csv").read_text() == rows
    assert (root / "tables" / "surrogate-search.md").read_text() == md
    table = list(csv.DictReader(rows.splitlines()))
    # one iteration fits the budget: 10 wolves each, both seeds, every gwo and random choice
    assert {r["choice"] for r in table} == {"gwo", "gwo-budget", "gwo-budget-eval", "random", "random-eval",
                                            "random-eval-x3"}
    assert all(r["evaluations"] == "10" for r in table) and len(table) == 12
    assert "`gwo` against `random`" in md and "no real verdict yet" in md


def test_a_verdict_disagrees_only_when_it_points_the_other_way_and_one_side_decides():
    from reproduce.studies.surrogate.search_report import agreement

    assert agreement((0.9, 0.8, 0.99), (0.6, 0.45, 0.7)) == "yes"       # same way, one undecided
    assert agreement((0.11, 0.01, 0.26), (0.56, 0.48, 0.64)) == "**no**"  # real decides, other way
    assert agreement((0.45, 0.3, 0.6), (0.7, 0.6, 0.8)) == "**no**"     # surrogate decides, other way
    assert agreement((0.49, 0.27, 0.69), (0.56, 0.48, 0.64)) == "neither decides"


def test_the_box_answer_follows_the_reflected_scores(tmp_path):
    """GWO's reflected searches scoring far below its own say "in part the box" and name
    them; scoring as its own say "the search"; random search is the control either way."""
    from reproduce.studies.surrogate.outcomes import Outcome
    from reproduce.studies.surrogate.scenarios import scenarios
    from reproduce.studies.surrogate.search_report import box_lines

    paper = next(s for s in scenarios(tmp_path) if s.name == "robot-paper-160m")
    rng = np.random.default_rng(0)

    def rows(name, centre):
        return [Outcome(name, k, 100, 1e6, 0, 0.0, float(centre + rng.normal(scale=20)), 0.5, np.nan, 0)
                for k in range(30)]

    def answer(reflected):
        out = rows("gwo", 100) + rows("random", 0) + rows("random-reflected", 0) + rows("random-reflected-random", 0)
        out += rows("gwo-reflected", reflected) + rows("gwo-reflected-random", reflected)
        return box_lines([(paper, out, {}, "eval")])

    summary, detail = answer(-200)
    assert "In part the box" in summary[0] and "`gwo-reflected`, `gwo-reflected-random`" in detail[0]
    summary, detail = answer(100)
    assert "The search" in summary[0] and "does not move its outcome" in detail[0]
    assert "The control moved" not in detail[0]


@pytest.mark.parametrize("doc, parts", [("README.md", ["## Summary"]),
                                        ("docs/REPRODUCTION.md", ["## The search or the box?",
                                                                  "## Agreement with the real verdicts"])])
def test_readme_and_reproduction_quote_the_stored_surrogate_search_md_exactly(doc, parts):
    from reproduce.report.readme import excerpts, sections

    stored = sections((ROOT / "results" / "tables" / "surrogate-search.md").read_text())
    quoted = excerpts((ROOT / doc).read_text(), "surrogate-search.md")
    assert [name for name, _ in quoted] == parts
    for name, text in quoted:
        assert text == stored[name] and text, f"{doc}'s excerpt of surrogate-search.md is stale: make surrogate"
