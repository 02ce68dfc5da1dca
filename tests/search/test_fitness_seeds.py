"""Several trainings per wolf (`reproduce search --fitness-seeds K`, reproduce.search.wolf):
the training seeds derived from the wolf seed, a wolf's fitness as the mean of its K
trainings' returns computed apart, wolves.csv's per-training columns and per-row CPU, the
budget counting all K trainings, independence from the worker count, kill -9 and resume,
`verify --wolf`, `status`, `--estimate`, and the bad inputs that change nothing."""

import csv
import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from searchproc import kill_after_rows
from testroot import DATA

from optimizer.space import SearchSpace
from reproduce.cli import main
from reproduce.run.manifest import cpu
from reproduce.search.budget import budget
from reproduce.search.searchdir import fmt_cpu, parse_cpu, parse_returns, parse_value, row_line
from reproduce.search.settings import wolf_task
from reproduce.search.wolf import (
    WolfTask,
    base_config,
    evaluate_training,
    evaluate_wolf,
    training_seeds,
    wolf_config,
    wolf_seed,
)

ENV = "RobotArm-v0"
# random search: 2 wolves a batch, 3 batches, 2 trainings of 2 episodes of 25 steps per wolf,
# a 300 env-step budget (each wolf trains 2 x 50 = 100 steps, so 2 batches reach it)
ARGS = ["search", "--env", ENV, "--method", "random", "--wolves", "2", "--iterations", "3",
        "--max-episodes", "2", "--max-time-steps", "25", "--seed", "6", "--engine", "gym",
        "--fitness", "eval", "--fitness-episodes", "2", "--fitness-seeds", "2",
        "--budget-env-steps", "300", "--quiet"]
TIMING = ("wall_s", "eval_s")


def _rows(out: Path) -> dict:
    with open(out / "wolves.csv", newline="") as fh:
        return {(int(r["iteration"]), int(r["wolf"])): r for r in csv.DictReader(fh)}


def _strip(rows: dict) -> dict:
    return {k: {c: v for c, v in r.items() if c not in TIMING} for k, r in rows.items()}


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("fitness-seeds") / "one-worker"
    assert main([*ARGS, "--workers", "1", "--out", str(out)]) == 0
    return out


def test_training_seeds_start_with_the_wolf_seed_and_derive_the_rest_from_it():
    assert training_seeds(123, 1) == [123]
    seeds = training_seeds(123, 3)
    assert seeds[0] == 123 and len(set(seeds)) == 3
    assert seeds[2] == int(np.random.SeedSequence([123, 2]).generate_state(1)[0])
    assert training_seeds(124, 3)[1] != seeds[1]  # another wolf, other seeds


def test_a_two_seed_wolfs_fitness_is_the_mean_of_its_trainings_computed_apart(reference):
    """Every row of the --fitness-seeds 2 search: each training re-run alone with its own
    seed gives the row's per-training returns, the row's train_return, eval_return and
    fitness are their means, and env_steps is the sum of both trainings'."""
    manifest = json.loads((reference / "search.json").read_text())
    settings, base = manifest["settings"], manifest["base_config"]["values"]
    space = SearchSpace.from_dict(settings["space"])
    rows = _rows(reference)
    assert len(rows) == 4 and all(r["status"] == "ok" for r in rows.values())
    for (it, w), row in sorted(rows.items())[:2]:  # iteration 0: two wolves, four trainings
        assert int(row["seed"]) == wolf_seed(6, it, w)
        cfg = wolf_config({n: parse_value(row[n]) for n in space.names}, base, 2, 25)
        single = replace(wolf_task(settings, cfg, int(row["seed"])), fitness_seeds=1)
        apart = [evaluate_training(replace(single, seed=s)) for s in training_seeds(int(row["seed"]), 2)]
        trains = [a["train_return"] for a in apart]
        evals = [a["eval_return"] for a in apart]
        assert parse_returns(row["train_returns"]) == trains
        assert parse_returns(row["eval_returns"]) == evals
        assert float(row["train_return"]) == (trains[0] + trains[1]) / 2
        assert float(row["eval_return"]) == (evals[0] + evals[1]) / 2
        assert float(row["fitness"]) == float(row["eval_return"])  # --fitness eval
        assert int(row["env_steps"]) == sum(a["env_steps"] for a in apart) == 100
        assert int(row["eval_env_steps"]) == 2 * 2 * 500
        assert trains[0] != trains[1]  # the two trainings really differ
        assert parse_cpu(row["cpu"]) == cpu()


def test_the_budget_counts_every_training_and_search_json_says_k(reference):
    m = json.loads((reference / "search.json").read_text())
    assert m["status"] == "completed" and m["settings"]["fitness_seeds"] == 2
    assert m["iterations_done"] == 2  # 2 wolves x 2 trainings x 50 steps = 200 a batch: 2 reach 300
    assert m["env_steps_done"] == 400 and m["budget_env_steps"]["reached"]
    assert "averaged over 2 trainings of the wolf" in m["fitness"]
    assert m["budget"]["trainings_per_wolf"] == 2 and "x 2 trainings (--fitness-seeds)" in m["budget"]["text"]
    assert "= 12 DDPG trainings" in m["budget"]["text"] and m["budget"]["env_steps_max"] == 600


def test_the_budget_line_of_one_training_per_wolf_is_unchanged():
    space = SearchSpace.load()
    settings = {"wolves": 4, "iterations": 2, "max_episodes": 2, "max_time_steps": 50}
    one = budget(settings, space, base_config(ENV)[0])
    assert one == budget({**settings, "fitness_seeds": 1}, space, base_config(ENV)[0])
    assert "trainings_per_wolf" not in one and one["text"].startswith("4 wolves x 2 iterations = 8 DDPG")
    three = budget({**settings, "fitness_seeds": 3}, space, base_config(ENV)[0])
    assert three["env_steps_max"] == 3 * one["env_steps_max"]


def test_two_workers_and_a_kill_then_resume_give_the_one_worker_rows(reference, tmp_path):
    both = tmp_path / "two-workers"
    assert main([*ARGS, "--workers", "2", "--out", str(both)]) == 0
    assert _strip(_rows(both)) == _strip(_rows(reference))
    out = tmp_path / "killed"
    done, err = kill_after_rows([*ARGS, "--workers", "1", "--out", str(out)], out, rows=1)
    assert 1 <= done < 4, f"the kill missed the middle of the search ({done} rows)\n{err}"
    assert main([*ARGS, "--workers", "2", "--out", str(out), "--resume"]) == 0
    assert _strip(_rows(out)) == _strip(_rows(reference))
    assert (out / "best.toml").read_text() == (reference / "best.toml").read_text()


def test_verify_and_status_read_a_two_seed_search(reference, capsys):
    capsys.readouterr()
    assert main(["verify", str(reference), "--wolf", "1:1"]) == 0
    captured = capsys.readouterr()
    assert "2 trainings of 2 episodes" in captured.err
    assert "identical to wolves.csv" in captured.out
    assert main(["status", str(reference)]) == 0
    assert "trainings per wolf: 2 (--fitness-seeds)" in capsys.readouterr().out


def test_verify_takes_each_rows_own_cpu_record(reference, tmp_path, capsys):
    """A row whose cpu cell names another CPU type is not drawn by `--wolf random` while
    other rows were made here, and re-trained by name it is judged as made elsewhere."""
    import shutil

    out = tmp_path / "copy"
    shutil.copytree(reference, out)
    text = (out / "wolves.csv").read_text()
    elsewhere = fmt_cpu({**cpu(), "simd": ["sse"]})
    lines = text.splitlines(keepends=True)
    header = next(csv.reader([lines[0]]))
    fields = next(csv.reader([lines[1]]))
    fields[header.index("cpu")] = elsewhere
    row = row_line(header, dict(zip(header, fields)))  # as the search writes a row
    (out / "wolves.csv").write_text(lines[0] + row + "".join(lines[2:]))
    capsys.readouterr()
    assert main(["verify", str(out), "--wolf", "random"]) == 0
    assert "drawn from the 3 of 4 evaluated wolves trained on this CPU type" in capsys.readouterr().out


def test_estimate_trains_each_sample_wolf_k_times(tmp_path, capsys):
    args = ["search", "--env", ENV, "--method", "random", "--wolves", "2", "--iterations", "2",
            "--max-episodes", "2", "--max-time-steps", "25", "--engine", "gym", "--workers", "1",
            "--fitness-seeds", "2", "--estimate", "2", "--out", str(tmp_path / "never")]
    assert main(args) == 0
    err = capsys.readouterr().err
    assert "estimate: 1/2 wolves, 100 env steps" in err  # 2 trainings x 2 episodes x 25 steps
    assert not (tmp_path / "never").exists()


@pytest.mark.parametrize("extra,message", [
    (["--fitness-seeds", "0"], r"--fitness-seeds: must be an integer >= 1, got 0"),
    (["--fitness-seeds", "2", "--method", "tpe"], r"--fitness-seeds above 1 is not supported with --method tpe"),
])
def test_bad_fitness_seeds_exit_2_with_one_line(tmp_path, capsys, extra, message):
    import re

    out = tmp_path / "never"
    assert main(["search", "--env", ENV, *extra, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and re.search(message, err), err
    assert not out.exists()


def test_resume_with_another_k_touches_nothing(reference, tmp_path, capsys):
    import shutil

    out = tmp_path / "copy"
    shutil.copytree(reference, out)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    for k in ("1", "3"):
        assert main(["search", "--env", ENV, "--out", str(out), "--resume", "--fitness-seeds", k]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"error: --fitness-seeds {k} differs from the search being resumed (2)")
        assert len(err.strip().splitlines()) == 1
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_a_stored_search_from_before_the_option_resumes_as_one_training_per_wolf(tmp_path, capsys):
    """The stored engine references predate --fitness-seeds: their search.json has no
    fitness_seeds and their wolves.csv no cpu column; `--fitness-seeds 1` matches them and
    2 is refused."""
    import shutil

    src = DATA / "engine_reference" / ENV
    out = tmp_path / "old"
    shutil.copytree(src, out)
    assert "fitness_seeds" not in json.loads((out / "search.json").read_text())["settings"]
    assert "cpu" not in (out / "wolves.csv").read_text().splitlines()[0].split(",")
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert main(["search", "--env", ENV, "--out", str(out), "--resume", "--fitness-seeds", "2"]) == 2
    assert "--fitness-seeds 2 differs from the search being resumed (1)" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_a_failed_training_fails_the_wolf_and_names_it():
    from reproduce.config import validate

    cfg = validate({**base_config(ENV)[0], "episodes": 1, "time_steps": 10}, "test")
    task = WolfTask(env_id=ENV, engine="gym", config=cfg, seed=5, fitness="train",
                    fitness_episodes=None, fitness_seeds=2, fault="raise")
    res = evaluate_wolf(task)
    assert res["status"].startswith("failed: training 0 (seed 5): RuntimeError: injected fault")
    assert res["fitness"] == -math.inf and math.isnan(res["train_return"])
    assert len(res["train_returns"]) == 1  # the second training never ran
    assert math.isnan(res["train_returns"][0])
    assert res["cpu"] == cpu()
