"""Hyperparameter importances (reproduce.studies.importance.rank, `reproduce importance`):
the evaluators on a fitness of one known dimension, the reading of stored searches (which
column is which fitness, pruned wolves, the budget), Table 4's values against the best
wolves, byte-identical output, bad input, and README's excerpt of the stored table."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from testroot import ROOT

from optimizer.space import SearchSpace
from reproduce.results.tree import ResultsError, load_search
from reproduce.studies.importance import rank as imp
from reproduce.studies.importance import report

REPO = ROOT
MC = "MountainCarContinuous-v0"


def uniform_wolves(n: int, seed: int = 0):
    """n uniform draws of the default space, as (space, X in dim order, decoded configs)."""
    space = SearchSpace.load()
    U = np.random.default_rng(seed).random((n, space.dims))
    configs = space.decode_population(U)
    X = np.array([[v for p in space.params for v in
                   (c[p.name] if p.width == 2 else [c[p.name]])] for c in configs], dtype=float)
    return space, X, configs


def test_a_fitness_of_one_dimension_ranks_it_first_and_the_others_near_zero():
    space, X, _ = uniform_wolves(300)
    g = space.dim_names.index("gamma")
    y = -np.abs(X[:, g] - 0.95)  # the best wolves have gamma near 0.95, whatever the rest
    point = imp.ped_anova(space, X, y)
    assert point.shape == (space.dims,) and point.sum() == pytest.approx(1.0)
    assert int(np.argmax(point)) == g and point[g] > 0.5
    assert np.delete(point, g).max() < 0.06
    low, high = imp.bootstrap_interval(space, X, y, reps=10)
    assert np.all(low <= high) and low[g] > 1 / space.dims
    ranking = imp.Ranking(imp.SAMPLES[0], "train", imp.Wolves(space, X, y), point, low, high)
    assert ranking.rank()[g] == 1 and ranking.stands_out() == [g]
    forest = imp.fanova(space, X, y)
    assert int(np.argmax(forest)) == g and forest[g] > 0.8


def test_distributions_follow_the_space_with_log_kinds_as_log():
    from optuna.distributions import FloatDistribution, IntDistribution

    d = imp.distributions(SearchSpace.load())
    assert list(d)[:3] == ["episodes", "time_steps", "exploration"]
    assert d["critic_lr"] == FloatDistribution(1e-4, 1e-2, log=True)
    assert d["memory_size"] == IntDistribution(10000, 100000, log=True)
    assert d["actor_layers[1]"] == IntDistribution(8, 128)
    assert d["gamma"] == FloatDistribution(0.9, 0.999)


def _write_search(root: Path, env_id: str, name: str, rows: list[dict], settings: dict,
                  status: str = "completed", columns=None) -> Path:
    d = root / "search" / env_id / name
    d.mkdir(parents=True)
    columns = columns or list(rows[0])
    with open(d / "wolves.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=columns)
        w.writeheader()
        w.writerows(rows)
    space = SearchSpace.load()
    (d / "search.json").write_text(json.dumps(
        {"status": status, "settings": {"space": space.to_dict(), "env_id": env_id, **settings}}))
    return d


def _rows(configs, fitness, **extra) -> list[dict]:
    rows = []
    for k, (c, f) in enumerate(zip(configs, fitness)):
        row = {"iteration": k // 10, "wolf": k % 10, "seed": k}
        row.update({n: (",".join(map(str, v)) if isinstance(v, list) else v) for n, v in c.items()})
        row.update({"env_steps": 1000, "fitness": f, "status": "ok"})
        row.update({n: (v[k] if isinstance(v, (list, np.ndarray)) else v) for n, v in extra.items()})
        rows.append(row)
    return rows


def test_the_columns_read_as_each_fitness_and_pruned_failed_and_over_budget_wolves_are_left_out(tmp_path):
    space, X, configs = uniform_wolves(40, seed=1)
    train, ev = np.arange(40.0), -np.arange(40.0)
    rows = _rows(configs, ev, train_return=train, eval_return=ev)  # an --fitness eval search
    rows[3]["status"], rows[5]["status"], rows[7]["eval_return"] = "pruned", "failed: NaN", "nan"
    # generation order (iteration, wolf) decides what fits in N, not the file's order
    rows[38], rows[39] = rows[39], rows[38]
    _write_search(tmp_path, MC, "s", rows, {"fitness": "eval", "budget_env_steps": 39_000})
    log = load_search(tmp_path, MC, "s")
    assert imp.fitness_column(log, "train") == "train_return"
    assert imp.fitness_column(log, "eval") == "eval_return"
    Xt, yt = imp.sample_wolves(log, "train")
    kept = [k for k in range(39) if k not in (3, 5)]  # wolf 39 is past N, 3 pruned, 5 failed
    assert yt.tolist() == [float(k) for k in kept]
    assert np.array_equal(Xt, X[kept])
    _, ye = imp.sample_wolves(log, "eval")
    assert ye.tolist() == [-float(k) for k in kept if k != 7]
    # a search older than --fitness: its fitness column is the train fitness, no eval
    old = _rows(configs, train)
    _write_search(tmp_path, MC, "old", old, {})
    log = load_search(tmp_path, MC, "old")
    assert imp.fitness_column(log, "train") == "fitness" and imp.fitness_column(log, "eval") is None
    assert imp.sample_wolves(log, "eval")[1].size == 0


def test_the_stored_tpe_searches_read_without_their_pruned_wolves():
    for k in range(3):
        log = load_search(REPO / "results", MC, f"tuners/tpe-s{k}")
        at_n = imp.rows_at_budget(log)
        pruned = sum(log.rows[i]["status"] == "pruned" for i in at_n)
        ok = [i for i in at_n if log.rows[i]["status"] == "ok"]
        assert pruned > 0
        X, y = imp.sample_wolves(log, "train")
        assert y.tolist() == [float(log.rows[i]["fitness"]) for i in ok]
        first = log.rows[ok[0]]
        assert X[0, log_dim(log, "critic_layers[1]")] == int(first["critic_layers"].split(",")[1])
        assert X[0, log_dim(log, "tau")] == float(first["tau"])


def log_dim(log, name: str) -> int:
    return log.search_space().dim_names.index(name)


def test_table4_values_and_where_they_sit_against_the_best_tenth():
    space = SearchSpace.load()
    pub = report.published_values(MC, space)
    assert pub[space.dim_names.index("tau")] == 0.00034
    assert pub[space.dim_names.index("critic_layers[0]")] == 63
    # 20 wolves: the best 10% are the two of highest fitness, with gamma 0.91 and 0.93
    _, X, _ = uniform_wolves(20)
    g = space.dim_names.index("gamma")
    X[:, g] = 0.99
    X[[4, 9], g] = [0.93, 0.91]
    y = np.zeros(20)
    y[[4, 9]] = [2.0, 1.0]
    r = imp.Ranking(imp.SAMPLES[0], "train", imp.Wolves(space, X, y))
    assert report.best_region(r, g) == pytest.approx((0.92, 0.915, 0.925))
    assert [report._where(v, 0.915, 0.925) for v in (0.9, 0.92, 0.989)] == ["below", "inside", "above"]


def _tree(tmp_path: Path, n: int = 60) -> Path:
    """A results tree with one tuner-study random search on MountainCar whose fitness is
    highest where tau is near 0.003."""
    space, X, configs = uniform_wolves(n, seed=2)
    tau = X[:, space.dim_names.index("tau")]
    _write_search(tmp_path, MC, "tuners/random-s0", _rows(configs, -np.abs(np.log(tau / 0.003))),
                  {"method": "random", "budget_env_steps": 20_000_000})
    return tmp_path


def test_the_command_writes_the_same_bytes_twice_and_ranks_what_it_reads(tmp_path, capsys, monkeypatch):
    from reproduce.cli import main

    monkeypatch.setattr(imp, "BOOTSTRAP", 5)
    root = _tree(tmp_path / "results")
    outs = []
    for k in range(2):
        out, fig = tmp_path / f"t{k}", tmp_path / f"f{k}"
        assert main(["importance", "--results", str(root), "--out", str(out), "--figures", str(fig)]) == 0
        outs.append(((out / "importance.md").read_bytes(), (fig / "importance.png").read_bytes()))
    assert outs[0] == outs[1]
    md = outs[0][0].decode()
    finding = next(line for line in md.splitlines() if line.startswith("- **MountainCarContinuous**"))
    # one of the sample's 3 searches is stored: its count says "so far"
    assert "random search, train fitness (60 wolves so far): tau " in finding
    assert "PED-ANOVA's top three: tau " in finding
    assert "| tau | " in md and "GWO" not in md.split("## Findings")[1]  # no GWO sample stored


def test_one_search_anywhere_is_ranked_and_printed_without_writing(tmp_path, capsys, monkeypatch):
    from reproduce.cli import main

    monkeypatch.setattr(imp, "BOOTSTRAP", 5)
    root = _tree(tmp_path / "results")
    search = root / "search" / MC / "tuners" / "random-s0"
    elsewhere = tmp_path / "mine"
    search.rename(elsewhere)  # a user's own search, outside any results tree
    before = sorted(p.name for p in tmp_path.rglob("*"))
    assert main(["importance", "--search", str(elsewhere)]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"# Importances of the search in `{elsewhere}`")
    finding = next(line for line in out.splitlines() if line.startswith("- **MountainCarContinuous**"))
    assert "random, `mine`, train fitness (60 wolves): " in finding and "PED-ANOVA's top three: tau " in finding
    assert "fANOVA's top three:" in finding and "## Summary" not in out
    assert sorted(p.name for p in tmp_path.rglob("*")) == before
    for argv, message in ((["--search", str(tmp_path)], f"{tmp_path} is not a search directory"),
                          (["--search", str(elsewhere), "--out", str(tmp_path / "t")], "takes no --out")):
        assert main(["importance", *argv]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("error: ") and message in err[0]


@pytest.mark.parametrize("make, message", [
    (lambda root: root.mkdir(), "no stored searches to rank importances from under "),
    (lambda root: None, "results directory not found: "),
])
def test_a_tree_without_searches_is_one_error_line(tmp_path, capsys, make, message):
    from reproduce.cli import main

    root = tmp_path / "results"
    make(root)
    assert main(["importance", "--results", str(root), "--out", str(tmp_path / "t"),
                 "--figures", str(tmp_path / "f")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: " + message)
    assert not (tmp_path / "t").exists() and not (tmp_path / "f").exists()


def test_if_stored_writes_nothing_for_a_tree_without_its_searches(tmp_path, capsys):
    from reproduce.cli import main

    root = tmp_path / "results"
    (root / "search" / MC / "random-small").mkdir(parents=True)  # not a sample's search
    assert main(["importance", "--results", str(root), "--out", str(tmp_path / "t"),
                 "--figures", str(tmp_path / "f"), "--if-stored"]) == 0
    assert "importance.md not written" in capsys.readouterr().out
    assert not (tmp_path / "t").exists() and not (tmp_path / "f").exists()


def test_a_malformed_wolves_csv_is_one_error_line_naming_it(tmp_path, capsys):
    from reproduce.cli import main

    root = _tree(tmp_path / "results")
    path = root / "search" / MC / "tuners" / "random-s0" / "wolves.csv"
    text = path.read_text().splitlines()
    header = text[0].split(",")
    cells = next(csv.reader([text[5]]))
    cells[header.index("critic_layers")] = "12"  # one layer where the pair needs two
    text[5] = ",".join(f'"{c}"' if "," in c else c for c in cells)
    path.write_text("\n".join(text) + "\n")
    assert main(["importance", "--results", str(root), "--out", str(tmp_path / "t"),
                 "--figures", str(tmp_path / "f")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"error: malformed {path}: wolf 0:4: critic_layers = '12'"]
    with pytest.raises(ResultsError, match="malformed"):
        imp.rank_all(root)


@pytest.mark.parametrize("doc, part", [("README.md", "## Summary"), ("docs/REPRODUCTION.md", "## Findings")])
def test_readme_and_reproduction_quote_the_stored_importance_md_exactly(doc, part):
    from reproduce.report.readme import excerpts, sections

    parts = sections((REPO / "results" / "tables" / "importance.md").read_text())
    quoted = excerpts((REPO / doc).read_text(), "importance.md")
    assert [name for name, _ in quoted] == [part]
    assert quoted[0][1] == parts[part], f"{doc}'s excerpt of importance.md is stale: make importance"


def test_summary_line_gives_each_sample_one_heading_for_all_its_fitnesses():
    """README's bullet: a sample ranked under two fitnesses is named once, with its count
    while it is incomplete; the first of each top three carries its interval, and a
    dimension whose interval lies above the even share is marked."""
    space = SearchSpace.load()
    d = space.dims
    names = space.dim_names

    def ranking(sample, fitness, first, second, third, low_first, complete=True, n=40):
        point = np.full(d, 0.01)
        point[[first, second, third]] = [0.5, 0.2, 0.1]
        low, high = np.zeros(d), np.full(d, 0.9)
        low[first] = low_first
        wolves = imp.Wolves(space, np.zeros((n, d)), np.zeros(n), complete=complete)
        return imp.Ranking(sample, fitness, wolves, point=point, low=low, high=high)

    mc = imp.Sample(MC, "random search", "", {})
    ra = imp.Sample("RobotArm-v0", "random search, paper's obs", "", {})
    gwo = imp.Sample(MC, "GWO (clustered)", "", {}, clustered=True)
    line = report.summary_line([
        ranking(mc, "train", 0, 1, 2, 0.2),               # 0.2 > 1/d: stands out
        ranking(gwo, "train", 3, 4, 5, 0.3),              # clustered: left out
        ranking(ra, "train", 6, 7, 8, 0.0, complete=False, n=146),
        ranking(ra, "eval", 8, 7, 6, 0.2, complete=False, n=146)])
    assert line == (
        f"- **Which hyperparameters matter?** PED-ANOVA's top three for the best 10% of "
        f"random-search wolves (first's importance [95% CI]; †: CI above the even share {1 / d:.2f}): "
        f"MountainCarContinuous, train fitness: {names[0]}† 0.50 [0.20, 0.90], "
        f"{names[1]}, {names[2]}; 2DRobot (paper's obs, 146 wolves so far), train fitness: "
        f"{names[6]} 0.50 [0.00, 0.90], {names[7]}, {names[8]}; eval fitness: {names[8]}† 0.50 "
        f"[0.20, 0.90], {names[7]}, {names[6]}.")
