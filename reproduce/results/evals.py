"""The evaluation side of a results tree: each run's eval.csv and eval.json (written by
`python -m reproduce evaluate RUN_DIR`), and the per-step training return.

A run without eval.csv, or whose eval.json does not name the protocol, is "not
evaluated": the tables show a marked column instead of failing, so partial trees work."""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from reproduce.results.tree import ResultsError, RunSet

EVAL_COMMAND = "python -m reproduce evaluate RUN_DIR"
EVAL_CSV_COLUMNS = ("episode", "seed", "return", "steps", "terminated", "success")
# A seed solves its env when at least this share of its protocol episodes succeed (at
# least half of 30).
SOLVE_SHARE = 0.5


def is_stale(run_dir, meta: dict) -> bool:
    """eval.json names other actor weights than the run directory now holds."""
    import hashlib

    recorded = meta.get("actor_sha256")
    weights = Path(run_dir) / "actor.weights.h5"
    if not recorded or not weights.is_file():
        return False
    return hashlib.sha256(weights.read_bytes()).hexdigest() != recorded


@dataclass
class EvalRun:
    """One run's eval.csv: per episode its return, success (nan where undefined) and
    fraction of steps within tolerance (nan where undefined)."""

    path: Path
    seeds: np.ndarray
    returns: np.ndarray
    steps: np.ndarray
    success: np.ndarray
    within: np.ndarray
    meta: dict = field(default_factory=dict)

    @property
    def is_protocol(self) -> bool:
        return bool(self.meta.get("is_protocol"))

    @property
    def solves(self) -> bool:
        """At least SOLVE_SHARE of its episodes succeed (a missing success counts as none)."""
        ok = np.nan_to_num(self.success, nan=0.0) > 0
        return bool(ok.size) and int(ok.sum()) >= SOLVE_SHARE * ok.size


def _float(text: str) -> float:
    return float(text) if text not in ("", None) else float("nan")


def read_eval(run_dir) -> EvalRun | None:
    """The run's eval.csv and eval.json; None when it has no eval.csv."""
    path = Path(run_dir) / "eval.csv"
    if not path.is_file():
        return None
    try:
        with open(path, newline="") as fh:
            reader = csv.DictReader(fh)
            names = reader.fieldnames or []
            missing = [c for c in EVAL_CSV_COLUMNS if c not in names]
            rows = list(reader)
        if missing and missing != ["success"]:
            raise ResultsError(f"malformed {path}: no column {missing[0]!r}")
        cols = {c: np.array([_float(r.get(c, "")) for r in rows])
                for c in ("seed", "return", "steps", "success", "within_tolerance_frac")}
    except ResultsError:
        raise
    except (ValueError, TypeError, csv.Error) as exc:
        raise ResultsError(f"malformed {path}: {exc}") from None
    if not rows:
        raise ResultsError(f"malformed {path}: no episodes")
    if missing:  # an evaluation from before the protocol: counted as not under it
        return EvalRun(path, cols["seed"], cols["return"], cols["steps"], cols["success"],
                       cols["within_tolerance_frac"], {"is_protocol": False})
    meta_path = path.with_suffix(".json")
    try:
        meta = json.loads(meta_path.read_text()) if meta_path.is_file() else {}
    except json.JSONDecodeError as exc:
        raise ResultsError(f"malformed {meta_path}: {exc}") from None
    if is_stale(run_dir, meta):  # the run was trained again after this evaluation
        meta = {**meta, "is_protocol": False, "stale": True}
    return EvalRun(path, cols["seed"], cols["return"], cols["steps"], cols["success"],
                   cols["within_tolerance_frac"], meta)


@dataclass
class EvalSet:
    """The evaluations of every seed of one env x preset."""

    runs: RunSet
    evals: list[EvalRun | None]

    @property
    def missing(self) -> list[int]:
        return [s for s, e in zip(self.runs.seeds, self.evals) if e is None]

    @property
    def not_protocol(self) -> list[int]:
        return [s for s, e in zip(self.runs.seeds, self.evals) if e is not None and not e.is_protocol]

    @property
    def complete(self) -> bool:
        """Every seed evaluated under the protocol."""
        return not self.missing and not self.not_protocol

    def status(self) -> str:
        """'' when complete, else a marked 'not evaluated' note naming the command."""
        if self.missing:
            return (f"not evaluated ({len(self.missing)} of {len(self.evals)} seeds lack "
                    f"eval.csv: `{EVAL_COMMAND}`)")
        stale = [e for e in self.evals if e is not None and e.meta.get("stale")]
        if stale:
            return (f"not evaluated: stale eval.csv ({len(stale)} of {len(self.evals)} seeds "
                    f"were trained again since: `{EVAL_COMMAND} --force`)")
        if self.not_protocol:
            return (f"not evaluated under the protocol ({len(self.not_protocol)} of "
                    f"{len(self.evals)} seeds: `{EVAL_COMMAND} --force`)")
        return ""

    def scores(self) -> np.ndarray:
        """Per seed, its mean evaluation return (only meaningful when complete)."""
        return np.array([e.returns.mean() if e is not None else np.nan for e in self.evals])

    def success_rate(self) -> float:
        """Share of successful episodes over all seeds (nan where success is undefined)."""
        values = np.concatenate([e.success for e in self.evals if e is not None] or [np.array([])])
        values = values[np.isfinite(values)]
        return float(values.mean()) if values.size else float("nan")

    def seeds_with_success(self) -> int:
        return sum(1 for e in self.evals if e is not None and np.nansum(e.success) > 0)

    def solved_seeds(self) -> list[int]:
        """The seeds that solve their env (EvalRun.solves)."""
        return [s for s, e in zip(self.runs.seeds, self.evals) if e is not None and e.solves]

    def solves_text(self, interval: bool = True) -> str:
        """"3 of 20 [5%, 36%]": seeds that solve, of the stored seeds, with the 95% Wilson
        interval of the share (stats.share_text); "n/a" with no stored seed."""
        from reproduce.results.stats import share_text

        return share_text(len(self.solved_seeds()), len(self.evals), interval=interval)

    def which_solve_text(self) -> str:
        """Which seeds solve, named: "seeds 3, 7", "all but seed 2", "none", "all"."""
        solved = self.solved_seeds()
        failed = [s for s in self.runs.seeds if s not in solved]
        if not solved:
            return "none"
        if not failed:
            return "all"
        if len(solved) <= len(failed):
            return f"seed{'s' if len(solved) > 1 else ''} {', '.join(map(str, solved))}"
        return f"all but seed{'s' if len(failed) > 1 else ''} {', '.join(map(str, failed))}"

    def within_frac(self) -> float:
        values = np.concatenate([e.within for e in self.evals if e is not None] or [np.array([])])
        values = values[np.isfinite(values)]
        return float(values.mean()) if values.size else float("nan")


def load_evals(runs: RunSet) -> EvalSet:
    return EvalSet(runs, [read_eval(d) for d in runs.dirs])


def per_step_final_means(runs: RunSet, last: int = 100) -> np.ndarray:
    """Per seed, the mean over its last `last` episodes of return / steps: the training
    return with the episode length divided out."""
    return np.array([(r[-last:] / np.maximum(s[-last:], 1)).mean()
                     for r, s in zip(runs.returns, runs.steps)])


def per_seed_text(runs: RunSet, ev: EvalSet) -> str:
    """`s<seed>: final-100 mean / evaluation mean` for every seed, so no seed is hidden."""
    parts = []
    for seed, f, e in zip(runs.seeds, runs.final_means(), ev.scores()):
        parts.append(f"s{seed}: {f:.1f} / " + ("not evaluated" if np.isnan(e) else f"{e:.2f}"))
    return "; ".join(parts)


def per_seed_table(sets: list[EvalSet]) -> tuple[list[str], list[list[str]]]:
    """(header, body) of one env's per-seed table: a row per seed, a column per preset, each
    cell `final-100 mean / evaluation mean`, the evaluation in bold where the seed solves;
    "-" where a preset has no run of that seed."""
    seeds = sorted({s for ev in sets for s in ev.runs.seeds})
    cells = []
    for ev in sets:
        solved = set(ev.solved_seeds())
        by_seed = {}
        for seed, f, e in zip(ev.runs.seeds, ev.runs.final_means(), ev.scores()):
            score = "not evaluated" if np.isnan(e) else f"{e:.2f}"
            by_seed[seed] = f"{f:.1f} / " + (f"**{score}**" if seed in solved else score)
        cells.append(by_seed)
    header = ["seed"] + [ev.runs.label for ev in sets]
    body = [[str(s)] + [c.get(s, "-") for c in cells] for s in seeds]
    return header, body


def per_seed_section(evals: dict, pub: dict) -> str:
    """The per-seed tables of a results tree, one per env of ENVS that has runs, each under
    the env's published name; `evals` maps (env, preset) to its EvalSet."""
    from reproduce.report.markdown import md_table
    from reproduce.results.tree import ENVS

    md = ""
    for env_id in ENVS:
        sets = [ev for (e, _), ev in evals.items() if e == env_id]
        if sets:
            md += f"\n{pub[env_id]['name']}:\n\n" + md_table(*per_seed_table(sets))
    return md
