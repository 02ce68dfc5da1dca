"""Tables, figures and the comparison, regenerated from a small synthetic results tree."""

import csv
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from testroot import ROOT

from reproduce.paper.compare import compare, search_lines, verdict
from reproduce.paper.figures import draw_runs, figures
from reproduce.paper.tables import table3, table4
from reproduce.report.markdown import fmt, md_table
from reproduce.results.stats import iqm, performance_profile, poi_text, poi_verdict, probability_of_improvement
from reproduce.results.tree import ResultsError, load_all_runs, load_runs, load_search, published, read_episodes
from reproduce.run.rundir import EPISODE_COLUMNS as CSV_COLUMNS

# (env, preset) -> per-seed return generators
SPEC = {
    ("RobotArm-v0", "ddpg"): lambda rng, n: rng.normal(-60, 30, n),
    ("RobotArm-v0", "ddpg-gwo-paper"): lambda rng, n: np.linspace(-20, 80, n) + rng.normal(0, 5, n),
    ("MountainCarContinuous-v0", "ddpg"): lambda rng, n: rng.normal(0, 5, n),
    ("MountainCarContinuous-v0", "ddpg-gwo-paper"): lambda rng, n: rng.normal(50, 10, n),
}


def write_run(d: Path, returns, steps: int = 100):
    d.mkdir(parents=True)
    with open(d / "episodes.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(CSV_COLUMNS)
        for k, r in enumerate(returns):
            avg = float(np.mean(returns[max(0, k - 99):k + 1]))
            w.writerow([k, repr(float(r)), steps, 0, repr(avg), 0.1, -0.2, 0.01])


def write_eval(d: Path, returns, success=None, protocol=True):
    """An eval.csv (and eval.json) as `reproduce evaluate` writes them."""
    success = [0] * len(returns) if success is None else success
    with open(d / "eval.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["episode", "seed", "return", "steps", "terminated", "success",
                    "within_tolerance_frac"])
        for k, (r, s) in enumerate(zip(returns, success)):
            w.writerow([k, 1000 + k, repr(float(r)), 500, 0, int(s), ""])
    (d / "eval.json").write_text(json.dumps({"is_protocol": protocol,
                                             "protocol": "protocol-2026-12-14" if protocol else "custom"}))


def write_search(d: Path, fitness_by_iteration, steps_by_iteration=None, order=None):
    """wolves.csv with the given fitness (and env steps, when given), its rows in `order`
    (a list of (iteration, wolf): the order workers finished) or else in (iteration, wolf)."""
    d.mkdir(parents=True)
    cells = [(it, k) for it, values in enumerate(fitness_by_iteration) for k in range(len(values))]
    with open(d / "wolves.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["iteration", "wolf", "fitness", "status"] + (["env_steps"] if steps_by_iteration else []))
        for it, k in order or cells:
            steps = [steps_by_iteration[it][k]] if steps_by_iteration else []
            w.writerow([it, k, fitness_by_iteration[it][k], "ok"] + steps)
    (d / "search.json").write_text(json.dumps({"budget": {"wolves": 3, "iterations": 2,
                                                               "text": "3 wolves x 2 iterations"},
                                               "status": "completed",
                                               "settings": {"seed": 0, "wolves": 3, "iterations": 2}}))
    (d / "best.toml").write_text("episodes = 7\ngamma = 0.95\ncritic_layers = [32, 64]\n")


@pytest.fixture(scope="module")
def tree(tmp_path_factory):
    root = tmp_path_factory.mktemp("results")
    rng = np.random.default_rng(0)
    data = {}
    for (env_id, preset), gen in SPEC.items():
        data[(env_id, preset)] = []
        for seed in range(5):
            returns = gen(rng, 150)
            data[(env_id, preset)].append(returns)
            write_run(root / "runs" / env_id / preset / f"seed{seed}", returns)
            if env_id == "MountainCarContinuous-v0":  # evaluated; the RobotArm runs are not
                write_eval(root / "runs" / env_id / preset / f"seed{seed}", gen(rng, 30),
                           success=[preset != "ddpg"] * 30)
    write_search(root / "search" / "RobotArm-v0" / "gwo-small", [[1, 5, 2], [3, 9, 4]])
    write_search(root / "search" / "RobotArm-v0" / "random-small", [[1, 5, 2], [6, 0, 1]])
    return root, data


def read_rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_table3_values_match_independent_computation(tree, tmp_path):
    root, data = tree
    md, csv_path = table3(root, tmp_path)
    rows = {(r["env"], r["preset"]): r for r in read_rows(csv_path)}
    assert len(rows) == 4
    for key, seeds in data.items():
        r = rows[key]
        allr = np.concatenate(seeds)
        assert float(r["return_min"]) == pytest.approx(allr.min())
        assert float(r["return_max"]) == pytest.approx(allr.max())
        assert float(r["return_p5"]) == pytest.approx(np.percentile(allr, 5))
        finals = np.sort([s[-100:].mean() for s in seeds])
        assert float(r["final100_iqm"]) == pytest.approx(finals[1:4].mean())  # IQM of 5 = middle 3
        assert float(r["final100_ci_low"]) <= float(r["final100_iqm"]) <= float(r["final100_ci_high"])
        assert finals[0] - 1e-9 <= float(r["final100_ci_low"])
        assert float(r["final100_ci_high"]) <= finals[-1] + 1e-9
        assert r["seeds"] == "5" and r["episodes"] == "150"
    assert rows[("RobotArm-v0", "ddpg")]["published_reward_low"] == "-150"
    assert rows[("MountainCarContinuous-v0", "ddpg-gwo-paper")]["published_reward_high"] == "80"
    text = md.read_text()
    assert "| 2DRobot | DDPG | -150 to 50 |" in text


def test_table4_has_paper_and_search_columns(tree, tmp_path):
    root, _ = tree
    md, csv_path = table4(root, tmp_path)
    rows = {r["hyperparameter"]: r for r in read_rows(csv_path)}
    assert rows["episodes"]["RobotArm-v0 DDPG"] == "1000"
    assert rows["episodes"]["RobotArm-v0 DDPG-GWO (paper)"] == "892"
    assert rows["episodes"]["RobotArm-v0 DDPG-GWO (our small-budget search)"] == "7"
    assert rows["critic_layers"]["MountainCarContinuous-v0 DDPG-GWO (paper)"] == "(63, 128)"
    assert rows["episodes"]["MountainCarContinuous-v0 DDPG-GWO (our small-budget search)"] == "n/a"
    assert rows["episodes"]["RobotArm-v0 DDPG-GWO (our paper-scale search)"] == "n/a"  # none stored
    assert "- RobotArm-v0 `gwo-small` (completed): 3 wolves x 2 iterations" in md.read_text()
    assert "- RobotArm-v0 `gwo-paper`: no stored search" in md.read_text()
    assert "- MountainCarContinuous-v0 `gwo-small`: no stored search" in md.read_text()


def test_figures_are_written(tree, tmp_path):
    root, _ = tree
    paths = figures(root, tmp_path)
    names = sorted(p.name for p in paths)
    assert names == ["eval_profiles.png", "fig4.png", "fig5.png", "fig6.png", "fig7.png", "fig8.png",
                     "search_small_gwo_vs_random.png"]  # no paper-scale search in this tree
    from PIL import Image

    for p in paths:
        with Image.open(p) as im:
            assert im.size[0] >= 800 and im.size[1] >= 450
            assert len(set(im.convert("RGB").getdata())) > 50  # drawn, not blank


def test_compare_reports_shares_and_verdicts(tree, tmp_path):
    root, data = tree
    text = compare(root, tmp_path / "compare.md")
    assert (tmp_path / "compare.md").read_text() == text
    car = np.concatenate(data[("MountainCarContinuous-v0", "ddpg-gwo-paper")])
    share = 100 * np.mean((car >= 20) & (car <= 80))
    assert "| MountainCarContinuous | DDPG-GWO (paper's values) | 20 to 80 |" in text
    assert f"{share:.0f}%" in text
    assert ("MountainCarContinuous, DDPG-GWO (paper's values) over DDPG, on evaluation return: "
            "yes; P(improvement) 1.00 [1.00, 1.00]") in text
    # success share of episodes, then seeds that solve with the Wilson interval (5 of 5:
    # [0.566, 1]; 0 of 5: [0, 0.434])
    assert "| 100% | 5 of 5 [57%, 100%] |" in text and "| 0% | 0 of 5 [0%, 43%] |" in text
    # the RobotArm runs have no eval.csv: a marked column, and no verdict
    assert "**not evaluated (5 of 5 seeds lack eval.csv: `python -m reproduce evaluate RUN_DIR`)**" in text
    assert "2DRobot, DDPG-GWO (paper's values) over DDPG, on evaluation return: no verdict" in text
    assert ("2DRobot: one search seed (seed 0): at equal evaluations, GWO found the better wolf "
            "(best fitness GWO 9.000 vs random 6.000; 6 vs 6 evaluations, env steps not recorded); "
            "at equal env steps: no answer, env steps not recorded; with one search seed "
            "this is not a general answer") in text
    assert "MountainCarContinuous: no stored small-budget GWO and random search pair" in text
    assert "- 2DRobot: not stored yet" in text  # no paper-scale search in this tree


def test_gwo_against_random_at_equal_env_steps_counts_in_iteration_wolf_order(tmp_path):
    # GWO spends 60 env steps in all; random spends 80, so at equal env steps only random's
    # first evaluations in (iteration, wolf) order count: 10 + 20 + 10 + 5 = 45, and the next
    # (30) would pass 60. Its best, 10, is iteration 1 wolf 2: finished first by its worker
    # (written first), but generated last, so it is outside the equal-steps budget.
    write_search(tmp_path / "search" / "RobotArm-v0" / "gwo-small", [[1, 5, 2], [3, 9, 4]],
                 [[10] * 3, [10] * 3])
    write_search(tmp_path / "search" / "RobotArm-v0" / "random-small", [[1, 5, 2], [6, 0, 10]],
                 [[10, 20, 10], [5, 30, 5]], order=[(0, 0), (0, 1), (0, 2), (1, 2), (1, 0), (1, 1)])
    rnd = load_search(tmp_path, "RobotArm-v0", "random-small")
    steps, best = rnd.spending()
    assert steps.tolist() == [10, 30, 40, 45, 75, 80] and best.tolist() == [1, 5, 5, 6, 6, 10]
    assert rnd.best_within(60) == (6.0, 4) and rnd.best_within(9) == (-np.inf, 0)
    robot = search_lines(tmp_path, published())[0]
    assert robot == ("- 2DRobot: one search seed (seed 0): at equal evaluations, random search found "
                     "the better wolf (best fitness GWO 9.000 vs random 10.000; 6 vs 6 evaluations, "
                     "60 vs 80 env steps); at equal env steps (the first 60 of each), GWO found the "
                     "better wolf (best fitness GWO 9.000 in 6 evaluations vs random 6.000 in 4); "
                     "with one search seed this is not a general answer")


def test_exact_rank_test_matches_the_hand_counted_null_distribution():
    """3 against 3: the 20 splits of 6 distinct values give U = 0..9 with counts
    1, 1, 2, 3, 3, 3, 3, 2, 1, 1, so P(U >= 9) = 1/20, P(U >= 6) = 7/20, P(U >= 0) = 1."""
    from reproduce.results.stats import exact_rank_test

    assert exact_rank_test([3, 4, 5], [0, 1, 2]) == (9.0, 9, 0.05)
    assert exact_rank_test([0, 4, 5], [1, 2, 3]) == (6.0, 9, pytest.approx(0.35))
    assert exact_rank_test([0, 1, 2], [3, 4, 5]) == (0.0, 9, 1.0)
    assert exact_rank_test([1, 1, 1], [1, 1, 1]) == (4.5, 9, 1.0)   # all tied: every split ties
    assert exact_rank_test([2.0], [1.0]) == (1.0, 1, 0.5)
    with pytest.raises(ValueError, match="at least one value"):
        exact_rank_test([], [1.0])


def test_wilson_interval_matches_hand_computed_values():
    from reproduce.results.stats import wilson_interval

    # 1 of 5: p = 0.2, z^2 = 3.8415: centre 0.58415 / 1.76829 = 0.33034, half 0.29413
    assert wilson_interval(1, 5) == pytest.approx((0.03622, 0.62447), abs=1e-5)
    assert wilson_interval(0, 20) == pytest.approx((0.0, 0.16113), abs=1e-5)
    assert wilson_interval(10, 20) == pytest.approx((0.29930, 0.70070), abs=1e-5)
    low, high = wilson_interval(20, 20)
    assert high == 1.0 and low == pytest.approx(1 - 0.16113, abs=1e-5)  # symmetric to 0 of 20
    with pytest.raises(ValueError, match="a count of 6 out of 5"):
        wilson_interval(6, 5)


def test_a_share_reads_k_of_n_with_its_wilson_interval_and_n_a_with_nothing_counted():
    from reproduce.results.stats import share_text

    assert share_text(1, 5) == "1 of 5 [4%, 62%]"  # the interval above: [0.03622, 0.62447]
    assert share_text(1, 5, digits=1) == "1 of 5 [3.6%, 62.4%]"
    assert share_text(4, 15) == "4 of 15 [11%, 52%]"  # Wilson 4 of 15: [0.1090, 0.5195]
    assert share_text(2, 30, 1) == "2 of 30 [1.8%, 21.3%]"  # [0.0185, 0.2132]
    assert share_text(10, 20, interval=False) == "10 of 20"
    assert share_text(0, 0) == share_text(0, 0, interval=False) == "n/a"  # no NaN interval


def test_a_seed_solves_when_half_its_protocol_episodes_succeed(tmp_path):
    """Seeds with 15, 14, 30, 0 and 16 of 30 successful episodes: seeds 0, 2 and 4 solve.
    The summary row, the verdict line and Table 3 give both presets' counts."""
    rng = np.random.default_rng(4)
    car = "MountainCarContinuous-v0"
    for preset, wins in (("ddpg", (15, 14, 30, 0, 16)), ("ddpg-gwo-paper", (30,) * 5)):
        for seed, k in enumerate(wins):
            d = tmp_path / "runs" / car / preset / f"seed{seed}"
            write_run(d, rng.normal(0, 1, 120))
            score = 90.0 if preset == "ddpg-gwo-paper" else 0.0
            write_eval(d, score + rng.normal(0, 1, 30), success=[1] * k + [0] * (30 - k))
    runs = load_runs(tmp_path, car, "ddpg")
    from reproduce.results.evals import load_evals

    ev = load_evals(runs)
    assert ev.solved_seeds() == [0, 2, 4] and ev.which_solve_text() == "all but seeds 1, 3"
    assert ev.solves_text() == "3 of 5 [23%, 88%]"  # Wilson 3 of 5: [0.2307, 0.8824]
    text = compare(tmp_path)
    summary = next(ln for ln in text.splitlines() if ln.startswith("| MountainCarContinuous | `ddpg-gwo-paper`"))
    assert summary.startswith("| MountainCarContinuous | `ddpg-gwo-paper` over `ddpg` | yes | "
                              "1.00 [1.00, 1.00] | 5 of 5 [57%, 100%] | 3 of 5 [23%, 88%] |")
    line = next(ln for ln in text.splitlines() if ln.startswith("- MountainCarContinuous, DDPG-GWO"))
    assert "; solves 5 of 5 (all) vs 3 of 5 (all but seeds 1, 3); trained on" in line
    import re

    # every seed a row, its evaluation in bold where it solves: seed 1 of DDPG does not
    cells = {ln.split(" | ")[0]: ln.split(" | ")[1:] for ln in text.split("## Every seed")[1].splitlines()
             if re.match(r"\| \d+ \|", ln)}
    assert sorted(cells) == [f"| {k}" for k in range(5)]
    assert re.fullmatch(r"-?[0-9.]+ / -?[0-9.]+", cells["| 1"][0])
    assert re.fullmatch(r"-?[0-9.]+ / \*\*-?[0-9.]+\*\*", cells["| 2"][0])
    _, csv_path = table3(tmp_path, tmp_path / "tables")
    rows = {r["preset"]: r for r in read_rows(csv_path)}
    assert rows["ddpg"]["eval_seeds_solved"] == "3" and rows["ddpg-gwo-paper"]["eval_seeds_solved"] == "5"
    assert float(rows["ddpg"]["eval_seeds_solved_ci_low"]) == pytest.approx(0.23072, abs=1e-5)


def test_verdict_rules():
    assert verdict((2, 3), (0, 1)) == "yes"
    assert verdict((0, 1), (2, 3)) == "no"
    assert verdict((0, 2), (1, 3)).startswith("unclear")


def test_missing_and_malformed_results_name_the_file(tmp_path):
    with pytest.raises(ResultsError, match="no stored runs"):
        load_all_runs(tmp_path)
    bad = tmp_path / "runs" / "RobotArm-v0" / "ddpg" / "seed0"
    bad.mkdir(parents=True)
    with pytest.raises(ResultsError, match="missing results file: .*seed0/episodes.csv"):
        load_all_runs(tmp_path)
    (bad / "episodes.csv").write_text("episode,return\n0,1.0\n")
    with pytest.raises(ResultsError, match="malformed .*episodes.csv: no column 'steps'"):
        read_episodes(bad / "episodes.csv")
    (bad / "episodes.csv").write_text("episode,return,steps,running_avg_100\n0,abc,1,1\n")
    with pytest.raises(ResultsError, match="malformed .*episodes.csv"):
        read_episodes(bad / "episodes.csv")
    (bad / "episodes.csv").write_text("episode,return,steps,running_avg_100\n0,1,1,1\n2,1,1,1\n")
    with pytest.raises(ResultsError, match="not numbered"):
        read_episodes(bad / "episodes.csv")


def per_step_tree(root: Path, eval_per_step: dict, rng) -> Path:
    """2DRobot runs whose training reward per step is the same for both presets (-0.6) but
    whose episodes are 500 and 122 steps long, and evaluated at the common 500 steps with
    the given per-step evaluation reward of each preset."""
    for preset, steps in (("ddpg", 500), ("ddpg-gwo-paper", 122)):
        for seed in range(5):
            d = root / "runs" / "RobotArm-v0" / preset / f"seed{seed}"
            write_run(d, steps * (-0.6 + rng.normal(0, 0.02, 150)), steps=steps)
            write_eval(d, 500 * (eval_per_step[preset] + rng.normal(0, 0.02, 30)))
    return root


def test_episode_length_alone_does_not_win_the_verdict(tmp_path):
    rng = np.random.default_rng(1)
    same = per_step_tree(tmp_path / "same", {"ddpg": -0.6, "ddpg-gwo-paper": -0.6}, rng)
    text = compare(same)
    # the training returns differ about fourfold (-300 against -73), the old rule said yes
    runs = load_all_runs(same)
    assert verdict(tuple(np.percentile(runs[("RobotArm-v0", "ddpg-gwo-paper")].final_means(), [0, 100])),
                   tuple(np.percentile(runs[("RobotArm-v0", "ddpg")].final_means(), [0, 100]))) == "yes"
    line = next(ln for ln in text.splitlines() if ln.startswith("- 2DRobot, DDPG-GWO (paper's"))
    assert "on evaluation return: " in line and ": yes" not in line
    better = per_step_tree(tmp_path / "better", {"ddpg": -0.6, "ddpg-gwo-paper": -0.2}, rng)
    line = next(ln for ln in compare(better).splitlines()
                if ln.startswith("- 2DRobot, DDPG-GWO (paper's"))
    assert "on evaluation return: yes; P(improvement) 1.00" in line
    assert "Metric: evaluation return under the protocol" in compare(better)


def test_a_results_tree_without_eval_csv_gets_a_marked_column(tmp_path):
    rng = np.random.default_rng(2)
    for preset in ("ddpg", "ddpg-gwo-paper"):
        for seed in range(2):
            write_run(tmp_path / "runs" / "MountainCarContinuous-v0" / preset / f"seed{seed}",
                      rng.normal(0, 1, 120))
    text = compare(tmp_path)
    assert text.count("**not evaluated (2 of 2 seeds lack eval.csv: `python -m reproduce "
                      "evaluate RUN_DIR`)**") == 2
    assert "over DDPG, on evaluation return: no verdict, not evaluated" in text
    md, _ = table3(tmp_path, tmp_path / "tables")
    assert "**not evaluated" in md.read_text()
    # an evaluation that is not the protocol's does not count either
    for seed in range(2):
        for preset in ("ddpg", "ddpg-gwo-paper"):
            write_eval(tmp_path / "runs" / "MountainCarContinuous-v0" / preset / f"seed{seed}",
                       rng.normal(0, 1, 30), protocol=False)
    assert "not evaluated under the protocol (2 of 2 seeds" in compare(tmp_path)


def test_a_figure_has_one_line_per_seed_and_its_range_covers_them(tree):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    root, data = tree
    runs = load_runs(root, "RobotArm-v0", "ddpg")
    fig, ax = plt.subplots()
    draw_runs(ax, runs, "tab:blue")
    seed_lines = [ln for ln in ax.lines if (ln.get_gid() or "").startswith("seed")]
    assert sorted(ln.get_gid() for ln in seed_lines) == [f"seed{k}" for k in range(5)]
    for ln, avg in zip(seed_lines, runs.running_avg):
        np.testing.assert_allclose(ln.get_ydata(), avg)
    assert [ln.get_gid() for ln in ax.lines].count("median") == 1
    low, high = ax.get_ylim()
    everything = np.concatenate(runs.returns + runs.running_avg)
    assert low <= everything.min() and everything.max() <= high
    plt.close(fig)


def test_stats_follow_rliable_definitions():
    assert iqm([1, 2, 3, 4, 100]) == pytest.approx(3.0)  # middle three of five
    hi, lo = np.array([5.0, 6, 7, 8]), np.array([1.0, 2, 3, 4])
    assert probability_of_improvement(hi, lo) == (1.0, 1.0, 1.0)
    assert probability_of_improvement(lo, hi)[0] == 0.0
    assert probability_of_improvement(lo, lo)[0] == pytest.approx(0.5)
    p, low, high = probability_of_improvement(np.array([1.0, 5, 6]), np.array([2.0, 3, 4]))
    assert p == pytest.approx(6 / 9) and 0 <= low <= p <= high <= 1
    assert poi_verdict((0.9, 0.6, 1.0)) == "yes" and poi_verdict((0.1, 0.0, 0.4)) == "no"
    assert poi_verdict((0.6, 0.3, 0.9)).startswith("unclear")
    assert poi_verdict((0.5, float("nan"), float("nan"))).startswith("unclear (needs")
    assert poi_text((0.7249, 0.5351, 0.875)) == "0.72 [0.54, 0.88]"
    point, band_low, band_high = performance_profile([1.0, 2, 3, 4], [0, 2.5, 10])
    np.testing.assert_allclose(point, [1.0, 0.5, 0.0])
    assert np.all(band_low <= point) and np.all(point <= band_high)


def test_markdown_table_and_cells_by_hand():
    assert md_table(["a", "b"], [["1", "x"], ["2", "y"]]) == "| a | b |\n|---|---|\n| 1 | x |\n| 2 | y |\n"
    assert fmt(1.25, 1) == "1.2" and fmt(-1.26, 1) == "-1.3" and fmt(float("nan")) == "n/a" and fmt(3, 2) == "3.00"


def test_table4_shows_the_reported_runs_config_and_marks_unsearched_values(tree, tmp_path):
    import shutil

    root, _ = tree
    own = tmp_path / "results"
    shutil.copytree(root, own)
    search = own / "search" / "RobotArm-v0" / "gwo-small"
    (search / "wolves.csv").write_text(
        "iteration,wolf,episodes,time_steps,episodes_used,time_steps_used,env_steps,fitness\n"
        "0,0,1000,122,5,122,610,-5\n0,1,300,400,5,200,1000,-9\n")
    run = own / "runs" / "RobotArm-v0" / "ddpg-gwo-small" / "seed0"
    write_run(run, np.zeros(10))
    (run / "config.toml").write_text("episodes = 1000\ntime_steps = 122\ngamma = 0.9\n")
    (run / "run.json").write_text(json.dumps({"config_file": "results/search/RobotArm-v0/gwo/ddpg-gwo.toml"}))
    md, csv_path = table4(own, tmp_path / "t")
    rows = {r["hyperparameter"]: r for r in read_rows(csv_path)}
    column = "RobotArm-v0 DDPG-GWO (our small-budget search)"
    assert rows["episodes"][column] == "1000 (searched at <= 5)"
    assert rows["time_steps"][column] == "122"  # evaluated as is
    assert rows["gamma"][column] == "0.9"
    assert "2 evaluations, 1,610 env steps used, one search seed (seed 0)" in md.read_text()


COMPARE_MD = """# Rerun against the published results

Intro.

| env | value |
|---|---|
| A | 1.5 |

## First verdicts

Metric text.

- A over B: yes
- C over D: no

## Second

- only line

## Summary

A table in a section.

| a | b |
|---|---|
| 1 | 2 |
"""


def test_readme_excerpts_are_rewritten_from_compare_md_and_prose_is_kept():
    from reproduce.report.readme import excerpts, refreshed

    readme = ("# Title\n\nOwn prose.\n\n<!-- compare.md: table -->\n| env | value |\n| B | 9 |\n"
              "<!-- /compare.md -->\n\n### Verdicts, in README's words\n\n"
              "<!-- compare.md: ## First verdicts -->\n- stale line\n<!-- /compare.md -->\nEnd.\n")
    new = refreshed(readme, COMPARE_MD)
    assert excerpts(new) == [("table", "| env | value |\n|---|---|\n| A | 1.5 |"),
                             ("## First verdicts", "- A over B: yes\n- C over D: no")]
    assert "stale line" not in new and "| B | 9 |" not in new
    assert new.startswith("# Title\n\nOwn prose.\n\n") and new.endswith("\nEnd.\n")
    assert "### Verdicts, in README's words" in new and "Metric text." not in new
    assert refreshed(new, COMPARE_MD) == new  # a second refresh changes nothing
    # a section's table is quoted like its bullets
    table = refreshed("<!-- compare.md: ## Summary -->\n<!-- /compare.md -->\n", COMPARE_MD)
    assert excerpts(table) == [("## Summary", "| a | b |\n|---|---|\n| 1 | 2 |")]


@pytest.mark.parametrize("readme, message", [
    ("<!-- compare.md: ## Third -->\n- x\n<!-- /compare.md -->\n",
     "README quotes compare.md part\\(s\\) that compare.md does not have: ## Third"),
    ("text\n<!-- compare.md: table -->\n| a |\n", "README excerpt 'table' \\(line 2\\) has no closing"),
])
def test_readme_excerpt_errors_name_the_problem(readme, message):
    from reproduce.config import ConfigError
    from reproduce.report.readme import refreshed

    with pytest.raises(ConfigError, match=message):
        refreshed(readme, COMPARE_MD)


def test_compare_with_readme_refuses_a_readme_without_markers(tree, tmp_path, capsys):
    from reproduce.cli import main

    root, _ = tree
    (tmp_path / "README.md").write_text("# no markers\n")
    assert main(["compare", "--results", str(root), "--out", str(tmp_path / "c.md"),
                 "--readme", str(tmp_path / "README.md")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"error: {tmp_path / 'README.md'} has no '<!-- compare.md: ... -->' excerpt markers"]
    assert (tmp_path / "README.md").read_text() == "# no markers\n"


def test_stored_readme_quotes_the_stored_compare_md_exactly():
    from reproduce.report.readme import excerpts, sections

    repo = ROOT
    quoted = excerpts((repo / "README.md").read_text())
    parts = sections((repo / "results" / "tables" / "compare.md").read_text())
    assert [name for name, _ in quoted] == ["## Headline", "## Is GWO why DDPG learns the paper's own 2DRobot?",
                                            "## How to tune DDPG with this code"]
    for name, content in quoted:
        assert content == parts[name], f"README's excerpt '{name}' is stale: run make compare"


def test_readme_is_a_front_page_with_its_findings_first():
    """README: at most about 150 lines; its first section is what we found, a headline table
    of at most 5 rows and at most 6 short bullets, linking to the full comparison; then the
    figure, the quick start, the Python example, the tests, the glossary and the docs."""
    repo = ROOT
    text = (repo / "README.md").read_text()
    assert len(text.splitlines()) <= 150, len(text.splitlines())
    headings = [ln for ln in text.splitlines() if ln.startswith("## ")]
    assert headings == ["## What we found", "## Quick start", "## Use a trained agent from Python",
                        "## Tests", "## Glossary", "## Documentation"]
    section = text.split("\n## What we found\n", 1)[1].split("\n## ", 1)[0]
    rows = [ln for ln in section.splitlines() if ln.startswith("| ") and not ln.startswith("| env")]
    bullets = [ln for ln in section.splitlines() if ln.startswith("- ")]
    assert 1 <= len(rows) <= 5 and 1 <= len(bullets) <= 6
    assert all(len(b.split()) <= 80 for b in bullets)
    assert "results/tables/compare.md" in section and "figures/fig8.png" in section
    for term in ("Wolf", "Fitness", "Evaluation protocol", "Solves", "Held-out seeds", "P(improvement)",
                 "IQM", "TPE"):
        assert f"**{term}**" in text.split("\n## Glossary\n", 1)[1], term


def test_verdicts_give_both_training_budgets_and_our_search_meets_the_papers_values(tmp_path):
    root = tmp_path / "results"
    rng = np.random.default_rng(3)
    car = "MountainCarContinuous-v0"
    # (preset, steps per episode, evaluation mean); 120 episodes per seed, and DDPG's seed 4
    # with 60-step episodes (as when MountainCar's goal ends them early)
    for preset, steps, score in (("ddpg", 100, 0.0), ("ddpg-gwo-paper", 40, 10.0), ("ddpg-gwo", 70, 90.0)):
        for seed in range(5):
            d = root / "runs" / car / preset / f"seed{seed}"
            write_run(d, rng.normal(0, 1, 120), steps=60 if (preset, seed) == ("ddpg", 4) else steps)
            write_eval(d, score + rng.normal(0, 1, 30), success=[score > 50] * 30)
    text = compare(root)
    rows = {line.split(" | ")[1]: line for line in text.splitlines() if line.startswith("| MountainCar")}
    assert rows["DDPG"].endswith("| 7,200 to 12,000 | 5 |")  # 120 x 60 and 120 x 100
    assert rows["DDPG-GWO (paper's values)"].endswith("| 4,800 | 5 |")
    assert rows["DDPG-GWO (our paper-scale search)"].endswith("| 8,400 | 5 |")
    verdicts = [line for line in text.splitlines() if line.startswith("- MountainCar")]
    assert verdicts[1].startswith("- MountainCarContinuous, DDPG-GWO (our paper-scale search) over "
                                  "DDPG, on evaluation return: yes; P(improvement) 1.00 [1.00, 1.00]")
    assert verdicts[1].endswith("; trained on 8,400 vs 7,200 to 12,000 env steps per seed")
    assert verdicts[2].startswith("- MountainCarContinuous, DDPG-GWO (our paper-scale search) over "
                                  "DDPG-GWO (paper's values), on evaluation return: yes")
    assert verdicts[2].endswith("; trained on 8,400 vs 4,800 env steps per seed")
    # one search seed behind the config, from the search that found it (none stored here: "?")
    assert ("DDPG-GWO (our paper-scale search) (`ddpg-gwo`) is the best wolf of one `gwo-paper` search "
            "per env (search seed ?). Its 5 seeds train that one config again") in text
    assert ("Finding it took the search an unstored number of env steps on MountainCarContinuous, "
            "which the verdicts' training env steps per seed leave out.") in text
    write_search(root / "search" / car / "gwo-paper", [[1, 5, 2], [3, 9, 4]])
    assert "`gwo-paper` search per env (search seed 0)." in compare(root)
    assert "took the search unrecorded env steps in 6 evaluations on MountainCarContinuous" in compare(root)
    shutil.rmtree(root / "search" / car / "gwo-paper")
    write_search(root / "search" / car / "gwo-paper", [[1, 5, 2], [3, 9, 4]],
                 steps_by_iteration=[[100, 2000, 300], [40, 5, 60000]])
    assert "took the search 62,445 env steps in 6 evaluations on MountainCarContinuous" in compare(root)


def test_the_summary_leaves_the_small_search_to_the_verdict_lines(tmp_path):
    """`ddpg-gwo-small` gets its verdict line but no summary row (README's one screen); with no
    tuner study stored the summary has no `tuners:` rows either."""
    root = tmp_path / "results"
    rng = np.random.default_rng(4)
    car = "MountainCarContinuous-v0"
    for preset, score in (("ddpg", 0.0), ("ddpg-gwo-small", 10.0)):
        for seed in range(3):
            d = root / "runs" / car / preset / f"seed{seed}"
            write_run(d, rng.normal(0, 1, 120), steps=100)
            write_eval(d, score + rng.normal(0, 1, 30), success=[False] * 30)
    text = compare(root)
    summary = text.split("\n## Summary\n", 1)[1].split("\n## ", 1)[0]
    assert "| env |" not in summary and "tuners:" not in summary
    assert "- only verdicts the summary leaves out (`ddpg-gwo-small`): see the verdict lines below" in summary
    lines = [ln for ln in text.splitlines() if ln.startswith("- MountainCarContinuous, DDPG-GWO (our small")]
    assert len(lines) == 1 and "over DDPG, on evaluation return: yes; P(improvement) 1.00" in lines[0]


def test_every_stored_run_is_completed_and_evaluated_under_the_protocol():
    """The rerun's 10 presets, and no other folder but the tuner study's, under
    results/runs; each holds exactly seeds 0-19, every one
    completed, with a protocol eval.csv of its current actor weights: no partial or
    unevaluated run is stored. The tuner study's held-out runs are runs of one of its completed searches, with
    held-out seeds only, and as complete."""
    from reproduce.config import RESULTS_DIR
    from reproduce.pipeline import FULL, PAPER_PRESETS, SCALED_ENVS, SCALED_PRESETS, _evaluated
    from reproduce.run.rundir import run_completed
    from reproduce.studies.tuners import commands as tuner_commands
    from reproduce.studies.tuners import plan as tuner_plan

    expected = {(env_id, preset) for env_id in ("RobotArm-v0", "MountainCarContinuous-v0")
                for preset in (*PAPER_PRESETS, "ddpg-gwo", "ddpg-gwo-small")}
    expected |= {(env_id, preset) for env_id in SCALED_ENVS for preset in SCALED_PRESETS}
    stored = {(d.parent.name, d.name) for d in (RESULTS_DIR / "runs").glob("*/*") if d.is_dir()}
    folders = {plan.directory for plan in tuner_plan.ROUNDS}  # tuners, paper-obs
    assert stored - {(e, f) for e in tuner_plan.ENV_SETS for f in folders} == expected
    assert len(expected) == 10
    planned = {(s.env_id, s.runs_key): (s, plan) for plan in tuner_plan.ROUNDS
               for s in [*tuner_plan.searches(plan), *tuner_plan.selections(plan)]}
    for d in sorted(d for f in folders for d in (RESULTS_DIR / "runs").glob(f"*/{f}/*")):
        s, plan = planned.get((d.parent.parent.name, f"{d.parent.name}/{d.name}"), (None, None))
        assert s is not None and tuner_commands.completed(s, RESULTS_DIR), d
        seeds = {int(r.name[4:]) for r in d.iterdir() if r.is_dir()}
        assert seeds <= set(plan.held_out_seeds), d
        for k in seeds:
            assert run_completed(d / f"seed{k}") and _evaluated(d / f"seed{k}"), d / f"seed{k}"
    assert FULL.seeds == tuple(range(20))
    for env_id, preset in sorted(expected):
        base = RESULTS_DIR / "runs" / env_id / preset
        seeds = sorted(int(d.name[4:]) for d in base.iterdir())
        assert seeds == list(FULL.seeds), base
        for k in seeds:
            assert run_completed(base / f"seed{k}") and _evaluated(base / f"seed{k}"), base / f"seed{k}"


def test_seed_labels_keep_the_extremes_and_never_overlap():
    from reproduce.paper.figures import labelled_seeds

    # median 2.505: 10 and 0 are the extremes; 0.01 sits within the gap of 0; 5 is clear
    assert labelled_seeds([0.0, 0.01, 5.0, 10.0], gap=1.0) == [0, 2, 3]
    values = np.random.default_rng(5).normal(0, 1, 20)
    kept = labelled_seeds(values, gap=0.3)
    assert int(np.argmax(values)) in kept and int(np.argmin(values)) in kept
    assert all(abs(values[i] - values[j]) >= 0.3 for i in kept for j in kept if i < j)


def test_claims_table_reads_each_published_range_against_the_final_100_iqm(tmp_path):
    rng = np.random.default_rng(6)
    car, arm = "MountainCarContinuous-v0", "RobotArm-v0"
    for env_id, preset, level in ((car, "ddpg", 30.0), (car, "ddpg-gwo-paper", 50.0), (arm, "ddpg", -200.0),
                                  (arm, "ddpg-gwo-paper", -50.0)):
        for seed in range(3):
            d = tmp_path / "runs" / env_id / preset / f"seed{seed}"
            write_run(d, level + rng.normal(0, 1, 120))
            if env_id == car:
                write_eval(d, level + rng.normal(0, 1, 30), success=[level > 40] * 30)
    text = compare(tmp_path)
    section = text.split("## Claims checked")[1].split("\n## ")[0]
    claims = {ln.split(" | ")[0][2:]: ln.split(" | ")[1:] for ln in section.splitlines()
              if ln.startswith("| ") and "---" not in ln}
    assert claims["MountainCarContinuous: DDPG's training reward lies in -15 to 15 (Table 1's values)"][0] == \
        "not reproduced (above the range)"
    assert claims["MountainCarContinuous: DDPG-GWO's training reward lies in 20 to 80 (Table 4's values)"][0] == \
        "reproduced"
    assert claims["2DRobot: DDPG's training reward lies in -150 to 50 (Table 1's values)"][0] == \
        "not reproduced (below the range)"
    beats = claims["MountainCarContinuous: DDPG-GWO beats DDPG (Table 4's values against Table 1's)"]
    assert beats[0] == "yes" and beats[1].endswith("solves 3 of 3 vs 0 of 3")
    assert claims["2DRobot: DDPG-GWO beats DDPG (Table 4's values against Table 1's)"][0] == "not evaluated"
    evidence = claims["MountainCarContinuous: DDPG-GWO's training reward lies in 20 to 80 (Table 4's values)"][1]
    assert evidence.startswith("final-100 IQM 49.9") and "over 3 seeds; 100% of training episodes inside" in evidence


def test_reproduction_notes_open_with_the_stored_claims_table():
    from reproduce.report.readme import excerpts, sections

    repo = ROOT
    notes = (repo / "docs" / "REPRODUCTION.md").read_text()
    assert notes.split("\n## ")[1].startswith("Results at a glance\n")  # the first sections
    assert notes.split("\n## ")[2].startswith("Claims checked\n")
    parts = sections((repo / "results" / "tables" / "compare.md").read_text())
    quoted = excerpts(notes)
    assert [name for name, _ in quoted] == ["## Summary", "## Claims checked", "## How to tune DDPG with this code"]
    for name, content in quoted:
        assert content == parts[name], f"docs/REPRODUCTION.md's excerpt '{name}' is stale: make compare"


def test_a_pruned_wolf_is_never_the_best_of_a_stored_search(tmp_path):
    """A TPE wolf stopped by the pruner (status `pruned`) keeps its fitness so far in
    wolves.csv but is never the best wolf, the best so far, or the best within a budget."""
    d = tmp_path / "search" / "RobotArm-v0" / "tpe-s0"
    d.mkdir(parents=True)
    (d / "wolves.csv").write_text("iteration,wolf,fitness,status,env_steps\n0,0,1.0,ok,10\n0,1,50.0,pruned,4\n"
                                  "1,0,3.0,ok,10\n1,1,-inf,failed: NaN,10\n")
    (d / "search.json").write_text(json.dumps({"status": "completed", "settings": {"seed": 0}}))
    log = load_search(tmp_path, "RobotArm-v0", "tpe-s0")
    assert log.best_index() == 2 and log.best_per_iteration().tolist() == [1.0, 3.0]
    steps, best = log.spending()
    assert steps.tolist() == [10, 14, 24, 34] and best.tolist() == [1.0, 1.0, 3.0, 3.0]
    assert log.best_within(14) == (1.0, 2)
