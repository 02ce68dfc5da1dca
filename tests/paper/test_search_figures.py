"""Artefacts of the stored searches: the paper-scale search's convergence and per-hyperparameter
figures, its in-progress column in Table 4 and its lines in compare.md, and the names of the
searches (gwo-paper, gwo-small, random-small) that ddpg-gwo and the pipeline read."""

import csv
import json
import math

import numpy as np
import pytest

from reproduce.config import resolve, searched_preset_path, to_toml
from reproduce.paper.compare import compare
from reproduce.paper.search_figures import (
    convergence_figure,
    dimension_values,
    final_leaders,
    hyperparameter_figure,
    per_iteration,
)
from reproduce.paper.tables import table4
from reproduce.report.plotting import pyplot
from reproduce.results.tree import load_search
from reproduce.search.searchdir import KILLED_STATUS

SPACE = {"episodes": {"kind": "int", "low": 100, "high": 1000},
         "critic_lr": {"kind": "log", "low": 1e-4, "high": 1e-2},
         "critic_layers": {"kind": "int-pair", "low": 8, "high": 128}}
# iteration -> wolves' (episodes, critic_lr, critic_layers, fitness); -inf: a failed wolf
WOLVES = [
    [(100, 1e-3, "8,16", -3.0), (200, 2e-3, "16,32", -1.0), (300, 3e-3, "32,64", -2.0)],
    [(400, 1e-4, "64,8", -math.inf), (500, 1e-2, "128,128", -0.5), (600, 5e-3, "8,8", -4.0)],
    [(700, 1e-3, "20,30", -6.0), (800, 1e-3, "40,50", -5.0)],  # unfinished iteration
]
NAMES = {"RobotArm-v0": "2DRobot", "MountainCarContinuous-v0": "MountainCarContinuous"}


def write_paper_search(d, status="running", leaders=True):
    d.mkdir(parents=True)
    with open(d / "wolves.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["iteration", "wolf", "episodes", "time_steps", "critic_lr", "critic_layers",
                    "episodes_used", "time_steps_used", "env_steps", "fitness", "status"])
        for it, pack in enumerate(WOLVES):
            for k, (ep, lr, layers, fit) in enumerate(pack):
                w.writerow([it, k, ep, 100, lr, layers, ep, 100, ep * 100, fit,
                            "ok" if math.isfinite(fit) else "failed: TrainingDiverged"])
    (d / "search.json").write_text(json.dumps({
        "status": status, "settings": {"seed": 0, "wolves": 3, "iterations": 4, "space": SPACE},
        "budget": {"text": "3 wolves x 4 iterations (uncapped)"},
        # 1.5 h, then a resume of 0.5 h, then one killed before it recorded its end (0 h)
        "sessions": [{"start_time": "2026-12-14T04:00:00+00:00", "end_time": "2026-12-14T05:30:00+00:00"},
                     {"start_time": "2026-12-15T06:00:00+00:00", "end_time": "2026-12-15T06:30:00+00:00"},
                     {"start_time": "2026-12-16T06:00:00+00:00"}]}))
    if leaders:  # scores minimised internally: fitness -0.5 is score 0.5
        (d / "state.json").write_text(json.dumps({
            "maximize": True, "leader_scores": [0.5, 1.0, None],
            "leader_positions": [[0.0, 0.5, 1.0, 0.0], [1.0, 1.0, 0.0, 1.0], [0.5, 0.5, 0.5, 0.5]]}))
    (d / "best.toml").write_text(to_toml(BEST_WOLF))


# the best wolf of WOLVES (iteration 1, wolf 1) as a whole config, the other keys Table 1's
BEST_WOLF = {**resolve("MountainCarContinuous-v0", preset="ddpg"),
             "episodes": 500, "time_steps": 100, "critic_lr": 0.01, "critic_layers": [128, 128]}


@pytest.fixture
def paper_tree(tmp_path):
    from test_paper_artefacts import SPEC, write_run

    root = tmp_path / "results"
    rng = np.random.default_rng(1)
    for env_id, preset in SPEC:
        for seed in range(2):
            write_run(root / "runs" / env_id / preset / f"seed{seed}", SPEC[(env_id, preset)](rng, 120))
    write_paper_search(root / "search" / "MountainCarContinuous-v0" / "gwo-paper")
    return root


def test_per_iteration_best_so_far_and_median_skip_failed_wolves(paper_tree):
    log = load_search(paper_tree, "MountainCarContinuous-v0", "gwo-paper")
    its, best, median = per_iteration(log)
    np.testing.assert_array_equal(its, [0, 1, 2])
    np.testing.assert_allclose(best, [-1.0, -0.5, -0.5])
    np.testing.assert_allclose(median, [-2.0, -2.25, -5.5])  # iteration 1: median of -0.5, -4
    assert log.progress() == "in progress: 8 of 12 evaluations"


def test_dimension_values_and_final_leaders_decode_the_stored_search(paper_tree):
    from optimizer.space import SearchSpace

    log = load_search(paper_tree, "MountainCarContinuous-v0", "gwo-paper")
    space = SearchSpace.from_dict(SPACE)
    values = dimension_values(log, space)
    assert values.shape == (8, 4)
    np.testing.assert_allclose(values[4], [500, 1e-2, 128, 128])  # wolf (1, 1), the best
    leaders = final_leaders(log, space)
    assert sorted(leaders) == ["alpha", "beta"]  # delta's score is unset
    where, fitness = leaders["alpha"]
    # u = (0, 0.5, 1, 0): low episodes, the log-midpoint of [1e-4, 1e-2], layers (128, 8)
    np.testing.assert_allclose(where, [100, 1e-3, 128, 8])
    assert fitness == -0.5 and leaders["beta"][1] == -1.0
    np.testing.assert_allclose(leaders["beta"][0], [1000, 1e-2, 8, 128])


def test_search_figures_draw_every_finished_wolf(paper_tree, tmp_path, monkeypatch):
    plt = pyplot()
    path = convergence_figure(paper_tree, tmp_path, plt, NAMES)
    assert path.name == "gwo_convergence.png" and path.is_file()
    assert hyperparameter_figure(paper_tree, tmp_path, plt, NAMES).is_file()
    empty = tmp_path / "none"
    assert convergence_figure(empty, tmp_path, plt, NAMES) is None
    assert hyperparameter_figure(empty, tmp_path, plt, NAMES) is None
    # the points are the finite fitness values: draw it again and read the scatter back
    seen = {}
    real_savefig = plt.Figure.savefig

    def capture(fig, *a, **k):
        for ax in fig.axes:
            for coll in ax.collections:
                if coll.get_gid() == "wolves":
                    seen[ax.get_title()] = coll.get_offsets()
        return real_savefig(fig, *a, **k)

    monkeypatch.setattr(plt.Figure, "savefig", capture)
    convergence_figure(paper_tree, tmp_path, plt, NAMES)
    (title, offsets), = seen.items()
    assert "in progress: 8 of 12 evaluations, 1 failed (not drawn)" in title
    assert sorted(offsets[:, 1]) == [-6.0, -5.0, -4.0, -3.0, -2.0, -1.0, -0.5]


def test_table4_and_compare_show_the_unfinished_paper_search_as_such(paper_tree, tmp_path):
    md, csv_path = table4(paper_tree, tmp_path)
    with open(csv_path, newline="") as fh:
        rows = {r["hyperparameter"]: r for r in csv.DictReader(fh)}
    column = ("MountainCarContinuous-v0 DDPG-GWO (our paper-scale search), best wolf so far "
              "(in progress: 8 of 12 evaluations)")
    assert rows["critic_layers"][column] == "(128, 128)" and rows["episodes"][column] == "500"
    assert rows["episodes"]["RobotArm-v0 DDPG-GWO (our paper-scale search)"] == "n/a"
    assert "- MountainCarContinuous-v0 `gwo-paper` (in progress: 8 of 12 evaluations): 3 wolves" in md.read_text()
    text = compare(paper_tree)
    assert ("- MountainCarContinuous: in progress: 8 of 12 evaluations, 360,000 env steps, 2.0 h "
            "of wall time in 3 sessions (2 resumes); best "
            "fitness so far -0.500 (iteration 1, wolf 1)") in text
    assert "- 2DRobot: not stored yet" in text


def test_compare_sets_the_best_wolfs_fitness_beside_its_retrained_seeds(tmp_path):
    from test_paper_artefacts import write_run

    root = tmp_path / "results"
    write_paper_search(root / "search" / "MountainCarContinuous-v0" / "gwo-paper", status="completed")
    write_run(root / "runs" / "MountainCarContinuous-v0" / "ddpg" / "seed0", np.zeros(3))
    text = compare(root)
    assert "best fitness -0.500 (iteration 1, wolf 1)\n" in text  # no runs yet: nothing more
    # three seeds whose mean training returns are -2, 1 and 4 (IQM of three: the middle one)
    runs = root / "runs" / "MountainCarContinuous-v0" / "ddpg-gwo"
    for seed, returns in enumerate(([-3.0, -1.0], [0.0, 2.0], [3.0, 5.0])):
        write_run(runs / f"seed{seed}", np.array(returns))
        (runs / f"seed{seed}" / "config.toml").write_text(to_toml(BEST_WOLF))
    text = compare(root)
    assert ("best fitness -0.500 (iteration 1, wolf 1); trained again as `ddpg-gwo` with 3 other "
            "seeds (each run's config.toml is the best wolf's config), the same fitness (mean "
            "return over the whole training) is s0: -2.000, s1: 1.000, s2: 4.000 (IQM 1.000 [") in text
    # a run that trained something else is named, with the keys that differ
    (runs / "seed2" / "config.toml").write_text(to_toml({**BEST_WOLF, "gamma": 0.5, "time_steps": 99}))
    assert ("trained again as `ddpg-gwo` with 3 other seeds (NOT the best wolf's config: s2 differs "
            "in time_steps, gamma), the same fitness") in compare(root)


def _search(root, name, status, episodes=437, env_id="RobotArm-v0"):
    search = root / "search" / env_id / name
    search.mkdir(parents=True)
    best = resolve(env_id, preset="ddpg", sets=["episodes=10", "time_steps=50"])
    (search / "best.toml").write_text(to_toml(best))
    (search / "search.json").write_text(json.dumps({"status": status, "best": {"iteration": 0, "wolf": 0}}))
    (search / "wolves.csv").write_text(f"iteration,wolf,episodes,time_steps,fitness\n0,0,{episodes},123,-1\n")
    return search


def test_rerun_trains_each_searched_preset_once_its_search_has_completed(tmp_path, monkeypatch):
    import io

    import reproduce.pipeline as rerun_module

    _search(tmp_path, "gwo-small", "completed", episodes=300)
    paper = _search(tmp_path, "gwo-paper", "interrupted")
    planned = []
    monkeypatch.setattr(rerun_module, "run_parallel", lambda jobs, workers, log: planned.extend(jobs))
    log = io.StringIO()
    rerun_module.rerun(tmp_path, stages=("ddpg-gwo",), log=log)
    labels = [label for _, label, _ in planned]
    assert labels == [f"train RobotArm-v0 ddpg-gwo-small seed {k}" for k in range(20)]
    assert f"skip   ddpg-gwo on RobotArm-v0: no completed gwo-paper search in {tmp_path}" in log.getvalue()
    assert not (paper / "ddpg-gwo.toml").exists()
    (paper / "search.json").write_text(json.dumps({"status": "completed", "best": {"iteration": 0, "wolf": 0}}))
    planned.clear()
    rerun_module.rerun(tmp_path, stages=("ddpg-gwo",), log=io.StringIO())
    assert sum(label.startswith("train RobotArm-v0 ddpg-gwo seed") for _, label, _ in planned) == 20
    cmd, _, out = planned[0]
    assert out == tmp_path / "runs" / "RobotArm-v0" / "ddpg-gwo" / "seed0"
    assert cmd[cmd.index("--config") + 1] == str(paper / "ddpg-gwo.toml")
    written = (paper / "ddpg-gwo.toml").read_text()
    assert written.startswith("# ddpg-gwo for RobotArm-v0: the best wolf of") and "episodes = 437\n" in written
    assert searched_preset_path("RobotArm-v0", "ddpg-gwo", tmp_path) == paper / "ddpg-gwo.toml"


def test_the_stored_small_searches_keep_their_labelled_folders():
    from reproduce.config import RESULTS_DIR

    for env_id in ("RobotArm-v0", "MountainCarContinuous-v0"):
        for name in ("gwo-small", "random-small"):
            log = load_search(RESULTS_DIR, env_id, name)
            assert log.completed and log.settings["max_episodes"] == 5
            assert len(log.fitness) == 200
        assert not (RESULTS_DIR / "search" / env_id / "gwo").exists()


def test_the_stored_runs_of_a_searched_preset_train_its_searchs_best_wolf():
    """results/runs/<env>/ddpg-gwo-small and ddpg-gwo trained exactly the best wolf of their
    stored search at its own episode count and length, key for key."""
    from reproduce.config import RESULTS_DIR, SEARCHED_PRESETS
    from reproduce.results.tree import config_differences, load_runs

    checked = 0
    for preset, name in SEARCHED_PRESETS.items():
        for env_id in ("RobotArm-v0", "MountainCarContinuous-v0"):
            runs = load_runs(RESULTS_DIR, env_id, preset)
            if runs is None:
                continue
            log = load_search(RESULTS_DIR, env_id, name)
            assert log.completed, f"{preset} runs stored before their {name} search completed"
            expected = log.best_wolf_config()
            assert expected["episodes"] == int(log.rows[log.best_index()]["episodes"])
            for d in runs.dirs:
                assert config_differences(d, expected) == [], d
                checked += 1
    assert checked == 80  # seeds 0-19 of both presets on both envs


def test_the_stored_paper_search_is_the_papers_budget():
    """Whatever its progress, the stored gwo-paper search is 20 x 100, uncapped, seed 0, GWO,
    on the graph engine, and every row is a finished or failed evaluation of it."""
    from reproduce.config import RESULTS_DIR

    for env_id in ("MountainCarContinuous-v0", "RobotArm-v0"):
        log = load_search(RESULTS_DIR, env_id, "gwo-paper")
        if log is None:
            continue
        s = log.settings
        assert (s["wolves"], s["iterations"], s["seed"], s["method"], s["engine"]) == (20, 100, 0, "gwo", "graph")
        assert s["max_episodes"] is None and s["max_time_steps"] is None
        assert len(log.fitness) <= 2000 and all(r["status"] == "ok" or r["status"].startswith("failed")
                                                for r in log.rows)
        assert all(0 <= int(r["wolf"]) < 20 for r in log.rows)
        pairs = [(int(r["iteration"]), int(r["wolf"])) for r in log.rows]
        assert len(set(pairs)) == len(pairs)  # each evaluation once
        if log.completed:  # every one of the 2,000 evaluations recorded, none failed
            assert sorted(pairs) == [(i, w) for i in range(100) for w in range(20)]
            assert all(r["status"] == "ok" for r in log.rows)
            assert log.manifest["best"]["iteration"] is not None


def test_status_reads_a_stored_search_from_its_files(capsys):
    from reproduce.cli import main
    from reproduce.config import RESULTS_DIR

    search = RESULTS_DIR / "search" / "RobotArm-v0" / "gwo-small"
    with open(search / "wolves.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    best = max(rows, key=lambda r: (float(r["fitness"]), -int(r["iteration"]), -int(r["wolf"])))
    assert main(["status", str(search)]) == 0
    out = capsys.readouterr().out
    assert f"{search}: completed" in out
    assert "RobotArm-v0, gwo, 20 wolves x 10 iterations, max episodes 5, max time steps 200, seed 0, gym engine" in out
    assert "evaluations: 200 of 200 (100.0%), 0 failed; iterations done: 10 of 10" in out
    assert f"env steps: {sum(int(r['env_steps']) for r in rows):,}" in out
    assert (f"best: fitness {float(best['fitness']):.3f} (iteration {best['iteration']}, "
            f"wolf {best['wolf']}, seed {best['seed']})") in out
    assert "ETA" not in out  # nothing left


def _cut_back(log, out, keep: int):
    """Copy of the stored search `log` (a SearchLog) in `out`, cut back to its last
    iteration's first `keep` wolves, as a stop then would have left it: state.json is GWO
    replayed from the stored fitness values up to that iteration, the last session interrupted."""
    from optimizer.gwo import GWO

    out.mkdir()
    stored = json.loads((log.path / "state.json").read_text())
    manifest, s, rows = log.manifest, log.settings, log.rows
    fitness = {(int(r["iteration"]), int(r["wolf"])): float(r["fitness"]) for r in rows}
    opt = GWO(np.zeros(len(stored["lower"])), np.ones(len(stored["upper"])), wolves=s["wolves"],
              iterations=s["iterations"], seed=s["seed"])
    last = s["iterations"] - 1
    for it in range(s["iterations"]):
        if it == last:
            cut = opt.state_dict()
        opt.ask()
        opt.tell([fitness[(it, w)] for w in range(s["wolves"])])
    # the replay is the stored search's own optimizer: its final state, to the bit
    assert json.loads(json.dumps(opt.state_dict())) == stored
    (out / "state.json").write_text(json.dumps(cut))
    kept = [r for r in rows if int(r["iteration"]) < last] + [r for r in rows if int(r["iteration"]) == last][:keep]
    with open(out / "wolves.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(log.columns))
        w.writeheader()
        w.writerows(kept)
    manifest["status"] = "interrupted"
    manifest["sessions"][-1].update(status="interrupted", evaluations_run=int(
        manifest["sessions"][-1]["evaluations_run"]) - (len(rows) - len(kept)))
    (out / "search.json").write_text(json.dumps(manifest))
    return manifest, len(kept)


@pytest.mark.parametrize("env_id", ["MountainCarContinuous-v0", "RobotArm-v0"])
def test_status_of_an_unfinished_paper_search_gives_an_eta(capsys, tmp_path, env_id):
    """The stored paper-scale search, cut back to mid-iteration 99 (both have completed):
    status counts what is left and prices it from the wolves already timed."""
    from reproduce.cli import main
    from reproduce.config import RESULTS_DIR
    from reproduce.search.eta.cost import fmt_duration
    from reproduce.search.searchdir import session_seconds

    log = load_search(RESULTS_DIR, env_id, "gwo-paper")
    if log is None:
        pytest.skip(f"no paper-scale search of {env_id} stored")
    manifest, done = _cut_back(log, tmp_path / "cut", keep=7)
    assert main(["status", str(tmp_path / "cut"), "--workers", "2"]) == 0
    out = capsys.readouterr().out
    assert "cut: interrupted (status in search.json)" in out
    assert f"evaluations: {done} of 2000" in out and "iterations done: 99 of 100" in out
    assert "best so far: fitness " in out
    assert "ETA: about " in out and "for the 13 evaluations left with 2 worker(s)" in out
    assert "the iterations not yet asked at the measured cost of the last" in out
    # every session, from search.json, in order: the first start, then each resume
    sessions = manifest["sessions"]
    assert f"  sessions: {len(sessions)}, " in out
    first = sessions[0]
    assert (f"    1. started {first['start_time'][:19].replace('T', ' ')} UTC, "
            f"{fmt_duration(session_seconds(first))}, {first['evaluations_run']} evaluation(s)") in out
    resumed = [line for line in out.splitlines() if line.startswith("    ") and " resumed " in line]
    assert len(resumed) == len(sessions) - 1
    # the cut keeps the stored search's count of evaluations against rows (MountainCar's
    # sixth session trained 8 wolves again after a replaced wolves.csv lost them)
    again = sum(int(x["evaluations_run"]) for x in sessions) - done
    assert (f"{again} were trained again after they were lost" in out) if again else ("note:" not in out)


def test_status_names_the_cpu_each_session_recorded(tmp_path, capsys):
    """Exact re-training of a wolf needs the CPU type of the session that trained it, so
    `reproduce status` shows it where the session recorded one."""
    import shutil

    from reproduce.cli import main
    from reproduce.config import RESULTS_DIR

    search = tmp_path / "s"
    shutil.copytree(RESULTS_DIR / "search" / "RobotArm-v0" / "gwo-small", search)
    manifest = json.loads((search / "search.json").read_text())
    first = {**manifest["sessions"][0], "status": "interrupted"}
    first.pop("machine", None)
    amd = {"vendor": "AuthenticAMD", "model": "AMD EPYC", "simd": ["avx", "avx2", "fma", "sse2"]}
    xeon = {"vendor": "GenuineIntel", "model": "Intel Xeon", "simd": ["avx", "avx2", "avx512f", "sse2"]}
    manifest["sessions"] = [first, {**first, "machine": {"cpu": amd}},
                            {**first, "machine": {"cpu": xeon}, "status": "completed"}]
    (search / "search.json").write_text(json.dumps(manifest))
    assert main(["status", str(search)]) == 0
    lines = [line for line in capsys.readouterr().out.splitlines() if line.startswith("    ")]
    assert lines[0].endswith("interrupted")  # recorded before the CPU record: nothing claimed
    assert lines[1].endswith("interrupted, on AMD EPYC (avx2)")
    assert lines[2].endswith("completed, on Intel Xeon (avx512)")


@pytest.mark.parametrize("counts, first_status, note", [
    ((120, 80), "interrupted", None),
    ((120, 83), "interrupted",
     "note: the sessions ran 203 evaluations for the 200 trained rows of wolves.csv: "
     "3 were trained again after they were lost from it"),
    ((120, 75), "interrupted",
     "note: the sessions ran 195 evaluations, but wolves.csv has 200 trained rows: "
     "5 are not recorded by any session"),
    ((120, 75), KILLED_STATUS,  # as the resumed session marks a killed one's record
     "note: the sessions ran 195 evaluations, but wolves.csv has 200 trained rows: 5 are "
     "session 1's, killed before it recorded them (its count stops at its last completed "
     "iteration)"),
])
def test_status_notes_sessions_that_do_not_add_up_to_the_rows(tmp_path, capsys, counts,
                                                               first_status, note):
    """A stopped search whose sessions ran more evaluations than wolves.csv holds (rows lost
    and trained again, as in the MountainCar paper search's session 6) says so, with the count;
    fewer, it names the killed session that wrote the rows past its count where there is one."""
    import shutil

    from reproduce.cli import main
    from reproduce.config import RESULTS_DIR

    search = tmp_path / "s"
    shutil.copytree(RESULTS_DIR / "search" / "RobotArm-v0" / "gwo-small", search)
    manifest = json.loads((search / "search.json").read_text())
    first = manifest["sessions"][0]
    manifest["sessions"] = [{**first, "evaluations_run": counts[0], "status": first_status},
                            {**first, "evaluations_run": counts[1], "status": "completed"}]
    (search / "search.json").write_text(json.dumps(manifest))
    assert main(["status", str(search)]) == 0
    notes = [line.strip() for line in capsys.readouterr().out.splitlines() if "note:" in line]
    assert notes == ([note] if note else [])


@pytest.mark.parametrize("setup, message", [
    (lambda d: None, "not a search directory: .* has no search.json"),
    (lambda d: (d / "search.json").write_text("{"), "malformed .*search.json"),
])
def test_status_bad_input_is_one_line(tmp_path, capsys, setup, message):
    import re

    from reproduce.cli import main

    setup(tmp_path)
    assert main(["status", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and re.match("error: " + message, err[0])
