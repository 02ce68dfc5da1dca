"""The 2DRobot diagnosis (reproduce/studies/robotarm/diagnose.py): it runs the episodes of the
evaluation protocol (checked against `evaluate`'s eval.csv) and its fractions are sane."""

import pytest

from reproduce.config import resolve
from reproduce.run import evaluate
from reproduce.run.train import train_run
from reproduce.studies.robotarm import diagnose


@pytest.fixture(scope="module")
def tiny_runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("results")
    for preset in ("ddpg", "ddpg-scaled"):
        cfg = resolve("RobotArm-v0", preset=preset, sets=["batch_size=8"], episodes=1, time_steps=20)
        train_run("RobotArm-v0", cfg, 0, root / "runs" / "RobotArm-v0" / preset / "seed0",
                  preset=preset, quiet=True, engine="gym")
    # ddpg-gwo's runs are trained from the search's ddpg-gwo.toml (--config), so their
    # run.json names no preset: only their folder says what they are
    cfg = resolve("RobotArm-v0", preset="ddpg", sets=["batch_size=8"], episodes=1, time_steps=20)
    train_run("RobotArm-v0", cfg, 0, root / "runs" / "RobotArm-v0" / "ddpg-gwo" / "seed0",
              preset=None, quiet=True, engine="gym")
    return root


def test_diagnosis_runs_the_protocols_episodes(tiny_runs, monkeypatch):
    monkeypatch.setattr(evaluate, "PROTOCOL_EPISODES", 2)
    monkeypatch.setattr(evaluate, "PROTOCOL_TIME_STEPS", 30)
    for preset in ("ddpg", "ddpg-scaled"):
        run = tiny_runs / "runs" / "RobotArm-v0" / preset / "seed0"
        rows = evaluate.evaluate_run(run, quiet=True)  # the protocol (patched to 2 x 30)
        r = diagnose.diagnose_run(run)
        assert r["steps"] == 60 and r["episodes"] == 2
        assert r["_returns"] == [row["return"] for row in rows]
        assert r["matches_eval_csv"] == "yes"
        assert r["success_rate"] == sum(int(row["success"]) for row in rows) / 2
        for key in ("joint_at_limit_frac", "t1_at_limit_frac", "t2_at_limit_frac",
                    "both_at_limit_frac", "saturated_action_frac", "within_tolerance_frac"):
            assert 0.0 <= r[key] <= 1.0, key
        assert r["both_at_limit_frac"] <= min(r["t1_at_limit_frac"], r["t2_at_limit_frac"])
        assert r["joint_at_limit_frac"] >= max(r["t1_at_limit_frac"], r["t2_at_limit_frac"])


def test_diagnosis_table_names_the_deviation(tiny_runs, monkeypatch, tmp_path):
    monkeypatch.setattr(evaluate, "PROTOCOL_EPISODES", 1)
    monkeypatch.setattr(evaluate, "PROTOCOL_TIME_STEPS", 10)
    path = diagnose.diagnose(tiny_runs, tmp_path)
    text = path.read_text()
    assert path.name == "diagnosis_robotarm.md" and (tmp_path / "diagnosis_robotarm.csv").is_file()
    assert "DDPG, scaled obs (deviation) (`ddpg-scaled`)" in text
    assert "| DDPG (`ddpg`) | 1 |" in text
    assert "| DDPG-GWO (our paper-scale search) (`ddpg-gwo`) | 1 |" in text
    assert "| `ddpg-gwo` | 0 |" in text and "None" not in text
    assert diagnose.main(["--results", str(tmp_path / "none")]) == 2


def test_diagnosis_with_two_workers_writes_the_same_table(tiny_runs, tmp_path, monkeypatch):
    """Each run is diagnosed in its own process with --workers 2: the same rows, in the same
    order. The spawned processes run their parent's protocol (patched here to 3 x 40)."""
    monkeypatch.setattr(evaluate, "PROTOCOL_EPISODES", 3)
    monkeypatch.setattr(evaluate, "PROTOCOL_TIME_STEPS", 40)
    one = diagnose.diagnose(tiny_runs, tmp_path / "one", presets=("ddpg", "ddpg-gwo"))
    two = diagnose.diagnose(tiny_runs, tmp_path / "two", presets=("ddpg", "ddpg-gwo"), workers=2)
    assert two.read_text() == one.read_text()
    csv_one = (tmp_path / "one" / "diagnosis_robotarm.csv").read_text()
    assert (tmp_path / "two" / "diagnosis_robotarm.csv").read_text() == csv_one
    assert [line.split(",")[0] for line in csv_one.splitlines()[1:]] == ["ddpg", "ddpg-gwo"]
    assert "3 noiseless episodes of 40 steps per run" in one.read_text()
    assert [line.split(",")[2:4] for line in csv_one.splitlines()[1:]] == [["3", "120"]] * 2
