"""`reproduce verify` re-executes a run and catches a tampered CSV; artefact commands' errors."""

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
