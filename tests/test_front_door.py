"""What a newcomer meets first: the Python API that loads a stored agent and acts (the
README's example, executed here), TensorBoard logging of a training, watching a stored
agent without touching it, and the command line's version, commands and help."""

import csv
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from testroot import ROOT

from reproduce.cli import EXAMPLES, build_parser, main
from reproduce.config import RESULTS_DIR

STORED_RUN = RESULTS_DIR / "runs" / "RobotArm-v0" / "ddpg-gwo" / "seed5"


def _python_example(heading: str) -> str:
    """The first ```python block after README's `heading`."""
    text = (ROOT / "README.md").read_text()
    start = text.index(heading)
    found = re.search(r"```python\n(.*?)```", text[start:], re.S)
    assert found, f"no python example after {heading!r}"
    return found.group(1)


def test_the_readme_api_example_reproduces_the_stored_evaluation(monkeypatch):
    """README's example, run as written from the repo root: its returns are the first
    episodes of the stored run's protocol evaluation."""
    monkeypatch.chdir(ROOT)
    scope: dict = {}
    exec(compile(_python_example("## Use a trained agent from Python"), "README.md", "exec"), scope)
    with open(STORED_RUN / "eval.csv", newline="") as fh:
        stored = [float(r["return"]) for r in csv.DictReader(fh)]
    assert scope["returns"] == stored[:len(scope["returns"])] and len(scope["returns"]) == 3


def test_a_policy_acts_within_the_action_bounds_and_refuses_an_unfinished_run(tmp_path):
    from reproduce.config import ConfigError
    from reproduce.run.policy import load_policy

    policy = load_policy(STORED_RUN)
    env = policy.make_env()
    assert env.spec.max_episode_steps == policy.config["time_steps"]
    obs, _ = env.reset(seed=3)
    action = policy(obs)
    assert action.shape == env.action_space.shape and np.all(np.abs(action) <= 1.0)
    run = tmp_path / "run"
    shutil.copytree(STORED_RUN, run)
    text = (run / "run.json").read_text().replace('"status": "completed"', '"status": "running"')
    (run / "run.json").write_text(text)
    with pytest.raises(ConfigError, match="did not finish"):
        load_policy(run)


def _scalars(logdir: Path) -> dict:
    import tensorflow as tf

    found: dict = {}
    for path in sorted(logdir.glob("events.out.tfevents.*")):
        for event in tf.compat.v1.train.summary_iterator(str(path)):
            for value in event.summary.value:
                found.setdefault(value.tag, {})[event.step] = float(tf.make_ndarray(value.tensor))
    return found


@pytest.mark.parametrize("engine", ["gym", "graph"])
def test_tensorboard_logs_each_episode_and_changes_no_number(tmp_path, engine):
    args = ["train", "--env", "RobotArm-v0", "--preset", "ddpg", "--episodes", "3", "--time-steps", "40",
            "--seed", "2", "--engine", engine, "--quiet"]
    assert main([*args, "--out", str(tmp_path / "plain")]) == 0
    assert main([*args, "--out", str(tmp_path / "logged"), "--tensorboard", str(tmp_path / "tb")]) == 0

    def episodes(run):
        with open(run / "episodes.csv", newline="") as fh:
            return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(fh)]

    plain, logged = episodes(tmp_path / "plain"), episodes(tmp_path / "logged")
    assert plain == logged and len(logged) == 3
    scalars = _scalars(tmp_path / "tb")
    assert set(scalars) == {"episode/return", "episode/running_avg_100", "loss/critic", "loss/actor",
                            "speed/steps_per_s"}
    for row in logged:
        k = int(row["episode"])
        assert scalars["episode/return"][k] == pytest.approx(float(row["return"]), rel=1e-6)
        assert scalars["episode/running_avg_100"][k] == pytest.approx(float(row["running_avg_100"]), rel=1e-6)
        if row["critic_loss"] != "nan":
            assert scalars["loss/critic"][k] == pytest.approx(float(row["critic_loss"]), rel=1e-6)
        assert scalars["speed/steps_per_s"][k] > 0


def test_watching_a_stored_agent_writes_a_gif_elsewhere_and_leaves_the_run_alone(tmp_path):
    before = {p.name: p.read_bytes() for p in STORED_RUN.iterdir()}
    out = tmp_path / "watch" / "eval.csv"
    assert main(["evaluate", str(STORED_RUN), "--episodes", "1", "--time-steps", "30",
                 "--gif", str(tmp_path / "robot.gif"), "--out", str(out), "--quiet"]) == 0
    assert (tmp_path / "robot.gif").read_bytes()[:6] in (b"GIF89a", b"GIF87a")
    assert out.is_file() and {p.name: p.read_bytes() for p in STORED_RUN.iterdir()} == before


def test_version_and_every_command_has_a_description_and_an_example(capsys):
    with pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0
    assert re.match(r"reproduce \d+\.\d+\.\d+", capsys.readouterr().out)
    parser = build_parser()
    commands = parser._subparsers._group_actions[0].choices
    assert {"tuners", "diagnose", "seeds", "train", "evaluate", "search"} <= set(commands)
    assert set(EXAMPLES) == set(commands)
    for name, sub in commands.items():
        text = sub.format_help()
        assert sub.description and f"example:\n  {EXAMPLES[name]}" in text, name
        for action in sub._positionals._group_actions:
            assert action.help, f"{name}: {action.dest} has no help"


def test_tuners_diagnose_and_seeds_run_as_subcommands_with_one_line_errors(tmp_path, capsys):
    rc = main(["tuners", "--results", str(tmp_path), "--if-stored"])
    assert rc == 0 and "tuners.md not written" in capsys.readouterr().out
    for command in ("tuners", "diagnose", "seeds"):
        rc = main([command, "--no-such-flag"])
        err = capsys.readouterr().err
        assert rc == 2 and err == "error: reproduce: unrecognized arguments: --no-such-flag\n", err
    rc = main(["diagnose", "--workers", "0"])
    err = capsys.readouterr().err
    assert rc == 2 and err == "error: reproduce diagnose: argument --workers: must be an integer >= 1, got 0\n"
    rc = main(["seeds", "--results", str(tmp_path)])
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith("error: ") and len(err.splitlines()) == 1, err


def test_estimate_needs_no_out_and_a_search_does(capsys):
    rc = main(["search", "--env", "RobotArm-v0", "--wolves", "2"])
    err = capsys.readouterr().err
    assert rc == 2 and err.strip() == "error: the following arguments are required: --out SEARCH_DIR"
    done = subprocess.run([sys.executable, "-m", "reproduce", "search", "--env", "RobotArm-v0",
                           "--method", "random", "--wolves", "2", "--iterations", "1", "--max-episodes", "1",
                           "--max-time-steps", "20", "--engine", "gym", "--workers", "1", "--estimate", "1"],
                          cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "ETA:" in done.stdout
