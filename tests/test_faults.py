"""Faults a long campaign meets, injected: two writers on one directory, a full disk and an
I/O error on a chosen write (simulated in-process by patching the write path), kill -9
during a weights save, damaged and malformed files, repeated rows from an unlocked double
resume, and another results tree read by the artefact commands. Each gets one `error:`
line and its exit status, and what was stored before is byte-identical afterwards (or,
for a search, resumes to the rows of an uninterrupted one)."""

import csv
import errno
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from testroot import ROOT

from reproduce.cli import main
from reproduce.config import RESULTS_DIR
from reproduce.run.lock import WriterLock, lock_holder

ENV = "RobotArm-v0"
TRAIN = ["train", "--env", ENV, "--preset", "ddpg", "--episodes", "2", "--time-steps", "20",
         "--engine", "gym", "--quiet"]
SEARCH = ["search", "--env", ENV, "--method", "random", "--wolves", "2", "--iterations", "3",
          "--max-episodes", "2", "--max-time-steps", "25", "--seed", "9", "--engine", "gym",
          "--fitness-episodes", "1", "--quiet"]
STORED_RUN = RESULTS_DIR / "runs" / ENV / "ddpg-gwo" / "seed5"


def _files(path: Path) -> dict:
    return {p.relative_to(path): p.read_bytes() for p in sorted(path.rglob("*")) if p.is_file()}


def _one_error(capsys, code, rc, *fragments) -> str:
    err = capsys.readouterr().err
    assert rc == code, err
    assert len(err.strip().splitlines()) == 1 and err.startswith("error: "), err
    assert "Traceback" not in err
    for fragment in fragments:
        assert fragment in err, err
    return err


def _rows(out: Path) -> dict:
    with open(out / "wolves.csv", newline="") as fh:
        return {(r["iteration"], r["wolf"]): {k: v for k, v in r.items() if k not in ("wall_s", "eval_s")}
                for r in csv.DictReader(fh)}


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted tiny random search (one worker)."""
    out = tmp_path_factory.mktemp("faults") / "reference"
    assert main([*SEARCH, "--workers", "1", "--out", str(out)]) == 0
    return out


@pytest.fixture()
def run_copy(tmp_path):
    out = tmp_path / "run"
    shutil.copytree(STORED_RUN, out)
    return out


# ------------------------------------------------------------------ one writer per directory


def test_a_second_writer_is_refused_with_the_holders_pid_and_changes_nothing(reference, run_copy, tmp_path,
                                                                          capsys):
    search = tmp_path / "search"
    shutil.copytree(reference, search)
    stored = {d: _files(d) for d in (search, run_copy)}
    pid = str(os.getpid())
    with WriterLock(search), WriterLock(run_copy):
        assert lock_holder(search)[0] == os.getpid()
        rc = main([*SEARCH, "--out", str(search), "--resume"])
        _one_error(capsys, 2, rc, f"{search} is being written by pid {pid}", "one writer per directory")
        rc = main([*TRAIN, "--out", str(run_copy), "--force"])
        _one_error(capsys, 2, rc, f"{run_copy} is being written by pid {pid}")
        rc = main(["evaluate", str(run_copy), "--force", "--episodes", "1", "--quiet"])
        _one_error(capsys, 2, rc, f"{run_copy} is being written by pid {pid}")
        # readers need no lock: status and an evaluation written elsewhere go on
        assert main(["status", str(search)]) == 0
        assert main(["evaluate", str(run_copy), "--episodes", "1", "--quiet",
                     "--out", str(tmp_path / "elsewhere.csv")]) == 0
    assert {d: _files(d) for d in (search, run_copy)} == stored
    with WriterLock(tmp_path):
        rc = main(["rerun", "--results", str(tmp_path), "--stages", "evaluate"])
        _one_error(capsys, 2, rc, f"{tmp_path} is being written by pid {pid}")


def test_two_concurrent_resumes_one_runs_the_other_exits_2_and_the_rows_are_an_uninterrupted_runs(
        reference, tmp_path):
    from searchproc import kill_after_rows

    out = tmp_path / "s"
    args = [*SEARCH, "--workers", "1", "--out", str(out)]
    done, err = kill_after_rows(args, out, rows=1)
    assert 1 <= done < 6, err
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    first = subprocess.Popen([sys.executable, "-m", "reproduce", *args, "--resume"], cwd=ROOT, env=env,
                             stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while lock_holder(out) is None and first.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    second = subprocess.run([sys.executable, "-m", "reproduce", *args, "--resume"], cwd=ROOT, env=env,
                            capture_output=True, text=True)
    assert first.wait(timeout=300) == 0, first.stderr.read()
    assert second.returncode == 2, second.stderr
    lines = second.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {out} is being written by pid {first.pid}: ")
    assert "reproduce search" in lines[0]
    assert _rows(out) == _rows(reference)


def test_repeated_identical_rows_are_dropped_on_resume_and_different_ones_refused(reference, tmp_path,
                                                                                 capsys):
    """The footprint of an unlocked double resume: every row of iteration 1 twice (timings
    apart). A resume keeps the first copies and says so; rows that disagree are refused
    with both lines named, and nothing changes."""
    out = tmp_path / "doubled"
    shutil.copytree(reference, out)
    lines = (out / "wolves.csv").read_text().splitlines(keepends=True)
    header = next(csv.reader([lines[0]]))
    wall = header.index("wall_s")
    again = []
    for line in lines[1:]:
        fields = next(csv.reader([line]))
        if fields[0] == "1":
            fields[wall] = "99.0"  # trained twice: only its seconds differ
            again.append(_quote(fields))
    (out / "wolves.csv").write_text("".join(lines) + "".join(again))
    rc = main(["status", str(out)])
    _one_error(capsys, 2, rc, "has two rows for iteration 1, wolf ", "removes copies that are identical")
    assert main([*SEARCH, "--out", str(out), "--resume"]) == 0
    assert "removed 2 repeated row(s)" in capsys.readouterr().err
    assert (out / "wolves.csv").read_text() == "".join(lines)
    # a copy that disagrees in a number other than a timing
    fields = next(csv.reader([lines[-1]]))
    fields[header.index("fitness")] = "123.0"
    (out / "wolves.csv").write_text("".join(lines) + _quote(fields))
    before = _files(out)
    rc = main([*SEARCH, "--out", str(out), "--resume"])
    _one_error(capsys, 2, rc, f"two different rows for iteration {fields[0]}, wolf {fields[1]}",
               f"(lines {len(lines)} and {len(lines) + 1})")
    assert _files(out) == before


def _quote(fields) -> str:
    """One wolves.csv line of these cells, as the search writes it (searchdir.row_line)."""
    from reproduce.search.searchdir import row_line

    return row_line(list(range(len(fields))), dict(enumerate(fields)))


# ------------------------------------------------------------------ a full disk, an I/O error


def _h5_full(*args, **kwargs):
    raise RuntimeError("Unable to synchronously create dataset (file write failed: time = Thu Dec 24, "
                       "filename = 'actor.weights.h5', errno = 28, error message = 'No space left on device')")


def test_a_full_disk_while_saving_the_weights_fails_the_run_in_one_line(tmp_path, capsys, monkeypatch):
    from agents.engines import GymEngine

    out = tmp_path / "run"
    monkeypatch.setattr(GymEngine, "save", _h5_full)
    rc = main([*TRAIN, "--out", str(out)])
    _one_error(capsys, 1, rc, f"{out}/{{actor,critic}}.weights.h5: No space left on device")
    manifest = json.loads((out / "run.json").read_text())
    assert manifest["status"] == f"failed: {out}/{{actor,critic}}.weights.h5: No space left on device"
    assert sorted(p.name for p in out.iterdir()) == ["config.toml", "episodes.csv", "run.json"]
    rc = main(["evaluate", str(out), "--quiet"])
    _one_error(capsys, 2, rc, f"{out} did not finish: its run.json says failed")


def test_when_run_json_cannot_be_written_either_evaluate_and_verify_refuse_the_run(tmp_path, capsys,
                                                                                  monkeypatch):
    from agents.engines import GymEngine
    from reproduce.run import train

    out = tmp_path / "run"
    real = train.write_json_atomic
    calls = []

    def second_fails(path, data):
        calls.append(path)
        if len(calls) > 1:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        real(path, data)

    monkeypatch.setattr(GymEngine, "save", _h5_full)
    monkeypatch.setattr(train, "write_json_atomic", second_fails)
    rc = main([*TRAIN, "--out", str(out)])
    _one_error(capsys, 1, rc, "No space left on device")
    assert json.loads((out / "run.json").read_text())["status"] == "running"
    monkeypatch.undo()
    for cmd in (["evaluate", str(out), "--quiet"], ["verify", str(out)]):
        rc = main(cmd)
        _one_error(capsys, 2, rc, f"{out} did not finish: its run.json still says running")


@pytest.mark.parametrize("fault", [errno.ENOSPC, errno.EIO])
def test_a_search_whose_write_fails_stops_in_one_line_and_resumes_to_the_uninterrupted_rows(
        reference, tmp_path, capsys, monkeypatch, fault):
    """ENOSPC on the 3rd wolves.csv append, EIO on state.json after the first iteration: one
    line naming the file and the error, exit 1; with the space back, a resume ends with the
    uninterrupted search's rows and best.toml."""
    from reproduce.search import driver

    out = tmp_path / "s"
    if fault == errno.ENOSPC:
        real, calls = driver._append, []

        def append(fh, columns, row, rows, names):
            calls.append(1)
            if len(calls) == 3:
                fh.write("0,1,2")  # part of the line reached the disk
                fh.flush()
                raise OSError(fault, os.strerror(fault), fh.name)
            real(fh, columns, row, rows, names)

        monkeypatch.setattr(driver, "_append", append)
        where = f"{out / 'wolves.csv'}: No space left on device"
    else:
        real_json, seen = driver.write_json_atomic, []

        def write_json(path, data):
            if Path(path).name == "state.json":
                seen.append(1)
                if len(seen) == 2:  # the first is the new search's; the second ends iteration 0
                    raise OSError(fault, os.strerror(fault), str(path))
            real_json(path, data)

        monkeypatch.setattr(driver, "write_json_atomic", write_json)
        where = f"{out / 'state.json'}: Input/output error"
    rc = main([*SEARCH, "--workers", "1", "--out", str(out)])
    _one_error(capsys, 1, rc, where)
    assert json.loads((out / "search.json").read_text())["status"] == "failed"
    monkeypatch.undo()
    assert main([*SEARCH, "--workers", "1", "--out", str(out), "--resume"]) == 0
    assert _rows(out) == _rows(reference)
    assert (out / "best.toml").read_text() == (reference / "best.toml").read_text()


def test_an_atomic_write_that_fails_leaves_the_old_file_and_no_temporary(tmp_path, monkeypatch):
    from reproduce.run import manifest

    path = tmp_path / "state.json"
    path.write_text('{"old": true}\n')

    def full(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(manifest.os, "fsync", full)
    with pytest.raises(OSError) as caught:
        manifest.write_json_atomic(path, {"new": True})
    assert caught.value.errno == errno.ENOSPC and caught.value.filename == str(path)
    assert path.read_text() == '{"old": true}\n' and sorted(p.name for p in tmp_path.iterdir()) == ["state.json"]


# ------------------------------------------------------------------ kill -9 during a weights save


def test_kill_9_during_the_weights_save_leaves_no_partial_weights_under_their_names(tmp_path, capsys):
    out = tmp_path / "run"
    code = (
        "import os, signal, sys\n"
        "from agents.engines import GymEngine\n"
        "real = GymEngine.save\n"
        "def save(self, directory):\n"
        "    real(self, directory)\n"
        "    p = os.path.join(directory, 'actor.weights.h5')\n"
        "    os.truncate(p, os.path.getsize(p) // 2)  # half of it written\n"
        "    os.kill(os.getpid(), signal.SIGKILL)\n"
        "GymEngine.save = save\n"
        "from reproduce.cli import main\n"
        f"sys.exit(main({[*TRAIN, '--out', str(out)]!r}))\n")
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert done.returncode == -9, done.stderr
    assert not (out / "actor.weights.h5").exists() and not (out / "critic.weights.h5").exists()
    assert json.loads((out / "run.json").read_text())["status"] == "running"
    rc = main(["evaluate", str(out), "--quiet"])
    _one_error(capsys, 2, rc, "did not finish: its run.json still says running")
    assert main([*TRAIN, "--out", str(out), "--force"]) == 0  # trained again, it is whole
    assert sorted(p.name for p in out.iterdir()) == ["actor.weights.h5", "config.toml", "critic.weights.h5",
                                                     "episodes.csv", "run.json"]


# ------------------------------------------------------------------ damaged and malformed files


def test_a_truncated_weights_file_gets_one_line_and_nothing_is_overwritten(run_copy, capsys):
    weights = run_copy / "actor.weights.h5"
    weights.write_bytes(weights.read_bytes()[:2000])
    before = _files(run_copy)
    rc = main(["evaluate", str(run_copy), "--force", "--quiet"])
    _one_error(capsys, 2, rc, f"{weights}: cannot read the weights, the file is damaged or incomplete")
    assert _files(run_copy) == before


def test_an_existing_eval_csv_points_to_out_first(run_copy, capsys):
    rc = main(["evaluate", str(run_copy), "--episodes", "1"])
    _one_error(capsys, 2, rc, "eval.csv exists; write elsewhere with --out PATH")


@pytest.mark.parametrize("damage,command,message", [
    ("wolves-line", "status", "wolves.csv line 3 is malformed"),
    ("wolves-line", "resume", "wolves.csv line 3 is malformed"),
    ("search-json", "status", "malformed"),
    ("search-json", "resume", "search.json is not a search manifest; cannot resume"),
    ("state-json", "resume", "state.json: cannot restore the optimizer"),
    ("state-json", "status", "state.json: cannot restore the optimizer"),
], ids=lambda v: v if isinstance(v, str) and len(v) < 14 else None)
def test_damaged_search_files_get_one_line_and_nothing_is_overwritten(reference, tmp_path, capsys, damage,
                                                                      command, message):
    out = tmp_path / "s"
    shutil.copytree(reference, out)
    if damage == "wolves-line":  # a line cut short in the middle of the file
        lines = (out / "wolves.csv").read_text().splitlines(keepends=True)
        lines[2] = lines[2][:40] + "\n"
        (out / "wolves.csv").write_text("".join(lines))
    else:
        name = "search.json" if damage == "search-json" else "state.json"
        text = (out / name).read_text()
        (out / name).write_text(text[: len(text) // 2])
    before = _files(out)
    argv = ["status", str(out)] if command == "status" else [*SEARCH, "--out", str(out), "--resume"]
    rc = main(argv)
    _one_error(capsys, 2, rc, message)
    assert _files(out) == before


def test_an_eval_csv_with_a_missing_column_gets_one_line(tmp_path):
    from reproduce.results.evals import read_eval
    from reproduce.results.tree import ResultsError

    run = tmp_path / "run"
    shutil.copytree(STORED_RUN, run)
    rows = (run / "eval.csv").read_text().splitlines()
    assert rows[0].split(",")[2] == "return"
    (run / "eval.csv").write_text("\n".join(",".join(r.split(",")[:2] + r.split(",")[3:]) for r in rows) + "\n")
    with pytest.raises(ResultsError, match=r"malformed .*eval.csv: no column 'return'"):
        read_eval(run)


# ------------------------------------------------------------------ another results tree


def test_another_results_tree_gets_its_figures_under_itself(tmp_path):
    from reproduce.config import figures_dir

    assert figures_dir(RESULTS_DIR) in (Path("figures"), RESULTS_DIR.parent / "figures")
    assert figures_dir(tmp_path / "copy") == tmp_path / "copy" / "figures"


def test_figures_of_a_copy_of_the_stored_results_leave_the_stored_figures_alone(tmp_path, capsys):
    copy = tmp_path / "results"
    shutil.copytree(RESULTS_DIR, copy)
    stored = _files(RESULTS_DIR.parent / "figures")
    assert main(["figures", "--results", str(copy)]) == 0
    written = [line.split(" ", 1)[1] for line in capsys.readouterr().out.splitlines() if line.startswith("wrote ")]
    assert written and all(Path(p).parent == copy / "figures" for p in written)
    assert (copy / "figures" / "fig8.png").stat().st_size > 10_000
    assert _files(RESULTS_DIR.parent / "figures") == stored
