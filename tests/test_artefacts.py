"""Tables, figures and the comparison, regenerated from a small synthetic results tree."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from reproduce.artefacts.compare import compare, verdict
from reproduce.artefacts.figures import figures
from reproduce.artefacts.results import ResultsError, load_all_runs, read_episodes
from reproduce.artefacts.tables import table3, table4
from reproduce.run.rundir import EPISODE_COLUMNS as CSV_COLUMNS

# (env, preset) -> per-seed return generators
SPEC = {
    ("RobotArm-v0", "ddpg"): lambda rng, n: rng.normal(-60, 30, n),
    ("RobotArm-v0", "ddpg-gwo-paper"): lambda rng, n: np.linspace(-20, 80, n) + rng.normal(0, 5, n),
    ("MountainCarContinuous-v0", "ddpg"): lambda rng, n: rng.normal(0, 5, n),
    ("MountainCarContinuous-v0", "ddpg-gwo-paper"): lambda rng, n: rng.normal(50, 10, n),
}


def write_run(d: Path, returns):
    d.mkdir(parents=True)
    with open(d / "episodes.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(CSV_COLUMNS)
        for k, r in enumerate(returns):
            avg = float(np.mean(returns[max(0, k - 99):k + 1]))
            w.writerow([k, repr(float(r)), 100, 0, repr(avg), 0.1, -0.2, 0.01])


def write_search(d: Path, fitness_by_iteration):
    d.mkdir(parents=True)
    with open(d / "wolves.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["iteration", "wolf", "fitness", "status"])
        for it, values in enumerate(fitness_by_iteration):
            for k, f in enumerate(values):
                w.writerow([it, k, f, "ok"])
    (d / "search.json").write_text(json.dumps({"budget": {"wolves": 3, "iterations": 2,
                                                               "text": "3 wolves x 2 iterations"}}))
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
    write_search(root / "search" / "RobotArm-v0" / "gwo", [[1, 5, 2], [3, 9, 4]])
    write_search(root / "search" / "RobotArm-v0" / "random", [[1, 5, 2], [6, 0, 1]])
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
    assert rows["episodes"]["RobotArm-v0 DDPG-GWO (our search)"] == "7"
    assert rows["critic_layers"]["MountainCarContinuous-v0 DDPG-GWO (paper)"] == "(63, 128)"
    assert rows["episodes"]["MountainCarContinuous-v0 DDPG-GWO (our search)"] == "n/a"
    assert "- RobotArm-v0: 3 wolves x 2 iterations" in md.read_text()
    assert "- MountainCarContinuous-v0: no stored search" in md.read_text()


def test_figures_are_written(tree, tmp_path):
    root, _ = tree
    paths = figures(root, tmp_path)
    names = sorted(p.name for p in paths)
    assert names == ["fig4.png", "fig5.png", "fig6.png", "fig7.png", "fig8.png", "gwo_convergence.png"]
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
    assert "MountainCarContinuous, DDPG-GWO (paper's values) over DDPG: yes" in text
    assert "2DRobot: yes (best fitness GWO 9.000 vs random 6.000" in text
    assert "MountainCarContinuous: no stored GWO and random search pair" in text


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
