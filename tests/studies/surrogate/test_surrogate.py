"""The surrogate study: its fidelity measures against hand-computed values, a fit that
learns a known landscape, the wolves it reads from a results tree, and its command's errors."""

import json
import shutil

import numpy as np
import pytest
from testroot import DATA

from reproduce.cli import main
from reproduce.studies.surrogate.data import load_samples
from reproduce.studies.surrogate.fidelity import pair_order, spearman
from reproduce.studies.surrogate.model import fit


def test_pair_order_counts_agreeing_pairs_and_half_the_ties():
    # pairs (0,1) and (0,2) agree, (1,2) is reversed: 2 of 3
    assert pair_order(np.array([1.0, 2.0, 3.0]), np.array([1.0, 3.0, 2.0])) == pytest.approx(2 / 3)
    # a tie in the prediction counts half: (0,1) tied, (0,2) and (1,2) agree: 2.5 of 3
    assert pair_order(np.array([1.0, 1.0, 2.0]), np.array([1.0, 2.0, 3.0])) == pytest.approx(2.5 / 3)
    # pairs with equal real values do not count: only (0,2) and (1,2), both agree
    assert pair_order(np.array([5.0, 1.0, 9.0]), np.array([1.0, 1.0, 2.0])) == 1.0
    assert np.isnan(pair_order(np.array([1.0, 2.0]), np.array([3.0, 3.0])))
    assert spearman(np.array([1.0, 2.0, 3.0, 4.0]), np.array([10.0, 20.0, 40.0, 30.0])) == pytest.approx(0.8)


def test_a_fit_learns_a_known_landscape_and_is_a_function_of_its_samples():
    """-100 |x - 0.3|^2 in [0, 1]^3 with noise: fitted on 500 draws, the surrogate ranks 200
    unseen ones nearly as the landscape does, and a second fit predicts the same numbers."""
    rng = np.random.default_rng(3)
    x = rng.uniform(size=(700, 3))
    y = -100 * ((x - 0.3) ** 2).sum(axis=1) + rng.normal(scale=0.5, size=700)
    y[5] = np.nan  # a missing return is left out of the fit
    model = fit(x[:500], y[:500], "toy", "train")
    assert model.samples == 499
    pred = model.predict(x[500:])
    assert spearman(pred, y[500:]) > 0.9 and pair_order(pred, y[500:]) > 0.85
    np.testing.assert_array_equal(fit(x[:500], y[:500]).predict(x[500:]), pred)
    with pytest.raises(ValueError, match="no finite"):
        fit(x[:3], np.full(3, np.nan))


def _tree(tmp_path):
    """A results tree with two copies of a stored tiny MountainCar random search: one as
    stored (capped at 2 episodes of 30 steps, so not the config its position says) and one
    whose settings drop the caps."""
    root = tmp_path / "results"
    base = root / "search" / "MountainCarContinuous-v0"
    shutil.copytree(DATA / "interrupted" / "random", base / "capped")
    shutil.copytree(DATA / "interrupted" / "random", base / "tuners" / "uncapped")
    manifest = json.loads((base / "tuners" / "uncapped" / "search.json").read_text())
    manifest["settings"].update(max_episodes=None, max_time_steps=None)
    (base / "tuners" / "uncapped" / "search.json").write_text(json.dumps(manifest))
    return root


def test_samples_are_the_finished_trainings_of_uncapped_searches_in_the_unit_cube(tmp_path):
    import csv

    samples = load_samples(_tree(tmp_path), "MountainCarContinuous-v0")
    with open(DATA / "interrupted" / "random" / "wolves.csv", newline="") as fh:
        stored = [r for r in csv.DictReader(fh) if r["status"] == "ok"]
    assert samples.searches() == ["tuners/uncapped"] and len(samples) == len(stored) == 4
    assert samples.x.shape == (4, 14) and np.all((samples.x >= 0) & (samples.x <= 1))
    assert samples.wolf.tolist() == [f"{r['iteration']}:{r['wolf']}" for r in stored]
    assert samples.train.tolist() == [float(r["train_return"]) for r in stored]
    assert samples.eval.tolist() == [float(r["eval_return"]) for r in stored]


def test_the_command_names_a_bad_group_or_a_tree_without_wolves_in_one_line(tmp_path, capsys):
    root = _tree(tmp_path)
    assert main(["surrogate", "fit", "--results", str(root), "--group", "Pendulum-v1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown surrogate group 'Pendulum-v1'" in err[0]
    assert main(["surrogate", "fit", "--results", str(root), "--group", "RobotArm-v0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no finished wolves of group RobotArm-v0" in err[0]
    assert not (root / "tables" / "surrogate.md").exists()


def test_seed_noise_reads_each_config_over_its_seeds_and_skips_what_is_not_one(tmp_path):
    """A config is a folder of run directories sharing one config.toml but for the seed: its
    seeds' training returns are the means of their episodes' returns. A folder of fewer than
    5 seeds, one whose runs differ in config, and one of the other observation are left out;
    runs without a protocol evaluation count as not evaluated."""
    from reproduce.studies.surrogate.noise import seed_sets

    def run(folder, seed, returns, gamma=0.99, scaled=False):
        d = tmp_path / "runs" / "RobotArm-v0" / folder / f"seed{seed}"
        d.mkdir(parents=True)
        d.joinpath("config.toml").write_text(
            f"seed = {seed}\ngamma = {gamma}\n\n[env_options]\nscale_obs = {str(scaled).lower()}\n")
        d.joinpath("episodes.csv").write_text(
            "episode,return\n" + "".join(f"{i},{r}\n" for i, r in enumerate(returns)))

    for k in range(5):
        run("one-config", k, [k, k + 2])            # means 1, 2, 3, 4, 5
        run("mixed", k, [0.0], gamma=0.9 + k / 100)  # five configs, not one
        run("scaled", k, [1.0], scaled=True)        # the other observation
    for k in range(4):
        run("four-seeds", k, [1.0])
    sets = seed_sets(tmp_path, "RobotArm-v0")
    assert [s.config for s in sets] == ["one-config"]
    assert sets[0].train.tolist() == [1.0, 2.0, 3.0, 4.0, 5.0]
    assert (sets[0].solves, sets[0].evaluated) == (0, 0) and np.all(np.isnan(sets[0].eval))
    assert [s.config for s in seed_sets(tmp_path, "RobotArm-v0-scaled")] == ["scaled"]


def test_a_surrogate_training_is_a_learner_or_a_failure_where_real_ones_are():
    """In [0, 1]^2, a config with x0 < 0.5 learns (+100) on half its seeds and fails (-100)
    on the others; elsewhere every seed returns 0. The surrogate's mean there is about 0,
    but its draws are real trainings of nearby configs: almost all +100 or -100, about half
    each; far from there, 0; and draws are a function of the generator's seed."""
    rng = np.random.default_rng(1)
    x = rng.uniform(size=(2000, 2))
    y = np.where(x[:, 0] < 0.5, np.where(rng.uniform(size=2000) < 0.5, 100.0, -100.0), 0.0)
    model = fit(x, y, "toy", "train")
    at = np.array([0.25, 0.5])
    assert abs(model.predict(at)[0]) < 30
    draws = model.draw(at, 2000, np.random.default_rng(0))
    assert set(np.unique(draws)) <= {-100.0, 0.0, 100.0} and np.mean(draws == 0) < 0.1
    assert 0.35 < np.mean(draws > 0) < 0.65 and 0.35 < np.mean(draws < 0) < 0.65
    np.testing.assert_array_equal(draws, model.draw(at, 2000, np.random.default_rng(0)))
    far = model.draw(np.array([0.9, 0.5]), 200, np.random.default_rng(0))
    assert np.mean(far == 0) > 0.9


def test_a_configs_origin_is_the_search_its_config_file_came_from(tmp_path):
    """A run trained from a config inside a search's folder, or from one whose first line
    names the search (the held-out runs of a stored search), belongs to that search; a
    preset run to none."""
    from reproduce.studies.surrogate.noise import origin_search

    env = "RobotArm-v0"
    beside = tmp_path / "runs" / env / "paper-obs" / "gwo-s0"
    beside.mkdir(parents=True)
    (beside / "best-at-budget.toml").write_text(
        f"# the best wolf of results/search/{env}/gwo-paper within its first 160 M env steps\n")
    cases = {f"results/search/{env}/tuners/gwo-s1/best-at-budget.toml": "tuners/gwo-s1",
             str(beside / "best-at-budget.toml"): "gwo-paper", None: None}
    for k, (config_file, origin) in enumerate(cases.items()):
        run = tmp_path / "runs" / env / "x" / f"seed{k}"
        run.mkdir(parents=True)
        (run / "run.json").write_text(json.dumps({"config_file": config_file}))
        assert origin_search(run, env) == origin
