"""Tests of `reproduce search --budget-env-steps N` (every method stops at the first
iteration boundary where the iterations before it spent N env steps), GWO's `--schedule
iterations|budget` (a = 2 - 2t/T, or a = 2(1 - S/N) from the env steps S spent) and `--set KEY=VALUE`
(a fixed config key in search.json, every wolf's config, best.toml and `verify`), and of the
bad input around them and `--method tpe`: one `error:` line, exit 2, nothing stored touched.

The searches are tiny RobotArm-v0 ones on the gym engine: fixed-length episodes, so each
wolf of 2 episodes of at most 25 steps trains exactly 50 env steps, and an iteration of 2
wolves 100.
"""

import csv
import json
import re
from pathlib import Path

import pytest

from reproduce.cli import main
from reproduce.config import load_config_file, validate

ENV = "RobotArm-v0"
TINY = ["--wolves", "2", "--max-episodes", "2", "--max-time-steps", "25", "--seed", "5",
        "--engine", "gym", "--workers", "2"]


def search(out, *extra):
    return main(["search", "--env", ENV, *TINY, "--out", str(out), "--quiet", *extra])


def read_rows(out):
    with open(Path(out) / "wolves.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def read_json(path):
    return json.loads(Path(path).read_text())


def snapshot(out):
    return {p.name: p.read_bytes() for p in Path(out).iterdir()}


# ------------------------------------------------------------------ --budget-env-steps


@pytest.mark.parametrize("method,limit,iterations_run", [("gwo", 250, 3), ("random", 200, 2)])
def test_budget_stops_at_the_first_iteration_boundary_that_reached_it(tmp_path, capsys, method,
                                                                       limit, iterations_run):
    """5 iterations of 100 env steps each: with N = 250 iterations 0-2 run (200 < 250 before
    iteration 2, 300 >= 250 before iteration 3); with N = 200, exactly reached after two
    iterations, iterations 0-1. The budget is in search.json and in `status`, and resuming
    the stopped search trains nothing."""
    out = tmp_path / "s"
    assert search(out, "--method", method, "--iterations", "5", "--budget-env-steps",
                  str(limit)) == 0
    rows = read_rows(out)
    assert sorted((int(r["iteration"]), int(r["wolf"])) for r in rows) == [
        (i, w) for i in range(iterations_run) for w in range(2)]
    assert all(int(r["env_steps"]) == 50 for r in rows)
    spent = 100 * iterations_run
    assert spent - 100 < limit <= spent  # the rule: the last iteration started under N
    m = read_json(out / "search.json")
    assert m["status"] == "completed" and m["iterations_done"] == iterations_run
    assert m["settings"]["budget_env_steps"] == limit and m["budget"]["budget_env_steps"] == limit
    assert f"once the iterations before it spent {limit:,} env steps" in m["budget"]["text"]
    assert m["budget_env_steps"] == {"limit": limit, "spent_before_current_iteration": spent,
                                     "reached": True}
    assert read_json(out / "state.json")["iteration"] == iterations_run
    capsys.readouterr()
    assert main(["status", str(out)]) == 0
    status = capsys.readouterr().out
    assert f"env-step budget: {limit:,} (--budget-env-steps); the iterations done spent " \
           f"{spent:,}: reached, no iteration starts" in status
    assert "ETA" not in status and "best: fitness" in status
    before = {k: v for k, v in snapshot(out).items() if k != "search.json"}
    assert search(out, "--method", method, "--resume") == 0
    assert {k: v for k, v in snapshot(out).items() if k != "search.json"} == before
    assert read_json(out / "search.json")["sessions"][1]["evaluations_run"] == 0


def test_a_budgeted_search_shows_the_evaluations_and_eta_the_budget_leaves(tmp_path, capsys):
    """N = 250 of 5 iterations of 100 env steps: 3 iterations start, 6 evaluations. The
    first ETA line says so before anything trains (packs drawn from the space: 2 wolves x
    2 x 25 planned steps = 100 an iteration, the current one 100, ceil(150 / 100) = 2 more),
    and every progress line counts its evaluations out of the expected 6, not the 10 of
    --iterations."""
    out = tmp_path / "s"
    assert main(["search", "--env", ENV, *TINY, "--out", str(out), "--method", "random",
                 "--iterations", "5", "--budget-env-steps", "250"]) == 0
    err = capsys.readouterr().err
    eta = [ln for ln in err.splitlines() if ln.startswith("ETA: ")]
    assert len(eta) == 1 and re.match(
        r"ETA: about \S+ for 6 evaluation\(s\) \(the budget is expected to stop it after 3 of "
        r"the 5 iterations\) with 2 local worker\(s\)", eta[0]), eta
    progress = re.findall(r"^search: iteration (\d)/5, (\d+)/~(\d+) evaluations", err, re.M)
    assert [(int(t), int(n), int(k)) for t, n, k in progress] == [
        (t, n, 6) for t, n in [(1, 1), (1, 2), (2, 3), (2, 4), (3, 5), (3, 6)]], err


def test_a_search_without_budget_records_none_and_old_manifests_still_read(tmp_path, capsys):
    """No --budget-env-steps: settings say None, the budget dict and status gain nothing."""
    out = tmp_path / "s"
    assert search(out, "--iterations", "1") == 0
    m = read_json(out / "search.json")
    assert m["settings"]["budget_env_steps"] is None and "budget_env_steps" not in m["budget"]
    assert "budget_env_steps" not in m and m["settings"]["sets"] == []
    # a manifest from before these options (no such settings keys) reads and resumes
    for key in ("budget_env_steps", "sets"):
        del m["settings"][key]
    (out / "search.json").write_text(json.dumps(m))
    capsys.readouterr()
    assert main(["status", str(out)]) == 0
    assert "env-step budget" not in capsys.readouterr().out
    assert search(out, "--resume") == 0


# ------------------------------------------------------------------ --schedule (GWO's a)


def test_budget_exploration_factor_by_hand():
    from optimizer.gwo import budget_exploration_factor

    assert budget_exploration_factor(0, 250) == 2.0
    assert budget_exploration_factor(100, 250) == pytest.approx(1.2)
    assert budget_exploration_factor(200, 250) == pytest.approx(0.4)
    assert budget_exploration_factor(250, 250) == 0.0 and budget_exploration_factor(400, 250) == 0.0
    for spent, budget in ((0, 0), (0, -5), (-1, 10), (float("nan"), 10)):
        with pytest.raises(ValueError):
            budget_exploration_factor(spent, budget)


@pytest.fixture(scope="module")
def schedules(tmp_path_factory):
    """The same tiny GWO search (N = 250 env steps, at most 5 iterations of 100) under each
    schedule, and the budget one again with one worker."""
    root = tmp_path_factory.mktemp("schedule")
    outs = {name: root / name for name in ("iterations", "budget", "budget-1")}
    common = ["--iterations", "5", "--budget-env-steps", "250"]
    assert search(outs["iterations"], *common) == 0
    assert search(outs["budget"], *common, "--schedule", "budget") == 0
    assert search(outs["budget-1"], *common, "--schedule", "budget", "--workers", "1") == 0
    return outs


def _positions(rows, names):
    """Each wolf's decoded position, in (iteration, wolf) order (a file holds the rows in
    finishing order)."""
    rows = sorted(rows, key=lambda r: (int(r["iteration"]), int(r["wolf"])))
    return [tuple(r[n] for n in names) for r in rows]


def test_budget_schedule_moves_the_pack_with_a_from_the_env_steps_spent(schedules):
    """Iterations of 100 env steps and N = 250: the budget schedule moves the pack after
    iterations 0, 1, 2 with a = 2(1 - 0/250), 2(1 - 100/250), 2(1 - 200/250) = 2, 1.2, 0.4;
    the iterations schedule with 2 - 2t/5 = 2, 1.6, 1.2. Both spend the same budget, so
    both stop before iteration 3; iteration 0 and 1 (moved with a = 2 in both) are the same
    wolves, iteration 2 is not."""
    m_it, m_b = read_json(schedules["iterations"] / "search.json"), read_json(schedules["budget"] / "search.json")
    assert m_it["settings"]["schedule"] == "iterations" and m_b["settings"]["schedule"] == "budget"
    assert m_b["exploration_factors"] == pytest.approx([2.0, 1.2, 0.4])
    assert m_it["exploration_factors"] == pytest.approx([2.0, 1.6, 1.2])
    assert m_b["status"] == "completed" and m_b["iterations_done"] == 3
    names = list(m_b["settings"]["space"])
    it_rows, b_rows = read_rows(schedules["iterations"]), read_rows(schedules["budget"])
    assert len(it_rows) == len(b_rows) == 6
    assert _positions(it_rows[:4], names) == _positions(b_rows[:4], names)
    assert _positions(it_rows[4:], names) != _positions(b_rows[4:], names)


def test_status_names_the_schedule_and_the_a_of_the_last_move(schedules, capsys):
    capsys.readouterr()
    assert main(["status", str(schedules["budget"])]) == 0
    assert "  schedule: budget (a = 2(1 - S/N)); iteration 2's pack came from a move with a = 1.200" \
        in capsys.readouterr().out
    assert main(["status", str(schedules["iterations"])]) == 0
    assert "  schedule: iterations (a = 2 - 2t/T); iteration 2's pack came from a move with a = 1.600" \
        in capsys.readouterr().out


def _without_wall(rows):
    """The rows in (iteration, wolf) order (a file holds them in finishing order), wall time aside."""
    return sorted(({k: v for k, v in r.items() if k not in ("wall_s", "eval_s")} for r in rows),
                  key=lambda r: (int(r["iteration"]), int(r["wolf"])))


def test_budget_schedule_does_not_depend_on_workers_and_a_cut_search_resumes_to_it(schedules, tmp_path):
    """One worker gives the same rows as two. A copy cut back to the middle of iteration 2
    (its state.json rebuilt by hand with the hand-computed a of each move, 2 and 1.2, a
    half-written row after it) resumes to the same rows, best.toml and a's."""
    import numpy as np

    from optimizer.gwo import GWO

    ref = schedules["budget"]
    assert _without_wall(read_rows(schedules["budget-1"])) == _without_wall(read_rows(ref))
    out = tmp_path / "cut"
    out.mkdir()
    for p in ref.iterdir():
        (out / p.name).write_bytes(p.read_bytes())
    lines = (out / "wolves.csv").read_text().splitlines(keepends=True)
    (out / "wolves.csv").write_text("".join(lines[:6]) + lines[6][:9])
    rows = read_rows(ref)
    fitness = {(int(r["iteration"]), int(r["wolf"])): float(r["fitness"]) for r in rows}
    dims = len(read_json(ref / "state.json")["lower"])
    opt = GWO(np.zeros(dims), np.ones(dims), wolves=2, iterations=5, seed=5)
    for t, a in ((0, 2.0), (1, 1.2)):
        opt.ask()
        opt.tell([fitness[(t, w)] for w in range(2)], a=a)
    (out / "state.json").write_text(json.dumps(opt.state_dict()))
    (out / "best.toml").unlink()
    assert search(out, "--resume") == 0
    assert _without_wall(read_rows(out)) == _without_wall(rows)
    assert (out / "best.toml").read_text() == (ref / "best.toml").read_text()
    assert read_json(out / "search.json")["exploration_factors"] == pytest.approx([2.0, 1.2, 0.4])
    assert read_json(out / "search.json")["sessions"][-1]["evaluations_run"] == 1


# ------------------------------------------------------------------ --set


@pytest.fixture(scope="module")
def scaled(tmp_path_factory):
    """The same tiny GWO search (1 iteration) without and with --set env_options.scale_obs=true."""
    root = tmp_path_factory.mktemp("set")
    plain, fixed = root / "plain", root / "scaled"
    assert search(plain, "--iterations", "1") == 0
    assert search(fixed, "--iterations", "1", "--set", "env_options.scale_obs=true") == 0
    return plain, fixed


def test_set_fixes_a_key_of_every_wolf_best_toml_and_verify(scaled, capsys):
    plain, fixed = scaled
    m = read_json(fixed / "search.json")
    assert m["settings"]["sets"] == ["env_options.scale_obs=true"]
    assert m["base_config"]["values"]["env_options"] == {"score_limit": "none", "scale_obs": True}
    assert m["base_config"]["source"] == "preset 'ddpg' with --set env_options.scale_obs=true"
    cfg = validate(load_config_file(fixed / "best.toml"))
    assert cfg["env_options"] == {"score_limit": None, "scale_obs": True}
    # the same wolves (hyperparameters, seeds), trained on the scaled observation: other returns
    hyper = [c for c in read_rows(plain)[0] if c not in ("episodes_used", "time_steps_used",
                                                         "env_steps", "fitness", "status",
                                                         "wall_s", "train_return", "eval_return",
                                                         "eval_env_steps", "eval_s")]
    a = {(r["iteration"], r["wolf"]): r for r in read_rows(plain)}
    b = {(r["iteration"], r["wolf"]): r for r in read_rows(fixed)}
    assert a.keys() == b.keys()
    for key in a:
        assert [a[key][c] for c in hyper] == [b[key][c] for c in hyper]
        assert a[key]["fitness"] != b[key]["fitness"]
    capsys.readouterr()
    assert main(["verify", str(fixed), "--wolf", "random"]) == 0  # re-trained with scale_obs
    assert "identical to wolves.csv" in capsys.readouterr().out
    assert main(["status", str(fixed)]) == 0
    assert "  fixed: --set env_options.scale_obs=true" in capsys.readouterr().out


# ------------------------------------------------------------------ bad input


BAD = [
    (["--method", "tpe", "--budget-env-steps", "0"], r"--budget-env-steps: must be an integer >= 1"),
    (["--budget-env-steps", "lots"], r"--budget-env-steps: must be an integer >= 1, got 'lots'"),
    (["--method", "tpe", "--set", "no_such_key=1"], r"unknown config key 'no_such_key' in --set"),
    (["--set", "gamma=0.9"], r"--set gamma=0.9: gamma is searched"),
    (["--set", "scale_obs"], r"--set 'scale_obs' must look like key=value"),
    (["--set", "batch_size=1000000"], r"batch_size is searched"),
    (["--set", "ou_theta=-1"], r"ou_theta = -1.0 .*out of range"),
    (["--set", "env_options.no_such_option=1"], r"has no env option 'no_such_option'"),
    (["--schedule", "budget"], r"--schedule budget needs --budget-env-steps N"),
    (["--method", "random", "--schedule", "iterations"], r"--schedule is GWO's .*--method random has no schedule"),
    (["--method", "tpe", "--schedule", "budget", "--budget-env-steps", "100"], r"--method tpe has no schedule"),
    (["--schedule", "steps"], r"--schedule: invalid choice"),
    (["--fitness-episodes", "0"], r"--fitness-episodes: must be an integer >= 1, got 0"),
    (["--fitness", "protocol"], r"--fitness: invalid choice: 'protocol'"),
]


@pytest.mark.parametrize("extra,message", BAD, ids=[b[1][:30] for b in BAD])
def test_bad_options_exit_2_with_one_line_and_write_nothing(tmp_path, capsys, extra, message):
    out = tmp_path / "never"
    rc = main(["search", "--env", ENV, *extra, "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1 and err.startswith("error: "), err
    assert re.search(message, err), err
    assert not out.exists()


def test_resume_with_another_method_budget_set_or_fitness_touches_nothing(scaled, tmp_path, capsys):
    """A GWO directory resumed as TPE (and a TPE one as GWO), or with another budget,
    --set, schedule, fitness or number of fitness episodes: one line, exit 2, every stored
    file byte for byte as before."""
    _, gwo_dir = scaled
    tpe_dir = tmp_path / "tpe"
    assert search(tpe_dir, "--method", "tpe", "--iterations", "1") == 0
    cases = [
        (gwo_dir, ["--method", "tpe"], r"--method tpe differs from the search being resumed \(gwo\)"),
        (tpe_dir, ["--method", "gwo"], r"--method gwo differs from the search being resumed \(tpe\)"),
        (tpe_dir, ["--method", "random"], r"--method random differs"),
        (gwo_dir, ["--budget-env-steps", "100"],
         r"--budget-env-steps 100 differs from the search being resumed \(None\)"),
        (gwo_dir, ["--set", "env_options.scale_obs=false"],
         r"--set env_options.scale_obs=false differs from the search being resumed "
         r"\(--set env_options.scale_obs=true\)"),
        (tpe_dir, ["--method", "tpe", "--budget-env-steps", "0"], r"--budget-env-steps: must be"),
        (gwo_dir, ["--schedule", "budget"],
         r"--schedule budget differs from the search being resumed \(iterations\)"),
        (tpe_dir, ["--schedule", "iterations"],
         r"--schedule iterations differs from the search being resumed \(None\)"),
        (gwo_dir, ["--fitness", "eval"], r"--fitness eval differs from the search being resumed \(train\)"),
        (tpe_dir, ["--fitness-episodes", "3"],
         r"--fitness-episodes 3 differs from the search being resumed \(10\)"),
    ]
    for out, extra, message in cases:
        before = snapshot(out)
        rc = main(["search", "--env", ENV, "--out", str(out), "--resume", *extra])
        err = capsys.readouterr().err
        assert rc == 2 and len(err.strip().splitlines()) == 1 and err.startswith("error: "), err
        assert re.search(message, err), err
        assert snapshot(out) == before
    # a TPE directory without its study cannot be resumed
    (tpe_dir / "optuna.journal").rename(tmp_path / "moved.journal")
    before = snapshot(tpe_dir)
    rc = main(["search", "--env", ENV, "--out", str(tpe_dir), "--resume"])
    err = capsys.readouterr().err
    assert rc == 2 and "is not a resumable TPE search directory: it has no optuna.journal" in err
    assert snapshot(tpe_dir) == before


def test_the_status_eta_of_a_budgeted_search_counts_the_iterations_the_budget_lets_start():
    from reproduce.search.eta.cost import budget_iterations_left

    # 400 spent after the current iteration, 250 an iteration: 650, 900 (< 1000, so one more
    # starts), 1150: 3 more iterations, unless --iterations leaves fewer
    assert budget_iterations_left(1000, 400, 250, 10) == 3
    assert budget_iterations_left(1000, 400, 250, 2) == 2
    assert budget_iterations_left(1000, 750, 250, 10) == 1     # 1000 reached after one more
    assert budget_iterations_left(1000, 1000, 250, 10) == 0    # reached: nothing starts
    assert budget_iterations_left(1000, 400, 0, 7) == 7        # no expectation: --iterations


def test_every_setting_is_one_schema_field_whose_command_line_parses_back_to_it():
    """Each SearchSettings field is a `reproduce search` option: the command line search_argv
    builds from a full set of non-default settings parses back, through the real parser, to
    exactly those settings; a key that is no field is refused."""
    import argparse
    from dataclasses import fields

    from reproduce.search.schema import DEFAULTS, SearchSettings, add_arguments, search_argv
    from reproduce.search.settings import resolve_settings

    chosen = {"wolves": 7, "iterations": 9, "seed": 5, "method": "gwo", "max_episodes": 3,
              "max_time_steps": 40, "budget_env_steps": 1000, "schedule": "budget",
              "fitness": "eval", "fitness_episodes": 4, "fitness_seeds": 2,
              "env_id": "MountainCarContinuous-v0", "sets": ["batch_size=16", "gamma=0.9"],
              "engine": "gym", "space_file": "optimizer/space.toml"}
    assert sorted(chosen) == sorted(f.name for f in fields(SearchSettings))
    # every value but the method (GWO alone has a schedule) is one that only its flag sets
    assert all(chosen[k] != v for k, v in DEFAULTS.items() if k != "method")
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    args = parser.parse_args(search_argv(chosen, out="x"))
    settings, _ = resolve_settings(args, None)
    assert {k: settings[k] for k in chosen} == chosen
    with pytest.raises(ValueError, match="not a search setting: 'workers'"):
        search_argv({"workers": 2})


def test_a_search_json_from_before_an_option_reads_as_what_it_ran_with():
    """A stored search.json without the later options: `setting` answers what it ran with
    (the paper's train fitness, no evaluation, no budget, one training per wolf), a resume
    writes those in, except fitness_seeds, whose absence keeps wolves.csv's old columns."""
    import json

    from testroot import DATA

    from reproduce.search.schema import setting, stored_settings
    from reproduce.search.searchdir import wolf_columns

    stored = json.loads((DATA / "engine_reference" / "RobotArm-v0" / "search.json").read_text())["settings"]
    assert not {"fitness", "fitness_episodes", "budget_env_steps", "fitness_seeds"} & set(stored)
    assert [setting(stored, k) for k in ("fitness", "fitness_episodes", "budget_env_steps",
                                         "fitness_seeds")] == ["train", None, None, 1]
    filled = stored_settings(stored)
    assert (filled["fitness"], filled["fitness_episodes"], filled["budget_env_steps"]) == ("train", None, None)
    assert "fitness_seeds" not in filled
    from optimizer.space import SearchSpace

    space = SearchSpace.from_dict(stored["space"])
    assert wolf_columns(space, filled) == wolf_columns(space, stored)
    with pytest.raises(KeyError, match="lack 'wolves'"):
        setting({}, "wolves")
