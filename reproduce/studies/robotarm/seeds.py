"""Why do some training seeds of one config learn and others not? Per stored seed of an
env x preset: what it did (training returns, protocol successes, its final actor), and
what it started from (its initial actor, its first action, its first reset draws), with a
test of each starting feature between the seeds that learn and those that don't.

    python -m reproduce.studies.robotarm.seeds [--results results] [--env RobotArm-v0]
        [--preset ddpg-gwo] [--out DIR]      (make seeds; DIR/seeds_<env>_<preset>.md)

The starting features are rebuilt from the seed alone, as the graph engine builds a run
(agents.graph_engine.GraphEngine: the seeded initial weights and its stateless reset
stream), without training; the outcome features are read from the stored run. A seed
*learns* when its final-100 mean training return is above 0 (on 2DRobot: it ends most of
its last 100 episodes nearer the target than it started), and *solves* as in the tables
(at least half of its protocol episodes succeed)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from reproduce.run.evaluate import load_actor_weights

FIRST_RESETS = 10  # reset draws of the first episodes, as the graph engine draws them
SATURATED = 0.99


def _observations(env_id: str, cfg: dict, n: int = 200) -> np.ndarray:
    """A fixed sample of start observations of the env (gymnasium resets, seeds 0..n-1)."""
    from envs.make import make_env

    env = make_env(env_id, cfg["time_steps"], env_options=cfg.get("env_options") or {})
    try:
        return np.stack([env.reset(seed=k)[0] for k in range(n)]).astype(np.float32)
    finally:
        env.close()


def _actor_features(actor, obs: np.ndarray) -> dict:
    """How an actor maps the observation sample: live units of each hidden layer (active for
    some observation), the largest |pre-tanh| output, the share of saturated components
    and the spread of its actions over the sample (0 for an actor that ignores its input)."""
    import keras

    x = obs
    live = []
    for layer in actor.layers:
        if not isinstance(layer, keras.layers.Dense):
            continue
        kernel, bias = (np.asarray(w) for w in layer.get_weights())
        pre = x @ kernel + bias
        if layer.name == "action":
            out = np.tanh(pre)
            return {"live_units": "/".join(map(str, live)), "pre_tanh_max": float(np.abs(pre).max()),
                    "saturated": float(np.mean(np.abs(out) > SATURATED)),
                    "action_std": float(out.std(axis=0).max())}
        x = np.maximum(pre, 0.0)
        live.append(int((x > 0).any(axis=0).sum()))
    raise ValueError("the actor has no output layer named 'action'")


def study_seed(run_dir: Path, obs: np.ndarray | None = None) -> dict:
    """The outcome and starting features of one stored run."""
    from agents.graph_engine import GraphEngine
    from reproduce.results.evals import read_eval
    from reproduce.results.tree import ResultsError, read_episodes
    from reproduce.run.evaluate import load_run

    manifest, cfg = load_run(run_dir)
    if manifest.get("status") != "completed" or not (run_dir / "actor.weights.h5").is_file():
        raise ResultsError(f"{run_dir} is not a completed run (status {manifest.get('status')!r}): "
                           "study a tree whose runs have finished")
    env_id, seed = manifest["env_id"], int(manifest["seed"])
    if obs is None:
        obs = _observations(env_id, cfg)
    returns = read_episodes(run_dir / "episodes.csv")["return"]
    positive = np.flatnonzero(returns > 0)
    ev = read_eval(run_dir)
    trainer = GraphEngine(env_id, cfg, seed)  # seeded exactly as the run was; nothing trained
    start = _actor_features(trainer.agent.actor, obs)
    states = [trainer.twin.reset(trainer._seed("reset", k)) for k in range(FIRST_RESETS)]
    first_obs = np.asarray(trainer.twin.observation(states[0]))[None]
    first_mu = np.asarray(trainer.agent.actor(first_obs, training=False))[0]
    load_actor_weights(trainer.agent.actor, run_dir / "actor.weights.h5")
    final = _actor_features(trainer.agent.actor, obs)
    row = {
        "seed": seed, "fitness": float(returns.mean()), "final100": float(returns[-100:].mean()),
        "learns": bool(returns[-100:].mean() > 0),
        "successes": int(np.nansum(ev.success)) if ev is not None else None,
        "solves": ev.solves if ev is not None else None,
        "first_positive_episode": int(positive[0]) if positive.size else None,
        "positive_episodes": int(positive.size), "episodes": int(returns.size),
        "positive_first100": int((returns[:100] > 0).sum()),
        "final_action_std": final["action_std"], "final_saturated": final["saturated"],
        "final_live_units": final["live_units"],
        "init_live_units": start["live_units"], "init_pre_tanh_max": start["pre_tanh_max"],
        "init_action_std": start["action_std"],
        "first_mu": [float(v) for v in first_mu],
    }
    if env_id == "RobotArm-v0":  # the first reset draws: target position (px), joint angles (rad)
        targets = np.stack([np.asarray(s["target"]) for s in states])
        angles = np.stack([np.asarray(s["angles"]) for s in states])
        row["first_target"] = [float(v) for v in targets[0]]
        row["first_distance"] = float(np.asarray(states[0]["prev"]))
        row["first_resets_distance_mean"] = float(np.mean([np.asarray(s["prev"]) for s in states]))
        row["first_angles"] = [float(v) for v in angles[0]]
    return row


# starting features tested between the seeds that learn and those that don't
START_FEATURES = ("init_pre_tanh_max", "init_action_std", "first_mu_0", "first_mu_1",
                  "first_distance", "first_resets_distance_mean")


def _flat(row: dict) -> dict:
    out = dict(row)
    for i, v in enumerate(row.get("first_mu", [])):
        out[f"first_mu_{i}"] = v
    return out


def separation(rows: list[dict]) -> list[dict]:
    """For each starting feature: its range among seeds that learn and those that don't, and
    the two-sided Mann-Whitney U p-value (scipy); None where one group is empty."""
    from scipy.stats import mannwhitneyu

    flat = [_flat(r) for r in rows]
    out = []
    for key in START_FEATURES:
        yes = [r[key] for r in flat if r["learns"] and r.get(key) is not None]
        no = [r[key] for r in flat if not r["learns"] and r.get(key) is not None]
        p = float(mannwhitneyu(yes, no).pvalue) if yes and no else None
        out.append({"feature": key, "learn": (min(yes), max(yes)) if yes else None,
                    "fail": (min(no), max(no)) if no else None, "p": p})
    return out


def first_seeds_test(rows: list[dict], first: int = 5) -> dict:
    """Seeds 0..first-1 (the protocol's first five) against the rest: learners in each and
    the one-sided Fisher exact p of so few learners among the first (scipy)."""
    from scipy.stats import fisher_exact

    head = [r for r in rows if r["seed"] < first]
    rest = [r for r in rows if r["seed"] >= first]
    a, b = sum(r["learns"] for r in head), sum(r["learns"] for r in rest)
    p = float(fisher_exact([[a, len(head) - a], [b, len(rest) - b]], alternative="less").pvalue)
    return {"first": (a, len(head)), "rest": (b, len(rest)), "p": p}


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.3g}"
    if isinstance(v, list):
        return "(" + ", ".join(f"{x:.3g}" for x in v) + ")"
    return str(v)


def study(results, env_id: str, preset: str, out_dir=None, log=sys.stderr) -> Path:
    """Study every stored seed of env x preset; write seeds_<env>_<preset>.md; return its path."""
    from reproduce.results.tree import ResultsError, load_runs
    from reproduce.run.evaluate import load_run

    runs = load_runs(results, env_id, preset)
    if runs is None:
        raise ResultsError(f"no stored runs of {preset} on {env_id} under {Path(results) / 'runs'}")
    obs = _observations(env_id, load_run(runs.dirs[0])[1])
    rows = []
    for d in runs.dirs:
        rows.append(study_seed(d, obs))
        print(f"studied {d}: learns {rows[-1]['learns']}", file=log, flush=True)
    cols = ["seed", "learns", "solves", "successes", "fitness", "final100", "first_positive_episode",
            "positive_episodes", "positive_first100", "final_action_std", "final_saturated",
            "init_live_units", "init_pre_tanh_max", "first_mu"]
    if env_id == "RobotArm-v0":
        cols += ["first_target", "first_distance", "first_resets_distance_mean"]
    test = first_seeds_test(rows)
    lines = [f"# Seeds of `{preset}` on {env_id}: which learn, and what they started from", "",
             "Generated by `python -m reproduce.studies.robotarm.seeds` from the stored runs. "
             "learns: final-100 mean training return > 0; solves: at least half of the 30 "
             "protocol episodes succeed (successes of 30). final_action_std: the largest "
             "spread (std over 200 start observations) of the final actor's action components, "
             "0 for an actor that ignores its input; final_saturated: share of its action "
             f"components with |a| > {SATURATED}. init_*: the actor the seed starts from (live "
             "units of each hidden layer on those observations, largest |pre-tanh| output); "
             "first_mu: its noiseless action at the first training episode's start state; "
             f"first_target, first_distance: that state's target (px) and tip distance (px); "
             f"first_resets_distance_mean: the mean start distance of the first {FIRST_RESETS} "
             "episodes. Every value is computed from the seed as the graph engine builds the run.",
             "", "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(_fmt(r.get(c)) for c in cols) + " |" for r in rows]
    learners = [r["seed"] for r in rows if r["learns"]]
    lines += ["", f"Seeds that learn: {len(learners)} of {len(rows)}"
              + (f" ({', '.join(map(str, learners))})" if learners else "") + ".",
              f"Seeds 0-4: {test['first'][0]} of {test['first'][1]} learn; seeds 5 and up: "
              f"{test['rest'][0]} of {test['rest'][1]}; one-sided Fisher exact p (so few among "
              f"seeds 0-4 by chance) = {test['p']:.3g}.", "",
              "Starting features, seeds that learn against seeds that don't (two-sided "
              "Mann-Whitney U):", "", "| feature | learn (min to max) | fail (min to max) | p |",
              "|---|---|---|---|"]
    for s in separation(rows):
        rng = [("-" if v is None else f"{v[0]:.3g} to {v[1]:.3g}") for v in (s["learn"], s["fail"])]
        lines.append(f"| {s['feature']} | {rng[0]} | {rng[1]} | {_fmt(s['p'])} |")
    out_dir = Path(out_dir) if out_dir else Path(results) / "tables"
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"seeds_{env_id}_{preset}.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def main(argv=None) -> int:
    from reproduce.studies.robotarm.options import add_seeds_arguments

    parser = argparse.ArgumentParser(prog="python -m reproduce.studies.robotarm.seeds",
                                     description=__doc__.split("\n\n")[0])
    add_seeds_arguments(parser)
    return run(parser.parse_args(argv))


def run(args) -> int:
    """`reproduce seeds`: write the seed study's table; 0, or 2 with one line."""
    from reproduce.config import ConfigError
    from reproduce.results.tree import ResultsError

    try:
        path = study(args.results, args.env, args.preset, args.out)
    except (ResultsError, ConfigError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    import os

    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    import agents  # noqa: F401  (TensorFlow's environment defaults, before TF loads)

    sys.exit(main())
