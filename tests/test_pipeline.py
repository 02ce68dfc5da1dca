"""The stored-results pipeline: job planning, resuming past finished runs, ddpg-gwo configs."""

import json
import tomllib

import pytest

from reproduce.config import ConfigError, resolve, to_toml
from reproduce.pipeline import FULL, QUICK, ddpg_gwo_config, train_jobs


def test_full_plan_covers_both_envs_presets_and_twenty_seeds(tmp_path):
    jobs = train_jobs(tmp_path, FULL, ("ddpg", "ddpg-gwo-paper"))
    assert len(jobs) == 2 * 2 * 20
    labels = {label for _, label, _ in jobs}
    assert "train RobotArm-v0 ddpg-gwo-paper seed 19" in labels
    cmd, _, out = jobs[0]
    assert cmd[-2:] != ["--episodes", "4"]  # full plan: the preset's own length
    assert out == tmp_path / "runs" / "RobotArm-v0" / "ddpg" / "seed0"
    assert FULL.iterations >= 10 and FULL.wolves == 20


def test_scaled_presets_are_planned_for_robot_arm_only(tmp_path):
    from reproduce.pipeline import SCALED_ENVS, SCALED_PRESETS

    jobs = train_jobs(tmp_path, FULL, SCALED_PRESETS, envs=SCALED_ENVS)
    assert len(jobs) == 2 * 20
    assert {out.parts[-3] for _, _, out in jobs} == {"RobotArm-v0"}
    assert "train RobotArm-v0 ddpg-gwo-paper-scaled seed 19" in {label for _, label, _ in jobs}
    assert all("--preset" in cmd for cmd, _, _ in jobs)


def test_finished_runs_are_kept(tmp_path):
    done = tmp_path / "runs" / "RobotArm-v0" / "ddpg" / "seed0"
    done.mkdir(parents=True)
    (done / "run.json").write_text(json.dumps({"status": "completed"}))
    half = tmp_path / "runs" / "RobotArm-v0" / "ddpg" / "seed1"
    half.mkdir(parents=True)
    (half / "run.json").write_text(json.dumps({"status": "interrupted"}))
    jobs = train_jobs(tmp_path, QUICK, ("ddpg",))
    outs = [out for _, _, out in jobs]
    assert done not in outs and half in outs
    assert len(jobs) == 2 * len(QUICK.seeds) - 1
    assert jobs[0][0][-4:] == ["--episodes", "4", "--time-steps", "50"]


def test_ddpg_gwo_config_uses_the_best_wolfs_own_length(tmp_path):
    search = tmp_path / "search" / "RobotArm-v0" / "gwo-small"
    search.mkdir(parents=True)
    best = resolve("RobotArm-v0", preset="ddpg", sets=["episodes=10", "time_steps=50"])
    (search / "best.toml").write_text(to_toml(best))
    (search / "search.json").write_text(json.dumps({"best": {"iteration": 1, "wolf": 2}}))
    (search / "wolves.csv").write_text(
        "iteration,wolf,episodes,time_steps,fitness\n0,0,300,200,-5\n1,2,437,123,-1\n")
    path = ddpg_gwo_config(tmp_path, "RobotArm-v0", FULL, "ddpg-gwo-small")
    cfg = tomllib.loads(path.read_text())
    assert (cfg["episodes"], cfg["time_steps"]) == (437, 123)
    assert cfg["batch_size"] == best["batch_size"] and cfg["env_options"] == {"score_limit": "none"}
    quick = tomllib.loads(ddpg_gwo_config(tmp_path, "RobotArm-v0", QUICK, "ddpg-gwo-small").read_text())
    assert (quick["episodes"], quick["time_steps"]) == (QUICK.episodes, QUICK.time_steps)
    (search / "search.json").write_text(json.dumps({"best": {"iteration": 5, "wolf": 0}}))
    with pytest.raises(ConfigError, match=r"search.json names best wolf iteration 5, wolf 0, but the "
                                          r"best of wolves.csv is iteration 1, wolf 2"):
        ddpg_gwo_config(tmp_path, "RobotArm-v0", FULL, "ddpg-gwo-small")


def test_in_order_makespan_hands_jobs_to_the_first_free_worker():
    from reproduce.pipeline import in_order_makespan

    # workers: [5], [3, 4] -> 7; in list order, not costliest first (LPT would give 6)
    assert in_order_makespan([3, 5, 4], 2) == 7
    assert in_order_makespan([3, 5, 4], 1) == 12 and in_order_makespan([], 2) == 0


def test_estimate_sums_the_recorded_wall_times_per_stage(tmp_path, capsys):
    from reproduce.cli import main
    from reproduce.pipeline import estimate

    for (env_id, preset, seed), wall in {("RobotArm-v0", "ddpg", 0): 100.0, ("RobotArm-v0", "ddpg", 1): 60.0,
                                         ("RobotArm-v0", "ddpg-gwo", 0): 30.0}.items():
        d = tmp_path / "runs" / env_id / preset / f"seed{seed}"
        d.mkdir(parents=True)
        (d / "run.json").write_text(json.dumps({"status": "completed", "wall_s": wall}))
    interrupted = tmp_path / "runs" / "RobotArm-v0" / "ddpg" / "seed2"
    interrupted.mkdir()
    (interrupted / "run.json").write_text(json.dumps({"status": "interrupted", "wall_s": 5.0}))
    search = tmp_path / "search" / "RobotArm-v0" / "gwo-small"
    search.mkdir(parents=True)
    (search / "search.json").write_text(json.dumps({"status": "completed", "sessions": [
        {"start_time": "2026-12-13T21:00:00+00:00", "end_time": "2026-12-13T21:10:00+00:00"},
        {"start_time": "2026-12-13T22:00:00+00:00", "end_time": "2026-12-13T22:05:00+00:00"}]}))
    rows = {r["stage"]: r for r in estimate(tmp_path, QUICK, workers=2)}
    assert (rows["runs"]["timed"], rows["runs"]["sum_s"], rows["runs"]["wall_s"]) == (2, 160.0, 100.0)
    assert rows["runs"]["jobs"] == (2 * 2 + 2) * len(QUICK.seeds)  # 2 paper presets x 2 envs, 2 scaled
    assert (rows["ddpg-gwo"]["timed"], rows["ddpg-gwo"]["wall_s"]) == (1, 30.0)
    assert (rows["search"]["timed"], rows["search"]["wall_s"]) == (1, 900.0)
    assert main(["rerun", "--results", str(tmp_path), "--quick", "--estimate", "--workers", "2"]) == 0
    out = capsys.readouterr().out
    assert "total     0.29 h" in out and "20 job(s) have no recorded time" in out  # 1030 s
    assert not (tmp_path / "tables").exists()  # runs nothing


def test_the_tuner_benchmark_is_a_stage_of_its_own_and_a_bad_stage_is_one_line(tmp_path, capsys):
    from reproduce.cli import main
    from reproduce.pipeline import DEFAULT_STAGES, STAGES

    assert "tuners" in STAGES and "tuner-runs" in STAGES
    assert "tuners" not in DEFAULT_STAGES and "tuner-runs" not in DEFAULT_STAGES  # 16 hours
    assert main(["rerun", "--results", str(tmp_path), "--stages", "runs,tuner"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: unknown stage 'tuner'") and "tuner-runs" in err[0]
    assert not any(tmp_path.iterdir())
