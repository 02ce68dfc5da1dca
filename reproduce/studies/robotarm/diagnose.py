"""2DRobot: what blocks learning. Measures, from the stored actors of RobotArm-v0 runs and
under the evaluation protocol (reproduce/run/evaluate.py: PROTOCOL_EPISODES noiseless
episodes of PROTOCOL_TIME_STEPS steps from the env's fixed episode seeds, gym engine), how
often a joint sits at its limit, how saturated the actor's tanh is, and how often the
tip ends within tolerance; written to results/tables/diagnosis_robotarm.md (and .csv).

    python -m reproduce.studies.robotarm.diagnose [--results results] [--out DIR] [--workers N]
                                                                           (make diagnose)

The episodes are those of `reproduce evaluate RUN_DIR` (the same env construction, seeds,
actor call and length); where a run holds a protocol eval.csv, the returns measured here
are checked against it, and the table says so.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import numpy as np

from reproduce.run.evaluate import load_actor_weights

ENV_ID = "RobotArm-v0"
# unscaled (the paper's observation) and the scale_obs deviation, Table 1 and Table 4 values,
# and the paper-scale search's best wolf once its runs are stored (a preset without runs is skipped)
PRESETS = ("ddpg", "ddpg-gwo-paper", "ddpg-scaled", "ddpg-gwo-paper-scaled", "ddpg-gwo")
SATURATED = 0.99  # |a| above this: the actor's tanh is saturated
COLUMNS = ("preset", "seed", "episodes", "steps", "eval_return_mean", "eval_return_per_step",
           "success_rate", "within_tolerance_frac", "joint_at_limit_frac", "t1_at_limit_frac",
           "t2_at_limit_frac", "both_at_limit_frac", "saturated_action_frac",
           "final_distance_mean", "matches_eval_csv")


def protocol() -> tuple[int, int]:
    """The evaluation protocol's (episodes, steps per episode), read when called."""
    from reproduce.run import evaluate

    return evaluate.PROTOCOL_EPISODES, evaluate.PROTOCOL_TIME_STEPS


def diagnose_run(run_dir, episodes_steps: tuple[int, int] | None = None) -> dict:
    """The diagnosis of one stored RobotArm-v0 run under the evaluation protocol
    (`episodes_steps`: its (episodes, steps per episode), default protocol())."""
    from agents.engines import build
    from envs.robot_arm import HALF_PI
    from reproduce.run.evaluate import PROTOCOL_NAME, load_run, protocol_base_seed

    episodes, time_steps = episodes_steps or protocol()
    run_dir = Path(run_dir)
    manifest, cfg = load_run(run_dir)
    if manifest["env_id"] != ENV_ID:
        raise ValueError(f"{run_dir} is a {manifest['env_id']} run; the diagnosis is for {ENV_ID}")
    cfg = {**cfg, "time_steps": time_steps}
    base = protocol_base_seed(ENV_ID)
    env, agent = build(ENV_ID, cfg, base)
    load_actor_weights(agent.actor, run_dir / "actor.weights.h5")
    tolerance = env.unwrapped.tolerance
    returns, success, final_distance = [], [], []
    steps = inside = t1_lim = t2_lim = any_lim = both_lim = saturated = 0
    try:
        for k in range(episodes):
            obs, _ = env.reset(seed=base + k)
            total, done, distance = 0.0, False, None
            while not done:
                action = agent.act(obs)
                saturated += int(np.sum(np.abs(action) > SATURATED))
                obs, reward, terminated, truncated, info = env.step(action)
                angles = env.unwrapped.angles
                at = (angles == 0.0) | (angles == HALF_PI)
                t1_lim += int(at[0])
                t2_lim += int(at[1])
                any_lim += int(at.any())
                both_lim += int(at.all())
                distance = float(info["distance"])
                inside += int(distance < tolerance)
                total += float(reward)
                steps += 1
                done = terminated or truncated
            returns.append(total)
            success.append(distance < tolerance)
            final_distance.append(distance)
    finally:
        env.close()
    act_dim = env.action_space.shape[0]
    return {
        "preset": manifest.get("preset"), "seed": int(manifest["seed"]),
        "episodes": episodes, "steps": steps,
        "eval_return_mean": float(np.mean(returns)),
        "eval_return_per_step": float(np.sum(returns) / steps),
        "success_rate": float(np.mean(success)), "within_tolerance_frac": inside / steps,
        "joint_at_limit_frac": any_lim / steps, "t1_at_limit_frac": t1_lim / steps,
        "t2_at_limit_frac": t2_lim / steps, "both_at_limit_frac": both_lim / steps,
        "saturated_action_frac": saturated / (steps * act_dim),
        "final_distance_mean": float(np.mean(final_distance)),
        "matches_eval_csv": _matches_eval_csv(run_dir, returns, PROTOCOL_NAME),
        "_returns": returns,
    }


def _matches_eval_csv(run_dir: Path, returns, protocol: str) -> str:
    """'yes'/'NO' if the run holds a protocol eval.csv to compare returns with, else 'n/a'."""
    meta, rows = run_dir / "eval.json", run_dir / "eval.csv"
    try:
        if json.loads(meta.read_text()).get("protocol") != protocol:
            return "n/a"
        with open(rows, newline="") as fh:
            stored = [float(r["return"]) for r in csv.DictReader(fh)]
    except (OSError, ValueError, KeyError):
        return "n/a"
    return "yes" if stored == [float(r) for r in returns] else "NO"


def _pct(x: float) -> str:
    return f"{100 * x:.1f}%"


def _md(rows: list[dict], per_preset: list[dict]) -> str:
    from reproduce.results.tree import ALGORITHMS
    from reproduce.run.evaluate import PROTOCOL_EPISODES, PROTOCOL_TIME_STEPS

    def label(preset):
        return ALGORITHMS.get(preset, (preset,))[0]

    head = ["algorithm (preset)", "runs", "eval return (mean)", "eval return per step",
            "success rate", "steps within tolerance", "steps with a joint at its limit",
            "t1 at limit", "t2 at limit", "both at limits", "actions with \\|a\\| > 0.99",
            "final distance (px)"]
    lines = ["# 2DRobot: what blocks learning (diagnosis of the stored actors)", "",
             f"Generated by `make diagnose` (python -m reproduce.studies.robotarm.diagnose) from the "
             f"stored actors of RobotArm-v0 under the evaluation protocol: {PROTOCOL_EPISODES} "
             f"noiseless episodes of {PROTOCOL_TIME_STEPS} steps per run, the env's fixed "
             "episode seeds, gym engine. Rows marked (deviation) use the scale_obs env option "
             "(observation divided by [200, 200, pi/2, pi/2]); the others are the paper's "
             "observation. A joint is at its limit when it sits at 0 or pi/2 after the step; "
             "an action component is saturated when |a| > 0.99 (the actor's tanh output); "
             "success is the tip within tolerance (10 px) at the last step. Fractions are "
             "over every step (and action component) of every episode of every seed.", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in per_preset:
        lines.append("| " + " | ".join([
            f"{label(r['preset'])} (`{r['preset']}`)", str(r["runs"]), f"{r['eval_return_mean']:.1f}",
            f"{r['eval_return_per_step']:.3f}", _pct(r["success_rate"]),
            _pct(r["within_tolerance_frac"]), _pct(r["joint_at_limit_frac"]),
            _pct(r["t1_at_limit_frac"]), _pct(r["t2_at_limit_frac"]),
            _pct(r["both_at_limit_frac"]), _pct(r["saturated_action_frac"]),
            f"{r['final_distance_mean']:.1f}"]) + " |")
    lines += ["", "Per run:", "",
              "| preset | seed | eval return (mean) | success rate | joint at limit | "
              "\\|a\\| > 0.99 | final distance (px) | returns equal the stored eval.csv |",
              "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| `{r['preset']}` | {r['seed']} | {r['eval_return_mean']:.1f} | "
                     f"{_pct(r['success_rate'])} | {_pct(r['joint_at_limit_frac'])} | "
                     f"{_pct(r['saturated_action_frac'])} | {r['final_distance_mean']:.1f} | "
                     f"{r['matches_eval_csv']} |")
    return "\n".join(lines) + "\n"


def _pool(rows: list[dict]) -> dict:
    """Pool the runs of one preset: every step of every episode of every seed counts once."""
    steps = sum(r["steps"] for r in rows)
    episodes = sum(r["episodes"] for r in rows)

    def by_steps(key):
        return sum(r[key] * r["steps"] for r in rows) / steps

    def by_episodes(key):
        return sum(r[key] * r["episodes"] for r in rows) / episodes

    out = {"preset": rows[0]["preset"], "runs": len(rows), "steps": steps}
    for key in ("within_tolerance_frac", "joint_at_limit_frac", "t1_at_limit_frac",
                "t2_at_limit_frac", "both_at_limit_frac", "saturated_action_frac",
                "eval_return_per_step"):
        out[key] = by_steps(key)
    for key in ("eval_return_mean", "success_rate", "final_distance_mean"):
        out[key] = by_episodes(key)
    return out


def _diagnose_in_folder(job: tuple[str, Path, tuple[int, int]]) -> dict:
    """diagnose_run of one (preset folder, run dir, protocol), named by its folder: a run
    trained from a --config file records no preset. The protocol is the caller's, so that
    spawned workers run the episodes their parent would."""
    preset, run_dir, episodes_steps = job
    r = diagnose_run(run_dir, episodes_steps)
    r.pop("_returns")
    r["preset"] = preset
    return r


def diagnose(results="results", out_dir=None, presets=PRESETS, log=sys.stderr, workers: int = 1) -> Path:
    """Diagnose every stored run of `presets` on RobotArm-v0, `workers` runs at a time (each
    run's numbers are the same whatever the count); write the table; return its path."""
    results = Path(results)
    out_dir = Path(out_dir) if out_dir else results / "tables"
    jobs, episodes_steps = [], protocol()
    for preset in presets:
        base = results / "runs" / ENV_ID / preset
        dirs = sorted((d for d in base.glob("seed*") if (d / "actor.weights.h5").is_file()),
                      key=lambda d: int(d.name[4:]) if d.name[4:].isdigit() else 1 << 30)
        jobs += [(preset, d, episodes_steps) for d in dirs]
    if not jobs:
        raise ValueError(f"no stored {ENV_ID} runs of {', '.join(presets)} under {results / 'runs'}")
    if workers > 1:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        pool = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"))
        done = pool.map(_diagnose_in_folder, jobs)
    else:
        pool, done = None, map(_diagnose_in_folder, jobs)
    rows = []
    try:
        for (_, d, _), r in zip(jobs, done):
            print(f"diagnosed {d}: success {r['success_rate']:.2f}, joint at limit "
                  f"{r['joint_at_limit_frac']:.2f}, saturated {r['saturated_action_frac']:.2f}",
                  file=log, flush=True)
            rows.append(r)
    finally:
        if pool is not None:
            pool.shutdown(cancel_futures=True)
    pooled = [_pool([r for r in rows if r["preset"] == preset]) for preset in presets
              if any(r["preset"] == preset for r in rows)]
    out_dir.mkdir(parents=True, exist_ok=True)
    with open(out_dir / "diagnosis_robotarm.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    path = out_dir / "diagnosis_robotarm.md"
    path.write_text(_md(rows, pooled))
    return path


def main(argv=None) -> int:
    from reproduce.studies.robotarm.options import add_diagnose_arguments

    parser = argparse.ArgumentParser(prog="python -m reproduce.studies.robotarm.diagnose",
                                     description=__doc__.split("\n\n")[0])
    add_diagnose_arguments(parser)
    return run(parser.parse_args(argv))


def run(args) -> int:
    """`reproduce diagnose`: write the diagnosis table; 0, or 2 with one line."""
    try:
        path = diagnose(args.results, args.out, tuple(args.preset or PRESETS), workers=args.workers)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    import os

    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    import agents  # noqa: F401  (TensorFlow's environment defaults, before TF loads)

    sys.exit(main())
