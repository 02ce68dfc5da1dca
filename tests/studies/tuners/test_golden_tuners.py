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


def test_reproduction_quotes_the_stored_tuners_md_exactly():
    from reproduce.report.readme import excerpts, sections

    parts = sections((ROOT / "results" / "tables" / "tuners.md").read_text())
    quoted = excerpts((ROOT / "docs" / "REPRODUCTION.md").read_text(), "tuners.md")
    assert [name for name, _ in quoted] == ["## Verdicts (the paper's own 2DRobot at 20 M env steps)",
                                            "## What the round answers", "## Verdicts (3 trainings per wolf)"]
    for name, text in quoted:
        assert text and text == parts[name], f"docs/REPRODUCTION.md's excerpt '{name}' is stale: make tuners"


def test_tuners_readme_refreshes_its_excerpts_and_a_bad_file_changes_none(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(ROOT)
    good, bad = tmp_path / "doc.md", tmp_path / "plain.md"
    good.write_text("Own prose.\n\n<!-- tuners.md: ## What the round answers -->\n- stale line\n"
                    "<!-- /tuners.md -->\nEnd.\n")
    bad.write_text("No markers here.\n")
    argv = ["tuners", "--results", "results", "--out", str(tmp_path / "tables")]
    assert main([*argv, "--readme", str(good), "--readme", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"error: {bad} has no '<!-- tuners.md: ... -->' excerpt markers"]
    assert "- stale line" in good.read_text() and bad.read_text() == "No markers here.\n"

    assert main([*argv, "--readme", str(good)]) == 0
    assert f"refreshed: {good}'s excerpts" in capsys.readouterr().out
    from reproduce.report.readme import sections

    text = good.read_text()
    answers = sections((tmp_path / "tables" / "tuners.md").read_text())["## What the round answers"]
    assert "stale line" not in text and text.startswith("Own prose.\n") and text.endswith("End.\n")
    assert answers.startswith("- **Is GWO why DDPG learns") and f"\n\n{answers}\n\n" in text
