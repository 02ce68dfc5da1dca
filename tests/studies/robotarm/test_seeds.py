"""The seed study (reproduce/studies/robotarm/seeds.py): its starting features are those of
the run the seed trains, its actor features and its tests behave as hand-computed."""

import numpy as np
import pytest

from reproduce.studies.robotarm import seeds as seed_study


def test_fisher_test_of_the_first_five_seeds_matches_the_hypergeometric_count():
    # 0 of 5 learn among seeds 0-4, 11 of 11 among the rest: C(5, 5) / C(16, 5) = 1 / 4368
    rows = [{"seed": k, "learns": k >= 5} for k in range(16)]
    test = seed_study.first_seeds_test(rows)
    assert test["first"] == (0, 5) and test["rest"] == (11, 11)
    assert test["p"] == pytest.approx(1 / 4368)
    assert seed_study.first_seeds_test([{"seed": k, "learns": True} for k in range(20)])["p"] == 1.0


def test_separation_finds_a_feature_that_splits_the_seeds_and_not_one_that_does_not():
    rng = np.random.default_rng(0)
    rows = []
    for k in range(20):
        learns = k % 2 == 0
        rows.append({"seed": k, "learns": learns, "init_pre_tanh_max": (10.0 if learns else 1.0) + 0.01 * k,
                     "init_action_std": float(rng.normal()), "first_mu": [0.0, 0.0]})
    found = {s["feature"]: s for s in seed_study.separation(rows)}
    assert found["init_pre_tanh_max"]["p"] < 1e-3
    assert found["init_pre_tanh_max"]["learn"] == pytest.approx((10.0, 10.18))
    assert found["init_action_std"]["p"] > 0.01
    assert found["first_distance"]["p"] is None  # not measured for these rows


def test_actor_features_tell_a_constant_saturated_actor_from_one_that_follows_its_input():
    from agents.networks import build_actor
    from reproduce.config import resolve

    cfg = resolve("RobotArm-v0", preset="ddpg")
    obs = seed_study._observations("RobotArm-v0", cfg, n=50)
    actor = build_actor(4, 2, [8, 8])
    live = seed_study._actor_features(actor, obs)
    assert live["action_std"] > 0 and live["saturated"] == 0.0  # small initial output layer
    out = actor.get_layer("action")
    kernel, bias = out.get_weights()
    out.set_weights([np.zeros_like(kernel), np.full_like(bias, 5.0)])  # ignores its input: tanh(5)
    dead = seed_study._actor_features(actor, obs)
    assert dead["action_std"] < 1e-6 and dead["saturated"] == 1.0 and dead["pre_tanh_max"] == pytest.approx(5.0)


def test_a_seeds_starting_actor_is_the_one_its_gym_run_starts_from(tmp_path):
    """study_seed rebuilds the graph engine's initial actor from the seed; a gym-engine run
    of the same seed starts from the same weights (agents.engines.build), so its init
    features equal those of the gym agent built here, and its first target is a reachable
    tip position."""
    from agents.engines import build
    from reproduce.config import resolve
    from reproduce.run.train import train_run

    cfg = resolve("RobotArm-v0", preset="ddpg", sets=["batch_size=8"], episodes=2, time_steps=20)
    run = tmp_path / "seed3"
    train_run("RobotArm-v0", cfg, 3, run, preset="ddpg", quiet=True, engine="gym")
    obs = seed_study._observations("RobotArm-v0", cfg, n=50)
    row = seed_study.study_seed(run, obs)
    _, agent = build("RobotArm-v0", cfg, 3)
    expected = seed_study._actor_features(agent.actor, obs)
    assert row["init_pre_tanh_max"] == expected["pre_tanh_max"]
    assert row["init_live_units"] == expected["live_units"]
    assert row["seed"] == 3 and row["episodes"] == 2 and row["successes"] is None
    x, y = row["first_target"]
    assert -100 <= x <= 200 and 0 <= y <= 200 and 0 <= row["first_distance"] <= 300


def test_an_unfinished_run_is_refused_with_one_line(tmp_path, capsys):
    import json
    import shutil

    from reproduce.config import resolve
    from reproduce.run.train import train_run

    cfg = resolve("RobotArm-v0", preset="ddpg", sets=["batch_size=8"], episodes=1, time_steps=10)
    run = tmp_path / "runs" / "RobotArm-v0" / "ddpg" / "seed0"
    train_run("RobotArm-v0", cfg, 0, run, preset="ddpg", quiet=True, engine="gym")
    manifest = json.loads((run / "run.json").read_text())
    (run / "run.json").write_text(json.dumps({**manifest, "status": "running"}))
    assert seed_study.main(["--results", str(tmp_path), "--preset", "ddpg", "--out", str(tmp_path / "t")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and "is not a completed run (status 'running')" in err[0]
    shutil.rmtree(tmp_path / "runs")
    assert seed_study.main(["--results", str(tmp_path), "--preset", "ddpg"]) == 2
    assert "no stored runs of ddpg on RobotArm-v0" in capsys.readouterr().err
