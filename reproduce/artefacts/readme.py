"""Keep README's excerpt of compare.md equal to compare.md.

README quotes parts of `results/tables/compare.md`: its summary table and the bullet lists
of its sections. Each quoted part sits between two markers that name its source,

    <!-- compare.md: table -->              (a table under the title, before any section)
    <!-- compare.md: ## SECTION HEADING --> (the table rows and "- " lines of that section)
    <!-- /compare.md -->

(with a blank line inside each marker, so that Markdown ends a table before the closing
one), and `refresh_all` rewrites what lies between them from a compare.md text, leaving the rest of
README (its own prose around the excerpt) as it is. `reproduce compare --readme README.md`
calls it after writing compare.md, so the numbers in README are never typed by hand; the
same markers let docs/REPRODUCTION.md quote compare.md's claims table (`--readme` is
repeatable)."""

from __future__ import annotations

import re
from pathlib import Path

from reproduce.config import ConfigError

_OPEN = re.compile(r"^<!-- compare\.md: (.+?) -->$")
_CLOSE = "<!-- /compare.md -->"
TABLE = "table"


def sections(compare_md: str) -> dict[str, str]:
    """What each marker name stands for in a compare.md text: `table` is the lines of a table
    before the first section, `## HEADING` the table and bullet lines of that section."""
    found, current, table = {}, None, []
    for line in compare_md.splitlines():
        if line.startswith("## "):
            current = line
            found[current] = []
        elif current is None and line.startswith("|"):
            table.append(line)
        elif current is not None and line.startswith(("- ", "|")):
            found[current].append(line)
    out = {name: "\n".join(lines) for name, lines in found.items()}
    out[TABLE] = "\n".join(table)
    return out


def _blocks(lines: list[str]) -> list[tuple[int, int, str]]:
    """(opening line index, closing line index, marker name) of each excerpt block."""
    blocks, i = [], 0
    while i < len(lines):
        m = _OPEN.match(lines[i])
        if m:
            try:
                end = lines.index(_CLOSE, i + 1)
            except ValueError:
                raise ConfigError(f"README excerpt '{m.group(1)}' (line {i + 1}) has no "
                                  f"closing {_CLOSE}") from None
            blocks.append((i, end, m.group(1)))
            i = end
        i += 1
    return blocks


def excerpts(readme: str) -> list[tuple[str, str]]:
    """The (marker name, current content) of each excerpt block of a README text."""
    lines = readme.splitlines()
    return [(name, "\n".join(lines[i + 1:end]).strip("\n")) for i, end, name in _blocks(lines)]


def refreshed(readme: str, compare_md: str) -> str:
    """README text with every excerpt block replaced by the compare.md part it names."""
    parts, lines = sections(compare_md), readme.splitlines()
    blocks = _blocks(lines)
    missing = [name for _, _, name in blocks if not parts.get(name)]
    if missing:
        raise ConfigError(f"README quotes compare.md part(s) that compare.md does not have: "
                          f"{', '.join(missing)}")
    out, done = [], 0
    for i, end, name in blocks:  # blank lines inside the markers: Markdown ends the table
        out += [*lines[done:i + 1], "", parts[name], "", _CLOSE]
        done = end + 1
    out += lines[done:]
    return "\n".join(out) + ("\n" if readme.endswith("\n") else "")


def _refreshed_file(path: Path, compare_md: str) -> tuple[str, str]:
    """(current text, refreshed text) of a file with excerpt markers; one-line errors."""
    if not path.is_file():
        raise ConfigError(f"README not found: {path}")
    text = path.read_text()
    if not excerpts(text):
        raise ConfigError(f"{path} has no '<!-- compare.md: ... -->' excerpt markers")
    return text, refreshed(text, compare_md)


def refresh_all(paths, compare_md: str) -> list[tuple[Path, bool]]:
    """Refresh the excerpt blocks of every file in `paths` (README.md, docs/REPRODUCTION.md)
    from `compare_md`: all are checked before any is written, so a bad one changes none.
    Returns (path, changed) for each."""
    plans = [(Path(p), *_refreshed_file(Path(p), compare_md)) for p in paths]
    for path, old, new in plans:
        if new != old:
            path.write_text(new)
    return [(path, new != old) for path, old, new in plans]
