"""The options of `reproduce surrogate`, cheap to import (the command line builds its parser
without loading scikit-learn)."""

from __future__ import annotations

import argparse

from reproduce import argtypes

#: The surrogate search's methods (search.METHODS, named here without importing it).
METHODS = ("gwo", "random", "tpe", "cmaes")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("action", choices=("fit", "search"),
                   help="fit: each group's surrogate from the stored wolves, and its "
                        "leave-one-search-out fidelity (results/tables/surrogate.md); search: the "
                        "tuner study's rounds rerun on the surrogate over many search seeds, beside "
                        "the real verdicts (results/tables/surrogate-search.md)")
    argtypes.add_results_arguments(p)
    p.add_argument("--figures", default=None, metavar="DIR",
                   help="where the figure goes (fit: surrogate_fidelity.png; search: "
                        "surrogate_search.png; default: the repo's figures/ for the stored "
                        "results/, else the results tree's figures/)")
    p.add_argument("--group", action="append", metavar="NAME",
                   help="fit: a group to fit, repeatable: MountainCarContinuous-v0, RobotArm-v0 "
                        "(the paper's observation) or RobotArm-v0-scaled (default: all three)")
    p.add_argument("--scenario", action="append", metavar="NAME",
                   help="search: a round to rerun, repeatable: mountaincar-20m, robot-scaled-20m, "
                        "robot-paper-160m, robot-paper-20m (default: all four)")
    p.add_argument("--method", action="append", choices=METHODS,
                   help="search: only the arms of this method, repeatable (default: all)")
    p.add_argument("--seeds", type=argtypes.count, default=100, metavar="N",
                   help="search: search seeds 0..N-1 per arm (default 100; TPE above 50 M env steps "
                        "gets at most 30)")
    p.add_argument("--workers", type=argtypes.count, default=2, metavar="N",
                   help="search: processes the searches run in (default 2; the rows do not depend on it)")
    p.add_argument("--readme", metavar="FILE", action="append",
                   help="search: refresh FILE's excerpts of surrogate-search.md (its "
                        "<!-- surrogate-search.md: ## ... --> markers), repeatable")
    p.add_argument("--budget-env-steps", type=argtypes.count, metavar="N",
                   help="search: every scenario's budget in env steps instead of its round's "
                        "(at most what the group's largest stored search spent)")
