"""The command line: `python -m reproduce train | evaluate | search | table3 | table4 |
figures | compare | importance | verify ...`.

Bad input (damaged files included) exits 2 with one line on stderr; a failed training, or
a failed write or read (a full disk), exits 1 with one line; Ctrl-C exits 130.
"""

from __future__ import annotations

import argparse
import os
import sys

os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
import agents  # noqa: F401,E402  (TensorFlow's environment defaults, before TF loads)
from reproduce import argtypes  # noqa: E402
from reproduce.config import ConfigError, preset_names  # noqa: E402


class UsageError(Exception):
    """Bad command-line input (exit status 2)."""


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage block) and exit status 2."""

    def error(self, message):
        raise UsageError(f"{self.prog}: {message}")




#: Each command's example, shown at the end of its --help.
EXAMPLES = {
    "train": "reproduce train --env RobotArm-v0 --preset ddpg-gwo-paper --seed 0 --out runs/robot",
    "evaluate": "reproduce evaluate results/runs/RobotArm-v0/ddpg-gwo/seed5 --episodes 3 "
                "--gif robot.gif --out runs/watch/eval.csv",
    "table3": "reproduce table3 --results results",
    "table4": "reproduce table4 --results results",
    "figures": "reproduce figures --results runs/rerun   # figures into runs/rerun/figures",
    "compare": "reproduce compare --results runs/rerun",
    "tuners": "reproduce tuners --results results",
    "importance": "reproduce importance --search results/search/RobotArm-v0/paper-obs/random-s0",
    "diagnose": "reproduce diagnose --results results --workers 2",
    "seeds": "reproduce seeds --env RobotArm-v0 --preset ddpg-gwo",
    "shift-test": "reproduce shift-test --runs 20",
    "surrogate": "reproduce surrogate search --scenario robot-paper-20m --seeds 30",
    "bench": "reproduce bench --quick --out runs/bench",
    "rerun": "reproduce rerun --estimate",
    "verify": "reproduce verify results/search/RobotArm-v0/gwo-paper --wolf random",
    "status": "reproduce status results/search/RobotArm-v0/paper-obs-20m/random-s0",
    "search": "reproduce search --env RobotArm-v0 --wolves 4 --iterations 3 --max-episodes 4 "
              "--max-time-steps 100 --out runs/search/tiny",
}


def version_text() -> str:
    """'reproduce 0.1.0 (commit abc1234)': the package version and, from a git checkout,
    its commit."""
    from importlib import metadata

    from reproduce.run.manifest import git_info

    try:
        number = metadata.version("ddpg-gwo-reproduction")
    except metadata.PackageNotFoundError:
        number = "unknown"
    git = git_info()
    commit = f" (commit {git['commit'][:12]}{', modified' if git['dirty'] else ''})" if git["commit"] else ""
    return f"reproduce {number}{commit}"


class _Version(argparse.Action):
    """--version, with the commit read only when asked."""

    def __init__(self, option_strings, dest, help=None):
        super().__init__(option_strings, dest, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        print(version_text())
        parser.exit()


def build_parser() -> Parser:
    parser = Parser(prog="reproduce",
                    description="DDPG and DDPG-GWO reproduction (IEEE Access 2023): train and "
                                "evaluate agents, tune them with GWO, random search or TPE, and "
                                "regenerate the paper's tables and figures.",
                    epilog="`reproduce COMMAND --help` describes each command, with an example.")
    parser.add_argument("--version", action=_Version, help="print the version and commit, and exit")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def command(name: str, text: str, description: str | None = None):
        """A subcommand: `text` in the command list, `description` (default `text`) and its
        example in its --help."""
        described = description or text
        return sub.add_parser(name, help=text, description=described[0].upper() + described[1:] + ".",
                              epilog=f"example:\n  {EXAMPLES[name]}",
                              formatter_class=argparse.RawDescriptionHelpFormatter)

    train = command("train", "train DDPG on one env into a run directory",
                    "train DDPG on one env into a run directory: episodes.csv, config.toml, "
                    "run.json and the final weights")
    train.add_argument("--env", required=True, metavar="ENV_ID",
                       help="gymnasium env id with a Box action space, e.g. RobotArm-v0")
    source = train.add_mutually_exclusive_group(required=True)
    source.add_argument("--preset", metavar="NAME", help=f"one of {', '.join(preset_names())}")
    source.add_argument("--config", metavar="FILE.toml", help="a config file with a preset's keys")
    train.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                       help="override a config key, e.g. --set actor_layers=256,256")
    train.add_argument("--episodes", type=int, metavar="N", help="shortcut for --set episodes=N")
    train.add_argument("--time-steps", type=int, metavar="T", help="shortcut for --set time_steps=T")
    train.add_argument("--seed", type=argtypes.seed, default=0, metavar="S", help="random seed (default 0)")
    train.add_argument("--out", required=True, metavar="RUN_DIR", help="run directory to write")
    train.add_argument("--force", action="store_true", help="replace the run in a non-empty RUN_DIR")
    train.add_argument("--quiet", action="store_true", help="no progress display")
    train.add_argument("--tensorboard", metavar="LOGDIR",
                       help="also write each episode's return, running average, losses and "
                            "steps/s as TensorBoard scalars into LOGDIR (view: tensorboard "
                            "--logdir LOGDIR); off by default")
    train.add_argument("--engine", choices=("graph", "gym"), default=None,
                       help="graph: whole episodes in one XLA call on the env's TF twin (the "
                            "default where a twin exists); gym: the gymnasium reference loop")

    ev = command("evaluate", "run a trained actor without noise, write eval.csv",
                 "run a trained actor without noise and write eval.csv (by default the "
                 "evaluation protocol: 30 episodes of 500 steps from the env's fixed seeds); "
                 "with --out elsewhere and --gif, watch a stored agent without touching it")
    ev.add_argument("run_dir", metavar="RUN_DIR", help="a run directory written by `reproduce train`")
    ev.add_argument("--episodes", type=int, default=None, metavar="N",
                    help="episodes (default: the protocol's 30)")
    ev.add_argument("--seed", type=argtypes.seed, default=None, metavar="S",
                    help="first episode's env seed (default: the protocol's fixed seed of the env)")
    ev.add_argument("--time-steps", type=int, default=None, metavar="T",
                    help="steps per episode (default: the protocol's 500, whatever the run trained with)")
    ev.add_argument("--out", metavar="PATH", default=None,
                    help="where to write the CSV (default RUN_DIR/eval.csv; its .json beside it)")
    ev.add_argument("--render", action="store_true", help="show the episodes in a window")
    ev.add_argument("--force", action="store_true", help="replace an existing eval.csv")
    ev.add_argument("--quiet", action="store_true", help="print only the summary")
    ev.add_argument("--gif", metavar="PATH", help="also write the episodes as an animated GIF")
    ev.add_argument("--engine", choices=("gym", "graph"), default="gym",
                    help="gym (default: gymnasium's seeded resets, rendering) or graph (the TF "
                         "twin, one compiled call; other start states for the same seeds)")

    for name, text in (("table3", "Table 3: published against rerun reward ranges"),
                       ("table4", "Table 4: hyperparameters, published and found"),
                       ("figures", "Figures 4-8 and the search convergence plot"),
                       ("compare", "compare a results tree with the published numbers")):
        art = command(name, text)
        art.add_argument("--results", default="results", metavar="DIR",
                         help="results tree to read (default: results)")
        art.add_argument("--out", metavar="PATH",
                         help="where to write (default: DIR/tables; for figures the repo's "
                              "figures/ when DIR is the stored results/, else DIR/figures)"
                         if name in ("figures", "compare") else
                         "directory the table goes to (default: DIR/tables)")
        if name == "compare":
            art.add_argument("--readme", metavar="FILE", action="append",
                             help="also refresh FILE's '<!-- compare.md: ... -->' excerpts from "
                                  "the comparison; repeatable (make compare passes README.md and "
                                  "docs/REPRODUCTION.md)")

    imp = command("importance", "which hyperparameters matter: importances from the stored "
                                "searches' wolves (trains nothing)")
    imp.add_argument("--results", default="results", metavar="DIR",
                     help="results tree to read (default: results)")
    imp.add_argument("--out", metavar="DIR", help="where importance.md goes (default: DIR/tables)")
    imp.add_argument("--figures", default=None, metavar="DIR",
                     help="where importance.png goes (default: the repo's figures/ for the stored "
                          "results/, else the results tree's figures/)")
    imp.add_argument("--readme", metavar="FILE", action="append",
                     help="also refresh FILE's '<!-- importance.md: ... -->' excerpts; "
                          "repeatable (make importance passes README.md and docs/REPRODUCTION.md)")
    imp.add_argument("--search", metavar="SEARCH_DIR",
                     help="rank one stored search instead (any method, env or space), and print "
                          "its table without writing anything")
    imp.add_argument("--if-stored", action="store_true",
                     help="a tree without any of the searches it ranks is not an error: write "
                          "nothing (reproduce rerun's artefacts stage)")

    bench = command("bench", "steps/s of the keras.io-style loop, gym and graph engines")
    bench.add_argument("--repeats", type=int, default=3, metavar="N", help="repetitions (default 3)")
    bench.add_argument("--seconds", type=float, default=None, metavar="S",
                       help="timed seconds per repetition and engine (default: the bench's own)")
    bench.add_argument("--out", default="results/bench", metavar="DIR",
                       help="where bench.json and bench.md go (default results/bench)")
    bench.add_argument("--quick", action="store_true", help="a short run (for trying it out)")
    bench.add_argument("--search-mix-only", action="store_true",
                       help="only the search-mix rows (8 uncapped wolves per env, 2 workers, both "
                            "hand-out orders; about 20 min), into search_mix.md/.json")

    rr = command("rerun", "regenerate a results tree: runs, searches, artefacts")
    rr.add_argument("--results", default="results", metavar="DIR", help="tree to fill (default results)")
    rr.add_argument("--quick", action="store_true", help="the same pipeline on a tiny budget")
    rr.add_argument("--workers", type=int, default=None, metavar="N",
                    help="parallel runs (default: the CPU count)")
    rr.add_argument("--stages", default="runs,search,ddpg-gwo,evaluate,artefacts", metavar="LIST",
                    help="comma-separated subset of runs,search,ddpg-gwo,tuners,tuner-runs,"
                         "evaluate,artefacts (default: all but the tuner study's tuners and "
                         "tuner-runs)")
    rr.add_argument("--estimate", action="store_true",
                    help="print what the chosen stages would take, from the wall times the tree "
                         "records, and run nothing: runs, search and ddpg-gwo from an empty tree; "
                         "tuners and tuner-runs what the tuner study has left in the tree")

    ver = command("verify", "re-execute a stored run's first episodes, or one wolf of a stored "
                            "search, and compare")
    ver.add_argument("run_dir", metavar="RUN_DIR|SEARCH_DIR",
                     help="a run directory, or a search directory (has search.json)")
    ver.add_argument("--episodes", type=int, default=3, metavar="N", help="episodes (default 3)")
    ver.add_argument("--wolf", metavar="ITERATION:WOLF",
                     help="for a search directory: the wolf to re-train, or `random` (the default)")
    ver.add_argument("--exact", action="store_true",
                     help="demand bit-identical numbers also on another CPU type than the one "
                          "that made the result (there, by default, float32 rounding is allowed)")

    st = command("status", "progress, best wolf and ETA of a stored search, read from its "
                           "files (it may be running)")
    st.add_argument("search_dir", metavar="SEARCH_DIR", help="a search directory")
    st.add_argument("--workers", type=int, metavar="N",
                    help="workers for the ETA (default: those of its last session)")

    from reproduce.search.schema import add_arguments as add_search_arguments

    add_search_arguments(command(
        "search", "hyperparameter search (GWO, random or TPE): one DDPG training per wolf",
        "hyperparameter search with GWO, random search or TPE: each wolf is one DDPG training "
        "(several with --fitness-seeds); stop it at any moment and continue it with --resume "
        "(docs/SEARCH.md)"))

    from reproduce.studies.optimizer.options import add_arguments as add_shift_arguments
    from reproduce.studies.robotarm.options import add_diagnose_arguments, add_seeds_arguments
    from reproduce.studies.surrogate.options import add_arguments as add_surrogate_arguments
    from reproduce.studies.tuners.options import add_arguments as add_tuners_arguments

    add_tuners_arguments(command("tuners", "the tuner study's table, tuners.md, from the "
                                           "stored searches and their held-out runs"))
    add_diagnose_arguments(command("diagnose", "2DRobot: what blocks learning (joint limits, tanh "
                                               "saturation, success) in the stored actors"))
    add_seeds_arguments(command("seeds", "which seeds of a preset learn, and what they started from"))
    add_surrogate_arguments(command("surrogate", "a surrogate of DDPG's hyperparameter landscape "
                                                 "from the stored wolves, how well it predicts "
                                                 "searches it did not see, and the tuners rerun on "
                                                 "it over many search seeds"))
    add_shift_arguments(command("shift-test", "does GWO favour where the box puts the optimum? GWO "
                                              "and random search on shifted and reflected benchmark "
                                              "functions (no training): results/tables/shift.md"))
    return parser


def cmd_train(args, argv) -> int:
    from envs.make import check_env_usable
    from reproduce.config import resolve
    from reproduce.run.train import train_run

    check_env_usable(args.env)
    cfg = resolve(args.env, preset=args.preset, config_path=args.config, sets=args.set,
                  episodes=args.episodes, time_steps=args.time_steps)
    check_env_usable(args.env, cfg["env_options"])  # e.g. scale_obs on an env without it
    try:
        manifest = train_run(args.env, cfg, args.seed, args.out, argv=argv, preset=args.preset,
                             config_file=args.config, force=args.force, quiet=args.quiet,
                             engine=args.engine, tensorboard=args.tensorboard)
    except KeyboardInterrupt:
        print(f"interrupted: the finished episodes are in {args.out}/episodes.csv", file=sys.stderr)
        return 130
    if not args.quiet:
        print(f"{args.env} ({manifest['engine']} engine): {manifest['episodes_done']} episodes, mean return "
              f"{manifest['mean_return']:.3f}, final avg100 {manifest['final_running_avg_100']:.3f}, "
              f"{manifest['steps_per_s']:.0f} steps/s -> {args.out}")
    return 0


def cmd_evaluate(args, argv) -> int:
    from reproduce.run.evaluate import evaluate_run

    rows = evaluate_run(args.run_dir, episodes=args.episodes, render=args.render, seed=args.seed,
                        force=args.force, quiet=args.quiet, gif=args.gif, engine=args.engine,
                        time_steps=args.time_steps, out=args.out)
    returns = [r["return"] for r in rows]
    mean = sum(returns) / len(returns)
    success = [int(r["success"]) for r in rows if r["success"] != ""]
    rate = f", success {sum(success)}/{len(success)}" if success else ""
    out = args.out or f"{args.run_dir}/eval.csv"
    print(f"{len(rows)} evaluation episodes: mean return {mean:.3f}, min {min(returns):.3f}, "
          f"max {max(returns):.3f}{rate} -> {out}")
    return 0


def cmd_search(args, argv) -> int:
    from reproduce.search.driver import run_search

    return run_search(args, argv)


def cmd_artefact(args, argv) -> int:
    from pathlib import Path

    results = Path(args.results)
    if not results.is_dir():
        raise ConfigError(f"results directory not found: {results}")
    if args.command == "figures":
        from reproduce.config import figures_dir
        from reproduce.paper.figures import figures

        for path in figures(results, args.out or figures_dir(results)):
            print(f"wrote {path}")
    elif args.command == "compare":
        from reproduce.paper.compare import compare

        out = Path(args.out) if args.out else results / "tables" / "compare.md"
        md = compare(results, out)
        print(md, end="")
        print(f"\nwrote {out}")
        if args.readme:
            from reproduce.report.readme import refresh_all

            for path, changed in refresh_all(args.readme, md):
                print(f"{'refreshed' if changed else 'unchanged'}: {path}'s excerpts of {out}")
    else:
        from reproduce.paper import tables

        make = tables.table3 if args.command == "table3" else tables.table4
        for path in make(results, args.out or results / "tables"):
            print(f"wrote {path}")
    return 0


def cmd_importance(args, argv) -> int:
    from pathlib import Path

    from reproduce.studies.importance.rank import any_stored, rank_search
    from reproduce.studies.importance.report import importance_markdown, write_importance

    if args.search:
        if args.readme or args.out:
            raise ConfigError("--search prints one search's importances: it takes no --out or --readme")
        print(importance_markdown(None, rank_search(args.search), search=args.search), end="")
        return 0
    results = Path(args.results)
    if not results.is_dir():
        raise ConfigError(f"results directory not found: {results}")
    if args.if_stored and not any_stored(results):
        print(f"no searches to rank in {results}: importance.md not written")
        return 0
    from reproduce.config import figures_dir

    table, figure, md = write_importance(results, args.out, args.figures or figures_dir(results))
    print(f"wrote {table}\nwrote {figure}")
    if args.readme:
        from reproduce.report.readme import refresh_all

        for path, changed in refresh_all(args.readme, md, source="importance.md"):
            print(f"{'refreshed' if changed else 'unchanged'}: {path}'s excerpts of {table}")
    return 0


def cmd_bench(args, argv) -> int:
    from reproduce.bench.bench import bench_command

    return bench_command(args, argv)


def cmd_rerun(args, argv) -> int:
    from reproduce.pipeline import rerun

    stages = tuple(s.strip() for s in args.stages.split(",") if s.strip())
    from reproduce.pipeline import STAGES as valid

    bad = [s for s in stages if s not in valid]
    if bad or not stages:
        raise ConfigError(f"unknown stage {bad[0] if bad else '(none)'!r}; valid: {', '.join(valid)}")
    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {args.workers}")
    if args.estimate:
        from reproduce.pipeline import FULL, QUICK, estimate_text

        if not os.path.isdir(args.results):
            raise ConfigError(f"results tree not found: {args.results}")
        print(estimate_text(args.results, QUICK if args.quick else FULL, args.workers or 2, stages,
                            quick=args.quick))
        return 0
    rerun(args.results, quick=args.quick, workers=args.workers, stages=stages)
    return 0


def cmd_verify(args, argv) -> int:
    from pathlib import Path

    from reproduce.run.verify import verify_run

    if (Path(args.run_dir) / "search.json").is_file():
        from reproduce.search.verify import verify_wolf

        ok, message = verify_wolf(args.run_dir, args.wolf or "random", log=sys.stderr,
                                  exact=args.exact)
    elif args.wolf is not None:
        raise ConfigError(f"--wolf needs a search directory; {args.run_dir} has no search.json")
    else:
        ok, message = verify_run(args.run_dir, episodes=args.episodes, exact=args.exact)
    print(("verified: " if ok else "MISMATCH: ") + message, file=sys.stdout if ok else sys.stderr)
    return 0 if ok else 1


def cmd_status(args, argv) -> int:
    from reproduce.search.status import search_status

    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {args.workers}")
    print("\n".join(search_status(args.search_dir, args.workers)))
    return 0


def cmd_surrogate(args, argv) -> int:
    from reproduce.config import figures_dir

    if args.action == "search":
        from reproduce.studies.surrogate.search_report import write_search

        if args.group:
            raise ConfigError("--group chooses what `surrogate fit` fits; `surrogate search` takes --scenario")
        path = write_search(args.results, args.out, args.scenario, args.method, args.seeds,
                            args.budget_env_steps, progress=lambda line: print(line, flush=True),
                            fig_dir=args.figures or figures_dir(args.results), workers=args.workers)
        print(f"wrote {path}")
        if args.readme:
            from reproduce.report.readme import refresh_all

            for doc, changed in refresh_all(args.readme, path.read_text(), source=path.name):
                print(f"{'refreshed' if changed else 'unchanged'}: {doc}'s excerpts of {path}")
        return 0
    from reproduce.studies.surrogate.report import write_surrogate

    unused = [f for f, v in (("--scenario", args.scenario), ("--method", args.method),
                             ("--budget-env-steps", args.budget_env_steps), ("--readme", args.readme)) if v]
    if unused:
        raise ConfigError(f"{unused[0]} is an option of `surrogate search`, not of `surrogate fit`")
    path = write_surrogate(args.results, args.out, args.group, args.figures or figures_dir(args.results))
    print(f"wrote {path}")
    return 0


def cmd_shift(args, argv) -> int:
    from reproduce.studies.optimizer.shift import Settings, write_shift

    path = write_shift(args.out, Settings(runs=args.runs))
    print(f"wrote {path}")
    return 0


def cmd_study(args, argv) -> int:
    """`tuners`, `diagnose`, `seeds`: the artefact modules' own entry points."""
    if args.command == "tuners":
        from reproduce.studies.tuners import report as module
    elif args.command == "diagnose":
        from reproduce.studies.robotarm import diagnose as module
    else:
        from reproduce.studies.robotarm import seeds as module
    return module.run(args)


COMMANDS = {"train": cmd_train, "evaluate": cmd_evaluate, "search": cmd_search,
            "table3": cmd_artefact, "table4": cmd_artefact, "figures": cmd_artefact,
            "compare": cmd_artefact, "verify": cmd_verify, "bench": cmd_bench,
            "rerun": cmd_rerun, "status": cmd_status, "importance": cmd_importance,
            "tuners": cmd_study, "diagnose": cmd_study, "seeds": cmd_study,
            "shift-test": cmd_shift, "surrogate": cmd_surrogate}


def main(argv=None) -> int:
    from agents.engines import EngineError
    from envs.make import EnvError
    from reproduce.results.tree import ResultsError
    from reproduce.run.train import RunFailed

    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        args = build_parser().parse_args(argv)
        return COMMANDS[args.command](args, argv)
    except (UsageError, ConfigError, EngineError, EnvError, ResultsError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except RunFailed as exc:
        print(f"error: training failed: {exc}", file=sys.stderr)
        return 1
    except BrokenPipeError:  # whoever read stdout stopped (`reproduce status DIR | head -3`)
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no error at exit
        return 1
    except OSError as exc:  # a failed write or read: a full disk, an I/O error, no permission
        from reproduce.run.manifest import os_error_text

        print(f"error: {os_error_text(exc)}", file=sys.stderr)
        return 1
