"""The evaluation protocol of `reproduce evaluate`: the same start states for every run of
an env, one episode length whatever the run trained with, success flags, eval.json."""

import csv
import json

import numpy as np
import pytest

from reproduce.config import ConfigError, resolve, to_toml
from reproduce.run import evaluate as ev


def make_run(d, env_id, seed, sets=()):
    """A run directory with an untrained actor: config.toml, run.json and the weights."""
    from agents.engines import build

    cfg = resolve(env_id, preset="ddpg", sets=list(sets))
    d.mkdir(parents=True)
    (d / "config.toml").write_text(to_toml(cfg))
    (d / "run.json").write_text(json.dumps({"env_id": env_id, "seed": seed, "status": "completed"}))
    env, agent = build(env_id, cfg, seed)
    env.close()
    agent.save(d)
    return d


def rows_of(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture
def recorded_starts(monkeypatch):
    """Record the observation of every reset that the evaluation makes."""
    import agents.engines

    starts = []
    real_build = agents.engines.build

    def build(*args, **kwargs):
        env, agent = real_build(*args, **kwargs)
        real_reset = env.reset

        def reset(**kw):
            obs, info = real_reset(**kw)
            starts.append(np.array(obs, dtype=float))
            return obs, info

        env.reset = reset
        return env, agent

    monkeypatch.setattr(agents.engines, "build", build)
    return starts


def test_two_runs_of_an_env_meet_the_same_start_states_at_the_common_length(
        tmp_path, recorded_starts, monkeypatch):
    monkeypatch.setattr(ev, "PROTOCOL_EPISODES", 3)
    monkeypatch.setattr(ev, "PROTOCOL_TIME_STEPS", 40)
    a = make_run(tmp_path / "a", "RobotArm-v0", 0, ["time_steps=160"])
    b = make_run(tmp_path / "b", "RobotArm-v0", 7, ["time_steps=12", "actor_layers=8,8"])
    ev.evaluate_run(a, quiet=True)
    starts_a = list(recorded_starts)
    recorded_starts.clear()
    ev.evaluate_run(b, quiet=True)
    assert len(starts_a) == 3 and len(recorded_starts) == 3
    for x, y in zip(starts_a, recorded_starts):
        np.testing.assert_array_equal(x, y)
    assert len({tuple(s) for s in starts_a}) == 3  # episodes differ from one another
    for run in (a, b):
        rows = rows_of(run / "eval.csv")
        assert [int(r["seed"]) for r in rows] == [ev.protocol_base_seed("RobotArm-v0") + k
                                                  for k in range(3)]
        assert {int(r["steps"]) for r in rows} == {40}  # not the run's 160 or 12
        meta = json.loads((run / "eval.json").read_text())
        assert meta["is_protocol"] and meta["protocol"] == ev.PROTOCOL_NAME
        assert meta["time_steps"] == 40 and meta["engine"] == "gym"
    assert json.loads((b / "eval.json").read_text())["trained_time_steps"] == 12


def test_overrides_are_recorded_as_not_the_protocol_and_overwrite_needs_force(tmp_path):
    run = make_run(tmp_path / "r", "RobotArm-v0", 0)
    rows = ev.evaluate_run(run, episodes=2, time_steps=5, seed=123, quiet=True)
    assert [r["seed"] for r in rows] == [123, 124] and {r["steps"] for r in rows} == {5}
    meta = json.loads((run / "eval.json").read_text())
    assert meta["is_protocol"] is False and meta["protocol"] == "custom"
    with pytest.raises(ConfigError, match="exists; write elsewhere with --out PATH .* or pass --force"):
        ev.evaluate_run(run, episodes=2, time_steps=5, quiet=True)
    ev.evaluate_run(run, episodes=1, time_steps=5, quiet=True, force=True)
    assert len(rows_of(run / "eval.csv")) == 1
    assert not list(run.glob("*.tmp"))  # written atomically
    other = tmp_path / "elsewhere" / "gif-eval.csv"
    ev.evaluate_run(run, episodes=1, time_steps=3, quiet=True, out=other)
    assert other.is_file() and other.with_suffix(".json").is_file()
    assert len(rows_of(run / "eval.csv")) == 1  # the run's own eval.csv is left alone


def test_success_and_within_tolerance_come_from_the_env(tmp_path):
    near = make_run(tmp_path / "near", "RobotArm-v0", 0, ["env_options.tolerance=1000"])
    rows = ev.evaluate_run(near, episodes=2, time_steps=6, quiet=True)
    assert all(r["success"] == 1 for r in rows)
    assert all(float(r["within_tolerance_frac"]) == 1.0 for r in rows)
    far = make_run(tmp_path / "far", "RobotArm-v0", 0, ["env_options.tolerance=1e-9"])
    rows = ev.evaluate_run(far, episodes=2, time_steps=6, quiet=True)
    assert all(r["success"] == 0 and float(r["within_tolerance_frac"]) == 0.0 for r in rows)
    car = make_run(tmp_path / "car", "MountainCarContinuous-v0", 0)
    rows = ev.evaluate_run(car, episodes=2, time_steps=7, quiet=True)
    assert all(r["success"] == r["terminated"] for r in rows)
    assert all(r["within_tolerance_frac"] == "" for r in rows)  # not defined for the car
    assert rows_of(car / "eval.csv")[0].keys() == set(ev.EVAL_COLUMNS)


def test_rerun_evaluates_every_completed_run_without_a_protocol_eval(tmp_path):
    from reproduce.pipeline import eval_jobs

    base = tmp_path / "runs" / "RobotArm-v0" / "ddpg"
    for name, status, meta in (("seed0", "completed", {"is_protocol": True}),
                               ("seed1", "completed", {"is_protocol": False}),
                               ("seed2", "completed", None),
                               ("seed3", "interrupted", None)):
        d = base / name
        d.mkdir(parents=True)
        (d / "run.json").write_text(json.dumps({"status": status}))
        if meta is not None:
            (d / "eval.csv").write_text("episode\n")
            (d / "eval.json").write_text(json.dumps(meta))
    jobs = eval_jobs(tmp_path)
    assert [out.name for _, _, out in jobs] == ["seed1", "seed2"]
    cmd = jobs[0][0]
    assert cmd[-4:-2] == ["evaluate", str(base / "seed1")] and "--episodes" not in cmd


def test_an_eval_csv_left_behind_by_a_retrained_run_is_stale(tmp_path, monkeypatch):
    from agents.engines import build
    from reproduce.pipeline import eval_jobs
    from reproduce.results.evals import read_eval

    monkeypatch.setattr(ev, "PROTOCOL_EPISODES", 1)
    monkeypatch.setattr(ev, "PROTOCOL_TIME_STEPS", 3)
    run = make_run(tmp_path / "runs" / "RobotArm-v0" / "ddpg" / "seed0", "RobotArm-v0", 0)
    ev.evaluate_run(run, quiet=True)
    assert read_eval(run).is_protocol and eval_jobs(tmp_path) == []
    env, agent = build("RobotArm-v0", resolve("RobotArm-v0", preset="ddpg"), 5)  # "trained again"
    env.close()
    agent.save(run)
    stale = read_eval(run)
    assert not stale.is_protocol and stale.meta["stale"]
    assert [out for _, _, out in eval_jobs(tmp_path)] == [run]
