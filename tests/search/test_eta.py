"""The cost model of a search (reproduce/search/eta/cost.py) and `reproduce search --estimate`:
FLOPs against a hand count, the fit against a known model, the schedule against hand-worked
examples, the fixed stratified sample, and the estimate command end to end."""

from __future__ import annotations

import math
import re
import subprocess
import sys

import numpy as np
import pytest

from optimizer.space import SearchSpace
from reproduce.search.eta.cost import (
    DEFAULT_MODELS,
    RECENT_PACKS,
    WORKER_START_S,
    CostModel,
    Sample,
    SearchEta,
    flops_per_step,
    lpt_order,
    makespan,
    schedule,
    stratified_unit,
)
from reproduce.search.eta.estimate import sample_wolves
from reproduce.search.wolf import base_config


def test_flops_per_step_by_hand():
    # MountainCar (obs 2, act 1), critic (73, 121), actor (106, 8), batch 224
    actor = 2 * (2 * 106 + 106 * 8 + 8 * 1)       # 2136
    critic = 2 * (3 * 73 + 73 * 121 + 121 * 1)    # 18346
    assert flops_per_step(2, 1, [73, 121], [106, 8], 224) == 224 * (4 * actor + 6 * critic) + actor
    assert flops_per_step(2, 1, [73, 121], [106, 8], 224) == pytest.approx(26.57e6, rel=1e-3)
    # twice the batch: about twice the work
    assert flops_per_step(4, 2, [64, 64], [64, 64], 64) * 2 == pytest.approx(
        flops_per_step(4, 2, [64, 64], [64, 64], 128), rel=1e-3)


def test_fit_recovers_a_known_model():
    true = CostModel(setup_s=4.0, overhead_s=50e-6, flop_rate=80e9, steps_ratio=0.75)
    rng = np.random.default_rng(0)
    samples = []
    for _ in range(8):
        planned, flops = 4 * int(rng.integers(2_500, 125_000)), float(rng.uniform(1e6, 40e6))
        samples.append(Sample(planned, int(planned * 0.75), flops, true.predict(planned, flops), 4.0))
    fit = CostModel.fit(samples, DEFAULT_MODELS["graph"])
    assert fit.setup_s == pytest.approx(4.0)
    assert fit.overhead_s == pytest.approx(50e-6, rel=1e-6)
    assert fit.flop_rate == pytest.approx(80e9, rel=1e-6)
    assert fit.steps_ratio == pytest.approx(0.75, rel=1e-3)
    assert fit.samples == 8 and "fitted to 8" in fit.source
    # no samples: the default; samples without a measured set-up: the default's set-up
    assert CostModel.fit([], DEFAULT_MODELS["gym"]) is DEFAULT_MODELS["gym"]
    s = Sample(1000, 1000, 1e6, DEFAULT_MODELS["graph"].setup_s + 2.0)
    assert CostModel.fit([s], DEFAULT_MODELS["graph"]).setup_s == DEFAULT_MODELS["graph"].setup_s


def test_lpt_schedule_by_hand():
    assert lpt_order([3, 5, 4, 5]) == [1, 3, 2, 0]
    # 5 -> A, 4 -> B, 3 -> B (7), 3 -> A (8), 3 -> B (10)
    assert makespan([3, 3, 3, 4, 5], 2) == 10
    assert makespan([3, 3, 3, 4, 5], 1) == 18
    assert makespan([3, 3, 3, 4, 5], 8) == 5
    assert makespan([], 2) == 0
    # the barrier: each iteration waits for its longest wolf
    sched = schedule([[10, 1], [10, 1]], workers=2)
    assert sched.wall_s == 20 and sched.busy_s == 22 and sched.utilisation == pytest.approx(22 / 40)
    assert schedule([[10, 1]], 2, worker_start_s=5.0, starts=2).wall_s == 15


def test_stratified_sample_is_fixed_and_stratified():
    a, b = stratified_unit(7, 5, 123), stratified_unit(7, 5, 123)
    np.testing.assert_array_equal(a, b)
    for j in range(5):  # one point in each seventh of every dimension
        assert sorted(np.floor(a[:, j] * 7).astype(int)) == list(range(7))
    space = SearchSpace.load()
    assert sample_wolves(space, 6) == sample_wolves(space, 6)
    episodes = sorted(w["episodes"] for w in sample_wolves(space, 6))
    assert episodes[0] < 250 and episodes[-1] > 850  # spread over the whole range


def test_search_eta_before_and_after_measurements():
    space = SearchSpace.load()
    base = base_config("MountainCarContinuous-v0")[0]
    eta = SearchEta(space, base, (None, None), 2, 1, "graph", 2, 20, None)
    assert eta.model is DEFAULT_MODELS["graph"]
    assert len(eta.future) == 20 * 5
    assert eta.remaining([], 0) == 0.0
    w = (100_000, 10e6)
    assert eta.remaining([w], 0) == pytest.approx(eta.cost(w))
    assert eta.remaining([w], 0, fresh=True) == pytest.approx(eta.cost(w) + WORKER_START_S)
    one = eta.remaining([], 1)
    assert eta.remaining([], 3) == pytest.approx(3 * one) and one > 0
    eta.add(w, 100_000, 50.0, 5.0)  # measured: 45 s of training for 1e12 FLOP
    assert eta.model.samples == 1 and eta.model.setup_s == 5.0
    assert eta.cost(w) == pytest.approx(50.0)


def test_iterations_to_budget_from_the_planned_steps_and_the_measured_fraction():
    space = SearchSpace.load()
    base = base_config("MountainCarContinuous-v0")[0]
    # capped at 2 episodes x 20 steps, every wolf plans 40 env steps: 3 wolves, 120 per iteration
    eta = SearchEta(space, base, (2, 20), 2, 1, "graph", 1, 3, None)
    assert eta.env_steps_per_iteration() == pytest.approx(120.0)
    assert eta.iterations_to_budget(1000) == 9      # ceil(1000 / 120)
    assert eta.iterations_to_budget(120) == 1 and eta.iterations_to_budget(121) == 2
    # a measured wolf that trained half its planned steps (its episodes ended early)
    eta.add((40, 1e6), 20, 5.0, 1.0)
    assert eta.model.steps_ratio == pytest.approx(0.5)
    assert eta.env_steps_per_iteration() == pytest.approx(60.0)
    assert eta.iterations_to_budget(1000) == 17     # ceil(1000 / 60)


def test_budget_iterations_counts_the_current_iteration_and_the_measured_ones():
    space = SearchSpace.load()
    base = base_config("MountainCarContinuous-v0")[0]
    eta = SearchEta(space, base, (None, None), 2, 1, "graph", 2, 4, None)  # 4 wolves
    for t, steps in ((0, 250), (1, 750)):  # complete iterations of 1000 and 3000 env steps
        for _ in range(4):
            eta.add((steps, 1e6), steps, 5.0, iteration=t)
    eta.add((500, 1e6), 500, 5.0, iteration=2)  # iteration 2: one wolf done, two pending
    pending = [(500, 1e6), (500, 1e6)]
    assert eta.model.steps_ratio == pytest.approx(1.0)
    # spent through iteration 2: 1000 + 3000 + 500 + 2 x 500 = 5500; 2000 an iteration
    # (the mean of the complete ones): ceil((10000 - 5500) / 2000) = 3 more start
    assert eta.budget_iterations(10000, 2, pending, 50) == (3, pytest.approx(2000.0))
    assert eta.budget_iterations(10000, 2, pending, 2)[0] == 2     # --iterations leaves 2
    assert eta.budget_iterations(5500, 2, pending, 50)[0] == 0     # reached with iteration 2
    assert eta.budget_iterations(5501, 2, pending, 50)[0] == 1
    # a wolf that trained half of what it planned halves the pending wolves' expected steps
    eta.add((1000, 1e6), 500, 5.0, iteration=2)
    ratio = eta.model.steps_ratio
    assert ratio == pytest.approx(5000 / 5500)  # trained over planned, all wolves
    assert eta.budget_iterations(10000, 2, [(600, 1e6)], 50)[0] == math.ceil(
        (10000 - 5000 - ratio * 600) / 2000)


def test_search_eta_costs_the_iterations_not_yet_asked_like_the_last_completed_ones():
    space = SearchSpace.load()
    base = base_config("MountainCarContinuous-v0")[0]
    eta = SearchEta(space, base, (None, None), 2, 1, "graph", 2, 4, None)  # 2 workers, 4 wolves
    drawn = eta.remaining([], 1)  # no iteration complete yet: packs drawn from the space
    assert drawn == pytest.approx(eta.future_schedule().wall_s / 5)
    assert "5 packs drawn from the space" in eta.describe()
    for wall in (10, 10, 10, 10):
        eta.add((1000, 1e6), 1000, wall, iteration=0)
    # iteration 1: one 30 s wolf and three 10 s ones: costliest first, 30 | 10 + 10 + 10
    for wall in (10, 30, 10):
        eta.add((1000, 1e6), 1000, wall, iteration=1)
    eta.record(1, 10.0)  # its fourth wolf; the measured cost is scheduled, not the model's
    for wall in (500, 500, 500):  # iteration 2 is not complete: not a measure yet
        eta.add((1000, 1e6), 1000, wall, iteration=2)
    assert eta.iteration_s() == pytest.approx((20 + 30) / 2)
    assert eta.remaining([], 2) == pytest.approx(50.0)
    assert "the last 2 completed iteration(s)" in eta.describe()
    for t in range(3, 3 + RECENT_PACKS):  # only the last RECENT_PACKS count
        for _ in range(4):
            eta.record(t, 1.0)
    assert eta.iteration_s() == pytest.approx(2.0)


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "reproduce", *args], capture_output=True, text=True,
                          timeout=600)


def test_estimate_prints_an_eta_and_writes_nothing(tmp_path):
    out = tmp_path / "search"
    done = run_cli("search", "--env", "MountainCarContinuous-v0", "--estimate", "2", "--workers", "1",
                   "--wolves", "3", "--iterations", "4", "--max-episodes", "2", "--max-time-steps", "20",
                   "--out", str(out))
    assert done.returncode == 0, done.stderr
    eta = [ln for ln in done.stdout.splitlines() if ln.startswith("ETA: ")]
    assert len(eta) == 1 and re.match(r"ETA: (\d+d )?\d+:\d\d:\d\d for 12 evaluations", eta[0])
    assert "GFLOP/s per worker" in done.stdout and "env steps/s" in done.stdout
    assert "budget:" not in done.stdout
    assert not out.exists()


def test_estimate_with_a_budget_says_which_iteration_reaches_it(tmp_path):
    out = tmp_path / "search"
    # every wolf plans 2 x 20 = 40 env steps; 3 wolves; MountainCar's episodes of 20 steps
    # never reach the goal, so the sample trains all of them: 120 per iteration, 1000 is
    # reached in iteration ceil(1000 / 120) = 9, and the ETA covers 9 of the 50 iterations
    done = run_cli("search", "--env", "MountainCarContinuous-v0", "--estimate", "2", "--workers", "1",
                   "--wolves", "3", "--iterations", "50", "--max-episodes", "2", "--max-time-steps", "20",
                   "--budget-env-steps", "1000", "--out", str(out))
    assert done.returncode == 0, done.stderr
    line = [ln for ln in done.stdout.splitlines() if ln.startswith("budget: ")]
    assert len(line) == 1 and "about 120 env steps per iteration" in line[0], done.stdout
    assert "first 9 iterations are expected to reach --budget-env-steps 1,000" in line[0]
    assert "--iterations 9" in line[0]
    assert re.search(r"ETA: \S+ for 27 evaluations \(3 wolves x 9 iterations", done.stdout)
    assert not out.exists()


@pytest.mark.parametrize("args, message", [
    (("--env", "MountainCarContinuous-v0", "--estimate", "0"), "--estimate: must be an integer >= 1"),
    (("--env", "Pendulum-v1", "--engine", "graph", "--estimate", "2"), "needs a TF twin"),
])
def test_estimate_bad_input_is_one_line(tmp_path, args, message):
    done = run_cli("search", *args, "--out", str(tmp_path / "s"))
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and message in lines[0]


# ------------------------------------------------------------------ replaying a stored search's ETA


def test_eta_replay_sets_the_search_eta_beside_the_measured_iterations(tmp_path, capsys):
    import csv
    import json
    import shutil

    from reproduce.bench.eta_replay import main, replay
    from reproduce.config import RESULTS_DIR

    search = tmp_path / "gwo-small"
    shutil.copytree(RESULTS_DIR / "search" / "RobotArm-v0" / "gwo-small", search)
    walls = {}
    with open(search / "wolves.csv", newline="") as fh:
        for row in csv.DictReader(fh):
            walls.setdefault(int(row["iteration"]), []).append(float(row["wall_s"]))
    assert sorted(walls) == list(range(10)) and all(len(w) == 20 for w in walls.values())
    # search.json records iteration 2 whole; the others as if split across sessions
    manifest = json.loads((search / "search.json").read_text())
    manifest["iterations"] = [{"iteration": 2, "evaluations": 20, "wall_s": 123.0},
                              {"iteration": 3, "evaluations": 7, "wall_s": 1.0}]
    (search / "search.json").write_text(json.dumps(manifest))

    result = replay(search, every=1, horizon=2, workers=1)  # one worker: a pack costs its sum
    assert [r["start"] for r in result] == list(range(1, 10))
    assert [r["iterations"] for r in result] == [2] * 8 + [1]
    first, second = result[0], result[1]
    assert first["recent_s"] == pytest.approx(2 * sum(walls[0]))  # only iteration 0 known
    assert first["measured_s"] == pytest.approx(sum(walls[1]) + 123.0) and first["rescheduled"]
    assert second["recent_s"] == pytest.approx(sum(walls[0]) + sum(walls[1]))  # 2 x their mean
    assert second["measured_s"] == pytest.approx(123.0 + sum(walls[3]))  # iteration 3: its wolves
    assert first["space_s"] > 0 and first["space_s"] != first["recent_s"]

    assert main([str(search), "--every", "4", "--workers", "1"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("| iterations | ETA from recent (min) | error |")
    assert [line.split(" | ")[0] for line in out[2:]] == ["| 4-9", "| 8-9"]
    assert all(line.endswith(" * |") for line in out[2:])


@pytest.mark.parametrize("args, message", [
    (["{tmp}"], "not a search directory"),
    (["{stored}", "--horizon", "0"], "--every and --horizon must be integers >= 1"),
    (["{stored}", "--every", "10"], "no 10 completed iterations after iteration 10 to replay"),
])
def test_eta_replay_bad_input_is_one_line(tmp_path, capsys, args, message):
    from reproduce.bench.eta_replay import main
    from reproduce.config import RESULTS_DIR

    stored = RESULTS_DIR / "search" / "RobotArm-v0" / "gwo-small"
    assert main([a.format(tmp=tmp_path, stored=stored) for a in args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and message in err[0]
