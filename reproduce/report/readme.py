"""Keep README's excerpts of generated tables equal to those tables.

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
repeatable). Another generated table is quoted the same way under its own name
(`<!-- importance.md: ## Findings -->`, refreshed by `reproduce importance --readme`):
every function takes the source's name, and a refresh from one source leaves the other
sources' excerpts as they are."""

from __future__ import annotations

import re
from pathlib import Path

from reproduce.config import ConfigError

COMPARE = "compare.md"
TABLE = "table"


def _open(source: str):
    return re.compile(rf"^<!-- {re.escape(source)}: (.+?) -->$")


def _close(source: str) -> str:
    return f"<!-- /{source} -->"


def sections(compare_md: str) -> dict[str, str]:
    """What each marker name stands for in a compare.md (or other source) text: `table` is the lines of a table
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


def _blocks(lines: list[str], source: str = COMPARE) -> list[tuple[int, int, str]]:
    """(opening line index, closing line index, marker name) of each excerpt block of
    `source`."""
    blocks, i, opening, closing = [], 0, _open(source), _close(source)
    while i < len(lines):
        m = opening.match(lines[i])
        if m:
            try:
                end = lines.index(closing, i + 1)
            except ValueError:
                raise ConfigError(f"README excerpt '{m.group(1)}' (line {i + 1}) has no "
                                  f"closing {closing}") from None
            blocks.append((i, end, m.group(1)))
            i = end
        i += 1
    return blocks


def excerpts(readme: str, source: str = COMPARE) -> list[tuple[str, str]]:
    """The (marker name, current content) of each excerpt block of `source` in a README text."""
    lines = readme.splitlines()
    return [(name, "\n".join(lines[i + 1:end]).strip("\n"))
            for i, end, name in _blocks(lines, source)]


def refreshed(readme: str, compare_md: str, source: str = COMPARE) -> str:
    """README text with every excerpt block of `source` replaced by the part of
    `compare_md` (that source's text) it names."""
    parts, lines = sections(compare_md), readme.splitlines()
    blocks = _blocks(lines, source)
    missing = [name for _, _, name in blocks if not parts.get(name)]
    if missing:
        raise ConfigError(f"README quotes {source} part(s) that {source} does not have: "
                          f"{', '.join(missing)}")
    out, done = [], 0
    for i, end, name in blocks:  # blank lines inside the markers: Markdown ends the table
        out += [*lines[done:i + 1], "", parts[name], "", _close(source)]
        done = end + 1
    out += lines[done:]
    return "\n".join(out) + ("\n" if readme.endswith("\n") else "")


def _refreshed_file(path: Path, compare_md: str, source: str) -> tuple[str, str]:
    """(current text, refreshed text) of a file with excerpt markers; one-line errors."""
    if not path.is_file():
        raise ConfigError(f"README not found: {path}")
    text = path.read_text()
    if not excerpts(text, source):
        raise ConfigError(f"{path} has no '<!-- {source}: ... -->' excerpt markers")
    return text, refreshed(text, compare_md, source)


def refresh_all(paths, compare_md: str, source: str = COMPARE) -> list[tuple[Path, bool]]:
    """Refresh the excerpt blocks of `source` in every file in `paths` (README.md,
    docs/REPRODUCTION.md) from `compare_md`, that source's text: all are checked before any
    is written, so a bad one changes none. Returns (path, changed) for each."""
    plans = [(Path(p), *_refreshed_file(Path(p), compare_md, source)) for p in paths]
    for path, old, new in plans:
        if new != old:
            path.write_text(new)
    return [(path, new != old) for path, old, new in plans]
