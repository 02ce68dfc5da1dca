"""A real Ray cluster on this machine, as docs/SEARCH.md's cluster recipe starts one: a head
node and a second worker node (`ray start`) on 127.0.0.1, a search that joins it with
`--backend ray --address`, the same fitness as the local backend, and the cluster stopped
afterwards."""

from __future__ import annotations

import csv
import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.ray

ARGS = ("--env", "MountainCarContinuous-v0", "--wolves", "3", "--iterations", "1",
        "--max-episodes", "2", "--max-time-steps", "30", "--seed", "0", "--quiet")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def rows(path: Path) -> list[dict]:
    with open(path / "wolves.csv", newline="") as fh:
        found = [{k: v for k, v in r.items() if k not in ("wall_s", "eval_s")} for r in csv.DictReader(fh)]
    return sorted(found, key=lambda r: (int(r["iteration"]), int(r["wolf"])))  # finishing order varies


def ray_cli(*args, env, timeout=120):
    ray = shutil.which("ray", path=str(Path(sys.executable).parent)) or "ray"
    return subprocess.run([ray, *args], env=env, capture_output=True, text=True, timeout=timeout)


def test_search_on_a_started_ray_cluster_matches_the_local_backend(tmp_path, ray_exclusive):
    pytest.importorskip("ray")
    env = dict(os.environ, RAY_AUTH_MODE="token")
    if not (Path.home() / ".ray" / "auth_token").is_file():
        assert ray_cli("get-auth-token", "--generate", env=env).returncode == 0
    port = free_port()
    address = f"127.0.0.1:{port}"
    try:
        head = ray_cli("start", "--head", "--node-ip-address=127.0.0.1", f"--port={port}",
                       "--num-cpus=1", "--include-dashboard=false", "--disable-usage-stats", env=env)
        assert head.returncode == 0, head.stderr
        node = ray_cli("start", f"--address={address}", "--node-ip-address=127.0.0.1",
                       "--num-cpus=1", "--disable-usage-stats", env=env)
        assert node.returncode == 0, node.stderr
        for _ in range(30):  # the second node needs a few seconds to register
            status = ray_cli("status", f"--address={address}", env=env)
            if status.stdout.count("node_") >= 2:
                break
            time.sleep(1)
        assert status.stdout.count("node_") >= 2, status.stdout  # both nodes joined
        cluster = subprocess.run([sys.executable, "-m", "reproduce", "search", *ARGS, "--backend", "ray",
                                  "--address", address, "--out", str(tmp_path / "ray")],
                                 env=env, capture_output=True, text=True, timeout=600)
        assert cluster.returncode == 0, cluster.stderr
    finally:
        ray_cli("stop", "--force", env=env)
    local = subprocess.run([sys.executable, "-m", "reproduce", "search", *ARGS, "--workers", "1",
                            "--out", str(tmp_path / "local")], capture_output=True, text=True, timeout=600)
    assert local.returncode == 0, local.stderr
    assert rows(tmp_path / "ray") == rows(tmp_path / "local")
    assert len(rows(tmp_path / "ray")) == 3
    # stopped: nothing answers on the head's port any more
    with socket.socket() as s:
        assert s.connect_ex(("127.0.0.1", port)) != 0
