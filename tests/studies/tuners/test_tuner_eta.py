"""What the tuner study has left, and how long it takes (reproduce/studies/tuners/eta.py and
`reproduce rerun --estimate --stages tuners,tuner-runs`), on a hand-built tree whose every
cost is worked out below."""

import csv
import json
from dataclasses import replace

from reproduce.search.searchdir import fmt_value
from reproduce.studies.tuners.plan import PAPER_OBS_20M, ROUNDS, searches, selections

# two kinds, search seeds 0 and 1, held-out seeds 100 and 101, budget 300 env steps
PLAN = replace(PAPER_OBS_20M, search_seeds=(0, 1), held_out_seeds=(100, 101), budget_env_steps=300,
               variants=(("random", None, "train"), ("tpe", None, "eval")),
               selections=(("random", "eval_return"),))


def _completed_search(root, s, rows, sessions_s):
    """A completed search of `rows` (fitness, eval_return, wall_s), 100 env steps each, whose
    sessions lasted `sessions_s` seconds each."""
    from optimizer.space import SearchSpace
    from reproduce.search.wolf import base_config

    space = SearchSpace.load()
    out = s.search_dir(root)
    out.mkdir(parents=True)
    sessions = [{"start_time": "2026-12-13T21:00:00+00:00",
                 "end_time": f"2026-12-13T21:{seconds // 60:02d}:{seconds % 60:02d}+00:00"}
                for seconds in sessions_s]
    settings = {"space": space.to_dict(), "max_episodes": None, "max_time_steps": None}
    (out / "search.json").write_text(json.dumps({
        "status": "completed", "settings": settings, "sessions": sessions,
        "base_config": {"values": base_config(s.env_id)[0]}}))
    hp = space.decode_population([[0.5] * space.dims])[0]
    with open(out / "wolves.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["iteration", "wolf", *space.names, "fitness", "status", "env_steps", "eval_return", "wall_s"])
        for k, (fitness, eval_return, wall) in enumerate(rows):
            w.writerow([0, k, *(fmt_value(hp[n]) for n in space.names), fitness, "ok", 100, eval_return, wall])


def test_each_search_and_held_out_run_left_is_timed_by_its_own_record_or_its_kinds(tmp_path, monkeypatch):
    from reproduce import pipeline
    from reproduce.studies.tuners import eta

    random0, tpe0, random1, tpe1 = searches(PLAN)
    by_eval0, by_eval1 = selections(PLAN)
    # random-s0: completed in 10 + 5 min; its best wolf by fitness trained in 60 s, by eval_return in 40 s
    _completed_search(tmp_path, random0, [(1.0, 5.0, 40.0), (3.0, 2.0, 60.0), (0.5, 1.0, 80.0)], (600, 300))
    run = random0.runs_dir(tmp_path) / "seed100"  # one held-out run trained already
    run.mkdir(parents=True)
    (run / "run.json").write_text(json.dumps({"status": "completed", "wall_s": 55.0}))
    random1.search_dir(tmp_path).mkdir(parents=True)  # random-s1: started; its ETA is `reproduce status`'s
    (random1.search_dir(tmp_path) / "search.json").write_text("{}")
    tpe1.search_dir(tmp_path).mkdir(parents=True)  # tpe-eval-s1: started, no finished wolf: no ETA of its own
    (tpe1.search_dir(tmp_path) / "search.json").write_text("{}")
    asked = []
    monkeypatch.setattr(eta, "seconds_left", lambda d, workers: asked.append((d, workers)) or (
        123.0 if d == random1.search_dir(tmp_path) else None))

    (state,) = eta.study_state(tmp_path, [PLAN])
    assert asked == [(random1.search_dir(tmp_path), 1), (tpe1.search_dir(tmp_path), 1)]
    assert (state.searches, state.searches_done, state.runs, state.runs_done) == (4, 1, 12, 1)
    searches_left = [(j.label.split()[1], j.seconds) for j in state.jobs if j.stage == "tuners"]
    # tpe-eval has no completed search: the env's completed ones at the budget, random-s0's 900 s
    assert searches_left == [(tpe0.key, 900.0), (random1.key, 123.0), (tpe1.key, 900.0)]
    assert state.jobs[0].basis.startswith("no completed search of its kind: the mean of the 1 completed on its env")
    # tpe-eval-s1 falls back on the same mean as a search not started, and says why
    assert state.jobs[2].basis.startswith("started, no finished wolf to time it by: no completed search of its kind")
    runs_left = [(j.label.split()[1], j.label.split()[-1], j.seconds) for j in state.jobs if j.stage == "tuner-runs"]
    # chosen so far: random-s0's 60 s and random-by-eval-s0's 40 s; every other config at their mean, 50 s
    assert runs_left == [(random0.runs_key, "101", 60.0),
                         *[(s.runs_key, seed, 50.0) for s in (tpe0, random1, tpe1) for seed in ("100", "101")],
                         (by_eval0.runs_key, "100", 40.0), (by_eval0.runs_key, "101", 40.0),
                         (by_eval1.runs_key, "100", 50.0), (by_eval1.runs_key, "101", 50.0)]

    lines = pipeline.tuner_estimate_lines(tmp_path, 2, ["tuners", "tuner-runs"], [PLAN])
    # in order to the first free of 2 workers: 900 | 123 + 900 -> 1023 s; the 11 runs -> 290 s
    # (60 | 50, 50 | 50, 50 | 50, 50 | 40, 40 | 50, 50: the workers end at 290 and 250)
    assert "    3 search(es) left: 0:17:03 on 2 workers" in lines[2]
    assert "   11 held-out run(s) left: 0:04:50 on 2 workers" in lines[6]
    assert lines[-1].startswith("  total      0:21:53,")
    assert lines[1].endswith("1 of 4 searches completed, 1 of 12 held-out runs trained")


def test_an_estimate_of_the_tuner_stages_alone_prints_only_what_the_tuner_study_has_left(tmp_path, capsys):
    from reproduce.cli import main

    assert main(["rerun", "--results", str(tmp_path), "--estimate", "--stages", "tuners", "--workers", "2"]) == 0
    out = capsys.readouterr().out
    n = sum(1 for plan in ROUNDS for s in searches(plan) if not s.stored)
    assert n == 18 + 12 + 2 + 18 + 3
    assert "rerun from an empty tree" not in out and "held-out run(s) left" not in out
    assert f"tuners       {n} search(es) left: 0:00:00 on 2 workers; {n} untimed and left out" in out
    assert not any(tmp_path.iterdir())  # runs and writes nothing
    assert main(["rerun", "--results", str(tmp_path), "--estimate", "--workers", "2"]) == 0
    out = capsys.readouterr().out  # the default stages: no tuner study
    assert "rerun from an empty tree" in out and "tuner study" not in out


def test_held_out_runs_of_a_round_with_no_chosen_config_are_timed_by_the_studys_trained_runs_on_their_env(tmp_path):
    from reproduce.studies.tuners import eta

    # a second round on the same env whose searches have not started: nothing of it is chosen
    other = replace(PLAN, directory="other-round", variants=(("random", None, "train"),), selections=())
    random0 = searches(PLAN)[0]
    for seed, wall in ((100, 50.0), (101, 70.0)):  # two of the first round's held-out runs trained
        run = random0.runs_dir(tmp_path) / f"seed{seed}"
        run.mkdir(parents=True)
        (run / "run.json").write_text(json.dumps({"status": "completed", "wall_s": wall}))
    unfinished = searches(PLAN)[1].runs_dir(tmp_path) / "seed100"  # a run not completed counts for nothing
    unfinished.mkdir(parents=True)
    (unfinished / "run.json").write_text(json.dumps({"status": "running", "wall_s": 1000.0}))

    first, second = eta.study_state(tmp_path, [PLAN, other])
    second_runs = [j for j in second.jobs if j.stage == "tuner-runs"]
    assert len(second_runs) == 2 * 2 and {j.seconds for j in second_runs} == {60.0}  # (50 + 70) / 2
    assert second_runs[0].basis == ("no config of the round chosen yet: the mean of the study's 2 "
                                    "trained held-out run(s) on its env")
    # the first round has no chosen config either: its own untrained runs get the same mean
    assert {j.seconds for j in first.jobs if j.stage == "tuner-runs"} == {60.0}
    # with no trained run on the env, nothing to time them by
    (none,) = eta.study_state(tmp_path, [replace(other, envs=("MountainCarContinuous-v0",))])
    assert {j.seconds for j in none.jobs if j.stage == "tuner-runs"} == {None}
