"""Golden snapshots of the paper's generated tables: each stored file under results/tables is
byte for byte what its command writes from the stored results. A change of wording or of a
number shows up here; to make one on purpose, run `make artefacts` and commit what it
rewrites."""

import pytest
from testroot import ROOT

from reproduce.cli import main


@pytest.mark.parametrize("name, argv", [
    ("table3.md", ["table3", "--out", "{tmp}"]),
    ("table4.md", ["table4", "--out", "{tmp}"]),
    ("compare.md", ["compare", "--out", "{tmp}/compare.md"]),
])
def test_each_stored_paper_table_is_what_its_command_writes(name, argv, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(ROOT)  # the tables name the tree they read as `results`
    assert main([a.format(tmp=tmp_path) for a in argv] + ["--results", "results"]) == 0
    capsys.readouterr()
    assert (tmp_path / name).read_text() == (ROOT / "results" / "tables" / name).read_text()
