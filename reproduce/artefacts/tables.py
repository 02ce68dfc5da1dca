"""Tables 3 and 4 of the paper, regenerated from a results tree as Markdown and CSV."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from reproduce.artefacts.results import ALGORITHMS, ENVS, RunSet, load_all_runs, load_search, published

TABLE4_ROWS = ("episodes", "time_steps", "exploration", "critic_lr", "actor_lr", "gamma",
               "memory_size", "tau", "critic_layers", "actor_layers", "batch_size",
               "noise_type", "noise_std")


def iqm(values) -> float:
    """Interquartile mean: the mean of the middle 50% (scipy's trim_mean, 25% each side)."""
    from scipy.stats import trim_mean

    return float(trim_mean(np.asarray(values, float), 0.25))


def iqm_ci(values, confidence: float = 0.95, seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap CI of the IQM over seeds (scipy.stats.bootstrap); nan with < 2."""
    from scipy.stats import bootstrap, trim_mean

    values = np.asarray(values, float)
    if len(values) < 2 or np.ptp(values) == 0:
        return (math.nan, math.nan) if len(values) < 2 else (float(values[0]), float(values[0]))
    res = bootstrap((values,), lambda x, axis: trim_mean(x, 0.25, axis=axis),
                    confidence_level=confidence, n_resamples=9999, method="percentile",
                    rng=np.random.default_rng(seed), vectorized=True)
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def run_stats(runs: RunSet) -> dict:
    """The Table 3 statistics of one env x algorithm, over all its seeds."""
    all_returns = np.concatenate(runs.returns)
    all_avg = np.concatenate(runs.running_avg)
    finals = runs.final_means()
    low, high = iqm_ci(finals)
    return {
        "seeds": len(runs.seeds),
        "episodes": sorted({len(r) for r in runs.returns}),
        "return_min": float(all_returns.min()), "return_max": float(all_returns.max()),
        "return_p5": float(np.percentile(all_returns, 5)),
        "return_p95": float(np.percentile(all_returns, 95)),
        "avg100_min": float(all_avg.min()), "avg100_max": float(all_avg.max()),
        "final100_iqm": iqm(finals), "final100_ci_low": low, "final100_ci_high": high,
    }


def fmt(x, digits: int = 1) -> str:
    if isinstance(x, float) and math.isnan(x):
        return "n/a"
    return f"{x:.{digits}f}"


def _write(rows: list[dict], out_dir: Path, name: str, markdown: str) -> tuple[Path, Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    csv_path, md_path = out_dir / f"{name}.csv", out_dir / f"{name}.md"
    with open(csv_path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    md_path.write_text(markdown)
    return md_path, csv_path


def _md_table(header: list[str], body: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in body]
    return "\n".join(lines) + "\n"


def table3(results, out_dir) -> tuple[Path, Path]:
    """Table 3: the published reward ranges beside this code's, per env and algorithm."""
    runs = load_all_runs(results)
    pub = published()
    rows, body = [], []
    for (env_id, preset), rs in runs.items():
        p = pub[env_id][ALGORITHMS[preset][1]]
        s = run_stats(rs)
        pr = p["reward_range"]
        rows.append({"env": env_id, "algorithm": rs.label, "preset": preset,
                     "published_reward_low": pr[0], "published_reward_high": pr[1],
                     "published_running_average_over": p["running_average_over"],
                     **{k: v if k != "episodes" else "/".join(map(str, v)) for k, v in s.items()}})
        body.append([pub[env_id]["name"], rs.label, f"{pr[0]} to {pr[1]}",
                     f"{fmt(s['return_min'])} to {fmt(s['return_max'])}",
                     f"{fmt(s['return_p5'])} to {fmt(s['return_p95'])}",
                     f"{fmt(s['avg100_min'])} to {fmt(s['avg100_max'])}",
                     "/".join(map(str, s["episodes"])), str(s["seeds"]),
                     f"{fmt(s['final100_iqm'], 2)} [{fmt(s['final100_ci_low'], 2)}, "
                     f"{fmt(s['final100_ci_high'], 2)}]"])
    md = ("# Table 3: average episode reward, published and rerun\n\n"
          f"Regenerated from `{results}` by `make table3`. Published ranges are the paper's "
          "Table 3. Ranges of this code are over every episode of every seed; the last column "
          "is the interquartile mean over seeds of each seed's final-100-episode mean return, "
          "with a 95% percentile-bootstrap confidence interval (scipy.stats.bootstrap).\n\n")
    md += _md_table(["env", "algorithm", "published reward", "rerun reward (min to max)",
                     "rerun reward (p5 to p95)", "rerun running avg 100", "episodes", "seeds",
                     "final-100 IQM [95% CI]"], body)
    return _write(rows, Path(out_dir), "table3", md)


def _value(v) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, list):
        return "(" + ", ".join(str(x) for x in v) + ")"
    if isinstance(v, float):
        return f"{v:.5g}"
    return str(v).upper() if v == "ou" else str(v)


def table4(results, out_dir) -> tuple[Path, Path]:
    """Table 4: hyperparameters of DDPG (Table 1), DDPG-GWO as published, and our search's best."""
    from reproduce.config import load_preset

    columns = []
    budgets = []
    for env_id in ENVS:
        search = load_search(results, env_id, "gwo")
        ours = search.best_config() if search else None
        columns += [(env_id, "DDPG", load_preset("ddpg", env_id)),
                    (env_id, "DDPG-GWO (paper)", load_preset("ddpg-gwo-paper", env_id)),
                    (env_id, "DDPG-GWO (our search)", ours)]
        budgets.append((env_id, search.manifest.get("budget") if search else None))
    rows = [{"hyperparameter": key, **{f"{e} {name}": _value((c or {}).get(key))
                                       for e, name, c in columns}} for key in TABLE4_ROWS]
    header = ["hyperparameter"] + [f"{e} {name}" for e, name, _ in columns]
    body = [[r["hyperparameter"]] + [r[h] for h in header[1:]] for r in rows]
    md = ("# Table 4: hyperparameters of DDPG and DDPG-GWO\n\n"
          f"Regenerated from `{results}` by `make table4`. DDPG is the paper's Table 1; "
          "DDPG-GWO (paper) is Table 4 as published; DDPG-GWO (our search) is the best wolf "
          "of this project's stored GWO search (n/a where none is stored).\n\n")
    md += _md_table(header, body)
    md += "\nSearch budgets:\n\n"
    for env_id, budget in budgets:
        if not isinstance(budget, dict):
            text = "no stored search"
        elif "text" in budget:
            text = budget["text"]
        else:
            text = ", ".join(f"{k} = {v}" for k, v in budget.items())
        md += f"- {env_id}: {text}\n"
    return _write(rows, Path(out_dir), "table4", md)
