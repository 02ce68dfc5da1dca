"""Markdown for the generated tables: a pipe table, the number format of its cells and a list
in prose ("a, b and c"), shared by every module that writes results/tables/*.md (tables,
evals, compare, tuners, and the sentences of recommendation and paper_claim)."""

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


def and_list(items) -> str:
    """The items (text) as prose: "a", "a and b", "a, b and c"."""
    items = list(items)
    return ", ".join(items[:-1]) + " and " + items[-1] if len(items) > 1 else items[0]
