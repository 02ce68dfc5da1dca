"""How good a proxy the paper's fitness is for what is tested: every wolf of a search made
since `reproduce search --fitness` records both its training's mean return
(`train_return`, the paper's fitness) and the mean return of a noiseless evaluation after
it (`eval_return`). This module reads those pairs from stored searches, their Spearman
rank correlation, and the figure of one against the other (`figures/fitness_proxy.png`,
drawn by `reproduce figures` through reproduce.studies.tuners.report); and it checks that two
random searches of one seed, one per fitness, trained the same wolves (random search's
draws do not depend on the fitness).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from reproduce.results.tree import SearchLog

BOTH = ("train_return", "eval_return")


def both_returns(log: SearchLog) -> dict[tuple, tuple[float, float]]:
    """{wolf: (train_return, eval_return)} of the search's finished wolves (status ok, both
    finite; empty for a search that does not record both). A wolf is its training seed and
    hyperparameters: searches of one seed share wolves (GWO's first pack is random search's
    first batch, under either fitness), and such a wolf trains to the same returns."""
    if log is None or not all(c in log.columns for c in BOTH):
        return {}
    names = list(log.settings.get("space") or ())
    found = {}
    for r in log.rows:
        try:
            x, y = float(r["train_return"]), float(r["eval_return"])
        except (TypeError, ValueError):
            continue
        if r.get("status") == "ok" and math.isfinite(x) and math.isfinite(y):
            found.setdefault((r["seed"], *(r.get(n) for n in names)), (x, y))
    return found


def evaluation_share(logs) -> tuple[int, float, float]:
    """(wolves, the evaluations' share of their wall time in all, the largest share of one
    wolf) over the finished wolves of `logs` that record eval_s: what the evaluation, compile
    included, adds to a wolf."""
    shares, total_eval, total_wall = [], 0.0, 0.0
    for log in logs:
        if log is None or "eval_s" not in log.columns:
            continue
        for r in log.rows:
            try:
                e, w = float(r["eval_s"]), float(r["wall_s"])
            except (TypeError, ValueError):
                continue
            if r.get("status") in ("ok", "pruned") and math.isfinite(e) and math.isfinite(w) and w > 0:
                shares.append(e / w)
                total_eval, total_wall = total_eval + e, total_wall + w
    if not shares:
        return 0, math.nan, math.nan
    return len(shares), total_eval / total_wall, max(shares)


def spearman(x: np.ndarray, y: np.ndarray) -> float:
    """Spearman's rank correlation (ties get their mean rank); nan for fewer than 3 pairs
    or a constant sample."""
    from scipy.stats import spearmanr

    if len(x) < 3 or np.all(x == x[0]) or np.all(y == y[0]):
        return math.nan
    return float(spearmanr(x, y).statistic)


@dataclass
class SameDraws:
    """Rows of two searches of one seed, compared wolf by wolf (iteration, wolf): how many
    both have, how many of the first's `train_return` equal the second's fitness exactly,
    how many more agree within float32 rounding (FLOAT32_RTOL relative, what `verify`
    allows on another CPU type), how many trained the same env steps (an episode that
    ended at the goal at another step changes them), and the largest relative difference."""

    compared: int
    identical: int
    max_relative: float
    close: int = 0
    same_steps: int = 0

    def text(self) -> str:
        from reproduce.run.verify import FLOAT32_RTOL

        if not self.compared:
            return "no wolf in common yet"
        if self.identical == self.compared:
            return f"identical for all {self.compared} wolves in common"
        return (f"identical for {self.identical} of {self.compared} wolves in common, and "
                f"{self.close} more agree within float32 rounding ({FLOAT32_RTOL:.0e} relative); "
                f"{self.same_steps} of {self.compared} trained the same env steps; the largest "
                f"difference is {self.max_relative:.1e} relative")


def same_draws(evaluated: SearchLog, trained: SearchLog) -> SameDraws:
    """`evaluated` (a --fitness eval search)'s train_return against `trained` (the same
    method and seed under the paper's fitness, maybe stored before --fitness)'s fitness."""
    from reproduce.run.verify import FLOAT32_RTOL

    if evaluated is None or trained is None or "train_return" not in evaluated.columns:
        return SameDraws(0, 0, math.nan)
    theirs = {(r["iteration"], r["wolf"]): r for r in trained.rows if r.get("status") == "ok"}
    compared = identical = close = same_steps = 0
    worst = 0.0
    for r in evaluated.rows:
        other = theirs.get((r["iteration"], r["wolf"]))
        if other is None or r.get("status") != "ok":
            continue
        a, b = float(r["train_return"]), float(other["fitness"])
        compared += 1
        same_steps += r.get("env_steps") is not None and r.get("env_steps") == other.get("env_steps")
        if a == b:
            identical += 1
        else:
            relative = abs(a - b) / max(abs(a), abs(b))
            close += relative <= FLOAT32_RTOL
            worst = max(worst, relative)
    return SameDraws(compared, identical, worst, close, same_steps)


def proxy_figure(points: dict, plt, names: dict, colours: dict):
    """The figure of eval_return against train_return, one panel per env and one colour per
    search kind. `points`: {env name: {kind: (train, eval)}}. Returns the figure (unsaved)."""
    fig, axes = plt.subplots(1, max(len(points), 1), figsize=(6.5 * max(len(points), 1), 5.0),
                             squeeze=False)
    for ax, (env_name, kinds) in zip(axes[0], points.items()):
        xs, ys = [], []
        for kind, (x, y) in kinds.items():
            if not len(x):
                continue
            ax.scatter(x, y, s=9, alpha=0.6, color=colours.get(kind), label=f"{names.get(kind, kind)} ({len(x)})")
            xs.append(x)
            ys.append(y)
        if xs:
            x, y = np.concatenate(xs), np.concatenate(ys)
            ax.set_title(f"{env_name}: Spearman {spearman(x, y):.2f} over {len(x)} distinct wolves",
                         fontsize=10)
            ax.legend(fontsize=7, loc="best")
        ax.set(xlabel="train_return: mean return of the training (the paper's fitness)",
               ylabel="eval_return: mean noiseless evaluation return")
        ax.grid(alpha=0.3)
    return fig
