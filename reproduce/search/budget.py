"""A search's budget in env steps: what its settings imply before it starts (`budget`, the
line `reproduce search` prints and search.json records), what its finished iterations
have spent (`budget_spent`), whether `--budget-env-steps` or the last iteration ends
it (`budget_reached`, `search_done`), and GWO's exploration factor under the search's
`--schedule`, which `budget` counts in the env steps spent (`exploration_factor`)."""

from __future__ import annotations

import numpy as np

from optimizer.gwo import budget_exploration_factor
from reproduce.search.schema import setting


def _capped(space, name: str, base: dict, cap: int | None) -> tuple[int, int, float]:
    """(min, max, mean over the unit interval) of a budget key after the cap."""
    if name in space.names:
        p = space[name]
        u = (np.arange(20000) + 0.5) / 20000
        values = np.array([p.decode([x]) for x in u], dtype=float)
    elif isinstance(base.get(name), int):
        values = np.array([base[name]], dtype=float)
    elif cap is not None:
        values = np.array([cap], dtype=float)
    else:
        return 0, 0, 0.0
    if cap is not None:
        values = np.minimum(values, cap)
    return int(values.min()), int(values.max()), float(values.mean())


def budget(settings: dict, space, base: dict) -> dict:
    """The budget a search implies, in numbers and in one plain sentence."""
    wolves, iterations = settings["wolves"], settings["iterations"]
    e_lo, e_hi, e_mean = _capped(space, "episodes", base, settings["max_episodes"])
    t_lo, t_hi, t_mean = _capped(space, "time_steps", base, settings["max_time_steps"])
    n = wolves * iterations
    k = int(setting(settings, "fitness_seeds"))  # --fitness-seeds: trainings per wolf
    per_max, per_mean = k * e_hi * t_hi, k * e_mean * t_mean
    caps = [f"--{k.replace('_', '-')} {settings[k]}" for k in ("max_episodes", "max_time_steps")
            if settings[k] is not None]
    text = (f"{wolves} wolves x {iterations} iterations"
            + (f" x {k} trainings (--fitness-seeds)" if k > 1 else "")
            + f" = {n * k} DDPG trainings of "
            f"{e_lo}..{e_hi} episodes x {t_lo}..{t_hi} steps"
            f" ({'capped by ' + ', '.join(caps) if caps else 'uncapped'}): at most "
            f"{n * per_max:,} env steps, about {n * per_mean:,.0f} for wolves spread "
            "uniformly over the space")
    limit = settings.get("budget_env_steps")
    if limit is not None:
        text += (f"; and no iteration starts once the iterations before it spent "
                 f"{limit:,} env steps (--budget-env-steps)")
    extra = {} if limit is None else {"budget_env_steps": limit}
    extra.update({} if k == 1 else {"trainings_per_wolf": k})
    return {**extra, "wolves": wolves, "iterations": iterations, "evaluations": n,
            "max_episodes": settings["max_episodes"], "max_time_steps": settings["max_time_steps"],
            "episodes_per_wolf": [e_lo, e_hi], "time_steps_per_episode": [t_lo, t_hi],
            "env_steps_per_wolf_max": per_max, "env_steps_per_wolf_mean": per_mean,
            "env_steps_max": n * per_max, "env_steps_expected": n * per_mean, "text": text}


def budget_spent(rows: dict, iteration: int) -> int:
    """Env steps of the evaluations of the iterations before `iteration`."""
    return sum(r["env_steps"] for (it, _), r in rows.items() if it < iteration)


def budget_reached(settings: dict, rows: dict, iteration: int) -> bool:
    """Whether --budget-env-steps stops the search before `iteration`: the evaluations of
    all earlier iterations (complete, so in generation order) spent at least N env steps."""
    limit = settings.get("budget_env_steps")
    return limit is not None and budget_spent(rows, iteration) >= limit


def search_done(opt, settings: dict, rows: dict) -> bool:
    """Every iteration done, or the env-step budget reached."""
    return opt.done or budget_reached(settings, rows, opt.iteration)


def exploration_factor(opt, settings: dict, rows: dict, iteration: int) -> float:
    """GWO's a for the move after `iteration` under the search's schedule: the paper's
    2 - 2t/T (``--schedule iterations``, the optimizer's own), or 2 (1 - S/N) with S the
    env steps of the iterations before it and N ``--budget-env-steps`` (``--schedule
    budget``)."""
    if settings.get("schedule") == "budget":
        return budget_exploration_factor(budget_spent(rows, iteration), settings["budget_env_steps"])
    return opt.exploration_factor(iteration)
