"""The options of `reproduce shift-test`, cheap to import (the command line builds its parser
without loading the study)."""

from __future__ import annotations

import argparse

from reproduce import argtypes


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", default=None, metavar="DIR",
                   help="where shift.md goes (default: results/tables)")
    p.add_argument("--runs", type=argtypes.count, default=20, metavar="N",
                   help="runs per function, method and variant (default 20)")
