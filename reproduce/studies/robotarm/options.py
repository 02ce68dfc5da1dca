"""The options of `reproduce diagnose` and `reproduce seeds`, cheap to import: the command line
builds its parser from them without loading TensorFlow, and each module's own `python -m` entry
point uses the same."""

from __future__ import annotations

import argparse

from reproduce import argtypes


def add_diagnose_arguments(p: argparse.ArgumentParser) -> None:
    argtypes.add_results_arguments(p)
    p.add_argument("--preset", action="append", metavar="NAME",
                   help="a preset to diagnose; repeatable (default: the paper's presets, the "
                        "scaled ones and ddpg-gwo, each where its runs are stored)")
    p.add_argument("--workers", type=argtypes.count, default=1, metavar="N",
                   help="runs diagnosed at a time, each in its own process (default 1)")


def add_seeds_arguments(p: argparse.ArgumentParser) -> None:
    argtypes.add_results_arguments(p)
    p.add_argument("--env", default="RobotArm-v0", metavar="ENV_ID",
                   help="env whose runs are studied (default RobotArm-v0)")
    p.add_argument("--preset", default="ddpg-gwo", metavar="NAME",
                   help="preset whose 20 seeds are studied (default ddpg-gwo)")
