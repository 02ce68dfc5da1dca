"""Markdown for the generated tables: a pipe table and the number format of its cells, shared
by every module that writes results/tables/*.md (tables, evals, compare, tuners)."""

from __future__ import annotations

import math


def fmt(x, digits: int = 1) -> str:
    """`x` with `digits` decimals; "n/a" for a float NaN (a value that is not there)."""
    if isinstance(x, float) and math.isnan(x):
        return "n/a"
    return f"{x:.{digits}f}"


def md_table(header: list[str], body: list[list[str]]) -> str:
    """A Markdown pipe table of `header` and the rows of `body` (cells already text)."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in body]
    return "\n".join(lines) + "\n"
