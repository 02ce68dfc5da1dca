"""The options of `reproduce surrogate`, cheap to import (the command line builds its parser
without loading scikit-learn)."""

from __future__ import annotations

import argparse

from reproduce import argtypes


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("action", choices=("fit",),
                   help="fit: each group's surrogate from the stored wolves, and its "
                        "leave-one-search-out fidelity (results/tables/surrogate.md)")
    argtypes.add_results_arguments(p)
    p.add_argument("--group", action="append", metavar="NAME",
                   help="a group to fit, repeatable: MountainCarContinuous-v0, RobotArm-v0 "
                        "(the paper's observation) or RobotArm-v0-scaled (default: all three)")
