"""Searches stored by earlier versions of this code resume under this one."""

import csv
import json
import shutil

import pytest
from testroot import DATA

from reproduce.cli import main
from reproduce.run.manifest import cpu
from reproduce.run.verify import FLOAT32_RTOL, relative_difference
from reproduce.search.searchdir import parse_cpu

STORED = DATA / "interrupted"
TIMINGS = ("wall_s", "eval_s", "cpu")  # what may differ between two trainings of one wolf
RETURNS = ("fitness", "train_return", "eval_return")


def _rows(path) -> dict:
    with open(path, newline="") as fh:
        return {(r["iteration"], r["wolf"]): r for r in csv.DictReader(fh)}


@pytest.mark.parametrize("method", ["gwo", "random", "tpe"])
def test_a_search_killed_under_earlier_code_resumes_to_its_uninterrupted_rows(method, tmp_path):
    """tests/data/interrupted/<method>: a MountainCar search of 3 wolves x 3 iterations (2
    episodes of 30 steps each, gym engine, seed 11) that an earlier version of this code (the
    commit its search.json records) wrote and SIGKILL stopped after 4 of its 9 rows, beside
    that search's uninterrupted wolves.csv, made by the same code. Resumed now, it trains the
    5 missing wolves to the uninterrupted rows: every column identical on the CPU type that
    made them; on another, the returns within float32 rounding."""
    out = tmp_path / method
    shutil.copytree(STORED / method, out)
    session = json.loads((out / "search.json").read_text())["sessions"][0]
    assert session["status"] == "running" and not session["git"]["dirty"]  # killed, not stopped
    assert len(_rows(out / "wolves.csv")) == 4
    assert main(["search", "--env", "MountainCarContinuous-v0", "--out", str(out), "--resume",
                 "--quiet"]) == 0
    got, want = _rows(out / "wolves.csv"), _rows(STORED / f"{method}-uninterrupted.csv")
    assert sorted(got) == sorted(want) and len(got) == 9
    same_cpu = all(parse_cpu(r["cpu"]) == cpu() for r in want.values())
    for key, row in want.items():
        for column, value in row.items():
            if column in TIMINGS:
                continue
            if same_cpu or column not in RETURNS:
                assert got[key][column] == value, (key, column)
            else:
                assert relative_difference(value, got[key][column]) <= FLOAT32_RTOL, (key, column)
    assert json.loads((out / "search.json").read_text())["status"] == "completed"
