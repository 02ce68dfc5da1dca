"""The tuner study's plan (reproduce/studies/tuners/plan.py) and commands
(reproduce/studies/tuners/commands.py): its 18 searches and their commands, the best config at exactly
the budget, and a tiny tuner study end to end through `reproduce rerun --stages
tuners,tuner-runs,evaluate`."""

import csv
import json
import sys
import tomllib
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from reproduce.config import ConfigError
from reproduce.search.searchdir import fmt_value
from reproduce.studies.tuners import commands as tuner_commands
from reproduce.studies.tuners.plan import (
    BEST_AT_BUDGET,
    ENV_SETS,
    FULL,
    MC_X3,
    PAPER_OBS,
    PAPER_OBS_20M,
    QUICK,
    QUICK2,
    QUICK_PAPER_OBS,
    ROUND2,
    ROUNDS,
    TunerSearch,
    searches,
    selections,
)


def _flag(cmd, flag):
    return [cmd[i + 1] for i, x in enumerate(cmd) if x == flag]


def test_full_plan_is_three_methods_two_envs_three_seeds_seed_by_seed(tmp_path):
    plan = searches(FULL)
    assert len(plan) == 18 and len({(s.env_id, s.name) for s in plan}) == 18
    assert [s.seed for s in plan] == [0] * 6 + [1] * 6 + [2] * 6
    assert {s.method for s in plan} == {"gwo", "random", "tpe"}
    s = TunerSearch("RobotArm-v0", "tpe", 2)
    assert s.search_dir(tmp_path) == tmp_path / "search" / "RobotArm-v0" / "tuners" / "tpe-s2"
    assert s.runs_dir(tmp_path) == tmp_path / "runs" / "RobotArm-v0" / "tuners" / "tpe-s2"
    assert FULL.held_out_seeds == (100, 101, 102, 103, 104)
    assert not set(FULL.held_out_seeds) & set(FULL.search_seeds)


def test_search_commands_share_budget_pack_and_space_and_fix_the_scaled_observation(tmp_path):
    cmds = {(s.env_id, s.method): tuner_commands.search_command(s, FULL, tmp_path)
            for s in searches(FULL) if s.seed == 1}
    for (env_id, method), cmd in cmds.items():
        assert _flag(cmd, "--budget-env-steps") == ["20000000"] and _flag(cmd, "--wolves") == ["10"]
        assert _flag(cmd, "--method") == [method] and _flag(cmd, "--seed") == ["1"]
        assert _flag(cmd, "--workers") == ["1"] and "--resume" in cmd
        assert "--max-episodes" not in cmd and "--max-time-steps" not in cmd and "--space" not in cmd
        expected = ["env_options.scale_obs=true"] if env_id == "RobotArm-v0" else []
        assert _flag(cmd, "--set") == expected
    for env_id in ENV_SETS:  # GWO's schedule is sized to the budget; the others are bounded by it
        assert 5 <= int(_flag(cmds[(env_id, "gwo")], "--iterations")[0]) <= 40
        assert int(_flag(cmds[(env_id, "tpe")], "--iterations")[0]) >= 100
    no_gwo = replace(FULL, iterations={**FULL.iterations, ("gwo", "RobotArm-v0"): 0})
    with pytest.raises(ValueError, match="no --iterations chosen for gwo on RobotArm-v0"):
        tuner_commands.search_command(TunerSearch("RobotArm-v0", "gwo", 0), no_gwo, tmp_path)


def test_the_second_round_is_four_kinds_on_mountaincar_with_the_first_rounds_budget(tmp_path):
    """The second round: GWO on the budget schedule (train and eval fitness), random search
    and TPE on the eval fitness; 3 search seeds each, the first round's budget, pack and
    held-out seeds; no name shared with the first round."""
    plan = searches(ROUND2)
    assert [s.name for s in plan[:4]] == ["gwo-budget-s0", "gwo-budget-eval-s0", "random-eval-s0",
                                          "tpe-eval-s0"]
    assert len(plan) == 12 and {s.env_id for s in plan} == {"MountainCarContinuous-v0"}
    assert [s.seed for s in plan] == [0] * 4 + [1] * 4 + [2] * 4
    assert not {s.name for s in plan} & {s.name for s in searches(FULL)}
    assert (ROUND2.budget_env_steps, ROUND2.wolves, ROUND2.held_out_seeds) == (
        FULL.budget_env_steps, FULL.wolves, FULL.held_out_seeds)
    assert ROUNDS[:3] == (FULL, ROUND2, PAPER_OBS)
    for s in plan:
        cmd = tuner_commands.search_command(s, ROUND2, tmp_path)
        assert _flag(cmd, "--schedule") == (["budget"] if s.method == "gwo" else [])
        assert _flag(cmd, "--fitness") == ([] if s.name.startswith("gwo-budget-s") else ["eval"])
        assert _flag(cmd, "--budget-env-steps") == ["20000000"] and _flag(cmd, "--set") == []
        assert int(_flag(cmd, "--iterations")[0]) >= 100  # the budget ends every search
    first = tuner_commands.search_command(TunerSearch("MountainCarContinuous-v0", "gwo", 0), FULL, tmp_path)
    assert "--schedule" not in first and "--fitness" not in first


def test_the_paper_obs_plan_runs_random_and_tpe_and_reads_gwo_from_the_stored_search(tmp_path):
    """The paper-obs round: random search and TPE on the paper's own 2DRobot (no --set) at 160 M env
    steps, 20 wolves a batch, one search seed; GWO is the stored paper-scale search, never
    run; 20 held-out seeds no search used; everything under paper-obs/."""
    from reproduce import pipeline

    plan = {s.method: s for s in searches(PAPER_OBS)}
    assert sorted(plan) == ["gwo", "random", "tpe"] and {s.seed for s in plan.values()} == {0}
    gwo = plan["gwo"]
    assert gwo.stored == "gwo-paper" and gwo.key == "gwo-paper"
    assert gwo.search_dir(tmp_path) == tmp_path / "search" / "RobotArm-v0" / "gwo-paper"
    assert gwo.runs_dir(tmp_path) == tmp_path / "runs" / "RobotArm-v0" / "paper-obs" / "gwo-s0"
    assert gwo.best_config_path(tmp_path) == gwo.runs_dir(tmp_path) / BEST_AT_BUDGET
    with pytest.raises(ValueError, match="stands for the stored search gwo-paper"):
        tuner_commands.search_command(gwo, PAPER_OBS, tmp_path)
    for method in ("random", "tpe"):
        s = plan[method]
        assert s.search_dir(tmp_path) == tmp_path / "search" / "RobotArm-v0" / "paper-obs" / f"{method}-s0"
        assert s.best_config_path(tmp_path) == s.search_dir(tmp_path) / BEST_AT_BUDGET
        cmd = tuner_commands.search_command(s, PAPER_OBS, tmp_path)
        assert _flag(cmd, "--set") == [] and _flag(cmd, "--budget-env-steps") == ["160000000"]
        assert _flag(cmd, "--wolves") == ["20"] and _flag(cmd, "--seed") == ["0"]
        assert int(_flag(cmd, "--iterations")[0]) >= 100 and "--fitness" not in cmd
    assert PAPER_OBS.held_out_seeds == tuple(range(100, 120))
    assert [label for _, label in pipeline.tuner_search_jobs(tmp_path, PAPER_OBS)] == [
        "search RobotArm-v0 paper-obs/random-s0", "search RobotArm-v0 paper-obs/tpe-s0"]


def test_the_paper_obs_20m_round_is_18_searches_with_seven_configs_per_search_seed(tmp_path):
    """The paper's own 2DRobot at 20 M env steps: six search kinds x search seeds 0-2 under
    paper-obs-20m/, 10 wolves, uncapped, no --set; random search also gives its best wolf by
    eval_return (a second config of the same search, never run again); 10 held-out seeds;
    MountainCar's random-eval-x3 beside the first rounds; both rounds in the rerun's plan."""
    plan = searches(PAPER_OBS_20M)
    kinds = ["random", "tpe", "tpe-eval", "gwo-budget", "gwo-budget-eval", "random-eval-x3"]
    assert [s.kind for s in plan] == kinds * 3 and [s.seed for s in plan] == [0] * 6 + [1] * 6 + [2] * 6
    assert ROUNDS[3:] == (PAPER_OBS_20M, MC_X3)
    assert PAPER_OBS_20M.held_out_seeds == tuple(range(100, 110))
    for s in plan:
        assert s.search_dir(tmp_path) == tmp_path / "search" / "RobotArm-v0" / "paper-obs-20m" / s.name
        cmd = tuner_commands.search_command(s, PAPER_OBS_20M, tmp_path)
        assert _flag(cmd, "--set") == [] and _flag(cmd, "--budget-env-steps") == ["20000000"]
        assert _flag(cmd, "--wolves") == ["10"] and _flag(cmd, "--seed") == [str(s.seed)]
        assert "--max-episodes" not in cmd and int(_flag(cmd, "--iterations")[0]) >= 100
        assert _flag(cmd, "--fitness") == (["eval"] if "eval" in s.kind else [])
        assert _flag(cmd, "--fitness-seeds") == (["3"] if s.kind == "random-eval-x3" else [])
        assert _flag(cmd, "--schedule") == (["budget"] if s.method == "gwo" else [])
    chosen = selections(PAPER_OBS_20M)
    assert [(c.kind, c.seed, c.key, c.select) for c in chosen] == [
        ("random-by-eval", k, f"paper-obs-20m/random-s{k}", "eval_return") for k in (0, 1, 2)]
    assert chosen[0].search_dir(tmp_path) == plan[0].search_dir(tmp_path)
    assert chosen[0].runs_dir(tmp_path) == tmp_path / "runs" / "RobotArm-v0" / "paper-obs-20m" / "random-by-eval-s0"
    assert chosen[0].best_config_path(tmp_path) == chosen[0].runs_dir(tmp_path) / BEST_AT_BUDGET
    assert len(plan) + len(chosen) == 21 and len(PAPER_OBS_20M.held_out_seeds) * 21 == 210
    assert [(c.kind, c.key) for c in selections(PAPER_OBS)] == [
        ("random-by-eval", "paper-obs/random-s0"), ("tpe-by-eval", "paper-obs/tpe-s0")]
    mc = searches(MC_X3)
    assert [s.key for s in mc] == [f"tuners/random-eval-x3-s{k}" for k in (0, 1, 2)]
    assert MC_X3.held_out_seeds == FULL.held_out_seeds and MC_X3.budget_env_steps == FULL.budget_env_steps


def test_a_selection_by_eval_return_is_the_best_finished_wolf_by_it_within_the_budget(tmp_path):
    # generation order, 100 steps each, budget 300: by fitness 3.0 (iteration 1, wolf 0); by
    # eval_return the 8.0 of a pruned wolf and the 9.0 past the budget never count: 5.0
    s, plan = _search(tmp_path, [(100, 1.0, "ok"), (100, 2.0, "pruned"), (100, 3.0, "ok"),
                                 (100, 0.5, "ok")], budget=300, evals=["5.0", "8.0", "4.0", "9.0"])
    chosen = replace(s, stored=s.key, select="eval_return")
    header = tuner_commands.best_at_budget(chosen, plan, tmp_path).read_text().splitlines()[0]
    assert "best wolf by eval_return" in header and "iteration 0, wolf 0, fitness 1.0, eval_return 5.0" in header
    assert chosen.best_config_path(tmp_path) == chosen.runs_dir(tmp_path) / BEST_AT_BUDGET
    by_fitness = (tuner_commands.best_at_budget(s, plan, tmp_path)).read_text().splitlines()[0]
    assert "iteration 1, wolf 0, fitness 3.0" in by_fitness
    # the tables read the selection the same way: its best value, and env steps to above 4.5
    from reproduce.studies.tuners.results import TunerResult, load_search

    log = load_search(tmp_path, s.env_id, s.key)
    assert TunerResult(chosen, log, None).best_at(300) == (5.0, 3)
    assert TunerResult(s, log, None).best_at(300) == (3.0, 3)
    assert TunerResult(chosen, log, None).steps_to(4.5, 300) == 100.0
    assert TunerResult(s, log, None).steps_to(4.5, 300) is None
    # best evaluation return so far, in generation order: the pruned wolf's 8.0 never counts
    steps, best = log.spending("eval_return")
    assert steps.tolist() == [100, 200, 300, 400] and best.tolist() == [5.0, 5.0, 5.0, 9.0]
    assert log.spending("no_such_column") is None


def test_the_20m_figure_draws_each_searchs_best_evaluation_return_so_far(tmp_path):
    """tuners_paper_obs_20m.png's left panel: a step line per search of the best evaluation
    return so far (a pruned wolf's never counts) against env steps, in millions."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from reproduce.studies.tuners.report import _draw_panel
    from reproduce.studies.tuners.results import TunerResult, load_search

    s, plan = _search(tmp_path, [(1e6, 1.0, "ok"), (1e6, 2.0, "pruned"), (1e6, 3.0, "ok"),
                                 (1e6, 0.5, "ok")], budget=300, evals=["5.0", "8.0", "4.0", "9.0"])
    bench = {(s.env_id, "tpe"): [TunerResult(s, load_search(tmp_path, s.env_id, s.key), None)]}
    fig, ax = plt.subplots()
    _draw_panel(ax, bench, s.env_id, plan, column="eval_return")
    (line,) = [ln for ln in ax.lines if len(ln.get_xdata()) == 4]
    assert line.get_xdata().tolist() == [1, 2, 3, 4] and line.get_ydata().tolist() == [5, 5, 5, 9]
    assert ax.get_ylabel() == "best evaluation return so far"
    plt.close(fig)


def test_a_kind_of_config_is_named_with_its_fitness_seeds_and_selection():
    from reproduce.studies.tuners.plan import kind_label, kind_title

    assert kind_title("random-by-eval") == "random search (best by evaluation return)"
    assert kind_title("tpe-by-eval") == "TPE (median pruning, best by evaluation return)"
    assert kind_title("random-eval-x3") == "random search (eval fitness, 3 training seeds)"
    assert kind_label("random-by-eval") == "random search (train, by eval)"
    assert kind_label("random-eval-x3") == "random search (x3, eval)"
    with pytest.raises(ValueError, match="not a search kind"):
        kind_title("random-by-train")
    # each search kind, then its selections; every comparison names kinds the plan retests
    assert PAPER_OBS_20M.config_kinds() == ["random", "random-by-eval", "tpe", "tpe-eval", "gwo-budget",
                                            "gwo-budget-eval", "random-eval-x3"]
    assert PAPER_OBS.config_kinds() == ["gwo", "random", "random-by-eval", "tpe", "tpe-by-eval"]
    for plan in (PAPER_OBS, PAPER_OBS_20M):
        assert {k for pair in plan.comparisons for k in pair} <= set(plan.config_kinds())
    assert {k for pair in MC_X3.comparisons for k in pair} <= {
        *MC_X3.kind_names(), *FULL.kind_names(), *ROUND2.kind_names()}


def test_the_stored_gwo_arm_is_its_best_wolf_within_160m_env_steps(tmp_path):
    """The GWO arm's config at N, from the stored paper-scale search (copied here): the best
    wolf among its evaluations in (iteration, wolf) order that fit in 160 M env steps,
    recomputed from wolves.csv; written beside the held-out runs, the search left as it is."""
    import shutil

    from reproduce.config import RESULTS_DIR

    gwo = next(s for s in searches(PAPER_OBS) if s.method == "gwo")
    shutil.copytree(gwo.search_dir(RESULTS_DIR), gwo.search_dir(tmp_path))
    before = sorted(p.name for p in gwo.search_dir(tmp_path).iterdir())
    with open(gwo.search_dir(tmp_path) / "wolves.csv", newline="") as fh:
        rows = sorted(csv.DictReader(fh), key=lambda r: (int(r["iteration"]), int(r["wolf"])))
    spent, best, n = 0, None, 0
    for r in rows:
        spent += int(r["env_steps"])
        if spent > PAPER_OBS.budget_env_steps:
            break
        n += 1
        if r["status"] == "ok" and (best is None or float(r["fitness"]) > float(best["fitness"])):
            best = r
    assert n == 938  # as the paper-obs round reads the stored search
    path = tuner_commands.best_at_budget(gwo, PAPER_OBS, tmp_path)
    assert path == gwo.runs_dir(tmp_path) / BEST_AT_BUDGET
    assert f"iteration {best['iteration']}, wolf {best['wolf']}, fitness {best['fitness']}" in path.read_text()
    cfg = tomllib.loads(path.read_text())
    assert cfg["gamma"] == float(best["gamma"]) and cfg["episodes"] == int(best["episodes"])
    assert "scale_obs" not in cfg.get("env_options", {}) or cfg["env_options"]["scale_obs"] is False
    assert sorted(p.name for p in gwo.search_dir(tmp_path).iterdir()) == before


def test_the_quick_second_round_runs_each_kind_with_its_fitness_and_schedule(tmp_path):
    from reproduce import pipeline

    root = tmp_path / "results"
    with open(tmp_path / "log.txt", "w") as log:
        pipeline.run_parallel(pipeline.tuner_search_jobs(root, QUICK2), 2, log, what="search(es)")
    for s in searches(QUICK2):
        manifest = json.loads((s.search_dir(root) / "search.json").read_text())
        settings = manifest["settings"]
        assert manifest["status"] == "completed" and manifest["evaluations_failed"] == 0
        assert (settings["method"], settings["schedule"], settings["fitness"]) == (
            s.method, s.schedule, s.fitness)
        with open(s.search_dir(root) / "wolves.csv", newline="") as fh:
            rows = list(csv.DictReader(fh))
        column = "eval_return" if s.fitness == "eval" else "train_return"
        assert rows and all(r["fitness"] == r[column] for r in rows if r["status"] == "ok")
    # tuners.md's second part: the distinct wolves behind the Spearman line, counted here
    from reproduce.report.plotting import pyplot
    from reproduce.studies.tuners import report as tuners
    from reproduce.studies.tuners.fitness_proxy import spearman

    distinct = {}
    for s in searches(QUICK2):
        with open(s.search_dir(root) / "wolves.csv", newline="") as fh:
            for r in csv.DictReader(fh):
                names = list(json.loads((s.search_dir(root) / "search.json").read_text())["settings"]["space"])
                key = (r["seed"], *(r[n] for n in names))
                if r["status"] == "ok":
                    distinct.setdefault(key, (float(r["train_return"]), float(r["eval_return"])))
    x, y = (np.array([v[i] for v in distinct.values()]) for i in (0, 1))
    md = tuners.tuners_markdown(root, QUICK, round2=QUICK2)
    assert "# Second round: GWO on the budget schedule" in md
    assert f"over the {len(distinct)} distinct finished wolves that record both" in md
    assert f"): {spearman(x, y):.2f} (`figures/fitness_proxy.png`)" in md
    assert "- `tuners/random-eval-s0`'s `train_return` against `tuners/random-s0`'s fitness: " \
           "no wolf in common yet" in md  # no first-round search in this tree
    path = tuners.fitness_proxy_figure(root, tmp_path, pyplot(), {"MountainCarContinuous-v0": "MC"}, QUICK2)
    assert path == tmp_path / "fitness_proxy.png" and path.stat().st_size > 10_000


def test_spearman_same_draws_and_gwo_last_a_by_hand():
    """Spearman of a hand-ranked sample (one swapped pair of 4: 1 - 6 x 2 / (4 x 15) = 0.8);
    two searches compared wolf by wolf; GWO's last a under either schedule."""
    from pathlib import Path

    from reproduce.results.tree import SearchLog
    from reproduce.studies.tuners.fitness_proxy import same_draws, spearman
    from reproduce.studies.tuners.report import last_move_a

    assert spearman(np.array([1.0, 2, 3, 4]), np.array([1.0, 3, 2, 4])) == pytest.approx(0.8)
    assert np.isnan(spearman(np.array([1.0, 2]), np.array([2.0, 1])))

    def log(rows, settings, columns):
        return SearchLog("E", "x", Path("."), {"settings": settings},
                         np.array([int(r["iteration"]) for r in rows]),
                         np.array([float(r.get("fitness", "nan")) for r in rows]), rows, columns)

    ev = log([{"iteration": "0", "wolf": str(w), "status": "ok", "train_return": str(v),
               "env_steps": "100"} for w, v in enumerate([1.5, -2.0, 3.0, 4.00001])], {}, ("train_return",))
    tr = log([{"iteration": "0", "wolf": str(w), "status": "ok", "fitness": str(v), "env_steps": s}
              for w, (v, s) in enumerate([(1.5, "100"), (-2.5, "90"), (7.0, "100"), (4.0, "100")])
              if w != 2], {}, ("fitness",))
    check = same_draws(ev, tr)
    assert (check.compared, check.identical, check.close, check.same_steps) == (3, 1, 1, 2)
    assert check.max_relative == pytest.approx(0.2)  # |-2 - -2.5| / 2.5; 4.00001 is within 1e-4
    assert check.text() == ("identical for 1 of 3 wolves in common, and 1 more agree within float32 "
                            "rounding (1e-04 relative); 2 of 3 trained the same env steps; the "
                            "largest difference is 2.0e-01 relative")
    rows = [{"iteration": str(t), "wolf": "0", "env_steps": "100", "status": "ok"} for t in range(4)]
    assert last_move_a(log(rows, {"method": "gwo", "iterations": 13}, ())) == (3, pytest.approx(2 - 2 * 2 / 13))
    budget = {"method": "gwo", "schedule": "budget", "budget_env_steps": 1000}
    assert last_move_a(log(rows, budget, ())) == (3, pytest.approx(2 * (1 - 200 / 1000)))
    assert last_move_a(log(rows[:1], budget, ())) is None  # no pack moved yet


def _search(tmp_path, rows, budget, evals=None):
    """A fake completed search of 2 wolves per iteration with the given (env steps, fitness,
    status) rows in generation order, and an eval_return column when `evals` gives one per
    row ("" for a wolf not evaluated)."""
    from optimizer.space import SearchSpace
    from reproduce.search.wolf import base_config

    space = SearchSpace.load()
    s = TunerSearch("MountainCarContinuous-v0", "tpe", 0)
    out = s.search_dir(tmp_path)
    out.mkdir(parents=True)
    base = base_config(s.env_id)[0]
    settings = {"space": space.to_dict(), "max_episodes": None, "max_time_steps": None}
    (out / "search.json").write_text(json.dumps({"status": "completed", "settings": settings,
                                                 "base_config": {"values": base}}))
    hp = space.decode_population([[0.5] * space.dims])[0]
    with open(out / "wolves.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["iteration", "wolf", *space.names, "fitness", "status", "env_steps"]
                   + (["eval_return"] if evals is not None else []))
        for k, (steps, fitness, status) in enumerate(rows):
            w.writerow([k // 2, k % 2, *(fmt_value(hp[n]) for n in space.names), fitness, status, steps]
                       + ([evals[k]] if evals is not None else []))
    return s, replace(QUICK, budget_env_steps=budget)


def test_the_held_out_config_is_the_best_wolf_within_the_budget_not_past_it(tmp_path):
    # generation order: 100 steps each; a budget of 300 reads the first 3 evaluations only:
    # the pruned 9.0 never counts, the 7.0 of the 4th (past the budget) is not read
    s, plan = _search(tmp_path, [(100, 1.0, "ok"), (100, 9.0, "pruned"), (100, 3.0, "ok"),
                                 (100, 7.0, "ok")], budget=300)
    cfg = tomllib.loads(tuner_commands.best_at_budget(s, plan, tmp_path).read_text())
    header = (s.search_dir(tmp_path) / BEST_AT_BUDGET).read_text().splitlines()[0]
    assert "iteration 1, wolf 0, fitness 3.0" in header
    assert cfg["episodes"] >= 100 and cfg["noise_type"] == "ou"
    wider = replace(plan, budget_env_steps=400)
    tuner_commands.best_at_budget(s, wider, tmp_path)
    assert "iteration 1, wolf 1, fitness 7.0" in (s.search_dir(tmp_path) / BEST_AT_BUDGET).read_text()
    nothing = replace(plan, budget_env_steps=50)
    with pytest.raises(ConfigError, match="holds no finished wolf within 50 env steps"):
        tuner_commands.best_at_budget(s, nothing, tmp_path)


def test_a_tiny_benchmark_end_to_end(tmp_path):
    """2DRobot's three tiny searches (gym engine, 3 wolves of at most 2 x 40 steps, budget
    300 env steps) through the pipeline: each completed at its budget, with the scaled
    observation in every wolf's config, then its best config retrained on held-out seed 100
    with that option, for the evaluate stage to find; one of them (GWO's) is evaluated with
    the protocol here (the protocol's 30 x 500 steps cost as much as the rest of a run),
    and the stage then finds only the other two."""
    from reproduce import pipeline

    plan = replace(QUICK, envs=("RobotArm-v0",))
    log = open(tmp_path / "log.txt", "w")
    root = tmp_path / "results"
    labels = [f"evaluate RobotArm-v0/tuners/{m}-s0/seed100" for m in ("gwo", "random", "tpe")]
    try:
        pipeline.run_parallel(pipeline.tuner_search_jobs(root, plan), 2, log, what="search(es)")
        pipeline.run_parallel(pipeline.tuner_run_jobs(root, plan, log), 2, log)
        jobs = pipeline.eval_jobs(root)
        assert [label for _, label, _ in jobs] == labels
        pipeline.run_evaluations(jobs[:1], 1, log)
    finally:
        log.close()
    assert [label for _, label, _ in pipeline.eval_jobs(root)] == labels[1:]
    for s in searches(plan):
        manifest = json.loads((s.search_dir(root) / "search.json").read_text())
        assert manifest["status"] == "completed" and manifest["settings"]["method"] == s.method
        assert manifest["settings"]["budget_env_steps"] == 300
        assert manifest["budget_env_steps"]["reached"] is True
        assert manifest["env_steps_done"] >= 300 and manifest["evaluations_failed"] == 0
        assert manifest["base_config"]["values"]["env_options"]["scale_obs"] is True
        run = s.runs_dir(root) / "seed100"
        run_json = json.loads((run / "run.json").read_text())
        assert run_json["status"] == "completed" and run_json["seed"] == 100
        assert tomllib.loads((run / "config.toml").read_text())["env_options"]["scale_obs"] is True
        if s.method == "gwo":
            assert json.loads((run / "eval.json").read_text())["is_protocol"]
            with open(run / "eval.csv", newline="") as fh:
                assert len(list(csv.DictReader(fh))) == 30  # the protocol's episodes
    assert pipeline.tuner_search_jobs(root, plan) == []        # all completed: nothing to redo
    assert pipeline.tuner_run_jobs(root, plan, sys.stderr) == []
    # the artefacts read each search at exactly the budget: recomputed here from wolves.csv
    from reproduce.studies.tuners.report import tuners_markdown

    md = tuners_markdown(root, plan)
    for s in searches(plan):
        with open(s.search_dir(root) / "wolves.csv", newline="") as fh:
            rows = sorted(csv.DictReader(fh), key=lambda r: (int(r["iteration"]), int(r["wolf"])))
        spent, best, where = 0, float("-inf"), None
        for r in rows:
            spent += int(r["env_steps"])
            if spent > plan.budget_env_steps:
                break
            if r["status"] == "ok" and float(r["fitness"]) > best:
                best, where = float(r["fitness"]), f"{r['iteration']}:{r['wolf']}"
        line = next(ln for ln in md.splitlines() if ln.startswith(f"| `{s.key}` |"))
        assert f"| {best:.2f} | {where} |" in line, line
        header = (s.search_dir(root) / BEST_AT_BUDGET).read_text().splitlines()[0]
        assert f"iteration {where.replace(':', ', wolf ')}," in header


def test_the_artefacts_read_each_search_at_exactly_the_budget(tmp_path):
    from reproduce.studies.tuners import report as tuners
    from reproduce.studies.tuners import results as tuner_results

    # generation order, 100 env steps each: 1.0, a pruned 60.0 (never a best), 55.0, 70.0
    s, plan = _search(tmp_path, [(100, 1.0, "ok"), (100, 60.0, "pruned"), (100, 55.0, "ok"),
                                 (100, 70.0, "ok")], budget=300)
    plan = replace(plan, envs=(s.env_id,), methods=("tpe",))
    (r,) = tuner_results.load_round(tmp_path, plan)[(s.env_id, "tpe")]
    assert r.completed and r.held_out is None
    assert r.best_at(300) == (55.0, 3) and r.best_at(400) == (70.0, 4) and r.best_at(50)[1] == 0
    assert r.pruned_within(300) == 1 and r.pruned_within(100) == 0
    assert tuner_results.THRESHOLDS[s.env_id] == 50.0
    assert r.steps_to(50.0, 300) == 300.0     # the 55.0, after 300 env steps; not the pruned 60.0
    assert r.steps_to(50.0, 250) is None and r.steps_to(80.0, 400) is None
    md = tuners.tuners_markdown(tmp_path, plan)
    row = next(ln for ln in md.splitlines() if ln.startswith("| TPE"))
    assert "| completed | 55.00 | **not evaluated** (0 of 1 runs) |" in row and "| 3 (1) | 0.0 M |" in row
    assert "| `tuners/tpe-s0` | completed | 400 | 55.00 | 1:0 | not trained |" in md
    assert "no verdict yet" in md
    assert r.state(500) == "completed below the budget: 400 env steps (its --iterations ran out)"
    manifest = s.search_dir(tmp_path) / "search.json"
    manifest.write_text(manifest.read_text().replace('"completed"', '"running"'))
    assert "running: 400 of 300 env steps" in tuners.tuners_markdown(tmp_path, plan)
    manifest.write_text(manifest.read_text().replace('"running"', '"interrupted"'))
    assert "interrupted: 400 of 300 env steps" in tuners.tuners_markdown(tmp_path, plan)


class _HeldOut:
    """A stand-in for an EvalSet of protocol evaluations: per-seed mean returns and solves."""

    def __init__(self, scores, solved=()):
        self._scores, self._solved = list(scores), list(solved)
        self.evals = [object()] * len(self._scores)
        self.runs = SimpleNamespace(seeds=list(range(len(self._scores))))  # solved holds positions
        self.complete = True

    def scores(self):
        return np.array(self._scores, dtype=float)

    def solved_seeds(self):
        return self._solved


def test_verdict_lines_rank_the_search_seeds_configs_exactly():
    """GWO's 3 configs (mean held-out returns 90, 80, 10) against random's (20, 30, 40): GWO
    ahead in 6 of 9 pairs, P(U >= 6) = 7/20 = 0.35, and random ahead in 3 of 9, P(U >= 3) =
    16/20 = 0.80 (U's null counts for 3 against 3 are 1 1 2 3 3 3 3 2 1 1); TPE with a search
    missing: no verdict."""
    from reproduce.results.tree import published
    from reproduce.studies.tuners import results as tuner_results

    env = "MountainCarContinuous-v0"
    plan = replace(FULL, envs=(env,))

    def results(method, per_search):
        return [tuner_results.TunerResult(TunerSearch(env, method, k), None,
                                   None if h is None else _HeldOut(h, [1] if h else []))
                for k, h in enumerate(per_search)]

    bench = {(env, "gwo"): results("gwo", [[90, 90], [70, 90], [10, 10]]),
             (env, "random"): results("random", [[20, 20], [30, 30], [40, 40]]),
             (env, "tpe"): results("tpe", [[50, 50], None, [50, 50]])}
    assert tuner_results.config_means(bench[(env, "gwo")]) == [90.0, 80.0, 10.0]
    c = tuner_results.comparison(bench, env, "gwo", "random")
    # run level: 4 of 6 GWO runs beat all 6 random runs, 2 lose to all: P = 24 / 36
    assert c["missing"] == [] and c["poi"][0] == pytest.approx(24 / 36)
    assert c["solves"] == ((3, 6), (3, 6)) and c["iqm"] == (65.0, 30.0)
    assert c["means"] == ([90.0, 80.0, 10.0], [20.0, 30.0, 40.0])
    assert c["rank"] == (6.0, 9, pytest.approx(7 / 20)) and c["rank_other"] == (3.0, 9, pytest.approx(16 / 20))
    assert tuner_results.comparison(bench, env, "gwo", "tpe") == {"missing": ["tpe-s1: no held-out runs"]}
    # the verdict lines carry those numbers (their wording: the golden snapshot of tuners.md)
    gwo_random, gwo_tpe = tuner_results.poi_lines(bench, published(), plan)
    assert all(s in gwo_random for s in ("0.67 [", "3 of 6 vs 3 of 6", "6 of 9 pairs", "p = 0.35", "p = 0.80"))
    assert "tpe-s1" in gwo_tpe and "no verdict yet" in gwo_tpe
    # the same comparison as compare.md's (and README's) summary rows
    (env_name, what, verdict, poi, a, b, budget), tpe_row = tuner_results.summary_rows(bench, published(), plan)
    assert (env_name, what) == ("MountainCarContinuous", "tuners: GWO over random search")
    assert verdict.endswith(" (search seeds: 6 of 9 pairs, p = 0.35; the other way 0.80)") and poi.startswith("0.67 [")
    assert a.startswith("3 of 6 [") and b.startswith("3 of 6 [") and budget == "search: 20,000,000 each"
    assert tpe_row[2] == "not evaluated (5 of 6 searches retested)" and tpe_row[3:6] == ["n/a"] * 3


def test_learners_count_finished_wolves_within_the_budget_and_their_span(tmp_path):
    """reproduce.studies.tuners.results by hand: 5 evaluations of 100 env steps, read at 400:
    the fifth is past N, the pruned one is counted apart, the failed one left out."""
    from reproduce.results.tree import load_search
    from reproduce.studies.tuners.results import finished_within

    s, _ = _search(tmp_path, [(100, 200.0, "ok"), (100, 900.0, "pruned"), (100, -5.0, "ok"),
                              (100, float("nan"), "failed: NaN"), (100, 300.0, "ok")], budget=400)
    log = load_search(tmp_path, s.env_id, s.key)
    got = finished_within(log, 400)
    assert (got.n, got.pruned, got.fitness.tolist()) == (2, 1, [200.0, -5.0])
    assert (got.above(0.0), got.above(150.0), got.above(250.0)) == (1, 1, 0)
    lo, hi = got.ranges(150.0)
    assert np.array_equal(lo, hi) and np.array_equal(lo, log.dim_values([0])[0])
    assert got.ranges(250.0) is None
    assert finished_within(log, None).n == 3
    assert got.eval_above(150.0) is None  # this search records no evaluation return


def test_learners_count_evaluation_returns_of_the_finished_wolves_within_the_budget(tmp_path):
    """The same rows with an eval_return column: only the finished wolves within N count
    (the pruned wolf's 400 and the one past N's 300 do not), and one not evaluated ("") is
    no learner: 1 of the 2 finished wolves evaluates above 150, where neither trains above
    250."""
    from reproduce.results.tree import load_search
    from reproduce.studies.tuners.results import finished_within

    s, _ = _search(tmp_path, [(100, 200.0, "ok"), (100, 900.0, "pruned"), (100, -5.0, "ok"),
                              (100, float("nan"), "failed: NaN"), (100, 300.0, "ok")], budget=400,
                   evals=[100.0, 400.0, 360.5, "", 300.0])
    got = finished_within(load_search(tmp_path, s.env_id, s.key), 400)
    assert got.eval_return.tolist() == [100.0, 360.5]
    assert (got.eval_above(150.0), got.eval_above(50.0), got.above(250.0)) == (1, 2, 0)
    s2, _ = _search(tmp_path / "b", [(100, 1.0, "ok")], budget=400, evals=[""])
    assert finished_within(load_search(tmp_path / "b", s2.env_id, s2.key), 400).eval_above(0.0) == 0


def test_a_tiny_paper_obs_round_end_to_end(tmp_path):
    """QUICK_PAPER_OBS through the pipeline: a small GWO search stands for the stored arm;
    random search and TPE run on the paper's observation; the held-out stage writes all
    three best configs at N without the scaled observation, and retrains the stored arm's
    (beside its runs) on held-out seed 100 here, for the evaluate stage to find (the other
    two train as the test above trains its three); the stored search is left as it was;
    tuners.md's part counts each arm's wolves above 0 as recomputed here from wolves.csv."""
    import subprocess

    from reproduce import pipeline
    from reproduce.results.stats import wilson_interval
    from reproduce.results.tree import published
    from reproduce.studies.tuners.report import paper_obs_markdown
    from reproduce.studies.tuners.results import load_round

    root = tmp_path / "results"
    plan = QUICK_PAPER_OBS
    gwo = next(s for s in searches(plan) if s.method == "gwo")
    subprocess.run([sys.executable, "-m", "reproduce", "search", "--env", "RobotArm-v0", "--method",
                    "gwo", "--wolves", "3", "--iterations", "2", "--max-episodes", "2",
                    "--max-time-steps", "40", "--engine", "gym", "--out", str(gwo.search_dir(root)),
                    "--quiet"], check=True, capture_output=True)
    before = sorted(p.name for p in gwo.search_dir(root).iterdir())
    with open(tmp_path / "log.txt", "w") as log:
        jobs = pipeline.tuner_search_jobs(root, plan)
        assert len(jobs) == 2
        pipeline.run_parallel(jobs, 2, log, what="search(es)")
        runs = pipeline.tuner_run_jobs(root, plan, log)
        assert [label for _, label, _ in runs] == [
            f"train RobotArm-v0 {k} seed 100" for k in ("gwo-small", "paper-obs/random-s0", "paper-obs/tpe-s0",
                                                         "paper-obs/random-by-eval-s0", "paper-obs/tpe-by-eval-s0")]
        # the last two: random search's and TPE's best wolves by eval_return, runs of their own
        assert [out.parent.name for _, _, out in runs[3:]] == ["random-by-eval-s0", "tpe-by-eval-s0"]
        pipeline.run_parallel(runs[:1], 1, log)
    assert sorted(p.name for p in gwo.search_dir(root).iterdir()) == before
    # the evaluate stage finds the held-out run under paper-obs/ (as the test above does under tuners/)
    assert [label for _, label, _ in pipeline.eval_jobs(root)] == ["evaluate RobotArm-v0/paper-obs/gwo-s0/seed100"]
    run = gwo.runs_dir(root) / "seed100"
    assert json.loads((run / "run.json").read_text())["status"] == "completed"
    assert tomllib.loads((run / "config.toml").read_text())["env_options"].get("scale_obs") is not True
    counts = {}
    for s, (cmd, _, out) in zip(searches(plan), runs):
        if not s.stored:
            manifest = json.loads((s.search_dir(root) / "search.json").read_text())
            assert manifest["status"] == "completed" and manifest["settings"]["sets"] == []
        assert out == s.runs_dir(root) / "seed100" and _flag(cmd, "--seed") == ["100"]
        assert _flag(cmd, "--config") == [str(s.best_config_path(root))]
        assert tomllib.loads(s.best_config_path(root).read_text())["env_options"].get("scale_obs") is not True
        with open(s.search_dir(root) / "wolves.csv", newline="") as fh:
            rows = sorted(csv.DictReader(fh), key=lambda r: (int(r["iteration"]), int(r["wolf"])))
        spent, ok = 0, []
        for r in rows:
            spent += int(r["env_steps"])
            if spent > plan.budget_env_steps:
                break
            if r["status"] == "ok":
                ok.append(float(r["fitness"]))
        counts[s.method] = (sum(f > 0 for f in ok), len(ok))
    md = "\n".join(paper_obs_markdown(load_round(root, plan), published(), plan))
    for method, name in (("gwo", "GWO"), ("random", "random search"), ("tpe", "TPE (median pruning)")):
        k, n = counts[method]
        line = next(ln for ln in md.splitlines() if ln.startswith(f"| {name} | {n} ("))
        low, high = wilson_interval(k, n)  # to one decimal: 7 of 955 must not read [0%, 2%]
        assert f"| {k} of {n} [{100 * low:.1f}%, {100 * high:.1f}%] |" in line, line
    # each arm's best config at N, as its held-out runs train it (best-at-budget.toml; the
    # table shows the searched values, which the caps leave alone for these dimensions)
    best = {s.method: tomllib.loads(s.best_config_path(root).read_text()) for s in searches(plan)}
    lines = md.splitlines()
    header = next(ln for ln in lines if ln.startswith("| hyperparameter | GWO (fitness "))
    assert header.count("held-out runs not evaluated") == 3, header  # no evaluate stage here
    methods = ("gwo", "random", "tpe")
    for dim, value in (("batch_size", lambda c: c["batch_size"]), ("actor_layers[0]", lambda c: c["actor_layers"][0]),
                       ("critic_layers[1]", lambda c: c["critic_layers"][1])):
        want = f"| {dim} | " + " | ".join(str(value(best[m])) for m in methods) + " |"
        assert want in lines, (want, [ln for ln in lines if ln.startswith(f"| {dim} |")])
    assert "## Verdicts (the paper's own 2DRobot)" in md and "pairs" not in md  # one seed: no rank test


_SOLVES, _FAILS = [93, 92, 94, 93, 91], [0, -0.1, 0, -0.2, 0]  # held-out returns of 5 seeds


def _bench(env, **per_kind):
    """A round as tuner_results.load_round gives it, without files: kind (with _ for
    -) -> each search seed's held-out returns (None: no held-out runs); a seed solves above 50."""
    from reproduce.studies.tuners.results import TunerResult

    found = {}
    for kind, per_search in per_kind.items():
        stored = [s for plan in (FULL, ROUND2, PAPER_OBS) for s in searches(plan)
                  if s.env_id == env and s.kind == kind.replace("_", "-")
                  and (plan is PAPER_OBS) == (len(per_search) == 1)]
        found[(env, stored[0].kind)] = [
            TunerResult(s, None, None if h is None else _HeldOut(h, [k for k, v in enumerate(h) if v > 50]))
            for s, h in zip(stored, per_search, strict=True)]
    return found


def test_the_summary_shows_each_envs_latest_round_once_its_held_out_runs_are_all_evaluated(monkeypatch):
    """compare.md's (and README's) tuner rows: the first round's two per env, until a later
    round's headline comparisons all have evaluated held-out runs: then the second round's
    three eval-fitness comparisons on MountainCar, and the paper-obs round's two on 2DRobot, whose one
    search seed has no search-seed test."""
    from reproduce.results.tree import published
    from reproduce.studies.tuners import summary

    car, arm = "MountainCarContinuous-v0", "RobotArm-v0"
    good, bad = [_SOLVES] * 3, [_FAILS] * 3
    first = {**_bench(car, gwo=bad, random=good, tpe=bad), **_bench(arm, gwo=good, random=good, tpe=good)}
    second = _bench(car, gwo_budget=good, gwo_budget_eval=[_SOLVES, None, _SOLVES], random_eval=good,
                    tpe_eval=bad)
    third = {}
    plans = {id(FULL): lambda: first, id(ROUND2): lambda: second, id(PAPER_OBS): lambda: third,
             id(PAPER_OBS_20M): dict, id(MC_X3): dict}
    monkeypatch.setattr(summary, "load_round", lambda results, plan, **_: plans[id(plan)]())
    rows, rounds = summary.tuner_summary_rows(published(), summary.Rounds.load("results"))
    assert [r[1] for r in rows] == ["tuners: GWO over random search", "tuners: GWO over TPE (median pruning)",
                                    "tuners: GWO over random search, scaled observation",
                                    "tuners: GWO over TPE (median pruning), scaled observation"]
    assert all(text.startswith("the first round (20 M env steps") for text in rounds.values())
    second.update(_bench(car, gwo_budget_eval=good))
    third.update(_bench(arm, gwo=[_SOLVES * 4], random=[_FAILS * 4], tpe=[_SOLVES * 4]))
    rows, rounds = summary.tuner_summary_rows(published(), summary.Rounds.load("results"))
    assert [r[1] for r in rows] == [
        "tuners: GWO (budget schedule, eval fitness) over random search (eval fitness)",
        "tuners: GWO (budget schedule, eval fitness) over TPE (median pruning, eval fitness)",
        "tuners: TPE (median pruning, eval fitness) over random search (eval fitness)",
        "tuners: GWO over random search, paper's observation",
        "tuners: GWO over TPE (median pruning), paper's observation"]
    assert [r[2].split(" (")[0] for r in rows] == ["unclear", "yes", "no", "yes", "unclear"]
    assert rows[1][2] == "yes (search seeds: 9 of 9 pairs, p = 0.05; the other way 1.00)"
    assert rows[3][2:6] == ["yes (one config each)", "1.00 [1.00, 1.00]", rows[3][4], rows[3][5]]
    assert rows[3][4].startswith("20 of 20 [") and rows[3][5].startswith("0 of 20 [")
    assert rounds[car].startswith("the second round (20 M env steps per search, search seeds 0, 1, 2, "
                                  "tuned for evaluation return)")
    assert rounds[arm] == ("the round on the paper's observation (160 M env steps per search, "
                           "one search seed, 20 held-out seeds)")


def test_recommend_names_the_one_unbeaten_method_and_which_fitness_won():
    """The verdicts behind the recommendation, as data: with random search solving every
    held-out seed under either fitness and every other kind failing, random search's two
    kinds are the unbeaten ones (each beats the four failing kinds, neither beats the
    other), it is the one method, under either fitness, and no method's fitnesses differ;
    two learning configs of 3 beat nothing (the search-seed test needs all 3 above); a kind
    without held-out runs leaves it unknown, with how many searches are retested."""
    from reproduce.studies.tuners.verdicts import KINDS, recommend

    env = "MountainCarContinuous-v0"
    good, bad, mixed = [_SOLVES] * 3, [_FAILS] * 3, [_SOLVES, _SOLVES, _FAILS]
    r = recommend(_bench(env, gwo_budget_eval=bad, random_eval=good, tpe_eval=bad, gwo_budget=bad,
                         random=good, tpe=bad), env)
    assert r.known and r.unbeaten == ["random-eval", "random"]
    assert r.beaten == {"gwo-budget-eval", "gwo-budget", "tpe-eval", "tpe"}
    assert (r.method, r.fitness) == ("random search", "either")
    assert r.fitness_won == {"GWO (budget)": None, "random search": None, "TPE": None}
    assert {k: r.solves[k] for k in KINDS} == {"gwo-budget-eval": (0, 15), "gwo-budget": (0, 15),
                                               "random-eval": (15, 15), "random": (15, 15),
                                               "tpe-eval": (0, 15), "tpe": (0, 15)}
    r = recommend(_bench(env, gwo_budget_eval=good, random_eval=bad, tpe_eval=bad, gwo_budget=bad,
                         random=bad, tpe=bad), env)
    assert (r.method, r.fitness) == ("GWO (budget)", "eval") and r.fitness_won["GWO (budget)"] == "eval"
    r = recommend(_bench(env, gwo_budget_eval=mixed, random_eval=mixed, tpe_eval=bad, gwo_budget=bad,
                         random=good, tpe=bad), env)
    assert r.method is None and r.unbeaten == ["gwo-budget-eval", "random-eval", "random"]
    r = recommend(_bench(env, gwo_budget_eval=[_SOLVES, None, _SOLVES], random_eval=good, tpe_eval=bad,
                         gwo_budget=bad, random=good, tpe=bad), env)
    assert not r.known and r.retested == (17, 18) and r.method is None


def test_the_recommendation_names_a_tuner_only_when_it_alone_is_unbeaten():
    """README's sentence on how to tune, from the held-out runs of the six kinds (three
    methods under either fitness): one kind beats another only when both tests agree
    (P(improvement)'s CI above 0.5, and all 3 of its configs above all 3 of the other's); a
    method is named, with its flags, only when the unbeaten kinds are all of that method, and
    `--fitness eval` only when its training-fitness kind was beaten; a missing held-out run
    leaves the sentence "not known yet"."""
    from reproduce.results.tree import published
    from reproduce.studies.tuners.verdicts import recommendation

    env = "MountainCarContinuous-v0"

    def said(**per_kind):
        return recommendation(_bench(env, **per_kind), published())

    good, bad, mixed = [_SOLVES] * 3, [_FAILS] * 3, [_SOLVES, _SOLVES, _FAILS]
    head = ("**How to tune DDPG with this code:** on MountainCarContinuous at 20 M env steps of "
            "search, by P(improvement) and the search-seed test, ")
    # random search is unbeaten under both fitnesses and beats every other kind
    assert said(gwo_budget_eval=bad, random_eval=good, tpe_eval=bad, gwo_budget=bad, random=good,
                tpe=bad) == (
        head + "tune with random search and either fitness (`reproduce search --method random`); "
        "neither fitness beat the other for any method (held-out solves of 15, eval vs train "
        "fitness: GWO (budget) 0 vs 0, random search 15 vs 15, TPE 0 vs 0).")
    # only random search under the training's fitness is unbeaten: no --fitness eval
    assert said(gwo_budget_eval=bad, random_eval=bad, tpe_eval=bad, gwo_budget=bad, random=good,
                tpe=bad).startswith(
        head + "tune with random search and the training's fitness (`reproduce search --method "
        "random`); train beat eval for random search, neither won for GWO (budget) and TPE (")
    # only GWO (budget) under the eval fitness: both of its flags
    assert said(gwo_budget_eval=good, random_eval=bad, tpe_eval=bad, gwo_budget=bad, random=bad,
                tpe=bad).startswith(
        head + "tune with GWO (budget) and the eval fitness (`reproduce search --method gwo "
        "--schedule budget --fitness eval`); eval fitness beat train fitness for GWO (budget), "
        "neither won for random search and TPE (")
    # two configs of 3 learn: P(improvement) is clear of 0.5 against a kind whose configs all
    # fail, but the configs do not all rank above theirs, so it beats none, and none beats it
    line, = poi_lines_of(env, mixed, bad)
    assert "return: yes; P(improvement) 0.83 [0.67, " in line and "exact one-sided p = 0.20" in line
    assert said(gwo_budget_eval=mixed, random_eval=mixed, tpe_eval=bad, gwo_budget=bad, random=good,
                tpe=bad) == (
        head + "no tuner stood out: unbeaten were GWO (budget, eval), random search (eval) and "
        "random search (train); neither fitness beat the other for any method (held-out solves "
        "of 15, eval vs train fitness: GWO (budget) 10 vs 0, random search 10 vs 15, TPE 0 vs 0).")
    assert said(gwo_budget_eval=good, random_eval=good, tpe_eval=good, gwo_budget=good, random=good,
                tpe=good).startswith(head + "no tuner or fitness beat another; neither fitness beat "
                                     "the other for any method (")
    # one search without its held-out runs: no recommendation, and how far the retests are
    assert said(gwo_budget_eval=[_SOLVES, None, _SOLVES], random_eval=good, tpe_eval=bad,
                gwo_budget=bad, random=good, tpe=good) == (
        "**How to tune DDPG with this code:** not known yet on MountainCarContinuous: its verdicts need "
        "every search's evaluated held-out runs (17 of the 18 configs it compares retested).")


def poi_lines_of(env, mine, theirs):
    """The second round's first verdict line (GWO (budget, eval) against random search (eval))
    for the given held-out returns per search seed."""
    from reproduce.results.tree import published
    from reproduce.studies.tuners.results import poi_lines

    plan = replace(ROUND2, comparisons=ROUND2.comparisons[:1])
    return poi_lines(_bench(env, gwo_budget_eval=mine, random_eval=theirs), published(), plan)


def _search_log(fitness, env_steps_each, status="completed"):
    """A stored search as results.load_search reads it, without files: one wolf per
    fitness, in (iteration, wolf) order, 20 a batch, each `env_steps_each` env steps."""
    from pathlib import Path

    from reproduce.results.tree import SearchLog

    rows = [{"iteration": str(i // 20), "wolf": str(i % 20), "fitness": repr(float(f)),
             "env_steps": str(env_steps_each), "status": "ok"} for i, f in enumerate(fitness)]
    return SearchLog("RobotArm-v0", "fake", Path("fake"), {"status": status},
                     np.array([i // 20 for i in range(len(rows))]), np.array(fitness, dtype=float),
                     rows, ("iteration", "wolf", "fitness", "env_steps", "status"))


def test_the_paper_claim_says_yes_only_when_gwo_alone_finds_learners_and_its_config_wins():
    """The paper-obs paragraph: learners are wolves above fitness 150 among those that fit in N
    = 160 M env steps (40 wolves of 4 M here: a 41st learner does not count); random search's
    count has its Wilson interval (0 of 40: the upper bound is z^2 / (40 + z^2) = 8.8%); the
    answer follows the learners and GWO's held-out P(improvement) over each other arm; the
    earlier rounds' clause counts GWO's comparisons against other methods by both tests; a search
    not completed or a config not retested leaves it "not known yet"."""
    from reproduce.results.tree import published
    from reproduce.studies.tuners.verdicts import paper_claim

    arm, car = "RobotArm-v0", "MountainCarContinuous-v0"
    good, bad = [_SOLVES * 4], [_FAILS * 4]

    def said(gwo, random, tpe, learners=(3, 0, 0), random_status="completed"):
        bench = _bench(arm, gwo=gwo, random=random, tpe=tpe)
        for (kind, k), status in zip(zip(("gwo", "random", "tpe"), learners),
                                     ("completed", random_status, "completed")):
            bench[(arm, kind)][0].log = _search_log([200.0] * k + [-50.0] * (40 - k) + [300.0], 4_000_000, status)
        first = {**_bench(car, gwo=[_FAILS] * 3, random=[_SOLVES] * 3, tpe=[_FAILS] * 3),
                 **_bench(arm, gwo=[_SOLVES] * 3, random=[_SOLVES] * 3, tpe=[_SOLVES] * 3)}
        return paper_claim(bench, published(), PAPER_OBS, [(FULL, first)])

    text = said(good, bad, bad)
    assert text == (
        "**Is GWO why DDPG learns the paper's own 2DRobot?** Yes: within 160 M env steps, random "
        "search found 0 of 40 wolves above fitness 150 [0.0%, 8.8%], TPE 0 of 40, GWO 3 of 40; "
        "their best configs solve 0, 0 and 20 of 20 held-out seeds; GWO's beats both "
        "(P(improvement) 1.00 and 1.00). Tuner study (MountainCarContinuous, scaled 2DRobot; "
        "20 M env steps): GWO beat random search or TPE in 0 of 4 comparisons, lost 1.")
    assert len(text.split()) <= 80  # README's bullet limit
    assert said(good, good, bad).startswith(
        "**Is GWO why DDPG learns the paper's own 2DRobot?** In part: within 160 M env steps, random "
        "search found 0 of 40 wolves")
    assert "20, 0 and 20 of 20 held-out seeds; GWO's beats only TPE's (P(improvement) 0.50 and 1.00)" in said(
        good, good, bad)
    assert said(good, good, bad, learners=(3, 2, 0)).startswith(
        "**Is GWO why DDPG learns the paper's own 2DRobot?** No, searching at all is: within 160 M "
        "env steps, random search found 2 of 40 wolves above fitness 150 [")
    assert said(good, bad, bad, learners=(3, 0, 5)).split(":")[0].endswith("2DRobot?** In part")
    assert said(bad, good, good, learners=(3, 2, 5)).split(": ")[0].endswith("No, searching at all is")
    longest = said(bad, good, good, learners=(3, 2, 5))
    assert "; GWO's beats neither (P(improvement) 0.00 and 0.00)" in longest and len(longest.split()) <= 80
    assert said(good, bad, [None], random_status="interrupted") == (
        "**Is GWO why DDPG learns the paper's own 2DRobot?** Not known yet: 1 of 2 searches "
        "completed, 2 of 3 best configs retested on held-out seeds.")


def test_the_paper_obs_figure_shows_every_held_out_seed_filled_where_it_solves():
    """tuners_paper_obs.png's right panel: a point per held-out seed of each retested arm, at
    its mean evaluation return, filled where the seed solves (above 50 here) and hollow where
    it does not; an arm whose held-out runs are not evaluated is named in the legend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from reproduce.studies.tuners.report import draw_held_out, held_out_points

    arm = "RobotArm-v0"
    bench = _bench(arm, gwo=[[400, -100, 300]], random=[[-450, 60, 20]], tpe=[None])
    points = held_out_points(bench, arm, PAPER_OBS)
    assert list(points) == ["gwo", "random"]
    seeds, scores, solves = points["random"]
    assert seeds.tolist() == [0, 1, 2] and scores.tolist() == [-450, 60, 20] and solves.tolist() == [False, True, False]
    fig, ax = plt.subplots()
    draw_held_out(ax, bench, arm, PAPER_OBS)
    drawn = [c for c in ax.collections if len(c.get_offsets())]
    assert [c.get_offsets()[:, 1].tolist() for c in drawn] == [[400, -100, 300], [-450, 60, 20]]
    assert [c.get_facecolors()[:, 3].tolist() for c in drawn] == [[1, 0, 1], [0, 1, 0]]  # alpha 0: hollow
    assert [t.get_text() for t in ax.get_legend().get_texts()] == [
        "GWO: solves 2 of 3", "random search: solves 1 of 3", "TPE (median pruning): held-out runs not evaluated"]
    plt.close(fig)


def test_the_benchmark_clause_counts_gwo_against_other_methods_by_both_tests():
    """Of the rounds' comparisons only GWO's against another method count (the second round's
    GWO-against-GWO and eval-against-train ones do not); one with a missing held-out run
    waits; a win needs P(improvement)'s CI clear of 0.5 and all 3 configs above the other's."""
    from reproduce.results.tree import published
    from reproduce.studies.tuners.verdicts import earlier_rounds_clause

    car, arm = "MountainCarContinuous-v0", "RobotArm-v0"
    good, bad, mixed = [_SOLVES] * 3, [_FAILS] * 3, [_SOLVES, _SOLVES, _FAILS]
    # MountainCar: GWO's configs all solve and the others' all fail (2 wins); scaled 2DRobot:
    # 2 of GWO's 3 configs learn, P(improvement) is clear of 0.5 but the configs do not all
    # rank above, so no win; the second round: GWO (budget, eval) loses to random search
    # (eval), its comparison with TPE (eval) waits for a held-out run
    first = {**_bench(car, gwo=good, random=bad, tpe=bad), **_bench(arm, gwo=mixed, random=bad, tpe=bad)}
    second = {**first, **_bench(car, gwo_budget=good, gwo_budget_eval=bad, random_eval=good,
                                tpe_eval=[_SOLVES, None, _SOLVES])}
    assert earlier_rounds_clause([(FULL, first), (ROUND2, second)], published()) == (
        "Tuner study (MountainCarContinuous, scaled 2DRobot; 20 M env steps): GWO beat random "
        "search or TPE in 2 of 5 comparisons, lost 1 (1 more await held-out runs).")


def test_env_steps_to_the_first_evaluation_learner_count_the_wolves_before_it_within_the_budget(tmp_path):
    """Generation order, 100 env steps each; evaluation returns 10, a pruned 200, 160, 170: the
    first finished wolf above 150 is the third (300 env steps, the pruned one's counted); a
    budget of 250 holds none, and a threshold above all of them none."""
    from reproduce.studies.tuners import results as tuner_results

    s, plan = _search(tmp_path, [(100, 1.0, "ok"), (100, 9.0, "pruned"), (100, 3.0, "ok"),
                                 (100, 7.0, "ok")], budget=400, evals=["10", "200", "160", "170"])
    log = tuner_results.load_search(tmp_path, s.env_id, s.key)
    assert tuner_results.eval_steps_to(log, 150.0, 400) == 300.0
    assert tuner_results.eval_steps_to(log, 150.0, 250) is None
    assert tuner_results.eval_steps_to(log, 500.0, 400) is None
    assert tuner_results.eval_steps_to(log, 5.0, None) == 100.0
    bare, _ = _search(tmp_path / "bare", [(100, 1.0, "ok")], budget=400)
    assert tuner_results.eval_steps_to(tuner_results.load_search(tmp_path / "bare", bare.env_id, bare.key),
                                       0.0, 400) is None  # no eval_return column


def test_the_20m_round_lists_every_search_with_its_state_and_learners_by_evaluation(tmp_path):
    from reproduce.results.tree import published
    from reproduce.studies.tuners import report as tuners
    from reproduce.studies.tuners import results as tuner_results
    from reproduce.studies.tuners.plan import PAPER_OBS_20M, searches

    first = searches(PAPER_OBS_20M)[0]  # random-s0
    s, _ = _search(tmp_path, [(100, 1.0, "ok"), (100, 3.0, "ok"), (100, 2.0, "ok")], budget=300,
                   evals=["10", "160", "200"])
    src, dest = s.search_dir(tmp_path), first.search_dir(tmp_path)
    dest.parent.mkdir(parents=True)
    src.rename(dest)
    started, _ = _search(tmp_path / "started", [], budget=300, evals=[])  # tpe-s0: no finished wolf yet
    started_dir = searches(PAPER_OBS_20M)[1].search_dir(tmp_path)
    started.search_dir(tmp_path / "started").rename(started_dir)
    manifest = json.loads((started_dir / "search.json").read_text())
    (started_dir / "search.json").write_text(json.dumps({**manifest, "status": "interrupted"}))
    md = tuners.paper_obs_20m_markdown(tuner_results.load_round(tmp_path, PAPER_OBS_20M, with_selections=True),
                                       published(), replace(PAPER_OBS_20M, budget_env_steps=300))
    table = "\n".join(md)
    assert "| `random-s0` | random search | completed | 3 (0) | 3.00 | 0.0 M | 2 of 3 [" in table
    assert "| `tpe-s0` | TPE (median pruning) | interrupted: 0 of 300 env steps | 0 (0) | n/a | n/a | n/a |" in table
    assert table.count("| not run | n/a |") == 16  # the searches table: every other search
    # each kind of config: a search with no finished wolf has no env steps to the threshold
    tpe_row = next(line for line in table.splitlines() if line.startswith("| TPE (median pruning) |"))
    assert tpe_row.endswith("| n/a / n/a / n/a |")
    # each config: random-s0 by fitness is wolf 0:1 (3.0), by evaluation return wolf 1:0 (200)
    assert "| `paper-obs-20m/random-s0` | completed | 300 | 3.00 | 0:1 | not trained |" in table
    assert "| `paper-obs-20m/random-s0` by eval_return | completed | 300 | 200.00 | 1:0 | not trained |" in table
    assert ("- 2DRobot (paper's observation), GWO (budget schedule, eval fitness) against random search (best "
            "by evaluation return), on held-out evaluation return: no verdict yet (no held-out runs: "
            "gwo-budget-eval-s0, gwo-budget-eval-s1, gwo-budget-eval-s2, random-by-eval-s0, ") in table
    assert table.count("no verdict yet") == len(PAPER_OBS_20M.comparisons)


def _results_of(plan, env, per_kind):
    """A plan's configs as load_round(..., with_selections=True) gives them, without files:
    kind -> each search seed's held-out returns (None: no held-out runs); a seed solves above 50."""
    from reproduce.studies.tuners.results import TunerResult

    found = {}
    for s in searches(plan) + selections(plan):
        if s.env_id == env and s.kind in per_kind:
            h = per_kind[s.kind][s.seed if len(plan.search_seeds) > 1 else 0]
            found.setdefault((env, s.kind), []).append(
                TunerResult(s, None, None if h is None else _HeldOut(h, [k for k, v in enumerate(h) if v > 50])))
    return found


def test_the_20m_rounds_verdicts_compare_each_selection_and_the_x3_searches_with_the_earlier_rounds():
    """The 20 M round: random search's eval-selected configs against GWO (budget, eval): GWO's
    3 configs all solve and random's all fail, so every run and every pair of configs is
    GWO's (P(improvement) 1, 9 of 9 pairs, p = 1/20); MountainCar's x3 searches against the
    first round's random search, whose configs are the same returns: P(improvement) 0.5, 4.5
    of 9 pairs; the 160 M round's configs as reference rows beside them."""
    from reproduce.results.tree import published
    from reproduce.studies.tuners import report as tuners
    from reproduce.studies.tuners.results import poi_lines

    arm, car = "RobotArm-v0", "MountainCarContinuous-v0"
    good, bad = [_SOLVES] * 3, [_FAILS] * 3
    plan = replace(PAPER_OBS_20M, comparisons=(("gwo-budget-eval", "random-by-eval"),))
    bench = _results_of(plan, arm, {"gwo-budget-eval": good, "random-by-eval": bad})
    (line,) = poi_lines(bench, published(), plan)
    assert line.startswith("- 2DRobot (paper's observation), GWO (budget schedule, eval fitness) against random "
                           "search (best by evaluation return), on held-out evaluation return: yes; "
                           "P(improvement) 1.00 [1.00, 1.00]; IQM 92.67 vs -0.03; solves 15 of 15 vs 0 of 15")
    assert "ahead in 9 of 9 pairs, exact one-sided p = 0.05" in line
    mc = {**_bench(car, random=good), **_results_of(MC_X3, car, {"random-eval-x3": good})}
    x3_random = poi_lines(mc, published(), replace(MC_X3, comparisons=MC_X3.comparisons[1:]))[0]
    assert "P(improvement) 0.50 [" in x3_random and "ahead in 4.5 of 9 pairs" in x3_random
    md = "\n".join(tuners.mc_x3_markdown(mc, published()))
    assert "# MountainCar: 3 trainings per wolf" in md
    assert "against random search (eval fitness), on held-out evaluation return: no verdict yet (nothing stored)" in md
    ref = _results_of(PAPER_OBS, arm, {"gwo": [_SOLVES * 4], "random-by-eval": [_FAILS * 4]})
    rows = "\n".join(tuners.reference_rows(PAPER_OBS, ref, published()))
    assert "| GWO | `gwo-paper` | 92.70 | 20 of 20 [84%, 100%] | not recorded |" in rows
    assert "| random search (best by evaluation return) | `paper-obs/random-s0` | -0.03 | 0 of 20 [0%, 16%] |" in rows


def _eval_log(evals, env_steps_each=1_000_000):
    """A completed search as results.load_search reads it, without files: one finished wolf per
    evaluation return, in (iteration, wolf) order, 10 a batch."""
    from pathlib import Path

    from reproduce.results.tree import SearchLog

    rows = [{"iteration": str(i // 10), "wolf": str(i % 10), "fitness": repr(float(v)), "eval_return": repr(float(v)),
             "env_steps": str(env_steps_each), "status": "ok"} for i, v in enumerate(evals)]
    return SearchLog("RobotArm-v0", "fake", Path("fake"), {"status": "completed"},
                     np.array([i // 10 for i in range(len(rows))]), np.array(evals, dtype=float),
                     rows, ("iteration", "wolf", "fitness", "eval_return", "env_steps", "status"))


def _round_20m(learners, **held):
    """The 20 M round without files: every search completed with 20 wolves of 1 M env steps
    (its first `learners[method]` above 150: the wolves past N = 20 M never count), and each
    kind's held-out returns per search seed (10 seeds; a seed solves above 50)."""
    arm = "RobotArm-v0"
    bench = _results_of(PAPER_OBS_20M, arm, {k.replace("_", "-"): v for k, v in held.items()})
    for (_, kind), rs in bench.items():
        for r in rs:
            k = learners[kind.split("-")[0]]
            r.log = _eval_log([200.0] * k + [-100.0] * (20 - k) + [300.0])
    return bench


def test_the_20m_paper_claim_counts_learners_by_evaluation_and_gwos_wins_by_both_tests():
    """GWO's four comparisons (under each fitness, against random search and TPE): all won by
    both tests is "Yes", none "No", some "In part"; learners are wolves above 150 by evaluation
    return within 20 M env steps, over each method's searches (random search's 3, each standing
    for both its configs; 2 of 20 each: 6 of 60, Wilson [4.7%, 20.1%]); until a config lacks its
    held-out runs, no paragraph."""
    from reproduce.results.tree import published
    from reproduce.studies.tuners.verdicts import paper_claim_20m

    good, bad = [[93] * 10] * 3, [[0] * 10] * 3
    learners = {"gwo": 5, "random": 2, "tpe": 4}
    text = paper_claim_20m(_round_20m(learners, gwo_budget=good, gwo_budget_eval=good, random=bad,
                                      random_by_eval=bad, tpe=bad, tpe_eval=bad), published())
    assert text == (
        "**Is GWO why DDPG learns the paper's own 2DRobot?** Yes: within 20 M env steps over 3 search "
        "seeds, random search drew 6 of 60 wolves with evaluation return above 150 [4.7%, 20.1%], "
        "TPE 24 of 120, GWO (budget) 30 of 120; held-out solves of 30, eval / train fitness: random search "
        "0 / 0; TPE 0 / 0; GWO (budget) 30 / 30; GWO beat the other tuners in 4 of 4 comparisons (both tests).")
    assert len(text.split()) <= 80
    some = paper_claim_20m(_round_20m(learners, gwo_budget=good, gwo_budget_eval=bad, random=bad,
                                      random_by_eval=good, tpe=bad, tpe_eval=bad), published())
    assert "In part: " in some and some.endswith("in 2 of 4 comparisons (both tests), lost 1.")
    none = paper_claim_20m(_round_20m(learners, gwo_budget=good, gwo_budget_eval=good, random=good,
                                      random_by_eval=good, tpe=good, tpe_eval=good), published())
    assert "No: " in none and none.endswith("in 0 of 4 comparisons (both tests).")
    waiting = _round_20m(learners, gwo_budget=good, gwo_budget_eval=good, random=bad, random_by_eval=bad,
                         tpe=bad, tpe_eval=[[0] * 10, None, [0] * 10])
    assert paper_claim_20m(waiting, published()) is None
    # compare.md's (and README's) paragraph: the 20 M round's once known, else the 160 M round's
    from reproduce.studies.tuners import summary

    third = _bench("RobotArm-v0", gwo=[_SOLVES * 4], random=[_FAILS * 4], tpe=[_FAILS * 4])
    for kind in ("gwo", "random", "tpe"):
        third[("RobotArm-v0", kind)][0].log = _eval_log([-100.0] * 40)
    assert summary.paper_claim_section(published(), summary.Rounds({}, {}, third, waiting)).startswith(
        "\n## Is GWO why DDPG learns the paper's own 2DRobot?\n\n- **Is GWO why DDPG learns the paper's own "
        "2DRobot?** Yes: within 160 M env steps")
    known = summary.paper_claim_section(published(), summary.Rounds({}, {}, third, _round_20m(
        learners, gwo_budget=good, gwo_budget_eval=good, random=bad, random_by_eval=bad, tpe=bad, tpe_eval=bad)))
    assert known == f"\n## Is GWO why DDPG learns the paper's own 2DRobot?\n\n- {text}\n"


def test_several_trainings_per_wolf_are_judged_against_one_under_each_fitness():
    """3 trainings per wolf against one: on 2DRobot its configs all solve where random search's
    best by evaluation return all fail (won) and its best by fitness all solve too (neither); a
    missing held-out run leaves it unknown. README's bullets: MountainCar's, then 2DRobot's
    once the 20 M round's six kinds are all retested, each with that clause."""
    from reproduce.results.tree import published
    from reproduce.studies.tuners import summary
    from reproduce.studies.tuners.verdicts import fitness_seeds_clause

    arm, car = "RobotArm-v0", "MountainCarContinuous-v0"
    good, bad = [[93] * 10] * 3, [[0] * 10] * 3
    bench = _round_20m({"gwo": 0, "random": 0, "tpe": 0}, gwo_budget=bad, gwo_budget_eval=bad, random=good,
                       random_by_eval=bad, tpe=bad, tpe_eval=bad, random_eval_x3=good)
    assert fitness_seeds_clause(bench, arm, "random-eval-x3", "random-by-eval", "random") == (
        "3 trainings per wolf (`--fitness-seeds 3`, eval fitness) beat one under eval fitness (held-out "
        "solves 30 of 30, 0 of 30, 30 of 30: 3 trainings, one by eval, one by train)")
    kept, bench[(arm, "random-eval-x3")][1].held_out = bench[(arm, "random-eval-x3")][1].held_out, None
    assert fitness_seeds_clause(bench, arm, "random-eval-x3", "random-by-eval", "random") is None
    bench[(arm, "random-eval-x3")][1].held_out = kept
    first = _bench(car, gwo=[_FAILS] * 3, random=[_SOLVES] * 3, tpe=[_FAILS] * 3)
    second = _bench(car, gwo_budget=[_FAILS] * 3, gwo_budget_eval=[_FAILS] * 3, random_eval=[_FAILS] * 3,
                    tpe_eval=[_FAILS] * 3)
    rounds = summary.Rounds(first, second, {}, bench, {})
    bullets = summary.recommendation_bullets(published(), rounds)
    assert len(bullets) == 2 and bullets[0].startswith("**How to tune DDPG with this code:** on MountainCarContinuous")
    assert bullets[1].startswith("On 2DRobot (paper's observation) at 20 M env steps of search, by P(improvement) "
                                 "and the search-seed test, tune with random search and the training's fitness")
    assert bullets[1].endswith(" 3 trainings per wolf (`--fitness-seeds 3`, eval fitness) beat one under eval "
                               "fitness (held-out solves 30 of 30, 0 of 30, 30 of 30: 3 trainings, one by eval, one "
                               "by train).")
    assert "3 trainings" not in bullets[0]  # no MountainCar search with 3 trainings stored
