"""`reproduce verify` re-executes a run and catches a tampered CSV; artefact commands' errors."""

import csv
import json
import math
from pathlib import Path

import pytest
from testroot import DATA, ROOT

from reproduce.cli import main


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("verify") / "robot"
    assert main(["train", "--env", "RobotArm-v0", "--preset", "ddpg", "--episodes", "3",
                 "--time-steps", "25", "--set", "batch_size=16", "--seed", "4", "--quiet",
                 "--out", str(out)]) == 0
    return out


def test_verify_passes_on_an_untouched_run(short_run, capsys):
    assert main(["verify", str(short_run), "--episodes", "2"]) == 0
    assert "2 episodes" in capsys.readouterr().out


def _rewrite_csv(path: Path, change_rows) -> None:
    """Read a CSV's rows, let `change_rows` edit them in place, and write them back."""
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    change_rows(rows)
    with open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)


def _edit_csv(path: Path, edits: dict) -> None:
    """Change cells of episodes.csv: edits maps (episode, column) to a function of its value."""
    def change_rows(rows):
        for (k, column), change in edits.items():
            rows[k][column] = repr(change(float(rows[k][column])))
    _rewrite_csv(path, change_rows)


def test_verify_fails_on_a_tampered_csv(short_run, tmp_path, capsys):
    import shutil

    copy = tmp_path / "tampered"
    shutil.copytree(short_run, copy)
    _edit_csv(copy / "episodes.csv", {(1, "return"): lambda x: x + 1.0})  # one better than it was
    assert main(["verify", str(copy), "--episodes", "3"]) == 1
    err = capsys.readouterr().err
    assert "episode 1, column return" in err


def test_artefact_commands_report_missing_results(tmp_path, capsys):
    assert main(["table3", "--results", str(tmp_path / "none")]) == 2
    assert "results directory not found" in capsys.readouterr().err
    assert main(["figures", "--results", str(tmp_path), "--out", str(tmp_path / "f")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no stored runs" in err
    assert main(["verify", str(tmp_path)]) == 2
    assert "has no run.json" in capsys.readouterr().err


def test_relative_difference_by_hand():
    from reproduce.run.verify import relative_difference

    assert relative_difference("0.25", "0.25") == 0.0
    assert relative_difference("2.0", "-2.0") == 2.0  # |2 - (-2)| / 2
    assert relative_difference("0.13535151784445582", "0.13535152968948072") == pytest.approx(8.75e-8, rel=1e-2)
    assert relative_difference("0.0", "-0.0") == 0.0  # equal numbers, other texts
    assert relative_difference("500", "499") == math.inf  # integers (steps, flags) must be equal
    assert relative_difference("nan", "nan") == 0.0 and relative_difference("nan", "1.0") == math.inf
    assert relative_difference("1.0", "") == math.inf


def test_verify_on_another_cpu_type_allows_float32_rounding_in_episode_0_only(short_run, tmp_path,
                                                                               monkeypatch, capsys):
    """The short run was made here, so here its rows must be identical. Episode 0 nudged by
    1e-7 relative (float32 rounding) and episode 2 by 1% (rounding grown by training): a
    mismatch on this CPU; on another CPU type a pass that says it is not identical; with
    --exact a mismatch again. Episode 0 off by 1e-3 fails everywhere."""
    import shutil

    import reproduce.run.verify as verify

    manifest = json.loads((short_run / "run.json").read_text())
    assert manifest["machine"]["cpu"] == verify.cpu()
    nudged = tmp_path / "nudged"
    shutil.copytree(short_run, nudged)
    _edit_csv(nudged / "episodes.csv", {(0, "actor_loss"): lambda x: x * (1 + 1e-7),
                                         (2, "critic_loss"): lambda x: x * 1.01})
    assert main(["verify", str(nudged)]) == 1
    err = capsys.readouterr().err
    assert "episode 0, column actor_loss" in err and "on the CPU type that made it" in err

    other = {"vendor": "OtherVendor", "model": "Other CPU", "simd": ["avx512f", "sse2"]}
    monkeypatch.setattr(verify, "cpu", lambda: other)
    assert main(["verify", str(short_run)]) == 0  # identical rows are identical anywhere
    assert "3 episodes" in capsys.readouterr().out
    assert main(["verify", str(nudged)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("verified: episode 0 of") and "within float32 rounding" in out
    assert "not identical (largest relative difference 1.0e-07" in out
    assert "episodes 1-2 differ by up to 9.9e-03 relative" in out  # 0.01 / 1.01
    assert "this is Other CPU (OtherVendor; avx512f sse2)" in out
    assert main(["verify", str(nudged), "--exact"]) == 1
    capsys.readouterr()
    far = tmp_path / "far"
    shutil.copytree(short_run, far)
    _edit_csv(far / "episodes.csv", {(0, "critic_loss"): lambda x: x * (1 + 1e-3)})
    assert main(["verify", str(far)]) == 1
    err = capsys.readouterr().err
    assert "episode 0, column critic_loss differs by 0.001 relative, beyond float32 rounding" in err


STORED_RUNS = ROOT / "results" / "runs"


@pytest.mark.parametrize("run", ["RobotArm-v0/ddpg/seed0", "MountainCarContinuous-v0/ddpg-gwo-paper/seed2",
                                 "RobotArm-v0/ddpg-gwo/seed12"])  # the last: a seed of the 20-seed rerun
def test_verify_passes_on_stored_runs(run, capsys):
    """Stored runs re-execute identically on the CPU type that made them and within float32
    rounding elsewhere (the runs stored before CPU records count as elsewhere)."""
    from reproduce.run.manifest import cpu

    run_dir = STORED_RUNS / run
    assert main(["verify", str(run_dir), "--episodes", "2"]) == 0
    out = capsys.readouterr().out
    recorded = json.loads((run_dir / "run.json").read_text())["machine"].get("cpu")
    assert "identical (wall time aside)" in out or (
        recorded != cpu() and "within float32 rounding" in out), out


def test_verify_catches_a_tampered_stored_run_on_any_cpu(tmp_path, capsys):
    """A stored run with episode 0's return one better than it was fails, whether or not
    this is the CPU type that made it."""
    import shutil

    copy = tmp_path / "run"
    shutil.copytree(STORED_RUNS / "RobotArm-v0" / "ddpg" / "seed0", copy)
    _edit_csv(copy / "episodes.csv", {(0, "return"): lambda x: x + 1.0})
    assert main(["verify", str(copy), "--episodes", "1"]) == 1
    assert "episode 0, column return" in capsys.readouterr().err


# ------------------------------------------------------------------ a stored search's wolf
STORED_SEARCH = ROOT / "results" / "search" / "RobotArm-v0" / "gwo-small"


def test_verify_retrains_a_stored_search_wolf(capsys):
    """Wolf 3 of iteration 0 of the stored small-budget GWO search (gym engine, 5 episodes
    of <= 200 steps) re-trains to exactly its recorded fitness."""
    assert main(["verify", str(STORED_SEARCH), "--wolf", "0:3"]) == 0
    captured = capsys.readouterr()
    assert captured.out.startswith("verified: iteration 0, wolf 3")
    # identical on the CPU type that made it (unrecorded), else within float32 rounding
    assert "identical to wolves.csv" in captured.out or "within float32 rounding" in captured.out
    with open(STORED_SEARCH / "wolves.csv", newline="") as fh:
        row = next(r for r in csv.DictReader(fh) if (r["iteration"], r["wolf"]) == ("0", "3"))
    # before the re-training, one line says which wolf and how big it is
    assert captured.err.splitlines()[0] == (
        f"re-training iteration 0, wolf 3 of {STORED_SEARCH}: {row['episodes_used']} episodes, "
        f"{int(row['env_steps']):,} env steps on the gym engine (it took "
        f"{float(row['wall_s']):.0f} s in the search) ...")


def _search_with_fitness(tmp_path, change):
    """A copy of the stored small search with wolf 0:3's fitness changed by `change`."""
    import shutil

    copy = tmp_path / "search"
    shutil.copytree(STORED_SEARCH, copy)

    def change_rows(rows):
        for row in rows:
            if (row["iteration"], row["wolf"]) == ("0", "3"):
                row["fitness"] = repr(change(float(row["fitness"])))
    _rewrite_csv(copy / "wolves.csv", change_rows)
    return copy


def test_verify_fails_on_a_tampered_search_row(tmp_path, capsys):
    copy = _search_with_fitness(tmp_path, lambda fitness: fitness + 0.5)
    assert main(["verify", str(copy), "--wolf", "0:3"]) == 1
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith("re-training iteration 0, wolf 3")
    assert err[-1].startswith("MISMATCH: iteration 0, wolf 3") and "fitness stored" in err[-1]


def _session(n, cpu=None, backend="local"):
    return {"evaluations_run": n, "backend": backend, "machine": {"cpu": cpu} if cpu else {}}


# rows in wolves.csv order: iteration 0 asked by session A (its config error first), the
# rest of iteration 1 by an unrecorded session, one wolf by a Ray session, iteration 2 by B
CPU_A = {"vendor": "V", "model": "A", "simd": ["avx2"]}
CPU_B = {"vendor": "V", "model": "B", "simd": ["avx512f"]}
ROWS = {(0, 2): "failed: ConfigError: bad", (0, 0): "ok", (0, 1): "ok",
        (1, 1): "failed: ConfigError: bad", (1, 0): "ok", (1, 2): "ok", (2, 0): "ok",
        (2, 1): "failed: NaN"}
SESSIONS = [_session(2, CPU_A), _session(1), _session(0, CPU_B), _session(1, CPU_A, "ray"),
            _session(2, CPU_B)]


def test_wolf_cpus_follow_the_sessions_evaluation_counts():
    from reproduce.search.searchdir import KILLED_STATUS
    from reproduce.search.verify import wolf_cpus

    rows = {k: {"status": v} for k, v in ROWS.items()}
    made = wolf_cpus({"sessions": SESSIONS}, rows)
    assert made == {(0, 2): CPU_A, (0, 0): CPU_A, (0, 1): CPU_A,  # session A
                    (1, 1): None, (1, 0): None,  # the unrecorded session (B's ran nothing)
                    (1, 2): None,  # Ray records the driver's CPU, not the worker's
                    (2, 0): CPU_B, (2, 1): CPU_B}
    assert list(made) == list(rows)
    # a session killed before its count was written: the counts miss rows, no CPU is known
    short = [*SESSIONS[:-1], _session(1, CPU_B)]
    assert wolf_cpus({"sessions": short}, rows) == dict.fromkeys(rows)
    assert wolf_cpus({}, rows) == dict.fromkeys(rows)
    # the same record while it runs (its count lags to its last completed iteration): the
    # rows beyond the counts are the running session's own
    running = [*SESSIONS[:-1], {**_session(1, CPU_B), "status": "running"}]
    assert wolf_cpus({"sessions": running}, rows) == made
    # an earlier session killed hard, then resumed: its count stopped at its last completed
    # iteration, and the resumed search kept the rows of its unfinished one, so the rows
    # beyond the counts are the killed session's (here the Ray one's: (2, 0) is no longer B's)
    killed = [*SESSIONS[:-2], {**_session(0, CPU_A, "ray"), "status": KILLED_STATUS},
              _session(1, CPU_B)]
    assert wolf_cpus({"sessions": killed}, rows) == {**made, (2, 0): None}
    # two unfinished records: the extra rows cannot be shared out, no CPU is known ...
    both = [*killed[:-1], {**_session(1, CPU_B), "status": "running"}]
    assert wolf_cpus({"sessions": both}, rows) == dict.fromkeys(rows)
    # ... unless every session recorded the same CPU on the local backend
    alike = [{**_session(1, CPU_A), "status": KILLED_STATUS}, {**_session(2, CPU_A), "status": "running"}]
    assert wolf_cpus({"sessions": alike}, rows) == dict.fromkeys(rows, CPU_A)


def test_random_draws_among_the_wolves_trained_on_this_cpu_type():
    from reproduce.search.verify import _pick, wolf_cpus

    rows = {k: {"status": v} for k, v in ROWS.items()}
    made = wolf_cpus({"sessions": SESSIONS}, rows)
    picks = {_pick(rows, "random", Path("w.csv"), made, CPU_A) for _ in range(40)}
    assert {k for k, _ in picks} == {(0, 0), (0, 1)}  # A's evaluated wolves (40 draws miss one: p ~ 2e-12)
    assert {how for _, how in picks} == {
        "drawn from the 2 of 5 evaluated wolves trained on this CPU type, A (V; avx2)"}
    # B trained one evaluated wolf (its other failed); C none, so from all 5
    assert _pick(rows, "random", Path("w.csv"), made, CPU_B) == (
        (2, 0), "drawn from the 1 of 5 evaluated wolves trained on this CPU type, B (V; avx512f)")
    cpu_c = {**CPU_B, "model": "C"}
    picks = {_pick(rows, "random", Path("w.csv"), made, cpu_c) for _ in range(200)}
    assert {k for k, _ in picks} == {(0, 0), (0, 1), (1, 0), (1, 2), (2, 0)}
    assert {how for _, how in picks} == {
        "drawn from all 5 evaluated wolves: the search recorded none trained on this CPU type, C (V; avx512f)"}
    assert _pick(rows, "1:0", Path("w.csv"), made, CPU_A) == ((1, 0), "")


def test_verify_wolf_allows_float32_rounding_only_off_the_search_cpu(tmp_path, monkeypatch, capsys):
    """A fitness nudged by 1e-7 relative passes on a CPU type the search did not record
    (the stored small search predates CPU records), saying it is not identical; it fails
    with --exact, and where the search's sessions all recorded this CPU."""
    import reproduce.search.verify as verify

    copy = _search_with_fitness(tmp_path, lambda fitness: fitness * (1 + 1e-7))
    assert main(["verify", str(copy), "--wolf", "0:3"]) == 0
    out = capsys.readouterr().out
    assert "within float32 rounding, not identical (1.0e-07 relative" in out and "an unrecorded CPU" in out
    assert main(["verify", str(copy), "--wolf", "0:3", "--exact"]) == 1
    capsys.readouterr()
    monkeypatch.setattr(verify, "wolf_cpus", lambda manifest, rows: dict.fromkeys(rows, verify.cpu()))
    assert main(["verify", str(copy), "--wolf", "0:3"]) == 1
    assert "on the CPU type that made it" in capsys.readouterr().err.splitlines()[-1]


@pytest.mark.parametrize("args, message", [
    (["--wolf", "3-7"], "--wolf must be ITERATION:WOLF"),
    (["--wolf", "99:0"], "no row for iteration 99, wolf 0"),
])
def test_verify_search_bad_wolf(args, message, capsys):
    assert main(["verify", str(STORED_SEARCH), *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and message in err[0]


def test_verify_wolf_needs_a_search_dir(short_run, capsys):
    assert main(["verify", str(short_run), "--wolf", "0:0"]) == 2
    assert "--wolf needs a search directory" in capsys.readouterr().err


# ------------------------------------------------------------------ the engine stays the same
ENGINE_REFERENCE = DATA / "engine_reference"


@pytest.mark.parametrize("env_id", ["MountainCarContinuous-v0", "RobotArm-v0"])
def test_graph_engine_wolves_keep_their_fitness(env_id, capsys):
    """Three graph-engine wolves per env, trained by the code before the layout, agent and
    search-throughput changes (commit a9afdbc, recorded in the reference's search.json;
    3 episodes x 120 steps each), re-train to exactly the same fitness now."""
    for wolf in range(3):
        assert main(["verify", str(ENGINE_REFERENCE / env_id), "--wolf", f"0:{wolf}"]) == 0
        out = capsys.readouterr().out
        # the reference did not record its CPU: identical on the CPU type that made it,
        # within float32 rounding (and the same env steps) on another
        assert "identical to wolves.csv" in out or ("within float32 rounding" in out
                                                    and "an unrecorded CPU" in out), out
