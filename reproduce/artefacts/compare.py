"""Compare a results tree (the stored one or a user's rerun) with the paper's published
reward ranges, DDPG-GWO with DDPG, and GWO with random search."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from reproduce.artefacts.results import ALGORITHMS, ENVS, load_all_runs, load_search, published
from reproduce.artefacts.tables import _md_table, fmt, iqm, iqm_ci


def verdict(better: tuple[float, float], worse: tuple[float, float]) -> str:
    """'yes' if the first CI lies wholly above the second, 'no' if wholly below, else 'unclear'."""
    if any(math.isnan(v) for v in (*better, *worse)):
        return "unclear (needs 2+ seeds)"
    if better[0] > worse[1]:
        return "yes"
    if better[1] < worse[0]:
        return "no"
    return "unclear (CIs overlap)"


def compare(results, out_path=None) -> str:
    """The comparison as Markdown; written to `out_path` if given."""
    runs = load_all_runs(results)
    pub = published()
    body, finals = [], {}
    for (env_id, preset), rs in runs.items():
        p = pub[env_id][ALGORITHMS[preset][1]]
        lo, hi = p["reward_range"]
        returns = np.concatenate(rs.returns)
        inside = float(np.mean((returns >= lo) & (returns <= hi)))
        text = p.get("text_reward_range")
        inside_text = (f"{100 * np.mean((returns >= text[0]) & (returns <= text[1])):.0f}% "
                       f"of {text[0]} to {text[1]}" if text else "")
        f = rs.final_means()
        ci = iqm_ci(f)
        finals[(env_id, preset)] = ci
        body.append([pub[env_id]["name"], rs.label, f"{lo} to {hi}",
                     f"{fmt(returns.min())} to {fmt(returns.max())}",
                     f"{100 * inside:.0f}%" + (f" ({inside_text})" if inside_text else ""),
                     f"{fmt(iqm(f), 2)} [{fmt(ci[0], 2)}, {fmt(ci[1], 2)}]", str(len(rs.seeds))])
    md = ("# Rerun against the published results\n\n"
          f"Results tree: `{results}`. Published ranges are the paper's Table 3 (for 2DRobot the "
          "abstract's ranges are given in brackets). Final-100 is each seed's mean return over "
          "its last 100 episodes; IQM over seeds with a 95% percentile-bootstrap CI.\n\n")
    md += _md_table(["env", "algorithm", "published reward", "rerun reward (min to max)",
                     "episodes inside published range", "final-100 IQM [95% CI]", "seeds"], body)
    md += "\n## Does DDPG-GWO beat DDPG in this rerun?\n\n"
    lines = []
    for env_id in ENVS:
        base = finals.get((env_id, "ddpg"))
        for preset in ("ddpg-gwo-paper", "ddpg-gwo"):
            if base is not None and (env_id, preset) in finals:
                lines.append(f"- {pub[env_id]['name']}, {ALGORITHMS[preset][0]} over DDPG: "
                             f"{verdict(finals[(env_id, preset)], base)}")
    md += "\n".join(lines or ["- not enough stored runs to compare"]) + "\n"
    md += "\n## Did GWO beat random search at equal budget?\n\n"
    lines = []
    for env_id in ENVS:
        gwo, rnd = load_search(results, env_id, "gwo"), load_search(results, env_id, "random")
        if gwo is None or rnd is None:
            lines.append(f"- {pub[env_id]['name']}: no stored GWO and random search pair")
            continue
        g, r = gwo.best_per_iteration(), rnd.best_per_iteration()
        answer = "yes" if g[-1] > r[-1] else ("tie" if g[-1] == r[-1] else "no")
        lines.append(f"- {pub[env_id]['name']}: {answer} (best fitness GWO {g[-1]:.3f} vs random "
                     f"{r[-1]:.3f}, {len(gwo.fitness)} vs {len(rnd.fitness)} evaluations)")
    md += "\n".join(lines) + "\n"
    if out_path is not None:
        Path(out_path).parent.mkdir(parents=True, exist_ok=True)
        Path(out_path).write_text(md)
    return md
