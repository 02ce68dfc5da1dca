"""The wolves' evaluation fitness (`reproduce search --fitness eval`, reproduce.search.wolf):
E noiseless episodes of 500 steps from fixed start seeds, on the wolf's engine. A
hand-built actor of known return is evaluated to it on both engines; the evaluation does
not disturb the training it interrupts; a TPE wolf's reports under eval are evaluations of
the actor at its stops; and a random search draws and trains the same wolves under either
fitness, so the two searches' rows differ only in which number is the fitness."""

import math
from dataclasses import replace

import numpy as np
import pytest

from reproduce.cli import main
from reproduce.config import validate
from reproduce.run.evaluate import PROTOCOL_BASE_SEEDS, PROTOCOL_EPISODES, PROTOCOL_TIME_STEPS
from reproduce.search.wolf import (
    FITNESS_SEED,
    FITNESS_TIME_STEPS,
    WolfTask,
    base_config,
    evaluate_wolf,
    fitness_evaluation,
)

MC = "MountainCarContinuous-v0"


def _constant_actor(engine, value: float) -> None:
    """Every weight of the actor 0, the output layer's bias atanh(value): mu(s) = value."""
    for layer in engine.agent.actor.layers:
        for var in layer.weights:
            var.assign(np.zeros(var.shape, np.float32))
    engine.agent.actor.get_layer("action").bias.assign(np.full(1, math.atanh(value), np.float32))


def test_the_evaluation_seeds_and_length_are_fixed_and_not_the_protocols():
    assert FITNESS_TIME_STEPS == PROTOCOL_TIME_STEPS == 500
    for base in PROTOCOL_BASE_SEEDS.values():
        assert not base <= FITNESS_SEED < base + PROTOCOL_EPISODES


@pytest.mark.parametrize("engine_name", ["gym", "graph"])
def test_a_constant_actor_is_evaluated_to_its_hand_computed_return(engine_name):
    """mu(s) = 0.5 on MountainCar: a constant push cannot climb the hill (the effective
    potential 0.0025/3 sin(3x) - 0.00075x is higher at the goal, x = 0.45, than anywhere in
    the start range [-0.6, -0.4] at rest), so each episode runs all 500 steps with reward
    -0.1 x 0.5^2: return -12.5, whatever the start state."""
    from agents.engines import make_engine

    cfg = validate({**base_config(MC)[0], "episodes": 1, "time_steps": 50}, "test")
    engine = make_engine(engine_name, MC, cfg, seed=3)
    try:
        _constant_actor(engine, 0.5)
        rows = engine.evaluate(3, FITNESS_SEED, FITNESS_TIME_STEPS)
        assert [r["seed"] for r in rows] == [FITNESS_SEED + k for k in range(3)]
        assert [r["steps"] for r in rows] == [500] * 3  # 500 steps, not the training's 50
        assert [r["terminated"] for r in rows] == [0] * 3
        for r in rows:
            assert r["return"] == pytest.approx(-12.5, rel=1e-6)
        mean, steps, seconds = fitness_evaluation(engine, 3)
        assert mean == pytest.approx(-12.5, rel=1e-6) and steps == 1500 and seconds > 0
    finally:
        engine.close()


@pytest.mark.parametrize("engine_name", ["gym", "graph"])
def test_tpe_reports_under_eval_are_evaluations_and_do_not_disturb_the_training(engine_name):
    """A 2-episode RobotArm wolf with 2 reports (after episodes 1 and 2), fitness eval: its
    training equals the same wolf's without reports (train fitness), its first report is
    the evaluation of a 1-episode wolf of the same seed, its last is its eval_return and
    fitness, and both evaluations' env steps are counted apart from the training's."""
    env = "RobotArm-v0"
    cfg = validate({**base_config(env)[0], "episodes": 2, "time_steps": 30}, "test")
    task = WolfTask(env_id=env, engine=engine_name, config=cfg, seed=11, fitness_episodes=2)
    plain = evaluate_wolf(replace(task, fitness="train"))
    reported = evaluate_wolf(replace(task, fitness="eval", reports=2, thresholds=None))
    one = evaluate_wolf(replace(task, config={**cfg, "episodes": 1}, fitness="eval"))
    assert plain["status"] == reported["status"] == one["status"] == "ok"
    assert reported["train_return"] == plain["train_return"] == plain["fitness"]
    assert reported["env_steps"] == plain["env_steps"] == 60
    assert reported["eval_return"] == plain["eval_return"] == reported["fitness"]
    assert reported["reports"] == [one["eval_return"], reported["eval_return"]]
    assert one["fitness"] == one["eval_return"] and one["train_return"] != one["eval_return"]
    # RobotArm's episodes never end early here (no score limit): 2 episodes of 500 steps
    assert plain["eval_env_steps"] == one["eval_env_steps"] == 1000
    assert reported["eval_env_steps"] == 2000
    assert 0 < plain["eval_s"] < plain["wall_s"]


def _rows(out):
    import csv

    with open(out / "wolves.csv", newline="") as fh:
        return {(r["iteration"], r["wolf"]): r for r in csv.DictReader(fh)}


def test_random_search_trains_the_same_wolves_under_either_fitness(tmp_path, capsys):
    """Random search's draws do not depend on the fitness: a --fitness eval search has the
    --fitness train search's rows, with eval_return as its fitness; search.json names it."""
    import json

    common = ["search", "--env", "RobotArm-v0", "--method", "random", "--wolves", "2",
              "--iterations", "2", "--max-episodes", "2", "--max-time-steps", "25", "--seed", "4",
              "--engine", "gym", "--workers", "2", "--fitness-episodes", "2", "--quiet"]
    assert main([*common, "--out", str(tmp_path / "train")]) == 0
    assert main([*common, "--fitness", "eval", "--out", str(tmp_path / "eval")]) == 0
    train, evaluated = _rows(tmp_path / "train"), _rows(tmp_path / "eval")
    assert train.keys() == evaluated.keys() and len(train) == 4
    timing = ("wall_s", "eval_s", "fitness")
    for key, a in train.items():
        b = evaluated[key]
        assert {k: v for k, v in a.items() if k not in timing} == \
               {k: v for k, v in b.items() if k not in timing}
        assert a["fitness"] == a["train_return"] and b["fitness"] == b["eval_return"]
        assert int(a["eval_env_steps"]) == 1000 and float(a["eval_s"]) > 0
    assert len({r["eval_return"] for r in train.values()}) > 1  # the wolves' actors differ
    m = json.loads((tmp_path / "eval" / "search.json").read_text())
    assert (m["settings"]["fitness"], m["settings"]["fitness_episodes"]) == ("eval", 2)
    assert m["fitness"].startswith("mean return of 2 noiseless episodes of 500 steps")
    capsys.readouterr()
    assert main(["status", str(tmp_path / "eval")]) == 0
    assert "fitness: eval (the mean return of 2 noiseless evaluation episodes)" in capsys.readouterr().out


def test_an_eval_fitness_budget_schedule_search_killed_mid_iteration_resumes_to_the_same_rows(
        tmp_path):
    """GWO, --fitness eval, --schedule budget: a search killed (SIGKILL) in its second
    iteration and resumed with two workers ends with the uninterrupted one-worker search's
    rows (timings aside), best.toml and a of every move."""
    import json

    from searchproc import kill_after_rows

    args = ["search", "--env", "RobotArm-v0", "--wolves", "2", "--iterations", "5",
            "--max-episodes", "2", "--max-time-steps", "25", "--seed", "8", "--engine", "gym",
            "--fitness", "eval", "--fitness-episodes", "2", "--schedule", "budget",
            "--budget-env-steps", "300", "--quiet"]
    reference, out = tmp_path / "reference", tmp_path / "killed"
    assert main([*args, "--workers", "1", "--out", str(reference)]) == 0
    done, err = kill_after_rows([*args, "--workers", "1", "--out", str(out)], out, rows=3)
    assert 3 <= done < 6, f"the kill missed the middle of the search ({done} rows)\n{err}"
    assert main([*args, "--workers", "2", "--out", str(out), "--resume"]) == 0
    timing = ("wall_s", "eval_s")
    strip = lambda rows: {k: {c: v for c, v in r.items() if c not in timing}  # noqa: E731
                          for k, r in rows.items()}
    assert strip(_rows(out)) == strip(_rows(reference)) and len(_rows(out)) == 6
    assert all(r["fitness"] == r["eval_return"] for r in _rows(out).values())
    assert (out / "best.toml").read_text() == (reference / "best.toml").read_text()
    factors = [json.loads((d / "search.json").read_text())["exploration_factors"]
               for d in (out, reference)]
    # the move after iteration t: a = 2(1 - S/N), S the env steps of the iterations before t
    assert factors[0] == factors[1] == pytest.approx([2.0, 2 * (1 - 100 / 300), 2 * (1 - 200 / 300)])
