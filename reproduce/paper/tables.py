"""Tables 3 and 4 of the paper, regenerated from a results tree as Markdown and CSV."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from reproduce.config import PAPER_SEARCH, SEARCHED_PRESETS, SMALL_SEARCHES
from reproduce.report.markdown import fmt, md_table
from reproduce.results.evals import load_evals, per_seed_section, per_seed_text, per_step_final_means
from reproduce.results.stats import wilson_interval
from reproduce.results.tree import ALGORITHMS, ENVS, RunSet, load_all_runs, load_runs, load_search, published

TABLE4_ROWS = ("episodes", "time_steps", "exploration", "critic_lr", "actor_lr", "gamma",
               "memory_size", "tau", "critic_layers", "actor_layers", "batch_size",
               "noise_type", "noise_std")


def iqm(values) -> float:
    """Interquartile mean: the mean of the middle 50% (scipy's trim_mean, 25% each side)."""
    from scipy.stats import trim_mean

    return float(trim_mean(np.asarray(values, float), 0.25))


def iqm_ci(values, confidence: float = 0.95, seed: int = 0) -> tuple[float, float]:
    """95% stratified (here: over seeds) percentile-bootstrap CI of the IQM; nan with < 2."""
    from reproduce.results.stats import stratified_bootstrap_ci

    return stratified_bootstrap_ci(values, confidence=confidence, seed=seed)


def run_stats(runs: RunSet) -> dict:
    """The Table 3 statistics of one env x algorithm, over all its seeds, and its EvalSet."""
    all_returns = np.concatenate(runs.returns)
    all_avg = np.concatenate(runs.running_avg)
    finals = runs.final_means()
    low, high = iqm_ci(finals)
    per_step = per_step_final_means(runs)
    ps_low, ps_high = iqm_ci(per_step)
    ev = load_evals(runs)
    scores = ev.scores()
    ev_low, ev_high = iqm_ci(scores) if ev.complete else (math.nan, math.nan)
    solved = len(ev.solved_seeds()) if ev.complete else ""
    solved_low, solved_high = (wilson_interval(solved, len(runs.seeds)) if ev.complete
                               else (math.nan, math.nan))
    return {
        "seeds": len(runs.seeds),
        "episodes": sorted({len(r) for r in runs.returns}),
        "return_min": float(all_returns.min()), "return_max": float(all_returns.max()),
        "return_p5": float(np.percentile(all_returns, 5)),
        "return_p95": float(np.percentile(all_returns, 95)),
        "avg100_min": float(all_avg.min()), "avg100_max": float(all_avg.max()),
        "final100_iqm": iqm(finals), "final100_ci_low": low, "final100_ci_high": high,
        "final100_per_step_iqm": iqm(per_step), "final100_per_step_ci_low": ps_low,
        "final100_per_step_ci_high": ps_high,
        "eval_status": ev.status() or "protocol",
        "eval_iqm": iqm(scores) if ev.complete else math.nan,
        "eval_ci_low": ev_low, "eval_ci_high": ev_high,
        "eval_success_rate": ev.success_rate() if ev.complete else math.nan,
        "eval_seeds_with_success": ev.seeds_with_success() if ev.complete else "",
        "eval_seeds_solved": solved,
        "eval_seeds_solved_ci_low": solved_low, "eval_seeds_solved_ci_high": solved_high,
        "eval_solves_text": ev.solves_text() if ev.complete else "",
        "eval_which_solve": ev.which_solve_text() if ev.complete else "",
        "per_seed": per_seed_text(runs, ev),
    }, ev


def _eval_cells(s: dict) -> list[str]:
    if s["eval_status"] != "protocol":
        return [f"**{s['eval_status']}**", "**not evaluated**", "**not evaluated**"]
    rate = s["eval_success_rate"]
    success = "n/a" if math.isnan(rate) else f"{100 * rate:.0f}%"
    return [f"{fmt(s['eval_iqm'], 2)} [{fmt(s['eval_ci_low'], 2)}, {fmt(s['eval_ci_high'], 2)}]",
            success, s["eval_solves_text"]]


def _write(rows: list[dict], out_dir: Path, name: str, markdown: str) -> tuple[Path, Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    csv_path, md_path = out_dir / f"{name}.csv", out_dir / f"{name}.md"
    with open(csv_path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    md_path.write_text(markdown)
    return md_path, csv_path


def table3(results, out_dir) -> tuple[Path, Path]:
    """Table 3: the published reward ranges beside this code's, per env and algorithm."""
    runs = load_all_runs(results)
    pub = published()
    rows, body, evals = [], [], {}
    for (env_id, preset), rs in runs.items():
        p = pub[env_id][ALGORITHMS[preset][1]]
        s, evals[(env_id, preset)] = run_stats(rs)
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
                     f"{fmt(s['final100_ci_high'], 2)}]",
                     f"{fmt(s['final100_per_step_iqm'], 3)} [{fmt(s['final100_per_step_ci_low'], 3)}, "
                     f"{fmt(s['final100_per_step_ci_high'], 3)}]",
                     *_eval_cells(s)])
    md = ("# Table 3: average episode reward, published and rerun\n\n"
          f"Regenerated from `{results}` by `make table3`. Published ranges are the paper's "
          "Table 3. Ranges of this code are over every episode of every seed; the last column "
          "is the interquartile mean over seeds of each seed's final-100-episode mean return, "
          "with a 95% stratified percentile-bootstrap confidence interval "
          "(reproduce/results/stats.py). Per-step divides each episode's return by its "
          "steps. Evaluation is the protocol of `python -m reproduce evaluate RUN_DIR` (30 "
          "noiseless episodes of 500 steps per seed, start states fixed per env): the IQM over "
          "seeds of each seed's mean evaluation return, and the share of successful episodes "
          "(MountainCar: goal reached; 2DRobot: tip within tolerance at the last step). A "
          "seed solves when at least half of its 30 protocol episodes succeed; k of n counts "
          "those seeds, with the 95% Wilson interval of the share.\n\n")
    md += md_table(["env", "algorithm", "published reward", "rerun reward (min to max)",
                    "rerun reward (p5 to p95)", "rerun running avg 100", "episodes", "seeds",
                    "final-100 IQM [95% CI]", "final-100 per-step IQM [95% CI]",
                    "evaluation return IQM [95% CI]", "evaluation success",
                    "solves (k of n) [95% CI]"], body)
    md += ("\nEvery seed: `final-100 mean / evaluation mean`, the evaluation in bold where the "
           "seed solves.\n")
    md += per_seed_section(evals, pub)
    return _write(rows, Path(out_dir), "table3", md)


def _value(v) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, list):
        return "(" + ", ".join(str(x) for x in v) + ")"
    if isinstance(v, float):
        return f"{v:.5g}"
    return str(v).upper() if v == "ou" else str(v)


# searched coordinates whose evaluated value wolves.csv records after the search's cap
CAPPED_KEYS = {"episodes": "episodes_used", "time_steps": "time_steps_used"}


def _reported_config(results, env_id: str, preset: str) -> dict | None:
    """The config the stored runs of a searched preset used (their config.toml), or None."""
    import tomllib

    runs = load_runs(results, env_id, preset)
    if runs is None or not (runs.dirs[0] / "config.toml").is_file():
        return None
    with open(runs.dirs[0] / "config.toml", "rb") as fh:
        return tomllib.load(fh)


def _evaluated(search) -> dict[str, set]:
    """For each capped key, the values the search's wolves were actually trained with."""
    if search is None:
        return {}
    found = {}
    for key, column in CAPPED_KEYS.items():
        values = {int(float(r[column])) for r in search.rows if r.get(column) not in (None, "")}
        if values:
            found[key] = values
    return found


def _search_facts(search) -> str:
    """Evaluations, env steps and search seed of a stored search, from its files."""
    steps = search.env_steps or 0
    seed = (search.manifest.get("settings") or {}).get("seed", "?")
    return (f"{len(search.fitness)} evaluations, {steps:,} env steps used, one search seed "
            f"(seed {seed})")


def _search_cells(ours: dict | None, search) -> dict[str, str]:
    """Table 4 cells of a config from one of our searches, a capped value marked."""
    cells = {key: _value((ours or {}).get(key)) for key in TABLE4_ROWS}
    for key, values in _evaluated(search).items():
        v = (ours or {}).get(key)
        if isinstance(v, int) and v not in values:
            cells[key] = f"{v} (searched at <= {max(values)})"
    return cells


def _search_column(results, env_id: str, preset: str) -> tuple[str, dict, object]:
    """(header, cells, search) of one of our searches' best wolf: the config its stored runs
    used, else the search's best.toml, marked in the header while the search is unfinished."""
    search = load_search(results, env_id, SEARCHED_PRESETS[preset])
    ours = _reported_config(results, env_id, preset)
    header = ALGORITHMS[preset][0]
    if ours is None and search is not None:
        ours = search.best_config()  # no runs of it stored: the best wolf as found
        if not search.completed:
            header += f", best wolf so far ({search.progress()})"
    return header, _search_cells(ours, search), search


def table4(results, out_dir) -> tuple[Path, Path]:
    """Table 4: hyperparameters of DDPG (Table 1), DDPG-GWO as published, and the best wolf
    of each of our searches (the config its reported runs used), unsearched values marked."""
    from reproduce.config import load_preset

    columns = []
    budgets = []
    for env_id in ENVS:
        columns += [(env_id, "DDPG", {k: _value(v) for k, v in load_preset("ddpg", env_id).items()}),
                    (env_id, "DDPG-GWO (paper)",
                     {k: _value(v) for k, v in load_preset("ddpg-gwo-paper", env_id).items()})]
        for preset in ("ddpg-gwo", "ddpg-gwo-small"):
            header, cells, search = _search_column(results, env_id, preset)
            columns.append((env_id, header, cells))
            budgets.append((env_id, search, SEARCHED_PRESETS[preset]))
    rows = [{"hyperparameter": key, **{f"{e} {name}": c.get(key, "n/a") for e, name, c in columns}}
            for key in TABLE4_ROWS]
    header = ["hyperparameter"] + [f"{e} {name}" for e, name, _ in columns]
    body = [[r["hyperparameter"]] + [r[h] for h in header[1:]] for r in rows]
    md = ("# Table 4: hyperparameters of DDPG and DDPG-GWO\n\n"
          f"Regenerated from `{results}` by `make table4`. DDPG is the paper's Table 1; "
          "DDPG-GWO (paper) is Table 4 as published. The two DDPG-GWO (our ...) columns are the "
          "best wolf of this project's stored GWO searches, as the reported runs of its preset "
          f"used it (their config.toml): `ddpg-gwo` from the paper-scale search (`{PAPER_SEARCH}`: "
          "20 x 100, uncapped), `ddpg-gwo-small` from the small-budget search "
          f"(`{SMALL_SEARCHES['gwo']}`), each at its own decoded episode count and length. "
          "Where no run is stored, the column is the search's best.toml, and its header says "
          "when the search is unfinished (best wolf so far); n/a where no search is. A value "
          "the search never trained a wolf with, because of its caps, is marked "
          "`(searched at <= cap)`.\n\n")
    md += md_table(header, body)
    md += "\nSearch budgets:\n\n"
    for env_id, search, name in budgets:
        budget = search.manifest.get("budget") if search is not None else None
        if not isinstance(budget, dict):
            text = "no stored search"
        elif "text" in budget:
            text = budget["text"]
        else:
            text = ", ".join(f"{k} = {v}" for k, v in budget.items())
        if search is not None:
            text += f"; {_search_facts(search)}"
        where = f" ({search.progress()})" if search is not None else ""
        md += f"- {env_id} `{name}`{where}: {text}\n"
    return _write(rows, Path(out_dir), "table4", md)
