"""The cost model of a search (reproduce/search/cost.py) and `reproduce search --estimate`:
FLOPs against a hand count, the fit against a known model, the schedule against hand-worked
examples, the fixed stratified sample, and the estimate command end to end."""

from __future__ import annotations

import re
import subprocess
import sys

import numpy as np
import pytest

from optimizer.space import SearchSpace
from reproduce.search.cost import (
    DEFAULT_MODELS,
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
from reproduce.search.estimate import sample_wolves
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
