"""surrogate.md: per group, the trainings a surrogate learns from and its leave-one-search-out
fidelity on the training return and, where recorded, the evaluation return; and beside it,
under results/surrogate/, each group's inputs (one row per training) and the fit's settings,
so that a fit regenerates byte for byte (`reproduce surrogate fit`)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from reproduce.report.markdown import md_table
from reproduce.run.manifest import write_text_atomic
from reproduce.studies.surrogate.data import GROUPS, Samples, load_samples
from reproduce.studies.surrogate.fidelity import MIN_WOLVES, leave_one_search_out
from reproduce.studies.surrogate.model import SEED, SETTINGS

TARGETS = (("train", "training return"), ("eval", "evaluation return"))


def _num(v: float, digits: int = 2) -> str:
    return "n/a" if not np.isfinite(v) else f"{v:.{digits}f}"


def inputs_csv(samples: Samples) -> str:
    """One row per training: search, wolf, training, the position's coordinates (repr), the
    returns (repr; empty for a missing evaluation)."""
    import io

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["search", "wolf", "training", *samples.names, "train_return", "eval_return"])
    for i in range(len(samples)):
        ev = samples.eval[i]
        w.writerow([samples.search[i], samples.wolf[i], int(samples.training[i]),
                    *(repr(float(v)) for v in samples.x[i]), repr(float(samples.train[i])),
                    repr(float(ev)) if np.isfinite(ev) else ""])
    return buf.getvalue()


def group_section(samples: Samples) -> list[str]:
    """One group's part of surrogate.md."""
    env_id, scaled = GROUPS[samples.group]
    md = [f"## {samples.group}", "",
          f"{len(samples)} trainings of {len(samples.searches())} searches ({env_id}, "
          f"{'scaled' if scaled else 'its own'} observation); {int(np.isfinite(samples.eval).sum())} "
          "record an evaluation return.", ""]
    for target, label in TARGETS:
        held = leave_one_search_out(samples, target)
        if not held:
            md += [f"- {label}: no search with {MIN_WOLVES} or more trainings that record it", ""]
            continue
        rows = [[f"`{h.search}`", str(h.n), _num(h.spearman), _num(h.mae), _num(h.pair_order)]
                for h in held]
        med = [float(np.median([getattr(h, k) for h in held])) for k in ("spearman", "pair_order")]
        md += [f"Left-out searches, {label} (median Spearman {_num(med[0])}, median pair order "
               f"{_num(med[1])}):", "",
               md_table(["search left out", "trainings", "Spearman", "MAE", "pair order"], rows), ""]
    return md


def write_surrogate(results="results", out_dir=None, groups=None) -> Path:
    """surrogate.md into `out_dir` (default RESULTS/tables) and each group's inputs and fit
    settings into RESULTS/surrogate/; returns surrogate.md's path."""
    import sklearn

    results = Path(results)
    out = Path(out_dir) if out_dir is not None else results / "tables"
    store = results / "surrogate"
    store.mkdir(parents=True, exist_ok=True)
    out.mkdir(parents=True, exist_ok=True)
    md = ["# A surrogate of DDPG's hyperparameter landscape", "",
          "Written by `reproduce surrogate fit` from every stored search's finished wolves "
          "(reproduce/studies/surrogate/data.py: the default space, uncapped searches, one sample "
          "per training). The model: scikit-learn's ExtraTreesRegressor from a wolf's unit-cube "
          f"position to its return ({', '.join(f'{k}={v}' for k, v in SETTINGS.items())}, seed "
          f"{SEED}). Fidelity, leave-one-search-out: a surrogate fitted to a group's other "
          f"searches predicts each search with at least {MIN_WOLVES} trainings; Spearman is the "
          "rank correlation of prediction and real return, MAE the mean absolute error, pair "
          "order the share of pairs of its trainings the prediction orders as the real returns "
          "do (ties half). The inputs, one row per training, are under `results/surrogate/`.", ""]
    settings = {"model": "sklearn.ensemble.ExtraTreesRegressor", "settings": SETTINGS, "seed": SEED,
                "scikit-learn": sklearn.__version__, "groups": {}}
    for group in groups or GROUPS:
        samples = load_samples(results, group)
        md += group_section(samples)
        write_text_atomic(store / f"{group}.csv", inputs_csv(samples))
        settings["groups"][group] = {"trainings": len(samples), "searches": samples.searches()}
    write_text_atomic(store / "settings.json", json.dumps(settings, indent=2) + "\n")
    path = out / "surrogate.md"
    write_text_atomic(path, "\n".join(md).rstrip("\n") + "\n")
    return path
