"""Tests of reproduce.bench (bench, paths, flops, threads, report) and its baseline
reproduce/bench/kerasio_loop.py on a tiny budget:
the structure and consistency of the report (rounds, medians, ratios, markdown rows,
thread comparison, written files, the CLI), finite losses from every path, and the FLOP
count of an update against a hand count. Speed itself is not tested."""

import copy
import json
import math
import statistics

import pytest

from reproduce.bench import bench, flops, paths, report, threads

MC = "MountainCarContinuous-v0"
PRESETS = ("ddpg", "ddpg-gwo-paper")
SETS = ("time_steps=60",)


def close(x, y):
    return x == pytest.approx(y, rel=1e-2, abs=6e-3)


def test_update_flops_hand_count():
    # obs 2, act 1, actor [3], critic [4], batch 5. MACs per sample: actor 2*3 + 3*1 = 9,
    # critic (2+1)*4 + 4*1 = 16. Target actor 9, target critic 16, critic forward 16 and
    # backward 2*16, actor forward 9, critic forward 16, critic backward to the action 16,
    # actor backward 2*9: 132 MACs, 2 FLOPs each, 5 samples.
    cfg = {"actor_layers": [3], "critic_layers": [4], "batch_size": 5}
    assert flops.update_flops(2, 1, cfg) == 1320
    from reproduce.search.eta.cost import flops_per_step

    # the cost model's env step: the same gradient step, plus the actor on one observation
    assert flops_per_step(2, 1, [4], [3], 5) == 1320 + 2 * 9


def check_runs(result):
    """Every path ran every round with finite losses; summaries and ratios are the
    quotients of the measured rounds."""
    assert [(r["env_id"], r["preset"]) for r in result["runs"]] == [(MC, p) for p in PRESETS]
    for run in result["runs"]:
        assert run["time_steps"] == 60
        assert list(run["engines"]) == list(paths.ENGINES)
        base = run["engines"]["kerasio"]
        base_rates = [r["steps"] / r["wall_s"] for r in base["rounds"]]
        for name, e in run["engines"].items():
            assert len(e["rounds"]) == 3 and all(r["steps"] > 0 for r in e["rounds"]), name
            assert e["warmup_steps"] > 0 and e["warmup_s"] > 0, name
            assert math.isfinite(e["critic_loss"]) and math.isfinite(e["actor_loss"]), name
            rates = [r["steps"] / r["wall_s"] for r in e["rounds"]]
            # rates are stored to 0.1 step/s (a slow round on a busy machine runs ~5 step/s)
            assert e["steps_per_s"] == pytest.approx(rates, rel=1e-3, abs=0.05)
            assert e["median"] == pytest.approx(statistics.median(rates), rel=1e-3, abs=0.05)
            assert (e["min"], e["max"]) == pytest.approx((min(rates), max(rates)), rel=1e-3, abs=0.05)
            assert close(e["ratio_to_kerasio"], e["median"] / base["median"]), name
            paired = [x / b for x, b in zip(rates, base_rates)]
            assert close(e["ratio_min"], min(paired)) and close(e["ratio_max"], max(paired)), name
        assert base["ratio_to_kerasio"] == 1.0
        assert run["engines"]["graph"]["compile_s"] > 0
        b = run["graph_breakdown"]
        assert b["update_mflop"] * 1e6 * b["updates_per_s"] / 1e9 == pytest.approx(b["update_gflop_s"], rel=2e-2)
        assert "no_update_steps_per_s" not in b  # breakdown="flops"
    assert result["numpy_matmul_gflop_s"] > 0 and result["numpy_layer_gflop_s"] > 0
    assert result["numpy_one_thread"]["numpy_matmul_gflop_s"] > 0
    assert result["numpy_one_thread"]["thread_env"]["OPENBLAS_NUM_THREADS"] == "1"


def check_threads(result):
    """Each thread setting ran in its own process, which saw its TF_NUM_* settings."""
    (row,) = result["threads"]
    assert (row["env_id"], row["preset"], row["engine"]) == (MC, "ddpg", "kerasio")
    for name, intra, inter in threads.THREAD_SETTINGS:
        s = row["settings"][name]
        assert "error" not in s, s
        assert s["env_seen"] == {"TF_NUM_INTRAOP_THREADS": intra, "TF_NUM_INTEROP_THREADS": inter}
        assert len(s["steps_per_s"]) == 3 and s["os_threads"] > 0
    s = row["settings"]
    assert close(row["ratio_1x1_to_default"], s["1x1"]["median"] / s["tf-default"]["median"])


def check_markdown(result):
    """One row per env, preset and engine in the steps/s table."""
    lines = report.format_table(result).splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("| env | preset | engine | steps/s"))
    rows = []
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        rows.append(tuple(c.strip() for c in line.strip("|").split("|")[:3]))
    assert sorted(rows) == sorted((MC, p, paths.ENGINE_LABELS[e]) for p in PRESETS for e in paths.ENGINES)
    text = "\n".join(lines)
    assert "1 intra / 1 inter" in text and result["machine"]["cpu_model"] in text


def check_cli(result, tmp_path, monkeypatch, capsys):
    """`python -m reproduce bench` prints the table and writes bench.json and bench.md."""
    from reproduce.cli import main

    seen = {}

    def fake_run_bench(**kwargs):
        seen.update(kwargs)
        return copy.deepcopy(result)

    monkeypatch.setattr(bench, "run_bench", fake_run_bench)
    out = tmp_path / "bench"
    assert main(["bench", "--quick", "--out", str(out)]) == 0
    assert seen["seconds"] == bench.QUICK["seconds"] and seen["repeats"] == 3
    data = json.loads((out / "bench.json").read_text())
    assert data["quick"] is True and data["command"].startswith("python -m reproduce bench")
    assert data["runs"] == json.loads(json.dumps(result["runs"]))
    md = (out / "bench.md").read_text()
    assert "Quick run" in md and "| env | preset | engine |" in md
    printed = capsys.readouterr().out
    assert str(out / "bench.json") in printed and "| env | preset | engine |" in printed
    assert main(["bench", "--repeats", "0", "--out", str(out)]) == 2


def test_bench_on_a_tiny_budget(tmp_path, monkeypatch, capsys):
    # one test, not a module fixture shared by several: under pytest-xdist each worker
    # would run the fixture again
    result = bench.run_bench(envs=(MC,), presets=PRESETS, seconds=0.2, repeats=3, breakdown="flops",
                             kerasio_warmup_steps=10, thread_configs=((MC, "ddpg"),),
                             thread_engines=("kerasio",), sets=SETS)
    check_runs(result)
    check_threads(result)
    check_markdown(result)
    check_cli(result, tmp_path, monkeypatch, capsys)


def test_search_mix_trains_the_same_wolves_in_both_orders():
    """The search-mix rows: the same (capped, for the test) sample wolves in arrival order
    and costliest first, the same env steps, utilisation in (0, 1], an ETA, a table row each."""
    from reproduce.bench.searchmix import format_rows, search_mix

    rows = search_mix(MC, wolves=2, workers=1, caps=(2, 20))
    assert [r["order"] for r in rows] == ["arrival", "lpt"]
    assert rows[0]["env_steps"] == rows[1]["env_steps"] > 0 and rows[0]["failed"] == 0
    for r in rows:
        assert 0 < r["utilisation"] <= 1.0 and r["paper_eta_s"] > 0 and r["wolves"] == 2
        assert r["env_steps_per_s"] == pytest.approx(r["env_steps"] / r["wall_s"], abs=0.06)
    table = format_rows(rows, numpy_peak=100.0)
    assert table.count(f"| {MC} |") == 2 and "costliest first (now)" in table and "100.0 GFLOP/s" in table
