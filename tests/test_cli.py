"""The command line end to end: train and evaluate runs, determinism, and bad input."""

import csv
import json
import os
import re
import subprocess
import sys

import pytest
from testroot import ROOT

from reproduce.cli import main
from reproduce.run.manifest import SIMD_PREFIXES
from reproduce.run.rundir import EPISODE_COLUMNS as CSV_COLUMNS

SHORT = ["--episodes", "3", "--time-steps", "30", "--quiet"]


def read_csv(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def run_cli(*args):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "reproduce", *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def robot_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "robot"
    assert main(["train", "--env", "RobotArm-v0", "--preset", "ddpg", *SHORT, "--seed", "7",
                 "--set", "batch_size=16", "--out", str(out)]) == 0
    return out


def test_train_writes_csv_config_manifest_and_weights(robot_run):
    rows = read_csv(robot_run / "episodes.csv")
    assert len(rows) == 3 and tuple(rows[0]) == CSV_COLUMNS
    assert [int(r["episode"]) for r in rows] == [0, 1, 2]
    assert all(int(r["steps"]) == 30 and r["terminated"] == "0" for r in rows)
    returns = [float(r["return"]) for r in rows]
    assert all(-30 <= x <= 30 for x in returns)
    # running average over the last (up to) 100 episodes
    assert float(rows[2]["running_avg_100"]) == pytest.approx(sum(returns) / 3)
    assert rows[0]["critic_loss"] != "nan" or rows[1]["critic_loss"] != "nan"
    manifest = json.loads((robot_run / "run.json").read_text())
    for key in ("command", "env_id", "preset", "seed", "git", "versions", "machine",
                "start_time", "end_time", "status", "wall_s", "engine"):
        assert key in manifest, key
    assert manifest["status"] == "completed" and manifest["seed"] == 7
    assert manifest["env_id"] == "RobotArm-v0" and manifest["preset"] == "ddpg"
    assert manifest["episodes_done"] == 3 and manifest["total_steps"] == 90
    assert "--set batch_size=16" in manifest["command"]
    assert {"python", "keras", "gymnasium", "numpy"} <= set(manifest["versions"])
    cpu = manifest["machine"]["cpu"]  # the CPU type bit-exact re-execution depends on
    assert set(cpu) == {"vendor", "model", "simd"} and cpu["model"]
    assert cpu["simd"] == sorted(cpu["simd"]) and all(f.startswith(SIMD_PREFIXES) for f in cpu["simd"])
    assert manifest["mean_return"] == pytest.approx(sum(returns) / 3)
    config = (robot_run / "config.toml").read_text()
    assert "batch_size = 16" in config and "episodes = 3" in config and 'score_limit = "none"' in config
    assert (robot_run / "actor.weights.h5").stat().st_size > 0
    assert (robot_run / "critic.weights.h5").stat().st_size > 0


def test_same_seed_gives_the_same_episodes_in_a_new_process(robot_run, tmp_path):
    out = tmp_path / "again"
    done = run_cli("train", "--env", "RobotArm-v0", "--preset", "ddpg", *SHORT, "--seed", "7",
                   "--set", "batch_size=16", "--out", str(out))
    assert done.returncode == 0, done.stderr
    strip = lambda rows: [{k: v for k, v in r.items() if k not in ("wall_s", "eval_s")} for r in rows]  # noqa: E731
    assert strip(read_csv(out / "episodes.csv")) == strip(read_csv(robot_run / "episodes.csv"))


def test_other_seed_differs(robot_run, tmp_path):
    out = tmp_path / "seed8"
    assert main(["train", "--env", "RobotArm-v0", "--preset", "ddpg", *SHORT, "--seed", "8",
                 "--set", "batch_size=16", "--out", str(out)]) == 0
    assert [r["return"] for r in read_csv(out / "episodes.csv")] != \
        [r["return"] for r in read_csv(robot_run / "episodes.csv")]


def test_mountain_car_run_and_evaluate(tmp_path):
    out = tmp_path / "car"
    assert main(["train", "--env", "MountainCarContinuous-v0", "--preset", "ddpg-gwo-paper",
                 *SHORT, "--set", "batch_size=16", "--out", str(out)]) == 0
    rows = read_csv(out / "episodes.csv")
    assert len(rows) == 3 and all(int(r["steps"]) == 30 for r in rows)
    assert json.loads((out / "run.json").read_text())["status"] == "completed"
    short = ["--episodes", "2", "--time-steps", "30", "--quiet"]  # the protocol is 30 x 500
    assert main(["evaluate", str(out), *short]) == 0
    first = read_csv(out / "eval.csv")
    assert [int(r["seed"]) for r in first] == [2_000_000, 2_000_001]  # MountainCar's fixed seeds
    assert all(int(r["steps"]) == 30 for r in first)
    # noiseless and seeded: evaluating again gives the same returns; no overwrite without --force
    assert main(["evaluate", str(out), *short]) == 2
    assert main(["evaluate", str(out), *short, "--force"]) == 0
    assert [r["return"] for r in read_csv(out / "eval.csv")] == [r["return"] for r in first]


def test_config_file_works_with_another_gymnasium_env(tmp_path):
    config = tmp_path / "pendulum.toml"
    config.write_text("\n".join([
        "episodes = 2", "time_steps = 20", "exploration = 0.1", "critic_lr = 0.001",
        "actor_lr = 0.001", "gamma = 0.99", "memory_size = 1000", "tau = 0.005",
        "critic_layers = [8, 8]", "actor_layers = [8, 8]", "batch_size = 8", "noise_std = 0.2"]))
    out = tmp_path / "pendulum"
    assert main(["train", "--env", "Pendulum-v1", "--config", str(config), "--quiet",
                 "--out", str(out)]) == 0
    rows = read_csv(out / "episodes.csv")
    assert len(rows) == 2 and all(float(r["return"]) < 0 for r in rows)


def test_non_empty_run_dir_is_refused_without_force(robot_run, capsys):
    before = (robot_run / "episodes.csv").read_text()
    code = main(["train", "--env", "RobotArm-v0", "--preset", "ddpg", *SHORT, "--out", str(robot_run)])
    err = capsys.readouterr().err
    assert code == 2 and "not empty" in err and "--force" in err
    assert (robot_run / "episodes.csv").read_text() == before


@pytest.mark.parametrize("args, message", [
    (["train", "--env", "NoSuch-v0", "--preset", "ddpg", "--out", "X"], "unknown env id 'NoSuch-v0'"),
    (["train", "--env", "CartPole-v1", "--preset", "ddpg", "--out", "X"], "Discrete action space"),
    (["train", "--env", "RobotArm-v0", "--preset", "dqn", "--out", "X"], "unknown preset 'dqn'; valid presets: ddpg"),
    (["train", "--env", "RobotArm-v0", "--preset", "ddpg", "--set", "gama=0.9", "--out", "X"],
     "unknown config key 'gama' in --set; valid keys"),
    (["train", "--env", "RobotArm-v0", "--preset", "ddpg", "--set", "gamma=2", "--out", "X"],
     "gamma = 2.0 .*out of range"),
    (["train", "--env", "RobotArm-v0", "--preset", "ddpg", "--set", "batch_size=1.5", "--out", "X"],
     "batch_size="),
    (["train", "--env", "RobotArm-v0", "--preset", "ddpg", "--episodes", "0", "--out", "X"],
     "episodes = 0 .*out of range"),
    (["train", "--env", "RobotArm-v0", "--preset", "ddpg", "--seed", "-1", "--out", "X"], "seed must be in"),
    (["train", "--env", "RobotArm-v0", "--config", "missing.toml", "--out", "X"], "config file not found"),
    (["train", "--env", "RobotArm-v0", "--out", "X"], "one of the arguments --preset --config is required"),
    (["train", "--env", "MountainCarContinuous-v0", "--preset", "ddpg", "--set",
      "env_options.scale_obs=true", "--out", "X"],
     "MountainCarContinuous-v0 has no env option 'scale_obs'"),
    (["train", "--env", "MountainCarContinuous-v0", "--preset", "ddpg-scaled", "--out", "X"],
     "preset 'ddpg-scaled' has no values for MountainCarContinuous-v0"),
    (["train", "--env", "RobotArm-v0", "--preset", "ddpg", "--set", "env_options.scale_obs=2",
      "--out", "X"], "scale_obs must be true or false"),
    (["evaluate", "no/such/run"], "run directory not found: no/such/run"),
    (["bogus"], "invalid choice: 'bogus'"),
])
def test_bad_input_exits_2_with_one_line(args, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(args) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    assert err.startswith("error: ")

    assert re.search(message, err), err
    assert not (tmp_path / "X").exists()


def test_bad_input_in_a_real_process_has_no_traceback():
    done = run_cli("train", "--env", "RobotArm-v0", "--preset", "nope", "--out", "X")
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        "error: unknown preset 'nope'; valid presets: ddpg, ddpg-gwo, ddpg-gwo-paper, "
        "ddpg-gwo-paper-scaled, ddpg-gwo-small, ddpg-scaled"]
    assert "Traceback" not in done.stderr


def test_ctrl_c_keeps_the_finished_episodes(tmp_path):
    import signal
    import time

    out = tmp_path / "interrupted"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-m", "reproduce", "train", "--env", "RobotArm-v0",
                             # 100,000 episodes: hours, so it is still running when the signal
                             # comes however late a loaded machine wakes this loop (1000 episodes
                             # took 5 s at 25,000 steps/s, and once ended first, in its teardown)
                             "--preset", "ddpg", "--episodes", "100000", "--time-steps", "200",
                             "--set", "batch_size=8", "--out", str(out)],
                            cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            # a shell's background job (`make test &`) ignores SIGINT, and a
                            # child inherits that: give it the default Ctrl-C back
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.time() + 120
    csv_path = out / "episodes.csv"
    while time.time() < deadline:
        if csv_path.exists() and len(csv_path.read_text().splitlines()) >= 3:
            break
        time.sleep(0.2)
    assert proc.poll() is None, "the run ended before it could be interrupted"
    proc.send_signal(signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        pytest.fail("the run did not stop within 60 s of SIGINT")
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "interrupted" in err
    manifest = json.loads((out / "run.json").read_text())
    rows = read_csv(csv_path)
    assert manifest["status"] == "interrupted"
    assert 2 <= manifest["episodes_done"] == len(rows) < 100_000
    assert [int(r["episode"]) for r in rows] == list(range(len(rows)))
    assert (out / "actor.weights.h5").exists()


def test_engines_are_named_in_the_manifest_and_gym_stays_available(tmp_path, capsys):
    gym_out, graph_out = tmp_path / "gym", tmp_path / "graph"
    base = ["train", "--env", "MountainCarContinuous-v0", "--preset", "ddpg", "--episodes", "2",
            "--time-steps", "40", "--quiet"]
    assert main(base + ["--engine", "gym", "--out", str(gym_out)]) == 0
    assert main(base + ["--out", str(graph_out)]) == 0  # the default where a twin exists
    assert json.loads((gym_out / "run.json").read_text())["engine"] == "gym"
    graph = json.loads((graph_out / "run.json").read_text())
    assert graph["engine"] == "graph" and graph["compile_s"] > 0
    assert tuple(read_csv(graph_out / "episodes.csv")[0]) == tuple(read_csv(gym_out / "episodes.csv")[0])


def test_graph_engine_without_a_twin_is_refused(tmp_path, capsys):
    config = tmp_path / "c.toml"
    config.write_text("\n".join([
        "episodes = 2", "time_steps = 20", "exploration = 0.1", "critic_lr = 0.001",
        "actor_lr = 0.001", "gamma = 0.99", "memory_size = 1000", "tau = 0.005",
        "critic_layers = [8, 8]", "actor_layers = [8, 8]", "batch_size = 8", "noise_std = 0.2"]))
    assert main(["train", "--env", "Pendulum-v1", "--config", str(config), "--engine", "graph",
                 "--out", str(tmp_path / "p")]) == 2
    err = capsys.readouterr().err
    assert "Pendulum-v1 has none" in err and err.count("\n") == 1


def test_evaluate_on_the_graph_engine(tmp_path, capsys):
    out = tmp_path / "car"
    assert main(["train", "--env", "MountainCarContinuous-v0", "--preset", "ddpg", "--episodes", "2",
                 "--time-steps", "40", "--quiet", "--out", str(out)]) == 0
    assert main(["evaluate", str(out), "--episodes", "3", "--time-steps", "40", "--engine", "graph",
                 "--quiet"]) == 0
    rows = read_csv(out / "eval.csv")
    assert [int(r["seed"]) for r in rows] == [2_000_000, 2_000_001, 2_000_002]
    assert all(int(r["steps"]) == 40 for r in rows)
    assert main(["evaluate", str(out), "--engine", "graph", "--gif", str(tmp_path / "a.gif"),
                 "--force"]) == 2
    assert "--engine gym" in capsys.readouterr().err


def test_a_closed_stdout_pipe_ends_quietly():
    """`reproduce status DIR | head -3`: the reader goes away before the output is written.
    The command ends with status 1 and no traceback or 'Exception ignored' on stderr."""
    read_end, write_end = os.pipe()
    os.close(read_end)  # every write to write_end now fails with EPIPE
    try:
        done = subprocess.run([sys.executable, "-m", "reproduce", "status",
                               str(ROOT / "results" / "search" / "RobotArm-v0" / "gwo-small")],
                              cwd=ROOT, stdout=write_end, stderr=subprocess.PIPE, text=True, timeout=300)
    finally:
        os.close(write_end)
    assert done.returncode == 1 and "Traceback" not in done.stderr and "Exception" not in done.stderr, done.stderr
