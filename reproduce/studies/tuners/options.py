"""The options of `reproduce tuners`, cheap to import: the command line builds its parser from
them without loading matplotlib, and `python -m reproduce.studies.tuners.report` uses the same."""

from __future__ import annotations

import argparse

from reproduce import argtypes


def add_arguments(p: argparse.ArgumentParser) -> None:
    argtypes.add_results_arguments(p)
    p.add_argument("--if-stored", action="store_true",
                   help="a tree without a tuner study is not an error: write nothing")
    p.add_argument("--readme", metavar="FILE", action="append",
                   help="also refresh FILE's '<!-- tuners.md: ... -->' excerpts from the written "
                        "table; repeatable (make tuners passes docs/REPRODUCTION.md)")
