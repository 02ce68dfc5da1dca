"""Tests of `reproduce search --method tpe` (optimizer/tpe.py and the driver's batches): the
pruning thresholds are what Optuna's MedianPruner decides; a tiny TPE search prunes some
wolves, records them, never makes one the best, and gives the same wolves.csv with 1 and 2
workers and after a kill -9 and --resume; a batch asked but never recorded (a kill during
the ask) is asked again identically; `verify` and `status` read a TPE search.

The tiny search: MountainCarContinuous-v0 (gym engine), 5 wolves x 4 batches, each wolf at
most 3 episodes of 20 steps, stopped by --budget-env-steps 650 after 3 batches: batches 0
and 1 spend 300 env steps each (no pruning yet: the pruner needs 10 complete trials), so
batch 2 starts (600 < 650) and is judged against them, and batch 3 does not.
"""

import csv
import fcntl
import json
import math
import os
import shutil
from pathlib import Path

import numpy as np
import optuna
import pytest
from optuna.trial import TrialState
from searchproc import kill_after_rows

from optimizer.tpe import (
    N_STARTUP_TRIALS,
    REPORTS,
    TPESearch,
    median_thresholds,
    pruned_at,
    report_episodes,
    warmup_steps,
)
from reproduce.cli import main
from reproduce.search.searchdir import best_row

ENV = "MountainCarContinuous-v0"
TINY = ["--method", "tpe", "--wolves", "5", "--iterations", "4", "--max-episodes", "3",
        "--max-time-steps", "20", "--budget-env-steps", "650", "--seed", "7", "--engine", "gym"]


def tpe_search(out, *extra):
    return main(["search", "--env", ENV, *TINY, "--out", str(out), "--quiet", *extra])


def read_rows(out):
    with open(Path(out) / "wolves.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def without_wall(rows):
    return {(int(r["iteration"]), int(r["wolf"])): {c: v for c, v in r.items() if c not in ("wall_s", "eval_s")}
            for r in rows}


def finished_trials(journal):
    """(number, state, params, value, intermediate values) of the study's COMPLETE and PRUNED
    trials: what a resumed search must share with an uninterrupted one."""
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    study = optuna.load_study(study_name="search",
                              storage=JournalStorage(JournalFileBackend(str(journal))))
    return [(t.state.name, t.params, t.value, dict(t.intermediate_values))
            for t in study.get_trials(states=(TrialState.COMPLETE, TrialState.PRUNED))]


@pytest.fixture(scope="session")
def reference(tmp_path_factory):
    """The uninterrupted tiny TPE search, 2 workers: built once per test session, shared by
    the xdist workers (the first one to take the lock builds it)."""
    root = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        root = root.parent
    target = root / "tpe-reference"
    with open(root / "tpe-reference.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (target / "done").exists():
            if target.exists():
                shutil.rmtree(target)
            assert tpe_search(target / "search", "--workers", "2") == 0
            (target / "done").write_text("ok\n")
    return target / "search"


# ------------------------------------------------------------------ the pruning rule


def _optuna_first_pruned_step(study, pruner, trial_number, values):
    """Report `values` one step at a time to a RUNNING trial of `study` and return the first
    step at which optuna's MedianPruner.prune says prune (None: never)."""
    trial = optuna.trial.Trial(study, study.get_trials(deepcopy=False)[trial_number]._trial_id)
    for step, value in enumerate(values, start=1):
        trial.report(value, step)
        frozen = study.get_trials(deepcopy=False)[trial_number]
        if pruner.prune(study, frozen):
            return step
    return None


@pytest.mark.filterwarnings("ignore:All-NaN slice:RuntimeWarning")
@pytest.mark.parametrize("n_complete", [4, 9, 10, 14])
def test_thresholds_prune_exactly_where_optunas_median_pruner_does(n_complete):
    """Earlier trials (COMPLETE ones with all or some steps, PRUNED ones, which the pruner
    ignores) in an in-memory study; for many report sequences of a new trial, the first step
    `pruned_at` prunes at, from `median_thresholds` of the COMPLETE trials, is the first step
    at which optuna's MedianPruner(10, a third of the reports) prunes, never before."""
    rng = np.random.default_rng(n_complete)
    pruner = optuna.pruners.MedianPruner(n_startup_trials=N_STARTUP_TRIALS,
                                         n_warmup_steps=warmup_steps(REPORTS))
    study = optuna.create_study(direction="maximize", pruner=pruner,
                                sampler=optuna.samplers.RandomSampler(seed=0))
    complete = []
    for k in range(n_complete + 3):
        trial = study.ask()
        last = REPORTS if k % 4 else int(rng.integers(4, REPORTS))  # some stop early
        values = {s: float(rng.normal()) for s in range(1, last + 1) if not (k == 2 and s == 7)}
        for step, value in values.items():
            trial.report(value, step)
        if k < n_complete:
            study.tell(trial, values[max(values)])
            complete.append(values)
        else:
            study.tell(trial, state=TrialState.PRUNED)
    thresholds = median_thresholds(complete)
    if n_complete < N_STARTUP_TRIALS:
        assert thresholds == [None] * REPORTS
    else:
        assert thresholds[:warmup_steps(REPORTS) - 1] == [None] * (warmup_steps(REPORTS) - 1)
        assert all(t is not None for t in thresholds[warmup_steps(REPORTS) - 1:])
    judged = pruned = 0
    for case in range(40):
        values = list(rng.normal(scale=1.2, size=REPORTS) + rng.normal(scale=0.5))
        if case == 0:
            values = [float("nan")] * REPORTS  # a nan best is pruned once judged
        number = study.ask().number
        expected = _optuna_first_pruned_step(study, pruner, number, values)
        assert pruned_at(values, thresholds) == expected, (values, thresholds)
        study.tell(number, state=TrialState.FAIL)  # out of the way of the next case
        judged += 1
        pruned += expected is not None
    if n_complete >= N_STARTUP_TRIALS:
        assert 0 < pruned < judged  # the cases exercise both outcomes


def test_report_steps_every_tenth_of_the_episodes():
    assert report_episodes(100) == [10, 20, 30, 40, 50, 60, 70, 80, 90, 100]
    assert report_episodes(15) == [2, 3, 5, 6, 8, 9, 11, 12, 14, 15]
    assert report_episodes(3) == [1, 1, 1, 2, 2, 2, 3, 3, 3, 3]
    assert warmup_steps(10) == 3


def test_tpe_thresholds_come_from_earlier_batches_as_the_study_decides(tmp_path):
    """TPESearch.thresholds() for a batch equals what MedianPruner decides on the search's
    own study while the batch runs (its own trials RUNNING, earlier batches told)."""
    opt = TPESearch(dims=3, wolves=6, iterations=3, seed=1)
    opt.open(tmp_path, create=True)
    rng = np.random.default_rng(5)
    for _ in range(2):  # two batches: 12 trials, one failed, one pruned, 10 complete
        opt.ask()
        statuses = ["ok"] * 6
        for w in range(6):
            opt.report(w, list(rng.normal(size=REPORTS)))
        if opt.iteration == 1:
            statuses[2], statuses[4] = "pruned", "failed: x"
        opt.tell(rng.normal(size=6), statuses)
    opt.ask()
    thresholds = opt.thresholds()
    assert thresholds[warmup_steps() - 1] is not None
    study = opt._study
    for w in range(6):
        values = list(rng.normal(scale=1.5, size=REPORTS))
        number = opt._trials[2][w]
        assert pruned_at(values, thresholds) == _optuna_first_pruned_step(
            study, study.pruner, number, values)


# ------------------------------------------------------------------ the tiny search


def test_tiny_tpe_search_prunes_records_and_never_picks_a_pruned_best(reference):
    out = reference
    rows = read_rows(out)
    assert sorted(p.name for p in out.iterdir()) == ["best.toml", "optuna.journal", "search.json",
                                                     "state.json", "wolves.csv"]
    assert sorted(without_wall(rows)) == [(b, w) for b in range(3) for w in range(5)]
    m = json.loads((out / "search.json").read_text())
    assert m["status"] == "completed" and m["settings"]["method"] == "tpe"
    assert m["iterations_done"] == 3 and m["budget_env_steps"]["reached"] is True
    pruned = [r for r in rows if r["status"] == "pruned"]
    assert pruned, "the tiny search must prune at least one wolf of its last batch"
    assert all(r["iteration"] == "2" for r in pruned)  # batches 0-1 are the pruner's start-up
    for r in pruned:  # stopped early: fewer episodes, the env steps it really used
        assert int(r["episodes_used"]) < 3 and int(r["env_steps"]) == 20 * int(r["episodes_used"])
        assert math.isfinite(float(r["fitness"]))
    assert m["evaluations_pruned"] == len(pruned) and m["evaluations_failed"] == 0
    # batch 0 is TPE's random start-up; batches are sampled, not repeated
    assert len({r["critic_lr"] for r in rows}) == 15
    # the study: trials in batch order, each row's fitness its trial's value
    trials = finished_trials(out / "optuna.journal")
    assert [t[0] for t in trials] == ["PRUNED" if r["status"] == "pruned" else "COMPLETE"
                                      for r in sorted(rows, key=lambda r: (int(r["iteration"]),
                                                                           int(r["wolf"])))]
    # a pruned wolf is never the best, even where its fitness so far is the highest
    table = {(int(r["iteration"]), int(r["wolf"])): {**r, "fitness": float(r["fitness"])}
             for r in rows}
    best = best_row(table)
    assert best["status"] == "ok" and m["best"]["fitness"] == best["fitness"]
    key = next(iter(k for k, r in table.items() if r["status"] == "pruned"))
    table[key] = {**table[key], "fitness": 1e9}
    assert best_row(table)["fitness"] == best["fitness"]


def test_tpe_search_with_1_worker_gives_the_same_wolves_csv(reference, tmp_path):
    out = tmp_path / "one"
    assert tpe_search(out, "--workers", "1") == 0
    assert without_wall(read_rows(out)) == without_wall(read_rows(reference))
    assert (out / "best.toml").read_text() == (reference / "best.toml").read_text()
    assert finished_trials(out / "optuna.journal") == finished_trials(reference / "optuna.journal")


def test_tpe_search_killed_mid_batch_resumes_to_the_same_wolves_csv(reference, tmp_path):
    out = tmp_path / "killed"
    done, err = kill_after_rows(["search", "--env", ENV, *TINY, "--workers", "1", "--out", str(out),
                                 "--quiet"], out, rows=7, timeout=240)  # inside batch 1
    assert 7 <= done < 10, f"the kill missed batch 1 ({done} rows)\n{err}"
    assert json.loads((out / "state.json").read_text())["iteration"] == 1
    assert tpe_search(out, "--resume", "--workers", "2") == 0
    assert without_wall(read_rows(out)) == without_wall(read_rows(reference))
    assert (out / "best.toml").read_text() == (reference / "best.toml").read_text()
    assert finished_trials(out / "optuna.journal") == finished_trials(reference / "optuna.journal")
    sessions = json.loads((out / "search.json").read_text())["sessions"]
    assert sessions[0]["status"].startswith("stopped without a word")
    assert sessions[1]["status"] == "completed"
    # resuming the finished search changes nothing
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.name != "search.json"}
    assert tpe_search(out, "--resume") == 0
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.name != "search.json"} == before


def test_a_batch_asked_but_never_recorded_is_asked_again_identically(tmp_path):
    """A kill during an ask leaves trials in the journal that state.json never recorded:
    reopened from the state, the search marks them FAIL (so the constant liar ignores them),
    restores the sampler's random states, and asks the same batch again."""
    opt = TPESearch(dims=4, wolves=6, iterations=4, seed=3)
    assert opt.open(tmp_path, create=True) == [] and (tmp_path / "optuna.journal").is_file()
    for b in range(2):  # 12 told trials: batch 2 is TPE's, not the start-up's
        opt.ask()
        opt.tell(np.arange(6.0) * (b + 1), ["ok"] * 6)
    saved = json.loads(json.dumps(opt.state_dict()))
    asked = opt.ask()  # the "killed" ask: its trials exist, the state never saw them
    again = TPESearch.from_state(saved)
    notes = again.open(tmp_path, create=False)
    assert any("6 trial(s)" in n and "marked FAIL" in n for n in notes), notes
    np.testing.assert_array_equal(again.ask(), asked)
    states = [t.state for t in again._study.get_trials()]
    assert states.count(TrialState.FAIL) == 6 and states.count(TrialState.RUNNING) == 6


def test_a_journal_cut_by_a_kill_is_repaired_on_open(tmp_path):
    journal = tmp_path / "optuna.journal"
    opt = TPESearch(dims=2, wolves=2, iterations=2, seed=0)
    opt.open(tmp_path, create=True)
    opt.ask()
    saved = json.loads(json.dumps(opt.state_dict()))
    with open(journal, "ab") as fh:
        fh.write(b'{"op_code": 5, "worker_id": "x", "trial_id": 0, "step"')  # killed mid-line
    Path(str(journal) + ".lock").symlink_to(journal)  # a lock left by the killed writer
    again = TPESearch.from_state(saved)
    notes = again.open(tmp_path, create=False)
    assert any("unfinished last line" in n for n in notes) and any("removed" in n for n in notes)
    again.report(0, [1.0, 2.0])
    again.tell([1.0, 2.0], ["ok", "ok"])
    assert journal.read_bytes().endswith(b"\n")


def test_verify_and_status_read_a_tpe_search(reference, capsys):
    rows = read_rows(reference)
    pruned = next(r for r in rows if r["status"] == "pruned")
    capsys.readouterr()
    # a pruned wolf re-trains the episodes it trained before it stopped, to the same fitness
    assert main(["verify", str(reference), "--wolf",
                 f"{pruned['iteration']}:{pruned['wolf']}"]) == 0
    assert "identical to wolves.csv" in capsys.readouterr().out
    assert main(["verify", str(reference), "--wolf", "random"]) == 0
    assert "identical to wolves.csv" in capsys.readouterr().out
    assert main(["status", str(reference)]) == 0
    out = capsys.readouterr().out
    n = sum(r["status"] == "pruned" for r in rows)
    assert f"evaluations: 15 of 20 (75.0%), 0 failed, {n} pruned; iterations done: 3 of 4" in out
    spent = sum(int(r["env_steps"]) for r in rows)
    assert f"env-step budget: 650 (--budget-env-steps); the iterations done spent {spent:,}: " \
           "reached, no iteration starts" in out
    assert "ETA" not in out


@pytest.mark.parametrize("engine", ["gym", "graph"])
def test_a_pruned_wolf_trains_exactly_to_its_stop_with_either_engine(engine):
    """A wolf of 6 episodes reports after episodes 1, 2, 2, 3, 3, 4, 5, 5, 6, 6; a threshold
    no return reaches at step 3 prunes it after episode 2: it trains 2 episodes (the graph
    engine trains up to 4 per XLA call, so it must cut its calls at the stops), and its
    fitness and env steps are those of the same wolf trained for 2 episodes. Reports that
    prune nothing leave the wolf's training exactly as without them."""
    from dataclasses import replace

    from reproduce.search.wolf import WolfTask, base_config, evaluate_wolf, wolf_config

    env_id = "RobotArm-v0"
    hp = {"episodes": 6, "time_steps": 20, "batch_size": 8, "memory_size": 1000,
          "actor_layers": [8, 8], "critic_layers": [8, 8]}
    cfg = wolf_config(hp, base_config(env_id)[0])
    task = WolfTask(env_id=env_id, engine=engine, config=cfg, seed=11)
    thresholds = [None, None, math.inf] + [None] * (REPORTS - 3)
    pruned = evaluate_wolf(replace(task, reports=REPORTS, thresholds=thresholds))
    short = evaluate_wolf(replace(task, config={**cfg, "episodes": 2}))
    assert pruned["status"] == "pruned" and pruned["episodes"] == 2
    assert (pruned["fitness"], pruned["env_steps"]) == (short["fitness"], short["env_steps"]) \
        and short["env_steps"] == 40
    assert len(pruned["reports"]) == 3 and pruned["reports"][-1] == pruned["fitness"]
    judged = evaluate_wolf(replace(task, reports=REPORTS, thresholds=[None] * REPORTS))
    plain = evaluate_wolf(task)
    assert judged["status"] == plain["status"] == "ok" and judged["episodes"] == 6
    assert (judged["fitness"], judged["env_steps"]) == (plain["fitness"], plain["env_steps"])
    assert len(judged["reports"]) == REPORTS and judged["reports"][-1] == plain["fitness"]


def test_the_graph_engine_trains_no_episode_past_a_stop():
    """Its XLA calls run up to 4 episodes each; cut at the stops, a wolf taken to its second
    episode has trained exactly 2 (the env steps it reports are the ones it used)."""
    from agents.engines import make_engine
    from reproduce.search.wolf import _train_to_stops, base_config, wolf_config

    cfg = wolf_config({"episodes": 6, "time_steps": 20, "batch_size": 8, "memory_size": 1000,
                       "actor_layers": [8, 8], "critic_layers": [8, 8]},
                      base_config("RobotArm-v0")[0])
    engine = make_engine("graph", "RobotArm-v0", cfg, 11)
    engine.compile()
    assert engine.episodes_per_call > 2
    results = _train_to_stops(engine, 6, report_episodes(6))
    taken = [next(results), next(results)]
    assert engine.episode == 2 and sum(r.steps for r in taken) == 40
    rest = list(results)
    assert len(rest) == 4 and engine.episode == 6


def test_gwo_random_search_and_tpe_answer_the_drivers_interface_alike(tmp_path):
    """The driver runs every optimizer through one surface: new over the unit cube, open its
    files, ask, the batch's pruning, report, tell with statuses, and the positions pending
    without asking. A box search keeps no files and prunes nothing; TPE keeps its journal,
    judges wolves by thresholds from earlier batches, and saves its state after an ask."""
    from optimizer.gwo import GWO
    from optimizer.random_search import RandomSearch

    lower, upper = np.zeros(3), np.ones(3)
    for cls in (GWO, RandomSearch, TPESearch):
        d = tmp_path / cls.__name__
        d.mkdir()
        opt = cls.new(lower, upper, 4, 3, 7)
        assert opt.open(d, create=True) == []
        assert sorted(p.name for p in d.iterdir() if not p.name.endswith(".lock")) == list(cls.FILES)
        pending = opt.pending_positions()
        assert pending.shape == (4, 3) and np.all((pending >= 0) & (pending <= 1))
        assert opt.batch_drawn is (cls is not TPESearch)
        positions = opt.ask()
        assert opt.batch_drawn
        np.testing.assert_array_equal(opt.pending_positions(), positions)
        pruning = opt.pruning()
        assert (pruning is None) is (not cls.PRUNES)
        if cls.PRUNES:
            assert pruning["reports"] == REPORTS and len(pruning["thresholds"]) == REPORTS
        for w in range(4):
            opt.report(w, [0.5] * REPORTS)
        opt.tell(np.arange(4.0), ["ok", "ok", "pruned", "failed: x"])
        assert opt.iteration == 1
        assert cls.ASK_CHANGES_STATE is (cls is TPESearch)
    with pytest.raises(ValueError, match="unit cube"):
        TPESearch.new(lower, 2 * upper, 4, 3, 7)


def test_a_study_held_in_memory_asks_what_a_journal_backed_one_asks(tmp_path):
    """open(None): the same batches, fitness for fitness, as the study in a journal, and no
    file; only a new search can live in memory."""
    on_disk, in_memory = (TPESearch(dims=3, wolves=5, iterations=4, seed=9) for _ in range(2))
    on_disk.open(tmp_path, create=True)
    assert in_memory.open(None, create=True) == []
    for _ in range(4):  # past the start-up trials: TPE's own proposals too
        x = on_disk.ask()
        np.testing.assert_array_equal(in_memory.ask(), x)
        fitness = -((x - 0.3) ** 2).sum(axis=1)
        on_disk.tell(fitness, ["ok"] * 5)
        in_memory.tell(fitness, ["ok"] * 5)
    assert list(tmp_path.iterdir()) == [tmp_path / "optuna.journal"]
    with pytest.raises(ValueError, match="starts new"):
        TPESearch.from_state(on_disk.state_dict()).open(None, create=True)
