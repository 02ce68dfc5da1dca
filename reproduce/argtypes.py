"""argparse value types and options shared by the subcommands (seeds, positive counts, a results
tree to read)."""

from __future__ import annotations

import argparse


def seed(text: str) -> int:
    """A random seed: an integer in [0, 2**32)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"seed must be an integer, got {text!r}") from None
    if not 0 <= value < 2**32:
        raise argparse.ArgumentTypeError(f"seed must be in [0, 2**32), got {value}")
    return value


def count(text: str) -> int:
    """A positive integer (wolves, iterations, workers, caps)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {value}")
    return value


def add_results_arguments(p) -> None:
    """`--results DIR` (the tree read) and `--out DIR` (where a generated table goes), as every
    command that reads a results tree and writes a table takes them."""
    p.add_argument("--results", default="results", metavar="DIR",
                   help="results tree to read (default: results)")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="where the table goes (default: DIR/tables)")
