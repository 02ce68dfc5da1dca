"""The repo speaks for itself: README, the docs, the generated tables, the code (figure
titles, help texts, comments) and every command's --help name no file or tracker a user
does not have. A team-internal spec file and issue numbers mean nothing to someone who has
only the repository, so each mention must state the fact itself."""

import re
from pathlib import Path

import pytest
from testroot import ROOT

from reproduce.cli import build_parser

#: A mention of the team's spec file or of an issue number.
FOREIGN = re.compile(r"\bSPEC\b|\bSPEC\.md\b|\b[Ii]ssues? #?\d+\b")


def foreign_mentions(text: str) -> list[str]:
    """The lines of `text` that cite the spec file or an issue number."""
    return [line.strip()[:120] for line in text.splitlines() if FOREIGN.search(line)]


@pytest.mark.parametrize("planted", ["see SPEC section 4", "as issue 12 asks", "fixed in Issue 50's round",
                                     "the team's SPEC.md", "issues 38"])
def test_the_check_catches_a_planted_mention(planted):
    assert foreign_mentions(f"fine line\n{planted}\nanother") == [planted]
    assert foreign_mentions("the env's spec.max_episode_steps, 12 issues of a journal") == []


def _texts():
    files = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")),
             *sorted((ROOT / "results" / "tables").glob("*.md"))]
    for package in ("envs", "agents", "optimizer", "reproduce"):
        files += sorted((ROOT / package).rglob("*.py")) + sorted((ROOT / package).rglob("*.toml"))
    return files


@pytest.mark.parametrize("path", _texts(), ids=lambda p: str(p.relative_to(ROOT)))
def test_no_file_a_user_reads_cites_the_spec_or_an_issue(path):
    assert foreign_mentions(path.read_text()) == []


def test_no_help_text_cites_the_spec_or_an_issue():
    parser = build_parser()
    texts = [parser.format_help()] + [sub.format_help() for sub in
                                      parser._subparsers._group_actions[0].choices.values()]
    assert foreign_mentions("\n".join(texts)) == []


def test_the_docs_site_fails_on_a_broken_link_or_anchor(tmp_path):
    """`make docs` (mkdocs --strict, run by `make test`) builds the site as it is, and refuses a
    planted link to a missing page and to a missing anchor."""
    import os
    import shutil
    import subprocess
    import sys

    mkdocs = Path(sys.executable).with_name("mkdocs")

    def build(root):
        return subprocess.run([str(mkdocs), "build", "--strict", "--site-dir", str(tmp_path / "site")],
                              cwd=root, capture_output=True, text=True,
                              env={**os.environ, "NO_MKDOCS_2_WARNING": "1"})

    for planted in ("", "[gone](NO_SUCH_PAGE.md)", "[gone](SEARCH.md#no-such-heading)"):
        root = tmp_path / f"tree{len(planted)}"
        shutil.copytree(ROOT / "docs", root / "docs")
        shutil.copy(ROOT / "mkdocs.yml", root)
        with open(root / "docs" / "index.md", "a") as fh:
            fh.write(f"\n{planted}\n")
        done = build(root)
        assert (done.returncode == 0) == (planted == ""), (planted, done.stderr[-500:])
