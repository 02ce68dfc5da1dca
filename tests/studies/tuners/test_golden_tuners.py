"""Golden snapshot of tuners.md: the stored file is byte for byte what `reproduce tuners`
writes from the stored searches and held-out runs (`make tuners` rewrites it on purpose)."""

from testroot import ROOT

from reproduce.cli import main


def test_the_stored_tuners_table_is_what_reproduce_tuners_writes(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(ROOT)
    assert main(["tuners", "--results", "results", "--out", str(tmp_path)]) == 0
    capsys.readouterr()
    stored = ROOT / "results" / "tables" / "tuners.md"
    assert (tmp_path / "tuners.md").read_text() == stored.read_text()
