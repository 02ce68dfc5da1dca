"""Tests of `reproduce search`: tiny real searches on both envs write every file with the
right contents; a killed search resumes to the same result; workers=1, workers=2 and a
started two-node Ray cluster agree; failed and dying wolves don't stop the search; the
graph engine searches as well (agreement, recycled workers, resume, a diverging wolf,
best.toml); bad arguments exit 2 with one line; and the pieces (wolf seed and config,
budget, ETA rates, fault hook, process pool and its recycling).

The tiny searches (4 wolves, 2 iterations, 2 episodes of 50 steps) use the packaged
space with batch_size narrowed to [16, 48], so that every wolf takes gradient steps and
agreement between backends is a real check of the training, not of empty runs. They pin
`--engine gym`: at this budget a gym wolf takes about a second, a graph wolf about 5 s
(its XLA compilation). The graph-engine search is smaller still (3 wolves, 2 iterations,
2 episodes of 30 steps). The reference searches are built once per test session, shared
by the xdist workers.
"""

import csv
import fcntl
import json
import math
import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from searchproc import kill_after_rows

from optimizer.gwo import GWO
from optimizer.space import DEFAULT_SPACE_PATH, SearchSpace
from reproduce.cli import main
from reproduce.config import load_config_file, validate
from reproduce.run.manifest import cpu, describe_cpu
from reproduce.search.backends import LocalPool
from reproduce.search.budget import budget
from reproduce.search.driver import parse_faults
from reproduce.search.wolf import _apply_fault, base_config, wolf_config, wolf_seed

ENVS = ("RobotArm-v0", "MountainCarContinuous-v0")
SEED = 3
TINY = ["--wolves", "4", "--iterations", "2", "--max-episodes", "2", "--max-time-steps", "50",
        "--seed", str(SEED), "--engine", "gym"]
GRAPH_ENV = "RobotArm-v0"
GRAPH_TINY = ["--wolves", "3", "--iterations", "2", "--max-episodes", "2", "--max-time-steps",
              "30", "--seed", str(SEED), "--engine", "graph"]
GRAPH_FAULTS = "0:2=nan"  # a graph wolf that diverges, in the first iteration
FAULTS = "0:1=raise,0:2=die,0:3=die-once,1:0=nan"


def _test_space(path: Path) -> Path:
    text = DEFAULT_SPACE_PATH.read_text()
    start = text.index("[batch_size]")
    end = text.index("[noise_std]")
    text = text[:start] + '[batch_size]\nkind = "int"\nlow = 16\nhigh = 48\n\n' + text[end:]
    path.write_text(text)
    return path


def search(env_id, out, *extra, quiet=True, engine=True):
    """The tiny gym-engine search (``engine``: whether to name ``--engine gym``)."""
    args = ["search", "--env", env_id, *(TINY if engine else TINY[:-2]), "--space",
            str(SPACE_FILE), "--out", str(out), *extra]
    return main(args + (["--quiet"] if quiet else []))


def graph_search(out, *extra, engine=True):
    """The tiny graph-engine search on GRAPH_ENV, with its diverging wolf (``engine``:
    whether to name ``--engine graph``)."""
    old = os.environ.get("REPRODUCE_SEARCH_FAULTS")
    os.environ["REPRODUCE_SEARCH_FAULTS"] = GRAPH_FAULTS
    given = GRAPH_TINY if engine else GRAPH_TINY[:-2]
    try:
        return main(["search", "--env", GRAPH_ENV, *given, "--space", str(SPACE_FILE),
                     "--out", str(out), "--quiet", *extra])
    finally:
        if old is None:
            del os.environ["REPRODUCE_SEARCH_FAULTS"]
        else:
            os.environ["REPRODUCE_SEARCH_FAULTS"] = old


def train_as_best_toml_says(out, run):
    """Run the `reproduce train` command of best.toml's header (RUN_DIR -> run)."""
    line = next(ln for ln in (out / "best.toml").read_text().splitlines()
                if ln.startswith("# reproduce: python -m reproduce train "))
    argv = line.split("python -m reproduce ", 1)[1].split()
    argv = [str(out / "best.toml") if a == "best.toml" else str(run) if a == "RUN_DIR" else a
            for a in argv]
    assert main(argv + ["--quiet"]) == 0
    return read_json(run / "run.json")


def read_rows(out):
    with open(Path(out) / "wolves.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def by_key(rows):
    return {(int(r["iteration"]), int(r["wolf"])): r for r in rows}


def without_wall(rows):
    """Every column except wall_s (the only one that may differ between runs), by wolf."""
    return {k: {c: v for c, v in r.items() if c not in ("wall_s", "eval_s")} for k, r in by_key(rows).items()}


def read_json(path):
    return json.loads(Path(path).read_text())


# ------------------------------------------------------------------ shared reference searches

SPACE_FILE = None


@pytest.fixture(scope="session")
def shared_dir(tmp_path_factory):
    """A directory shared by all xdist workers of this session (the xdist recipe)."""
    global SPACE_FILE
    root = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        root = root.parent
    shared = root / "search-shared"
    shared.mkdir(exist_ok=True)
    SPACE_FILE = _test_space(root / f"space-{os.getpid()}.toml")
    return shared


def _once(shared: Path, name: str, build) -> Path:
    """``build(dir)`` once per session across processes; later callers reuse its result."""
    target = shared / name
    with open(shared / f"{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (target / "done").exists():
            if target.exists():
                shutil.rmtree(target)
            build(target)
            (target / "done").write_text("ok\n")
    return target


@pytest.fixture(scope="session")
def reference(shared_dir):
    """The uninterrupted tiny search on each env (local backend, 2 workers)."""
    def build(env_id):
        def _build(target):
            assert search(env_id, target / "search", "--workers", "2") == 0
        return _build

    return {env: _once(shared_dir, f"ref-{env}", build(env)) / "search" for env in ENVS}


@pytest.fixture(scope="session")
def graph_reference(shared_dir):
    """The uninterrupted tiny graph-engine search (local backend, 2 workers)."""
    def build(target):
        assert graph_search(target / "search", "--workers", "2") == 0

    return _once(shared_dir, "ref-graph", build) / "search"


# ------------------------------------------------------------------ every file, right contents


@pytest.mark.parametrize("env_id", ENVS)
def test_tiny_search_writes_every_file_with_its_contents(reference, env_id):
    out = reference[env_id]
    assert sorted(p.name for p in out.iterdir()) == ["best.toml", "search.json", "state.json",
                                                     "wolves.csv"]
    rows = read_rows(out)
    space = SearchSpace.load(SPACE_FILE)
    assert list(rows[0]) == ["iteration", "wolf", "seed", *space.names, "episodes_used",
                             "time_steps_used", "env_steps", "fitness", "status", "wall_s",
                             "train_return", "eval_return", "eval_env_steps", "eval_s", "cpu"]
    assert sorted(by_key(rows)) == [(i, w) for i in range(2) for w in range(4)]
    for r in rows:
        assert r["status"] == "ok"
        assert json.loads(r["cpu"]) == cpu()  # the CPU each wolf trained on, per row
        assert int(r["seed"]) == wolf_seed(SEED, int(r["iteration"]), int(r["wolf"]))
        assert int(r["episodes_used"]) == 2 and int(r["time_steps_used"]) == 50
        steps = int(r["env_steps"])
        assert steps == 100 if env_id == "RobotArm-v0" else 2 <= steps <= 100
        assert math.isfinite(float(r["fitness"])) and float(r["wall_s"]) > 0
        assert 100 <= int(r["episodes"]) <= 1000 and 100 <= int(r["time_steps"]) <= 500
        assert 16 <= int(r["batch_size"]) <= 48
        pair = [int(v) for v in r["critic_layers"].split(",")]
        assert len(pair) == 2 and all(8 <= v <= 128 for v in pair)
    assert len({r["fitness"] for r in rows}) > 1  # the wolves really differ

    # state.json: the finished optimizer, whose history is exactly the rows
    opt = GWO.from_state(read_json(out / "state.json"))
    assert opt.done and opt.iteration == 2 and (opt.wolves, opt.seed) == (4, SEED)
    hist = opt.result().history
    table = by_key(rows)
    for (i, w), r in table.items():
        assert hist.fitness[i, w] == float(r["fitness"])
        decoded = space.decode(hist.positions[i, w])
        assert repr(decoded["critic_lr"]) == r["critic_lr"]
        assert ",".join(map(str, decoded["actor_layers"])) == r["actor_layers"]

    # best.toml: the best wolf's config as it trained, usable with --config
    best_key = max(table, key=lambda k: (float(table[k]["fitness"]), -k[0], -k[1]))
    best = table[best_key]
    assert opt.best_fitness == float(best["fitness"])
    cfg = validate(load_config_file(out / "best.toml"))
    expected = wolf_config(space.decode(hist.positions[best_key]), base_config(env_id)[0], 2, 50)
    assert cfg == expected
    assert (cfg["episodes"], cfg["time_steps"]) == (2, 50)
    assert cfg["batch_size"] == int(best["batch_size"])
    if env_id == "RobotArm-v0":
        assert cfg["env_options"] == {"score_limit": None}
    assert f"seed {best['seed']}" in (out / "best.toml").read_text().splitlines()[0]

    # search.json: settings, the budget stated plainly, progress, the best wolf
    m = read_json(out / "search.json")
    assert m["status"] == "completed" and m["settings"]["env_id"] == env_id
    assert m["settings"]["engine"] == "gym"
    b = m["budget"]
    assert (b["wolves"], b["iterations"], b["evaluations"]) == (4, 2, 8)
    assert (b["max_episodes"], b["max_time_steps"], b["env_steps_max"]) == (2, 50, 800)
    assert "at most 800 env steps" in b["text"]
    assert m["settings"]["space"] == space.to_dict()
    assert m["base_config"]["source"] == "preset 'ddpg'"
    assert (m["evaluations_done"], m["evaluations_failed"], m["iterations_done"]) == (8, 0, 2)
    assert m["best"]["fitness"] == float(best["fitness"])
    assert (m["best"]["iteration"], m["best"]["wolf"]) == best_key
    assert m["env_steps_done"] == sum(int(r["env_steps"]) for r in rows)
    assert m["sessions"][0]["backend"] == "local" and m["sessions"][0]["evaluations_run"] == 8
    assert m["sessions"][0]["max_tasks_per_worker"] == 25
    # each session records the code and the CPU it ran on (exact re-training needs the same CPU type)
    from reproduce.run.manifest import git_info

    assert m["sessions"][0]["machine"]["cpu"] == cpu() and m["sessions"][0]["git"] == git_info()


def test_best_toml_trains_to_its_fitness_with_reproduce_train(reference, tmp_path):
    out = reference["RobotArm-v0"]
    m = read_json(out / "search.json")
    assert (f"train --env RobotArm-v0 --engine gym --config best.toml --seed {m['best']['seed']}"
            in (out / "best.toml").read_text())
    run = train_as_best_toml_says(out, tmp_path / "run")
    assert run["engine"] == "gym" and run["seed"] == m["best"]["seed"]
    assert run["mean_return"] == m["best"]["fitness"]


# ------------------------------------------------------------------ workers and backends agree


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _ray_cli(*args, env, timeout=120):
    ray = shutil.which("ray", path=str(Path(sys.executable).parent)) or "ray"
    return subprocess.run([ray, *args], env=env, capture_output=True, text=True, timeout=timeout)


@pytest.mark.ray
def test_a_search_on_a_started_ray_cluster_gives_the_local_backends_results(reference, tmp_path,
                                                                            ray_exclusive):
    """docs/SEARCH.md's cluster recipe for real on this machine: a head node and a second
    worker node (`ray start`, one CPU each) on 127.0.0.1, the tiny search joining them with
    `--backend ray --address` from a process of its own, the same wolves.csv and best.toml
    as the local backend's 2 workers, and the cluster stopped afterwards."""
    pytest.importorskip("ray")
    env = dict(os.environ, RAY_AUTH_MODE="token")
    if not (Path.home() / ".ray" / "auth_token").is_file():
        assert _ray_cli("get-auth-token", "--generate", env=env).returncode == 0
    port = _free_port()
    address = f"127.0.0.1:{port}"
    out = tmp_path / "ray"
    try:
        head = _ray_cli("start", "--head", "--node-ip-address=127.0.0.1", f"--port={port}",
                        "--num-cpus=1", "--include-dashboard=false", "--disable-usage-stats", env=env)
        assert head.returncode == 0, head.stderr
        node = _ray_cli("start", f"--address={address}", "--node-ip-address=127.0.0.1",
                        "--num-cpus=1", "--disable-usage-stats", env=env)
        assert node.returncode == 0, node.stderr
        for _ in range(30):  # the second node needs a few seconds to register
            status = _ray_cli("status", f"--address={address}", env=env)
            if status.stdout.count("node_") >= 2:
                break
            time.sleep(1)
        assert status.stdout.count("node_") >= 2, status.stdout  # both nodes joined
        cluster = subprocess.run([sys.executable, "-m", "reproduce", "search", "--env", "RobotArm-v0",
                                  *TINY, "--space", str(SPACE_FILE), "--backend", "ray",
                                  "--address", address, "--out", str(out), "--quiet"],
                                 env=env, capture_output=True, text=True, timeout=600)
        assert cluster.returncode == 0, cluster.stderr
    finally:
        _ray_cli("stop", "--force", env=env)
    assert without_wall(read_rows(out)) == without_wall(read_rows(reference["RobotArm-v0"]))
    assert (out / "best.toml").read_text() == (reference["RobotArm-v0"] / "best.toml").read_text()
    session = read_json(out / "search.json")["sessions"][0]
    assert (session["backend"], session["address"]) == ("ray", address)
    assert session["max_tasks_per_worker"] == 25  # Ray's max_calls
    with socket.socket() as s:  # stopped: nothing answers on the head's port any more
        assert s.connect_ex(("127.0.0.1", port)) != 0


def test_random_search_baseline_runs_with_the_same_budget(reference, tmp_path):
    env_id = "RobotArm-v0"
    out = tmp_path / "s"
    assert main(["search", "--env", env_id, "--wolves", "2", "--iterations", "2",
                 "--max-episodes", "2", "--max-time-steps", "50", "--seed", str(SEED),
                 "--space", str(SPACE_FILE), "--method", "random", "--workers", "1",
                 "--engine", "gym",
                 "--out", str(out), "--quiet"]) == 0
    state = read_json(out / "state.json")
    assert state["kind"] == "RandomSearch" and state["iteration"] == 2
    rows, ref = without_wall(read_rows(out)), without_wall(read_rows(reference[env_id]))
    assert sorted(rows) == [(0, 0), (0, 1), (1, 0), (1, 1)]
    # its first pack is GWO's initial pack (same seed), so those wolves match exactly
    assert rows[(0, 0)] == ref[(0, 0)] and rows[(0, 1)] == ref[(0, 1)]
    assert rows[(1, 0)]["critic_lr"] != ref[(1, 0)]["critic_lr"]
    assert all(int(r["env_steps"]) == 100 for r in rows.values())


# ------------------------------------------------------------------ kill and resume


def test_search_killed_mid_iteration_resumes_to_the_same_result(reference, tmp_path):
    env_id = "RobotArm-v0"
    out = tmp_path / "s"
    done, err = kill_after_rows(["search", "--env", env_id, *TINY, "--space", str(SPACE_FILE),
                                 "--workers", "1", "--out", str(out)], out, rows=5)  # iteration 1 began
    assert 5 <= done < 8, f"the kill missed the middle of the search ({done} rows)\n{err}"
    # what the killed run printed before its evaluations: the budget and an ETA
    assert "at most 800 env steps" in err and "ETA: about" in err
    assert "search: iteration 1/2, 4/8 evaluations" in err and "best" in err
    assert read_json(out / "state.json")["iteration"] == 1
    rows_at_kill = len(read_rows(out))

    assert search(env_id, out, "--resume", "--workers", "2") == 0
    assert without_wall(read_rows(out)) == without_wall(read_rows(reference[env_id]))
    assert (out / "best.toml").read_text() == (reference[env_id] / "best.toml").read_text()
    sessions = read_json(out / "search.json")["sessions"]
    assert sessions[0]["status"].startswith("stopped without a word")
    assert sessions[1]["status"] == "completed"
    assert sessions[1]["evaluations_run"] == 8 - rows_at_kill
    # the killed session's count stopped short of its rows; as the one unfinished record it
    # owns the rows beyond the counts, so every wolf's CPU is known: this machine's
    from reproduce.run.manifest import cpu
    from reproduce.search.verify import wolf_cpus
    stored = by_key(read_rows(out))
    assert sessions[0]["evaluations_run"] < rows_at_kill
    assert list(wolf_cpus(read_json(out / "search.json"), stored).values()) == [cpu()] * 8


def test_verify_random_draws_a_wolf_of_this_cpu_type_and_retrains_it_identically(reference, capsys):
    """Every session of the tiny search recorded this machine's CPU: `--wolf random` draws
    among all its evaluated wolves, re-trains the drawn one bit for bit, and says so."""
    out = reference["RobotArm-v0"]
    ok = sum(r["status"] == "ok" for r in read_rows(out))
    capsys.readouterr()
    assert main(["verify", str(out), "--wolf", "random"]) == 0
    captured = capsys.readouterr()
    drawn = (f"drawn from the {ok} of {ok} evaluated wolves trained on this CPU type, "
             f"{describe_cpu(cpu())}")
    assert f"({drawn}): " in captured.err.splitlines()[0]
    assert captured.out.startswith("verified: iteration ")
    assert "identical to wolves.csv" in captured.out and captured.out.rstrip().endswith(drawn)


def test_resume_redoes_only_the_missing_wolves(reference, tmp_path, capsys):
    """Cut a finished search back to mid-iteration 1 (2 of 4 wolves done, a half-written
    row after them): resuming with one worker evaluates exactly the 2 missing wolves, as
    the 2 workers of the uninterrupted search did. (One worker agreeing with two is
    also checked by the kill test, whose first session has one worker, and by the graph
    engine's cut test.)"""
    env_id = "MountainCarContinuous-v0"
    out = tmp_path / "s"
    shutil.copytree(reference[env_id], out)
    lines = (out / "wolves.csv").read_text().splitlines(keepends=True)
    keep = [lines[0]] + [ln for ln in lines[1:] if ln.startswith("0,")]
    keep += [ln for ln in lines[1:] if ln.startswith("1,")][:2]
    (out / "wolves.csv").write_text("".join(keep) + "1,3,2968")  # killed while writing
    opt = GWO(np.zeros(14), np.ones(14), wolves=4, iterations=2, seed=SEED)
    opt.ask()
    table = by_key(read_rows(reference[env_id]))
    opt.tell([float(table[(0, w)]["fitness"]) for w in range(4)])
    (out / "state.json").write_text(json.dumps(opt.state_dict()))
    (out / "best.toml").unlink()
    capsys.readouterr()

    assert search(env_id, out, "--resume", "--workers", "1", engine=False) == 0  # stored: gym
    assert "dropped the unfinished last line" in capsys.readouterr().err
    assert without_wall(read_rows(out)) == without_wall(read_rows(reference[env_id]))
    assert (out / "best.toml").read_text() == (reference[env_id] / "best.toml").read_text()
    assert read_json(out / "search.json")["sessions"][-1]["evaluations_run"] == 2

    # resuming a finished search evaluates nothing and changes no result
    before = (out / "wolves.csv").read_bytes()
    assert search(env_id, out, "--resume") == 0
    assert (out / "wolves.csv").read_bytes() == before
    assert read_json(out / "search.json")["sessions"][-1]["evaluations_run"] == 0


def test_a_wolves_csv_replaced_under_the_search_stops_it_and_a_resume_finishes_it(
        reference, tmp_path, monkeypatch, capsys):
    """A `git stash` (or checkout) writes a new wolves.csv under the running search: rows
    appended to the old, open file would be lost unseen. The search stops at its next row
    with one line naming the file, that row not written, and a resume trains the missing
    wolves to the same result as the uninterrupted search."""
    import reproduce.search.driver as driver

    env_id = "MountainCarContinuous-v0"
    out = tmp_path / "s"
    shutil.copytree(reference[env_id], out)
    lines = (out / "wolves.csv").read_text().splitlines(keepends=True)
    (out / "wolves.csv").write_text("".join([lines[0]] + [ln for ln in lines[1:] if ln.startswith("0,")]))
    opt = GWO(np.zeros(14), np.ones(14), wolves=4, iterations=2, seed=SEED)
    opt.ask()
    table = by_key(read_rows(reference[env_id]))
    opt.tell([float(table[(0, w)]["fitness"]) for w in range(4)])
    (out / "state.json").write_text(json.dumps(opt.state_dict()))
    real_fmt, replaced = driver.fmt_value, []

    def fmt_then_replace(value):  # once the first row of iteration 1 is written: what git stash does
        if not replaced:
            shutil.copy(out / "wolves.csv", tmp_path / "copy.csv")
            os.replace(tmp_path / "copy.csv", out / "wolves.csv")
            replaced.append(True)
        return real_fmt(value)

    monkeypatch.setattr(driver, "fmt_value", fmt_then_replace)
    capsys.readouterr()
    assert search(env_id, out, "--resume", "--workers", "1", engine=False) == 2
    err = capsys.readouterr().err
    assert err.splitlines()[-1] == (
        f"error: {out / 'wolves.csv'} was replaced or removed while the search ran (git stash or "
        "checkout?); stopped so that no evaluation is written where it is lost; resume with "
        "--resume to train again the wolves that file lacks")
    assert "Traceback" not in err
    rows = read_rows(out)
    assert len(rows) == 5 and rows[-1]["iteration"] == "1"  # iteration 0 and the first row of 1
    assert read_json(out / "search.json")["status"] == "failed"

    monkeypatch.setattr(driver, "fmt_value", real_fmt)
    assert search(env_id, out, "--resume", "--workers", "1", engine=False) == 0
    assert without_wall(read_rows(out)) == without_wall(read_rows(reference[env_id]))
    assert read_json(out / "search.json")["sessions"][-1]["evaluations_run"] == 3


def test_a_removed_wolves_csv_is_caught_as_a_replaced_one(tmp_path):
    from reproduce.config import ConfigError
    from reproduce.search.driver import _check_same_file

    path = tmp_path / "wolves.csv"
    with open(path, "a") as fh:
        _check_same_file(fh)  # the file it opened: nothing to say
        path.unlink()
        with pytest.raises(ConfigError, match=r"wolves.csv was replaced or removed while the search ran"):
            _check_same_file(fh)
        path.write_text("iteration,wolf\n")  # a new file at the path is not the open one either
        with pytest.raises(ConfigError, match="replaced or removed"):
            _check_same_file(fh)


# ------------------------------------------------------------------ faults


def test_failing_and_dying_wolves_do_not_stop_the_search(reference, tmp_path, monkeypatch):
    env_id = "MountainCarContinuous-v0"
    monkeypatch.setenv("REPRODUCE_SEARCH_FAULTS", FAULTS)
    out = tmp_path / "s"
    assert search(env_id, out, "--workers", "2") == 0
    table = by_key(read_rows(out))
    ref = by_key(read_rows(reference[env_id]))
    assert sorted(table) == [(i, w) for i in range(2) for w in range(4)]
    assert table[(0, 1)]["status"] == "failed: RuntimeError: injected fault (REPRODUCE_SEARCH_FAULTS)"
    assert table[(0, 2)]["status"].startswith("failed: worker process died")
    assert "2 attempts" in table[(0, 2)]["status"]
    assert table[(1, 0)]["status"].startswith("failed: TrainingDiverged")
    for key in [(0, 1), (0, 2), (1, 0)]:
        assert float(table[key]["fitness"]) == -math.inf
    # the worker that died once was retried and got the undisturbed wolf's result
    assert table[(0, 3)]["status"] == "ok"
    assert table[(0, 3)]["fitness"] == ref[(0, 3)]["fitness"]
    assert table[(0, 0)]["fitness"] == ref[(0, 0)]["fitness"]
    ok = [k for k, r in table.items() if r["status"] == "ok"]
    assert len(ok) == 5
    opt = GWO.from_state(read_json(out / "state.json"))
    assert opt.done and opt.result().history.fitness[0, 1] == -math.inf
    m = read_json(out / "search.json")
    assert m["status"] == "completed" and m["evaluations_failed"] == 3
    assert table[(m["best"]["iteration"], m["best"]["wolf"])]["status"] == "ok"
    assert (out / "best.toml").exists()


# ------------------------------------------------------------------ the graph engine


def test_graph_search_records_a_diverging_wolf_and_goes_on(graph_reference):
    out = graph_reference
    m = read_json(out / "search.json")
    assert m["status"] == "completed" and m["settings"]["engine"] == "graph"
    assert (m["evaluations_done"], m["evaluations_failed"]) == (6, 1)
    table = by_key(read_rows(out))
    assert sorted(table) == [(i, w) for i in range(2) for w in range(3)]
    bad = table[(0, 2)]
    assert bad["status"].startswith("failed: TrainingDiverged: non-finite losses in episode")
    assert float(bad["fitness"]) == -math.inf
    for key, r in table.items():
        if key != (0, 2):
            assert r["status"] == "ok" and math.isfinite(float(r["fitness"]))
            assert (int(r["episodes_used"]), int(r["env_steps"])) == (2, 60)
    assert len({r["fitness"] for k, r in table.items() if k != (0, 2)}) > 1
    opt = GWO.from_state(read_json(out / "state.json"))
    assert opt.done and opt.result().history.fitness[0, 2] == -math.inf


def test_graph_search_cut_resumes_in_one_recycled_worker_to_the_same_result(
        graph_reference, tmp_path, monkeypatch):
    """Cut the 2-worker search back to its first iteration and a half-written row of the
    second, resume with one worker whose process is replaced after every 2 wolves: the 3
    wolves it trains (2 in one process, 1 in the next), and best.toml, are those of the
    uninterrupted 2-worker search. The resume names no --engine: the stored one is used."""
    import reproduce.search.driver

    out = tmp_path / "s"
    shutil.copytree(graph_reference, out)
    lines = (out / "wolves.csv").read_text().splitlines(keepends=True)
    keep = [lines[0]] + [ln for ln in lines[1:] if ln.startswith("0,")]
    (out / "wolves.csv").write_text("".join(keep) + "1,0,")  # killed while writing
    space = SearchSpace.load(SPACE_FILE)
    opt = GWO(np.zeros(space.dims), np.ones(space.dims), wolves=3, iterations=2, seed=SEED)
    opt.ask()
    table = by_key(read_rows(graph_reference))
    opt.tell([float(table[(0, w)]["fitness"]) for w in range(3)])
    (out / "state.json").write_text(json.dumps(opt.state_dict()))
    (out / "best.toml").unlink()
    monkeypatch.setattr(reproduce.search.driver, "WORKER_MAX_TASKS", 2)

    assert graph_search(out, "--resume", "--workers", "1", engine=False) == 0
    assert without_wall(read_rows(out)) == without_wall(read_rows(graph_reference))
    assert (out / "best.toml").read_text() == (graph_reference / "best.toml").read_text()
    m = read_json(out / "search.json")
    assert m["settings"]["engine"] == "graph"
    assert m["sessions"][-1]["evaluations_run"] == 3
    assert m["sessions"][-1]["workers"] == 1 and m["sessions"][-1]["max_tasks_per_worker"] == 2


def test_graph_best_toml_trains_to_its_fitness_with_reproduce_train(graph_reference, tmp_path):
    m = read_json(graph_reference / "search.json")
    assert f"--engine graph --config best.toml --seed {m['best']['seed']}" in (
        graph_reference / "best.toml").read_text()
    run = train_as_best_toml_says(graph_reference, tmp_path / "run")
    assert run["engine"] == "graph" and run["seed"] == m["best"]["seed"]
    assert run["mean_return"] == m["best"]["fitness"]


def test_local_pool_recycles_its_workers_without_losing_a_task():
    pool = LocalPool(1, max_tasks_per_worker=2)
    try:  # os.readlink("/proc/self") is the pid of the process that calls it
        got = dict(pool.map_unordered(os.readlink, ["/proc/self"] * 5))
        assert sorted(got) == list(range(5)) and all(o.ok for o in got.values())
        pids = [got[i].value for i in range(5)]
        assert pids[0] == pids[1] != pids[2] == pids[3] != pids[4] != pids[0]
        assert pool.workers_started == 3
        # the retired workers exit; the next call starts the successor of the last one
        got = dict(pool.map_unordered(os.readlink, ["/proc/self"] * 2))
        assert got[0].value == pids[4] != got[1].value and pool.workers_started == 4
    finally:
        pool.close()
    with pytest.raises(ValueError, match="max_tasks_per_worker must be >= 1"):
        LocalPool(1, max_tasks_per_worker=0)


def test_local_pool_retries_a_dead_worker_once_and_never_retries_an_exception(tmp_path):
    marker = tmp_path / "died"
    tasks = [None, "raise", "die", f"die-once:{marker}", None]
    pool = LocalPool(2)
    try:
        got = dict(pool.map_unordered(_apply_fault, tasks))
        assert sorted(got) == list(range(5))
        assert got[0].ok and got[4].ok and got[0].attempts == 1
        assert not got[1].ok and got[1].attempts == 1
        assert got[1].error == "RuntimeError: injected fault (REPRODUCE_SEARCH_FAULTS)"
        assert not got[2].ok and got[2].attempts == 2 and "exit code 70" in got[2].error
        assert got[3].ok and got[3].attempts == 2 and marker.exists()
        # the pool keeps working after its workers died
        assert all(o.ok for o in dict(pool.map_unordered(_apply_fault, [None] * 3)).values())
    finally:
        pool.close()


# ------------------------------------------------------------------ bad arguments


def _bad_space(tmp_path, text):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    return str(p)


BAD = [
    (["--wolves", "0"], r"--wolves: must be an integer >= 1"),
    (["--iterations", "-2"], r"--iterations: must be an integer >= 1"),
    (["--workers", "0"], r"--workers: must be an integer >= 1"),
    (["--wolves", "many"], r"--wolves"),
    (["--max-episodes", "0"], r"--max-episodes"),
    (["--max-time-steps", "1.5"], r"--max-time-steps"),
    (["--seed", "-1"], r"seed must be in"),
    (["--backend", "spark"], r"--backend: invalid choice"),
    (["--method", "pso"], r"--method: invalid choice"),
    (["--engine", "warp"], r"--engine: invalid choice"),
    (["--address", "10.0.0.1:6379"], r"--address joins a Ray cluster: it needs --backend ray"),
    (["--space", "SPACE:[gamma]\nkind = 'float'\nlow = 1\n"], r"missing the field"),
    (["--space", "SPACE:[gamma\n"], r"not valid TOML"),
    (["--space", "SPACE:[learning_rate]\nkind = 'log'\nlow = 0.1\nhigh = 1\n"],
     r"'learning_rate' is not a config key"),
    (["--space", "/no/such/space.toml"], r"cannot read the search space file"),
]


@pytest.mark.parametrize("extra,message", BAD, ids=[b[1][:28] for b in BAD])
def test_bad_arguments_exit_2_with_one_line(tmp_path, capsys, extra, message):
    import re

    extra = [_bad_space(tmp_path, a[6:]) if a.startswith("SPACE:") else a for a in extra]
    out = tmp_path / "never"
    rc = main(["search", "--env", "RobotArm-v0", *extra, "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2
    assert len(err.strip().splitlines()) == 1 and err.startswith("error: "), err
    assert re.search(message, err), err
    assert not out.exists()


@pytest.mark.parametrize("env_id,extra,message", [
    ("NoSuchEnv-v9", [], r"unknown env id 'NoSuchEnv-v9'"),
    ("CartPole-v1", [], r"Box"),
    ("Pendulum-v1", ["--engine", "graph"], r"--engine graph needs a TF twin .*use --engine gym")])
def test_unusable_env_exits_2(tmp_path, capsys, env_id, extra, message):
    import re

    rc = main(["search", "--env", env_id, *extra, "--out", str(tmp_path / "never")])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1 and re.search(message, err), err
    assert not (tmp_path / "never").exists()


def test_search_dir_is_never_reused_without_resume_and_resume_must_match(reference, tmp_path,
                                                                          capsys, monkeypatch):
    src = reference["RobotArm-v0"]
    out = tmp_path / "s"
    shutil.copytree(src, out)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    cases = [
        ([], r"is not empty; pass --resume"),
        (["--resume", "--wolves", "5"], r"--wolves 5 differs from the search being resumed \(4\)"),
        (["--resume", "--seed", "4"], r"--seed 4 differs"),
        (["--resume", "--method", "random"], r"--method random differs"),
        (["--resume", "--engine", "graph"],
         r"--engine graph differs from the search being resumed \(gym\); leave it out"),
    ]
    for extra, message in cases:
        rc = main(["search", "--env", "RobotArm-v0", "--out", str(out), *extra])
        err = capsys.readouterr().err
        assert rc == 2 and len(err.strip().splitlines()) == 1, err
        assert __import__("re").search(message, err), err
    rc = main(["search", "--env", "MountainCarContinuous-v0", "--out", str(out), "--resume"])
    assert rc == 2 and "--env MountainCarContinuous-v0 differs" in capsys.readouterr().err
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine\n")
    rc = main(["search", "--env", "RobotArm-v0", "--out", str(tmp_path / "other"), "--resume"])
    assert rc == 2 and "has no search.json" in capsys.readouterr().err
    monkeypatch.setenv("REPRODUCE_SEARCH_FAULTS", "0:1=explode")
    rc = main(["search", "--env", "RobotArm-v0", "--out", str(tmp_path / "new")])
    assert rc == 2 and "unknown fault 'explode'" in capsys.readouterr().err
    assert not (tmp_path / "new").exists()
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


# ------------------------------------------------------------------ the pieces


def test_wolf_seed_depends_on_search_seed_iteration_and_wolf():
    seeds = {wolf_seed(s, i, w) for s in range(3) for i in range(3) for w in range(3)}
    assert len(seeds) == 27
    assert wolf_seed(0, 1, 2) == int(np.random.SeedSequence([0, 1, 2]).generate_state(1)[0])
    assert all(0 <= s < 2**32 for s in seeds)


def test_wolf_config_caps_the_budget_and_keeps_env_options():
    space = SearchSpace.load()
    hp = space.decode(np.ones(space.dims))
    base, source = base_config("RobotArm-v0")
    assert source == "preset 'ddpg'"
    cfg = wolf_config(hp, base, max_episodes=7, max_time_steps=600)
    assert (cfg["episodes"], cfg["time_steps"]) == (7, 500)
    assert cfg["env_options"] == {"score_limit": None}
    assert cfg["critic_layers"] == [128, 128] and cfg["memory_size"] == 100000
    assert (cfg["noise_type"], cfg["ou_theta"], cfg["ou_dt"]) == ("ou", 0.15, 0.01)
    assert wolf_config(hp, base_config("Pendulum-v1")[0])["env_options"] == {}
    with pytest.raises(ValueError, match="batch_size"):
        wolf_config({**hp, "memory_size": 100, "batch_size": 256}, base)


def test_budget_at_paper_scale_and_capped():
    space = SearchSpace.load()
    base = base_config("RobotArm-v0")[0]
    settings = {"wolves": 20, "iterations": 100, "max_episodes": None, "max_time_steps": None}
    b = budget(settings, space, base)
    assert b["evaluations"] == 2000
    assert b["env_steps_max"] == 2000 * 1000 * 500
    assert b["env_steps_expected"] == pytest.approx(2000 * 550 * 300, rel=1e-3)
    assert "at most 1,000,000,000 env steps" in b["text"]
    b = budget({**settings, "max_episodes": 10, "max_time_steps": 200}, space, base)
    assert b["env_steps_max"] == 2000 * 10 * 200
    assert b["episodes_per_wolf"] == [10, 10] and b["time_steps_per_episode"] == [100, 200]


def test_fault_hook_parsing(tmp_path):
    f = parse_faults("0:1=raise, 2:3=die-once,1:0=nan", tmp_path)
    assert f[(0, 1)] == "raise" and f[(1, 0)] == "nan"
    assert f[(2, 3)] == f"die-once:{(tmp_path / '.fault-died-2-3').resolve()}"
    assert parse_faults(None, tmp_path) == {}
    with pytest.raises(ValueError, match="ITER:WOLF=KIND"):
        parse_faults("0-1=raise", tmp_path)
