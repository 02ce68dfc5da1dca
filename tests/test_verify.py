"""`reproduce verify` re-executes a run and catches a tampered CSV; artefact commands' errors."""

import csv
from pathlib import Path

import pytest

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


def test_verify_fails_on_a_tampered_csv(short_run, tmp_path, capsys):
    import shutil

    copy = tmp_path / "tampered"
    shutil.copytree(short_run, copy)
    lines = (copy / "episodes.csv").read_text().splitlines()
    fields = lines[2].split(",")
    fields[1] = repr(float(fields[1]) + 1.0)  # episode 1's return, one better than it was
    lines[2] = ",".join(fields)
    (copy / "episodes.csv").write_text("\n".join(lines) + "\n")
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


@pytest.mark.parametrize("run", ["RobotArm-v0/ddpg/seed0", "MountainCarContinuous-v0/ddpg-gwo-paper/seed2"])
def test_verify_passes_on_stored_runs(run, capsys):
    from pathlib import Path

    run_dir = Path(__file__).resolve().parent.parent / "results" / "runs" / run
    assert main(["verify", str(run_dir), "--episodes", "2"]) == 0
    assert "identical" in capsys.readouterr().out


# ------------------------------------------------------------------ a stored search's wolf
STORED_SEARCH = Path(__file__).resolve().parent.parent / "results" / "search" / "RobotArm-v0" / "gwo-small"


def test_verify_retrains_a_stored_search_wolf(capsys):
    """Wolf 3 of iteration 0 of the stored small-budget GWO search (gym engine, 5 episodes
    of <= 200 steps) re-trains to exactly its recorded fitness."""
    assert main(["verify", str(STORED_SEARCH), "--wolf", "0:3"]) == 0
    captured = capsys.readouterr()
    assert captured.out.startswith("verified: iteration 0, wolf 3") and "identical to wolves.csv" in captured.out
    with open(STORED_SEARCH / "wolves.csv", newline="") as fh:
        row = next(r for r in csv.DictReader(fh) if (r["iteration"], r["wolf"]) == ("0", "3"))
    # before the re-training, one line says which wolf and how big it is
    assert captured.err.splitlines()[0] == (
        f"re-training iteration 0, wolf 3 of {STORED_SEARCH}: {row['episodes_used']} episodes, "
        f"{int(row['env_steps']):,} env steps on the gym engine (it took "
        f"{float(row['wall_s']):.0f} s in the search) ...")


def test_verify_fails_on_a_tampered_search_row(tmp_path, capsys):
    import shutil

    copy = tmp_path / "search"
    shutil.copytree(STORED_SEARCH, copy)
    with open(copy / "wolves.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    fields = list(rows[0])
    for row in rows:
        if (row["iteration"], row["wolf"]) == ("0", "3"):
            row["fitness"] = repr(float(row["fitness"]) + 0.5)
    with open(copy / "wolves.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=fields, lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
    assert main(["verify", str(copy), "--wolf", "0:3"]) == 1
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith("re-training iteration 0, wolf 3")
    assert err[-1].startswith("MISMATCH: iteration 0, wolf 3") and "fitness stored" in err[-1]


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
ENGINE_REFERENCE = Path(__file__).resolve().parent / "data" / "engine_reference"


@pytest.mark.parametrize("env_id", ["MountainCarContinuous-v0", "RobotArm-v0"])
def test_graph_engine_wolves_keep_their_fitness(env_id, capsys):
    """Three graph-engine wolves per env, trained by the code before the layout, agent and
    search-throughput changes (commit a9afdbc, recorded in the reference's search.json;
    3 episodes x 120 steps each), re-train to exactly the same fitness now."""
    for wolf in range(3):
        assert main(["verify", str(ENGINE_REFERENCE / env_id), "--wolf", f"0:{wolf}"]) == 0
        assert "identical to wolves.csv" in capsys.readouterr().out
